"""The target-sensor stand-in: each robot's noisy range(-bearing) readings of the targets, from ground truth.

Subscribes ``/sim/ground_truth`` (the robots' true poses) and ``/sim/targets`` (the targets'
true positions; both swarm_msgs/SwarmState, published by the simulator at the same instants with
the same stamp) and publishes, for every active robot ``k`` of ``robot_ids``,
``/epuck_<k>/target_measurements`` (swarm_msgs/TargetMeasurements, best effort like the other
sensor streams) with one reading of every target within its model's ``range_max``
(``swarm_sim_pkg.core.targets.reading``: a draw of
``swarm_agent_pkg.core.localization.sample_measurement`` from the sensor's true position, the
robot's centre plus ``sensor_offset`` along its heading, turned into the range and the bearing
in the robot's body frame with its true heading; NaN bearings for range-only sensors). A robot
with no target in range gets a message with no readings; a switched-off robot (ground truth
``active`` false) gets nothing, as does a robot missing from ``robot_ids`` (warned once).

Timing: readings are taken at ground-truth instants, in the stamps' time (sim time in a run):
the first instant at or after each multiple of ``1 / rate_hz``, once the targets of that same
instant have arrived (should they not come, the next ground truth takes the newest targets;
counted as ``stale``). Each message is stamped with that instant. The node runs no timer, so it
behaves the same under any executor and at any speed; its messages follow the simulator's by
one DDS hop. Without ground truth or targets it publishes nothing.

Parameters (read-only): ``rate_hz`` (default 10), ``robot_ids`` (integer array, required) and
one entry per robot in ``kinds`` (``range_bearing`` | ``range_only``), ``a0`` (m^2), ``a1`` (m),
``a2``, ``alpha``, ``range_max`` (m; ``.inf``: unlimited) (double arrays; the model
``f_r(r) = a2 (r - a1)^2 + a0``, thesis (6.3-6.4)), ``sensor_offset`` (m, default 0.035, the
e-puck's reference point; 0 for point robots), ``seed`` (default 1). A bad parameter stops the
node with an error naming it. The runner starts one when the scenario has ``targets``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from rcl_interfaces.msg import IntegerRange, ParameterDescriptor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from std_msgs.msg import Header

from swarm_agent_pkg.core.localization import MODEL_KINDS, SensorModel
from swarm_common import qos
from swarm_common.limits import RANGES
from swarm_common.node_util import float_param, spin_node, stamp_ns
from swarm_common.validate import CoreValueError
from swarm_msgs.msg import SwarmState, TargetMeasurements
from swarm_sim_pkg.core.targets import reading, sensor_position

__all__ = ["TargetSensorNode", "main", "models_from_params"]

_NS = 1_000_000_000
_MODEL_PARAMS = ("a0", "a1", "a2", "alpha", "range_max")


def _stamp_ns(msg: Any) -> int:
    return stamp_ns(msg.header.stamp)


def models_from_params(robot_ids: list[int], kinds: list[str],
                       values: dict[str, list[float]]) -> dict[int, SensorModel]:
    """``{robot id: SensorModel}`` from the node's array parameters, one entry per robot.

    Raises:
        ValueError: ``parameter <name>: ...`` naming the offending parameter.
    """
    if not robot_ids:
        raise ValueError("parameter robot_ids: expected the ids of the robots carrying a sensor, got none")
    if min(robot_ids) < 0 or len(set(robot_ids)) != len(robot_ids):
        raise ValueError(f"parameter robot_ids: expected distinct ids >= 0, got {robot_ids}")
    n = len(robot_ids)
    arrays: list[tuple[str, list[Any]]] = [("kinds", list(kinds)), *((k, list(v)) for k, v in values.items())]
    for name, arr in arrays:
        if len(arr) != n:
            raise ValueError(f"parameter {name}: expected one entry per robot of robot_ids ({n}), got {len(arr)}")
    out: dict[int, SensorModel] = {}
    for i, k in enumerate(robot_ids):
        if kinds[i] not in MODEL_KINDS:
            raise ValueError(f"parameter kinds: expected {' | '.join(MODEL_KINDS)} for robot {k}, got {kinds[i]!r}")
        try:
            out[k] = SensorModel(kinds[i], *(float(values[p][i]) for p in _MODEL_PARAMS))  # type: ignore[arg-type]
        except CoreValueError as exc:  # "a0: expected ..." -> "parameter a0: ... (robot k)"
            raise ValueError(f"parameter {exc} (robot {k})") from exc
    return out


class TargetSensorNode(Node):
    """Publishes every robot's readings of the targets at ``rate_hz`` of ground-truth time."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("target_sensor", **kwargs)
        d = self.declare_parameter
        d("rate_hz", 10.0, float_param("readings per second of sim time (taken at ground-truth instants)",
            *RANGES["localization.rate_hz"], True))
        d("robot_ids", Parameter.Type.INTEGER_ARRAY, ParameterDescriptor(
            description="the robots carrying a sensor (one entry each in kinds, a0, ..., range_max)", read_only=True))
        d("kinds", Parameter.Type.STRING_ARRAY, ParameterDescriptor(
            description="per robot: range_bearing | range_only", read_only=True))
        for name, text in (("a0", "per robot: variance at the sweet spot (m^2)"),
                           ("a1", "per robot: the sweet-spot range (m)"),
                           ("a2", "per robot: growth of the range variance away from it (1)"),
                           ("alpha", "per robot: bearing variance factor (range-bearing)"),
                           ("range_max", "per robot: sensing radius (m; .inf: unlimited)")):
            d(name, Parameter.Type.DOUBLE_ARRAY, ParameterDescriptor(description=text, read_only=True))
        d("sensor_offset", 0.035, float_param(
            "the sensor ahead of the robot's centre along its heading (m): the e-puck's reference point; 0 for "
            "point robots", 0.0, 10.0, True))
        d("seed", 1, ParameterDescriptor(
            description="seed of the noise draws", read_only=True,
            integer_range=[IntegerRange(from_value=0, to_value=2**31 - 1, step=1)]))
        g = self.get_parameter

        def array(name: str) -> list[Any]:
            return list(self.get_parameter_or(name).value or [])

        ids = [int(v) for v in array("robot_ids")]
        self.models = models_from_params(ids, [str(v) for v in array("kinds")],
                                         {p: [float(v) for v in array(p)] for p in _MODEL_PARAMS})
        self.offset = float(g("sensor_offset").value)
        self.period_ns = round(_NS / float(g("rate_hz").value))
        self.rng = np.random.default_rng(int(g("seed").value))
        self.truth: SwarmState | None = None
        self.targets: SwarmState | None = None
        self.last_index = -1  # the sample period (stamp // period) of the last reading
        self.pending: SwarmState | None = None  # a due ground truth waiting for its instant's targets
        self.pub: dict[int, Publisher] = {}
        self.unknown: set[int] = set()
        self.samples = self.messages = self.readings = self.out_of_range = self.stale = 0
        self.per_robot: dict[int, int] = dict.fromkeys(self.models, 0)
        # the instant of the last readings, for the simulator's lock step (simulator_node docstring)
        self.pub_tick = self.create_publisher(Header, "target_sensor/tick", qos.LOCKSTEP)
        self.create_subscription(SwarmState, "sim/ground_truth", self._on_truth, qos.SENSOR)
        self.create_subscription(SwarmState, "sim/targets", self._on_targets, qos.SENSOR)
        kinds = sorted({m.kind for m in self.models.values()})
        self.get_logger().info(
            f"target sensors on robots {ids} ({', '.join(kinds)}), {g('rate_hz').value:g} Hz, offset "
            f"{self.offset:g} m, seed {g('seed').value}")

    # -- inputs -----------------------------------------------------------------------------------
    def _valid(self, msg: SwarmState, what: str) -> bool:
        n = len(msg.ids)
        if len(msg.active) == len(msg.x) == len(msg.y) == len(msg.theta) == n:
            return True
        self.get_logger().error(f"{what} ignored: ids, active, x, y and theta differ in length",
                                throttle_duration_sec=5.0)
        return False

    def _on_truth(self, msg: SwarmState) -> None:
        if not self._valid(msg, "ground truth"):
            return
        for k in msg.ids:  # publishers made as soon as a robot appears, so discovery is done by its first reading
            k = int(k)
            if k in self.models and k not in self.pub:
                self.pub[k] = self.create_publisher(TargetMeasurements, f"epuck_{k}/target_measurements",
                                                    qos.SENSOR)
            elif k not in self.models and k not in self.unknown:
                self.unknown.add(k)
                self.get_logger().warning(f"robot {k} has no sensor model (not in robot_ids): no readings for it")
        self.truth = msg
        if self.pending is not None:  # its targets never came: take the newest ones (if any)
            self.stale += self.targets is not None
            self._sample(self.pending)
            self.pending = None
        if _stamp_ns(msg) // self.period_ns > self.last_index:
            if self.targets is not None and _stamp_ns(self.targets) == _stamp_ns(msg):
                self._sample(msg)
            else:
                self.pending = msg

    def _on_targets(self, msg: SwarmState) -> None:
        if not self._valid(msg, "targets"):
            return
        self.targets = msg
        if self.pending is not None and _stamp_ns(self.pending) == _stamp_ns(msg):
            self._sample(self.pending)
            self.pending = None

    # -- readings ---------------------------------------------------------------------------------
    def _sample(self, gt: SwarmState) -> None:
        tg = self.targets
        self.last_index = max(self.last_index, _stamp_ns(gt) // self.period_ns)
        try:
            self._read(gt, tg)
        finally:  # report the instant done (the simulator's lock step waits for it)
            self.pub_tick.publish(Header(stamp=gt.header.stamp))

    def _read(self, gt: SwarmState, tg: SwarmState | None) -> None:
        if tg is None:
            return  # no targets yet: nothing to read
        xt = np.column_stack([np.asarray(tg.x, dtype=float), np.asarray(tg.y, dtype=float)])
        seen_t = np.all(np.isfinite(xt), axis=1)
        self.samples += 1
        for i, k in enumerate(gt.ids):
            k = int(k)
            model = self.models.get(k)
            if model is None or not gt.active[i]:
                continue
            pose = np.array([gt.x[i], gt.y[i], gt.theta[i]], dtype=float)
            if not np.all(np.isfinite(pose)):
                continue
            p = sensor_position(pose, self.offset)
            m = TargetMeasurements()
            m.header.stamp = gt.header.stamp
            m.header.frame_id = f"epuck_{k}/base_link"
            m.robot_id = k
            m.kind = model.kind
            ids: list[int] = []
            ranges: list[float] = []
            bearings: list[float] = []
            for j, tid in enumerate(tg.ids):
                if not (tg.active[j] and seen_t[j]):
                    continue
                r = reading(model, p, float(pose[2]), xt[j], self.rng)
                if r is None:
                    self.out_of_range += 1
                    continue
                ids.append(int(tid))
                ranges.append(r[0])
                bearings.append(r[1])
            m.target_ids, m.ranges, m.bearings = ids, ranges, bearings
            self.pub[k].publish(m)
            self.messages += 1
            self.readings += len(ids)
            self.per_robot[k] += len(ids)
        self.get_logger().info(
            f"t = {_stamp_ns(gt) / _NS:.1f} s: {self.samples} samples, {self.messages} messages, {self.readings} "
            f"readings ({self.out_of_range} out of range, {self.stale} with stale targets)",
            throttle_duration_sec=30.0)

    def destroy_node(self) -> None:
        per = ", ".join(f"{k}: {v}" for k, v in sorted(self.per_robot.items()))
        self.get_logger().info(f"{self.samples} samples, {self.messages} messages, {self.readings} readings "
                               f"(per robot {per}; {self.out_of_range} out of range, {self.stale} with stale "
                               f"targets)")
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    spin_node(TargetSensorNode, args)


if __name__ == "__main__":
    main()
