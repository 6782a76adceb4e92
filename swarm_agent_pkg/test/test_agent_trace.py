"""One agent's control cycle against a recorded trace: the same scripted inputs (odometry,
camera fixes, neighbours' packets, goal, times) must give the same commands, broadcasts and
estimates, value for value. The trace was recorded from the agent node before its per-cycle
logic moved into ``swarm_agent_pkg.core.agent`` (issue 11), so it pins "same results as today".

Regenerate (only when a change of behaviour is intended) with
``SWARM_RECORD_TRACE=1 pytest swarm_agent_pkg/test/test_agent_trace.py``.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from geometry_msgs.msg import PoseWithCovarianceStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from swarm_agent_pkg.agent_node import AgentNode  # noqa: E402
from swarm_agent_pkg.core.estimators import ConsensusEstimator  # noqa: E402
from swarm_agent_pkg.core.packets import pack_blocks, pack_ledger  # noqa: E402
from swarm_msgs.msg import FormationGoal, RadioPacket  # noqa: E402

TRACE = Path(__file__).resolve().parent / "data" / "agent_trace.npz"
CASES = {
    "epuck_ledger": dict(controller="first_order", exchange="ledger", robot_model="epuck", weight_scheme="equal"),
    "epuck_central_law_plain": dict(controller="first_order_central", exchange="plain", robot_model="epuck",
                                    weight_scheme="metropolis"),
    "point_second_order": dict(controller="second_order_pi", exchange="ledger", robot_model="point",
                               weight_scheme="inverse_distance", damping=1.0, zeta_gain=0.5),
}


class Capture:
    def __init__(self) -> None:
        self.msgs: list[Any] = []

    def publish(self, msg: Any) -> None:
        self.msgs.append(msg)


def quat(yaw: float) -> tuple[float, float, float, float]:
    return 0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)


def run_case(name: str) -> dict[str, np.ndarray]:
    opts = CASES[name]
    params = [Parameter("robot_id", value=2), Parameter("rate_hz", value=10.0), Parameter("broadcast_hz", value=5.0),
              Parameter("gamma", value=0.6), Parameter("a0", value=1.0), Parameter("b0", value=0.5),
              Parameter("neighbor_timeout", value=0.35), Parameter("edge_hold", value=0.25),
              # the trace predates the delay-aware gains; its scripted packets are old enough to
              # trigger them (the scale itself: test_estimators.py, test_agent_core.py)
              Parameter("delay_aware", value=False),
              # and the avoidance of stale and silent neighbours (test_agent_core.py)
              Parameter("avoid_predict", value=False), Parameter("avoid_hold", value=0.0)]
    params += [Parameter(k, value=v) for k, v in opts.items()]
    node = AgentNode(parameter_overrides=params)
    cmd, tx, est = Capture(), Capture(), Capture()
    node.pub_cmd, node.pub_tx, node.pub_est, node.pub_tick = cmd, tx, est, Capture()
    rng = np.random.default_rng(7)
    estimator = ConsensusEstimator("PI", 0.6, 5)
    goal = FormationGoal()
    goal.f_star = [0.05, -0.02, 0.1, 0.01, 0.08]
    goal.gamma_diag = [2.0, 2.0, 4.0, 4.0, 4.0]
    goal.lambda_diag = [0.0] * 5
    pose = np.array([0.3, -0.2, 0.7])
    try:
        for step in range(120):
            t = 0.1 * (step + 1)
            node._now = lambda t=t: t  # type: ignore[method-assign]  # packets are received at t
            pose = pose + np.array([0.004 * math.cos(pose[2]), 0.004 * math.sin(pose[2]), 0.03])
            odom = Odometry()
            odom.header.stamp.sec, odom.header.stamp.nanosec = int(t), round((t % 1) * 1e9) % 10**9
            odom.pose.pose.position.x, odom.pose.pose.position.y = float(pose[0] + 0.1), float(pose[1])
            odom.pose.pose.orientation.x, odom.pose.pose.orientation.y, odom.pose.pose.orientation.z, \
                odom.pose.pose.orientation.w = quat(float(pose[2]))
            node._on_odom(odom)
            if step % 10 == 3:  # a camera fix, 1 Hz
                fix = PoseWithCovarianceStamped()
                fix.header.stamp = odom.header.stamp
                noisy = pose + rng.normal(0, [0.01, 0.01, 0.02])
                fix.pose.pose.position.x, fix.pose.pose.position.y = float(noisy[0]), float(noisy[1])
                q = quat(float(noisy[2]))
                fix.pose.pose.orientation.x, fix.pose.pose.orientation.y, fix.pose.pose.orientation.z, \
                    fix.pose.pose.orientation.w = q
                cov = [0.0] * 36
                cov[0] = cov[7] = 1e-4
                cov[35] = 4e-4
                fix.pose.covariance = cov
                node._on_fix(fix)
            if step == 15:
                node._on_goal(goal)
            for sender in (0, 1, 5):
                if sender == 5 and 40 <= step < 70:
                    continue  # a neighbour that falls silent and comes back
                if rng.random() < 0.3:
                    continue  # lost
                pkt = RadioPacket()
                pkt.sender, pkt.seq = sender, step
                ref = pose[:2] + rng.normal(0, 0.15, 2)
                pkt.x, pkt.y, pkt.degree = float(ref[0]), float(ref[1]), int(rng.integers(1, 4))
                states = rng.normal(0, 0.05, estimator.message_size)
                blocks: list[tuple[str, object]] = [("agent", (0.0, 0.0, 1.0)), *zip(  # at rest, unscaled
                    [n for n, _ in estimator.layout], np.split(states, len(estimator.layout)), strict=True)]
                if opts["exchange"] == "ledger":
                    peers = [2, 3] if sender != 1 else [4]
                    blocks += pack_ledger(peers, rng.normal(0, 0.01, (len(peers), estimator.message_size)))
                names, sizes, data = pack_blocks(blocks)
                pkt.layout_names, pkt.layout_sizes, pkt.data = names, sizes, data
                node._on_packet(pkt)
            node._cycle(t)
    finally:
        node.destroy_node()
    for m in tx.msgs:  # the trace predates the agent block (test_agent_core.py checks it): compare the rest
        assert m.layout_names[0] == "agent" and m.layout_sizes[0] == 3
        m.layout_names, m.layout_sizes, m.data = m.layout_names[1:], m.layout_sizes[1:], m.data[3:]
    out = {
        "cmd": np.array([[m.linear.x, m.linear.y, m.angular.z] for m in cmd.msgs]),
        "tx": np.array([[m.x, m.y, m.degree, m.seq, len(m.data)] for m in tx.msgs]),
        "tx_data": np.concatenate([np.asarray(m.data, dtype=float) for m in tx.msgs]),
        "tx_layout": np.array([",".join(f"{n}:{k}" for n, k in zip(m.layout_names, m.layout_sizes, strict=True))
                               for m in tx.msgs]),
        "est": np.array([[*m.f_hat, m.x, m.y, m.theta, m.ref_x, m.ref_y, m.neighbor_count, m.rejected_packets]
                         for m in est.msgs]),
    }
    return out


@pytest.fixture(scope="module")
def ros():
    rclpy.init()
    yield
    rclpy.try_shutdown()


@pytest.mark.parametrize("name", sorted(CASES))
def test_cycle_matches_the_recorded_trace(ros, name: str) -> None:
    got = run_case(name)
    if os.environ.get("SWARM_RECORD_TRACE"):
        old = dict(np.load(TRACE, allow_pickle=False)) if TRACE.exists() else {}
        old.update({f"{name}/{k}": v for k, v in got.items()})
        TRACE.parent.mkdir(exist_ok=True)
        np.savez(TRACE, **old)
        pytest.skip("trace recorded")
    want = np.load(TRACE, allow_pickle=False)
    assert got["cmd"].shape[0] > 90 and np.abs(got["cmd"]).max() > 0  # it did drive
    for k, v in got.items():
        ref = want[f"{name}/{k}"]
        assert v.shape == ref.shape, (k, v.shape, ref.shape)
        if v.dtype.kind == "U":
            assert (v == ref).all(), k
        else:
            np.testing.assert_array_equal(v, ref, err_msg=k)
