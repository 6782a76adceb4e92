"""tools.analyze on a synthetic bag: metrics.json against values computed here, independently."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from geometry_msgs.msg import PoseWithCovarianceStamped  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from std_msgs.msg import UInt32  # noqa: E402

from swarm_msgs.msg import AgentEstimate, FormationGoal, RadioStats, SwarmState  # noqa: E402
from swarm_sim_pkg import bagio  # noqa: E402
from swarm_sim_pkg.core.metrics import Event  # noqa: E402
from swarm_sim_pkg.tools import analyze as an  # noqa: E402

H = 0.035
DT = 0.1
TAU = 1.7
C = np.array([0.4, -0.2])
S0, S1, S2 = 0.6, 0.25, 0.35
T_GOAL1, T_GOAL2, T_OFF, T_END = 0.5, 12.05, 20.0, 30.0
THETA = np.array([0.4, 2.2, -1.9, 3.0])
SQUARE = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
# after robot 3 is off, robots 0..2 form an equilateral triangle of circumradius S2 sqrt(2) about C:
# the same mean and second moments as the square of half-side S2 (covariance rho^2 / 2 I)
TRIANGLE = C + S2 * math.sqrt(2.0) * np.array([[math.cos(a), math.sin(a)] for a in (0.3, 0.3 + 2.0944, 0.3 + 4.1888)])
DELTA = np.array([1.0, -1.0, 0.5, 0.0, 2.0]) * 1e-3
EVENTS = [{"t": 12.0, "kind": "goal", "label": ""}, {"t": T_OFF, "kind": "robots_off", "label": "robot 3 off"}]


def phi(p):
    x, y = p[..., 0], p[..., 1]
    return np.stack([x, y, x * x, x * y, y * y], axis=-1)


def fsq(half):
    return np.array([C[0], C[1], C[0] ** 2 + half**2, C[0] * C[1], C[1] ** 2 + half**2])


def scenario():
    """Reference points (K x 4 x 2), active (K x 4), times (K,)."""
    t = np.round(np.arange(0.0, T_END + DT / 2, DT), 10)
    refs = np.zeros((t.size, 4, 2))
    s_12 = S1 + (S0 - S1) * math.exp(-12.0 / TAU)
    for k, tk in enumerate(t):
        s = S1 + (S0 - S1) * math.exp(-tk / TAU) if tk < 12.0 else S2 + (s_12 - S2) * math.exp(-(tk - 12.0) / TAU)
        refs[k] = C + s * SQUARE
    at_off = refs[np.searchsorted(t, T_OFF)].copy()
    for k in np.nonzero(t >= T_OFF)[0]:
        w = math.exp(-(t[k] - T_OFF) / TAU)
        refs[k, :3] = TRIANGLE + (at_off[:3] - TRIANGLE) * w
        refs[k, 3] = at_off[3]
    active = np.ones((t.size, 4), dtype=bool)
    active[t >= T_OFF, 3] = False
    return t, refs, active


def centres(refs):
    return refs - H * np.stack([np.cos(THETA), np.sin(THETA)], axis=-1)[None]


def ns(t):
    return round(t * 1e9)


def lag(k):
    """The recorder's receive delay (s) of message k: it lags the publishers' stamps under load."""
    return 0.05 + 0.03 * ((k * 37) % 11)


def write_bag(path, with_contacts=True):
    t, refs, active = scenario()
    cen = centres(refs)
    f_true = np.array([phi(refs[k, active[k]]).mean(axis=0) for k in range(t.size)])
    with bagio.BagWriter(path) as w:
        w.add_topic("/sim/ground_truth", "swarm_msgs/msg/SwarmState")
        w.add_topic("/swarm/goal", "swarm_msgs/msg/FormationGoal")
        w.add_topic("/radio/stats", "swarm_msgs/msg/RadioStats")
        for i in range(4):
            w.add_topic(f"/epuck_{i}/estimate", "swarm_msgs/msg/AgentEstimate")
        if with_contacts:
            w.add_topic("/sim/contacts", "std_msgs/msg/UInt32")
        for gid, (tg, half) in enumerate([(T_GOAL1, S1), (T_GOAL2, S2)], start=1):
            g = FormationGoal()
            g.header.stamp.sec, g.header.stamp.nanosec = divmod(ns(tg), 10**9)
            g.f_star, g.gamma_diag, g.lambda_diag, g.goal_id = list(fsq(half)), [8.0, 8.0, 1e4, 1e4, 1e4], [], gid
            w.write("/swarm/goal", ns(tg + lag(gid)), serialize_message(g))
        for k, tk in enumerate(t):
            m = SwarmState()
            m.header.stamp.sec, m.header.stamp.nanosec = divmod(ns(tk), 10**9)
            m.ids, m.active = [0, 1, 2, 3], [bool(a) for a in active[k]]
            m.x, m.y, m.theta = list(cen[k, :, 0]), list(cen[k, :, 1]), list(THETA)
            w.write("/sim/ground_truth", ns(tk + lag(k)), serialize_message(m))
            if k % 4 == 1:  # estimates 10 ms after the truth sample, every 0.4 s
                for i in range(4):
                    if not active[k, i]:
                        continue
                    e = AgentEstimate()
                    e.header.stamp.sec, e.header.stamp.nanosec = divmod(ns(tk + 0.01), 10**9)
                    e.id, e.f_hat = i, list(f_true[k] + (i + 1) * DELTA)
                    w.write(f"/epuck_{i}/estimate", ns(tk + 0.01 + lag(k + i)), serialize_message(e))
            if k % 10 == 0:
                st = RadioStats()
                st.header.stamp.sec, st.header.stamp.nanosec = divmod(ns(tk + 0.02), 10**9)
                st.sent, st.delivered = 12 * k // 10, 11 * k // 10
                st.dropped_loss, st.dropped_range, st.dropped_invalid = k // 10, 0, 0
                w.write("/radio/stats", ns(tk + 0.02 + lag(k)), serialize_message(st))
                if with_contacts:
                    c = UInt32()
                    c.data = 0 if tk < 5 else (2 if tk < 21 else 3)
                    w.write("/sim/contacts", ns(tk + 0.03), serialize_message(c))
    return t, refs, active, cen, f_true


def expected_phases(t, refs, active, f_true):
    """Phase metrics computed here, directly from the construction."""
    bounds = [(T_GOAL1, T_GOAL2, fsq(S1)), (T_GOAL2, T_OFF, fsq(S2)), (T_OFF, T_END, fsq(S2))]
    out = []
    for idx, (a, b, fstar) in enumerate(bounds):
        last = idx == len(bounds) - 1
        ks = [k for k in range(t.size) if t[k] >= a and (t[k] <= b if last else t[k] < b)]
        e = [float(np.linalg.norm(f_true[k] - fstar) / np.linalg.norm(fstar)) for k in ks]
        settle = None
        if e[-1] <= 0.02:
            j = len(e) - 1
            while j > 0 and e[j - 1] <= 0.02:
                j -= 1
            settle = float(t[ks[j]])
        # the agents' last estimates in the phase: sample index of the last k % 4 == 1 with t + 0.01 in it
        agents = [i for i in range(4) if active[ks[-1], i]]
        k_est = max(k for k in range(t.size) if k % 4 == 1 and a <= t[k] + 0.01 and
                    (t[k] + 0.01 <= b if last else t[k] + 0.01 < b))
        spread = (max(agents) - min(agents)) * np.linalg.norm(DELTA)
        rel = max((i + 1) * np.linalg.norm(DELTA) for i in agents) / np.linalg.norm(f_true[k_est])
        out.append({"t_start": a, "t_end": b, "final_error": e[-1], "settle": settle, "max_error": max(e),
                    "n_active": len(agents), "spread": spread, "rel": rel, "samples": len(ks)})
    return out


def radio_at(tq):
    k = max(k for k in range(0, 301, 10) if k * DT + 0.02 <= tq + 1e-12)
    return {"sent": 12 * k // 10, "delivered": 11 * k // 10, "dropped_loss": k // 10}


@pytest.fixture(scope="module")
def analysed(tmp_path_factory):
    root = tmp_path_factory.mktemp("analyze")
    built = write_bag(root / "bag")
    res = an.analyze(root / "bag", root / "out", events=EVENTS, h=H,
                     run_info={"scenario": "unit_square", "achieved_rtf": 3.5})
    return root, built, res


def test_phases_match_independent_values(analysed):
    _, (t, refs, active, _, f_true), res = analysed
    want = expected_phases(t, refs, active, f_true)
    got = res["phases"]
    assert len(got) == 3
    assert [p["labels"] for p in got] == [["goal"], ["goal"], ["robot 3 off"]]
    assert [p["goal_id"] for p in got] == [1, 2, 2]
    for g, w in zip(got, want, strict=True):
        assert g["t_start"] == pytest.approx(w["t_start"]) and g["t_end"] == pytest.approx(w["t_end"])
        assert g["samples"] == w["samples"] and g["n_active"] == w["n_active"]
        assert g["final_error"] == pytest.approx(w["final_error"], rel=1e-9, abs=1e-12)
        assert g["max_error"] == pytest.approx(w["max_error"], rel=1e-9)
        if w["settle"] is None:
            assert g["settle_time"] is None
        else:
            assert g["settle_time"] == pytest.approx(w["settle"], abs=1e-9)
            assert g["time_to_settle"] == pytest.approx(w["settle"] - w["t_start"], abs=1e-9)
        assert g["n_estimators"] == w["n_active"]
        assert g["estimate_spread"] == pytest.approx(w["spread"], rel=1e-6)
        assert g["estimate_max_rel_error"] == pytest.approx(w["rel"], rel=1e-6)
    # every phase of this construction converges: settled, and well inside 2 % at its end
    assert all(w["settle"] is not None for w in want) and all(w["final_error"] < 0.005 for w in want)
    np.testing.assert_allclose(got[1]["f_star"], fsq(S2), rtol=1e-12)


def test_run_level_numbers(analysed):
    _, (t, _, _, cen, _), res = analysed
    run = res["run"]
    d = np.hypot(cen[:, :, None, 0] - cen[:, None, :, 0], cen[:, :, None, 1] - cen[:, None, :, 1])
    d[:, np.arange(4), np.arange(4)] = np.inf
    k, i, j = np.unravel_index(np.argmin(d), d.shape)
    assert run["min_separation"]["distance"] == pytest.approx(d[k, i, j], rel=1e-9)
    assert run["min_separation"]["t"] == pytest.approx(t[k])
    assert sorted(run["min_separation"]["ids"]) == sorted([int(i), int(j)])
    assert run["contacts"] == 3.0 and run["robots"] == [0, 1, 2, 3] and run["n_active_final"] == 3
    assert run["radio"] == {"sent": 360.0, "delivered": 330.0, "dropped_loss": 30.0, "dropped_range": 0.0,
                            "dropped_invalid": 0.0}
    assert run["achieved_rtf"] == 3.5 and res["run_info"]["scenario"] == "unit_square"
    assert run["truth_source"] == "ground_truth"
    assert run["final_error"] == pytest.approx(res["phases"][-1]["final_error"])
    assert run["estimate_messages"] == sum(4 if k < T_OFF - 0.01 else 3 for k in t[1::4])
    # per-phase counters: value at the end minus value at the start
    for p in res["phases"]:
        a, b = radio_at(p["t_start"]), radio_at(p["t_end"])
        assert {k: p["radio"][k] for k in a} == {k: float(b[k] - a[k]) for k in a}
    assert [p["contacts"] for p in res["phases"]] == [2.0, 0.0, 1.0]
    bag = res["bag"]
    assert bag["t0_ns"] == 0 and bag["goal_messages"] == 2
    assert bag["topics"]["/sim/ground_truth"] == {"type": "swarm_msgs/msg/SwarmState", "count": t.size}


def test_files_written(analysed):
    root, _, res = analysed
    on_disk = json.loads((root / "out" / "metrics.json").read_text())
    assert on_disk == json.loads(json.dumps(res))
    assert res["plots"] == ["goal_error.png", "statistics.png", "trajectories.png"]  # not a fig5 scenario
    for name in res["plots"]:
        data = (root / "out" / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_cli_with_events_file_and_no_contacts(tmp_path, capsys):
    write_bag(tmp_path / "bag", with_contacts=False)
    (tmp_path / "events.json").write_text(json.dumps({"events": EVENTS}))
    rc = an.main([str(tmp_path / "bag"), "--out", str(tmp_path / "out"), "--events", str(tmp_path / "events.json"),
                  "--fig5", "--no-plots"])
    assert rc == 0
    printed = capsys.readouterr().out
    assert "phase 2 [20.0, 30.0] s (robot 3 off)" in printed and printed.strip().endswith("metrics.json")
    assert "centroid 0 mm off, covariance 1.07 % off" in printed  # phase 2's, from the test above
    assert printed.count("(in SI, metres)") == 3  # e depends on its unit: every phase line says which
    rc = an.main([str(tmp_path / "bag"), "--out", str(tmp_path / "mm"), "--no-plots", "--length-scale", "0.001"])
    assert rc == 0 and "(in units of 0.001 m)" in capsys.readouterr().out
    res = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert res["run"]["contacts"] is None and all(p["contacts"] is None for p in res["phases"])
    assert res["plots"] == [] and len(res["phases"]) == 3
    # without the events only the goal messages split the run
    res2 = an.analyze(tmp_path / "bag", tmp_path / "out2", h=H, make_plots=False)
    assert [p["t_start"] for p in res2["phases"]] == [pytest.approx(T_GOAL1), pytest.approx(T_GOAL2)]


def test_errors(tmp_path):
    with bagio.BagWriter(tmp_path / "empty") as w:
        w.add_topic("/swarm/goal", "swarm_msgs/msg/FormationGoal")
    with pytest.raises(an.AnalyzeError, match=r"/sim/ground_truth or /epuck_<k>/camera_pose .* found neither"):
        an.analyze(tmp_path / "empty", tmp_path / "out")
    with pytest.raises(an.AnalyzeError, match=r"events\[0\]"):
        an.load_events([{"label": "no time"}])
    with pytest.raises(an.AnalyzeError, match="JSON"):
        an.load_events("not json")
    assert an.load_events('[1.5, {"t": 2, "kind": "radio"}]') == [Event(1.5), Event(2.0, "radio")]


def test_phases_carry_centroid_and_covariance_errors(analysed):
    """metrics.json's per-phase centroid (m) and relative covariance errors, from numpy here."""
    _, (t, refs, active, _, _), res = analysed
    for ph, f_star in zip(res["phases"], [fsq(S1), fsq(S2), fsq(S2)], strict=True):
        last = ph["t_end"] == res["phases"][-1]["t_end"]
        k = max(k for k in range(t.size) if t[k] <= ph["t_end"] and (last or t[k] < ph["t_end"]))
        pts = refs[k, active[k]]
        c_star = np.array([[f_star[2] - C[0] ** 2, f_star[3] - C[0] * C[1]],
                           [f_star[3] - C[0] * C[1], f_star[4] - C[1] ** 2]])
        want_cov = np.linalg.norm(np.cov(pts.T, bias=True) - c_star) / np.linalg.norm(c_star)
        assert ph["final_centroid_error"] == pytest.approx(np.linalg.norm(pts.mean(0) - C), rel=1e-6, abs=1e-12)
        assert ph["final_covariance_error"] == pytest.approx(want_cov, rel=1e-6)
    # every phase of the construction ends near its goal's covariance (within 2 %), not at it
    assert all(0.0 < ph["final_covariance_error"] < 0.02 for ph in res["phases"])


def test_a_bag_with_camera_poses_only(tmp_path):
    """Real e-pucks: no /sim/ground_truth; the true poses are the camera's (1 Hz, held between frames)."""
    corners = C + S1 * SQUARE
    with bagio.BagWriter(tmp_path / "bag") as w:
        w.add_topic("/swarm/goal", "swarm_msgs/msg/FormationGoal")
        g = FormationGoal()
        g.f_star, g.gamma_diag, g.lambda_diag, g.goal_id = list(fsq(S1)), [8.0] * 5, [], 1
        w.write("/swarm/goal", ns(0.5), serialize_message(g))
        for i in range(4):
            w.add_topic(f"/epuck_{i}/camera_pose", "geometry_msgs/msg/PoseWithCovarianceStamped")
        for k in range(11):  # frames at 0..10 s; robot 3 is last seen at 5 s, 5 s before the end
            for i in range(4 if k <= 5 else 3):
                m = PoseWithCovarianceStamped()
                m.header.stamp.sec, m.header.frame_id = k, "world"
                m.pose.pose.position.x, m.pose.pose.position.y = corners[i]
                m.pose.pose.orientation.w = 1.0
                w.write(f"/epuck_{i}/camera_pose", ns(k + 0.05), serialize_message(m))
    res = an.analyze(tmp_path / "bag", tmp_path / "out", h=0.0, make_plots=False)
    run = res["run"]
    assert run["truth_source"] == "camera_pose"
    assert run["robots"] == [0, 1, 2, 3] and run["n_active_final"] == 3
    f3 = phi(corners[:3]).mean(axis=0)  # the three robots still seen at the end
    assert run["final_error"] == pytest.approx(np.linalg.norm(f3 - fsq(S1)) / np.linalg.norm(fsq(S1)), rel=1e-9)
    assert res["bag"]["topics"]["/epuck_3/camera_pose"] == {"type": "geometry_msgs/msg/PoseWithCovarianceStamped",
                                                           "count": 6}
    assert json.loads((tmp_path / "out" / "metrics.json").read_text())["run"]["truth_source"] == "camera_pose"


# -- connectivity: no goal, lambda2 estimate blocks, /radio/state with a range change ----------------
CONN_R, CONN_EPS, CONN_FLOOR = 1.0, 0.01, 0.05
CONN_END = 12.0
RANGE_CUT_T, RANGE_CUT = 4.0, 0.9


def conn_refs(tk):
    """Reference points: 0, 1, 2 fixed; 3 moves away from 1 (0.405 m beyond 0.6 m) at 0.1 m/s until 7 s, then
    back. With the radio's 0.9 m from 4 s on it is out of range from 4.95 s (its 1 m radius alone: 5.95 s)
    until 9.05 s."""
    x3 = 1.005 + 0.1 * min(tk, 7.0) - 0.1 * max(tk - 7.0, 0.0)
    return np.array([[0.0, 0.0], [0.6, 0.0], [0.3, 0.5], [x3, 0.0]])


def conn_lambda2(tk):
    """The true lambda_2 at a ground-truth sample, from hand-built weights (headings 0: centres = refs - h x,
    so centre distances are the reference points')."""
    p = conn_refs(tk)
    rng = 2.0 if tk < RANGE_CUT_T else RANGE_CUT
    sigma2 = -(CONN_R**2) / (2.0 * math.log(CONN_EPS))
    a = np.zeros((4, 4))
    for i in range(4):
        for j in range(4):
            d = float(np.linalg.norm(p[i] - p[j]))
            if i != j and d <= min(CONN_R, rng):
                a[i, j] = math.exp(-d * d / (2.0 * sigma2))
    return float(np.linalg.eigvalsh(np.diag(a.sum(axis=1)) - a)[1])


def write_conn_bag(path, with_radio=True):
    from swarm_msgs.msg import RadioConfig

    t = np.round(np.arange(0.0, CONN_END + DT / 2, DT), 10)
    lam = np.array([conn_lambda2(tk) for tk in t])
    t_est = np.round(0.05 + DT * np.arange(t.size - 1), 10)
    held = lam[np.floor(t_est / DT + 1e-9).astype(int)]  # the last ground-truth sample at or before
    est = held[:, None] * (1.0 + 0.3 * np.exp(-t_est / 2.0))[:, None] * (1.0 + 0.001 * np.arange(4))[None]
    with bagio.BagWriter(path) as w:
        w.add_topic("/sim/ground_truth", "swarm_msgs/msg/SwarmState")
        if with_radio:
            w.add_topic("/radio/state", "swarm_msgs/msg/RadioConfig")
        for i in range(4):
            w.add_topic(f"/epuck_{i}/estimate", "swarm_msgs/msg/AgentEstimate")
        # the start state, stamped 0 and received late (latched); the range cut at 4 s
        states = [(0.0, 0.3, 2.0), (RANGE_CUT_T, RANGE_CUT_T + 0.02, RANGE_CUT)] if with_radio else []
        for stamp, recv, rng in states:
            st = RadioConfig()
            st.header.stamp.sec, st.header.stamp.nanosec = divmod(ns(stamp), 10**9)
            st.range_m, st.loss_prob, st.latency_s, st.jitter_s = rng, 0.2, 0.0, 0.0
            w.write("/radio/state", ns(recv), serialize_message(st))
        for k, tk in enumerate(t):
            m = SwarmState()
            m.header.stamp.sec, m.header.stamp.nanosec = divmod(ns(tk), 10**9)
            c = conn_refs(tk) - np.array([H, 0.0])
            m.ids, m.active = [0, 1, 2, 3], [True] * 4
            m.x, m.y, m.theta = list(c[:, 0]), list(c[:, 1]), [0.0] * 4
            w.write("/sim/ground_truth", ns(tk + lag(k)), serialize_message(m))
        for k, te in enumerate(t_est):
            for i in range(4):
                e = AgentEstimate()
                e.header.stamp.sec, e.header.stamp.nanosec = divmod(ns(te), 10**9)
                e.id = i  # no formation task: no f_hat
                e.layout_names = ["lambda2", "lambda2_ratio", "conn_x", "rx_latency_p50_p99"]
                e.layout_sizes = [1, 1, 1, 2]
                e.data = [float(est[k, i]), math.nan, 0.1 * i, 0.01, 0.02]
                w.write(f"/epuck_{i}/estimate", ns(te + lag(k + i)), serialize_message(e))
    return t, lam, t_est, est, held


@pytest.fixture(scope="module")
def conn_analysed(tmp_path_factory):
    root = tmp_path_factory.mktemp("conn")
    built = write_conn_bag(root / "bag")
    res = an.analyze(root / "bag", root / "out", h=H, run_info={"scenario": "conn_unit"},
                     connectivity={"radius": CONN_R, "epsilon": CONN_EPS, "floor": CONN_FLOOR, "tolerance": 0.05})
    return root, built, res


def test_connectivity_without_a_goal_end_to_end(conn_analysed):
    root, (t, lam, t_est, est, held), res = conn_analysed
    # no goal: no phases, said so, and no exception
    assert res["run"]["has_goal"] is False and res["phases"] == [] and res["run"]["final_error"] is None
    assert res["bag"]["goal_messages"] == 0 and res["bag"]["radio_states"] == 2
    assert res["bag"]["estimate_blocks"] == ["conn_x", "lambda2", "lambda2_ratio", "rx_latency_p50_p99"]
    assert res["bag"]["skipped_estimates"] == 0 and res["run"]["estimate_messages"] == 0  # no f_hat: no formation
    c = res["connectivity"]
    assert c["config_source"] == {"radius": "given", "epsilon": "given", "floor": "given", "tolerance": "given"}
    assert (c["radius"], c["epsilon"], c["floor"], c["tolerance"]) == (CONN_R, CONN_EPS, CONN_FLOOR, 0.05)
    assert [(r["t"], r["range_m"]) for r in c["radio_states"]] == [(0.0, 2.0), (RANGE_CUT_T, RANGE_CUT)]
    # the true lambda_2 over the run, against the hand-built weights
    connected = lam > 1e-9
    assert not connected[(t >= 5.0) & (t < 9.1)].any() and connected[(t < 4.95) | (t > 9.05)].all()
    k_min = int(np.argmin(lam))
    assert c["lambda2_min"] == 0.0 and c["lambda2_min_t"] == pytest.approx(t[k_min]) and t[k_min] == 5.0
    assert c["lambda2_final"] == pytest.approx(lam[-1], rel=1e-9) and c["lambda2_final_t"] == pytest.approx(CONN_END)
    assert c["lambda2_max"] == pytest.approx(lam.max(), rel=1e-9)
    # the range cut makes the disconnection come at 5.0 s, not at 6.0 s; the graph is whole again at 9.1 s
    assert c["ever_disconnected"] is True and c["first_disconnected_t"] == pytest.approx(5.0)
    assert c["disconnected_intervals"] == [[pytest.approx(5.0), pytest.approx(9.1)]]
    assert c["disconnected_time"] == pytest.approx(4.1)
    above = lam > CONN_FLOOR
    want_frac = float(np.sum(np.diff(t)[above[:-1]]) / (t[-1] - t[0]))
    assert c["fraction_above_floor"] == pytest.approx(want_frac, rel=1e-9) and 0.5 < want_frac < 0.66
    assert c["above_floor_whole_run"] is False
    assert c["first_below_floor_t"] == pytest.approx(t[np.nonzero(~above)[0][0]])
    # every agent: compared with the last ground-truth sample at or before its estimate
    assert c["truth_at_estimate"] == "last ground-truth sample at or before the estimate's time"
    assert [a["id"] for a in c["agents"]] == [0, 1, 2, 3]
    for i, a in enumerate(c["agents"]):
        assert a["estimates"] == t_est.size and a["final_t"] == pytest.approx(t_est[-1])
        assert a["final_estimate"] == pytest.approx(est[-1, i], rel=1e-12)
        assert a["final_true"] == pytest.approx(held[-1], rel=1e-9)
        rel = abs(est[-1, i] - held[-1]) / held[-1]
        assert a["final_rel_error"] == pytest.approx(rel, rel=1e-6)
        # within 5 % once the graph is whole again: the first estimate after 9.1 s (0.3 e^(-t/2) is small)
        assert a["within_t"] == pytest.approx(9.15)
        assert a["final_ratio_estimate"] is None  # NaN
    w = c["worst"]
    assert w["within_t"] == pytest.approx(9.15) and w["never_within"] == []
    assert w["final_rel_error_agent"] == 3 and w["final_rel_error"] == pytest.approx(
        abs(est[-1, 3] - held[-1]) / held[-1], rel=1e-6)
    # the plots: connectivity next to the others, trajectories still drawn, no goal error without a goal
    assert res["plots"] == ["connectivity.png", "statistics.png", "trajectories.png"]
    for name in res["plots"]:
        data = (root / "out" / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    assert json.loads((root / "out" / "metrics.json").read_text())["connectivity"] == json.loads(json.dumps(c))


def test_connectivity_defaults_and_cli(conn_analysed, tmp_path, capsys):
    root = conn_analysed[0]
    # lambda2 blocks in the bag, nothing given: the radio's first range as the radius, the defaults for the rest
    res = an.analyze(root / "bag", tmp_path / "auto", h=H, make_plots=False)
    c = res["connectivity"]
    assert c["config_source"] == {"radius": "radio_range", "epsilon": "default", "floor": "default",
                                  "tolerance": "default"}
    assert (c["radius"], c["epsilon"], c["floor"], c["tolerance"]) == (2.0, 0.01, 0.0, 0.05)
    # the CLI: --conn-* options, one console line
    rc = an.main([str(root / "bag"), "--out", str(tmp_path / "cli"), "--h", str(H), "--conn-radius", str(CONN_R),
                  "--conn-floor", str(CONN_FLOOR), "--no-plots"])
    assert rc == 0
    printed = capsys.readouterr().out
    assert "no /swarm/goal in the bag: no formation phases" in printed
    assert "connectivity: true lambda_2 min 0 at 5.0 s" in printed
    assert "disconnected from 5.0 s (4.1 s in all)" in printed
    assert "every agent within 5 % from 9.15 s" in printed
    cli = json.loads((tmp_path / "cli" / "metrics.json").read_text())["connectivity"]
    assert cli["config_source"]["radius"] == "given" and cli["config_source"]["epsilon"] == "default"
    assert cli["lambda2_min_t"] == pytest.approx(5.0)
    with pytest.raises(an.AnalyzeError, match="connectivity: expected keys among radius, epsilon, floor, tolerance"):
        an.analyze(root / "bag", tmp_path / "bad", connectivity={"range": 1.0}, make_plots=False)
    with pytest.raises(an.AnalyzeError, match="epsilon"):
        an.analyze(root / "bag", tmp_path / "bad", connectivity={"radius": 1.0, "epsilon": 2.0}, make_plots=False)


def test_lambda2_blocks_without_a_radius_to_be_had(tmp_path):
    write_conn_bag(tmp_path / "bag", with_radio=False)
    res = an.analyze(tmp_path / "bag", tmp_path / "out", h=H, make_plots=False)
    assert res["connectivity"]["agents"] == [0, 1, 2, 3]
    assert "no /radio/state" in res["connectivity"]["error"] and res["bag"]["radio_states"] == 0
    # given the radius, the range gate is gone: 3 leaves at 5.95 s (its 1 m radius), back at 9.05 s
    c = an.analyze(tmp_path / "bag", tmp_path / "out2", h=H, make_plots=False,
                   connectivity={"radius": CONN_R})["connectivity"]
    assert c["range_source"] == "none"
    assert c["disconnected_intervals"] == [[pytest.approx(6.0), pytest.approx(8.1)]]


def test_formation_bag_has_no_connectivity_section_unless_asked(analysed, tmp_path):
    root, _, res = analysed
    assert "connectivity" not in res and res["run"]["has_goal"] is True
    # asked for, on a bag without /radio/state: the radius alone
    res2 = an.analyze(root / "bag", tmp_path / "out", events=EVENTS, h=H, connectivity={"radius": 5.0})
    c = res2["connectivity"]
    assert c["range_source"] == "none" and c["agents"] == [] and c["ever_disconnected"] is False
    assert "connectivity.png" in res2["plots"] and len(res2["phases"]) == 3
    with pytest.raises(an.AnalyzeError, match=r"connectivity\['radius'\].*no /radio/state"):
        an.analyze(root / "bag", tmp_path / "out2", connectivity={"floor": 0.1}, make_plots=False)
