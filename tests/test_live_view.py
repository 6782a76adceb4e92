"""The scene and the Foxglove view of a run (issue 23), checked from the shared end-to-end run.

- The bag holds ``/swarm/markers``, and Foxglove's own MCAP reader with its ROS 2 decoder
  (``mcap`` + ``mcap-ros2-support``, not this project's rosbags code) decodes it: every robot's
  body sits at the ground truth of the same stamp, the current ellipse's centroid is the true
  reference points' mean (numpy here), the goal ellipse the goal's.
- A stock Foxglove client (npm's ``@foxglove/ws-protocol`` with ``@foxglove/rosmsg2-serialization``,
  tests/foxglove_client) watched the run live (``--live``): it got the advertised channels with
  their ``ros2msg`` schemas, the run's sim time, and messages on ``/swarm/markers`` and
  ``/epuck_0/odom`` whose positions are the bag's at the same stamps.
- ``swarm view`` serves the recorded bag to the same client, with the same result.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from ground_truth import H

from conftest import LIVE_COUNT, LIVE_TOPICS, foxglove_client, free_port

pytest.importorskip("rclpy")


def _ns(stamp) -> int:  # type: ignore[no-untyped-def]
    return int(stamp["sec"] if isinstance(stamp, dict) else stamp.sec) * 1_000_000_000 + int(
        stamp["nanosec"] if isinstance(stamp, dict) else stamp.nanosec)


def _bag_truth_and_odom(bag: Path) -> tuple[dict[int, np.ndarray], dict[int, tuple[float, float]]]:
    """Ground truth by stamp (ns -> (n, 3) poses) and /epuck_0/odom by stamp (ns -> (x, y))."""
    from swarm_sim_pkg import bagio

    truth = {_ns(m.header.stamp): np.column_stack([m.x, m.y, m.theta])
             for _, _, m in bagio.read_bag(bag, topics=["/sim/ground_truth"])}
    odom = {_ns(m.header.stamp): (m.pose.pose.position.x, m.pose.pose.position.y)
            for _, _, m in bagio.read_bag(bag, topics=["/epuck_0/odom"])}
    return truth, odom


def _check_client_saw_the_bag(lines: list[dict], bag: Path, *, live: bool) -> None:
    ads = {c["topic"]: c for e in lines if e["event"] == "advertise" for c in e["channels"]}
    assert ads["/swarm/markers"]["schemaName"] == "visualization_msgs/msg/MarkerArray"
    assert ads["/epuck_0/odom"]["schemaName"] == "nav_msgs/msg/Odometry"
    assert {ads[t]["encoding"] for t in LIVE_TOPICS} == {"cdr"}
    assert {ads[t]["schemaEncoding"] for t in LIVE_TOPICS} == {"ros2msg"}
    # lock-step bookkeeping is not served live (this bag has it recorded: --record-lockstep)
    assert any(t.endswith("/tick") for t in ads) != live
    assert any(e["event"] == "time" for e in lines)  # the run's clock
    got = [e for e in lines if e["event"] == "message"]
    truth, odom = _bag_truth_and_odom(bag)
    markers = [e["message"] for e in got if e["topic"] == "/swarm/markers"]
    odoms = [e["message"] for e in got if e["topic"] == "/epuck_0/odom"]
    assert len(markers) >= LIVE_COUNT and len(odoms) >= LIVE_COUNT
    bodies = 0
    for arr in markers:
        assert arr["markers"][0]["action"] == 3  # DELETEALL, then the whole scene
        for m in arr["markers"][1:]:
            if m["ns"] != "robots":
                continue
            poses = truth[_ns(m["header"]["stamp"])]  # the ground truth of the same stamp
            k = int(m["id"])
            assert (m["pose"]["position"]["x"], m["pose"]["position"]["y"]) == (poses[k, 0], poses[k, 1])
            bodies += 1
    assert bodies >= 4 * LIVE_COUNT
    for o in odoms:
        x, y = odom[_ns(o["header"]["stamp"])]
        assert (o["pose"]["pose"]["position"]["x"], o["pose"]["pose"]["position"]["y"]) == (x, y)


def _lines(text: str) -> list[dict]:
    return [json.loads(line) for line in text.splitlines() if line.strip()]


def test_the_bag_holds_the_scene_and_foxglove_s_mcap_reader_decodes_it(e2e_run) -> None:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out, _ = e2e_run
    (mcap,) = (out / "bag").glob("*.mcap")
    truth: dict[int, np.ndarray] = {}
    active: dict[int, np.ndarray] = {}
    scenes = []
    goals: list[tuple[float, float]] = []
    with open(mcap, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        for _, channel, _, msg in reader.iter_decoded_messages(
                topics=["/swarm/markers", "/sim/ground_truth", "/swarm/goal"]):
            if channel.topic == "/sim/ground_truth":
                t = _ns(msg.header.stamp)
                truth[t] = np.column_stack([msg.x, msg.y, msg.theta])
                active[t] = np.array(msg.active, dtype=bool)
            elif channel.topic == "/swarm/goal":
                goals.append((msg.f_star[0], msg.f_star[1]))
            else:
                scenes.append(msg)
    assert len(scenes) >= 100  # 10 Hz of sim time over 120 s, less the start
    assert len(goals) >= 2  # the scenario changes its goal
    checked = linked = with_goal = 0
    for arr in scenes:
        assert arr.markers[0].action == 3
        by = {(m.ns, m.id): m for m in arr.markers[1:]}
        t = _ns(arr.markers[0].header.stamp)
        poses, on = truth[t], active[t]
        for k in range(poses.shape[0]):
            body = by[("robots", k)]
            assert (body.pose.position.x, body.pose.position.y) == (poses[k, 0], poses[k, 1])
            assert (body.color.a < 1.0) == (not on[k])  # switched off: greyed
        ref = poses[on, :2] + H * np.column_stack([np.cos(poses[on, 2]), np.sin(poses[on, 2])])
        centre = by[("formation", 1)].pose.position
        np.testing.assert_allclose([centre.x, centre.y], ref.mean(axis=0), atol=1e-12)
        pts = np.array([[p.x, p.y] for p in by[("formation", 0)].points])
        d = pts - ref.mean(axis=0)
        q = np.einsum("ij,jk,ik->i", d, np.linalg.inv(np.cov(ref.T, bias=True)), d)
        np.testing.assert_allclose(q, 4.0, rtol=1e-6)  # the true 2-sigma ellipse
        if ("goal", 1) in by:  # from the first scene after the goal reached the recorder
            gc = by[("goal", 1)].pose.position
            assert (gc.x, gc.y) in goals  # the goal's centroid, of a goal published
            assert len(by[("goal", 0)].points) == 25
            with_goal += 1
        linked += ("links", 0) in by
        checked += 1
    assert checked == len(scenes)
    assert with_goal >= 0.95 * len(scenes)
    assert linked >= 0.9 * len(scenes)  # links heard within the last second (none before the first packets)


def test_a_foxglove_client_watched_the_run_live(e2e_run) -> None:
    out, _ = e2e_run
    code = (out.parent / "live_client.exit").read_text()
    assert code == "0", f"exit {code}: {(out.parent / 'live_client.jsonl.stderr').read_text()[-2000:]}"
    _check_client_saw_the_bag(_lines((out.parent / "live_client.jsonl").read_text()), out / "bag", live=True)


def test_view_serves_the_bag_to_a_foxglove_client(e2e_run, tmp_path: Path) -> None:
    out, _ = e2e_run
    port = free_port()
    got = tmp_path / "view_client.jsonl"
    client = foxglove_client(port, got, timeout=120.0, retry=60.0)
    view = subprocess.Popen([sys.executable, "-m", "swarm_sim_pkg.tools.view", str(out), "--port", str(port),
                             "--speed", "20", "--exit"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        client.wait(timeout=180.0)
        assert client.returncode == 0, Path(f"{got}.stderr").read_text()[-2000:]
        _, v_err = view.communicate(timeout=60.0)
        assert view.returncode == 0, v_err[-2000:]
    finally:
        for p in (client, view):
            if p.poll() is None:
                p.kill()
    assert f"serving {out / 'bag'} on ws://127.0.0.1:{port}" in v_err
    _check_client_saw_the_bag(_lines(got.read_text()), out / "bag", live=False)


def test_view_on_a_taken_port_says_so(e2e_run) -> None:
    import socket

    out, _ = e2e_run
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        res = subprocess.run([sys.executable, "-m", "swarm_sim_pkg.tools.view", str(out), "--port", str(port),
                              "--exit"], capture_output=True, text=True, timeout=60)
    assert res.returncode == 2, res.stderr[-2000:]
    assert f"swarm view: error: port {port} on 127.0.0.1: cannot serve there" in res.stderr.splitlines()[-1]


def test_view_refuses_what_is_not_a_bag(tmp_path: Path) -> None:
    res = subprocess.run([sys.executable, "-m", "swarm_sim_pkg.tools.view", str(tmp_path)], capture_output=True,
                         text=True, timeout=60)
    assert res.returncode == 2 and "DIR_OR_BAG: expected a rosbag2 bag" in res.stderr
    res = subprocess.run([sys.executable, "-m", "swarm_sim_pkg.tools.view", str(tmp_path / "nope")],
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 2 and "no such file or directory" in res.stderr
