"""One robot's agent: pose fusion, consensus estimation of the formation statistics, control.

Runs under the robot's namespace (``/epuck_<k>``). Topics (relative): ``odom`` and
``camera_pose`` in, ``radio/rx`` in, ``radio/tx`` out, ``cmd_vel`` out, ``estimate`` out,
``tick`` out (std_msgs/Header stamped with the sim time of every finished control cycle, for
the simulator's lockstep);
``/swarm/goal`` (latched) in; with ``estimator:=central`` also ``/sim/ground_truth`` in
(perfect global knowledge, for measuring the cost of decentralization).

All mathematics lives in ``swarm_agent_pkg.core``; this node converts messages and calls it.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseWithCovarianceStamped, Twist
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Header

from swarm_agent_pkg.core import avoidance, formation, motion
from swarm_agent_pkg.core.control import CONTROLLERS, commanded_velocity
from swarm_agent_pkg.core.estimators import ConsensusEstimator, EstimatorState
from swarm_agent_pkg.core.packets import (
    NeighborTable,
    PacketError,
    Received,
    ledger_entry,
    pack_blocks,
    pack_ledger,
    unpack_blocks,
)
from swarm_agent_pkg.core.pose_filter import PoseFilter
from swarm_agent_pkg.core.weights import EDGE_SCHEMES, edge_weights
from swarm_common import qos
from swarm_common.node_util import ClockCycle, float_param, spin_node, spin_nodes, yaw_of
from swarm_msgs.msg import AgentEstimate, FormationGoal, RadioPacket, SwarmState

ESTIMATORS = ("PI", "P", "central")
DISTANCE_SCHEMES = ("distance", "inverse_distance")
EXCHANGES = ("ledger", "plain")
ROBOT_MODELS = ("epuck", "point")



def _seconds(stamp: Time) -> float:
    return float(stamp.sec) + float(stamp.nanosec) * 1e-9


class AgentNode(Node):
    """The per-robot estimator + controller."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__("agent", **kwargs)
        d = self.declare_parameter
        d("robot_id", 0, ParameterDescriptor(
            description="this robot's id k (namespace /epuck_<k>)", read_only=True,
            integer_range=[IntegerRange(from_value=0, to_value=100000, step=1)]))
        d("rate_hz", 2.5, float_param("control and estimation rate (Hz)", 0.1, 200.0, True))
        d("broadcast_hz", 0.0, float_param(
            "radio broadcast rate (Hz); 0 = rate_hz; rounded to every k-th control cycle",
                                    0.0, 200.0, True))
        d("broadcast_stagger", True, ParameterDescriptor(
            description="broadcast on the cycles robot_id mod k (k = control cycles per broadcast), so that "
                        "the robots do not all transmit in the same cycle (real radios are not synchronised; "
                        "in one process a synchronised round is a burst of n (n - 1) copies); false: every "
                        "robot on cycles 0, k, 2k, ...", read_only=True))
        d("estimator", "PI", ParameterDescriptor(
            description="PI | P | central (true f from /sim/ground_truth)", read_only=True))
        d("gamma", 0.02, float_param("estimator forgetting factor gamma (1/s)", 0.0, 1000.0, True))
        d("a0", 0.23, float_param("proportional consensus gain a0 (1/s)", 0.0, 1000.0, True))
        d("b0", 0.03, float_param("integral consensus gain b0 (1/s)", 0.0, 1000.0, True))
        d("exchange", "ledger", ParameterDescriptor(
            description="ledger: packets also carry this agent's edge-ledger entries and neighbours split "
                        "the difference (keeps the network sums under asynchrony, loss and delay; "
                        "core/estimators.py) | plain: the thesis's exchange of states only", read_only=True))
        d("weight_scheme", "equal", ParameterDescriptor(
            description="edge weights: " + " | ".join(EDGE_SCHEMES), read_only=True))
        d("neighbor_timeout", 2.0, float_param("drop a neighbour silent for this long (s)", 0.01, 3600.0))
        d("edge_hold", 0.0, float_param(
            "couple the estimator over an edge only while its last packet is at most this old (s); "
            "0 = until the neighbour timeout. Short holds stop one-sided flux after a link breaks "
            "(radius-limited graphs) but make edges flicker under packet loss",
            0.0, 3600.0, True))
        d("controller", "first_order", ParameterDescriptor(
            description="first_order (5.32, the e-puck law) | first_order_central ((5.32) on the centroid and "
                        "covariance; the goal's gamma/lambda are W/Lambda) | second_order_p (5.15) | "
                        "second_order_pi (5.28)",
            read_only=True))
        d("robot_model", "epuck", ParameterDescriptor(
            description="epuck: unicycle cmd_vel for the reference point; point: holonomic world-frame "
                        "cmd_vel (linear.x, linear.y) of the robot position", read_only=True))
        d("damping", 0.0, float_param("second-order damping B = b I (1/s)", 0.0, 10000.0, True))
        d("zeta_gain", 0.0, float_param("second-order PI nonlinear damping c (5.28)", 0.0, 10000.0, True))
        d("lambda_diag", [1e-3] * 5, ParameterDescriptor(
            description="nonlinear damping Lambda diagonal, SI units (overridden by the goal's)"))
        d("ref_offset", 0.035, float_param("reference point ahead of the axle h (m)", 0.001, 1.0, True))
        d("avoidance", True, ParameterDescriptor(description="obstacle avoidance (5.42-5.43)"))
        d("safe_dist", 0.2, float_param("avoidance SAFEDIST between reference points (m)", 0.121, 5.0))
        d("alpha_wt", 0.5, float_param("avoidance turning exponent alpha_wt", 0.01, 1.0))
        d("max_wheel_steps", 1000.0, float_param("wheel speed limit (steps/s)", 1.0, 5000.0, True))
        self.add_on_set_parameters_callback(self._check_params)

        g = self.get_parameter
        self.robot_id = int(g("robot_id").value)
        self.dt = 1.0 / float(g("rate_hz").value)
        bc = float(g("broadcast_hz").value)
        self.broadcast_every = max(1, round(float(g("rate_hz").value) / bc)) if bc > 0 else 1
        self.cycle = 0
        self.broadcast_phase = self.robot_id % self.broadcast_every if bool(g("broadcast_stagger").value) else 0
        hold = float(g("edge_hold").value)
        self.edge_hold = hold if hold > 0 else float("inf")
        self.last_tick: float | None = None
        self.mode = str(g("estimator").value)
        self.scheme = str(g("weight_scheme").value)
        self.a0, self.b0 = float(g("a0").value), float(g("b0").value)
        self.ledger = str(g("exchange").value) == "ledger"
        for name, value, allowed in (("estimator", self.mode, ESTIMATORS),
                                     ("exchange", str(g("exchange").value), EXCHANGES),
                                     ("weight_scheme", self.scheme, EDGE_SCHEMES),
                                     ("controller", str(g("controller").value), CONTROLLERS),
                                     ("robot_model", str(g("robot_model").value), ROBOT_MODELS)):
            if value not in allowed:
                raise ValueError(f"parameter {name}: expected one of {', '.join(allowed)}, got {value!r}")
        self.est = ConsensusEstimator("P" if self.mode == "P" else "PI", float(g("gamma").value), 5)
        self.state: EstimatorState | None = None
        self.layout = self.est.layout
        self.controller = str(g("controller").value)
        self.point = str(g("robot_model").value) == "point"
        self.h = 0.0 if self.point else float(g("ref_offset").value)
        self.damping, self.zeta_gain = float(g("damping").value), float(g("zeta_gain").value)
        self.vel = np.zeros(2)
        self.drive = motion.DiffDrive(max_steps_per_s=float(g("max_wheel_steps").value))

        self.pose = PoseFilter()
        self.have_fix = False
        self.neighbors = NeighborTable(float(g("neighbor_timeout").value))
        self.goal: FormationGoal | None = None
        self.true_f: np.ndarray | None = None
        self.seq = 0
        self.rejected = 0
        self.latency: list[float] = []  # recent radio latencies (s, node clock): sender stamp to receipt
        self.latency_pct: list[float] | None = None

        self.pub_cmd = self.create_publisher(Twist, "cmd_vel", qos.COMMAND)
        self.pub_tx = self.create_publisher(RadioPacket, "radio/tx", qos.RADIO)
        self.pub_est = self.create_publisher(AgentEstimate, "estimate", qos.COMMAND)
        self.pub_tick = self.create_publisher(Header, "tick", qos.COMMAND)
        self.create_subscription(Odometry, "odom", self._on_odom, qos.SENSOR)
        self.create_subscription(PoseWithCovarianceStamped, "camera_pose", self._on_fix, qos.SENSOR)
        self.create_subscription(RadioPacket, "radio/rx", self._on_packet, qos.RADIO)
        self.create_subscription(FormationGoal, "/swarm/goal", self._on_goal, qos.LATCHED)
        if self.mode == "central":
            self.create_subscription(SwarmState, "/sim/ground_truth", self._on_truth, qos.SENSOR)
        # The control cycle: on sim time driven by /clock itself (see ClockCycle), else a timer.
        self.cycle_clock = ClockCycle(self, self.dt, self._tick)
        self.get_logger().info(
            f"agent {self.robot_id}: {self.mode} estimator, {self.scheme} weights, {1 / self.dt:g} Hz")

    # -- parameters ---------------------------------------------------------------------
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
        self.pose.predict_odom([p.position.x, p.position.y, yaw_of(p.orientation)], _seconds(msg.header.stamp))

    def _on_fix(self, msg: PoseWithCovarianceStamped) -> None:
        p, c = msg.pose.pose, msg.pose.covariance
        cov = np.array([[c[0], c[1], c[5]], [c[6], c[7], c[11]], [c[30], c[31], c[35]]])
        try:
            self.pose.update_fix([p.position.x, p.position.y, yaw_of(p.orientation)], cov,
                                 _seconds(msg.header.stamp))
            self.have_fix = True
        except ValueError as exc:
            self.get_logger().warning(f"camera fix ignored: {exc}", throttle_duration_sec=5.0)

    def _on_packet(self, msg: RadioPacket) -> None:
        if msg.sender == self.robot_id:
            return
        try:
            size = self.est.message_size if self.ledger else 0
            blocks = unpack_blocks(msg.layout_names, msg.layout_sizes, msg.data, self.layout, ledger_size=size)
            entry = ledger_entry(blocks, self.robot_id, size) if self.ledger else None
            ref = np.array([msg.x, msg.y], dtype=float)
            if not np.all(np.isfinite(ref)):
                raise PacketError("x/y: expected finite reference-point coordinates")
        except PacketError as exc:
            self.rejected += 1
            self.get_logger().warning(f"packet from {msg.sender} dropped: {exc}", throttle_duration_sec=5.0)
            return
        now = self._now()
        self.neighbors.update(Received(sender=int(msg.sender), t=now, ref=ref,
                                       degree=int(msg.degree), blocks=blocks, entry=entry,
                                       message=np.concatenate([blocks[n] for n, _ in self.layout])))
        if entry is not None and self.state is not None:
            self.state = self.est.reconcile(self.state, int(msg.sender), entry)
        self.latency.append(now - _seconds(msg.header.stamp))
        del self.latency[:-500]

    def _on_goal(self, msg: FormationGoal) -> None:
        if len(msg.f_star) != 5 or len(msg.gamma_diag) != 5 or len(msg.lambda_diag) not in (0, 5):
            self.get_logger().error("goal ignored: expected 5 f_star, 5 gamma_diag, 0 or 5 lambda_diag")
            return
        self.goal = msg
        self.get_logger().info(f"goal {msg.goal_id}: f* = {list(msg.f_star)}")

    def _on_truth(self, msg: SwarmState) -> None:
        poses = [[x, y, th] for x, y, th, a in zip(msg.x, msg.y, msg.theta, msg.active, strict=False) if a]
        if poses:
            self.true_f = formation.statistics(self._ref(np.array(poses)))

    def _ref(self, pose: np.ndarray) -> np.ndarray:
        """Controlled point: the e-puck's reference point h ahead of the axle, a point robot itself."""
        return np.asarray(pose)[..., :2].copy() if self.point else motion.reference_point(pose, offset=self.h)

    # -- the loop ---------------------------------------------------------------------------
    def _tick(self) -> None:
        stamp = self.get_clock().now().to_msg()
        try:
            self._cycle(_seconds(stamp))
        finally:  # report the finished cycle (the simulator's lockstep waits for it)
            self.pub_tick.publish(Header(stamp=stamp))

    def _cycle(self, now: float) -> None:
        # the time that really passed: a starved process (or a clock that jumps) skips cycles,
        # and the estimator and the second-order controller must integrate the true interval
        dt = self.dt if self.last_tick is None else min(max(now - self.last_tick, 1e-6), 5.0 * self.dt)
        self.last_tick = now
        self.neighbors.expire(now)
        if not self.have_fix:
            return  # no absolute position yet: stay still, say nothing
        pose = self.pose.pose()
        ref = self._ref(pose)
        r = formation.moments(ref)
        held = self.neighbors.current()
        # couple only over edges heard from recently: integrating a flux against a packet held
        # until the timeout, after the link broke, is flux the other end never computes
        nbrs = [p for p in held if now - p.t <= self.edge_hold]
        if self.state is None:
            self.state = self.est.init(r)
        k = len(nbrs)
        msgs = np.array([p.message for p in nbrs]).reshape(k, self.est.message_size)
        nd = np.array([max(p.degree, 1) for p in nbrs], dtype=float)
        dist = np.hypot(*(np.array([p.ref for p in nbrs]).reshape(k, 2) - ref).T) if self.scheme in DISTANCE_SCHEMES \
            else None
        base = edge_weights(self.scheme, max(k, 1), nd, dist)
        self.state = self.est.step(self.state, r, msgs, self.a0 * base, dt,
                                   b=self.b0 * base if self.est.kind == "PI" else None,
                                   degree=k, neighbor_degrees=nd,
                                   neighbor_ids=[p.sender for p in nbrs] if self.ledger else None)
        y = self.est.output(self.state, r)
        if self.mode == "central" and self.true_f is not None:
            y = self.true_f

        twist = Twist()
        if self.goal is not None:
            lam = list(self.goal.lambda_diag) or list(self.get_parameter("lambda_diag").value)
            vel = commanded_velocity(self.controller, ref, self.vel, y, np.array(self.goal.f_star),
                                     gamma_diag=np.array(self.goal.gamma_diag), lambda_diag=np.array(lam),
                                     dt=dt, damping=self.damping, zeta_gain=self.zeta_gain)
            self.vel = vel
            if bool(self.get_parameter("avoidance").value) and held:
                cfg = avoidance.AvoidanceConfig(safe_dist=float(self.get_parameter("safe_dist").value),
                                                alpha_wt=float(self.get_parameter("alpha_wt").value))
                vel, _ = avoidance.avoid(ref, vel, np.array([p.ref for p in held]), config=cfg)
            if self.point:
                twist.linear.x, twist.linear.y = float(vel[0]), float(vel[1])
            else:
                v, w = motion.reference_velocity_to_unicycle(float(pose[2]), vel, offset=self.h)
                v, w = motion.saturate_unicycle(v, w, drive=self.drive)
                twist.linear.x, twist.angular.z = float(v), float(w)
        self.pub_cmd.publish(twist)

        stamp = self.get_clock().now().to_msg()
        self.cycle += 1
        if (self.cycle - 1 - self.broadcast_phase) % self.broadcast_every == 0:
            self._broadcast(stamp, ref, k, [p.sender for p in held], self.est.message(self.state, r))

        est = AgentEstimate()
        est.header.stamp = stamp
        est.id, est.f_hat = self.robot_id, [float(v) for v in y]
        est.x, est.y, est.theta = (float(v) for v in pose)
        est.ref_x, est.ref_y = float(ref[0]), float(ref[1])
        est.neighbor_count, est.rejected_packets = len(held), self.rejected
        if self.latency:
            if self.latency_pct is None or self.cycle % 10 == 0:  # a 500-sample percentile: once a second
                self.latency_pct = [float(v) for v in np.percentile(self.latency, [50, 99])]
            est.layout_names, est.layout_sizes, est.data = ["rx_latency_p50_p99"], [2], self.latency_pct
        self.pub_est.publish(est)

    def _broadcast(self, stamp: object, ref: np.ndarray, degree: int, peers: list[int], states: np.ndarray) -> None:
        pkt = RadioPacket()
        pkt.header.stamp = stamp
        pkt.sender, pkt.seq = self.robot_id, self.seq
        pkt.x, pkt.y, pkt.degree = float(ref[0]), float(ref[1]), degree
        blocks: list[tuple[str, object]] = list(
            zip([n for n, _ in self.layout], np.split(states, len(self.layout)), strict=True))
        if self.ledger and self.state is not None:
            blocks += pack_ledger(peers, self.est.ledger_entries(self.state, peers))
        names, sizes, data = pack_blocks(blocks)
        pkt.layout_names, pkt.layout_sizes, pkt.data = names, sizes, data
        self.pub_tx.publish(pkt)
        self.seq += 1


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
