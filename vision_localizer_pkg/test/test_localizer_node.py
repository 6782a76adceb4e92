"""The localizer node spun in-process with real rclpy: noise statistics, inactive robots, covariance."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from builtin_interfaces.msg import Time  # noqa: E402
from geometry_msgs.msg import PoseWithCovarianceStamped  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402

from swarm_common import qos  # noqa: E402
from swarm_msgs.msg import SwarmState  # noqa: E402
from vision_localizer_pkg.localizer_node import LocalizerNode  # noqa: E402

DOMAIN_ID = 223  # outside the runner's 10..209 so a concurrent run cannot cross-talk
TRUTH = {0: (0.3, -0.2, 3.1, True), 1: (1.0, 1.0, 0.0, False), 2: (-0.5, 0.4, -1.0, True)}


@pytest.fixture
def ctx(monkeypatch):
    monkeypatch.setenv("ROS_DOMAIN_ID", str(DOMAIN_ID))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    rclpy.init(domain_id=DOMAIN_ID)
    yield
    rclpy.try_shutdown()


def yaw(q) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def run(params, frames, rate=10.0):
    """Spin a localizer on sim time for ``frames`` camera periods; returns fixes by robot id."""
    node = LocalizerNode(parameter_overrides=[
        Parameter("use_sim_time", value=True), Parameter("rate", value=rate),
        *(Parameter(k, value=v) for k, v in params.items())])
    io = rclpy.create_node("io")
    pub_clock = io.create_publisher(Clock, "/clock", qos.COMMAND)
    pub_gt = io.create_publisher(SwarmState, "/sim/ground_truth", qos.SENSOR)
    fixes: dict[int, list[PoseWithCovarianceStamped]] = {k: [] for k in TRUTH}
    for k in TRUTH:
        io.create_subscription(PoseWithCovarianceStamped, f"/epuck_{k}/camera_pose", fixes[k].append, qos.SENSOR)
    gt = SwarmState()
    gt.header.stamp = Time(sec=7, nanosec=250_000_000)
    gt.header.frame_id = "world"
    gt.ids = list(TRUTH)
    gt.x, gt.y, gt.theta = ([float(v[j]) for v in TRUTH.values()] for j in range(3))
    gt.active = [v[3] for v in TRUTH.values()]
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    ex.add_node(io)
    period_ns = round(1e9 / rate)
    t_ns = 10 * 10**9

    def clock():
        pub_clock.publish(Clock(clock=Time(sec=t_ns // 10**9, nanosec=t_ns % 10**9)))

    def spin_until(cond, timeout=10.0, every=None):
        end = time.monotonic() + timeout
        last = 0.0
        while not cond() and time.monotonic() < end:
            if every is not None and time.monotonic() - last > 0.05:
                last = time.monotonic()
                every()
            ex.spin_once(timeout_sec=0.002)
        return cond()

    try:
        # ground truth in, publishers matched (the localizer makes them when a robot appears)
        def world():
            clock()
            pub_gt.publish(gt)

        assert spin_until(lambda: node.truth is not None and all(
            k in node.pub and node.pub[k].get_subscription_count() > 0 for k in TRUTH), every=world)
        start = node.frames
        for i in range(frames):  # one camera frame per clock period (re-sent in case it is lost)
            t_ns += period_ns
            assert spin_until(lambda i=i: node.frames >= start + i + 1, timeout=5.0, every=clock)
        spin_until(lambda: False, timeout=0.1)
        return fixes, node.frames - start
    finally:
        ex.shutdown()
        node.destroy_node()
        io.destroy_node()


def test_noise_statistics_inactive_robots_and_covariance(ctx):
    noise, heading_noise = 0.03, 0.1
    fixes, frames = run({"noise": noise, "heading_noise": heading_noise, "seed": 5}, frames=300)
    assert fixes[1] == []  # switched off: never seen
    for k in (0, 2):
        got = fixes[k]
        assert len(got) >= 0.95 * frames  # no dropout (best-effort transport may lose a few)
        x0, y0, th0, _ = TRUTH[k]
        ex = np.array([f.pose.pose.position.x - x0 for f in got])
        ey = np.array([f.pose.pose.position.y - y0 for f in got])
        eth = np.array([math.remainder(yaw(f.pose.pose.orientation) - th0, 2 * math.pi) for f in got])
        n = len(got)
        for err, std in ((ex, noise), (ey, noise), (eth, heading_noise)):
            assert abs(err.mean()) < 4 * std / math.sqrt(n)
            assert err.std(ddof=1) == pytest.approx(std, rel=4 / math.sqrt(2 * n))
        f = got[-1]
        assert f.header.frame_id == "world"
        assert (f.header.stamp.sec, f.header.stamp.nanosec) == (7, 250_000_000)  # ground-truth time
        assert f.pose.pose.position.z == 0.0
        cov = np.array(f.pose.covariance).reshape(6, 6)
        assert np.allclose(np.diag(cov), [noise**2, noise**2, 1e6, 1e6, 1e6, heading_noise**2])
        assert np.count_nonzero(cov - np.diag(np.diag(cov))) == 0
    # robots 0 and 2 get independent noise
    n = min(len(fixes[0]), len(fixes[2]))
    a = np.array([f.pose.pose.position.x for f in fixes[0][:n]])
    b = np.array([f.pose.pose.position.x for f in fixes[2][:n]])
    assert abs(np.corrcoef(a, b)[0, 1]) < 4 / math.sqrt(n)


def test_zero_noise_reports_the_variance_floor_and_dropout_thins_frames(ctx):
    fixes, frames = run({"noise": 0.0, "heading_noise": 0.0, "dropout": 0.5, "seed": 3}, frames=200, rate=20.0)
    for k in (0, 2):
        got = fixes[k]
        frac = len(got) / frames
        assert abs(frac - 0.5) < 4 * math.sqrt(0.25 / frames)
        f = got[-1]
        assert f.pose.pose.position.x == TRUTH[k][0] and f.pose.pose.position.y == TRUTH[k][1]
        assert yaw(f.pose.pose.orientation) == pytest.approx(TRUTH[k][2], abs=1e-12)
        cov = np.array(f.pose.covariance)
        assert cov[0] == cov[7] == cov[35] == 1e-8  # variance_floor
    assert fixes[1] == []
