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

In a real deployment the same node would take the overhead camera instead: an image
pipeline (marker detection and a world homography) would produce the fixes and publish them
on the same topics with the same covariance layout; the agents would not notice the swap.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from geometry_msgs.msg import PoseWithCovarianceStamped
from rcl_interfaces.msg import IntegerRange, ParameterDescriptor
from rclpy.node import Node
from rclpy.publisher import Publisher
from std_msgs.msg import Header

from swarm_common import qos
from swarm_common.limits import RANGES
from swarm_common.node_util import float_param, spin_node, stamp_ns
from swarm_msgs.msg import SwarmState
from swarm_sim_pkg.core.camera import CameraModel, yaw_to_quaternion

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
        g = self.get_parameter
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
        self.period_ns = max(1, round(_NS / float(g("rate").value)))
        self.last_index = 0  # the frame period (stamp // period) of the last frame; the first is at 1
        self.pub: dict[int, Publisher] = {}
        self.frames = 0
        self.pub_tick = self.create_publisher(Header, "localizer/tick", qos.LOCKSTEP)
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
                    PoseWithCovarianceStamped, f"epuck_{int(k)}/camera_pose", qos.SENSOR)
        index = stamp_ns(msg.header.stamp) // self.period_ns
        if index <= self.last_index:
            return  # no frame due (or the instant repeated)
        self.last_index = index
        try:
            self._frame(msg)
        finally:  # report the instant done (the simulator's lock step waits for it)
            self.pub_tick.publish(Header(stamp=msg.header.stamp))

    def _frame(self, gt: SwarmState) -> None:
        if not gt.ids:
            return
        poses = np.column_stack([np.asarray(gt.x, dtype=float), np.asarray(gt.y, dtype=float),
                                 np.asarray(gt.theta, dtype=float)])
        ok = np.all(np.isfinite(poses), axis=1)
        fixes = self.camera.observe(np.where(ok[:, None], poses, 0.0), self.rng)
        quat = yaw_to_quaternion(np.nan_to_num(fixes.poses[:, 2]))
        self.frames += 1
        stamp = self.get_clock().now().to_msg() if self.restamp else gt.header.stamp
        for i, k in enumerate(gt.ids):
            if not (gt.active[i] and fixes.seen[i] and ok[i]):
                continue
            m = PoseWithCovarianceStamped()
            m.header.stamp = stamp
            m.header.frame_id = "world"
            p = m.pose.pose
            p.position.x, p.position.y = float(fixes.poses[i, 0]), float(fixes.poses[i, 1])
            p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w = (float(q) for q in quat[i])
            m.pose.covariance = self.covariance
            self.pub[int(k)].publish(m)


def main(args: list[str] | None = None) -> None:
    spin_node(LocalizerNode, args)


if __name__ == "__main__":
    main()
