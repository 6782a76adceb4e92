"""The agent node spun in-process with real rclpy: inputs in, packets / commands / estimates out."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from geometry_msgs.msg import PoseWithCovarianceStamped, Twist  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from swarm_agent_pkg.agent_node import AgentNode  # noqa: E402
from swarm_agent_pkg.core import formation, motion  # noqa: E402
from swarm_common import qos  # noqa: E402
from swarm_msgs.msg import AgentEstimate, FormationGoal, RadioPacket  # noqa: E402

NS = "/epuck_3"


@pytest.fixture
def ctx():
    rclpy.init()
    yield
    rclpy.try_shutdown()


def spin_until(ex, cond, timeout=20.0):
    end = time.monotonic() + timeout
    while not cond() and time.monotonic() < end:
        ex.spin_once(timeout_sec=0.02)
    return cond()


def packet(sender, data, names=("agent", "v", "w", "peers", "ledger"), sizes=(3, 5, 5, 1, 10), x=0.5, y=0.5,
           peers=(3.0,), ledger=(0.0,) * 10):
    """A packet of the default (ledger) exchange: the sender's agent block (at rest, unscaled), states,
    then its entry for agent 3."""
    p = RadioPacket()
    p.sender, p.x, p.y, p.degree = sender, x, y, 1
    tail = [*peers, *ledger] if "peers" in names else []
    head = [0.0, 0.0, 1.0] if "agent" in names else []
    p.layout_names, p.layout_sizes, p.data = list(names), list(sizes), [float(v) for v in [*head, *data, *tail]]
    return p


def camera_fix(var_xy, var_heading, heading=0.0):
    """A camera fix of the robot centre at the origin with the given variances (planar entries)."""
    fix = PoseWithCovarianceStamped()
    cov = np.zeros(36)
    cov[0] = cov[7] = var_xy
    cov[14] = cov[21] = cov[28] = 1e6
    cov[35] = var_heading
    fix.pose.covariance = cov.tolist()
    fix.pose.pose.orientation.z = math.sin(heading / 2)
    fix.pose.pose.orientation.w = math.cos(heading / 2)
    return fix


def test_agent_drops_bad_packets_and_drives_toward_the_goal(ctx):
    agent = AgentNode(namespace=NS, parameter_overrides=[
        Parameter("robot_id", value=3), Parameter("rate_hz", value=20.0),
        Parameter("avoidance", value=False)])
    io = rclpy.create_node("io")
    got = {"cmd": [], "tx": [], "est": []}
    io.create_subscription(Twist, NS + "/cmd_vel", got["cmd"].append, qos.COMMAND)
    io.create_subscription(RadioPacket, NS + "/radio/tx", got["tx"].append, qos.RADIO)
    io.create_subscription(AgentEstimate, NS + "/estimate", got["est"].append, qos.COMMAND)
    pub_fix = io.create_publisher(PoseWithCovarianceStamped, NS + "/camera_pose", qos.SENSOR)
    pub_rx = io.create_publisher(RadioPacket, NS + "/radio/rx", qos.RADIO)
    pub_goal = io.create_publisher(FormationGoal, "/swarm/goal", qos.LATCHED)
    ex = SingleThreadedExecutor()
    ex.add_node(agent)
    ex.add_node(io)
    try:
        # robot centre at the origin facing +x: reference point (0.035, 0)
        fix = camera_fix(4e-4, 2.5e-3)
        goal = FormationGoal()
        goal.f_star = [1.0, 0.0, 1.0, 0.0, 0.0]  # a goal to the right: move +x
        goal.gamma_diag = [1.0, 1.0, 0.0, 0.0, 0.0]
        goal.lambda_diag = [0.0] * 5
        pub_goal.publish(goal)
        assert spin_until(ex, lambda: agent.agent.goal is not None)
        pub_fix.publish(fix)
        assert spin_until(ex, lambda: len(got["tx"]) >= 2 and len(got["cmd"]) >= 2)
        tx = got["tx"][-1]
        assert tx.sender == 3 and list(tx.layout_names) == ["agent", "v", "w", "peers", "ledger"]
        assert list(tx.layout_sizes) == [3, 5, 5, 0, 0]  # no neighbours yet: an empty ledger
        assert tx.x == pytest.approx(0.035) and tx.y == pytest.approx(0.0)
        # expected command: first-order law at the reference point, facing +x -> pure forward
        y = np.asarray(tx.data[3:8])  # after the agent block
        vel = formation.first_order_velocity([0.035, 0.0], y, goal.f_star, goal.gamma_diag, [0.0] * 5)
        assert vel[0] > 0
        v, w = motion.saturate_unicycle(*motion.reference_velocity_to_unicycle(0.0, vel))
        cmd = got["cmd"][-1]
        # the estimate moves between the packet and the command by at most one step; allow 5 %
        assert cmd.linear.x == pytest.approx(v, rel=0.05)
        assert cmd.angular.z == pytest.approx(w, abs=1e-9)
        assert abs(v) <= 0.0205 * 2 * math.pi + 1e-9  # wheel limit: 1000 steps/s = 1 rev/s

        # neighbours: one valid, then NaN, wrong sizes, a NaN ledger entry, repeated peers, a
        # ledger-less packet -> 1 neighbour, 5 rejected
        pub_rx.publish(packet(5, np.arange(10.0) * 0.01))
        pub_rx.publish(packet(6, [math.nan] + [0.0] * 9))
        pub_rx.publish(packet(7, [0.0] * 8, sizes=(3, 4, 4, 1, 10)))
        pub_rx.publish(packet(8, [0.0] * 10, ledger=(math.nan,) + (0.0,) * 9))
        pub_rx.publish(packet(9, [0.0] * 10, sizes=(3, 5, 5, 2, 20), peers=(3.0, 3.0), ledger=(0.0,) * 20))
        pub_rx.publish(packet(10, [0.0] * 10, names=("v", "w"), sizes=(5, 5)))
        assert spin_until(ex, lambda: agent.agent.rejected == 5 and len(agent.agent.neighbors) == 1)
        n0, t0 = len(got["est"]), len(got["tx"])
        assert spin_until(ex, lambda: len(got["est"]) > n0 + 1 and len(got["tx"]) > t0)
        est = got["est"][-1]
        assert est.neighbor_count == 1 and est.rejected_packets == 5 and len(est.f_hat) == 5
        tx = got["tx"][-1]  # now with its ledger entry for neighbour 5
        assert list(tx.layout_sizes) == [3, 5, 5, 1, 10] and tx.data[13] == 5.0
        assert np.all(np.isfinite(tx.data)) and np.any(np.asarray(tx.data[14:]) != 0.0)
    finally:
        ex.shutdown()
        agent.destroy_node()
        io.destroy_node()


def test_invalid_parameter_is_refused_with_reason(ctx):
    agent = AgentNode(namespace="/epuck_9", parameter_overrides=[Parameter("robot_id", value=9)])
    try:
        res = agent.set_parameters([Parameter("safe_dist", value=0.05)])
        assert not res[0].successful and "safe_dist" in res[0].reason
        res = agent.set_parameters([Parameter("lambda_diag", value=[1.0, 2.0])])
        assert not res[0].successful and "lambda_diag" in res[0].reason
        with pytest.raises(ValueError, match="weight_scheme"):
            AgentNode(namespace="/epuck_8", parameter_overrides=[Parameter("weight_scheme", value="bogus")])
    finally:
        agent.destroy_node()


# -- composition ------------------------------------------------------------------------------
def test_group_args_split_ids_from_the_shared_ros_arguments():
    from swarm_agent_pkg.agent_node import group_args

    assert group_args(["--ids", "0", "4", "--ros-args", "-p", "rate_hz:=10.0"]) == (
        [0, 4], ["--ros-args", "-p", "rate_hz:=10.0"])
    assert group_args(["--ids", "2"]) == ([2], [])
    for argv, match in ((["--ids"], "expected --ids K"), (["0", "1"], "expected --ids K"),
                        (["--ids", "1", "x"], "got 'x'"), (["--ids", "1", "1"], "robot 1 given twice"),
                        (["--ids", "1", "--ros-args", "-r", "__ns:=/a"], "namespace is /epuck_<K>"),
                        (["--ids", "1", "--ros-args", "-p", "robot_id:=3"], "robot_id comes from --ids")):
        with pytest.raises(ValueError, match=match):
            group_args(argv)


def test_agent_group_hosts_each_agent_as_its_own_node():
    """A real agent_group process: two nodes, /epuck_2/agent and /epuck_5/agent, each with its
    own robot_id and the shared parameters, each with its own topics."""
    import os
    import subprocess
    import sys

    env = dict(os.environ)  # the test's ROS_DOMAIN_ID (conftest.py)
    proc = subprocess.Popen([sys.executable, "-c", "from swarm_agent_pkg.agent_node import group_main; group_main()",
                             "--ids", "2", "5", "--ros-args", "-p", "rate_hz:=5.0"], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    rclpy.init()
    try:
        probe = rclpy.create_node("probe")
        want = {("agent", "/epuck_2"), ("agent", "/epuck_5")}
        want_topics = {f"/epuck_{k}/{t}" for k in (2, 5) for t in ("cmd_vel", "radio/tx", "estimate")}
        deadline = time.monotonic() + 30
        names: set[tuple[str, str]] = set()
        topics: dict[str, list[str]] = {}
        # discovery reports a node's name before all of its topics: wait for both
        while time.monotonic() < deadline and not (want <= names and want_topics <= set(topics)):
            rclpy.spin_once(probe, timeout_sec=0.2)
            names = set(probe.get_node_names_and_namespaces())
            topics = dict(probe.get_topic_names_and_types())
        assert want <= names, names
        for k in (2, 5):
            assert f"/epuck_{k}/cmd_vel" in topics and f"/epuck_{k}/radio/tx" in topics
            pubs = probe.get_publishers_info_by_topic(f"/epuck_{k}/estimate")
            assert [(p.node_name, p.node_namespace) for p in pubs] == [("agent", f"/epuck_{k}")]
        probe.destroy_node()
    finally:
        rclpy.try_shutdown()
        proc.send_signal(2)
        out, _ = proc.communicate(timeout=20)
    assert proc.returncode == 0, out
    assert "agent 2: tasks formation; PI estimator, equal weights, 5 Hz" in out
    assert "agent 5: tasks formation; PI" in out


def test_localization_task_reads_target_measurements_and_reports_its_estimate(ctx):
    """A point-robot agent with the localization task: its readings (range, body-frame bearing)
    become a target estimate in its estimate blocks; a reading of the wrong kind is counted."""
    from swarm_msgs.msg import TargetMeasurements

    agent = AgentNode(namespace=NS, parameter_overrides=[
        Parameter("robot_id", value=3), Parameter("rate_hz", value=20.0), Parameter("robot_model", value="point"),
        Parameter("tasks", value=["localization"]), Parameter("loc_n", value=1),
        Parameter("loc_targets", value=[4]), Parameter("loc_model", value=[1e-4, 0.15, 0.0008, 5.0, 1e9])])
    io = rclpy.create_node("io")
    got = []
    io.create_subscription(AgentEstimate, NS + "/estimate", got.append, qos.COMMAND)
    pub_fix = io.create_publisher(PoseWithCovarianceStamped, NS + "/camera_pose", qos.SENSOR)
    pub_m = io.create_publisher(TargetMeasurements, NS + "/target_measurements", qos.SENSOR)
    ex = SingleThreadedExecutor()
    ex.add_node(agent)
    ex.add_node(io)
    try:
        pub_fix.publish(camera_fix(1e-6, 1e-6, heading=math.pi / 2))
        assert spin_until(ex, lambda: agent.agent.have_fix)
        m = TargetMeasurements()
        m.robot_id, m.kind, m.target_ids, m.ranges, m.bearings = 3, "range_bearing", [4], [0.2], [-math.pi / 2]
        bad = TargetMeasurements()
        bad.robot_id, bad.kind, bad.target_ids, bad.ranges, bad.bearings = 3, "range_only", [4], [0.2], [math.nan]

        def fed() -> bool:
            m.header.stamp = agent.get_clock().now().to_msg()
            pub_m.publish(m)
            pub_m.publish(bad)
            return bool(got) and not math.isnan(dict(zip(got[-1].layout_names, np.split(
                np.asarray(got[-1].data), np.cumsum(got[-1].layout_sizes)[:-1]), strict=True))["target_4"][0])

        assert spin_until(ex, fed)
        est = got[-1]
        blocks = dict(zip(est.layout_names, np.split(np.asarray(est.data), np.cumsum(est.layout_sizes)[:-1]),
                          strict=True))
        # facing +y, bearing -90 deg in the body frame: the target 0.2 m along +x of the robot
        np.testing.assert_allclose(blocks["target_4"], [0.2, 0.0], atol=1e-6)
        assert blocks["target_4_P"][0] > 0 and blocks["loc_readings"][0] >= 1
        assert agent.bad_readings >= 1
    finally:
        ex.shutdown()
        agent.destroy_node()
        io.destroy_node()
