"""The localizer node spun in-process with real rclpy: frame instants and their reports, noise statistics,
inactive robots, covariance."""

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
from std_msgs.msg import Header  # noqa: E402

from swarm_common import qos  # noqa: E402
from swarm_msgs.msg import SwarmState  # noqa: E402
from vision_localizer_pkg.localizer_node import LocalizerNode  # noqa: E402

TRUTH = {0: (0.3, -0.2, 3.1, True), 1: (1.0, 1.0, 0.0, False), 2: (-0.5, 0.4, -1.0, True)}


def yaw(q) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def stamp_ns(header) -> int:
    return header.stamp.sec * 10**9 + header.stamp.nanosec


def run(params, frames, rate=10.0):
    """Feed a localizer ground truth for ``frames`` camera periods; returns the fixes by robot id,
    the frame instants and the ``/localizer/tick`` reports.

    The ground truth comes twice per period, 0.3 and 0.8 of a period after each multiple: a
    frame is the first instant at or after the multiple, so only the first of the two makes one.
    At t = 0 (where a paused simulator repeats its initial state) there is no frame."""
    node = LocalizerNode(parameter_overrides=[
        Parameter("rate", value=rate), *(Parameter(k, value=v) for k, v in params.items())])
    io = rclpy.create_node("io")
    pub_gt = io.create_publisher(SwarmState, "/sim/ground_truth", qos.SENSOR)
    fixes: dict[int, list[PoseWithCovarianceStamped]] = {k: [] for k in TRUTH}
    for k in TRUTH:
        io.create_subscription(PoseWithCovarianceStamped, f"/epuck_{k}/camera_pose", fixes[k].append, qos.SENSOR)
    ticks: list[Header] = []
    io.create_subscription(Header, "/localizer/tick", ticks.append, qos.LOCKSTEP)
    gt = SwarmState()
    gt.header.frame_id = "world"
    gt.ids = list(TRUTH)
    gt.x, gt.y, gt.theta = ([float(v[j]) for v in TRUTH.values()] for j in range(3))
    gt.active = [v[3] for v in TRUTH.values()]
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    ex.add_node(io)
    period_ns = round(1e9 / rate)

    def truth_at(t_ns):
        gt.header.stamp = Time(sec=t_ns // 10**9, nanosec=t_ns % 10**9)
        pub_gt.publish(gt)

    def spin_until(cond, timeout=10.0, every=None):
        end = time.monotonic() + timeout
        last = 0.0
        while not cond() and time.monotonic() < end:
            if every is not None and time.monotonic() - last > 0.05:  # re-sent: best effort may lose it
                last = time.monotonic()
                every()
            ex.spin_once(timeout_sec=0.002)
        return cond()

    try:
        # ground truth at t = 0 in, publishers matched (the localizer makes them when a robot appears)
        assert spin_until(lambda: all(k in node.pub and node.pub[k].get_subscription_count() > 0 for k in TRUTH)
                          and io.count_publishers("/localizer/tick") > 0 and node.pub_tick.get_subscription_count() > 0,
                          every=lambda: truth_at(0))
        spin_until(lambda: False, timeout=0.1, every=lambda: truth_at(0))
        assert node.frames == 0 and ticks == []  # no frame at t = 0
        instants = []
        for i in range(frames):
            t_ns = (i + 1) * period_ns + 3 * period_ns // 10
            instants.append(t_ns)
            assert spin_until(lambda i=i: node.frames >= i + 1, timeout=5.0, every=lambda t=t_ns: truth_at(t))
            truth_at(t_ns + period_ns // 2)  # later in the same period: no frame
        assert spin_until(lambda: len(ticks) >= frames, timeout=5.0)
        spin_until(lambda: False, timeout=0.1)
        assert node.frames == frames
        return fixes, instants, ticks
    finally:
        ex.shutdown()
        node.destroy_node()
        io.destroy_node()


def test_noise_statistics_inactive_robots_and_covariance(ros_ctx):
    noise, heading_noise = 0.03, 0.1
    fixes, instants, ticks = run({"noise": noise, "heading_noise": heading_noise, "seed": 5}, frames=300)
    frames = len(instants)
    assert [stamp_ns(m) for m in ticks] == instants  # one report per frame, at its instant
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
        assert set(stamp_ns(m.header) for m in got) <= set(instants)  # stamped with the frames' ground-truth time
        assert stamp_ns(f.header) == instants[-1]
        assert f.pose.pose.position.z == 0.0
        cov = np.array(f.pose.covariance).reshape(6, 6)
        assert np.allclose(np.diag(cov), [noise**2, noise**2, 1e6, 1e6, 1e6, heading_noise**2])
        assert np.count_nonzero(cov - np.diag(np.diag(cov))) == 0
    # robots 0 and 2 get independent noise
    n = min(len(fixes[0]), len(fixes[2]))
    a = np.array([f.pose.pose.position.x for f in fixes[0][:n]])
    b = np.array([f.pose.pose.position.x for f in fixes[2][:n]])
    assert abs(np.corrcoef(a, b)[0, 1]) < 4 / math.sqrt(n)


def test_zero_noise_reports_the_variance_floor_and_dropout_thins_frames(ros_ctx):
    fixes, instants, _ = run({"noise": 0.0, "heading_noise": 0.0, "dropout": 0.5, "seed": 3}, frames=200, rate=20.0)
    frames = len(instants)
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
