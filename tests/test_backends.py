"""The same agents behind the other backends: the e-puck emulator on pseudo-terminals, and the
real-robot path (``--backend epuck``) pointed at emulated robots. Checked from the bags.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")

from ground_truth import shape_errors, truth_arrays

from swarm_agent_pkg.core import formation, motion
from swarm_sim_pkg import bagio, rundata

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data"


def runner(scenario: Path, out: Path, *extra: str, domain: int,
           timeout: float = 900.0) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, SWARM_DOMAIN_ID=str(domain))
    return subprocess.run([sys.executable, "-m", "swarm_sim_pkg.tools.runner", str(scenario), "--out", str(out),
                           "--quiet", *extra], capture_output=True, text=True, timeout=timeout, env=env)


def diagnostics(bag: Path, k: int) -> dict[str, str]:
    """The last diagnostics of robot k's bridge in the bag."""
    last: dict[str, str] = {}
    for _, _, msg in bagio.read_bag(bag, topics=[f"/epuck_{k}/diagnostics"]):
        last = {kv.key: kv.value for st in msg.status for kv in st.values}
    return last


def odometry(bag: Path, k: int) -> np.ndarray:
    """Robot k's odometry as recorded: header stamp (s), x, y (m)."""
    rows = [(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, m.pose.pose.position.x, m.pose.pose.position.y)
            for _, _, m in bagio.read_bag(bag, topics=[f"/epuck_{k}/odom"])]
    return np.array(rows)


@pytest.fixture(scope="module")
def emulated(tmp_path_factory: pytest.TempPathFactory, ros_domains) -> Path:
    out = tmp_path_factory.mktemp("emulated")
    res = runner(DATA / "e2e_emulated.yaml", out, "--backend", "emulated", "--no-plots", domain=ros_domains.take())
    assert res.returncode == 0, res.stderr[-4000:]
    return out


def test_emulated_run_reaches_the_goal_from_its_bag(emulated: Path) -> None:
    """Judged from the emulator's ground truth in the bag: the formation starts far from its goal
    (e about 0.2) and holds it over the last 10 s in spite of the link faults: centroid within
    10 mm, covariance within 5 %, e within 5 % (measured: about 3 mm, 2 %, 2 %)."""
    info = json.loads((emulated / "run.json").read_text())
    assert info["backend"] == "emulated"
    assert set(info["exit_codes"]) == {"recorder", "emulator", "radio", "localizer", "agents_0-3",
                                       *(f"bridge_{k}" for k in range(4))}
    assert all(code == 0 for code in info["exit_codes"].values()), info["exit_codes"]
    ts, poses, act = truth_arrays(emulated / "bag")
    f_star = np.array([0.0, 0.0, 0.12, 0.0, 0.12])  # e2e_epuck.yaml's goal
    assert act.all() and ts[-1] >= 39.9
    assert shape_errors(poses[0], f_star)[2] > 0.15
    window = np.flatnonzero(ts > ts[-1] - 10.0)
    assert window.size >= 95
    worst = np.array([shape_errors(poses[i], f_star) for i in window]).max(axis=0)
    assert worst[0] <= 0.010 and worst[1] <= 0.05 and worst[2] <= 0.05, \
        f"worst centroid {1000 * worst[0]:.1f} mm, covariance {100 * worst[1]:.2f} %, e {100 * worst[2]:.2f} %"
    # the analysis judged the same ground truth: its final e is the last sample's
    m = json.loads((emulated / "metrics.json").read_text())
    assert m["run"].get("truth_source", "ground_truth") == "ground_truth"
    assert m["phases"][-1]["final_error"] == pytest.approx(shape_errors(poses[-1], f_star)[2], rel=1e-6)
    # the agents saw odometry from the bridges only: no simulator odometry in this run
    counts = bagio.topic_counts(emulated / "bag")
    for k in range(4):
        assert counts[f"/epuck_{k}/odom"][1] > 10 * 30  # about 10 Hz over the 40 s, less the faults
        assert f"/epuck_{k}/diagnostics" in counts


def test_emulated_faults_are_survived_and_counted(emulated: Path) -> None:
    """Each fault three ways: the emulator says it injected it (its log), the bridge counted it
    (its diagnostics), and the odometry in the bag shows it: no reply, no odometry, so a gap
    while robot 0's link is down (2 s) and while robot 1's replies are garbled (2 s), a shorter
    one while robot 2's replies come after the bridge's read timeout; robot 3 had no fault."""
    emu_log = (emulated / "logs" / "emulator.log").read_text()
    for line in ("fault: epuck_0 link dropped for 2 s", "fault over: epuck_0 link back",
                 "fault: epuck_1 replies get 3 garbage bytes in front for 2 s", "fault over: epuck_1 replies clean",
                 "fault: epuck_2 replies delayed by 150 ms for 1 s", "fault over: epuck_2 replies no longer delayed"):
        assert line in emu_log, line
    bag = emulated / "bag"
    d0, d1, d2 = (diagnostics(bag, k) for k in range(3))
    assert int(d0["link_losses"]) >= 1 and int(d0["reconnects"]) >= 1 and d0["connected"] == "true"
    assert int(d1["bad_replies"]) >= 1 and int(d1["bytes_rejected"]) >= 3 and d1["connected"] == "true"
    assert int(d2["timeouts"]) >= 1 and d2["connected"] == "true"
    vmax = 1000 * 2 * np.pi * 0.0205 / 1000  # the e-puck's top speed (m/s)
    for k, (t_fault, min_gap) in {0: (12.0, 1.5), 1: (16.0, 1.5), 2: (20.0, 0.2), 3: (None, None)}.items():
        od = odometry(bag, k)
        t, xy = od[:, 0], od[:, 1:]
        gaps = np.diff(t)
        if t_fault is None:
            assert gaps.max() < 0.5, (k, gaps.max())
        else:
            i = int(np.argmax(gaps))
            assert gaps[i] >= min_gap and t_fault - 0.5 <= t[i] <= t_fault + 1.0, (k, t[i], gaps[i])
            assert (t > t[i + 1]).sum() > 100  # odometry goes on after the fault
        # across every gap it pauses and goes on, it never jumps (garbage is never read as counters)
        step = np.hypot(*np.diff(xy, axis=0).T)
        assert np.all(step <= vmax * (gaps + 0.1) + 1e-6), k


def test_emulated_odometry_drifts_like_the_simulators(emulated: Path) -> None:
    """The bridge's dead reckoning (from the counters it read) against the emulator's ground
    truth: it drifts (calibration error, slip), but by centimetres, not more."""
    bag = emulated / "bag"
    tt, tr, _ = truth_arrays(bag)
    od = odometry(bag, 3)  # robot 3 had no fault: its odometry is continuous from the start
    x0, y0, th0 = tr[0, 3]  # the odometry frame is the robot's pose when its bridge connected
    c, s_ = np.cos(th0), np.sin(th0)
    world = np.column_stack([x0 + c * od[:, 1] - s_ * od[:, 2], y0 + s_ * od[:, 1] + c * od[:, 2]])
    idx = np.clip(np.searchsorted(tt, od[:, 0]), 0, len(tt) - 1)
    err = np.hypot(*(world - tr[idx, 3, :2]).T)
    travelled = np.sum(np.hypot(*np.diff(tr[:, 3, :2], axis=0).T))
    assert travelled > 0.1
    assert err.max() < 0.05 + 0.02 * travelled, err.max()
    assert err[-1] > 1e-4  # it does drift


@pytest.mark.slow
def test_epuck_backend_against_emulated_robots(tmp_path: Path, ros_domain: int) -> None:
    """``--backend epuck`` with a robots file pointing at emulator pseudo-terminals: no simulator
    and no localizer started by the runner; poses from an external localizer; the radio gates on
    them; the bag has no ground truth (left out), so the metrics come from the camera poses."""
    from ament_index_python.packages import get_package_prefix

    domain = ros_domain
    env = dict(os.environ, PYTHONUNBUFFERED="1")  # the test's ROS_DOMAIN_ID (conftest.py)
    ptys = tmp_path / "ptys"
    emu = Path(get_package_prefix("epuck_bridge_pkg")) / "lib" / "epuck_bridge_pkg" / "epuck_emulator"
    loc = Path(get_package_prefix("vision_localizer_pkg")) / "lib" / "vision_localizer_pkg" / "localizer_node"
    scen = DATA / "e2e_robots.yaml"
    procs = [
        subprocess.Popen([str(emu), "--ros-args", "-p", f"scenario:={scen}", "-p", "lockstep:=false",
                          "-p", "speed:=1.0", "-p", f"pty_dir:={ptys}"], env=env,
                         stdout=open(tmp_path / "emulator.log", "wb"), stderr=subprocess.STDOUT),  # noqa: SIM115
        subprocess.Popen([str(loc), "--ros-args", "-p", "restamp:=true", "-p", "noise:=0.01"], env=env,
                         stdout=open(tmp_path / "localizer.log", "wb"), stderr=subprocess.STDOUT),  # noqa: SIM115
    ]
    try:
        deadline = time.monotonic() + 60
        while not all((ptys / f"epuck_{k}").exists() for k in range(4)):
            assert time.monotonic() < deadline, (tmp_path / "emulator.log").read_text()
            time.sleep(0.1)
        robots = tmp_path / "robots.yaml"
        robots.write_text("".join(f"{k}: {ptys}/epuck_{k}\n" for k in range(4)))
        bad = tmp_path / "bad_robots.yaml"
        bad.write_text(f"0: {ptys}/epuck_0\n7: /dev/null\n")
        res = runner(scen, tmp_path / "bad", "--backend", "epuck", "--robots", str(bad), domain=domain)
        assert res.returncode == 2 and "entry 7: unknown robot id" in res.stderr
        assert not (tmp_path / "bad").exists()  # a refused robots file leaves no output folder
        out = tmp_path / "run"
        res = runner(scen, out, "--backend", "epuck", "--robots", str(robots), "--record-exclude", "^/sim/",
                     "--no-plots", domain=domain)
        assert res.returncode == 0, res.stderr[-4000:]
        assert "robot 3 on" in res.stderr and "Version 1.2.2" in res.stderr  # every port answered V
    finally:
        for p in procs:
            p.send_signal(2)
        for p in procs:
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()
    info = json.loads((out / "run.json").read_text())
    assert info["backend"] == "epuck"
    assert set(info["exit_codes"]) == {"recorder", "radio", "agents_0-3", *(f"bridge_{k}" for k in range(4))}
    assert "pose_source:=camera" in info["commands"]["radio"]
    counts = bagio.topic_counts(out / "bag")
    assert "/sim/ground_truth" not in counts, sorted(counts)
    # the scene from the camera's poses: every robot's disc where the camera saw it in that frame
    cams = {(int(t.split("/")[1].removeprefix("epuck_")), m.header.stamp.sec * 10**9 + m.header.stamp.nanosec):
            (m.pose.pose.position.x, m.pose.pose.position.y)
            for t, _, m in bagio.read_bag(out / "bag", topics=[f"/epuck_{k}/camera_pose" for k in range(4)])}
    placed = 0
    scenes = list(bagio.read_bag(out / "bag", topics=["/swarm/markers"]))
    assert len(scenes) >= 6, sorted(counts)
    for _, _, arr in scenes:
        stamp = arr.markers[0].header.stamp.sec * 10**9 + arr.markers[0].header.stamp.nanosec
        for m in arr.markers[1:]:
            if m.ns == "robots" and (int(m.id), stamp) in cams:
                assert (m.pose.position.x, m.pose.position.y) == cams[(int(m.id), stamp)]
                placed += 1
    assert placed >= 3 * len(scenes)
    m = json.loads((out / "metrics.json").read_text())
    assert m["run"]["truth_source"] == "camera_pose"
    # the formation closes in on its goal, judged from the camera poses in the bag
    run = rundata.load_run(out / "bag")
    assert run.truth is not None and run.goals is not None
    tr = run.truth
    full = np.flatnonzero(tr.active.all(axis=1))
    f_star = run.goals.f_star[-1]

    def err(i: int) -> float:
        poses = np.column_stack([tr.x[i], tr.y[i], tr.theta[i]])
        refs = motion.reference_point(poses, offset=0.035)
        return float(formation.relative_error(formation.statistics(refs), f_star))

    assert full.size > 6, f"{full.size} camera frames with every robot seen"  # 1 Hz camera, 12 s
    assert err(full[-1]) < 0.5 * err(full[0]), (err(full[0]), err(full[-1]))
    radio = [msg for _, _, msg in bagio.read_bag(out / "bag", topics=["/radio/stats"])]
    assert radio and radio[-1].delivered > 100, radio[-1:]  # the radio relayed on camera poses
