"""core.metrics against hand-computed values on synthetic arrays."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from swarm_common.validate import CoreValueError
from swarm_sim_pkg.core import metrics as mt
from swarm_sim_pkg.core.metrics import Counters, Estimates, Event, Goals, GroundTruth, MetricsError

H = 0.035
CORNERS = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])


def centres_for(refs, theta, h=H):
    """Robot centres whose reference points (h ahead) are ``refs`` at headings ``theta``."""
    th = np.asarray(theta, dtype=float)
    return refs - h * np.stack([np.cos(th), np.sin(th)], axis=-1)


def square_truth(t, centre, half, *, theta=(0.3, 2.0, -1.2, 3.0), ids=(0, 1, 2, 3)):
    """Ground truth of 4 robots whose reference points form a square of half-side ``half(t)``."""
    t = np.asarray(t, dtype=float)
    half = np.broadcast_to(np.asarray(half, dtype=float), t.shape)
    th = np.broadcast_to(np.asarray(theta, dtype=float), (t.size, 4))
    refs = np.asarray(centre, dtype=float) + half[:, None, None] * CORNERS[None]
    c = centres_for(refs, th)
    poses = np.concatenate([c, th[..., None]], axis=2)
    return GroundTruth.from_dense(t, poses, ids=np.array(ids))


def square_f(centre, half):
    cx, cy = centre
    return np.array([cx, cy, cx * cx + half * half, cx * cy, cy * cy + half * half])


def test_true_statistics_of_a_square_at_reference_points():
    truth = square_truth([0.0, 1.0], (1.0, 2.0), 0.5)
    f = mt.true_statistics(truth, h=H)
    # corners (1 +- .5, 2 +- .5): mean x^2 = (0.25 + 2.25) / 2, mean xy = 2, mean y^2 = (2.25 + 6.25) / 2
    np.testing.assert_allclose(f, [[1.0, 2.0, 1.25, 2.0, 4.25]] * 2, atol=1e-12)
    refs = mt.reference_points(truth, h=H)
    np.testing.assert_allclose(refs[0], [[0.5, 1.5], [1.5, 1.5], [1.5, 2.5], [0.5, 2.5]], atol=1e-12)
    # the robot centres themselves give different statistics: the offset matters
    assert not np.allclose(mt.true_statistics(truth, h=1e-9), f, atol=1e-3)
    # goal error by hand: f* with half-side sqrt(0.5): |(-.25, -.25)| / |f*|
    goals = Goals(t=np.array([0.0]), f_star=np.array([[1.0, 2.0, 1.5, 2.0, 4.5]]))
    e = mt.goal_error(truth, goals, h=H)
    np.testing.assert_allclose(e, 0.25 * math.sqrt(2.0) / math.sqrt(1 + 4 + 2.25 + 4 + 20.25), rtol=1e-12)
    assert e[0] == pytest.approx(0.0629941, abs=1e-7)


def test_only_active_robots_count_and_absent_ones_are_nan():
    base = square_truth([0.0, 1.0, 2.0], (0.0, 0.0), 0.5)
    K = 3
    x = np.concatenate([base.x, np.array([[5.0], [5.0], [np.nan]])], axis=1)
    y = np.concatenate([base.y, np.array([[5.0], [5.0], [np.nan]])], axis=1)
    th = np.concatenate([base.theta, np.zeros((K, 1)) + np.array([[0.0], [0.0], [np.nan]])], axis=1)
    active = np.ones((K, 5), dtype=bool)
    active[0, 4] = False  # switched off but on the floor
    active[2, 4] = False  # not in the sample at all
    truth = GroundTruth(t=base.t, ids=np.array([0, 1, 2, 3, 9]), x=x, y=y, theta=th, active=active)
    f = mt.true_statistics(truth, h=H)
    np.testing.assert_allclose(f[0], square_f((0.0, 0.0), 0.5), atol=1e-12)
    np.testing.assert_allclose(f[2], square_f((0.0, 0.0), 0.5), atol=1e-12)
    r5 = 5.0 + H  # robot 9 faces +x: reference point (5 + h, 5)
    np.testing.assert_allclose(f[1][:2], [r5 / 5, 1.0], atol=1e-12)
    np.testing.assert_allclose(f[1][2], (4 * 0.25 + r5 * r5) / 5, atol=1e-12)
    assert truth.present.sum(axis=1).tolist() == [5, 5, 4]
    # nobody active: NaN statistics, NaN error
    none = GroundTruth(t=base.t[:1], ids=base.ids, x=base.x[:1], y=base.y[:1], theta=base.theta[:1],
                       active=np.zeros((1, 4), dtype=bool))
    assert np.all(np.isnan(mt.true_statistics(none)))
    goals = Goals(t=np.array([0.0]), f_star=np.array([[1.0, 0, 0, 0, 0]]))
    assert np.isnan(mt.goal_error(none, goals)[0])


@pytest.mark.parametrize("e, want", [
    ([0.5, 0.1, 0.019, 0.03, 0.02, 0.01, 0.005, 0.004, 0.003, 0.002], 4.0),  # 0.02 itself counts as in
    ([0.5, 0.1, 0.019, 0.03, 0.02, 0.01, np.nan, 0.004, 0.003, 0.002], 7.0),  # NaN counts as out
    ([0.01] * 10, 0.0),
    ([0.01] * 9 + [0.021], None),
])
def test_settle_time_on_a_step(e, want):
    t = np.arange(10.0)
    assert mt.settle_time(t, e, tol=0.02) == want


def test_settle_time_window():
    t = np.arange(10.0)
    e = np.array([0.5, 0.0, 0.0, 0.5, 0.0, 0.0, 0.5, 0.5, 0.0, 0.0])
    assert mt.settle_time(t, e, start=0.0, end=3.0, closed=False) == 1.0
    assert mt.settle_time(t, e, start=0.0, end=3.0, closed=True) is None
    assert mt.settle_time(t, e, start=3.0, end=6.0, closed=False) == 4.0
    assert mt.settle_time(t, e) == 8.0
    assert mt.settle_time(t, e, start=20.0) is None


def test_phases_split_at_goal_changes_and_events():
    goals = Goals(t=np.array([1.0, 1.5, 5.0]),
                  f_star=np.array([[1.0, 0, 0, 0, 0], [1.0, 0, 0, 0, 0], [2.0, 0, 0, 0, 0]]),
                  goal_id=np.array([1, 1, 2]))
    ph = mt.phases(goals, end=10.0, events=[Event(3.0, "off"), 5.0, 20.0, 0.5])
    assert [(p.start, p.end, p.f_star[0], p.goal_id, p.labels) for p in ph] == [
        (1.0, 3.0, 1.0, 1, ("goal",)),
        (3.0, 5.0, 1.0, 1, ("off",)),
        (5.0, 10.0, 2.0, 2, ("goal", "event")),
    ]
    # same f* but a new goal id is a new goal; without ids only f* counts
    g2 = Goals(t=np.array([0.0, 2.0]), f_star=np.ones((2, 5)), goal_id=np.array([1, 2]))
    assert len(mt.phases(g2, end=4.0)) == 2
    g3 = Goals(t=np.array([0.0, 2.0]), f_star=np.ones((2, 5)))
    assert len(mt.phases(g3, end=4.0)) == 1
    with pytest.raises(MetricsError, match="end"):
        mt.phases(goals, end=0.0)


def exp_half(t, t0, s0, s_goal, tau):
    return s_goal + (s0 - s_goal) * np.exp(-(t - t0) / tau)


def test_phase_summaries_settle_times_of_exponential_convergence():
    """The square shrinks to s1 = 0.3, then the goal asks for s2 = 0.45 at t = 10."""
    dt, tau, centre = 0.05, 1.33, (0.2, -0.1)
    s0, s1, s2 = 0.8, 0.3, 0.45
    t = np.round(np.arange(0.0, 20.0 + dt / 2, dt), 10)
    half = np.where(t < 10.0, exp_half(t, 0.0, s0, s1, tau), 0.0)
    s10 = exp_half(10.0, 0.0, s0, s1, tau)
    half = np.where(t >= 10.0, exp_half(t, 10.0, s10, s2, tau), half)
    truth = square_truth(t, centre, half)
    f1, f2 = square_f(centre, s1), square_f(centre, s2)
    goals = Goals(t=np.array([0.0, 10.0]), f_star=np.stack([f1, f2]), goal_id=np.array([1, 2]))
    out = mt.phase_summaries(truth, goals, h=H)
    assert len(out) == 2

    # e = sqrt(2) |s^2 - s*^2| / |f*| <= tol  <=>  s^2 within c = tol |f*| / sqrt(2) of s*^2
    c1 = 0.02 * np.linalg.norm(f1) / math.sqrt(2.0)
    T1 = tau * math.log((s0 - s1) / (math.sqrt(s1 * s1 + c1) - s1))
    c2 = 0.02 * np.linalg.norm(f2) / math.sqrt(2.0)
    T2 = tau * math.log((s2 - s10) / (s2 - math.sqrt(s2 * s2 - c2)))
    want1 = math.ceil(T1 / dt) * dt
    want2 = 10.0 + math.ceil(T2 / dt) * dt
    assert abs(T1 / dt - round(T1 / dt)) > 0.05 and abs(T2 / dt - round(T2 / dt)) > 0.05  # not at a sample
    a, b = out
    assert a.settle_time == pytest.approx(want1, abs=1e-9) and a.time_to_settle == pytest.approx(want1)
    assert b.settle_time == pytest.approx(want2, abs=1e-9) and b.time_to_settle == pytest.approx(want2 - 10.0)
    # final errors at the phases' last samples (9.95 and 20.0)
    s_a = exp_half(9.95, 0.0, s0, s1, tau)
    assert a.final_error == pytest.approx(math.sqrt(2) * (s_a**2 - s1**2) / np.linalg.norm(f1), rel=1e-9)
    s_b = exp_half(20.0, 10.0, s10, s2, tau)
    assert b.final_error == pytest.approx(math.sqrt(2) * (s2**2 - s_b**2) / np.linalg.norm(f2), rel=1e-9)
    assert a.max_error == pytest.approx(math.sqrt(2) * (s0**2 - s1**2) / np.linalg.norm(f1), rel=1e-9)
    assert (a.samples, b.samples) == (200, 201)
    assert (a.t_start, a.t_end, b.t_start, b.t_end) == (0.0, 10.0, 10.0, 20.0)
    assert a.n_active == b.n_active == 4
    np.testing.assert_allclose(b.final_f, square_f(centre, s_b), atol=1e-12)
    # the closest centres: neighbouring corners at 2 s apart, shifted by the heading offsets
    assert a.min_separation is not None and a.min_separation.distance < 2 * s0
    # a tighter tolerance settles later; an impossible one never
    late = mt.phase_summaries(truth, goals, h=H, tol=0.005)
    assert late[0].settle_time > a.settle_time
    assert mt.phase_summaries(truth, goals, h=H, tol=1e-9)[0].settle_time is None


def test_estimate_spread_and_relative_error():
    t = np.arange(0.0, 5.0, 0.5)
    truth = square_truth(t, (1.0, 1.0), 0.5)
    f = square_f((1.0, 1.0), 0.5)
    deltas = {0: np.array([0.01, 0, 0, 0, 0]), 1: np.array([0, -0.02, 0, 0, 0]),
              2: np.array([0, 0, 0.03, 0, 0]), 3: np.array([0, 0, 0, 0, 0])}
    rows = []
    for tk in t:
        for i, d in deltas.items():
            rows.append((tk + 0.1, i, f + d * (10.0 if tk < 4.0 else 1.0)))  # early estimates are worse
    est = Estimates(t=np.array([r[0] for r in rows]), ids=np.array([r[1] for r in rows]),
                    f_hat=np.array([r[2] for r in rows]))
    n, spread, rel = mt.estimate_spread(est, truth, start=0.0, end=5.0)
    assert n == 4
    # max pairwise |d_i - d_j|: agents 1 and 2: sqrt(0.02^2 + 0.03^2)
    assert spread == pytest.approx(math.hypot(0.02, 0.03), rel=1e-12)
    assert rel == pytest.approx(0.03 / np.linalg.norm(f), rel=1e-12)
    n, spread, _ = mt.estimate_spread(est, truth, start=0.0, end=5.0, agents=[0, 3])
    assert (n, spread) == (2, pytest.approx(0.01))
    assert mt.estimate_spread(est, truth, start=10.0, end=11.0) == (0, None, None)


def test_phase_summary_after_a_robot_is_switched_off():
    """Robot 3 goes off at t = 4 (an event): the phase after it sees 3 robots and 3 estimators."""
    t = np.arange(0.0, 8.0, 0.5)
    base = square_truth(t, (0.0, 0.0), 0.5)
    active = np.ones((t.size, 4), dtype=bool)
    active[t >= 4.0, 3] = False
    truth = GroundTruth(t=base.t, ids=base.ids, x=base.x, y=base.y, theta=base.theta, active=active)
    f4 = square_f((0.0, 0.0), 0.5)
    refs = mt.reference_points(truth, h=H)
    f3 = np.mean(np.stack([refs[-1, :3, 0], refs[-1, :3, 1], refs[-1, :3, 0] ** 2,
                           refs[-1, :3, 0] * refs[-1, :3, 1], refs[-1, :3, 1] ** 2], axis=1), axis=0)
    goals = Goals(t=np.array([0.0]), f_star=f4[None])
    est_t, est_id, est_f = [], [], []
    for tk in t:
        for i in range(4):
            if i == 3 and tk >= 4.0:
                continue  # a switched-off robot stops talking; its last estimate is stale
            est_t.append(tk)
            est_id.append(i)
            est_f.append(f4 if tk < 4.0 else f3 + 0.001 * i)
    est = Estimates(t=np.array(est_t), ids=np.array(est_id), f_hat=np.array(est_f))
    radio = Counters(t=np.array([0.0, 2.0, 4.0, 6.0]), values={"sent": np.array([0.0, 10, 20, 30]),
                                                                 "delivered": np.array([0.0, 9, 18, 25])})
    contacts = Counters(t=np.array([1.0, 5.0, 7.0]), values={"contacts": np.array([1.0, 1.0, 4.0])})
    a, b = mt.phase_summaries(truth, goals, estimates=est, radio=radio, contacts=contacts,
                              events=[Event(4.0, "off 3")], h=H)
    assert (a.n_active, b.n_active, a.n_estimators, b.n_estimators) == (4, 3, 4, 3)
    assert b.labels == ("off 3",)
    assert a.final_error == pytest.approx(0.0, abs=1e-12) and a.settle_time == 0.0
    want_e = np.linalg.norm(f3 - f4) / np.linalg.norm(f4)
    assert b.final_error == pytest.approx(want_e, rel=1e-9) and want_e > 0.02 and b.settle_time is None
    assert b.estimate_spread == pytest.approx(0.002 * math.sqrt(5), rel=1e-9)
    assert b.estimate_max_rel_error == pytest.approx(0.002 * math.sqrt(5) / np.linalg.norm(f3), rel=1e-9)
    assert a.radio == {"sent": 20.0, "delivered": 18.0} and b.radio == {"sent": 10.0, "delivered": 7.0}
    assert (a.contacts, b.contacts) == (1.0, 3.0)


def test_min_separation_of_approaching_robots():
    t = np.arange(0.0, 10.0, 0.5)
    K = t.size
    poses = np.zeros((K, 3, 3))
    poses[:, 0, 0] = -1.0 + 0.1 * t
    poses[:, 1, 0] = 1.0 - 0.1 * t
    poses[:, 2, :2] = [5.0, 5.0]
    truth = GroundTruth.from_dense(t, poses, ids=[4, 7, 9])
    sep = mt.min_separation(truth)
    assert sep == mt.Separation(pytest.approx(0.1), 9.5, (4, 7))
    early = mt.min_separation(truth, start=0.0, end=2.0, closed=False)
    assert early.t == 1.5 and early.distance == pytest.approx(2.0 - 0.3)
    one = GroundTruth.from_dense(t, poses[:, :1])
    assert mt.min_separation(one) is None


def test_counters():
    c = Counters(t=np.array([1.0, 2.0, 4.0]), values={"n": np.array([3.0, 5.0, 9.0])})
    assert c.at(0.5) == {"n": 0.0} and c.at(2.0) == {"n": 5.0} and c.at(3.9) == {"n": 5.0}
    assert c.increase(1.5, 10.0) == {"n": 6.0} and c.last() == {"n": 9.0}


def test_metrics_dict_is_json_ready():
    t = np.arange(0.0, 4.0, 0.5)
    truth = square_truth(t, (0.5, 0.5), 0.25)
    goals = Goals(t=np.array([1.0]), f_star=square_f((0.5, 0.5), 0.25)[None], goal_id=np.array([7]))
    d = mt.metrics_dict(truth, goals, contacts=3, events=[Event(2.0, "radio")], h=H)
    text = json.dumps(d, allow_nan=False)
    back = json.loads(text)
    assert back["run"]["contacts"] == 3.0 and back["run"]["final_error"] == pytest.approx(0.0, abs=1e-12)
    assert [p["labels"] for p in back["phases"]] == [["goal"], ["radio"]]
    assert back["phases"][0]["goal_id"] == 7 and back["phases"][0]["settle_time"] == 1.0
    assert back["phases"][0]["estimate_spread"] is None and back["phases"][0]["contacts"] is None
    assert back["events"] == [{"t": 2.0, "label": "radio"}]
    refs_x, refs_y = truth.x[:, :, None] - truth.x[:, None, :], truth.y[:, :, None] - truth.y[:, None, :]
    d_all = np.hypot(refs_x, refs_y)[:, ~np.eye(4, dtype=bool)]
    assert back["run"]["min_separation"]["distance"] == pytest.approx(d_all.min(), rel=1e-12)
    assert mt.json_ready([np.float64("nan"), np.int32(3), np.bool_(True), (1.5, math.inf)]) == [
        None, 3, True, [1.5, None]]
    # without goals: no phases, no error
    d0 = mt.metrics_dict(truth, None)
    assert d0["phases"] == [] and d0["run"]["final_error"] is None


def test_input_validation():
    with pytest.raises(MetricsError, match="non-decreasing"):
        Goals(t=np.array([1.0, 0.0]), f_star=np.ones((2, 5)))
    with pytest.raises(CoreValueError, match="f_star: expected shape"):
        Goals(t=np.array([1.0]), f_star=np.ones((1, 4)))
    with pytest.raises(MetricsError, match="nonzero"):
        Goals(t=np.array([1.0]), f_star=np.zeros((1, 5)))
    with pytest.raises(MetricsError, match="active"):
        GroundTruth(t=np.array([0.0]), ids=np.array([1]), x=np.array([[np.nan]]), y=np.array([[np.nan]]),
                    theta=np.array([[np.nan]]), active=np.array([[True]]))
    with pytest.raises(MetricsError, match="distinct"):
        GroundTruth.from_dense([0.0], np.zeros((1, 2, 3)), ids=[3, 3])
    with pytest.raises(MetricsError, match="y: expected finite values exactly where x"):
        GroundTruth(t=np.array([0.0]), ids=np.array([1]), x=np.array([[0.0]]), y=np.array([[np.nan]]),
                    theta=np.array([[0.0]]), active=np.array([[False]]))
    with pytest.raises(MetricsError, match="ids: expected integers"):
        Estimates(t=np.array([0.0]), ids=np.array([0.5]), f_hat=np.ones((1, 5)))
    with pytest.raises(ValueError, match="tol"):
        mt.settle_time([0.0], [0.0], tol=-1.0)


def test_merge_window_joins_a_goal_event_with_its_goal_message():
    goals = Goals(t=np.array([0.0, 10.2]), f_star=np.array([[1.0, 0, 0, 0, 0], [2.0, 0, 0, 0, 0]]))
    events = [Event(10.0, "goal"), Event(10.5, "off"), Event(15.0, "radio")]
    split = mt.phases(goals, end=20.0, events=events)
    assert [p.start for p in split] == [0.0, 10.0, 10.2, 10.5, 15.0]
    merged = mt.phases(goals, end=20.0, events=events, merge_window=1.0)
    # the cluster {10.0 event, 10.2 goal message, 10.5 event} starts at the goal change
    assert [(p.start, p.end, p.f_star[0], p.labels) for p in merged] == [
        (0.0, 10.2, 1.0, ("goal",)), (10.2, 15.0, 2.0, ("goal", "off")), (15.0, 20.0, 2.0, ("radio",))]


def test_point_robots_use_their_centres():
    t = np.array([0.0])
    poses = np.array([[[1.0, 2.0, 0.5], [3.0, 4.0, -1.0]]])
    truth = GroundTruth.from_dense(t, poses)
    np.testing.assert_allclose(mt.true_statistics(truth, h=0.0)[0], [2.0, 3.0, 5.0, 7.0, 10.0])
    with pytest.raises(ValueError, match="h"):
        mt.true_statistics(truth, h=-0.1)


def test_goal_error_in_the_scenario_length_unit():
    """e in mm weighs the second moments (1e5 mm^2) over the centroid (1e2 mm); hand-computed."""
    t = np.array([0.0, 1.0])
    truth = square_truth(t, (0.15, 0.3), 0.3)  # centroid 50 mm off the goal's in x
    f_star = square_f((0.1, 0.3), 0.3)
    goals = Goals(t=np.array([0.0]), f_star=f_star[None])
    f = square_f((0.15, 0.3), 0.3)
    mm = np.array([1e3, 1e3, 1e6, 1e6, 1e6])
    want_mm = np.linalg.norm((f - f_star) * mm) / np.linalg.norm(f_star * mm)
    want_si = np.linalg.norm(f - f_star) / np.linalg.norm(f_star)
    np.testing.assert_allclose(mt.goal_error(truth, goals, length_scale=1e-3), want_mm, rtol=1e-9)
    np.testing.assert_allclose(mt.goal_error(truth, goals), want_si, rtol=1e-9)
    assert want_mm < want_si
    ph = mt.phase_summaries(truth, goals, length_scale=1e-3)[0]
    assert ph.final_error == pytest.approx(want_mm, rel=1e-9)
    assert ph.final_error_si == pytest.approx(want_si, rel=1e-9)
    assert ph.final_centroid_error == pytest.approx(0.05, rel=1e-9)
    d = mt.metrics_dict(truth, goals, length_scale=1e-3)
    assert d["error_length_scale"] == 1e-3 and d["phases"][0]["final_error_si"] == pytest.approx(want_si)
    np.testing.assert_allclose(mt.in_units(f_star, 1e-3), f_star * mm)
    with pytest.raises(CoreValueError, match="length_scale"):
        mt.in_units(f_star, 0.0)


@pytest.mark.parametrize("seed", range(4))
def test_formation_errors_against_numpys_covariance_of_the_points(seed):
    rng = np.random.default_rng(seed)
    pts = rng.normal(size=(8, 2)) @ np.array([[0.3, 0.1], [0.0, 0.15]]) + rng.uniform(-0.5, 0.5, 2)
    goal_pts = rng.normal(size=(8, 2)) @ np.array([[0.35, 0.0], [0.05, 0.2]]) + rng.uniform(-0.5, 0.5, 2)

    def stats(p):
        return np.array([p[:, 0].mean(), p[:, 1].mean(), (p[:, 0] ** 2).mean(), (p[:, 0] * p[:, 1]).mean(),
                         (p[:, 1] ** 2).mean()])

    cen, cov = mt.formation_errors(stats(pts), stats(goal_pts))
    c, c_star = np.cov(pts.T, bias=True), np.cov(goal_pts.T, bias=True)
    assert cen == pytest.approx(float(np.linalg.norm(pts.mean(0) - goal_pts.mean(0))), rel=1e-12)
    assert cov == pytest.approx(float(np.linalg.norm(c - c_star, "fro") / np.linalg.norm(c_star, "fro")), rel=1e-10)
    # the covariance error is unit-free, the centroid error scales with the unit
    mm = np.array([1e3, 1e3, 1e6, 1e6, 1e6])
    cen_mm, cov_mm = mt.formation_errors(stats(pts) * mm, stats(goal_pts) * mm)
    assert cen_mm == pytest.approx(1e3 * cen, rel=1e-12) and cov_mm == pytest.approx(cov, rel=1e-9)


def test_formation_errors_edge_cases():
    f = square_f((0.1, 0.2), 0.3)
    assert mt.formation_errors(f, f) == (0.0, 0.0)
    # a goal with every robot at one point has no relative covariance error
    cen, cov = mt.formation_errors(f, square_f((0.1, 0.2), 0.0))
    assert cen == 0.0 and math.isnan(cov)
    # a translated copy: only the centroid is off (the raw second moments differ too)
    cen, cov = mt.formation_errors(square_f((0.4, -0.2), 0.3), f)
    assert cen == pytest.approx(math.hypot(0.3, 0.4), rel=1e-12) and cov == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(CoreValueError, match=r"f: expected shape \(5\), got \(4,\)"):
        mt.formation_errors(np.zeros(4), f)


def test_phase_summary_reports_centroid_and_covariance_errors():
    """Final errors against numpy's covariance of the reference points, also in the JSON."""
    t = np.array([0.0, 1.0, 2.0])
    truth = square_truth(t, (0.15, 0.3), np.array([0.5, 0.4, 0.35]), theta=(0.2, 1.0, -2.0, 2.5))
    f_star = square_f((0.1, 0.3), 0.3)
    goals = Goals(t=np.array([0.0]), f_star=f_star[None])
    refs = mt.reference_points(truth, h=H)[-1]
    c = np.cov(refs.T, bias=True)
    want = np.linalg.norm(c - 0.09 * np.eye(2)) / np.linalg.norm(0.09 * np.eye(2))
    assert want == pytest.approx((0.35**2 - 0.09) / 0.09, rel=1e-9)  # the square's covariance is half^2 I
    ph = mt.phase_summaries(truth, goals, length_scale=1e-3)[0]
    assert ph.final_covariance_error == pytest.approx(want, rel=1e-9)
    assert ph.final_centroid_error == pytest.approx(np.linalg.norm(refs.mean(0) - [0.1, 0.3]), rel=1e-9)
    d = mt.metrics_dict(truth, goals, length_scale=1e-3)
    assert d["phases"][0]["final_covariance_error"] == pytest.approx(want, rel=1e-9)
    assert d["phases"][0]["final_centroid_error"] == pytest.approx(0.05, rel=1e-9)
