"""core.connectivity_metrics (ROS-free): the true lambda_2 against numpy on hand-built weights,
disconnections at the right time, the within-tolerance time, agents switched off."""

from __future__ import annotations

import math

import numpy as np
import pytest

from swarm_sim_pkg.core import connectivity_metrics as cm
from swarm_sim_pkg.core.connectivity_metrics import BlockSeries, ConnectivityConfig, RadioStates
from swarm_sim_pkg.core.metrics import GroundTruth, MetricsError

R, EPS = 1.0, 0.01
DT = 0.1


def lambda2_numpy(ref, r=R, eps=EPS, rng=math.inf, centres=None):
    """lambda_2 of the Gaussian-weighted graph, built entry by entry: weights on ``ref`` within ``r``, an
    edge only where ``centres`` (default ``ref``) are within ``rng``."""
    cen = ref if centres is None else centres
    sigma2 = -(r**2) / (2.0 * math.log(eps))
    n = len(ref)
    a = np.zeros((n, n))
    for i in range(n):
        for j in range(n):
            d = math.dist(ref[i], ref[j])
            if i != j and d <= r and math.dist(cen[i], cen[j]) <= rng:
                a[i, j] = math.exp(-d * d / (2.0 * sigma2))
    return float(np.linalg.eigvalsh(np.diag(a.sum(axis=1)) - a)[1])


def times(t_end):
    return np.round(np.arange(0.0, t_end + DT / 2, DT), 10)


def point_run(t, p_of_t, active=None):
    """Point robots (theta 0): poses from ``p_of_t(t) -> n x 2``."""
    p = np.array([p_of_t(tk) for tk in t])
    poses = np.concatenate([p, np.zeros((*p.shape[:2], 1))], axis=2)
    return GroundTruth.from_dense(t, poses, active=active)


def triangle_and_leaver(tk):
    """0, 1, 2 fixed; 3 leaves along +x at 0.1 m/s from 0.405 m beyond 1: out of 1's range after 5.95 s."""
    return np.array([[0.0, 0.0], [0.6, 0.0], [0.3, 0.5], [1.005 + 0.1 * tk, 0.0]])


def test_true_lambda2_matches_numpy_and_the_disconnection_is_found_at_the_right_time():
    t = times(10.0)
    truth = point_run(t, triangle_and_leaver)
    cfg = ConnectivityConfig(radius=R, epsilon=EPS)
    tc = cm.true_connectivity(truth, cfg, h=0.0)
    want = np.array([lambda2_numpy(triangle_and_leaver(tk)) for tk in t])
    connected = t < 5.95
    np.testing.assert_allclose(tc.lambda2[connected], want[connected], rtol=1e-9)
    assert np.all(want[connected] > 1e-6)  # the construction: connected until 5.95 s, then not
    np.testing.assert_allclose(want[~connected], 0.0, atol=1e-12)
    assert np.all(tc.lambda2[~connected] == 0.0) and tc.connected.tolist() == connected.tolist()
    s = cm.connectivity_summary(truth, cfg, h=0.0)
    assert s["ever_disconnected"] is True and s["first_disconnected_t"] == pytest.approx(6.0)
    assert s["disconnected_intervals"] == [[pytest.approx(6.0), pytest.approx(10.0)]]
    assert s["disconnected_time"] == pytest.approx(4.0)
    assert s["fraction_above_floor"] == pytest.approx(0.6)  # floor 0: connected from 0 to 6 s of 10 s
    assert s["above_floor_whole_run"] is False and s["first_below_floor_t"] == pytest.approx(6.0)
    assert s["lambda2_min"] == 0.0 and s["lambda2_min_t"] == pytest.approx(6.0)  # the first disconnected sample
    assert s["lambda2_max"] == pytest.approx(want.max(), rel=1e-9) and s["lambda2_final"] == 0.0
    assert s["sigma"] == pytest.approx(math.sqrt(-1.0 / (2 * math.log(EPS))))
    assert s["agents"] == [] and s["worst"]["within_t"] is None and s["range_source"] == "none"


def test_a_radio_range_change_cuts_edges_at_its_time():
    t = times(8.0)
    fixed = np.array([[0.0, 0.0], [0.6, 0.0], [0.3, 0.5]])  # 0-1: 0.6 m, 0-2 and 1-2: 0.583 m
    truth = point_run(t, lambda tk: fixed)
    # inf; at 3 s 0.59 (0-1 cut, still connected); at 4 s 0.5 (nothing left); at 5 s all-to-all again
    radio = RadioStates(t=np.array([0.0, 3.0, 4.0, 5.0]), range_m=np.array([math.inf, 0.59, 0.5, math.inf]),
                        loss_prob=np.zeros(4), latency_s=np.zeros(4), jitter_s=np.zeros(4))
    cfg = ConnectivityConfig(radius=R, epsilon=EPS, floor=0.3)
    tc = cm.true_connectivity(truth, cfg, radio=radio)
    full, cut = lambda2_numpy(fixed), lambda2_numpy(fixed, rng=0.59)
    assert cut < 0.3 < full and cut > 1e-6
    want = np.where(t < 3.0, full, np.where(t < 4.0, cut, np.where(t < 5.0, 0.0, full)))
    np.testing.assert_allclose(tc.lambda2, want, rtol=1e-9, atol=1e-12)
    s = cm.connectivity_summary(truth, cfg, radio=radio, true=tc)
    assert s["disconnected_intervals"] == [[pytest.approx(4.0), pytest.approx(5.0)]]
    assert s["first_disconnected_t"] == pytest.approx(4.0) and s["disconnected_time"] == pytest.approx(1.0)
    assert s["fraction_above_floor"] == pytest.approx((3.0 + 3.0) / 8.0)  # [0, 3) and [5, 8]
    assert s["first_below_floor_t"] == pytest.approx(3.0) and s["range_source"] == "radio_state"
    assert [r["range_m"] for r in s["radio_states"]] == [None, 0.59, 0.5, None]  # inf (all-to-all) -> null


def test_e_pucks_weights_on_reference_points_edges_on_the_radio_s_centre_range():
    h = 0.035
    t = times(1.0)
    # centres 0.62 m apart, headings towards each other: reference points 0.55 m apart
    cen = np.array([[0.0, 0.0], [0.62, 0.0], [0.31, 0.45]])
    theta = np.array([0.0, math.pi, -math.pi / 2])
    poses = np.repeat(np.column_stack([cen, theta])[None], t.size, axis=0)
    truth = GroundTruth.from_dense(t, poses)
    ref = cen + h * np.column_stack([np.cos(theta), np.sin(theta)])
    radio = RadioStates(t=np.array([0.0]), range_m=np.array([0.6]), loss_prob=np.zeros(1), latency_s=np.zeros(1),
                        jitter_s=np.zeros(1))
    tc = cm.true_connectivity(truth, ConnectivityConfig(radius=R, epsilon=EPS), h=h, radio=radio)
    want = lambda2_numpy(ref, rng=0.6, centres=cen)
    assert want != pytest.approx(lambda2_numpy(ref, rng=0.6))  # the 0-1 edge: ref points in range, centres not
    np.testing.assert_allclose(tc.lambda2, want, rtol=1e-9)


def estimate_series(t_est, values_by_agent):
    rows = sorted((tk, a, v) for a, vals in values_by_agent.items() for tk, v in zip(t_est, vals, strict=True))
    return BlockSeries(t=np.array([r[0] for r in rows]), ids=np.array([r[1] for r in rows]),
                       values=np.array([[r[2]] for r in rows]))


def slow_leaver(tk):
    """Connected throughout: 3 drifts away from 1 at 0.02 m/s, from 0.5 m to 0.7 m in 10 s."""
    return np.array([[0.0, 0.0], [0.6, 0.0], [0.3, 0.5], [1.1 + 0.02 * tk, 0.0]])


def test_within_tolerance_time_final_errors_and_the_worst_agent():
    t = times(10.0)
    active = np.ones((t.size, 4), dtype=bool)
    active[t >= 8.0, 2] = False  # robot 2 switched off at 8 s: out of the graph, its estimates not compared
    truth = point_run(t, slow_leaver, active=active)
    t_est = np.round(0.05 + DT * np.arange(100), 10)  # 10 Hz, halfway between ground-truth samples

    def true_held(te):
        k = math.floor(te / DT + 1e-9)  # the last ground-truth sample at or before te
        pts = slow_leaver(t[k])[active[k]]
        return lambda2_numpy(pts)

    lam = np.array([true_held(te) for te in t_est])
    conv = 1.0 + 0.3 * np.exp(-t_est / 2.0)  # relative error 0.3 exp(-t / 2): <= 5 % from 2 ln 6 = 3.58 s
    spiky = conv.copy()
    spiky[t_est == 7.05] = 1.2  # out once more at 7.05 s: within from 7.15 s
    late = conv.copy()
    late[-1] = 1.1  # out at its last estimate: never within
    est = {0: lam * conv, 1: lam * spiky, 2: lam * conv, 3: lam * late}
    blocks = {"lambda2": estimate_series(t_est, est),
              "lambda2_ratio": estimate_series(t_est, {0: np.full(t_est.size, math.nan), 1: lam * 1.01})}
    cfg = ConnectivityConfig(radius=R, epsilon=EPS, tolerance=0.05)
    s = cm.connectivity_summary(truth, cfg, blocks=blocks)
    agents = {a["id"]: a for a in s["agents"]}
    assert sorted(agents) == [0, 1, 2, 3]
    assert agents[0]["within_t"] == pytest.approx(3.65) and agents[1]["within_t"] == pytest.approx(7.15)
    assert agents[3]["within_t"] is None
    assert agents[0]["estimates"] == 100 and agents[0]["final_t"] == pytest.approx(9.95)
    assert agents[0]["final_true"] == pytest.approx(lam[-1], rel=1e-9)
    assert lam[-1] != pytest.approx(lambda2_numpy(slow_leaver(10.0)), rel=1e-6)  # held, not the next sample
    assert agents[0]["final_rel_error"] == pytest.approx(0.3 * math.exp(-9.95 / 2.0), rel=1e-6)
    assert agents[0]["final_estimate"] == pytest.approx(est[0][-1], rel=1e-12)
    assert agents[0]["final_abs_error"] == pytest.approx(abs(est[0][-1] - lam[-1]), rel=1e-6)
    assert agents[3]["final_rel_error"] == pytest.approx(0.1, rel=1e-9)
    # robot 2: only its estimates before 8 s count (its robot was on), against the 4-robot graph
    assert agents[2]["estimates"] == 80 and agents[2]["final_t"] == pytest.approx(7.95)
    assert agents[2]["final_true"] == pytest.approx(lambda2_numpy(slow_leaver(7.9)), rel=1e-9)
    # after 8 s the graph is the other three robots'
    assert agents[0]["final_true"] == pytest.approx(lambda2_numpy(slow_leaver(9.9)[[0, 1, 3]]), rel=1e-9)
    assert agents[0]["final_ratio_estimate"] is None and agents[1]["final_ratio_estimate"] == pytest.approx(
        1.01 * lam[-1])
    w = s["worst"]
    assert w["within_t"] is None and w["never_within"] == [3] and w["within_t_agent"] == 3
    assert w["final_rel_error"] == pytest.approx(0.1, rel=1e-9) and w["final_rel_error_agent"] == 3
    # without the agent that never settles, the worst is the spiky one
    blocks2 = {"lambda2": estimate_series(t_est, {a: est[a] for a in (0, 1, 2)})}
    w2 = cm.connectivity_summary(truth, cfg, blocks=blocks2)["worst"]
    assert w2["within_t"] == pytest.approx(7.15) and w2["within_t_agent"] == 1 and w2["never_within"] == []
    assert s["ever_disconnected"] is False and s["above_floor_whole_run"] is True
    assert s["fraction_above_floor"] == pytest.approx(1.0)


def test_estimates_before_the_first_truth_or_against_a_disconnected_graph():
    t = times(10.0)
    truth = point_run(t, triangle_and_leaver)  # disconnected from 6 s
    cfg = ConnectivityConfig(radius=R, epsilon=EPS)
    tc = cm.true_connectivity(truth, cfg)
    t_est = np.array([-0.5, 1.0, 5.0, 9.0])
    a = cm.agent_summary(7, t_est, [1.0, 2.0, 3.0, 0.0], tc, tolerance=0.05)
    assert a["estimates"] == 3  # nothing to compare the one before the first sample with
    assert a["final_true"] == 0.0 and a["final_rel_error"] is None and a["final_abs_error"] == 0.0
    assert a["within_t"] is None  # the relative error is undefined at a true lambda_2 of 0: not within


def test_fewer_than_two_robots_have_no_graph():
    t = times(1.0)
    active = np.zeros((t.size, 4), dtype=bool)
    active[:, 0] = True
    tc = cm.true_connectivity(point_run(t, triangle_and_leaver, active=active), ConnectivityConfig(radius=R))
    assert np.isnan(tc.lambda2).all() and tc.connected.all() and tc.n_active.tolist() == [1] * t.size


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"radius": 0.0}, "radius"),
    ({"radius": math.inf}, "radius: expected a finite radius"),
    ({"radius": "1"}, "radius"),
    ({"radius": 1.0, "epsilon": 1.0}, "epsilon"),
    ({"radius": 1.0, "floor": -0.1}, "floor"),
    ({"radius": 1.0, "tolerance": 0.0}, "tolerance"),
])
def test_bad_configurations_are_refused(kwargs, match):
    with pytest.raises(MetricsError, match=match):
        ConnectivityConfig(**kwargs)


def test_bad_radio_states_are_refused():
    one = np.zeros(1)
    with pytest.raises(MetricsError, match="range_m"):
        RadioStates(t=one, range_m=one, loss_prob=one, latency_s=one, jitter_s=one)
    with pytest.raises(MetricsError, match="loss_prob"):
        RadioStates(t=one, range_m=one + 1, loss_prob=one + 2, latency_s=one, jitter_s=one)
    with pytest.raises(MetricsError, match="at least one"):
        RadioStates(t=np.zeros(0), range_m=np.zeros(0), loss_prob=np.zeros(0), latency_s=np.zeros(0),
                    jitter_s=np.zeros(0))
