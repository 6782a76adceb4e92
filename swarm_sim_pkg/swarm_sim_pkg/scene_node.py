"""The scene of a run as ``visualization_msgs/MarkerArray`` on ``/swarm/markers``.

What it draws is ``core.scene.build_scene``'s (robots, headings, the goal's and the current
2-sigma ellipses, each agent's estimated ellipse, radio links heard lately, targets and the
swarm's estimates of them). ``Scene`` gathers the inputs and makes the outputs; two hosts feed
it the same messages:

* **the recorder** (``recorder_node``, parameter ``scene_robot_ids``), which the runner uses: it
  already takes every message of the run, so the scene costs only its parsing and drawing
  (measured in a demo run: a separate node paid about 0.25 ms of executor dispatch per message
  for some 20,000 messages, 7 s of CPU and 18 % of the real-time factor; docs/performance.md);
* **this node** (``ros2 run swarm_sim_pkg scene_node --ros-args -p robot_ids:=[...]``), for a
  graph without that recorder (a bag played back, another set-up).

Stock types only, so rviz and Foxglove show it as it is, live or from the bag.

Inputs: ``/sim/ground_truth`` (or, with ``truth: camera_pose`` on real robots, each robot's
``/epuck_<k>/camera_pose``: where the overhead camera saw it last, unseen for 3 s drawn switched
off; a frame's scene follows once the next frame's first pose has come, so every robot of the
frame is in it) and ``/sim/targets`` (swarm_msgs/SwarmState), ``/swarm/goal``
(swarm_msgs/FormationGoal, latched), ``/epuck_<k>/estimate`` (swarm_msgs/AgentEstimate: ``f_hat``,
the blocks ``target_<t>`` / ``target_<t>_P`` and ``lambda2``) and ``/epuck_<k>/radio/rx`` (raw:
only the sender is read from the CDR bytes, ``rx_sender``) for each robot of the ids.

Timing: a scene is made at ground-truth instants, in the stamps' time (sim time in a run): the
first instant at or after each multiple of ``1 / rate_hz`` (10 Hz, the agents' control rate);
the MarkerArray is stamped with that instant, so its robots are the ground truth of the same
stamp. Every array begins with a ``DELETEALL`` marker and then draws the whole scene (a
switched-off agent's view, an expired link simply is not drawn again). The array is written as
CDR bytes by ``marker_cdr`` (a tenth of the CPU of building rclpy messages; the same message).
No timer, no part in the lock step: it never holds the simulation up.

Besides the markers, for plots (the Foxglove layout, docs/viewing.md), at the same instants:
``/swarm/formation_error`` (std_msgs/Float64MultiArray: ``[e, centroid error (m), covariance
error]`` of the active robots' true reference points against the goal, SI, as
``core.metrics.formation_errors``) and, where agents estimate it, ``/swarm/lambda2``
(std_msgs/Float64MultiArray: each robot's latest lambda_2 estimate in id order, NaN for none;
the layout's labels name the robots).

The node's parameters (read-only): ``robot_ids`` (integer array, required), ``ref_offset`` (m,
the reference point ahead of the axle; 0 for point robots), ``robot_radius`` (m), ``rate_hz``,
``link_window`` (s of the stamps' time: a link is drawn while a packet over it is younger),
``frame_id`` (default ``world``). The recorder's are the same with ``scene_`` in front.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Any

import numpy as np
from geometry_msgs.msg import PoseWithCovarianceStamped
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from visualization_msgs.msg import MarkerArray

from swarm_agent_pkg.core import formation, motion
from swarm_common import qos
from swarm_common.node_util import float_param, spin_node, stamp_ns, yaw_of
from swarm_msgs.msg import AgentEstimate, FormationGoal, RadioPacket, SwarmState
from swarm_sim_pkg.core import scene
from swarm_sim_pkg.core.metrics import formation_errors
from swarm_sim_pkg.marker_cdr import encode_markers

__all__ = ["SCENE_PARAMS", "Scene", "SceneNode", "ScenePublishers", "declare_scene_params", "main", "rx_sender",
           "scene_from", "scene_topics"]

_NS = 1_000_000_000
#: name -> (default, description) of the scene's parameters (the recorder's have ``scene_`` in front)
SCENE_PARAMS: dict[str, tuple[Any, str]] = {
    "ref_offset": (motion.DEFAULT_OFFSET, "the reference point ahead of the axle (m); 0 for point robots"),
    "robot_radius": (0.035, "the robots' radius (m)"),
    "rate_hz": (10.0, "scenes per second of sim time (at ground-truth instants)"),
    "link_window": (1.0, "a radio link is drawn while a packet over it is younger (s)"),
    "frame_id": ("world", "frame of the markers"),
    "truth": ("ground_truth", "where the robots are: ground_truth (/sim/ground_truth) | camera_pose "
                              "(/epuck_<k>/camera_pose, real robots: the overhead camera's poses)"),
}
TRUTHS = ("ground_truth", "camera_pose")
CAMERA_STALE_NS = 3 * _NS  # a robot the camera has not seen for this long is drawn switched off
_RANGES = {"ref_offset": (0.0, 10.0), "robot_radius": (1e-4, 10.0), "rate_hz": (0.01, 1000.0),
           "link_window": (0.0, 3600.0)}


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


@dataclass
class Scene:
    """What the scene needs of the run, and what it publishes (module docstring).

    Feed it messages (``goal``, ``targets``, ``estimate``, ``heard``, ``truth``); ``truth`` returns
    the outputs due at that ground-truth instant as ``(topic, payload)``: the MarkerArray as CDR
    bytes, the plots' arrays as messages.
    """

    ids: list[int]
    h: float = motion.DEFAULT_OFFSET
    radius: float = 0.035
    rate_hz: float = 10.0
    link_window: float = 1.0
    frame_id: str = "world"
    truth_source: str = "ground_truth"
    goal_f: np.ndarray | None = None
    camera: dict[int, tuple[int, float, float, float]] = field(default_factory=dict)  # id -> (ns, x, y, yaw)
    camera_frame: Any = None  # the stamp of the newest camera frame (its scene follows once a newer one begins)
    target_msg: Any = None
    views: dict[int, np.ndarray] = field(default_factory=dict)
    target_est: dict[int, dict[int, tuple[np.ndarray, np.ndarray]]] = field(default_factory=dict)
    lambda2: dict[int, float] = field(default_factory=dict)
    links: dict[tuple[int, int], int] = field(default_factory=dict)  # (sender, receiver) -> newest (ns)
    last_index: int = -1
    scenes: int = 0
    bad_packets: int = 0
    bad_truths: int = 0

    def __post_init__(self) -> None:
        if not self.ids or min(self.ids) < 0 or len(set(self.ids)) != len(self.ids):
            raise ValueError(f"robot_ids: expected distinct robot ids >= 0, got {self.ids}")
        if self.truth_source not in TRUTHS:
            raise ValueError(f"truth: expected one of {', '.join(TRUTHS)}, got {self.truth_source!r}")
        self.period_ns = max(1, round(_NS / self.rate_hz))
        self.window_ns = round(self.link_window * _NS)
        self.id_set = set(self.ids)

    # -- inputs -------------------------------------------------------------------------------------
    def goal(self, msg: Any) -> None:
        f = np.asarray(msg.f_star, dtype=float)
        self.goal_f = f if f.shape == (5,) else None

    def targets(self, msg: Any) -> None:
        self.target_msg = msg

    def estimate(self, k: int, msg: Any) -> None:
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
                    self.target_est.setdefault(t, {})[k] = (x.copy(), np.array([[p[0], p[1]], [p[1], p[2]]]))

    def heard(self, k: int, raw: bytes, now_ns: int) -> None:
        """Robot ``k`` got a radio packet (its CDR bytes) at ``now_ns``."""
        try:
            sender = rx_sender(raw)
        except ValueError:
            self.bad_packets += 1
            return
        self.links[(sender, k)] = now_ns

    def truth(self, gt: Any, now_ns: int) -> list[tuple[str, Any]]:
        """The outputs due at this ground truth (none between two scene instants)."""
        t = stamp_ns(gt.header.stamp)
        if t // self.period_ns <= self.last_index:
            return []
        n = len(gt.ids)
        if not len(gt.active) == len(gt.x) == len(gt.y) == len(gt.theta) == n:
            self.bad_truths += 1
            return []
        self.last_index = t // self.period_ns
        self.links = {e: ts for e, ts in self.links.items() if now_ns - ts <= self.window_ns}
        poses = np.column_stack([np.asarray(gt.x, dtype=float), np.asarray(gt.y, dtype=float),
                                 np.asarray(gt.theta, dtype=float)])
        ids = [int(i) for i in gt.ids]
        active = np.asarray(gt.active, dtype=bool)
        on = {k for k, a in zip(ids, active, strict=True) if a}
        targets: dict[int, tuple[float, float]] = {}
        if self.target_msg is not None:
            tg = self.target_msg
            targets = {int(i): (float(x), float(y)) for i, a, x, y in zip(tg.ids, tg.active, tg.x, tg.y, strict=False)
                       if a and math.isfinite(x) and math.isfinite(y)}
        inp = scene.SceneInput(
            ids=ids, active=list(active), poses=poses, h=self.h, radius=self.radius, goal=self.goal_f,
            views={k: f for k, f in self.views.items() if k in on}, links=list(self.links), targets=targets,
            target_estimates={t: [v for a, v in est.items() if a in on] for t, est in self.target_est.items()})
        st = gt.header.stamp
        out: list[tuple[str, Any]] = [
            ("swarm/markers", encode_markers(scene.build_scene(inp), int(st.sec), int(st.nanosec), self.frame_id))]
        self.scenes += 1
        f = scene.current_statistics(poses, active, self.h)
        if self.goal_f is not None and f is not None:
            centroid, cov = formation_errors(f, self.goal_f)
            m = Float64MultiArray(data=[formation.relative_error(f, self.goal_f), centroid, cov])
            m.layout.dim = [MultiArrayDimension(label="e,centroid_m,covariance", size=3, stride=3)]
            out.append(("swarm/formation_error", m))
        if self.lambda2:
            m = Float64MultiArray(data=[self.lambda2.get(k, math.nan) for k in self.ids])
            m.layout.dim = [MultiArrayDimension(label="robots " + ",".join(map(str, self.ids)), size=len(self.ids),
                                                stride=len(self.ids))]
            out.append(("swarm/lambda2", m))
        return out

    def camera_pose(self, k: int, msg: Any, now_ns: int) -> list[tuple[str, Any]]:
        """Robot ``k``'s pose from the overhead camera (``PoseWithCovarianceStamped``): with
        ``truth: camera_pose`` the robots are where the camera saw them last, a robot unseen for
        ``CAMERA_STALE_NS`` drawn switched off; a frame's scene is made (stamped with the frame)
        when the first pose of a newer frame comes."""
        p = msg.pose.pose
        t = stamp_ns(msg.header.stamp)
        out: list[tuple[str, Any]] = []
        if self.camera_frame is not None and t > stamp_ns(self.camera_frame):
            # a newer frame begins: the one before is complete (every robot its camera saw in it)
            ids = sorted(self.camera)
            seen = [self.camera[i] for i in ids]
            t_frame = stamp_ns(self.camera_frame)
            gt = SimpleNamespace(header=SimpleNamespace(stamp=self.camera_frame), ids=ids,
                                 active=[t_frame - c[0] <= CAMERA_STALE_NS for c in seen],
                                 x=[c[1] for c in seen], y=[c[2] for c in seen], theta=[c[3] for c in seen])
            out = self.truth(gt, now_ns)
        if self.camera_frame is None or t >= stamp_ns(self.camera_frame):
            self.camera_frame = msg.header.stamp
        self.camera[k] = (t, float(p.position.x), float(p.position.y), yaw_of(p.orientation))
        return out

    def raw(self, topic: str, data: bytes, now_ns: int) -> list[tuple[str, Any]]:
        """Feed one serialized message of ``topic`` (the recorder's path); the outputs due."""
        if topic == "/sim/ground_truth":
            return self.truth(deserialize_message(data, SwarmState), now_ns) if self.truth_source == "ground_truth" \
                else []
        parts = topic.split("/")
        if len(parts) == 3 and parts[2] == "camera_pose" and self.truth_source == "camera_pose":
            k = _robot(parts[1])
            if k in self.id_set:
                return self.camera_pose(k, deserialize_message(data, PoseWithCovarianceStamped), now_ns)
            return []
        if len(parts) == 3 and parts[1].startswith("epuck_") and parts[2] == "estimate":
            k = _robot(parts[1])
            if k in self.id_set:
                self.estimate(k, deserialize_message(data, AgentEstimate))
        elif len(parts) == 4 and parts[1].startswith("epuck_") and parts[2:] == ["radio", "rx"]:
            k = _robot(parts[1])
            if k in self.id_set:
                self.heard(k, data, now_ns)
        elif topic == "/swarm/goal":
            self.goal(deserialize_message(data, FormationGoal))
        elif topic == "/sim/targets":
            self.targets(deserialize_message(data, SwarmState))
        return []

    def summary(self) -> str:
        return f"{self.scenes} scenes ({self.bad_packets} radio packets and {self.bad_truths} ground truths unreadable)"


def _robot(name: str) -> int:
    try:
        return int(name.removeprefix("epuck_"))
    except ValueError:
        return -1


def declare_scene_params(node: Node, prefix: str = "") -> dict[str, Any]:
    """Declare the scene's parameters on ``node`` (``prefix`` + name) and return their values."""
    out = {}
    for name, (default, text) in SCENE_PARAMS.items():
        desc = (float_param(text, *_RANGES[name], True) if name in _RANGES
                else ParameterDescriptor(description=text, read_only=True))
        node.declare_parameter(prefix + name, default, desc)
        out[name] = node.get_parameter(prefix + name).value
    return out


def scene_from(values: dict[str, Any], ids: list[int]) -> Scene:
    return Scene(ids=ids, h=float(values["ref_offset"]), radius=float(values["robot_radius"]),
                 rate_hz=float(values["rate_hz"]), link_window=float(values["link_window"]),
                 frame_id=str(values["frame_id"]), truth_source=str(values["truth"]))


def scene_topics(ids: list[int]) -> set[str]:
    """The topics a ``Scene`` of robots ``ids`` reads."""
    return {"/sim/ground_truth", "/sim/targets", "/swarm/goal", *(f"/epuck_{k}/estimate" for k in ids),
            *(f"/epuck_{k}/radio/rx" for k in ids), *(f"/epuck_{k}/camera_pose" for k in ids)}


class ScenePublishers:
    """The scene's three publishers on ``node``; ``publish`` takes ``Scene``'s outputs."""

    def __init__(self, node: Node) -> None:
        self.pubs = {"swarm/markers": node.create_publisher(MarkerArray, "/swarm/markers", qos.COMMAND),
                     "swarm/formation_error": node.create_publisher(Float64MultiArray, "/swarm/formation_error",
                                                                    qos.COMMAND),
                     "swarm/lambda2": node.create_publisher(Float64MultiArray, "/swarm/lambda2", qos.COMMAND)}

    def publish(self, outputs: list[tuple[str, Any]]) -> None:
        for topic, payload in outputs:
            self.pubs[topic].publish(payload)


class SceneNode(Node):
    """The scene on its own (module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("scene", **kwargs)
        self.declare_parameter("robot_ids", Parameter.Type.INTEGER_ARRAY, ParameterDescriptor(
            description="the robots whose estimates and radio packets to show", read_only=True))
        values = declare_scene_params(self)
        ids = [int(v) for v in (self.get_parameter_or("robot_ids").value or [])]
        try:
            self.scene = scene_from(values, ids)
        except ValueError as exc:
            raise ValueError(f"parameter {exc}") from None
        self.out = ScenePublishers(self)
        sc = self.scene
        if sc.truth_source == "ground_truth":
            self.create_subscription(SwarmState, "sim/ground_truth",
                                     lambda m: self.out.publish(sc.truth(m, self._now())), qos.SENSOR)
        self.create_subscription(SwarmState, "sim/targets", sc.targets, qos.SENSOR)
        self.create_subscription(FormationGoal, "swarm/goal", sc.goal, qos.LATCHED)
        for k in ids:
            if sc.truth_source == "camera_pose":
                self.create_subscription(PoseWithCovarianceStamped, f"epuck_{k}/camera_pose",
                                         lambda m, k=k: self.out.publish(sc.camera_pose(k, m, self._now())),
                                         qos.SENSOR)
            self.create_subscription(AgentEstimate, f"epuck_{k}/estimate", lambda m, k=k: sc.estimate(k, m),
                                     qos.COMMAND)
            self.create_subscription(RadioPacket, f"epuck_{k}/radio/rx", lambda m, k=k: sc.heard(k, m, self._now()),
                                     qos.RADIO, raw=True)
        self.get_logger().info(f"scene of robots {ids} at {values['rate_hz']:g} Hz on /swarm/markers")

    def _now(self) -> int:
        return int(self.get_clock().now().nanoseconds)

    def destroy_node(self) -> None:
        self.get_logger().info(self.scene.summary())
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    spin_node(SceneNode, args)


if __name__ == "__main__":
    main()
