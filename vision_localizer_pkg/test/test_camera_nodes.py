"""The real camera path with real rclpy, in-process: camera_render_node -> localizer_node (source image)
in lock step from a ground truth; a frame it cannot use is dropped and counted, its tick still sent;
a video file read one frame per period."""

from __future__ import annotations

import math
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from builtin_interfaces.msg import Time  # noqa: E402
from geometry_msgs.msg import PoseWithCovarianceStamped  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from sensor_msgs.msg import Image  # noqa: E402
from std_msgs.msg import Header  # noqa: E402
from vision_fixtures import ARENA_TEXT as ARENA  # noqa: E402
from vision_fixtures import D, K  # noqa: E402

from swarm_common import qos  # noqa: E402
from swarm_msgs.msg import SwarmState  # noqa: E402
from vision_localizer_pkg.core.arena_file import load_arena  # noqa: E402
from vision_localizer_pkg.core.calibration import CameraCalibration  # noqa: E402
from vision_localizer_pkg.core.camera_model import PinholeCamera, look_down_rotation  # noqa: E402
from vision_localizer_pkg.core.render import OverheadRenderer  # noqa: E402
from vision_localizer_pkg.localizer_node import LocalizerNode  # noqa: E402
from vision_localizer_pkg.render_node import RenderNode  # noqa: E402

TRUTH = {0: (0.2, -0.1, 0.5), 1: (-0.3, 0.15, -2.0), 2: (0.05, 0.2, 3.0)}


def yaw(q) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


@pytest.fixture
def files(tmp_path: Path) -> tuple[Path, Path]:
    arena = tmp_path / "arena.yaml"
    arena.write_text(ARENA)
    cal = tmp_path / "cam.yaml"
    CameraCalibration.from_intrinsics(640, 480, K, D, "test").save(cal)
    return arena, cal


def spin_until(ex, cond, timeout=10.0, every=None) -> bool:
    end = time.monotonic() + timeout
    last = 0.0
    while not cond() and time.monotonic() < end:
        if every is not None and time.monotonic() - last > 0.05:
            last = time.monotonic()
            every()
        ex.spin_once(timeout_sec=0.002)
    return cond()


def check_fix(msg: PoseWithCovarianceStamped, truth: tuple[float, float, float]) -> None:
    p = msg.pose.pose
    assert math.hypot(p.position.x - truth[0], p.position.y - truth[1]) < 0.005
    assert abs((yaw(p.orientation) - truth[2] + math.pi) % (2 * math.pi) - math.pi) < math.radians(3)
    cov = np.array(msg.pose.covariance).reshape(6, 6)
    assert 0 < cov[0, 0] < 1e-5 and 0 < cov[5, 5] < 1e-2 and cov[2, 2] > 1.0  # about 1 mm; z unobserved


def test_rendered_frames_located_in_lock_step(ros_ctx, files) -> None:
    arena, cal = files
    render = RenderNode(parameter_overrides=[
        Parameter("calibration", value=str(cal)), Parameter("arena", value=str(arena)), Parameter("rate", value=2.0),
        Parameter("height", value=1.0), Parameter("camera_x", value=0.02), Parameter("tilt", value=4.0)])
    loc = LocalizerNode(parameter_overrides=[
        Parameter("source", value="image"), Parameter("arena", value=str(arena)), Parameter("annotate", value=True)])
    io = rclpy.create_node("io")
    pub_gt = io.create_publisher(SwarmState, "/sim/ground_truth", qos.SENSOR)
    pub_img = io.create_publisher(Image, "/camera/image_raw", qos.IMAGE)
    fixes: dict[int, list[PoseWithCovarianceStamped]] = {k: [] for k in TRUTH}
    for k in TRUTH:
        io.create_subscription(PoseWithCovarianceStamped, f"/epuck_{k}/camera_pose", fixes[k].append, qos.SENSOR)
    ticks: list[Header] = []
    io.create_subscription(Header, "/localizer/tick", ticks.append, qos.LOCKSTEP)
    annotated: list[Image] = []
    io.create_subscription(Image, "/localizer/annotated", annotated.append, qos.IMAGE)
    rendered: list[Image] = []
    io.create_subscription(Image, "/camera/image_raw", rendered.append, qos.IMAGE)
    gt = SwarmState()
    gt.ids = list(TRUTH)
    gt.x, gt.y, gt.theta = ([float(v[j]) for v in TRUTH.values()] for j in range(3))
    gt.active = [True, False, True]  # a switched-off robot is still on the floor: seen
    ex = SingleThreadedExecutor()
    for n in (render, loc, io):
        ex.add_node(n)

    def truth_at(t_ns: int) -> None:
        gt.header.stamp = Time(sec=t_ns // 10**9, nanosec=t_ns % 10**9)
        pub_gt.publish(gt)

    try:
        assert spin_until(ex, lambda: render.pub_image.get_subscription_count() > 0
                          and loc.pub_tick.get_subscription_count() > 0 and pub_gt.get_subscription_count() > 0
                          and all(loc.pub[k].get_subscription_count() > 0 for k in TRUTH), every=lambda: truth_at(0))
        for i in (1, 2):
            t_ns = i * 500_000_000 + 100_000_000
            assert spin_until(ex, lambda i=i: len(ticks) >= i, every=lambda t=t_ns: truth_at(t))
            assert ticks[-1].stamp.sec * 10**9 + ticks[-1].stamp.nanosec == t_ns
        assert spin_until(ex, lambda: all(len(fixes[k]) >= 2 for k in TRUTH) and annotated)
        assert render.frames == 2 and loc.frames == 2 and loc.dropped == 0
        for k, truth in TRUTH.items():
            check_fix(fixes[k][-1], truth)
            assert fixes[k][-1].header.stamp == ticks[-1].stamp
        assert annotated[-1].encoding == "bgr8" and annotated[-1].width == 640
        # a second image in the same 1 s period (rate 1 Hz): reported, not located
        again = rendered[-1]
        again.header.stamp = Time(sec=1, nanosec=300_000_000)
        pub_img.publish(again)
        assert spin_until(ex, lambda: len(ticks) >= 3)
        assert loc.frames == 2 and ticks[-1].stamp.nanosec == 300_000_000
        # a frame it cannot use: counted and dropped, the instant still reported
        bad = Image(height=2, width=2, encoding="yuv422", step=4, data=bytes(8))
        bad.header.stamp = Time(sec=9)
        pub_img.publish(bad)
        assert spin_until(ex, lambda: len(ticks) >= 4)
        assert loc.dropped == 1 and ticks[-1].stamp.sec == 9
    finally:
        ex.shutdown()
        for n in (render, loc, io):
            n.destroy_node()


def test_video_file_source(ros_ctx, files, tmp_path: Path) -> None:
    arena_path, cal = files
    arena = load_arena(arena_path)
    cam = PinholeCamera(np.array(K), np.array(D), 640, 480, look_down_rotation(math.radians(3.0)),
                        np.array([0.0, 0.0, 1.0]))
    renderer = OverheadRenderer(cam, arena)
    rng = np.random.default_rng(2)
    video = tmp_path / "arena.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 5.0, (640, 480))
    assert writer.isOpened()
    poses = [[(k, x + 0.05 * f, y, t) for k, (x, y, t) in TRUTH.items()] for f in range(3)]
    for frame in poses:
        writer.write(cv2.cvtColor(renderer.render(frame, rng), cv2.COLOR_GRAY2BGR))
    writer.release()
    loc = LocalizerNode(parameter_overrides=[
        Parameter("source", value=str(video)), Parameter("arena", value=str(arena_path)),
        Parameter("calibration", value=str(cal)), Parameter("rate", value=20.0)])
    io = rclpy.create_node("io")
    fixes: dict[int, list[PoseWithCovarianceStamped]] = {k: [] for k in TRUTH}
    for k in TRUTH:
        io.create_subscription(PoseWithCovarianceStamped, f"/epuck_{k}/camera_pose", fixes[k].append, qos.SENSOR)
    ex = SingleThreadedExecutor()
    ex.add_node(loc)
    ex.add_node(io)
    try:
        assert spin_until(ex, lambda: loc.ended, timeout=15.0)
        spin_until(ex, lambda: all(len(v) >= 3 for v in fixes.values()), timeout=2.0)
        assert loc.frames == 3
        for k in TRUTH:
            assert len(fixes[k]) == 3
            for f in range(3):
                check_fix(fixes[k][f], poses[f][k][1:])
    finally:
        ex.shutdown()
        loc.destroy_node()
        io.destroy_node()
    with pytest.raises(ValueError, match="no such video file or device"):
        LocalizerNode(parameter_overrides=[Parameter("source", value=str(tmp_path / "none.avi")),
                                           Parameter("calibration", value=str(cal)),
                                           Parameter("arena", value=str(arena_path))])
