"""End to end: a short scenario run as real processes; assertions on numbers read back from its bag.

Nothing here trusts what the agents report about themselves: positions, goal errors and
radio counts come from the recorded ground truth and radio statistics. Timing does not
enter any assertion (the run is paced in sim time; a slow machine only takes longer).
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")

from swarm_agent_pkg.core import formation, motion
from swarm_sim_pkg import bagio

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "tests" / "data" / "e2e_epuck.yaml"


def run(out: Path, *extra: str, domain: int, timeout: float = 900.0) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, SWARM_DOMAIN_ID=str(domain))
    return subprocess.run([sys.executable, "-m", "swarm_sim_pkg.tools.runner", str(SCENARIO), "--out", str(out),
                           "--speed", "100", "--quiet", *extra], capture_output=True, text=True, timeout=timeout,
                          env=env)


@pytest.fixture(scope="module")
def finished(tmp_path_factory, ros_domains):
    out = tmp_path_factory.mktemp("e2e")
    # all agents in one process (the default), ticks recorded
    res = run(out, "--record-lockstep", domain=ros_domains.take())
    assert res.returncode == 0, res.stderr[-3000:]
    return out, res


def truth_arrays(bag: Path):
    xs, ts, act = [], [], []
    for topic, t_ns, msg in bagio.read_bag(bag, topics=["/sim/ground_truth"]):
        assert topic == "/sim/ground_truth"
        ts.append(t_ns * 1e-9)
        xs.append(np.column_stack([msg.x, msg.y, msg.theta]))
        act.append(np.array(msg.active, dtype=bool))
    return np.array(ts), np.array(xs), np.array(act)


def test_runner_prints_the_output_directory_last(finished):
    out, res = finished
    assert res.stdout.strip().splitlines()[-1] == str(out.resolve())
    for name in ("metrics.json", "run.json", "trajectories.png", "statistics.png", "goal_error.png"):
        assert (out / name).stat().st_size > 0, name


def test_every_process_ran_and_stopped_cleanly(finished):
    out, _ = finished
    info = json.loads((out / "run.json").read_text())
    # composition (the default): the four agents share one process, each its own node
    assert set(info["exit_codes"]) == {"recorder", "simulator", "radio", "localizer", "agents_0-3"}
    assert info["agents_per_process"] == 0
    # the bag statistics against the files themselves, read with Foxglove's mcap reader
    from mcap.reader import make_reader

    files = sorted((out / "bag").glob("*.mcap"))
    count = 0
    for path in files:
        with open(path, "rb") as fh:
            count += sum(1 for _ in make_reader(fh).iter_messages())
    size = sum(p.stat().st_size for p in (out / "bag").iterdir())
    assert info["bag"]["message_count"] == count > 1000
    assert info["bag"]["size_bytes"] == size
    assert info["bag"]["mb_per_minute"] == pytest.approx(size / 1e6 / (info["sim_time_reached_s"] / 60), rel=1e-2)
    assert all(code in (0, -2) for code in info["exit_codes"].values()), info["exit_codes"]
    assert info["sim_time_reached_s"] >= 120.0


def test_goal_error_from_ground_truth_drops_and_matches_metrics(finished):
    out, _ = finished
    ts, poses, act = truth_arrays(out / "bag")
    assert len(ts) > 500 and poses.shape[1] == 4
    f1 = np.array([0.0, 0.0, 0.12, 0.0, 0.12])
    refs0 = motion.reference_point(poses[0], offset=0.035)
    e_start = formation.relative_error(formation.statistics(refs0), f1)
    i50 = np.searchsorted(ts, 49.9)
    e_49 = formation.relative_error(formation.statistics(motion.reference_point(poses[i50], offset=0.035)), f1)
    assert e_49 < 0.5 * e_start
    # robot 3 is switched off at t = 90 and does not move afterwards
    after = ts > 91.0
    assert not act[after, 3].any() and act[after, :3].all()
    assert np.ptp(poses[after, 3, :2], axis=0).max() < 1e-6
    # the analysis computed its final error from the same ground truth
    m = json.loads((out / "metrics.json").read_text())
    last = m["phases"][-1]
    refs = motion.reference_point(poses[-1][:3], offset=0.035)
    f2 = np.asarray(last["f_star"])
    assert last["final_error"] == pytest.approx(formation.relative_error(formation.statistics(refs), f2), abs=0.02)


def test_radio_counts_are_consistent_with_the_loss_model(finished):
    out, _ = finished
    stats = [msg for _, _, msg in bagio.read_bag(out / "bag", topics=["/radio/stats"])]
    assert stats, "no /radio/stats in the bag"
    s = stats[-1]
    attempts = s.delivered + s.dropped_loss
    assert attempts > 500
    loss = s.dropped_loss / attempts
    # 20 % loss: binomial 4-sigma band
    assert abs(loss - 0.2) < 4 * math.sqrt(0.2 * 0.8 / attempts)
    assert s.dropped_invalid == 0


def test_agents_estimates_agree_with_truth_at_the_end_of_phase_one(finished):
    out, _ = finished
    ts, poses, _ = truth_arrays(out / "bag")
    i = np.searchsorted(ts, 49.5)
    true_f = formation.statistics(motion.reference_point(poses[i], offset=0.035))
    est = {}
    for topic, t_ns, msg in bagio.read_bag(out / "bag", topics=[f"/epuck_{k}/estimate" for k in range(4)]):
        if t_ns * 1e-9 <= 49.5:
            est[topic] = np.asarray(msg.f_hat)
    assert len(est) == 4
    for y in est.values():
        # the PI estimate lags the moving average; within 15 % of |f| at this point
        assert np.linalg.norm(y - true_f) <= 0.15 * np.linalg.norm(true_f)


def test_lockstep_every_agent_ran_every_control_cycle(finished):
    """The simulator waits for the agents: no agent skips a 10 Hz cycle, however slow the machine."""
    out, _ = finished
    stamps: dict[str, list[float]] = {}
    for topic, _, msg in bagio.read_bag(out / "bag", topics=[f"/epuck_{k}/tick" for k in range(4)]):
        stamps.setdefault(topic, []).append(msg.stamp.sec + msg.stamp.nanosec * 1e-9)
    assert len(stamps) == 4
    for topic, v in stamps.items():
        t = np.sort(np.asarray(v))
        assert t[-1] >= 119.9, topic
        if topic == "/epuck_3/tick":  # robot 3 is switched off at 90 s: its agent is not waited for
            t = t[t <= 90.0]
        np.testing.assert_allclose(np.diff(t), 0.1, atol=1e-6, err_msg=topic)


def test_ctrl_c_stops_every_process_and_leaves_a_readable_bag(tmp_path):
    env = dict(os.environ)  # the test's SWARM_DOMAIN_ID (conftest.py)
    proc = subprocess.Popen([sys.executable, "-m", "swarm_sim_pkg.tools.runner", str(SCENARIO), "--out",
                             str(tmp_path), "--speed", "4"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not (tmp_path / "bag").exists():
            time.sleep(0.2)
        time.sleep(8.0)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=180)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, err[-2000:]
    info = json.loads((tmp_path / "run.json").read_text())
    assert info["interrupted"] is True
    for name in info["exit_codes"]:
        assert info["exit_codes"][name] is not None
    n = sum(1 for _ in bagio.read_bag(tmp_path / "bag", topics=["/sim/ground_truth"]))
    assert n > 10
    assert (tmp_path / "metrics.json").exists()


def _pids_in_domain(domain: str, needle: str) -> list[int]:
    pids = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode()
            env = (d / "environ").read_bytes().split(b"\0")
        except OSError:
            continue
        if needle in cmd and f"ROS_DOMAIN_ID={domain}".encode() in env:
            pids.append(int(d.name))
    return pids


def test_a_killed_agent_does_not_stop_the_run(tmp_path, ros_domain):
    domain = str(ros_domain)
    env = dict(os.environ)  # the test's SWARM_DOMAIN_ID (conftest.py)
    proc = subprocess.Popen([sys.executable, "-m", "swarm_sim_pkg.tools.runner", str(SCENARIO), "--out",
                             str(tmp_path), "--speed", "8", "--quiet", "--agents-per-process", "1"],
                            stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, start_new_session=True)
    try:
        victim: list[int] = []
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not victim:
            time.sleep(0.5)
            victim = _pids_in_domain(domain, "__ns:=/epuck_1")
        assert victim, "agent 1 never started"
        time.sleep(4.0)
        os.kill(victim[0], signal.SIGKILL)
        _, err = proc.communicate(timeout=600)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 0, err[-2000:]
    assert "agent_1 exited with code -9; the run goes on without it" in err
    sim_log = (tmp_path / "logs" / "simulator.log").read_text()
    assert "lockstep: not waiting any more for epuck_1" in sim_log
    info = json.loads((tmp_path / "run.json").read_text())
    assert info["exit_codes"]["agent_1"] == -9
    assert info["sim_time_reached_s"] >= 120.0
    # the agents still talking (0 and 2; robot 3 is switched off at 90 s) agree with each other again
    last = {}
    for topic, _, msg in bagio.read_bag(tmp_path / "bag", topics=["/epuck_0/estimate", "/epuck_2/estimate"]):
        last[topic] = np.asarray(msg.f_hat)
    y0, y2 = last["/epuck_0/estimate"], last["/epuck_2/estimate"]
    assert np.linalg.norm(y0 - y2) <= 0.05 * np.linalg.norm(y0)
