"""Every swarm_msgs type round-trips through a real rclpy publisher and subscription."""

from __future__ import annotations

import time

import pytest

rclpy = pytest.importorskip("rclpy")

from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy  # noqa: E402

from swarm_msgs.msg import (  # noqa: E402
    AgentEstimate,
    FormationGoal,
    RadioConfig,
    RadioPacket,
    RadioStats,
    SimCommand,
    SwarmState,
)


def filled_messages():
    st = SwarmState()
    st.header.stamp.sec, st.header.frame_id = 12, "world"
    st.ids, st.active = [0, 1, 7], [True, False, True]
    st.x, st.y, st.theta = [0.1, -0.2, 1.5], [0.3, 0.4, -1.0], [0.0, 3.1, -3.1]

    goal = FormationGoal()
    goal.f_star = [0.1, 0.3, 0.13, 0.06, 0.12]
    goal.gamma_diag = [8e-3, 8e-3, 1e-2, 1e-2, 1e-2]
    goal.lambda_diag = [1e-3] * 5
    goal.goal_id = 2

    pkt = RadioPacket()
    pkt.sender, pkt.seq, pkt.x, pkt.y, pkt.degree = 3, 99, 0.25, -0.5, 6
    pkt.layout_names, pkt.layout_sizes = ["v", "w"], [5, 5]
    pkt.data = [float(i) for i in range(10)]

    est = AgentEstimate()
    est.id, est.f_hat, est.neighbor_count, est.rejected_packets = 4, [1.0, 2.0, 3.0, 4.0, 5.0], 7, 2
    est.x, est.y, est.theta, est.ref_x, est.ref_y = 0.1, 0.2, 0.3, 0.135, 0.21
    est.layout_names, est.layout_sizes, est.data = ["lambda2"], [1], [0.83]

    stats = RadioStats()
    stats.sent, stats.delivered, stats.dropped_loss = 10, 7, 2
    stats.dropped_range, stats.dropped_invalid = 1, 0
    cmd = SimCommand()
    cmd.action, cmd.robot_id, cmd.x, cmd.y, cmd.theta = "add", 9, 1.0, -1.0, 0.5

    radio = RadioConfig()
    radio.range_m, radio.loss_prob, radio.latency_s, radio.jitter_s = 2.5, 0.2, 0.01, 0.002
    return [st, goal, pkt, est, stats, cmd, radio]


def fields(msg):
    """Nested plain-Python view of a message (arrays as lists) for comparison."""
    out = {}
    for name in msg.get_fields_and_field_types():
        v = getattr(msg, name)
        if hasattr(v, "get_fields_and_field_types"):
            out[name] = fields(v)
        elif hasattr(v, "__len__") and not isinstance(v, str):
            out[name] = list(v)
        else:
            out[name] = v
    return out


@pytest.fixture(scope="module")
def node():
    rclpy.init()
    n = rclpy.create_node("msg_roundtrip")
    yield n
    n.destroy_node()
    rclpy.shutdown()


@pytest.mark.parametrize("msg", filled_messages(), ids=lambda m: type(m).__name__)
def test_roundtrip_through_rclpy(node, msg):
    qos = QoSProfile(depth=1, reliability=QoSReliabilityPolicy.RELIABLE,
                     durability=QoSDurabilityPolicy.TRANSIENT_LOCAL)
    topic = "/roundtrip/" + type(msg).__name__.lower()
    got = []
    pub = node.create_publisher(type(msg), topic, qos)
    sub = node.create_subscription(type(msg), topic, got.append, qos)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    pub.publish(msg)
    deadline = time.monotonic() + 20.0
    while not got and time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.05)
    ex.remove_node(node)
    node.destroy_subscription(sub)
    node.destroy_publisher(pub)
    assert got, f"no {type(msg).__name__} received within 20 s"
    assert fields(got[0]) == fields(msg)
    assert got[0] is not msg
