"""The simulator: e-pucks (or ideal points) in a walled arena, the owner of sim time.

Loads a scenario (``swarm_sim_pkg.core.scenario``), puts robots ``0 .. n-1`` at
``initial_poses(sc, default_rng(seed))`` and draws each e-puck's calibration errors from the
same seeded generator (``sc.section('drift')``). A **wall-clock** (steady) timer advances the
simulation by whole steps of ``step`` sim seconds so that sim time / wall time = ``speed``; a
callback that finds itself behind catches up by at most a few steps beyond its share and then
gives up the rest of the backlog (the achieved real-time factor drops and is published).
This node never reads its own ROS clock: sim time is ``k * step`` after ``k`` steps.

Topics (names relative to the node's namespace; in the root namespace they are these):

- ``/clock`` (rosgraph_msgs/Clock, out, every ``clock_every``-th step, default every step);
- ``/epuck_<k>/cmd_vel`` (geometry_msgs/Twist, in): e-puck model ``linear.x`` (m/s) and
  ``angular.z`` (rad/s), saturated and quantized by the core model; point model
  ``linear.x``, ``linear.y`` world-frame velocity (m/s; acceleration, m/s^2, for
  ``sim.point_order: 2``), the heading stays. A command older than ``command_timeout``
  (1 s sim time) counts as zero;
- ``/epuck_<k>/odom`` (nav_msgs/Odometry, out, ``sim.odom_rate`` Hz sim): the robot's dead
  reckoning from its counted steps (drifts; the point model's is exact), frame
  ``epuck_<k>/odom``, child ``epuck_<k>/base_link``; twist in the child frame. Not published
  for switched-off robots;
- ``/sim/ground_truth`` (swarm_msgs/SwarmState, out, ``sim.ground_truth_rate`` Hz sim): true
  centre poses of all robots, switched-off ones with ``active`` false, heading in [-pi, pi);
- ``/sim/targets`` (swarm_msgs/SwarmState, out, with ``/sim/ground_truth``, same stamp; only
  when the scenario has ``targets``): the true positions of the targets (ids = the targets'
  ids, active true, theta 0). Targets are points that collide with nothing; each moves by
  ``x' = velocity + w`` (``w`` white noise of density ``q``), integrated by Euler-Maruyama
  with the sim step (``swarm_sim_pkg.core.targets``) from a generator of its own seeded from
  ``seed``, so they move the same whatever the robots do;
- ``/sim/contacts`` (std_msgs/UInt32, out, 1 Hz sim): robot-robot contacts begun so far
  (a contact lasting many steps counts once; wall contacts are not included);
- ``/sim/rtf`` (std_msgs/Float64, out, 1 Hz wall): achieved sim seconds per wall second;
- ``/sim/command`` (swarm_msgs/SimCommand, in, reliable): ``off`` (the robot stops, ignores
  commands, publishes no odometry and stays as a static obstacle), ``on``, ``add`` (a new
  robot at ``(x, y, theta)``; its topics are created on the fly; ignored if the id exists).

Collisions and contacts come from ``swarm_sim_pkg.core.arena`` (discs of ``body_radius``,
the e-puck's 35 mm by default for both models; switched-off robots are static obstacles),
motion from ``swarm_sim_pkg.core.epuck``. The node only converts messages and calls them.
``epuck_bridge_pkg.emulator_node`` is this node with its robots behind the e-puck serial
protocol (it overrides ``_make_robot_io``, ``_commands``, ``_publish_odom`` and ``_lagging``).

Cost: every ``/clock`` message wakes every node on sim time, so at high ``speed`` and small
``step`` the subscribers, not the simulator, use most of the CPU; ``clock_every`` > 1 trades
sim-time resolution of the other nodes' timers for that load.

Pacing. Free-running (``lockstep: false``), sim time follows the wall clock at ``speed`` and
does not wait for anyone: on a machine too slow for the load, agents act on old data in sim
time and skip control cycles, and the closed loop degrades (seen: divergence at a requested
speed of 8 on a 2-core machine that reached a real-time factor of 1.5). With ``lockstep:
true`` the simulator also waits, before every step, until each active robot's agent has
reported (``/epuck_<k>/tick``, std_msgs/Header, stamp = the sim time of its last finished
control cycle) a cycle within the last ``lockstep_period`` of the published sim time, and
the ``cmd_vel`` messages its ``frame_id`` counts after ``@`` have all come in (a command the
transport let its tick overtake is not applied a step late). With ``odom_ack`` (agents on other
hosts) each ``/clock`` also waits until every active agent has acknowledged the odometry published
before it (``frame_id`` ``odom``). The run then behaves the same on any machine; ``speed``
becomes an upper limit. An agent that stays behind for ``lockstep_timeout`` wall seconds
(killed, hung) is no longer waited for, with a warning, until it reports a current cycle
again; robots that are switched off are not waited for.

Sensors in lock step. Each instant's odometry and ground truth (and targets) are published
before its ``/clock``. With ``sensor_lockstep_period`` > 0 (the target sensor's sample period)
and ``camera_lockstep_period`` > 0 (the camera stand-in's frame period) the simulator also
waits, before it steps on from an instant at which such a sensor samples (the first
ground-truth instant at or after each multiple of its period, as the sensors themselves
count), until the sensor has reported that instant (``/target_sensor/tick``,
``/localizer/tick``: std_msgs/Header, stamp = the instant it read; the localizer's ``frame_id``
lists the robots it fixed, and the step also waits until each of their agents has said it has
the fix, ``epuck_<k>/tick`` with ``frame_id`` ``fix``, so no fix reaches an agent after the cycle
it is for, whatever the transport's order). The sensors read while
the agents run the instant's cycle, and every reading and fix is there before the next one;
the agents on sim time take them at the first cycle after their stamp (synchronous rounds,
``AgentConfig.rounds``), whichever came first. A sensor that stays silent for
``lockstep_timeout`` is no longer waited for, with a warning, until it reports a current
instant again.

The radio in lock step. With ``radio_lockstep`` an agent whose tick says it sent a packet
(``frame_id`` ``tx``) counts as done only once the radio has reported that packet relayed
(``/radio/tick``: its stamp, ``frame_id`` = the sender's id), so the next cycle of every agent
finds the copies the radio delivers at once (radio latency 0). A robot is waited for in this
way from its first reported packet on; a radio silent for ``lockstep_timeout`` is no longer
waited for, until it reports again. A radio delivering in sim time (its ``lockstep``) reports
on the same topic when its earliest copy in flight is due (``frame_id`` ``due``, or ``idle``);
before the step to a ``/clock`` instant whose control period holds it, once every other report
is in, the simulator asks it for the copies due by that period's end (``/sim/lockstep/radio_flush``,
stamp = the period's end) and waits for its answer (``frame_id`` ``flush:`` and the receivers)
and for every receiver's agent to acknowledge the flush's barrier (``rx``), so those copies are
with the agents before their cycle at that ``/clock``, whatever the latency and the transport.

The step that the last missing report unblocks is taken in that report's callback, not at
the next stepping timer, so a lock-step cycle costs one round trip. While it waits the
simulator repeats the current ``/clock`` every 0.2 s wall (subscribers take /clock best
effort; an agent that lost the update would otherwise never run the awaited cycle), and while
a sensor has not reported, the last ground truth (the sensors' input, best effort too).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import IntegerRange, ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.publisher import Publisher
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Float64, Header, UInt32

from swarm_common import qos
from swarm_common.limits import RANGES
from swarm_common.node_util import float_param, spin_node, stamp_ns
from swarm_msgs.msg import SimCommand, SwarmState
from swarm_sim_pkg.core.arena import Arena, ContactState
from swarm_sim_pkg.core.camera import wrap_angles, yaw_to_quaternion
from swarm_sim_pkg.core.epuck import EpuckModel, EpuckState, PointModel, PointState
from swarm_sim_pkg.core.scenario import Scenario, initial_poses, load_scenario
from swarm_sim_pkg.core.targets import TargetMotion

__all__ = ["SimulatorNode", "main"]

_NS = 1_000_000_000
_MIN_PERIOD = 0.002  # s wall: the stepping timer never runs faster than this
_CATCH_UP = 3  # steps a callback may do beyond its share before the backlog is given up
_CLOCK_REPEAT_NS = 200_000_000  # wall: a lock-step wait repeats the current /clock this often


@dataclass
class SensorLock:
    """A sensor node the lock step waits for: its sample period and what it has reported.

    Attributes:
        key: its place among the robot ids of a lock-step wait (negative: not a robot).
        name: for log lines.
        topic: where it reports the instants it has read (std_msgs/Header).
        period_ns: its sample period (sim ns).
        expect_ns: the last instant it samples at (the first ground-truth instant at or after a
            multiple of the period); the step on from that instant waits for it.
        ack_ns: the last instant it reported.
        index: the period index (instant // period) of ``expect_ns``; start at -1 for a sensor
            that samples at t = 0, at 0 for one whose first sample is one period in.
    """

    key: int
    name: str
    topic: str
    period_ns: int
    expect_ns: int = -1
    ack_ns: int = -1
    index: int = -1

    def truth_published(self, t_ns: int) -> None:
        """Ground truth at ``t_ns`` is out: if the sensor samples at it, it is expected now."""
        i = t_ns // self.period_ns
        if i > self.index:
            self.index, self.expect_ns = i, t_ns


SENSOR, CAMERA, RADIO = -1, -2, -3  # the target sensor's, the camera's and the radio's keys among a
#                                     lock-step wait's robot ids
_TARGET_STREAM = 0x7A26E7  # the targets' generator is seeded (seed, this): its own stream



def _stamp(t_ns: int) -> Time:
    return Time(sec=t_ns // _NS, nanosec=t_ns % _NS)


def _concat(a: Any, b: Any) -> Any:
    """Robot rows of two model states (EpuckState / PointState) stacked: ``a`` first."""
    return replace(a, **{f.name: np.concatenate([getattr(a, f.name), getattr(b, f.name)])
                         for f in fields(a)})


def _grow_contacts(c: ContactState, n: int) -> ContactState:
    """The contact state padded with ``n`` robots that touch nothing and never did."""
    m = c.n + n
    pairs = np.zeros((m, m), dtype=bool)
    pairs[: c.n, : c.n] = c.pairs
    pair_count = np.zeros((m, m), dtype=np.int64)
    pair_count[: c.n, : c.n] = c.pair_count
    walls = np.zeros((m, 4), dtype=bool)
    walls[: c.n] = c.walls
    wall_count = np.zeros(m, dtype=np.int64)
    wall_count[: c.n] = c.wall_count
    return ContactState(pairs=pairs, walls=walls, pair_count=pair_count, wall_count=wall_count)


class SimulatorNode(Node):
    """Steps the robot models and the arena on wall time and publishes sim time."""

    counts_cmd_vel = True  # robots are driven by cmd_vel, whose messages the agents' ticks count

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("simulator", **kwargs)
        d = self.declare_parameter
        d("scenario", "", ParameterDescriptor(
            description="path of the scenario YAML file (required)", read_only=True))
        path = str(self.get_parameter("scenario").value)
        if not path:
            raise ValueError("parameter scenario: expected the path of a scenario YAML file, got ''")
        self.sc: Scenario = load_scenario(path)
        sim = self.sc.section("sim")
        d("seed", int(self.sc.seed), ParameterDescriptor(
            description="seed of initial poses, calibration errors and slip (default: the scenario's)",
            read_only=True, integer_range=[IntegerRange(from_value=0, to_value=2**31 - 1, step=1)]))
        d("speed", 1.0, float_param("sim seconds per wall second (0 < speed <= 1000)", 1e-3, 1000.0, True))
        d("step", float(sim["step"]), float_param("simulation step (sim s; default: the scenario's sim.step)",
            *RANGES["sim.step"], True))
        d("command_timeout", 1.0, float_param("a cmd_vel older than this (sim s) counts as zero", 1e-3, 3600.0, True))
        d("body_radius", EpuckModel().body_radius, float_param(
            "robot disc radius for collisions (m); the e-puck's by default, also for point robots "
            "(a small value makes ideal points that pass each other, as in the thesis's simulations)",
            1e-4, 1.0, True))
        d("start_paused", False, ParameterDescriptor(
            description="hold sim time at 0 (publishing the initial state) until a sim/command 'start' "
                        "arrives, so every process is connected before the first step", read_only=True))
        d("clock_every", 1, ParameterDescriptor(
            description="publish /clock every n-th step (1: every step)", read_only=True,
            integer_range=[IntegerRange(from_value=1, to_value=1000, step=1)]))

        d("lockstep", False, ParameterDescriptor(
            description="wait, before each step, for every active robot's agent to report a control cycle "
                        "within lockstep_period of sim time on epuck_<k>/tick (speed becomes a limit)",
            read_only=True))
        d("lockstep_period", 0.0, float_param(
            "the agents' control period (sim s) for lockstep; 0 = one published clock period", 0.0, 3600.0))
        d("lockstep_timeout", 5.0, float_param(
            "stop waiting for an agent that stays behind this long (wall s)", 0.01, 3600.0))
        d("sensor_lockstep_period", 0.0, float_param(
            "with lockstep: also wait for the target sensor (target_sensor/tick) to report its readings "
            "at its sample instants (sim s; its sample period); 0 = no sensor to wait for", 0.0, 3600.0))
        d("radio_lockstep", False, ParameterDescriptor(
            description="with lockstep: an agent's cycle that sent a packet counts once the radio has relayed it "
                        "(radio/tick)", read_only=True))
        d("odom_ack", False, ParameterDescriptor(
            description="with lockstep: hold each /clock until every active agent has acknowledged the latest "
                        "odometry (epuck_<k>/tick, frame_id odom; agents with reliable_sensors), for agents on "
                        "other hosts, whose best-effort odometry could be lost or overtaken by the /clock",
            read_only=True))
        d("camera_lockstep_period", 0.0, float_param(
            "with lockstep: also wait for the camera stand-in (localizer/tick) to report its frames at their "
            "instants (sim s; its frame period); 0 = no camera to wait for", 0.0, 3600.0))

        g = self.get_parameter
        self.seed = int(g("seed").value)
        self.speed = float(g("speed").value)
        self.dt = float(g("step").value)
        self.step_ns = round(self.dt * _NS)
        self.clock_every = int(g("clock_every").value)
        self.lockstep = bool(g("lockstep").value)
        lp = float(g("lockstep_period").value)
        self.lock_ns = round(lp * _NS) if lp > 0 else self.clock_every * self.step_ns
        self.lock_timeout_ns = round(float(g("lockstep_timeout").value) * _NS)
        # the target sensor reads from t = 0, the camera's first frame is at one period (their docstrings)
        self.sensors = [SensorLock(key, name, topic, round(period * _NS), index=first)
                        for key, name, topic, period, first in (
            (SENSOR, "the target sensor", "target_sensor/tick", float(g("sensor_lockstep_period").value), -1),
            (CAMERA, "the camera", "localizer/tick", float(g("camera_lockstep_period").value), 0))
            if self.lockstep and period > 0]
        self.truth_ns = 0  # the instant of the last ground truth published
        self.radio_lock = self.lockstep and bool(g("radio_lockstep").value)
        self.odom_ack = self.lockstep and bool(g("odom_ack").value)
        self.odom_ns = -1  # the instant of the last odometry published
        self.odom_ack_ns: dict[int, int] = {}  # robot id -> the last odometry instant its agent acknowledged
        self.clock_pending: int | None = None  # a /clock held until the odometry before it is acknowledged
        self.sent_ns: dict[int, int] = {}  # robot id -> sim time of its agent's last cycle that sent a packet
        self.relayed_ns: dict[int, int] = {}  # robot id -> stamp of its last packet the radio relayed
        self.fixed: tuple[int, list[int]] = (-1, [])  # the camera's last frame: its instant, the robots it fixed
        self.fix_ack_ns: dict[int, int] = {}  # robot id -> the instant of the last fix its agent has received
        self.flush_reached: tuple[int, list[int]] = (-1, [])  # the radio's last flush: its instant, receivers
        self.rx_ack_ns: dict[int, int] = {}  # robot id -> the last flush whose copies its agent has
        self.radio_due_ns: int | None = None  # sim-time radio: its earliest copy in flight is due then
        self.flushed_ns = -1  # ... it has published every copy due by then
        self.flush_asked_ns = -1  # ... and was last asked for those due by then
        self.ack_ns: dict[int, int] = {}  # robot id -> sim time of its agent's last reported cycle
        self.cmd_expected: dict[int, int] = {}  # robot id -> cmd_vel messages its agent's last tick says it sent
        self.cmd_count: dict[int, int] = {}  # robot id -> cmd_vel messages received
        self.unresponsive: set[int] = set()
        self.wait_since: int | None = None  # wall time the current lockstep wait began
        self.clock_ns = 0  # the last published sim time
        radius = float(g("body_radius").value)
        self.timeout_ns = round(float(g("command_timeout").value) * _NS)
        self.odom_rate = float(sim["odom_rate"])
        self.gt_rate = float(sim["ground_truth_rate"])
        for name, rate in (("sim.odom_rate", self.odom_rate), ("sim.ground_truth_rate", self.gt_rate)):
            if not rate > 0.0:
                raise ValueError(f"{path}: {name}: expected a rate > 0 Hz, got {rate!r}")

        # -- models ---------------------------------------------------------------------------
        self.rng = np.random.default_rng(self.seed)
        poses = initial_poses(self.sc, self.rng)
        self.point = self.sc.robot_model == "point"
        self.model: EpuckModel | PointModel
        self.state: EpuckState | PointState
        if self.point:
            if float(sim["point_damping"]) != 0.0:
                raise ValueError(f"{path}: sim.point_damping: the core PointModel has no damping; "
                                 f"expected 0, got {sim['point_damping']!r}")
            vmax = float(sim["point_max_speed"])
            self.model = PointModel(order=int(sim["point_order"]), dim=2,
                                    max_speed=vmax if vmax > 0.0 else math.inf)
            self.state = self.model.init_state(poses[:, :2])
            self.heading = poses[:, 2].copy()
        else:
            drift = self.sc.section("drift")
            self.model = EpuckModel(wheel_radius_std=float(drift["wheel_radius_std"]),
                                    axle_std=float(drift["axle_std"]), slip_std=float(drift["slip_std"]),
                                    body_radius=radius)
            self.state = self.model.init_state(poses, rng=self.rng)
        arena = self.sc.section("arena")
        self.arena = Arena(width=float(arena["width"]), height=float(arena["height"]), robot_radius=radius)
        n = poses.shape[0]
        self.contacts = self.arena.init_contacts(n)
        self.ids: list[int] = list(range(n))
        self.index: dict[int, int] = {k: i for i, k in enumerate(self.ids)}
        self.active = np.ones(n, dtype=bool)
        self.cmd = np.zeros((n, 2))
        self.cmd_ns = np.full(n, -(2**62), dtype=np.int64)  # sim time a command arrived
        self.target_motion = TargetMotion(self.sc.targets)
        self.target_x = self.target_motion.initial()
        self.target_rng = np.random.default_rng([self.seed, _TARGET_STREAM])

        # -- time -----------------------------------------------------------------------------
        self.k = 0  # steps done; sim time is k * step_ns
        self.started = False
        self.paused = bool(self.get_parameter("start_paused").value)
        self.last_paused_pub = 0
        self.last_clock_wall = 0  # wall time of the last /clock message
        self.wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.anchor_wall = self.wall.now().nanoseconds
        self.anchor_k = 0
        self.rtf_wall, self.rtf_k = self.anchor_wall, 0
        self.rtf = 0.0
        self.last_odom = -1
        self.last_gt = -1
        self.last_contacts = -1
        period = max(self.dt / self.speed, _MIN_PERIOD)
        self.max_steps = math.ceil(period * self.speed / self.dt) + _CATCH_UP

        # -- topics ---------------------------------------------------------------------------
        self.pub_clock = self.create_publisher(ClockMsg, "/clock", qos.COMMAND)
        self.pub_gt = self.create_publisher(SwarmState, "sim/ground_truth", qos.SENSOR)
        for lock in self.sensors:
            self.create_subscription(Header, lock.topic, lambda m, s=lock: self._on_sensor_tick(s, m), qos.LOCKSTEP)
        if self.radio_lock:
            self.create_subscription(Header, "radio/tick", self._on_radio_tick, qos.LOCKSTEP)
            self.pub_flush = self.create_publisher(Header, "/sim/lockstep/radio_flush", qos.LOCKSTEP)
        self.pub_targets = (self.create_publisher(SwarmState, "sim/targets", qos.SENSOR)
                            if self.target_motion.ids else None)
        self.pub_contacts = self.create_publisher(UInt32, "sim/contacts", qos.COMMAND)
        self.pub_rtf = self.create_publisher(Float64, "sim/rtf", qos.COMMAND)
        self.pub_odom: dict[int, Publisher] = {}
        self.odom_msg: dict[int, Odometry] = {}
        for k in self.ids:
            self._make_robot_topics(k)
        self.create_subscription(SimCommand, "sim/command", self._on_command, qos.COMMAND)
        self.create_timer(period, self._on_wall_tick, clock=self.wall)
        self.create_timer(1.0, self._on_rtf_tick, clock=self.wall)
        self.get_logger().info(
            f"scenario {self.sc.name}: {n} {self.sc.robot_model} robots"
            + (f", {len(self.target_motion.ids)} targets" if self.target_motion.ids else "")
            + f", seed {self.seed}, step {self.dt:g} s, speed {self.speed:g}x "
            f"(stepping every {period * 1e3:.3g} ms wall)")

    # -- robots ---------------------------------------------------------------------------------
    def _make_robot_topics(self, k: int) -> None:
        self._make_robot_io(k)
        if self.lockstep:
            self.create_subscription(Header, f"epuck_{k}/tick", lambda m, k=k: self._on_tick_report(k, m),
                                     qos.LOCKSTEP)

    def _make_robot_io(self, k: int) -> None:
        """Robot ``k``'s command input and odometry output (``cmd_vel``, ``odom``)."""
        self.pub_odom[k] = self.create_publisher(Odometry, f"epuck_{k}/odom", qos.SENSOR_RELIABLE)
        m = Odometry()  # one message per robot, refilled each time (publish copies it)
        m.header.frame_id = f"epuck_{k}/odom"
        m.child_frame_id = f"epuck_{k}/base_link"
        self.odom_msg[k] = m
        self.create_subscription(Twist, f"epuck_{k}/cmd_vel", lambda m, k=k: self._on_cmd(k, m), qos.COMMAND)

    def _on_sensor_tick(self, lock: SensorLock, msg: Header) -> None:
        t = stamp_ns(msg.stamp)
        if lock.key == CAMERA and t >= lock.ack_ns:  # the robots this frame fixed (frame_id: their ids)
            try:
                self.fixed = (t, [int(k) for k in msg.frame_id.split(",") if k])
            except ValueError:
                self.fixed = (t, [])
        lock.ack_ns = max(t, lock.ack_ns)
        if lock.key in self.unresponsive and t >= lock.expect_ns:
            self.unresponsive.discard(lock.key)
            self.get_logger().info(f"lockstep: {lock.name} reports again; waiting for it from now on")
        self._step_if_unblocked()

    def _on_radio_tick(self, msg: Header) -> None:
        if msg.frame_id in ("due", "idle") or msg.frame_id.startswith("flush"):  # sim-time delivery
            t = stamp_ns(msg.stamp)
            if msg.frame_id.startswith("flush"):
                self.flushed_ns = max(t, self.flushed_ns)
                try:  # the receivers whose agents must have the flush's copies before the next cycle
                    self.flush_reached = (t, [int(k) for k in msg.frame_id.partition(":")[2].split(",") if k])
                except ValueError:
                    self.flush_reached = (t, [])
            else:
                self.radio_due_ns = t if msg.frame_id == "due" else None
            self._step_if_unblocked()
            return
        try:
            k = int(msg.frame_id)
        except ValueError:
            return
        self.relayed_ns[k] = max(stamp_ns(msg.stamp), self.relayed_ns.get(k, -1))
        if RADIO in self.unresponsive:
            self.unresponsive.discard(RADIO)
            self.get_logger().info("lockstep: the radio reports again; waiting for it from now on")
        self._step_if_unblocked()

    def _on_tick_report(self, k: int, msg: Header) -> None:
        t = stamp_ns(msg.stamp)
        if msg.frame_id in ("fix", "rx", "odom"):  # the agent has its camera fix / the radio's copies of t /
            # its odometry of t (none of them a cycle)
            acks = {"fix": self.fix_ack_ns, "rx": self.rx_ack_ns, "odom": self.odom_ack_ns}[msg.frame_id]
            acks[k] = max(t, acks.get(k, -1))
            self._step_if_unblocked()
            return
        self.ack_ns[k] = max(t, self.ack_ns.get(k, 0))
        kind, at, cmds = msg.frame_id.partition("@")  # "tx" if it sent a packet; @ its cmd_vel count so far
        if at and cmds.isdigit() and self.counts_cmd_vel:
            self.cmd_expected[k] = max(int(cmds), self.cmd_expected.get(k, 0))
        if kind == "tx":
            self.sent_ns[k] = max(t, self.sent_ns.get(k, -1))
        if k in self.unresponsive and t > self.clock_ns - self.lock_ns:
            self.unresponsive.discard(k)
            self.get_logger().info(f"lockstep: epuck_{k} reports again; waiting for it from now on")
        self._step_if_unblocked()

    def _step_if_unblocked(self) -> None:
        """After a report: if it was the last one a lock-step wait needed, step now, not at the
        next stepping timer."""
        if self.wait_since is not None and not self._lagging():
            self._on_wall_tick()

    def _late_sensors(self) -> list[int]:
        """The sensors (keys) that have not yet reported the instant they sample at."""
        return [s.key for s in self.sensors if s.key not in self.unresponsive and s.ack_ns < s.expect_ns]

    def _lagging(self) -> list[int]:
        """Who the run waits for: the sensors that have not reported the instant they last
        sampled at; the active robots whose agent has not reported a cycle within one control
        period of the clock; the radio if it has not relayed a packet such a cycle sent."""
        late = self._late_sensors()
        if self.clock_pending is not None:  # the held /clock waits for the odometry acknowledgements alone
            return late + [k for i, k in enumerate(self.ids) if self.active[i] and k not in self.unresponsive
                           and self.odom_ack_ns.get(k, -1) < self.odom_ns]
        for (t_ack, robots), acks in ((self.fixed, self.fix_ack_ns), (self.flush_reached, self.rx_ack_ns)):
            # every fix of the camera's last frame and every copy of the radio's last flush is with its
            # agent before the agent's next cycle
            late += [k for k in robots if k in self.index and self.active[self.index[k]]
                     and k not in self.unresponsive and acks.get(k, -1) < t_ack]
        if self.clock_ns < self.lock_ns:
            return late  # no cycle is due before the first period has passed
        due = self.clock_ns - self.lock_ns
        late += [k for i, k in enumerate(self.ids)
                 if self.active[i] and k not in self.unresponsive and (
                     self.ack_ns.get(k, -1) <= due or self.cmd_count.get(k, 0) < self.cmd_expected.get(k, 0))]
        # a robot counts from its first relayed packet (the radio subscribes to a robot that joins
        # only once it sees it: its first packets may go unheard, and none would ever be reported)
        if self.radio_lock and RADIO not in self.unresponsive and any(
                self.active[i] and k in self.relayed_ns and self.sent_ns.get(k, -1) > self.relayed_ns[k]
                for i, k in enumerate(self.ids)):
            late.append(RADIO)
        if not late and self.radio_lock and RADIO not in self.unresponsive and self.radio_due_ns is not None:
            # before the next /clock, the copies due within the control period it begins (the one they
            # fall due in: the radio's lead on the wall clock did the same, undeterministically)
            t_next = (self.k + 1) * self.step_ns
            horizon = t_next + self.clock_every * self.step_ns
            if (self.k + 1) % self.clock_every == 0 and self.radio_due_ns <= horizon and self.flushed_ns < horizon:
                if self.flush_asked_ns < horizon:
                    self.flush_asked_ns = horizon
                    self.pub_flush.publish(Header(stamp=_stamp(horizon)))
                late.append(RADIO)
        return late

    def _lockstep_ready(self, now: int) -> bool:
        """May the next step be taken? Gives up on agents that stay behind too long."""
        if not self.lockstep:
            return True
        late = self._lagging()
        if not late and self.clock_pending is not None:  # every agent has the odometry: the held /clock now
            self._publish_clock(self.clock_pending)
            self.clock_pending = None
            late = self._lagging()
        if not late:
            self.wait_since = None
            return True
        if self.wait_since is None:
            self.wait_since = now
            return False
        if now - self.wait_since < self.lock_timeout_ns:
            if now - self.last_clock_wall > _CLOCK_REPEAT_NS:
                # /clock is best effort (rclpy's TimeSource subscribes it so): an agent that lost
                # the update would never run the cycle this wait is for. Say the time again.
                self.last_clock_wall = now
                self.pub_clock.publish(ClockMsg(clock=_stamp(self.clock_ns)))
                if self._late_sensors():  # the sensors' input is best effort as well
                    self._publish_truth(_stamp(self.truth_ns))
            return False
        self.unresponsive.update(late)
        self.wait_since = None
        names = {RADIO: "the radio", **{s.key: s.name for s in self.sensors}}
        self.get_logger().warning(
            f"lockstep: not waiting any more for {', '.join(names.get(k, f'epuck_{k}') for k in late)} "
            f"(no report for {self.lock_timeout_ns / _NS:g} s wall)")
        return True

    def _on_cmd(self, k: int, msg: Twist) -> None:
        self.cmd_count[k] = self.cmd_count.get(k, 0) + 1  # every message, taken or not (the ticks count them)
        i = self.index[k]
        if not self.active[i]:
            return  # a switched-off robot ignores commands
        c = (msg.linear.x, msg.linear.y) if self.point else (msg.linear.x, msg.angular.z)
        if not all(math.isfinite(v) for v in c):
            self.get_logger().warning(f"epuck_{k}/cmd_vel ignored: non-finite {c}", throttle_duration_sec=5.0)
            return
        self.cmd[i] = c
        self.cmd_ns[i] = self.k * self.step_ns
        if self.lockstep:
            self._step_if_unblocked()

    def _on_command(self, msg: SimCommand) -> None:
        k, action = int(msg.robot_id), str(msg.action)
        if action == "start":
            if self.paused:
                self.paused = False
                self.get_logger().info("start: sim time runs")
            return
        if action == "add":
            if k in self.index:
                self.get_logger().warning(f"add ignored: robot {k} exists")
                return
            self._add_robot(k, (msg.x, msg.y, msg.theta))
            self.get_logger().info(f"robot {k} added at ({msg.x:.3f}, {msg.y:.3f}, {msg.theta:.3f})")
            return
        if action not in ("off", "on"):
            self.get_logger().error(f"sim/command ignored: action expected start | off | on | add, got {action!r}")
            return
        if k not in self.index:
            self.get_logger().error(f"sim/command {action} ignored: no robot {k}")
            return
        i = self.index[k]
        self.active[i] = action == "on"
        self.cmd[i] = 0.0
        self.cmd_ns[i] = -(2**62)
        self.get_logger().info(f"robot {k} switched {action}")

    def _add_robot(self, k: int, pose: tuple[float, float, float]) -> None:
        p = np.array([pose], dtype=float)
        if not np.all(np.isfinite(p)):
            self.get_logger().error(f"add ignored: robot {k} pose must be finite, got {pose}")
            return
        if isinstance(self.model, PointModel):
            self.state = _concat(self.state, self.model.init_state(p[:, :2]))
            self.heading = np.append(self.heading, p[0, 2])
        else:
            self.state = _concat(self.state, self.model.init_state(p, rng=self.rng))
        self.contacts = _grow_contacts(self.contacts, 1)
        self.index[k] = len(self.ids)
        self.ids.append(k)
        self.active = np.append(self.active, True)
        self.cmd = np.vstack([self.cmd, np.zeros((1, 2))])
        self.cmd_ns = np.append(self.cmd_ns, -(2**62))
        self._make_robot_topics(k)

    # -- stepping -------------------------------------------------------------------------------
    def _on_wall_tick(self) -> None:
        now = self.wall.now().nanoseconds
        if self.paused:
            if now - self.last_paused_pub > 200_000_000:  # the initial state, 5 times a wall second
                self.last_paused_pub = now
                self.pub_clock.publish(ClockMsg(clock=_stamp(0)))
                self._publish_truth(_stamp(0))
            return
        if not self.started:
            self.started = True
            self.anchor_wall = self.rtf_wall = now  # the pace counts from the first callback
            self._publish(0)  # the initial state at t = 0
        target = self.anchor_k + int((now - self.anchor_wall) * self.speed // self.step_ns)
        due = target - self.k
        for _ in range(min(due, self.max_steps)):
            if not self.context.ok():
                return
            if not self._lockstep_ready(now):
                # waiting for agents: the pace restarts from here, with the next step allowed at
                # once (the report that unblocks it steps from its callback, see _on_tick_report)
                self.anchor_wall, self.anchor_k = now, self.k + 1
                return
            try:
                self._step()
            except Exception:
                if self.context.ok():
                    raise
                return  # Ctrl-C shut the context down in the middle of a step: stop quietly
        if due > self.max_steps:  # cannot keep up: give up the backlog, keep the pace from here
            self.anchor_wall, self.anchor_k = now, self.k

    def _on_rtf_tick(self) -> None:
        now = self.wall.now().nanoseconds
        if now > self.rtf_wall:
            self.rtf = (self.k - self.rtf_k) * self.step_ns / (now - self.rtf_wall)
        self.rtf_wall, self.rtf_k = now, self.k
        self.pub_rtf.publish(Float64(data=float(self.rtf)))
        self.get_logger().info(f"t = {self.k * self.dt:.1f} s sim, real-time factor {self.rtf:.2f}",
                               throttle_duration_sec=30.0)

    def _step(self) -> None:
        cmd = self._commands(self.k * self.step_ns)
        if isinstance(self.model, PointModel) and isinstance(self.state, PointState):
            before = self.state.position
            moved_p = self.model.step(self.state, cmd, self.dt)
            res = self.arena.resolve(moved_p.position, self.contacts, previous=before, active=self.active)
            self.state = replace(moved_p, position=res.positions)
        elif isinstance(self.model, EpuckModel) and isinstance(self.state, EpuckState):
            before = self.state.pose[:, :2]
            moved_e = self.model.step(self.state, cmd, self.dt, rng=self.rng)
            res = self.arena.resolve(moved_e.pose[:, :2], self.contacts, previous=before, active=self.active)
            self.state = moved_e.with_positions(res.positions)
        else:  # unreachable: model and state are made together
            raise TypeError(f"model {type(self.model).__name__} with state {type(self.state).__name__}")
        self.contacts = res.contacts
        if self.target_motion.ids:
            self.target_x = self.target_motion.step(self.target_x, self.dt, self.target_rng)
        self.k += 1
        self._publish(self.k)

    def _commands(self, t_ns: int) -> np.ndarray:
        """The commands held over the next step: stale ones and those of switched-off robots 0."""
        cmd = self.cmd.copy()
        stale = (t_ns - self.cmd_ns) > self.timeout_ns
        cmd[stale | ~self.active] = 0.0
        return cmd

    def _publish(self, k: int) -> None:
        """Instant ``k``'s odometry, ground truth and contacts, then its /clock."""
        t_ns = k * self.step_ns
        t = t_ns / _NS
        stamp = _stamp(t_ns)
        idx = math.floor(t * self.odom_rate + 1e-9)
        if idx > self.last_odom:
            self.last_odom = idx
            self._publish_odom(stamp)
            self.odom_ns = t_ns
        idx = math.floor(t * self.gt_rate + 1e-9)
        if idx > self.last_gt:
            self.last_gt = idx
            self._publish_truth(stamp)
            self.truth_ns = t_ns
            for lock in self.sensors:
                lock.truth_published(t_ns)
        idx = math.floor(t + 1e-9)
        if idx > self.last_contacts:
            self.last_contacts = idx
            self.pub_contacts.publish(UInt32(data=min(self.contacts.total_pair_contacts, 2**32 - 1)))
        if k % self.clock_every == 0:
            if self.odom_ack and k > 0:
                self.clock_pending = t_ns  # published once every agent has acknowledged the odometry
            else:
                self._publish_clock(t_ns)

    def _publish_clock(self, t_ns: int) -> None:
        self.pub_clock.publish(ClockMsg(clock=_stamp(t_ns)))
        self.last_clock_wall = self.wall.now().nanoseconds
        self.clock_ns = t_ns

    def _poses(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """True poses, odometry poses ``(N, 3)`` and child-frame twists ``(N, 3)`` (vx, vy, wz)."""
        n = len(self.ids)
        if isinstance(self.state, PointState):
            true = np.column_stack([self.state.position, self.heading])
            c, s = np.cos(self.heading), np.sin(self.heading)
            v = self.state.velocity  # world frame -> base frame (a rotation by -heading)
            twist = np.column_stack([c * v[:, 0] + s * v[:, 1], -s * v[:, 0] + c * v[:, 1], np.zeros(n)])
            return true, true, twist
        tw = self.state.odom_twist
        return self.state.pose, self.state.odom, np.column_stack([tw[:, 0], np.zeros(n), tw[:, 1]])

    def _publish_odom(self, stamp: Time) -> None:
        _, odom, twist = self._poses()
        quat = yaw_to_quaternion(odom[:, 2])
        for i, k in enumerate(self.ids):
            if not self.active[i]:
                continue
            m = self.odom_msg[k]
            m.header.stamp = stamp
            p = m.pose.pose
            p.position.x, p.position.y = float(odom[i, 0]), float(odom[i, 1])
            p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w = (float(q) for q in quat[i])
            m.twist.twist.linear.x, m.twist.twist.linear.y = float(twist[i, 0]), float(twist[i, 1])
            m.twist.twist.angular.z = float(twist[i, 2])
            self.pub_odom[k].publish(m)

    def _publish_truth(self, stamp: Time) -> None:
        true, _, _ = self._poses()
        m = SwarmState()
        m.header.stamp = stamp
        m.header.frame_id = "world"
        m.ids = list(self.ids)
        m.active = [bool(a) for a in self.active]
        m.x = true[:, 0].tolist()
        m.y = true[:, 1].tolist()
        m.theta = wrap_angles(true[:, 2]).tolist()
        self.pub_gt.publish(m)
        if self.pub_targets is not None:
            t = SwarmState()
            t.header.stamp = stamp
            t.header.frame_id = "world"
            t.ids = list(self.target_motion.ids)
            t.active = [True] * len(t.ids)
            t.x = self.target_x[:, 0].tolist()
            t.y = self.target_x[:, 1].tolist()
            t.theta = [0.0] * len(t.ids)
            self.pub_targets.publish(t)


def main(args: list[str] | None = None) -> None:
    spin_node(SimulatorNode, args)


if __name__ == "__main__":
    main()
