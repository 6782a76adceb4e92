"""Targets end to end with real processes: the installed simulator_node, target_sensor_node (its
parameters built by the runner from the scenario) and recorder_node; the bag read back with bagio."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import time

import numpy as np
import pytest
import yaml

rclpy = pytest.importorskip("rclpy")

from swarm_agent_pkg.core.localization import measurement_covariance  # noqa: E402
from swarm_common import qos  # noqa: E402
from swarm_msgs.msg import SimCommand  # noqa: E402
from swarm_sim_pkg import bagio, rundata  # noqa: E402
from swarm_sim_pkg.core.scenario import load_scenario  # noqa: E402
from swarm_sim_pkg.core.targets import implied_position, sensor_position  # noqa: E402
from swarm_sim_pkg.tools import runner  # noqa: E402

SCENARIO = {
    "name": "targets_stack", "duration": 100.0, "seed": 2, "robot_model": "epuck",
    "robots": {"placement": "list", "poses": [[0.0, 0.0, 0.0], [0.6, 0.0, 2.0], [0.0, 0.6, -1.0]]},
    "sim": {"step": 0.02, "ground_truth_rate": 10.0},
    "drift": {"wheel_radius_std": 0.0, "axle_std": 0.0, "slip_std": 0.0},
    "goal": {"f_star": [0, 0, 0, 0, 0], "gamma_diag": [0, 0, 0, 0, 0]},
    "targets": [{"id": 3, "start": [0.3, 0.3], "velocity": [0.02, -0.01]},
                {"id": 8, "start": [2.0, 2.0], "q": [0.001, 0.001]}],
    "localization": {"rate_hz": 5.0, "sensors": [
        {"a0": 1e-4, "a1": 0.3, "a2": 0.01, "alpha": 3.0, "range_max": 1.0},
        {"kind": "range_only", "a0": 1e-4, "a1": 0.3, "a2": 0.01},
        {"a0": 1e-4, "a1": 0.3, "a2": 0.01, "alpha": 3.0, "range_max": 1.0}]},
}


def _exe(name: str) -> str:
    return runner.executable("swarm_sim_pkg", name)


@pytest.mark.slow
def test_simulator_sensor_and_recorder_make_a_bag_bagio_reads(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(SCENARIO))
    sc = load_scenario(path)
    env = dict(os.environ)  # the test's ROS_DOMAIN_ID (conftest.py)
    bag = tmp_path / "bag"
    cmds = {
        "recorder": [_exe("recorder_node"), *runner.ros_args({"output": str(bag), "use_sim_time": True,
                                                              "discovery_period": 0.1})],
        "simulator": [_exe("simulator_node"), *runner.ros_args({"scenario": str(path), "speed": 5.0,
                                                               "start_paused": True})],
        "sensor": [_exe("target_sensor_node"), *runner.ros_args(runner.target_sensor_params(sc, 4))],
    }
    procs = {}
    rclpy.init()
    node = rclpy.create_node("targets_stack_test")
    try:
        for name, cmd in cmds.items():
            log = open(tmp_path / f"{name}.log", "wb")  # noqa: SIM115 - closed below
            procs[name] = (subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT), log)
        pub = node.create_publisher(SimCommand, "/sim/command", qos.COMMAND)
        topics = ["/sim/targets", *(f"/epuck_{k}/target_measurements" for k in range(3))]

        def ready():
            return (all(node.count_publishers(t) >= 1 for t in topics) and node.count_subscribers("/sim/targets") >= 2
                    and all(node.count_subscribers(t) >= 1 for t in topics[1:]) and pub.get_subscription_count() >= 1)

        end = time.monotonic() + 25.0
        while not ready() and time.monotonic() < end:
            assert all(p.poll() is None for p, _ in procs.values()), "a process exited early"
            rclpy.spin_once(node, timeout_sec=0.1)
        assert ready(), "processes did not connect"
        time.sleep(0.5)  # the recorder's subscriptions matched
        pub.publish(SimCommand(action="start"))
        time.sleep(1.2)  # about 4 s of sim time at speed 5 (the machine may be slower)
        for name in ("simulator", "sensor", "recorder"):
            procs[name][0].send_signal(signal.SIGINT)
            assert procs[name][0].wait(timeout=15) == 0, (tmp_path / f"{name}.log").read_text()
    finally:
        for p, log in procs.values():
            if p.poll() is None:
                p.kill()
                p.wait()
            log.close()
        node.destroy_node()
        rclpy.try_shutdown()

    counts = bagio.topic_counts(bag)
    assert counts["/epuck_1/target_measurements"][0] == "swarm_msgs/msg/TargetMeasurements"
    tg = rundata.targets(bag)
    assert tg.ids == (3, 8) and len(tg.t) >= 5
    t3, xy3 = tg.track(3)
    np.testing.assert_allclose(xy3, np.array([0.3, 0.3]) + np.outer(t3, [0.02, -0.01]), atol=1e-9)
    rd = rundata.target_measurements(bag)
    assert sorted(rd) == [0, 1, 2]
    poses = np.array(SCENARIO["robots"]["poses"])
    for k, r in rd.items():
        assert len(r.message_t) >= 5
        # at 5 Hz of the 10 Hz ground truth, on its instants
        np.testing.assert_allclose(r.message_t, np.round(r.message_t / 0.2) * 0.2, atol=1e-9)
        assert np.all(np.diff(r.message_t) > 0.19)
        model = sc.localization.sensor(k)
        p = sensor_position(poses[k], 0.035)
        if k == 1:  # range-only, unlimited: both targets, about their true ranges
            assert r.kind == "range_only" and set(r.target_ids.tolist()) == {3, 8} and np.isnan(r.bearings).all()
            continue
        assert r.kind == "range_bearing" and set(r.target_ids.tolist()) == {3}  # target 8 is 2.4 m away
        for t, rng, brg in zip(r.t, r.ranges, r.bearings, strict=True):
            x_true = np.array([0.3, 0.3]) + t * np.array([0.02, -0.01])
            z = implied_position(p, poses[k, 2], rng, brg)
            cov = measurement_covariance(model, p, x_true)
            d = z - x_true
            assert float(d @ np.linalg.solve(cov, d)) < 30.0  # chi^2 with 2 dof: p < 3e-7
            assert math.isfinite(rng)
