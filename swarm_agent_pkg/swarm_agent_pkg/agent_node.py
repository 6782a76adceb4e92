"""One robot's agent: pose fusion, consensus estimation of the formation statistics, control.

Runs under the robot's namespace (``/epuck_<k>``). Topics (relative): ``odom`` and
``camera_pose`` in, ``radio/rx`` in, ``radio/tx`` out, ``cmd_vel`` out, ``estimate`` out,
``tick`` out (std_msgs/Header stamped with the sim time of every finished control cycle, for
the simulator's lockstep; ``frame_id`` ``tx`` when the cycle sent a packet, which the lock step
then also waits to see relayed by the radio, then ``@`` and the number of ``cmd_vel`` messages sent
so far, which the simulator waits to have received: a command overtaken by its tick on a network
would be applied a step late);
``/swarm/goal`` (latched) in; with ``estimator:=central`` also ``/sim/ground_truth`` in
(perfect global knowledge, for measuring the cost of decentralization).

The per-cycle logic is ``swarm_agent_pkg.core.agent.Agent`` (ROS-free, also driven by the offline
study and the tests); this node converts messages and calls it. On sim time every agent shares
the simulator's clock, and the agent runs in synchronous rounds (``AgentConfig.rounds``): a
cycle at t uses the neighbours' packets sent before t, whichever came first. With the
simulator's lock step (the sensors' instants included) a run then repeats exactly. On wall time
(real robots) a cycle uses the latest packet, as it comes.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseWithCovarianceStamped, Twist
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Header

from swarm_agent_pkg.core import connectivity
from swarm_agent_pkg.core.agent import Agent, AgentConfig, Goal, InPacket
from swarm_agent_pkg.core.packets import PacketError, pack_blocks
from swarm_agent_pkg.core.signing import load_key
from swarm_agent_pkg.core.weights import EDGE_SCHEMES
from swarm_common import qos
from swarm_common.limits import RADIO_BARRIER, RANGES
from swarm_common.node_util import ClockCycle, float_param, spin_node, spin_nodes, yaw_of
from swarm_common.validate import CoreValueError
from swarm_msgs.msg import AgentEstimate, FormationGoal, RadioPacket, SwarmState, TargetMeasurements


def _seconds(stamp: Time) -> float:
    return float(stamp.sec) + float(stamp.nanosec) * 1e-9


#: the parameters declared by type only (no default): unset is []
ARRAYS = ("conn_gain_values", "leaders", "leader_velocity", "loc_targets", "loc_model", "loc_q", "loc_target_velocity",
          "loc_linearize", "loc_blend")


class AgentNode(Node):
    """The per-robot estimator + controller."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__("agent", **kwargs)
        d = self.declare_parameter
        d("robot_id", 0, ParameterDescriptor(
            description="this robot's id k (namespace /epuck_<k>)", read_only=True,
            integer_range=[IntegerRange(from_value=0, to_value=100000, step=1)]))
        d("rate_hz", 2.5, float_param("control and estimation rate (Hz)", *RANGES["agent.rate_hz"], True))
        d("broadcast_hz", 0.0, float_param(
            "radio broadcast rate (Hz); 0 = rate_hz; rounded to every k-th control cycle",
                *RANGES["agent.broadcast_hz"], True))
        d("delay_aware", True, ParameterDescriptor(
            description="scale the formation consensus's edge gains down for the measured packet delay and loss "
                        "(core/estimators.py delay_scale); false: a0 and b0 as given", read_only=True))
        d("broadcast_stagger", True, ParameterDescriptor(
            description="broadcast on the cycles robot_id mod k (k = control cycles per broadcast), so that "
                        "the robots do not all transmit in the same cycle (real radios are not synchronised; "
                        "in one process a synchronised round is a burst of n (n - 1) copies); false: every "
                        "robot on cycles 0, k, 2k, ...", read_only=True))
        d("estimator", "PI", ParameterDescriptor(
            description="PI | P | central (true f from /sim/ground_truth)", read_only=True))
        d("gamma", 0.02, float_param("estimator forgetting factor gamma (1/s)", *RANGES["agent.gamma"], True))
        d("a0", 0.23, float_param("proportional consensus gain a0 (1/s)", *RANGES["agent.a0"], True))
        d("b0", 0.03, float_param("integral consensus gain b0 (1/s)", *RANGES["agent.b0"], True))
        d("exchange", "ledger", ParameterDescriptor(
            description="ledger: packets also carry this agent's edge-ledger entries and neighbours split "
                        "the difference (keeps the network sums under asynchrony, loss and delay; "
                        "core/estimators.py) | plain: the thesis's exchange of states only", read_only=True))
        d("weight_scheme", "equal", ParameterDescriptor(
            description="edge weights: " + " | ".join(EDGE_SCHEMES), read_only=True))
        d("neighbor_timeout", 2.0, float_param("drop a neighbour silent for this long (s)",
            *RANGES["agent.neighbor_timeout"]))
        d("edge_hold", 0.0, float_param(
            "couple the estimator over an edge only while its last packet is at most this old (s); "
            "0 = until the neighbour timeout. Short holds stop one-sided flux after a link breaks "
            "(radius-limited graphs) but make edges flicker under packet loss", *RANGES["agent.edge_hold"], True))
        d("controller", "first_order", ParameterDescriptor(
            description="first_order (5.32, the e-puck law) | first_order_central ((5.32) on the centroid and "
                        "covariance; the goal's gamma/lambda are W/Lambda) | second_order_p (5.15) | "
                        "second_order_pi (5.28)",
            read_only=True))
        d("robot_model", "epuck", ParameterDescriptor(
            description="epuck: unicycle cmd_vel for the reference point; point: holonomic world-frame "
                        "cmd_vel (linear.x, linear.y) of the robot position", read_only=True))
        d("damping", 0.0, float_param("second-order damping B = b I (1/s)", *RANGES["agent.damping"], True))
        d("zeta_gain", 0.0, float_param("second-order PI nonlinear damping c (5.28)", *RANGES["agent.zeta_gain"], True))
        d("lambda_diag", [1e-3] * 5, ParameterDescriptor(
            description="nonlinear damping Lambda diagonal, SI units (overridden by the goal's)"))
        d("ref_offset", 0.035, float_param("reference point ahead of the axle h (m)",
            *RANGES["agent.ref_offset"], True))
        d("avoidance", True, ParameterDescriptor(description="obstacle avoidance (5.42-5.43)"))
        d("safe_dist", 0.2, float_param("avoidance SAFEDIST between reference points (m)", *RANGES["agent.safe_dist"]))
        d("alpha_wt", 0.5, float_param("avoidance turning exponent alpha_wt", *RANGES["agent.alpha_wt"]))
        d("avoid_radius", 0.07, float_param(
            "avoidance: radius (m) of the disc around a neighbour's reference point its body may be in; the "
            "thesis's 0.07 (Fig. 5.11) lets passing bodies graze, 0.105 leaves about 35 mm",
            *RANGES["agent.avoid_radius"]))
        d("avoid_predict", True, ParameterDescriptor(
            description="avoidance: steer around where a neighbour is now (its packet's point moved on by the "
                        "velocity it sent, over the packet's age), not where it was"))
        d("avoid_hold", 0.15, float_param(
            "avoidance: no approach at all to a neighbour's reference point nearer than this (m; 0: off); "
            "bodies of points 0.14 m apart may touch", *RANGES["agent.avoid_hold"]))
        d("max_wheel_steps", 1000.0, float_param("wheel speed limit (steps/s)", 1.0, 5000.0, True))
        d("tasks", ["formation"], ParameterDescriptor(
            description="the agent's tasks, in packet order: formation (needs /swarm/goal), connectivity "
                        "(decentralized lambda_2, thesis Ch. 4), localization (targets from "
                        "target_measurements, thesis Ch. 6)", read_only=True))
        d("conn_gains", "auto", ParameterDescriptor(
            description="connectivity gains: auto (the agent designs its own, core/connectivity_auto.py) | "
                        + " | ".join(connectivity.GAIN_SETS)
                        + " (core/connectivity.py); overridden by conn_gain_values", read_only=True))
        d("conn_n_max", 0, ParameterDescriptor(
            description="with conn_gains auto: the largest swarm size the agents assume (>= 2; the runner "
                        "sets the scenario's robot count)", read_only=True))
        d("conn_ratio", 15.0, float_param(
            "with conn_gains auto: the consensus is fast on graphs with lambda_max / lambda_2 up to this",
            *RANGES["connectivity.ratio"], True))
        d("conn_gain_values", Parameter.Type.DOUBLE_ARRAY, ParameterDescriptor(
            description="connectivity gains gamma, kp, ki, k1, k2, k3 (1/s) instead of a set", read_only=True))
        d("conn_cap", True, ParameterDescriptor(
            description="with conn_gain_values: cap the consensus's edge gains for stability (core/estimators.py)",
            read_only=True))
        d("conn_radius", 0.0, float_param(
            "radius of the connectivity weights a_ij = exp(-d^2 / (2 sigma^2)), 0 beyond (m)",
                *RANGES["connectivity.radius"], True))
        d("conn_epsilon", 0.01, float_param("the weight at the radius (sets sigma)",
            *RANGES["connectivity.epsilon"], True))
        d("conn_control_gain", 0.0, float_param(
            "weight of the connectivity-maintaining law (4.23) in the command (m^2/s); 0: estimate only",
                *RANGES["connectivity.control_gain"], True))
        d("conn_lambda_target", 0.0, float_param(
            "> 0: weigh (4.23) by max(0, 1 - lambda2_estimate / target) besides conn_control_gain (a guard)",
                *RANGES["connectivity.lambda_target"], True))
        d("conn_seed", 0, ParameterDescriptor(description="seed of the initial x_i (with robot_id)", read_only=True))
        d("leaders", Parameter.Type.INTEGER_ARRAY, ParameterDescriptor(
            description="ids of the leaders: they move by leader_velocity instead of by the tasks' laws",
            read_only=True))
        d("leader_velocity", Parameter.Type.DOUBLE_ARRAY, ParameterDescriptor(
            description="a leader's velocity field [vx (m/s), ay (m/s), kx (1/m)]: x' = vx, y' = ay cos(kx x)",
            read_only=True))
        # the localization task (core/localization.py; AgentConfig's loc_* fields), SI units
        d("loc_scheme", "onetime", ParameterDescriptor(description="onetime (6.23-6.24) | kalman (6.33-6.44)",
                                                      read_only=True))
        d("loc_cost", "det", ParameterDescriptor(description="det (D-optimal) | trace (A-optimal)", read_only=True))
        d("loc_gain", 0.0, float_param("gain Gamma of the gradient law (6.10); 0: estimate only", 0.0, 1e15, True))
        d("loc_consensus", [2.0, 2.0, 2.0], ParameterDescriptor(
            description="PI consensus gamma, kp, ki (1/s) of the fusion (6.21-6.22)", read_only=True))
        d("loc_n", 0, ParameterDescriptor(description="number of sensors in the network", read_only=True))
        d("loc_model_kind", "range_bearing", ParameterDescriptor(
            description="this robot's sensor: range_bearing | range_only", read_only=True))
        for name, text in (
                ("loc_targets", "ids of the targets to track (INTEGER_ARRAY)"),
                ("loc_model", "this robot's sensor [a0 (m^2), a1 (m), a2, alpha, range_max (m)] (6.3-6.4)"),
                ("loc_q", "per target the process noise [qxx, qxy, qyy] (m^2/s) of the Kalman model"),
                ("loc_target_velocity", "per target the known velocity [vx, vy] (m/s) of the Kalman model"),
                ("loc_linearize", "range-only linearisation point [x, y] (m); unset: the own estimate"),
                ("loc_blend", "blend weights (6.49), one per target; unset: equal")):
            kind = Parameter.Type.INTEGER_ARRAY if name == "loc_targets" else Parameter.Type.DOUBLE_ARRAY
            d(name, kind, ParameterDescriptor(description=text, read_only=True))
        d("loc_sample_dt", 0.0, float_param("the sensor's sample period (s); 0: the control period", 0.0, 3600.0,
                                            True))
        d("loc_hold", 1.0, float_param("use a target's latest reading for this long (s)", 1e-6, 3600.0, True))
        d("loc_max_speed", math.inf, ParameterDescriptor(
            description="limit of the localization term's speed (m/s); inf: none", read_only=True))
        d("radio_key_file", "", ParameterDescriptor(
            description="the run's radio key (hex; swarm run --remote-agents writes DIR/radio.key): sign every "
                        "packet, drop those that do not verify (core/signing.py); empty: unsigned", read_only=True))
        d("reliable_sensors", False, ParameterDescriptor(
            description="take odometry and camera fixes over reliable QoS and acknowledge each odometry message "
                        "(tick, frame_id odom): a lock-step run over several hosts, whose simulator holds each "
                        "/clock until every agent has its odometry (swarm run --remote-agents sets it)",
            read_only=True))
        self.add_on_set_parameters_callback(self._check_params)

        g = self.get_parameter
        self.robot_id = int(g("robot_id").value)
        values = {name: (self._optional(name) if name in ARRAYS else self.get_parameter(name).value)
                  for name in list(self._parameters)}  # every declared one
        try:
            self.cfg = AgentConfig.from_params(values)
        except CoreValueError as exc:
            raise ValueError(f"parameter {exc}") from exc
        self.dt = self.cfg.dt
        key_file = str(g("radio_key_file").value)
        try:
            key = load_key(key_file) if key_file else None
        except CoreValueError as exc:
            raise ValueError(f"parameter radio_key_file: {exc}") from exc
        self.agent = Agent(self.cfg, key=key)
        self.mode = self.cfg.estimator
        self.scheme = self.cfg.weight_scheme
        self.point = self.agent.point

        self.pub_cmd = self.create_publisher(Twist, "cmd_vel", qos.COMMAND)
        self.pub_tx = self.create_publisher(RadioPacket, "radio/tx", qos.RADIO)
        self.pub_est = self.create_publisher(AgentEstimate, "estimate", qos.COMMAND)
        self.pub_tick = self.create_publisher(Header, "tick", qos.LOCKSTEP)
        self.odom_ack = bool(g("reliable_sensors").value)
        self.cmds_sent = 0  # cmd_vel messages published (the cycle's tick says how many)
        sensor_qos = qos.SENSOR_RELIABLE if self.odom_ack else qos.SENSOR
        self.create_subscription(Odometry, "odom", self._on_odom, sensor_qos)
        self.create_subscription(PoseWithCovarianceStamped, "camera_pose", self._on_fix, sensor_qos)
        self.create_subscription(RadioPacket, "radio/rx", self._on_packet, qos.RADIO)
        self.create_subscription(FormationGoal, "/swarm/goal", self._on_goal, qos.LATCHED)
        if self.mode == "central":
            self.create_subscription(SwarmState, "/sim/ground_truth", self._on_truth, qos.SENSOR)
        self.bad_readings = 0
        if self.agent.localization is not None:
            self.create_subscription(TargetMeasurements, "target_measurements", self._on_measurements, qos.SENSOR)
        # The control cycle: on sim time driven by /clock itself (see ClockCycle), else a timer.
        self.cycle_clock = ClockCycle(self, self.dt, self._tick)
        self.get_logger().info(
            f"agent {self.robot_id}: tasks {', '.join(self.cfg.tasks)}; {self.mode} estimator, {self.scheme} weights, "
            f"{1 / self.dt:g} Hz")

    # -- parameters ---------------------------------------------------------------------
    def _optional(self, name: str) -> list[Any]:
        """An array parameter declared by type only: its values, or [] when it was not set."""
        try:
            value = self.get_parameter(name).value
        except ParameterUninitializedException:
            return []
        return list(value) if value is not None else []

    def _check_params(self, params: list[Parameter]) -> SetParametersResult:
        for p in params:
            if p.name == "lambda_diag" and (len(p.value) != 5 or any(v < 0 for v in p.value)):
                return SetParametersResult(successful=False,
                                           reason="lambda_diag: expected 5 values >= 0")
            if p.name == "safe_dist" and p.value <= 0.12:
                return SetParametersResult(successful=False,
                                           reason="safe_dist: must exceed the 0.12 m collision distance")
        return SetParametersResult(successful=True)

    # -- inputs ---------------------------------------------------------------------------
    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_odom(self, msg: Odometry) -> None:
        p = msg.pose.pose
        self.agent.odometry([p.position.x, p.position.y, yaw_of(p.orientation)], _seconds(msg.header.stamp))
        if self.odom_ack:  # the simulator holds the instant's /clock until every agent has its odometry
            self.pub_tick.publish(Header(stamp=msg.header.stamp, frame_id="odom"))

    def _on_fix(self, msg: PoseWithCovarianceStamped) -> None:
        p, c = msg.pose.pose, msg.pose.covariance
        cov = np.array([[c[0], c[1], c[5]], [c[6], c[7], c[11]], [c[30], c[31], c[35]]])
        try:
            self.agent.fix([p.position.x, p.position.y, yaw_of(p.orientation)], cov, _seconds(msg.header.stamp))
        except ValueError as exc:
            self.get_logger().warning(f"camera fix ignored: {exc}", throttle_duration_sec=5.0)
        finally:  # the fix is here: the simulator's lock step waits for this before the next cycle
            self.pub_tick.publish(Header(stamp=msg.header.stamp, frame_id="fix"))

    def _on_packet(self, msg: RadioPacket) -> None:
        if msg.sender == RADIO_BARRIER:  # the radio's flush has ended: every copy of it is here
            self.pub_tick.publish(Header(stamp=msg.header.stamp, frame_id="rx"))
            return
        pkt = InPacket(sender=int(msg.sender), ref=(msg.x, msg.y), degree=int(msg.degree), names=msg.layout_names,
                       sizes=msg.layout_sizes, data=msg.data, stamp=_seconds(msg.header.stamp), seq=int(msg.seq),
                       signature=bytes(msg.signature))
        try:
            self.agent.receive(pkt, self._now())
        except PacketError as exc:
            self.get_logger().warning(f"packet from {msg.sender} dropped: {exc}", throttle_duration_sec=5.0)

    def _on_goal(self, msg: FormationGoal) -> None:
        if len(msg.f_star) != 5 or len(msg.gamma_diag) != 5 or len(msg.lambda_diag) not in (0, 5):
            self.get_logger().error("goal ignored: expected 5 f_star, 5 gamma_diag, 0 or 5 lambda_diag")
            return
        self.agent.set_goal(Goal(f_star=np.array(msg.f_star, dtype=float),
                                 gamma_diag=np.array(msg.gamma_diag, dtype=float),
                                 lambda_diag=np.array(msg.lambda_diag, dtype=float), goal_id=int(msg.goal_id)))
        self.get_logger().info(f"goal {msg.goal_id}: f* = {list(msg.f_star)}")

    def _on_measurements(self, msg: TargetMeasurements) -> None:
        try:
            self.agent.measure(str(msg.kind), [int(v) for v in msg.target_ids], list(msg.ranges), list(msg.bearings),
                               _seconds(msg.header.stamp))
        except CoreValueError as exc:
            self.bad_readings += 1
            self.get_logger().warning(f"target readings dropped ({self.bad_readings} so far): {exc}",
                                      throttle_duration_sec=5.0)

    def _on_truth(self, msg: SwarmState) -> None:
        poses = [[x, y, th] for x, y, th, a in zip(msg.x, msg.y, msg.theta, msg.active, strict=False) if a]
        if poses:
            self.agent.set_true_statistics(np.array(poses))

    # -- the loop ---------------------------------------------------------------------------
    def _tick(self) -> None:
        stamp = self.get_clock().now().to_msg()
        sent = False
        try:
            sent = self._cycle(_seconds(stamp))
        finally:  # report the finished cycle (the simulator's lockstep waits for it)
            self.pub_tick.publish(Header(stamp=stamp, frame_id=f"{'tx' if sent else ''}@{self.cmds_sent}"))

    def _cycle(self, now: float) -> bool:
        """One control cycle; True if it sent a packet."""
        g = self.get_parameter  # the dynamic parameters, as they are now
        t = self.agent.tuning
        t.avoidance, t.safe_dist, t.alpha_wt = bool(g("avoidance").value), float(g("safe_dist").value), \
            float(g("alpha_wt").value)
        t.avoid_radius = float(g("avoid_radius").value)
        t.avoid_predict, t.avoid_hold = bool(g("avoid_predict").value), float(g("avoid_hold").value)
        t.lambda_diag = np.array(g("lambda_diag").value, dtype=float)
        res = self.agent.step(now)
        if res is None:
            return False  # no absolute position yet: stay still, say nothing
        twist = Twist()
        if self.point:
            twist.linear.x, twist.linear.y = float(res.command[0]), float(res.command[1])
        else:
            twist.linear.x, twist.angular.z = float(res.command[0]), float(res.command[1])
        self.pub_cmd.publish(twist)
        self.cmds_sent += 1
        stamp = self.get_clock().now().to_msg()
        if res.packet is not None:
            pkt = RadioPacket()
            pkt.header.stamp = stamp
            pkt.sender, pkt.seq = self.robot_id, res.packet.seq
            pkt.x, pkt.y, pkt.degree = float(res.packet.ref[0]), float(res.packet.ref[1]), res.packet.degree
            pkt.layout_names, pkt.layout_sizes, pkt.data = res.packet.names, res.packet.sizes, res.packet.data
            if self.agent.key is not None:
                pkt.signature = self.agent.signature(res.packet, _seconds(stamp))
            self.pub_tx.publish(pkt)
        est = AgentEstimate()
        est.header.stamp = stamp
        est.id, est.f_hat = self.robot_id, [float(v) for v in res.f_hat]
        est.x, est.y, est.theta = (float(v) for v in res.pose)
        est.ref_x, est.ref_y = float(res.ref[0]), float(res.ref[1])
        est.neighbor_count, est.rejected_packets = res.neighbors, res.rejected
        if res.blocks:
            names, sizes, data = pack_blocks(res.blocks)
            est.layout_names, est.layout_sizes, est.data = names, sizes, data
        self.pub_est.publish(est)
        return res.packet is not None


def main(args: list[str] | None = None) -> None:
    spin_node(AgentNode, args)


GROUP_USAGE = ("usage: agent_group --ids K [K ...] [--ros-args -p NAME:=VALUE ...]\n"
               "Hosts the agents of robots K (node 'agent' under /epuck_<K>, robot_id K) in one process "
               "on one executor;\nthe parameters after --ros-args apply to every agent.")


def group_args(argv: list[str]) -> tuple[list[int], list[str]]:
    """``--ids K ...`` and the shared ROS arguments of :func:`group_main`'s command line.

    Raises:
        ValueError: naming the offending argument.
    """
    own, ros = (argv[: argv.index("--ros-args")], argv[argv.index("--ros-args"):]) if "--ros-args" in argv \
        else (argv, [])
    if not own or own[0] != "--ids" or len(own) < 2:
        raise ValueError(f"expected --ids K [K ...] first, got {' '.join(own) or 'nothing'}")
    ids: list[int] = []
    for tok in own[1:]:
        if not tok.isdigit():
            raise ValueError(f"--ids: expected robot ids (integers >= 0), got {tok!r}")
        if int(tok) in ids:
            raise ValueError(f"--ids: robot {tok} given twice")
        ids.append(int(tok))
    for i, tok in enumerate(ros):
        nxt = ros[i + 1] if i + 1 < len(ros) else ""
        if tok in ("-r", "--remap") and (nxt.startswith("__ns:=") or nxt.startswith("__node:=")):
            raise ValueError(f"--ros-args {tok} {nxt}: each agent's namespace is /epuck_<K> from --ids")
        if tok in ("-p", "--param") and nxt.startswith("robot_id:="):
            raise ValueError(f"--ros-args {tok} {nxt}: each agent's robot_id comes from --ids")
    return ids, ros


def group_main(args: list[str] | None = None) -> None:
    """Composition: several agents in one process, each its own node under ``/epuck_<K>``.

    Every agent keeps its own namespace, parameters, topics and timers; they share the
    process, the DDS participant and one executor (no per-agent interpreter, no per-agent
    discovery), the standard ROS 2 way to cut per-process cost. One process per agent
    (``agent_node``) remains the ``ros2 run`` shape.
    """
    import sys

    argv = list(sys.argv[1:] if args is None else args)
    if argv and argv[0] in ("-h", "--help"):
        print(GROUP_USAGE)
        return
    try:
        ids, ros = group_args(argv)
    except ValueError as exc:
        print(f"agent_group: error: {exc}\n{GROUP_USAGE}", file=sys.stderr)
        raise SystemExit(2) from exc
    shared = ros if ros else ["--ros-args"]

    def factory(k: int) -> Callable[[], AgentNode]:
        return lambda: AgentNode(cli_args=[*shared, "-r", f"__ns:=/epuck_{k}", "-p", f"robot_id:={k}"],
                                 use_global_arguments=False)

    spin_nodes([factory(k) for k in ids], ["agent_group"])  # ROS args are per node, none global


if __name__ == "__main__":
    main()
