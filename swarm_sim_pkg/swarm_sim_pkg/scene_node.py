"""The scene node: the run as ``visualization_msgs/MarkerArray`` on ``/swarm/markers``.

What it draws is ``core.scene.build_scene``'s (robots, headings, the goal's and the current
2-sigma ellipses, each agent's estimated ellipse, radio links heard lately, targets and the
swarm's estimates of them); this node only gathers its inputs and converts shapes to markers.
Stock types only, so rviz and Foxglove show it as it is, live or from the bag (the recorder
records it like any topic).

Inputs: ``/sim/ground_truth`` and ``/sim/targets`` (swarm_msgs/SwarmState), ``/swarm/goal``
(swarm_msgs/FormationGoal, latched), ``/epuck_<k>/estimate`` (swarm_msgs/AgentEstimate: ``f_hat``,
the blocks ``target_<t>`` / ``target_<t>_P`` and ``lambda2``) and ``/epuck_<k>/radio/rx`` (raw:
only the sender is read from the CDR bytes, ``rx_sender``) for each robot of ``robot_ids``.

Timing: a scene is made at ground-truth instants, in the stamps' time (sim time in a run): the
first instant at or after each multiple of ``1 / rate_hz`` (default 10 Hz, the agents' control
rate); the MarkerArray is stamped with that instant, so its robots are the ground truth of the
same stamp. Every array begins with a ``DELETEALL`` marker and then draws the whole scene (a
switched-off agent's view, an expired link simply is not drawn again). The array is written
as CDR bytes by ``marker_cdr`` (a tenth of the CPU of building rclpy messages; byte for byte
what rclpy would send). The node runs no timer
and takes no part in the lock step: it never holds the simulation up.

Besides the markers, for plots (the Foxglove layout, docs/viewing.md), at the same instants:
``/swarm/formation_error`` (std_msgs/Float64MultiArray: ``[e, centroid error (m), covariance
error]`` of the active robots' true reference points against the goal, SI, as
``core.metrics.formation_errors``) and, where agents estimate it, ``/swarm/lambda2``
(std_msgs/Float64MultiArray: each robot's latest lambda_2 estimate in ``robot_ids`` order, NaN
for none; the layout's labels name the robots).

Parameters (read-only): ``robot_ids`` (integer array, required), ``ref_offset`` (m, the
reference point ahead of the axle; 0 for point robots), ``robot_radius`` (m), ``rate_hz``,
``link_window`` (s of the stamps' time: a link is drawn while a packet over it is younger),
``frame_id`` (default ``world``).
"""

from __future__ import annotations

import math
import struct
from typing import Any

import numpy as np
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from visualization_msgs.msg import MarkerArray

from swarm_agent_pkg.core import formation, motion
from swarm_common import qos
from swarm_common.node_util import float_param, spin_node, stamp_ns
from swarm_msgs.msg import AgentEstimate, FormationGoal, RadioPacket, SwarmState
from swarm_sim_pkg.core import scene
from swarm_sim_pkg.core.metrics import formation_errors
from swarm_sim_pkg.marker_cdr import encode_markers

__all__ = ["SceneNode", "main", "rx_sender"]

_NS = 1_000_000_000


def rx_sender(raw: bytes) -> int:
    """The ``sender`` of a serialized ``swarm_msgs/RadioPacket`` (CDR, either byte order),
    without deserializing the rest: the header's stamp (8 bytes), its ``frame_id`` (a length-
    prefixed string), then ``uint32 sender`` aligned to 4 (raises ValueError if too short)."""
    if len(raw) < 20:
        raise ValueError(f"a RadioPacket is at least 20 bytes, got {len(raw)}")
    end = "<" if raw[1] & 1 else ">"
    (n,) = struct.unpack_from(end + "I", raw, 12)
    pos = 16 + n
    pos = 4 + (pos - 4 + 3) // 4 * 4  # CDR alignment counts from after the 4-byte encapsulation
    if pos + 4 > len(raw):
        raise ValueError(f"a RadioPacket with a {n}-byte frame_id is longer than {len(raw)} bytes")
    return int(struct.unpack_from(end + "I", raw, pos)[0])


class SceneNode(Node):
    """Publishes the scene at ``rate_hz`` of ground-truth time (module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("scene", **kwargs)
        d = self.declare_parameter
        d("robot_ids", Parameter.Type.INTEGER_ARRAY, ParameterDescriptor(
            description="the robots whose estimates and radio packets to show", read_only=True))
        d("ref_offset", motion.DEFAULT_OFFSET, float_param(
            "the reference point ahead of the axle (m); 0 for point robots", 0.0, 10.0, True))
        d("robot_radius", 0.035, float_param("the robots' radius (m)", 1e-4, 10.0, True))
        d("rate_hz", 10.0, float_param("scenes per second of sim time (at ground-truth instants)", 0.01, 1000.0,
                                       True))
        d("link_window", 1.0, float_param("a radio link is drawn while a packet over it is younger (s)", 0.0,
                                          3600.0, True))
        d("frame_id", "world", ParameterDescriptor(description="frame of the markers", read_only=True))
        g = self.get_parameter
        ids = [int(v) for v in (self.get_parameter_or("robot_ids").value or [])]
        if not ids or min(ids) < 0 or len(set(ids)) != len(ids):
            raise ValueError(f"parameter robot_ids: expected distinct robot ids >= 0, got {ids}")
        self.ids = ids
        self.h = float(g("ref_offset").value)
        self.radius = float(g("robot_radius").value)
        self.period_ns = max(1, round(_NS / float(g("rate_hz").value)))
        self.window_ns = round(float(g("link_window").value) * _NS)
        self.frame_id = str(g("frame_id").value)
        self.goal: np.ndarray | None = None
        self.targets: SwarmState | None = None
        self.views: dict[int, np.ndarray] = {}
        self.target_est: dict[int, dict[int, tuple[np.ndarray, np.ndarray]]] = {}  # target -> agent -> (x, P)
        self.lambda2: dict[int, float] = {}
        self.heard: dict[tuple[int, int], int] = {}  # (sender, receiver) -> the newest packet's stamp (ns)
        self.last_index = -1
        self.scenes = self.bad_packets = 0
        self.pub = self.create_publisher(MarkerArray, "swarm/markers", qos.COMMAND)
        self.pub_err = self.create_publisher(Float64MultiArray, "swarm/formation_error", qos.COMMAND)
        self.pub_l2 = self.create_publisher(Float64MultiArray, "swarm/lambda2", qos.COMMAND)
        self.create_subscription(SwarmState, "sim/ground_truth", self._on_truth, qos.SENSOR)
        self.create_subscription(SwarmState, "sim/targets", self._on_targets, qos.SENSOR)
        self.create_subscription(FormationGoal, "swarm/goal", self._on_goal, qos.LATCHED)
        for k in ids:
            self.create_subscription(AgentEstimate, f"epuck_{k}/estimate", lambda m, k=k: self._on_estimate(k, m),
                                     qos.COMMAND)
            self.create_subscription(RadioPacket, f"epuck_{k}/radio/rx", lambda m, k=k: self._on_rx(k, m),
                                     qos.RADIO, raw=True)
        self.get_logger().info(f"scene of robots {ids} at {g('rate_hz').value:g} Hz on /swarm/markers")

    # -- inputs -------------------------------------------------------------------------------------
    def _on_goal(self, msg: FormationGoal) -> None:
        f = np.asarray(msg.f_star, dtype=float)
        self.goal = f if f.shape == (5,) else None

    def _on_targets(self, msg: SwarmState) -> None:
        self.targets = msg

    def _on_estimate(self, k: int, msg: AgentEstimate) -> None:
        f = np.asarray(msg.f_hat, dtype=float)
        if f.shape == (5,):
            self.views[k] = f
        if not msg.layout_names:
            return
        blocks: dict[str, np.ndarray] = {}
        data = np.asarray(msg.data, dtype=float)
        pos = 0
        for name, size in zip(msg.layout_names, msg.layout_sizes, strict=False):
            blocks[name] = data[pos:pos + int(size)]
            pos += int(size)
        if "lambda2" in blocks and blocks["lambda2"].size == 1:
            self.lambda2[k] = float(blocks["lambda2"][0])
        for name, x in blocks.items():
            if name.startswith("target_") and not name.endswith("_P") and x.size == 2:
                p = blocks.get(name + "_P")
                try:
                    t = int(name[len("target_"):])
                except ValueError:
                    continue
                if p is not None and p.size == 3:
                    cov = np.array([[p[0], p[1]], [p[1], p[2]]])
                    self.target_est.setdefault(t, {})[k] = (x.copy(), cov)

    def _on_rx(self, k: int, raw: bytes) -> None:
        try:
            sender = rx_sender(raw)
        except ValueError:
            self.bad_packets += 1
            return
        self.heard[(sender, k)] = self.get_clock().now().nanoseconds

    def _on_truth(self, msg: SwarmState) -> None:
        t = stamp_ns(msg.header.stamp)
        if t // self.period_ns <= self.last_index:
            return
        n = len(msg.ids)
        if not len(msg.active) == len(msg.x) == len(msg.y) == len(msg.theta) == n:
            self.get_logger().error("ground truth ignored: ids, active, x, y and theta differ in length",
                                    throttle_duration_sec=5.0)
            return
        self.last_index = t // self.period_ns
        self.publish_scene(msg)

    # -- output ---------------------------------------------------------------------------------------
    def publish_scene(self, gt: SwarmState) -> None:
        now = self.get_clock().now().nanoseconds
        self.heard = {e: ts for e, ts in self.heard.items() if now - ts <= self.window_ns}
        poses = np.column_stack([np.asarray(gt.x, dtype=float), np.asarray(gt.y, dtype=float),
                                 np.asarray(gt.theta, dtype=float)])
        ids = [int(i) for i in gt.ids]
        active = [bool(a) for a in gt.active]
        on = {k for k, a in zip(ids, active, strict=True) if a}
        targets: dict[int, tuple[float, float]] = {}
        if self.targets is not None:
            tg = self.targets
            targets = {int(i): (float(x), float(y)) for i, a, x, y in zip(tg.ids, tg.active, tg.x, tg.y, strict=False)
                       if a and math.isfinite(x) and math.isfinite(y)}
        inp = scene.SceneInput(
            ids=ids, active=active, poses=poses, h=self.h, radius=self.radius, goal=self.goal,
            views={k: f for k, f in self.views.items() if k in on}, links=list(self.heard),
            targets=targets,
            target_estimates={t: [v for a, v in est.items() if a in on] for t, est in self.target_est.items()})
        st = gt.header.stamp
        self.pub.publish(encode_markers(scene.build_scene(inp), int(st.sec), int(st.nanosec), self.frame_id))
        self.scenes += 1
        self._publish_errors(poses, np.asarray(active, dtype=bool))
        if self.lambda2:
            m = Float64MultiArray(data=[self.lambda2.get(k, math.nan) for k in self.ids])
            m.layout.dim = [MultiArrayDimension(label="robots " + ",".join(map(str, self.ids)), size=len(self.ids),
                                                stride=len(self.ids))]
            self.pub_l2.publish(m)

    def _publish_errors(self, poses: np.ndarray, active: np.ndarray) -> None:
        on = active & np.all(np.isfinite(poses), axis=1)
        if self.goal is None or not np.any(on):
            return
        ref = motion.reference_point(poses[on], offset=self.h) if self.h > 0.0 else poses[on][:, :2]
        f = formation.statistics(ref)
        centroid, cov = formation_errors(f, self.goal)
        m = Float64MultiArray(data=[formation.relative_error(f, self.goal), centroid, cov])
        m.layout.dim = [MultiArrayDimension(label="e,centroid_m,covariance", size=3, stride=3)]
        self.pub_err.publish(m)

    def destroy_node(self) -> None:
        self.get_logger().info(f"{self.scenes} scenes published ({self.bad_packets} radio packets unreadable)")
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    spin_node(SceneNode, args)


if __name__ == "__main__":
    main()
