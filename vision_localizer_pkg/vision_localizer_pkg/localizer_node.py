"""The overhead-camera stand-in: noisy pose fixes of every active robot from ground truth.

A frame is taken at ``rate`` Hz in the ground truth's time (its stamps: sim time in a run):
at the first ``/sim/ground_truth`` (swarm_msgs/SwarmState) instant at or after each multiple of
``1 / rate`` from one period on (none at t = 0, where a paused simulator repeats its initial
state while the other nodes may still be starting), from that very message. For every robot
marked active in it and seen in this frame it publishes ``/epuck_<k>/camera_pose``
(geometry_msgs/PoseWithCovarianceStamped, frame ``world``, stamped with the ground truth's
time, or with ``restamp`` the node clock's time of the frame, as an external camera system on
wall time stamps its fixes), then ``/localizer/tick`` (std_msgs/Header, the frame's instant),
which the simulator's lock step waits for before it steps on from that instant
(``camera_lockstep_period``). The node runs no timer: which ground truth a frame shows does
not depend on how the processes were scheduled (a timer on sim time fired now and then before
the instant's ground truth had come, and took the previous one). Noise, dropouts and the
36-float covariance (x, y, yaw variances on the diagonal; z, roll and pitch unobserved) come
from ``swarm_sim_pkg.core.camera``; variances below ``variance_floor`` are raised to it, so a
zero-noise camera still reports a positive-definite covariance a filter can use.

The real camera (``source`` other than ``truth``; docs/camera.md): the fixes come from ArUco
markers in camera frames (``core.locate.MarkerLocator``: the camera's pose from the arena file's
floor markers, each robot's from its marker's plane, a covariance per fix from the geometry),
published on the same topics in the same covariance layout, so the agents do not notice the swap:

* ``image``: frames from any ROS camera driver on ``camera/image_raw`` (sensor_msgs/Image) with
  ``camera/camera_info`` (or the ``calibration`` file): the first image of each ``1 / rate``
  period of its stamps is located as it comes and its fixes stamped with its capture stamp;
  every image is then reported on ``/localizer/tick`` with its stamp (the simulated camera,
  ``camera_render_node``, runs in the simulator's lock step through it);
* a V4L2 device (``0``, ``/dev/video0``) or a video file: read by OpenCV with the ``calibration``
  file; a device is read continuously and its latest frame located every ``1 / rate`` s, stamped
  with the node clock at its capture; a file is read one frame per period.

Frames that cannot be used (an encoding not supported, a size that is not the calibration's, no
camera pose yet) are dropped and counted, never fatal; with ``annotate`` every located frame is
published with its detections drawn on ``localizer/annotated``.
"""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Any

import numpy as np
from geometry_msgs.msg import PoseWithCovarianceStamped
from rcl_interfaces.msg import IntegerRange, ParameterDescriptor
from rclpy.node import Node
from rclpy.publisher import Publisher
from sensor_msgs.msg import CameraInfo, Image
from std_msgs.msg import Header

from swarm_common import qos
from swarm_common.limits import RANGES
from swarm_common.node_util import float_param, spin_node, stamp_ns
from swarm_common.validate import CoreValueError
from swarm_msgs.msg import SwarmState
from swarm_sim_pkg.core.camera import CameraModel, yaw_to_quaternion
from vision_localizer_pkg.core.annotate import annotate
from vision_localizer_pkg.core.arena_file import load_arena
from vision_localizer_pkg.core.calibration import CameraCalibration, load_calibration
from vision_localizer_pkg.core.locate import Frame, MarkerLocator, covariance36
from vision_localizer_pkg.ros_image import (
    ImageError,
    calibration_from_info,
    config_file,
    grey_from_image,
    image_message,
)

__all__ = ["LocalizerNode", "main"]

#: indices of the x, y and yaw variances in the row-major 6 x 6 PoseWithCovariance covariance
_DIAG = (0, 7, 35)
_NS = 1_000_000_000



class LocalizerNode(Node):
    """Publishes camera fixes of the active robots at a fixed rate."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("localizer", **kwargs)
        d = self.declare_parameter
        d("rate", 1.0, float_param("camera frame rate (Hz, in the ground truth's time)", *RANGES["camera.rate"], True))
        d("noise", 0.02, float_param("position noise std per axis (m)", *RANGES["camera.noise"], True))
        d("heading_noise", 0.05, float_param("heading noise std (rad)", *RANGES["camera.heading_noise"], True))
        d("dropout", 0.0, float_param("probability that a robot is missing from a frame",
            *RANGES["camera.dropout"], True))
        d("seed", 1, ParameterDescriptor(
            description="seed of the noise and dropout draws", read_only=True,
            integer_range=[IntegerRange(from_value=0, to_value=2**31 - 1, step=1)]))
        d("restamp", False, ParameterDescriptor(
            description="stamp fixes with the node clock at the frame instead of the ground truth's stamp "
                        "(an external localizer on wall time, e.g. in front of the e-puck emulator)", read_only=True))
        d("variance_floor", 1e-8, float_param("smallest x, y (m^2) and yaw (rad^2) variance reported",
                                       1e-15, 1.0, True))
        d("source", "truth", ParameterDescriptor(
            description="truth: the stand-in (noise on /sim/ground_truth); image: camera/image_raw + camera_info; "
                        "a V4L2 device (0, /dev/video0) or a video file: the real camera", read_only=True))
        d("arena", "", ParameterDescriptor(
            description="the arena file (real camera; default: the shipped config/arena_epuck.yaml)", read_only=True))
        d("calibration", "", ParameterDescriptor(
            description="the camera's ROS calibration YAML (needed for a device or a video file; with image: "
                        "instead of camera_info)", read_only=True))
        d("fixed_camera", True, ParameterDescriptor(
            description="the camera does not move: keep its last pose for frames without a floor marker",
            read_only=True))
        d("sigma_px", 0.3, float_param("corner noise (px) the fixes' covariances assume", 0.01, 10.0, True))
        d("annotate", False, ParameterDescriptor(
            description="publish each located frame with its detections drawn on localizer/annotated", read_only=True))
        g = self.get_parameter
        self.pub: dict[int, Publisher] = {}
        self.frames = 0
        self.dropped = 0
        self.source = str(g("source").value)
        self.pub_tick = self.create_publisher(Header, "localizer/tick", qos.LOCKSTEP)
        self.period_ns = max(1, round(_NS / float(g("rate").value)))
        if self.source != "truth":
            self.last_index = -1  # the frame period of the last image located (the first may be at 0)
            self._init_camera()
            return
        self.camera = CameraModel(position_std=float(g("noise").value),
                                  heading_std=float(g("heading_noise").value),
                                  dropout_prob=float(g("dropout").value))
        self.rng = np.random.default_rng(int(g("seed").value))
        cov = self.camera.covariance()
        floor = float(g("variance_floor").value)
        for j in _DIAG:
            cov[j] = max(cov[j], floor)
        self.covariance = [float(c) for c in cov]
        self.restamp = bool(g("restamp").value)
        self.last_index = 0  # the frame period (stamp // period) of the last frame; the first is at 1
        self.create_subscription(SwarmState, "sim/ground_truth", self._on_truth, qos.SENSOR)
        self.get_logger().info(
            f"camera: {g('rate').value:g} Hz, noise {self.camera.position_std:g} m / "
            f"{self.camera.heading_std:g} rad, dropout {self.camera.dropout_prob:g}")

    def _on_truth(self, msg: SwarmState) -> None:
        n = len(msg.ids)
        if not (len(msg.active) == len(msg.x) == len(msg.y) == len(msg.theta) == n):
            self.get_logger().error("ground truth ignored: ids, active, x, y and theta differ in length",
                                    throttle_duration_sec=5.0)
            return
        for k in msg.ids:  # publishers made as soon as a robot appears, so discovery is done by its first fix
            if int(k) not in self.pub:
                self.pub[int(k)] = self.create_publisher(
                    PoseWithCovarianceStamped, f"epuck_{int(k)}/camera_pose", qos.SENSOR_RELIABLE)
        index = stamp_ns(msg.header.stamp) // self.period_ns
        if index <= self.last_index:
            return  # no frame due (or the instant repeated)
        self.last_index = index
        fixed: list[int] = []
        try:
            fixed = self._frame(msg)
        finally:  # report the instant done, and whom it fixed (the simulator's lock step waits for it)
            self.pub_tick.publish(Header(stamp=msg.header.stamp, frame_id=",".join(map(str, fixed))))

    def _frame(self, gt: SwarmState) -> list[int]:
        """Publish this instant's fixes; the robots fixed."""
        if not gt.ids:
            return []
        poses = np.column_stack([np.asarray(gt.x, dtype=float), np.asarray(gt.y, dtype=float),
                                 np.asarray(gt.theta, dtype=float)])
        ok = np.all(np.isfinite(poses), axis=1)
        fixes = self.camera.observe(np.where(ok[:, None], poses, 0.0), self.rng)
        quat = yaw_to_quaternion(np.nan_to_num(fixes.poses[:, 2]))
        self.frames += 1
        stamp = self.get_clock().now().to_msg() if self.restamp else gt.header.stamp
        fixed = []
        for i, k in enumerate(gt.ids):
            if not (gt.active[i] and fixes.seen[i] and ok[i]):
                continue
            fixed.append(int(k))
            m = PoseWithCovarianceStamped()
            m.header.stamp = stamp
            m.header.frame_id = "world"
            p = m.pose.pose
            p.position.x, p.position.y = float(fixes.poses[i, 0]), float(fixes.poses[i, 1])
            p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w = (float(q) for q in quat[i])
            m.pose.covariance = self.covariance
            self.pub[int(k)].publish(m)
        return fixed

    # -- the real camera ---------------------------------------------------------------------
    def _init_camera(self) -> None:
        g = self.get_parameter
        arena_path = Path(str(g("arena").value) or config_file("arena_epuck.yaml"))
        self.arena = load_arena(arena_path)
        cal_text = str(g("calibration").value)
        self.calibration: CameraCalibration | None = load_calibration(Path(cal_text)) if cal_text else None
        self.fixed = bool(g("fixed_camera").value)
        self.sigma_px = float(g("sigma_px").value)
        self.locator: MarkerLocator | None = None
        self.pub_annotated = (self.create_publisher(Image, "localizer/annotated", qos.IMAGE)
                              if bool(g("annotate").value) else None)
        for m in self.arena.robots.values():  # every marked robot's topic from the start (discovery)
            self.pub[m.robot_id] = self.create_publisher(PoseWithCovarianceStamped,
                                                         f"epuck_{m.robot_id}/camera_pose", qos.SENSOR_RELIABLE)
        if self.calibration is not None:
            self.locator = MarkerLocator(self.calibration, self.arena, fixed_camera=self.fixed, sigma_px=self.sigma_px)
        if self.source == "image":
            self.create_subscription(CameraInfo, "camera/camera_info", self._on_info, qos.IMAGE)
            self.create_subscription(Image, "camera/image_raw", self._on_image, qos.IMAGE)
            what = "camera/image_raw"
        else:
            what = self._open_capture()
        self.get_logger().info(
            f"camera: ArUco markers of {arena_path.name} ({len(self.arena.robots)} robots, "
            f"{len(self.arena.floor)} floor markers) in {what}"
            + (f", calibration {self.calibration.name} {self.calibration.width}x{self.calibration.height}"
               if self.calibration is not None else ", calibration from camera_info"))

    def _open_capture(self) -> str:
        import cv2

        if self.calibration is None:
            raise CoreValueError(f"source {self.source!r}: a device or a video file needs the calibration parameter "
                                 "(a ROS calibration YAML; ./scripts/swarm camera calibrate makes one)")
        spec: int | str = int(self.source) if self.source.isdigit() else self.source
        self.is_file = isinstance(spec, str) and Path(spec).is_file()
        if isinstance(spec, str) and not self.is_file and not spec.startswith("/dev/"):
            raise CoreValueError(f"source {self.source!r}: no such video file or device")
        self.capture = cv2.VideoCapture(spec)
        if not self.capture.isOpened():
            raise CoreValueError(f"source {self.source!r}: OpenCV cannot open it as a camera or video")
        self.latest: tuple[Any, np.ndarray] | None = None
        self.lock = threading.Lock()
        self.ended = False
        if not self.is_file:  # a live camera: read continuously, keep the latest frame (drivers queue frames)
            self.reader = threading.Thread(target=self._read_device, daemon=True)
            self.reader.start()
        self.create_timer(1.0 / float(self.get_parameter("rate").value), self._on_period)
        return f"{'video file' if self.is_file else 'device'} {self.source}"

    def destroy_node(self) -> None:
        capture = getattr(self, "capture", None)
        if capture is not None:
            self.ended = True  # the reader thread stops at its next frame
            reader = getattr(self, "reader", None)
            if reader is not None:
                reader.join(timeout=2.0)
            capture.release()
        super().destroy_node()

    def _read_device(self) -> None:
        while not self.ended:
            ok, img = self.capture.read()
            if not ok:
                self.ended = True
                break
            with self.lock:
                self.latest = (self.get_clock().now().to_msg(), img)

    def _on_period(self) -> None:
        if self.is_file:
            if self.ended:
                return
            ok, img = self.capture.read()
            if not ok:
                self.ended = True
                self.get_logger().info(f"{self.source}: end of the video after {self.frames} frames")
                return
            self._locate_counted(img, self.get_clock().now().to_msg())
            return
        with self.lock:
            got, self.latest = self.latest, None
        if got is None:
            if self.ended:
                self.get_logger().error(f"{self.source}: the camera stopped delivering frames",
                                        throttle_duration_sec=10.0)
            return
        self._locate_counted(got[1], got[0])

    def _locate_counted(self, img: np.ndarray, stamp: Any) -> None:
        try:
            self._locate(img, stamp)
        except ImageError as exc:
            self.dropped += 1
            self.get_logger().warning(f"frame dropped ({self.dropped} so far): {exc}", throttle_duration_sec=5.0)

    def _on_info(self, msg: CameraInfo) -> None:
        if self.calibration is not None and self.locator is not None:
            return  # the calibration file wins over camera_info
        try:
            cal = calibration_from_info(msg)
        except ImageError as exc:
            self.get_logger().error(str(exc), throttle_duration_sec=10.0)
            return
        if self.locator is None or self.locator.calibration.width != cal.width or not np.array_equal(
                self.locator.calibration.k, cal.k) or not np.array_equal(self.locator.calibration.d, cal.d):
            self.locator = MarkerLocator(cal, self.arena, fixed_camera=self.fixed, sigma_px=self.sigma_px)

    def _on_image(self, msg: Image) -> None:
        self.fixed_ids: list[int] = []
        try:
            index = stamp_ns(msg.header.stamp) // self.period_ns
            if index <= self.last_index:
                return  # a faster camera than rate: one image per period is located
            self.last_index = index
            self._locate_counted(grey_from_image(msg), msg.header.stamp)
        except ImageError as exc:
            self.dropped += 1
            self.get_logger().warning(f"frame dropped ({self.dropped} so far): {exc}", throttle_duration_sec=5.0)
        finally:  # report the instant done, and whom it fixed (the simulator's lock step waits for it)
            self.pub_tick.publish(Header(stamp=msg.header.stamp, frame_id=",".join(map(str, self.fixed_ids))))

    def _locate(self, img: np.ndarray, stamp: Any) -> None:
        if self.locator is None:
            raise ImageError("no calibration yet (nothing on camera/camera_info and no calibration parameter)")
        try:
            frame = self.locator.locate(img, "frame")
        except CoreValueError as exc:  # e.g. a frame of another size than the calibration's
            raise ImageError(str(exc)) from exc
        self.frames += 1
        if frame.camera is None:
            self.dropped += 1
        for w in frame.warnings:
            self.get_logger().warning(w, throttle_duration_sec=10.0)
        self._publish_fixes(frame, stamp)
        if self.pub_annotated is not None:
            grey = self.locator.check_image(img)  # the frame as grey (a device gives BGR)
            self.pub_annotated.publish(image_message(annotate(grey, frame, self.locator), stamp, "overhead_camera"))

    def _publish_fixes(self, frame: Frame, stamp: Any) -> None:
        floor = float(self.get_parameter("variance_floor").value)
        self.fixed_ids = []
        for f in frame.robots:
            pub = self.pub.get(f.robot_id)
            if pub is None:
                continue
            self.fixed_ids.append(f.robot_id)
            m = PoseWithCovarianceStamped()
            m.header.stamp = stamp
            m.header.frame_id = "world"
            p = m.pose.pose
            p.position.x, p.position.y = f.x, f.y
            q = yaw_to_quaternion(f.yaw)
            p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w = (float(v) for v in q)
            cov = covariance36(f.cov)
            for j in _DIAG:
                cov[j] = max(cov[j], floor)
            m.pose.covariance = cov
            pub.publish(m)


def main(args: list[str] | None = None) -> None:
    spin_node(LocalizerNode, args)


if __name__ == "__main__":
    main()
