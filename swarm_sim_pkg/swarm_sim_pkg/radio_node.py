"""The radio: relays every robot's broadcast to the robots that can hear it.

Robot positions come from one of two sources (parameter ``pose_source``, read-only):

- ``ground_truth`` (the default; the simulator): the node learns the robots and their true
  centre positions from ``/sim/ground_truth`` (swarm_msgs/SwarmState). A robot is active while
  the latest ground truth marks it so.
- ``camera`` (real e-pucks: no ground truth): the robots are the ids of ``robot_ids`` (integer
  array, read-only, required), their positions the latest ``/epuck_<k>/camera_pose`` of each
  (geometry_msgs/PoseWithCovarianceStamped, sensor QoS, from an external localizer; only x and y
  are used). A robot is active while its latest pose was received at most ``pose_timeout``
  seconds ago on the node clock (default 5 s); one that never had a pose, or whose latest is
  older (or, after the clock jumped back, newer than now), is inactive, as if switched off. The time of a pose is
  the node clock's at receipt, not the message's header stamp: an external localizer may stamp
  on another clock. A pose with a non-finite x or y is ignored (a warning, throttled to 5 s,
  counts them).

For every robot (as it appears in the ground truth, or from the start with ``camera``) the
node subscribes ``/epuck_<k>/radio/tx`` and publishes ``/epuck_<k>/radio/rx``
(swarm_msgs/RadioPacket, reliable: losses are the channel model's, not the transport's).
Inactive robots neither send nor receive.

A packet on ``/epuck_<k>/radio/tx`` gets ``sender = k`` (whatever it said: no agent can speak
for another). Packets whose arrays are inconsistent (``len(layout_names) != len(layout_sizes)``,
``sum(layout_sizes) != len(data)``) or that hold non-finite ``x``, ``y`` or ``data`` are dropped
and counted as ``dropped_invalid``. A valid packet is serialized once and handed to the channel
(``swarm_sim_pkg.core.radio``: range between the positions at send time, independent loss
per copy, latency plus jitter per copy, all copies of a packet drawn at once); each copy is
that serialized message published on the receiver's ``radio/rx``.

Timing. The channel runs on a ``DeliveryClock``: the node clock, and between two updates of
sim time (``/clock``) the steady wall clock, at most a lead past the last update: by default
one ``/clock`` period (the latest step of sim time; steps over 1 s are taken for jumps and
leave it), or ``wall_lead`` seconds. Copies due at once (delay 0) are published in the tx
callback; later ones by a steady-clock timer set for the earliest copy in flight (running at
most every ``delivery_period``), and, for copies due beyond the lead, as soon as ``/clock``
gets there (a clock-jump callback sets the timer). So in real time (``use_sim_time`` false)
and in a simulation running at real time a copy arrives after its modeled delay in wall time,
not at the next ``/clock`` message. Faster than real time, it arrives at the first moment
either clock gets there; slower (or waiting in lock step), at most the lead early in sim time,
i.e. with the default lead within the sim step it is due in instead of at the next one.
``wall_lead`` 0 delivers strictly on the node clock (at the first ``/clock`` message at or
past the copy's delivery time).

``/radio/tick`` (std_msgs/Header, out): after every packet taken from ``/epuck_<k>/radio/tx``
(relayed, dropped as invalid or from a switched-off robot), the packet's stamp with
``frame_id`` = ``k``: the copies due at once have been published. The simulator's lock step
(``radio_lockstep``) waits for it before it shows the next ``/clock``, so every agent's next
cycle finds them (copies with a delay are still timed on the wall clock as above).

Delivery in sim time (``lockstep``: the simulator's lock step; the runner sets it). Then no
copy is timed on the wall clock: a packet's send time is its stamp (the sim time of the agent's
cycle), its loss and jitter are drawn from a generator of its own, made from ``(seed, sender,
stamp, seq)`` (the same draws whatever order packets arrive in, from one host or several), and
every copy, due at once or later, waits in the channel until the simulator, before it steps
sim time to ``T``, asks for the copies due by ``T`` (``/sim/lockstep/radio_flush``,
std_msgs/Header, stamp ``T``): the radio publishes them, ordered by send time and sender, and
answers on ``/radio/tick`` (``frame_id`` ``flush:`` and the receivers that got a copy, stamp
``T``), after a barrier on each of those receivers' ``radio/rx`` (a packet from sender
``RADIO_BARRIER``, stamp ``T``: one writer per topic, so every copy is before it); each agent
acknowledges its barrier, and the simulator waits for that before the next ``/clock``. After every change of what is in
flight it also reports there the earliest copy due (``frame_id`` ``due``, stamp its delivery
time; ``idle``: none), before the packet's own tick, so the simulator only asks when a copy
falls due: before each ``/clock`` it asks for those due within the control period that ``/clock``
begins. A copy is then with every agent from the cycle that starts the period it falls due in, on
any machine, and a run with latency repeats to the bit.

``/radio/stats`` (swarm_msgs/RadioStats, 1 Hz on the node clock): cumulative ``sent`` (valid
packets handed to the channel), ``delivered`` (copies published), ``dropped_loss``,
``dropped_range`` (copies to active robots out of range, plus the rare copy whose receiver was
switched off, or whose camera pose timed out, while it was in flight) and ``dropped_invalid``.
Once nothing is in flight, ``delivered + dropped_loss + dropped_range`` = the copies, one per
other active robot per packet.

``/radio/config`` (swarm_msgs/RadioConfig, in, reliable) changes the model at run time
(radio degradation): a field that is NaN or < 0 keeps its value; ``range_m`` 0 or inf means
all-to-all. Copies already in flight keep their delivery times. A config the channel refuses
(e.g. ``loss_prob`` > 1) is ignored as a whole (an error is logged).

``/radio/state`` (swarm_msgs/RadioConfig, out, latched: reliable, transient local, depth 1) is
the model in effect, so that a bag alone says which graph the robots had: published once at
start and again after every accepted ``/radio/config`` (also one that changes nothing), with
every field the value in effect (never a "keep" marker; ``range_m`` is ``inf`` for
all-to-all) and the header stamped with the node clock when it took effect (sim time 0 at a
start before the first ``/clock``). The jitter model (``jitter_model``, read-only) and the
pose source are not in the message.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseWithCovarianceStamped
from rcl_interfaces.msg import IntegerRange, ParameterDescriptor
from rclpy.clock import Clock, ClockChange, ClockType, JumpThreshold, TimeJump
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rclpy.serialization import serialize_message
from std_msgs.msg import Header

from swarm_common import qos
from swarm_common.limits import RADIO_BARRIER, RANGES
from swarm_common.node_util import float_param, spin_node
from swarm_msgs.msg import RadioConfig, RadioPacket, RadioStats, SwarmState
from swarm_sim_pkg.core.radio import DeliveryClock, RadioChannel, RadioModel

__all__ = ["RadioNode", "check_packet", "main"]

JITTER_MODELS = ("normal", "uniform")
POSE_SOURCES = ("ground_truth", "camera")
MAX_AUTO_LEAD = 1.0  # s: the longest step of sim time taken for the /clock period


def _all_finite(data: Any) -> bool:
    """Whether a float64 sequence (rclpy: ``array.array('d')``) holds no NaN or inf."""
    # Measured (docs/radio.md): below ~200 values one Python sum beats numpy's call overhead;
    # finite values have a finite sum unless it overflows, which the exact check then settles.
    if len(data) <= 200 and math.isfinite(sum(data)):
        return True
    return bool(np.isfinite(np.asarray(data, dtype=np.float64)).all())  # a view of the buffer


def check_packet(msg: RadioPacket) -> str | None:
    """Why a packet is malformed, or None when its arrays are consistent and finite."""
    names, sizes, data = msg.layout_names, msg.layout_sizes, msg.data
    if len(names) != len(sizes):
        return f"{len(names)} layout_names but {len(sizes)} layout_sizes"
    total = sum(sizes)
    if total != len(data):
        return f"layout_sizes add up to {total} but data has {len(data)} values"
    if not (math.isfinite(msg.x) and math.isfinite(msg.y)):
        return f"x/y: expected finite values, got ({msg.x}, {msg.y})"
    if not _all_finite(data):
        return "data: expected finite values, got NaN or inf"
    return None


def _keep(value: float) -> bool:
    return math.isnan(value) or value < 0.0


class RadioNode(Node):
    """Range-limited, lossy, delayed broadcast between the robots' agents."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("radio", **kwargs)
        d = self.declare_parameter
        d("range", math.inf, float_param("communication range between true centres (m); 0 or inf: all-to-all",
            *RANGES["radio.range"], True))
        d("loss", 0.0, float_param("probability that one copy of a packet is lost", *RANGES["radio.loss"], True))
        d("latency", 0.0, float_param("fixed delay of every copy (s)", *RANGES["radio.latency"], True))
        d("jitter", 0.0, float_param(
            "jitter scale (s): std of the half-normal, or width of the uniform", *RANGES["radio.jitter"], True))
        d("jitter_model", "normal", ParameterDescriptor(
            description="normal (half-normal jitter of std `jitter`) | uniform (on [0, jitter])",
            read_only=True))
        d("seed", 1, ParameterDescriptor(
            description="seed of the loss and jitter draws", read_only=True,
            integer_range=[IntegerRange(from_value=0, to_value=2**31 - 1, step=1)]))
        d("wall_lead", -1.0, float_param(
            "on sim time, how far (s) delivery may run ahead of the last /clock update on the wall clock, so "
            "that copies arrive after their delay in wall time rather than at the next /clock; < 0: one "
            "/clock period (the latest step of sim time); 0: strictly on the node clock", -1.0, 10.0, True))
        d("delivery_period", 0.001, float_param(
            "shortest interval between two runs of the delivery timer (s, steady clock)", 1e-4, 1.0, True))
        d("stats_period", 1.0, float_param("period of /radio/stats (s, node clock)", 0.01, 3600.0, True))
        d("pose_source", "ground_truth", ParameterDescriptor(
            description="ground_truth (/sim/ground_truth) | camera (each robot's epuck_<k>/camera_pose)",
            read_only=True))
        d("robot_ids", Parameter.Type.INTEGER_ARRAY, ParameterDescriptor(
            description="with pose_source camera (required): the robots' ids", read_only=True))
        d("lockstep", False, ParameterDescriptor(
            description="deliver in sim time at the simulator's request (/sim/lockstep/radio_flush), with "
                        "per-packet draws: runs repeat to the bit (module docstring)", read_only=True))
        d("pose_timeout", 5.0, float_param(
            "with pose_source camera: a robot whose latest camera pose was received more than this long "
            "ago (s, node clock), or never, is inactive; > 0", 0.0, math.inf, True))

        g = self.get_parameter
        jitter_model = str(g("jitter_model").value)
        if jitter_model not in JITTER_MODELS:
            raise ValueError(f"parameter jitter_model: expected one of {', '.join(JITTER_MODELS)}, "
                             f"got {jitter_model!r}")
        pose_source = str(g("pose_source").value)
        if pose_source not in POSE_SOURCES:
            raise ValueError(f"parameter pose_source: expected one of {', '.join(POSE_SOURCES)}, "
                             f"got {pose_source!r}")
        robot_ids = [int(k) for k in self.get_parameter_or("robot_ids").value or []]
        self._camera = pose_source == "camera"
        self._pose_timeout = float(g("pose_timeout").value)
        if self._pose_timeout <= 0.0:
            raise ValueError(f"parameter pose_timeout: expected a value > 0, got {self._pose_timeout!r}")
        if self._camera:
            if not robot_ids:
                raise ValueError("parameter robot_ids: required with pose_source camera (there is no ground "
                                 "truth to learn the robots from), got none")
            if min(robot_ids) < 0 or len(set(robot_ids)) != len(robot_ids):
                raise ValueError(f"parameter robot_ids: expected distinct ids >= 0, got {robot_ids}")
        rng_m = float(g("range").value)
        model = RadioModel(range_m=math.inf if rng_m == 0.0 else rng_m, loss_prob=float(g("loss").value),
                           latency_s=float(g("latency").value), jitter_s=float(g("jitter").value),
                           jitter="normal" if jitter_model == "normal" else "uniform")
        self.seed = int(g("seed").value)
        self.channel: RadioChannel[bytes] = RadioChannel(model, np.random.default_rng(self.seed))
        self.lockstep = bool(g("lockstep").value)

        self.ids: list[int] = []  # robot ids in channel index order (never reordered)
        self.index: dict[int, int] = {}
        self.positions = np.zeros((0, 2))
        self.active = np.zeros(0, dtype=bool)
        self.pub_rx: dict[int, Publisher] = {}
        self._pubs: list[Publisher] = []  # radio/rx by channel index
        self.dropped_invalid = 0
        self.dropped_off = 0  # copies whose receiver was switched off while in flight
        self.delivered = 0
        self.ignored_inactive = 0  # packets from switched-off senders (not counted as sent)
        self.ignored_poses = 0  # camera poses with a non-finite position

        # delivery: the channel's clock, and a steady-clock timer set for the next copy due
        lead = float(g("wall_lead").value)
        self._auto_lead = lead < 0.0  # follow the /clock period
        self._lead = 0.0 if self._auto_lead else lead  # until a first step of sim time is seen
        self.delivery_clock = DeliveryClock(self._lead if self.get_clock().ros_time_is_active else math.inf)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._min_period = float(g("delivery_period").value)
        self._timer = self.create_timer(1.0, self._on_delivery_timer, clock=self._steady)
        self._timer.cancel()
        self._armed: float | None = None  # the steady time the timer is set for
        self._last_run = -math.inf
        self._jump = self.get_clock().create_jump_callback(
            JumpThreshold(min_forward=Duration(nanoseconds=1), min_backward=Duration(nanoseconds=-1),
                          on_clock_change=True),
            post_callback=self._on_clock_jump)

        self.pub_stats = self.create_publisher(RadioStats, "radio/stats", qos.COMMAND)
        self.pub_state = self.create_publisher(RadioConfig, "radio/state", qos.LATCHED)
        self.pub_tick = self.create_publisher(Header, "radio/tick", qos.LOCKSTEP)  # for the lock step
        if self.lockstep:
            self.create_subscription(Header, "/sim/lockstep/radio_flush", self._on_flush, qos.LOCKSTEP)
        if self._camera:
            for k in robot_ids:
                self._add_robot(k)
                self.create_subscription(PoseWithCovarianceStamped, f"epuck_{k}/camera_pose",
                                         lambda m, k=k: self._on_camera_pose(k, m), qos.SENSOR)
            self._seen = np.full(len(self.ids), -math.inf)  # node time (s) of each robot's latest pose
        else:
            if robot_ids:
                self.get_logger().warning("parameter robot_ids ignored: the robots come from the ground truth")
            self.create_subscription(SwarmState, "sim/ground_truth", self._on_truth, qos.SENSOR)
        self.create_subscription(RadioConfig, "radio/config", self._on_config, qos.COMMAND)
        self.create_timer(float(g("stats_period").value), self._publish_stats)
        self.get_logger().info(f"radio: {self._describe(model)}")
        self.pub_state.publish(self.state())
        if self._camera:
            self.get_logger().info(f"radio: positions from camera_pose of robots {robot_ids}, "
                                   f"pose timeout {self._pose_timeout:g} s")

    @staticmethod
    def _describe(m: RadioModel) -> str:
        return (f"range {m.range_m:g} m, loss {m.loss_prob:g}, latency {m.latency_s:g} s, "
                f"jitter {m.jitter_s:g} s ({m.jitter})")

    def destroy_node(self) -> None:
        self._jump.unregister()
        super().destroy_node()

    # -- robots -----------------------------------------------------------------------------------
    def _on_truth(self, msg: SwarmState) -> None:
        n = len(msg.ids)
        if not (len(msg.active) == len(msg.x) == len(msg.y) == n):
            self.get_logger().error("ground truth ignored: ids, active, x and y differ in length",
                                    throttle_duration_sec=5.0)
            return
        for k in msg.ids:
            if int(k) not in self.index:
                self._add_robot(int(k))
        active = np.zeros(len(self.ids), dtype=bool)
        pos = self.positions.copy()
        for k, a, x, y in zip(msg.ids, msg.active, msg.x, msg.y, strict=True):
            i = self.index[int(k)]
            if math.isfinite(x) and math.isfinite(y):
                pos[i] = (x, y)
                active[i] = bool(a)
        self.positions, self.active = pos, active

    def _on_camera_pose(self, k: int, msg: PoseWithCovarianceStamped) -> None:
        p = msg.pose.pose.position
        if not (math.isfinite(p.x) and math.isfinite(p.y)):
            self.ignored_poses += 1
            self.get_logger().warning(
                f"camera pose of epuck_{k} ignored: expected a finite position, got ({p.x}, {p.y}) "
                f"({self.ignored_poses} ignored so far)", throttle_duration_sec=5.0)
            return
        i = self.index[k]
        self.positions[i] = (p.x, p.y)
        self._seen[i] = self.get_clock().now().nanoseconds * 1e-9
        self._expire_poses()

    def _expire_poses(self) -> None:
        """With camera poses: active = the latest pose received within ``pose_timeout`` (node clock)."""
        age = self.get_clock().now().nanoseconds * 1e-9 - self._seen
        self.active = (age >= 0.0) & (age <= self._pose_timeout)

    def _add_robot(self, k: int) -> None:
        self.index[k] = len(self.ids)
        self.ids.append(k)
        self.positions = np.vstack([self.positions, np.zeros((1, 2))])
        self.active = np.append(self.active, False)
        self.pub_rx[k] = self.create_publisher(RadioPacket, f"epuck_{k}/radio/rx", qos.RADIO)
        self._pubs.append(self.pub_rx[k])
        self.create_subscription(RadioPacket, f"epuck_{k}/radio/tx", lambda m, k=k: self._on_tx(k, m),
                                 qos.RADIO)
        self.get_logger().info(f"robot {k} joined the radio")

    # -- traffic ----------------------------------------------------------------------------------
    def _now(self) -> tuple[float, float]:
        """(the channel's time, the steady time), both in s."""
        w = self._steady.now().nanoseconds * 1e-9
        return self.delivery_clock.now(self.get_clock().now().nanoseconds * 1e-9, w), w

    def _on_tx(self, k: int, msg: RadioPacket) -> None:
        try:
            self._relay(k, msg)
        finally:  # the packet is dealt with (the simulator's lock step waits for this)
            self.pub_tick.publish(Header(stamp=msg.header.stamp, frame_id=str(k)))

    def _relay(self, k: int, msg: RadioPacket) -> None:
        if self._camera:
            self._expire_poses()
        i = self.index[k]
        if not self.active[i]:
            self.ignored_inactive += 1
            return
        reason = check_packet(msg)
        if reason is not None:
            self.dropped_invalid += 1
            self.get_logger().warning(f"packet from epuck_{k} dropped: {reason}", throttle_duration_sec=5.0)
            return
        msg.sender = k
        if self.lockstep:  # sim time: the stamp is the send time; the copies wait for a flush
            stamp = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
            rng = np.random.default_rng([self.seed, k, stamp, int(msg.seq)])
            self.channel.send(stamp * 1e-9, i, serialize_message(msg), self.positions, active=self.active, rng=rng)
            self._report_due()
            return
        now, wall = self._now()
        self.channel.send(now, i, serialize_message(msg), self.positions, active=self.active)
        self._deliver(now)
        self._arm(wall)

    def _report_due(self) -> None:
        nxt = self.channel.next_due()
        if nxt is None:
            self.pub_tick.publish(Header(frame_id="idle"))
            return
        ns = math.ceil(nxt * 1e9 - 1e-3)  # the instant it is due at (ns), not before
        self.pub_tick.publish(Header(stamp=Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000), frame_id="due"))

    def _on_flush(self, msg: Header) -> None:
        """The simulator steps to ``msg.stamp``: publish every copy due by then, in a fixed order."""
        t_ns = int(msg.stamp.sec) * 1_000_000_000 + int(msg.stamp.nanosec)
        reached: list[int] = []
        try:
            reached = self._deliver(t_ns * 1e-9 + 1e-12, ordered=True)
            for i in reached:  # after its copies, on the same topic (one writer: in order), the flush's end
                self._pubs[i].publish(RadioPacket(header=Header(stamp=msg.stamp), sender=RADIO_BARRIER))
        finally:
            self._report_due()
            ids = ",".join(str(self.ids[i]) for i in reached)
            self.pub_tick.publish(Header(stamp=msg.stamp, frame_id=f"flush:{ids}"))

    def _deliver(self, now: float, ordered: bool = False) -> list[int]:
        """Publish every copy due by ``now``; the receivers (channel indices) that got one, in order."""
        active, pubs = self.active, self._pubs
        due = self.channel.pop_due(now)
        if ordered:  # independent of the order the packets came in
            due.sort(key=lambda c: (c.send_time, self.ids[c.sender]))
        reached: set[int] = set()
        for c in due:
            rcv = c.receivers
            on = rcv[active[rcv]]
            data = c.payload
            for i in on.tolist():
                pubs[i].publish(data)
                reached.add(i)
            self.delivered += on.size
            self.dropped_off += rcv.size - on.size
        return sorted(reached)

    def _arm(self, wall: float) -> None:
        """Set the delivery timer for the earliest copy in flight, or stop it (not in lock step)."""
        if self.lockstep:
            return
        nxt = self.channel.next_due()
        at = None if nxt is None else self.delivery_clock.wall_time_at(nxt)
        if at is None:  # nothing in flight, or only a later /clock gets there
            if self._armed is not None:
                self._timer.cancel()
                self._armed = None
            return
        at = max(at, self._last_run + self._min_period)
        if self._armed is not None and self._armed <= at:
            return
        self._timer.timer_period_ns = max(round((at - wall) * 1e9), 1000)
        self._timer.reset()
        self._armed = at

    def _on_delivery_timer(self) -> None:
        self._timer.cancel()
        self._armed = None
        if self._camera:
            self._expire_poses()
        now, wall = self._now()
        self._last_run = wall
        self._deliver(now)
        self._arm(wall)

    def _on_clock_jump(self, jump: TimeJump) -> None:
        if jump.clock_change == ClockChange.ROS_TIME_ACTIVATED:
            self.delivery_clock.lead = self._lead
        elif jump.clock_change == ClockChange.ROS_TIME_DEACTIVATED:
            self.delivery_clock.lead = math.inf
        elif self._auto_lead and jump.clock_change == ClockChange.ROS_TIME_NO_CHANGE:
            step = jump.delta.nanoseconds * 1e-9
            if 0.0 < step <= MAX_AUTO_LEAD:  # a larger step is a jump (start, seek), not a period
                self._lead = self.delivery_clock.lead = step
        _, wall = self._now()  # the new node time, seen now
        self._arm(wall)

    def _on_config(self, msg: RadioConfig) -> None:
        m = self.channel.model
        r = float(msg.range_m)
        new_range = m.range_m if _keep(r) else (math.inf if r == 0.0 else r)
        loss = m.loss_prob if _keep(msg.loss_prob) else float(msg.loss_prob)
        latency = m.latency_s if _keep(msg.latency_s) else float(msg.latency_s)
        jitter = m.jitter_s if _keep(msg.jitter_s) else float(msg.jitter_s)
        try:
            model = self.channel.update(range_m=new_range, loss_prob=loss, latency_s=latency, jitter_s=jitter)
        except ValueError as exc:
            self.get_logger().error(f"radio/config ignored: {exc}")
            return
        self.get_logger().info(f"radio now: {self._describe(model)}")
        self.pub_state.publish(self.state())

    # -- state and stats --------------------------------------------------------------------------
    def state(self) -> RadioConfig:
        """The model in effect as a message (stamped now; ``range_m`` inf for all-to-all)."""
        m = self.channel.model
        s = RadioConfig()
        s.header.stamp = self.get_clock().now().to_msg()
        s.range_m, s.loss_prob = float(m.range_m), float(m.loss_prob)
        s.latency_s, s.jitter_s = float(m.latency_s), float(m.jitter_s)
        return s

    def stats(self) -> RadioStats:
        """The cumulative counters as a message (stamped now)."""
        c = self.channel.counters
        s = RadioStats()
        s.header.stamp = self.get_clock().now().to_msg()
        s.sent = c.sent
        s.delivered = self.delivered
        s.dropped_loss = c.dropped_loss
        s.dropped_range = c.dropped_range + self.dropped_off
        s.dropped_invalid = self.dropped_invalid
        return s

    def _publish_stats(self) -> None:
        self.pub_stats.publish(self.stats())


def main(args: list[str] | None = None) -> None:
    spin_node(RadioNode, args)


if __name__ == "__main__":
    main()
