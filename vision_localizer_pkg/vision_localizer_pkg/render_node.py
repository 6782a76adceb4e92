"""The simulated overhead camera: frames rendered from the ground truth, as a camera driver publishes them.

At ``rate`` Hz in the ground truth's time (the same instants as the camera stand-in: the first
``/sim/ground_truth`` at or after each multiple of ``1 / rate``, from one period on) it renders
every robot of that message (switched-off robots are still on the floor) with
``core.render.OverheadRenderer``: the arena file's markers, the calibration's intrinsics and
distortion, the camera ``height`` m above ``(camera_x, camera_y)`` and tilted ``tilt`` deg toward
``tilt_toward``, blur, noise and uneven light. It publishes ``camera/image_raw``
(sensor_msgs/Image, mono8) and ``camera/camera_info`` (sensor_msgs/CameraInfo), both stamped with
the ground truth's time and frame ``overhead_camera``; ``localizer_node`` with ``source: image``
finds the robots in them and reports the instant on ``/localizer/tick`` (the simulator's lock
step waits for it). The localizer is not told the camera's pose: it finds it from the floor
markers, as with a real camera.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from rcl_interfaces.msg import IntegerRange, ParameterDescriptor
from rclpy.node import Node
from sensor_msgs.msg import CameraInfo, Image

from swarm_common import qos
from swarm_common.limits import RANGES
from swarm_common.node_util import float_param, spin_node, stamp_ns
from swarm_msgs.msg import SwarmState
from vision_localizer_pkg.core.arena_file import load_arena
from vision_localizer_pkg.core.calibration import load_calibration
from vision_localizer_pkg.core.camera_model import PinholeCamera, look_down_rotation
from vision_localizer_pkg.core.render import ImageEffects, OverheadRenderer
from vision_localizer_pkg.ros_image import camera_info, config_file, image_message

__all__ = ["FRAME_ID", "RenderNode", "main"]

FRAME_ID = "overhead_camera"
_NS = 1_000_000_000


class RenderNode(Node):
    """Renders and publishes overhead frames at the camera instants (module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("camera_render", **kwargs)
        d = self.declare_parameter
        ro = True
        d("calibration", "", ParameterDescriptor(
            description="the camera's ROS calibration YAML (default: the shipped config/camera_overhead.yaml)",
            read_only=ro))
        d("arena", "", ParameterDescriptor(
            description="the arena file (default: the shipped config/arena_epuck.yaml)", read_only=ro))
        d("rate", 1.0, float_param("frame rate (Hz, in the ground truth's time)", *RANGES["camera.rate"], ro))
        d("camera_x", 0.0, float_param("the camera's x (m)", -100.0, 100.0, ro))
        d("camera_y", 0.0, float_param("the camera's y (m)", -100.0, 100.0, ro))
        d("height", 2.0, float_param("the camera's height above the floor (m)", *RANGES["camera.height"], ro))
        d("tilt", 4.0, float_param("the optical axis's tilt from vertical (deg)", *RANGES["camera.tilt"], ro))
        d("tilt_toward", 30.0, float_param("the direction the axis leans toward (deg from +x)", -360.0, 360.0, ro))
        d("blur", 0.8, float_param("Gaussian blur sigma (px)", *RANGES["camera.blur"], ro))
        d("image_noise", 2.0, float_param("sensor noise std (grey levels)", *RANGES["camera.image_noise"], ro))
        d("vignette", 0.25, float_param("light lost at the image corners (fraction)", 0.0, 0.95, ro))
        d("gradient", 0.15, float_param("light change left to right (fraction)", 0.0, 0.95, ro))
        d("seed", 1, ParameterDescriptor(description="seed of the image noise", read_only=ro,
                                         integer_range=[IntegerRange(from_value=0, to_value=2**31 - 1, step=1)]))
        g = self.get_parameter
        cal_path = Path(str(g("calibration").value) or config_file("camera_overhead.yaml"))
        arena_path = Path(str(g("arena").value) or config_file("arena_epuck.yaml"))
        self.calibration = load_calibration(cal_path)
        arena = load_arena(arena_path)
        cal = self.calibration
        cam = PinholeCamera(cal.k, cal.d, cal.width, cal.height,
                            look_down_rotation(math.radians(float(g("tilt").value)),
                                               math.radians(float(g("tilt_toward").value))),
                            np.array([float(g("camera_x").value), float(g("camera_y").value),
                                      float(g("height").value)]))
        effects = ImageEffects(blur=float(g("blur").value), noise=float(g("image_noise").value),
                               vignette=float(g("vignette").value), gradient=float(g("gradient").value))
        self.renderer = OverheadRenderer(cam, arena, effects)
        self.renderer.background()  # the floor is cast once, before the first frame is due
        self.rng = np.random.default_rng(int(g("seed").value))
        self.period_ns = max(1, round(_NS / float(g("rate").value)))
        self.last_index = 0
        self.frames = 0
        self.pub_image = self.create_publisher(Image, "camera/image_raw", qos.IMAGE)
        self.pub_info = self.create_publisher(CameraInfo, "camera/camera_info", qos.IMAGE)
        self.create_subscription(SwarmState, "sim/ground_truth", self._on_truth, qos.SENSOR)
        self.get_logger().info(
            f"rendering {cal.width}x{cal.height} frames at {g('rate').value:g} Hz from {cal_path.name} and "
            f"{arena_path.name}: camera {g('height').value:g} m up, tilted {g('tilt').value:g} deg, "
            f"{len(arena.robots)} robot markers, {len(arena.floor)} floor markers")

    def _on_truth(self, msg: SwarmState) -> None:
        n = len(msg.ids)
        if not (len(msg.x) == len(msg.y) == len(msg.theta) == n):
            self.get_logger().error("ground truth ignored: ids, x, y and theta differ in length",
                                    throttle_duration_sec=5.0)
            return
        index = stamp_ns(msg.header.stamp) // self.period_ns
        if index <= self.last_index:
            return
        self.last_index = index
        robots = [(int(k), float(x), float(y), float(t)) for k, x, y, t in zip(msg.ids, msg.x, msg.y, msg.theta,
                                                                               strict=True)
                  if math.isfinite(x) and math.isfinite(y) and math.isfinite(t)]
        img = self.renderer.render(robots, self.rng)
        self.frames += 1
        self.pub_info.publish(camera_info(self.calibration, msg.header.stamp, FRAME_ID))
        self.pub_image.publish(image_message(img, msg.header.stamp, FRAME_ID))


def main(args: list[str] | None = None) -> None:
    spin_node(RenderNode, args)


if __name__ == "__main__":
    main()
