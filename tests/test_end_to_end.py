"""End to end: a short scenario run as real processes; assertions on numbers read back from its bag.

Nothing here trusts what the agents or the radio report about themselves: the formation's
centroid, covariance and goal error come from the recorded ground truth, computed here with
numpy; the loss rate and the lock step from the packets the agents sent (``radio/tx``) and
those the radio delivered (``radio/rx``), as recorded. Timing does not enter any assertion
(the run is paced in sim time; a slow machine only takes longer), and the tests that stop a
run part-way wait for the runner's own progress lines, not for a number of seconds.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")

from ground_truth import packets, shape_errors, truth_arrays

from swarm_agent_pkg.core import formation, motion
from swarm_sim_pkg import bagio

ROOT = Path(__file__).resolve().parents[1]
SHORT = ROOT / "tests" / "data" / "e2e_short.yaml"  # 25 s, no events
# the scenario's phases: (start, end, goal f*, robots on)
F1, F2 = np.array([0.0, 0.0, 0.12, 0.0, 0.12]), np.array([0.1, 0.0, 0.1, 0.0, 0.09])
PHASES = [(0.0, 50.0, F1, 4), (50.0, 90.0, F2, 4), (90.0, 120.0, F2, 3)]


class Progress:
    """The runner's stderr, read line by line in a thread (its progress lines say the sim time)."""

    SIM = re.compile(r"\[run\] sim\s+([0-9.]+)/")

    def __init__(self, proc: subprocess.Popen[str]) -> None:
        self.lines: list[str] = []
        self._cv = threading.Condition()
        self._thread = threading.Thread(target=self._read, args=(proc,), daemon=True)
        self._thread.start()

    def _read(self, proc: subprocess.Popen[str]) -> None:
        assert proc.stderr is not None
        for line in proc.stderr:
            with self._cv:
                self.lines.append(line)
                self._cv.notify_all()
        with self._cv:
            self.lines.append("")  # end of output
            self._cv.notify_all()

    def wait_sim_time(self, t: float, timeout: float = 180.0) -> float:
        """Block until a progress line reports sim time >= ``t`` (s); returns that sim time."""
        deadline = time.monotonic() + timeout
        seen = 0
        with self._cv:
            while True:
                for line in self.lines[seen:]:
                    if line == "":
                        raise AssertionError(f"the runner ended before sim time {t:g} s:\n{self.text()[-3000:]}")
                    m = self.SIM.search(line)
                    if m and float(m.group(1)) >= t:
                        return float(m.group(1))
                seen = len(self.lines)
                left = deadline - time.monotonic()
                assert left > 0, f"no sim time >= {t:g} s in {timeout:g} s:\n{self.text()[-3000:]}"
                self._cv.wait(left)

    def text(self) -> str:
        return "".join(self.lines)

    def join(self) -> str:
        self._thread.join(timeout=60)
        return self.text()


def test_runner_prints_the_output_directory_last(e2e_run):
    out, res = e2e_run
    assert res.stdout.strip().splitlines()[-1] == str(out.resolve())
    for name in ("metrics.json", "run.json", "trajectories.png", "statistics.png", "goal_error.png"):
        assert (out / name).stat().st_size > 0, name


def test_the_closest_approach_is_printed_from_the_ground_truth(e2e_run):
    """The run's last lines give the closest approach of two robot centres and the contacts: the
    distance, the pair and the time recomputed from /sim/ground_truth with numpy."""
    out, res = e2e_run
    m = re.search(r"closest approach: ([0-9.]+) mm between the centres of robots (\d+) and (\d+) at t = ([0-9.]+) s "
                  r"\(touching at 70 mm\); contacts: (\d+|n/a)", res.stderr)
    assert m, res.stderr[-3000:]
    ts, poses, _ = truth_arrays(out / "bag")
    d = np.linalg.norm(poses[:, :, None, :2] - poses[:, None, :, :2], axis=-1)
    n = poses.shape[1]
    d[:, np.arange(n), np.arange(n)] = np.inf
    k, i, j = np.unravel_index(int(np.argmin(d)), d.shape)
    assert float(m.group(1)) == pytest.approx(1000 * d[k, i, j], abs=0.05)
    assert {int(m.group(2)), int(m.group(3))} == {int(i), int(j)}
    assert float(m.group(4)) == pytest.approx(ts[k], abs=0.05)


def test_every_process_ran_and_stopped_cleanly(e2e_run):
    out, _ = e2e_run
    info = json.loads((out / "run.json").read_text())
    # composition (the default): the four agents share one process, each its own node
    # (the live view: this run has --live)
    assert set(info["exit_codes"]) == {"recorder", "simulator", "radio", "localizer", "live", "agents_0-3"}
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


def test_every_phase_reaches_its_goal_in_the_ground_truth(e2e_run):
    """Each phase starts far from its goal (the first from the start poses, the others after the
    goal change and the switch-off) and holds it over its last 10 s: centroid within 10 mm,
    covariance within 5 %, e within 5 % (the scenario's pass threshold). Measured on this
    scenario: at most 3.1 mm, 2.5 %, 2.8 %; at each phase's start e is 0.2, 0.58 and 0.8."""
    out, _ = e2e_run
    ts, poses, act = truth_arrays(out / "bag")
    assert len(ts) > 1000 and poses.shape[1] == 4
    starts = event_times(out / "bag")
    ends = [*starts[1:], ts[-1] + 0.05]
    for (_, _, f_star, n_on), start, end in zip(PHASES, starts, ends, strict=True):
        first = int(np.flatnonzero(ts >= start + 0.05)[0])
        assert act[first].sum() == n_on, (start, act[first])
        e_start = shape_errors(poses[first][act[first]], f_star)[2]
        assert e_start > 0.15, (start, e_start)
        window = np.flatnonzero((ts > end - 10.0) & (ts <= end - 0.05))
        assert window.size >= 95, (end, window.size)  # 10 Hz ground truth
        errs = np.array([shape_errors(poses[i][act[i]], f_star) for i in window])
        assert act[window].sum(axis=1).tolist() == [n_on] * window.size
        worst = errs.max(axis=0)
        assert worst[0] <= 0.010 and worst[1] <= 0.05 and worst[2] <= 0.05, \
            f"phase [{start:g}, {end:g}]: worst centroid {1000 * worst[0]:.1f} mm, covariance " \
            f"{100 * worst[1]:.2f} %, e {100 * worst[2]:.2f} % over its last 10 s"


def event_times(bag: Path) -> list[float]:
    """When the phases really began, from the bag: 0, the second goal's stamp, and the first
    ground truth with robot 3 off. The runner applies the events as its sim clock passes their
    times (50 s, 90 s); the sim may have stepped on a little by then."""
    goals = [msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
             for _, _, msg in bagio.read_bag(bag, topics=["/swarm/goal"])]
    ts, _, act = truth_arrays(bag)
    t_off = float(ts[np.flatnonzero(~act[:, 3])[0]])
    assert len(goals) == 2 and 50.0 <= goals[1] <= 52.0 and 90.0 <= t_off <= 92.0, (goals, t_off)
    return [0.0, goals[1], t_off]


def test_switched_off_robot_stays_put(e2e_run):
    out, _ = e2e_run
    ts, poses, act = truth_arrays(out / "bag")
    after = ts >= event_times(out / "bag")[2]
    assert after.sum() > 250
    assert not act[after, 3].any() and act[after, :3].all()
    assert np.ptp(poses[after, 3, :2], axis=0).max() < 1e-6


def test_metrics_report_the_ground_truths_final_errors(e2e_run):
    """metrics.json's final e, centroid and covariance errors of each phase are those of the
    phase's last ground-truth sample (header stamp before the phase's end; the run's last
    sample closes the last phase), recomputed here with numpy."""
    out, _ = e2e_run
    ts, poses, act = truth_arrays(out / "bag")
    m = json.loads((out / "metrics.json").read_text())
    # a phase begins between its event's nominal time and when the bag says it took effect (the
    # runner applies an event once its sim clock has passed the time: 50.1 s seen under load)
    actual = event_times(out / "bag")
    assert [ph["n_active"] for ph in m["phases"]] == [n for *_, n in PHASES]
    for ph, (nominal, *_), real in zip(m["phases"], PHASES, actual, strict=True):
        assert nominal - 1e-6 <= ph["t_start"] <= real + 1e-6, (ph["index"], ph["t_start"], nominal, real)
    ends = [ph["t_start"] for ph in m["phases"][1:]] + [math.inf]
    for ph, (_, _, f_star, _), end in zip(m["phases"], PHASES, ends, strict=True):
        np.testing.assert_allclose(ph["f_star"], f_star, atol=1e-12)
        last = len(ts) - 1 if ph is m["phases"][-1] else int(np.flatnonzero(ts < end - 1e-6)[-1])
        cen, cov, e = shape_errors(poses[last][act[last]], f_star)
        assert ph["final_error"] == pytest.approx(e, rel=1e-6), (ph["index"], ts[last])
        assert ph["final_centroid_error"] == pytest.approx(cen, rel=1e-6, abs=1e-9)
        assert ph["final_covariance_error"] == pytest.approx(cov, rel=1e-6)


def test_radio_loss_rate_from_the_packets_in_the_bag(e2e_run):
    """Every broadcast of the four robots while all are on (range is infinite) has three
    receivers; the 20 % loss leaves about 80 % of those copies on the receivers' ``radio/rx``
    (binomial 4-sigma band). No copy comes back to its sender, none is delivered twice, none
    that was never sent; the radio's own counters say the same."""
    out, _ = e2e_run
    tx, rx = packets(out / "bag")
    sent = {(k, seq): stamp for k, rows in tx.items() for stamp, seq in rows}
    assert len(sent) == sum(len(rows) for rows in tx.values())  # (sender, seq) is unique
    copies: dict[tuple[int, int], int] = {}
    for j, rows in rx.items():
        assert len(rows) == len(set(rows)), f"epuck_{j} got a packet twice"
        for key in rows:
            assert key in sent, f"epuck_{j} got {key}, which no agent sent"
            assert key[0] != j, f"epuck_{j} heard its own packet {key}"
            copies[key] = copies.get(key, 0) + 1
    # all four on and nothing of it in flight at the switch-off (latency 5 ms)
    both = [key for key, stamp in sent.items() if 5.0 <= stamp <= 89.0]
    attempts = 3 * len(both)
    assert attempts > 3000
    delivered = sum(copies.get(key, 0) for key in both)
    loss = 1.0 - delivered / attempts
    assert abs(loss - 0.2) < 4 * math.sqrt(0.2 * 0.8 / attempts), f"loss {loss:.4f} over {attempts} copies"
    # robot 3 is off from 90 s: nothing it sends after that is delivered
    t_off = event_times(out / "bag")[2]
    assert not any(key[0] == 3 and sent[key] >= t_off for key in copies)
    stats = [msg for _, _, msg in bagio.read_bag(out / "bag", topics=["/radio/stats"])]
    assert stats and stats[-1].dropped_invalid == 0
    # the last counters came out up to a stats period before the last copies
    recorded = sum(len(rows) for rows in rx.values())
    assert 0 <= recorded - stats[-1].delivered <= 0.01 * recorded, (recorded, stats[-1].delivered)


def test_agents_estimates_agree_with_truth_at_the_end_of_phase_one(e2e_run):
    out, _ = e2e_run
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


def test_lockstep_every_agent_broadcast_every_cycle(e2e_run):
    """The simulator waits for the agents, so no agent misses a cycle however slow the machine:
    each agent's broadcasts in the bag (5 Hz, every other 10 Hz cycle) are numbered without a
    gap and stamped exactly 0.2 s apart to the end of the run; robot 3 included (switched off,
    its agent still runs, the radio just stops relaying it)."""
    out, _ = e2e_run
    tx, _ = packets(out / "bag")
    for k, rows in tx.items():
        stamps, seqs = np.array([r[0] for r in rows]), np.array([r[1] for r in rows])
        assert rows and stamps[0] < 3.0 and stamps[-1] >= 119.7, (k, stamps[:1], stamps[-1:])
        assert np.all(np.diff(seqs) == 1), f"epuck_{k}: broadcasts missing after seq {seqs[:-1][np.diff(seqs) != 1]}"
        np.testing.assert_allclose(np.diff(stamps), 0.2, atol=1e-6, err_msg=f"epuck_{k}")
    # the recorded lock-step reports agree: one tick per 10 Hz cycle while robot 3 is on
    ticks: dict[str, list[float]] = {}
    fixes: dict[str, list[float]] = {}
    for topic, _, msg in bagio.read_bag(out / "bag", topics=[f"/epuck_{k}/tick" for k in range(4)]):
        t = msg.stamp.sec + msg.stamp.nanosec * 1e-9
        if msg.frame_id == "fix":  # the receipt of a camera fix, which the step on from its instant waits for
            fixes.setdefault(topic, []).append(t)
        elif msg.frame_id != "rx":  # not the receipt of a radio flush either: a cycle's report
            ticks.setdefault(topic, []).append(t)
    # every fix of the 1 Hz camera reached its agent (robot 3: until it is switched off at 90 s), and
    # the simulator never had to give up waiting for one
    for topic, v in fixes.items():
        assert len(v) >= (88 if topic == "/epuck_3/tick" else 118), (topic, len(v))
    assert "not waiting any more" not in (out / "logs" / "simulator.log").read_text()
    assert len(ticks) == 4
    for topic, v in ticks.items():
        t = np.sort(np.asarray(v))
        t = t[t <= 90.0] if topic == "/epuck_3/tick" else t
        np.testing.assert_allclose(np.diff(t), 0.1, atol=1e-6, err_msg=topic)


@contextlib.contextmanager
def live_run(scenario: Path, out: Path, *args: str) -> Iterator[tuple[subprocess.Popen[str], Progress]]:
    """The runner on ``scenario`` into ``out`` in its own session (the test's SWARM_DOMAIN_ID,
    conftest.py), its stderr read by a ``Progress``; killed, whole, if still running at the end."""
    proc = subprocess.Popen([sys.executable, "-m", "swarm_sim_pkg.tools.runner", str(scenario), "--out", str(out),
                             *args], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ), start_new_session=True)
    progress = Progress(proc)
    try:
        yield proc, progress
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "sigterm"])
def test_ctrl_c_stops_every_process_and_leaves_a_readable_bag(tmp_path, sig, ros_domain):
    """Ctrl-C (SIGINT), or a SIGTERM from a job scheduler: exit 130, every child stopped (none left
    in the run's ROS domain), the bag readable and analysed."""
    with live_run(SHORT, tmp_path, "--speed", "4") as (proc, progress):
        reached = progress.wait_sim_time(2.0)  # running, and recording, for 2 s of sim time
        proc.send_signal(sig)
        proc.wait(timeout=180)
    err = progress.join()
    assert proc.returncode == 130, err[-2000:]
    assert "interrupted: stopping every process and keeping the bag" in err and "Traceback" not in err
    assert not _pids_in_domain(str(ros_domain), "swarm_")  # no process of the run is left
    info = json.loads((tmp_path / "run.json").read_text())
    assert info["interrupted"] is True
    assert reached <= info["sim_time_reached_s"] < 25.0
    for name in info["exit_codes"]:
        assert info["exit_codes"][name] is not None
    n = sum(1 for _ in bagio.read_bag(tmp_path / "bag", topics=["/sim/ground_truth"]))
    assert n > 10  # 10 Hz over at least 2 s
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


@pytest.mark.slow
def test_a_dead_essential_process_fails_the_run(tmp_path, ros_domain):
    """The radio is killed 2 s of sim time into a run: the runner stops everything, keeps and
    analyses the bag it wrote, and exits 3 naming the radio and its log (not 0, not 130)."""
    out = tmp_path / "run"
    with live_run(SHORT, out, "--speed", "4", "--no-plots") as (proc, progress):
        progress.wait_sim_time(2.0)
        victim = _pids_in_domain(str(ros_domain), "radio_node")
        assert victim, "the radio is not running"
        os.kill(victim[0], signal.SIGKILL)
        proc.wait(timeout=180)
    err = progress.join()
    assert proc.returncode == 3, err[-2000:]
    assert f"run failed: radio was killed by SIGKILL before the run's end; see {out}/logs/radio.log" in err, err[-2000:]
    assert "Traceback" not in err
    info = json.loads((out / "run.json").read_text())
    assert info["failed"].startswith("radio was killed by SIGKILL") and info["exit_codes"]["radio"] == -9
    assert sum(1 for _ in bagio.read_bag(out / "bag", topics=["/sim/ground_truth"])) > 10
    assert (out / "metrics.json").exists()


@pytest.mark.slow
def test_a_killed_agent_does_not_stop_the_run(tmp_path, ros_domain):
    """Agent 1 (its own process) is killed at the first progress line past 5 s of sim time (at
    speed 5 the lines come every 10 s of sim time) in a 25 s run: the simulator stops waiting for
    it, the run goes on to its end, and the agents left agree again. The run is judged with
    --check against a threshold no run meets (1e-9): exit 1, the phase named."""
    domain = str(ros_domain)
    strict = tmp_path / "strict.yaml"
    strict.write_text(f"base: {SHORT}\nname: strict\nmetrics: {{pass_threshold: 1.0e-9}}\n")
    tmp_path = tmp_path / "run"
    with live_run(strict, tmp_path, "--speed", "5", "--agents-per-process", "1", "--no-plots", "--check") as (
            proc, progress):
        killed_at = progress.wait_sim_time(5.0)
        assert killed_at <= 15.0, f"the first progress line past 5 s came at {killed_at} s"
        victim = _pids_in_domain(domain, "__ns:=/epuck_1")
        assert victim, "agent 1 is not running"
        os.kill(victim[0], signal.SIGKILL)
        proc.wait(timeout=600)
    err = progress.join()
    assert proc.returncode == 1, err[-2000:]
    assert "agent_1 was killed (SIGKILL); the run goes on without robot(s) 1" in err
    assert "check FAILED: phase 0: final e " in err and "> 1e-07 %" in err, err[-2000:]
    assert (tmp_path / "metrics.json").exists() and not list(tmp_path.glob("*.png"))  # --no-plots
    sim_log = (tmp_path / "logs" / "simulator.log").read_text()
    assert "lockstep: not waiting any more for epuck_1" in sim_log
    info = json.loads((tmp_path / "run.json").read_text())
    assert info["exit_codes"]["agent_1"] == -9
    assert info["sim_time_reached_s"] >= 25.0
    # agent 1 broadcast until it was killed and never after; the others to the end
    tx, _ = packets(tmp_path / "bag")
    assert killed_at - 0.5 <= tx[1][-1][0] <= killed_at + 5.0, (killed_at, tx[1][-1])
    for k in (0, 2, 3):
        assert tx[k][-1][0] >= 24.7, (k, tx[k][-1])
    # the agents still talking agree with each other again
    last = {}
    topics = [f"/epuck_{k}/estimate" for k in (0, 2, 3)]
    for topic, _, msg in bagio.read_bag(tmp_path / "bag", topics=topics):
        last[topic] = np.asarray(msg.f_hat)
    y0 = last["/epuck_0/estimate"]
    for topic in topics[1:]:
        assert np.linalg.norm(last[topic] - y0) <= 0.05 * np.linalg.norm(y0), topic
