"""The radio node spun in-process with real rclpy: range, loss, latency, invalid packets, stats,
the latched model in effect (/radio/state), delivery between /clock updates, on both executors
the stack may run (node_util.make_executor).

No test asserts an upper bound on a time; the lower bounds (a copy never arrives before its
delay) hold on any machine.
"""

from __future__ import annotations

import math
import time

import pytest

rclpy = pytest.importorskip("rclpy")

from builtin_interfaces.msg import Time  # noqa: E402
from geometry_msgs.msg import PoseWithCovarianceStamped  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from std_msgs.msg import Header  # noqa: E402

from swarm_common import qos  # noqa: E402
from swarm_common.limits import RADIO_BARRIER  # noqa: E402
from swarm_msgs.msg import RadioConfig, RadioPacket, RadioStats, SwarmState  # noqa: E402
from swarm_sim_pkg.radio_node import RadioNode, check_packet  # noqa: E402

try:
    from rclpy.experimental import EventsExecutor
except ImportError:  # older rclpy
    EventsExecutor = None

EXECUTORS = ["single", pytest.param("events", marks=pytest.mark.skipif(EventsExecutor is None,
                                                                       reason="rclpy has no EventsExecutor"))]


@pytest.fixture(params=EXECUTORS)
def executor(request):
    return request.param


def camera_pose(x, y):
    m = PoseWithCovarianceStamped()
    m.header.frame_id = "world"
    m.pose.pose.position.x, m.pose.pose.position.y = float(x), float(y)
    m.pose.pose.orientation.w = 1.0
    return m


def packet(sender=99, seq=0, names=("v",), sizes=(2,), data=(1.0, 2.0), x=0.1, y=0.2, stamp=(0, 0)):
    p = RadioPacket()
    p.header.stamp = Time(sec=stamp[0], nanosec=stamp[1])
    p.sender, p.seq, p.x, p.y, p.degree = sender, seq, x, y, 1
    p.layout_names, p.layout_sizes, p.data = list(names), list(sizes), [float(v) for v in data]
    return p


class Rig:
    """A radio node (on sim time by default), a fake world (clock, ground truth, camera poses) and every
    robot's tx / rx."""

    def __init__(self, robots, params, executor="single", sim_time=True):
        self.radio = RadioNode(parameter_overrides=[Parameter("use_sim_time", value=sim_time),
                                                    *(Parameter(k, value=v) for k, v in params.items())])
        self.io = rclpy.create_node("io")
        self.t = 10.0
        self.pub_clock = self.io.create_publisher(Clock, "/clock", qos.COMMAND)
        self.pub_gt = self.io.create_publisher(SwarmState, "/sim/ground_truth", qos.SENSOR)
        self.pub_cfg = self.io.create_publisher(RadioConfig, "/radio/config", qos.COMMAND)
        self.stats: list[RadioStats] = []
        self.io.create_subscription(RadioStats, "/radio/stats", self.stats.append, qos.COMMAND)
        self.ticks: list[Header] = []  # the lock step's reports: one per packet taken
        self.io.create_subscription(Header, "/radio/tick", self.ticks.append, qos.LOCKSTEP)
        self.rx: dict[int, list[RadioPacket]] = {}
        self.rx_wall: dict[int, list[float]] = {}
        self.tx = {}
        self.pub_pose = {}
        for k in robots:
            self.pub_pose[k] = self.io.create_publisher(PoseWithCovarianceStamped, f"/epuck_{k}/camera_pose",
                                                        qos.SENSOR)
            self.rx[k], self.rx_wall[k] = [], []
            self.io.create_subscription(RadioPacket, f"/epuck_{k}/radio/rx",
                                        lambda m, k=k: (self.rx[k].append(m), self.rx_wall[k].append(time.monotonic())),
                                        qos.RADIO)
            self.tx[k] = self.io.create_publisher(RadioPacket, f"/epuck_{k}/radio/tx", qos.RADIO)
        self.ex = EventsExecutor() if executor == "events" else SingleThreadedExecutor()
        self.ex.add_node(self.radio)
        self.ex.add_node(self.io)

    def clock(self, t=None):
        if t is not None:
            self.t = t
        sec = math.floor(self.t)
        self.pub_clock.publish(Clock(clock=Time(sec=sec, nanosec=round((self.t - sec) * 1e9))))

    def world(self, robots):
        """Publish the ground truth {id: (x, y, active)} until the radio has it and all links are up."""
        gt = SwarmState()
        gt.ids = list(robots)
        gt.x = [float(v[0]) for v in robots.values()]
        gt.y = [float(v[1]) for v in robots.values()]
        gt.theta = [0.0] * len(robots)
        gt.active = [bool(v[2]) for v in robots.values()]

        def ready():
            r = self.radio
            return (all(k in r.index for k in robots)
                    and [bool(r.active[r.index[k]]) for k in robots] == gt.active
                    and all(r.pub_rx[k].get_subscription_count() > 0 for k in robots)
                    and all(self.tx[k].get_subscription_count() > 0 for k in robots))

        end = time.monotonic() + 15.0
        while not ready() and time.monotonic() < end:
            self.clock()
            self.pub_gt.publish(gt)
            self.spin(0.02)
        assert ready()

    def poses(self, robots, active):
        """Once the radio's clock is at ``t``, publish camera poses {id: (x, y)} (and /clock) until the
        radio's active robots are ``active`` and all links are up."""
        r = self.radio
        assert self.spin_until(lambda: r.get_clock().now().nanoseconds == round(self.t * 1e9))

        def ready():
            return ([k for k in r.ids if r.active[r.index[k]]] == sorted(active)
                    and all(r.pub_rx[k].get_subscription_count() > 0 for k in r.ids)
                    and all(self.tx[k].get_subscription_count() > 0 for k in r.ids))

        end = time.monotonic() + 15.0
        while not ready() and time.monotonic() < end:
            self.clock()
            for k, (x, y) in robots.items():
                self.pub_pose[k].publish(camera_pose(x, y))
            self.spin(0.02)
        assert ready()

    def spin(self, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.ex.spin_once(timeout_sec=0.002)

    def spin_until(self, cond, timeout=10.0, tick=0.0):
        """Spin; every 10 ms wall advance sim time by ``tick`` and publish /clock."""
        end = time.monotonic() + timeout
        last = 0.0
        while not cond() and time.monotonic() < end:
            if time.monotonic() - last > 0.01:
                last = time.monotonic()
                self.clock(self.t + tick)
            self.ex.spin_once(timeout_sec=0.002)
        return cond()

    def spin_without_clock_until(self, cond, timeout=10.0):
        end = time.monotonic() + timeout
        while not cond() and time.monotonic() < end:
            self.ex.spin_once(timeout_sec=0.002)
        return cond()

    def close(self):
        self.ex.shutdown()
        self.radio.destroy_node()
        self.io.destroy_node()


# -- the packet check (no spinning) -----------------------------------------------------------------
@pytest.mark.parametrize(
    ("pkt", "reason"),
    [
        (packet(), None),
        (packet(names=(), sizes=(), data=()), None),
        (packet(data=(1e308, 1e308)), None),  # finite; their sum overflows: settled by the exact check
        (packet(names=("v", "w"), sizes=(2,)), "layout_names"),
        (packet(sizes=(3,)), "layout_sizes add up to 3"),
        (packet(x=math.nan), "x/y"),
        (packet(y=-math.inf), "x/y"),
        (packet(data=(1.0, math.inf)), "data"),
        (packet(data=(math.nan, 0.0)), "data"),
        (packet(data=(1e308, 1e308, -math.inf), sizes=(3,)), "data"),
        (packet(data=[0.5] * 300, sizes=(300,)), None),  # long data: the numpy check
        (packet(data=[0.5] * 299 + [math.nan], sizes=(300,)), "data"),
    ],
)
def test_check_packet(pkt, reason):
    got = check_packet(deserialize_message(serialize_message(pkt), RadioPacket))  # as rclpy hands it over
    assert (got is None) if reason is None else (reason in got)


# -- the node ---------------------------------------------------------------------------------------
def test_sender_range_inactive_invalid_and_stats(ros_ctx, executor):
    rig = Rig([0, 1, 2, 3], {"range": 1.0}, executor)
    try:
        # 0 and 1 in range; 2 far from everyone; 3 next to 0 but switched off
        rig.world({0: (0.0, 0.0, True), 1: (0.5, 0.0, True), 2: (5.0, 0.0, True), 3: (0.2, 0.0, False)})
        n = 20
        for i in range(n):
            rig.tx[0].publish(packet(sender=99, seq=i, data=(i, -1.5), stamp=(3, i)))  # claims to be robot 99
            rig.tx[2].publish(packet(sender=0, seq=i, stamp=(3, i)))  # out of range of all
            rig.tx[3].publish(packet(sender=3, seq=i, stamp=(3, i)))  # switched off: not sent at all
            rig.spin(0.005)
        bad = [
            packet(names=("v", "w"), sizes=(2,)),  # names vs sizes
            packet(sizes=(3,)),  # sizes vs data
            packet(x=math.nan),
            packet(data=(1.0, math.inf)),
        ]
        for p in bad:
            rig.tx[1].publish(p)
        assert rig.spin_until(lambda: len(rig.rx[1]) == n and rig.radio.dropped_invalid == 4)
        assert rig.spin_until(lambda: bool(rig.stats) and rig.stats[-1].dropped_invalid == 4, tick=0.25)
        rig.spin(0.2)
        assert [p.sender for p in rig.rx[1]] == [0] * n and [p.seq for p in rig.rx[1]] == list(range(n))
        # the rest of the packet arrives as sent
        assert [list(p.data) for p in rig.rx[1]] == [[float(i), -1.5] for i in range(n)]
        assert all(list(p.layout_names) == ["v"] and list(p.layout_sizes) == [2] and (p.x, p.y) == (0.1, 0.2)
                   for p in rig.rx[1])
        assert rig.rx[0] == [] and rig.rx[2] == [] and rig.rx[3] == []  # nothing from 1, 2 or 3
        s = rig.stats[-1]
        assert s.sent == 2 * n  # valid packets of active senders
        assert s.delivered == n and s.dropped_loss == 0
        assert s.dropped_range == n * 1 + n * 2  # 0 -> {2}, 2 -> {0, 1}; 3 is off, no copy
        assert s.dropped_invalid == 4
        # every packet taken is reported for the lock step, relayed or not, with its sender's id and stamp
        assert rig.spin_until(lambda: len(rig.ticks) == 3 * n + 4)
        got = sorted((m.frame_id, m.stamp.sec, m.stamp.nanosec) for m in rig.ticks)
        assert got == sorted([(k, 3, i) for k in "023" for i in range(n)] + [("1", 0, 0)] * 4)
    finally:
        rig.close()


def test_loss_rate_over_hundreds_of_copies(ros_ctx, executor):
    p_loss, n = 0.3, 300
    rig = Rig([0, 1, 2], {"loss": p_loss, "seed": 7}, executor)
    try:
        rig.world({0: (0.0, 0.0, True), 1: (10.0, 0.0, True), 2: (-10.0, 5.0, True)})  # range inf
        for i in range(n):
            rig.tx[0].publish(packet(seq=i))
            if i % 10 == 9:
                assert rig.spin_until(lambda i=i: rig.radio.channel.counters.sent == i + 1)
        assert rig.spin_until(lambda: bool(rig.stats) and rig.stats[-1].sent == n, tick=0.25)
        assert rig.spin_until(lambda: len(rig.rx[1]) + len(rig.rx[2]) == rig.stats[-1].delivered)
        s = rig.stats[-1]
        copies = 2 * n
        assert s.delivered + s.dropped_loss + s.dropped_range == copies and s.dropped_range == 0
        sigma = math.sqrt(p_loss * (1 - p_loss) / copies)
        assert abs(s.dropped_loss / copies - p_loss) < 4 * sigma
        assert rig.rx[0] == []  # no echo to the sender
        # every received packet once at most, in order
        for k in (1, 2):
            seqs = [p.seq for p in rig.rx[k]]
            assert seqs == sorted(set(seqs))
    finally:
        rig.close()


def test_jittered_traffic_balances_the_counters_once_nothing_is_in_flight(ros_ctx, executor):
    # 4 robots, one out of range of the others, one switched off; jitter reorders copies
    rig = Rig([0, 1, 2, 3], {"range": 0.9, "loss": 0.2, "latency": 0.01, "jitter": 0.02, "seed": 3}, executor)
    try:
        rig.world({0: (0.0, 0.0, True), 1: (0.6, 0.0, True), 2: (0.0, 0.7, True), 3: (0.3, 0.3, False)})
        n = 40
        for i in range(n):
            for k in (0, 1, 2, 3):
                rig.tx[k].publish(packet(seq=i))
            rig.spin_until(lambda i=i: rig.radio.channel.counters.sent == 3 * (i + 1), timeout=5.0, tick=0.01)
        assert rig.spin_until(lambda: rig.radio.channel.pending == 0, tick=0.01)
        c = rig.radio.channel.counters
        assert c.sent == 3 * n and c.copies == 3 * n * 2  # 3 active senders, 2 other active robots each
        s = rig.radio.stats()
        assert s.delivered + s.dropped_loss + s.dropped_range == c.copies
        assert s.dropped_range == 2 * n  # 1 and 2 are 0.92 m apart: 1 -> 2 and 2 -> 1
        assert rig.spin_until(lambda: sum(len(v) for v in rig.rx.values()) == s.delivered)
        assert rig.rx[3] == []
        assert {p.sender for p in rig.rx[0]} <= {1, 2} and {p.sender for p in rig.rx[1]} <= {0}
    finally:
        rig.close()


def test_latency_on_sim_time_and_runtime_config(ros_ctx, executor):
    rig = Rig([0, 1], {"latency": 0.5, "range": 2.0, "wall_lead": 0.0}, executor)  # strictly on sim time
    try:
        rig.world({0: (0.0, 0.0, True), 1: (1.5, 0.0, True)})
        rig.clock(20.0)
        rig.spin(0.1)
        rig.tx[0].publish(packet(seq=1))
        assert rig.spin_until(lambda: rig.radio.channel.pending == 1)
        rig.clock(20.4)
        rig.spin(0.3)
        assert rig.rx[1] == []  # not yet due
        rig.clock(20.6)
        assert rig.spin_until(lambda: len(rig.rx[1]) == 1)
        assert rig.rx[1][0].sender == 0
        # degrade: lose everything; range and latency kept (NaN / < 0 mean keep)
        rig.pub_cfg.publish(RadioConfig(range_m=-1.0, loss_prob=1.0, latency_s=math.nan, jitter_s=-1.0))
        assert rig.spin_until(lambda: rig.radio.channel.model.loss_prob == 1.0)
        m = rig.radio.channel.model
        assert m.range_m == 2.0 and m.latency_s == 0.5 and m.jitter_s == 0.0
        for i in range(5):
            rig.tx[0].publish(packet(seq=10 + i))
        assert rig.spin_until(lambda: rig.radio.channel.counters.dropped_loss == 5, tick=0.2)
        rig.spin_until(lambda: False, timeout=0.3, tick=0.2)
        assert len(rig.rx[1]) == 1
        # shrink the range below the distance (1.5 m) and restore the loss: out of range now
        rig.pub_cfg.publish(RadioConfig(range_m=1.0, loss_prob=0.0, latency_s=-1.0, jitter_s=-1.0))
        assert rig.spin_until(lambda: rig.radio.channel.model.range_m == 1.0)
        rig.tx[0].publish(packet(seq=20))
        assert rig.spin_until(lambda: rig.radio.channel.counters.dropped_range == 1, tick=0.2)
        # an invalid config (loss > 1) is refused as a whole
        rig.pub_cfg.publish(RadioConfig(range_m=0.0, loss_prob=2.0, latency_s=-1.0, jitter_s=-1.0))
        rig.spin(0.3)
        assert rig.radio.channel.model.range_m == 1.0 and rig.radio.channel.model.loss_prob == 0.0
        rig.pub_cfg.publish(RadioConfig(range_m=0.0, loss_prob=-1.0, latency_s=0.0, jitter_s=-1.0))
        assert rig.spin_until(lambda: math.isinf(rig.radio.channel.model.range_m))  # 0: all-to-all
        rig.tx[0].publish(packet(seq=30))
        assert rig.spin_until(lambda: len(rig.rx[1]) == 2)  # zero latency: delivered in the callback
        assert rig.rx[1][-1].seq == 30
    finally:
        rig.close()


def _fields(s):
    return (s.range_m, s.loss_prob, s.latency_s, s.jitter_s)


def _stamp_s(s):
    return s.header.stamp.sec + s.header.stamp.nanosec * 1e-9


def test_radio_state_is_latched_at_start_and_after_every_accepted_config(ros_ctx, executor):
    rig = Rig([0, 1], {"range": 0.0, "loss": 0.1, "latency": 0.02, "jitter": 0.01}, executor)
    r = rig.radio
    try:
        # a late joiner: it subscribes after the radio published its start state (in its constructor)
        states: list[RadioConfig] = []
        rig.io.create_subscription(RadioConfig, "/radio/state", states.append, qos.LATCHED)
        assert rig.spin_until(lambda: len(states) == 1)
        assert _fields(states[0]) == (math.inf, 0.1, 0.02, 0.01)  # range 0 (all-to-all) is stated as inf
        assert _stamp_s(states[0]) == 0.0  # published before the first /clock: sim time 0
        # at 12.5 s: a new range, the loss and the latency kept (NaN / < 0), the jitter set to 0
        rig.clock(12.5)
        assert rig.spin_without_clock_until(lambda: r.get_clock().now().nanoseconds == 12_500_000_000)
        rig.pub_cfg.publish(RadioConfig(range_m=1.5, loss_prob=math.nan, latency_s=-1.0, jitter_s=0.0))
        assert rig.spin_without_clock_until(lambda: len(states) == 2)
        assert _fields(states[1]) == (1.5, 0.1, 0.02, 0.0)  # the values in effect, no keep markers
        assert _stamp_s(states[1]) == 12.5
        m = r.channel.model
        assert (m.range_m, m.loss_prob, m.latency_s, m.jitter_s) == _fields(states[1])
        # a refused config (loss > 1) changes nothing and publishes nothing
        rig.pub_cfg.publish(RadioConfig(range_m=0.5, loss_prob=2.0, latency_s=-1.0, jitter_s=-1.0))
        rig.spin(0.3)
        assert len(states) == 2 and r.channel.model.range_m == 1.5
        # at 20 s: back to all-to-all, everything else kept; an accepted config is stated even so
        rig.clock(20.0)
        assert rig.spin_without_clock_until(lambda: r.get_clock().now().nanoseconds == 20_000_000_000)
        rig.pub_cfg.publish(RadioConfig(range_m=0.0, loss_prob=-1.0, latency_s=math.nan, jitter_s=-1.0))
        assert rig.spin_without_clock_until(lambda: len(states) == 3)
        assert _fields(states[2]) == (math.inf, 0.1, 0.02, 0.0) and _stamp_s(states[2]) == 20.0
        rig.pub_cfg.publish(RadioConfig(range_m=-1.0, loss_prob=-1.0, latency_s=-1.0, jitter_s=-1.0))
        assert rig.spin_without_clock_until(lambda: len(states) == 4)
        assert _fields(states[3]) == _fields(states[2])
        # a second late joiner gets only the latest state (depth 1)
        late: list[RadioConfig] = []
        rig.io.create_subscription(RadioConfig, "/radio/state", late.append, qos.LATCHED)
        assert rig.spin_without_clock_until(lambda: len(late) == 1)
        rig.spin(0.2)
        assert len(late) == 1 and _fields(late[0]) == _fields(states[3]) and _stamp_s(late[0]) == 20.0
    finally:
        rig.close()


def test_a_short_delay_is_served_by_the_wall_clock_while_sim_time_stands_still(ros_ctx, executor):
    latency = 0.08
    rig = Rig([0, 1], {"latency": latency, "wall_lead": 0.2}, executor)
    try:
        rig.world({0: (0.0, 0.0, True), 1: (0.5, 0.0, True)})
        rig.clock(30.0)
        assert rig.spin_without_clock_until(lambda: rig.radio.get_clock().now().nanoseconds == 30 * 10**9)
        sent = time.monotonic()
        rig.tx[0].publish(packet(seq=1))
        assert rig.spin_without_clock_until(lambda: len(rig.rx[1]) == 1)  # no further /clock needed
        assert rig.rx_wall[1][0] - sent >= latency - 1e-3  # never before its delay
        assert rig.radio.get_clock().now().nanoseconds == 30 * 10**9
    finally:
        rig.close()


def test_by_default_the_lead_is_one_clock_period(ros_ctx, executor):
    rig = Rig([0, 1], {"latency": 0.04}, executor)
    try:
        rig.world({0: (0.0, 0.0, True), 1: (0.5, 0.0, True)})
        assert rig.radio.delivery_clock.lead == 0.0  # no step seen yet: /clock stood at 10 s
        rig.clock(60.0)  # a jump, not a period
        assert rig.spin_without_clock_until(lambda: rig.radio.get_clock().now().nanoseconds == 60 * 10**9)
        assert rig.radio.delivery_clock.lead == 0.0
        rig.clock(60.1)
        assert rig.spin_without_clock_until(lambda: rig.radio.get_clock().now().nanoseconds == 60_100_000_000)
        assert rig.radio.delivery_clock.lead == pytest.approx(0.1)
        rig.tx[0].publish(packet(seq=1))
        assert rig.spin_without_clock_until(lambda: len(rig.rx[1]) == 1)  # within the step: no /clock needed
    finally:
        rig.close()


def test_a_delay_beyond_the_lead_waits_for_sim_time_then_the_wall_clock(ros_ctx, executor):
    rig = Rig([0, 1], {"latency": 0.5, "wall_lead": 0.2}, executor)
    try:
        rig.world({0: (0.0, 0.0, True), 1: (0.5, 0.0, True)})
        rig.clock(40.0)
        rig.spin(0.3)  # the delivery clock runs up to 40.2 on the wall clock
        rig.tx[0].publish(packet(seq=1))
        assert rig.spin_without_clock_until(lambda: rig.radio.channel.pending == 1)
        due = rig.radio.channel.next_due()
        assert 40.5 <= due <= 40.7 + 1e-9
        rig.spin(0.5)
        assert rig.rx[1] == []  # sim time stands at 40.0: the delivery clock cannot pass 40.2
        rig.clock(due - 0.1)  # now within the lead: the wall clock does the rest, no further /clock
        at = time.monotonic()
        assert rig.spin_without_clock_until(lambda: len(rig.rx[1]) == 1)
        assert rig.rx_wall[1][0] - at >= 0.1 - 2e-3
    finally:
        rig.close()


def test_wall_lead_zero_delivers_only_when_sim_time_gets_there(ros_ctx, executor):
    rig = Rig([0, 1], {"latency": 0.01, "wall_lead": 0.0}, executor)
    try:
        rig.world({0: (0.0, 0.0, True), 1: (0.5, 0.0, True)})
        rig.clock(50.0)
        rig.spin(0.1)
        rig.tx[0].publish(packet(seq=1))
        assert rig.spin_without_clock_until(lambda: rig.radio.channel.pending == 1)
        rig.spin(0.3)
        assert rig.rx[1] == []  # 0.3 s of wall time, but sim time stands still
        rig.clock(50.005)
        rig.spin(0.1)
        assert rig.rx[1] == []
        rig.clock(50.05)
        assert rig.spin_without_clock_until(lambda: len(rig.rx[1]) == 1)
    finally:
        rig.close()


def test_real_time_delay_and_a_receiver_switched_off_in_flight(ros_ctx, executor):
    latency = 0.15
    rig = Rig([0, 1, 2], {"latency": latency}, executor, sim_time=False)
    try:
        rig.world({0: (0.0, 0.0, True), 1: (0.5, 0.0, True), 2: (1.0, 0.0, True)})
        sent = time.monotonic()
        rig.tx[0].publish(packet(seq=1))
        assert rig.spin_without_clock_until(lambda: len(rig.rx[1]) == 1 and len(rig.rx[2]) == 1)
        assert min(rig.rx_wall[1][0], rig.rx_wall[2][0]) - sent >= latency - 1e-3
        # robot 2 switched off while a packet is in flight: that copy is dropped (counted as range)
        rig.radio.channel.update(latency_s=2.0)
        rig.tx[0].publish(packet(seq=2))
        assert rig.spin_without_clock_until(lambda: rig.radio.channel.pending == 2)
        rig.world({0: (0.0, 0.0, True), 1: (0.5, 0.0, True), 2: (1.0, 0.0, False)})
        assert rig.spin_without_clock_until(lambda: rig.radio.channel.pending == 0)
        assert rig.spin_without_clock_until(lambda: len(rig.rx[1]) == 2)
        rig.spin(0.1)
        assert len(rig.rx[2]) == 1
        s = rig.radio.stats()
        assert (s.sent, s.delivered, s.dropped_loss, s.dropped_range) == (2, 3, 0, 1)
    finally:
        rig.close()


def test_bad_jitter_model_is_refused(ros_ctx):
    with pytest.raises(ValueError, match="jitter_model"):
        RadioNode(parameter_overrides=[Parameter("jitter_model", value="gaussian")])


def test_camera_poses_gate_the_radio_and_expire(ros_ctx, executor):
    timeout = 2.0
    rig = Rig([0, 1, 2], {"pose_source": "camera", "robot_ids": [0, 1, 2], "range": 1.0,
                          "pose_timeout": timeout}, executor)
    r = rig.radio
    try:
        assert r.ids == [0, 1, 2] and not r.active.any()  # known from the start, inactive until a pose
        # 0 and 1 in range, 2 far away; sim time stands at 10 s
        rig.poses({0: (0.0, 0.0), 1: (0.5, 0.0), 2: (5.0, 0.0)}, active=[0, 1, 2])
        assert r.positions.tolist() == [[0.0, 0.0], [0.5, 0.0], [5.0, 0.0]]
        assert rig.pub_gt.get_subscription_count() == 0  # no ground truth with camera poses
        # a non-finite pose is ignored (no crash, position and freshness kept)
        rig.pub_pose[2].publish(camera_pose(math.nan, 1.0))
        rig.pub_pose[2].publish(camera_pose(0.0, math.inf))
        assert rig.spin_until(lambda: r.ignored_poses == 2)
        assert r.positions[2].tolist() == [5.0, 0.0]
        n = 10
        for i in range(n):
            rig.tx[0].publish(packet(seq=i))
        assert rig.spin_until(lambda: len(rig.rx[1]) == n)
        assert [p.sender for p in rig.rx[1]] == [0] * n and rig.rx[2] == []
        c = r.channel.counters
        assert (c.sent, c.copies, c.dropped_range) == (n, 2 * n, n)  # 0 -> 2 out of range
        # 1's pose stops (its last one came at 10 s); within the timeout it still hears 0
        rig.clock(10.0 + 0.75 * timeout)
        rig.poses({0: (0.0, 0.0), 2: (5.0, 0.0)}, active=[0, 1, 2])
        rig.tx[0].publish(packet(seq=50))
        assert rig.spin_until(lambda: len(rig.rx[1]) == n + 1)
        # sim time moves past 1's timeout while 0's and 2's poses keep coming
        rig.clock(10.0 + 1.25 * timeout)
        rig.poses({0: (0.0, 0.0), 2: (5.0, 0.0)}, active=[0, 2])
        for i in range(n):
            rig.tx[0].publish(packet(seq=n + i))
            rig.tx[1].publish(packet(seq=n + i))  # timed out: not sent at all
        assert rig.spin_until(lambda: r.channel.counters.sent == 2 * n + 1 and r.ignored_inactive == n)
        c = r.channel.counters
        # 0's packets now have one copy each, to 2, out of range; 1 gets none
        assert (c.copies, c.dropped_range, r.delivered) == (2 * (n + 1) + n, 2 * n + 1, n + 1)
        assert r.stats().dropped_range == 2 * n + 1
        rig.spin(0.2)
        assert len(rig.rx[1]) == n + 1 and rig.rx[0] == [] and rig.rx[2] == []
        # 1 seen again: it hears 0 again
        rig.poses({0: (0.0, 0.0), 1: (0.5, 0.0), 2: (5.0, 0.0)}, active=[0, 1, 2])
        rig.tx[0].publish(packet(seq=100))
        assert rig.spin_until(lambda: len(rig.rx[1]) == n + 2)
        assert rig.rx[1][-1].seq == 100
    finally:
        rig.close()


@pytest.mark.parametrize(
    ("params", "match"),
    [
        ({"pose_source": "camera"}, "robot_ids: required with pose_source camera"),
        ({"pose_source": "mocap", "robot_ids": [0]}, "pose_source: expected one of ground_truth, camera, got 'mocap'"),
        ({"pose_source": "camera", "robot_ids": [0, 0]}, "robot_ids: expected distinct ids"),
        ({"pose_source": "camera", "robot_ids": [0], "pose_timeout": 0.0}, "pose_timeout: expected a value > 0"),
    ],
)
def test_bad_pose_parameters_are_refused(ros_ctx, params, match):
    with pytest.raises(ValueError, match=match):
        RadioNode(parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])


# -- delivery in sim time (lockstep) -----------------------------------------------------------------
def flush(rig, t_ns):
    pub = getattr(rig, "pub_flush", None) or rig.io.create_publisher(Header, "/sim/lockstep/radio_flush",
                                                                      qos.LOCKSTEP)
    rig.pub_flush = pub
    assert rig.spin_without_clock_until(lambda: pub.get_subscription_count() > 0)
    n = len(rig.ticks)
    pub.publish(Header(stamp=Time(sec=t_ns // 10**9, nanosec=t_ns % 10**9)))
    assert rig.spin_without_clock_until(lambda: any(h.frame_id.startswith("flush") for h in rig.ticks[n:]))
    return [h for h in rig.ticks[n:]]


def test_lockstep_delivers_in_sim_time_when_asked(ros_ctx):
    """No wall clock: a copy waits for the simulator's flush of its delivery instant; the radio says
    when the next one is due; a flush publishes in (send time, sender) order."""
    rig = Rig([0, 1, 2], {"latency": 0.3, "lockstep": True})
    try:
        rig.world({0: (0.0, 0.0, True), 1: (0.5, 0.0, True), 2: (1.0, 0.0, True)})
        n = len(rig.ticks)
        rig.tx[1].publish(packet(seq=4, stamp=(20, 100_000_000)))
        assert rig.spin_without_clock_until(lambda: len(rig.ticks) >= n + 2)
        due, ack = rig.ticks[n], rig.ticks[n + 1]
        assert (due.frame_id, due.stamp.sec, due.stamp.nanosec) == ("due", 20, 400_000_000)
        assert ack.frame_id == "1"  # the packet's own tick follows its due report
        rig.tx[0].publish(packet(seq=7, stamp=(20, 100_000_000)))
        assert rig.spin_without_clock_until(lambda: rig.radio.channel.pending == 4)
        rig.spin(0.3)  # however long the wall clock runs: nothing before the flush
        assert rig.rx[0] == rig.rx[1] == rig.rx[2] == []
        early = flush(rig, 20_399_999_999)
        assert [h.frame_id for h in early] == ["due", "flush:"] and rig.rx[2] == []
        ticks = flush(rig, 20_400_000_000)
        assert [h.frame_id for h in ticks] == ["idle", "flush:0,1,2"]  # the receivers that got copies
        assert rig.spin_without_clock_until(lambda: len(rig.rx[2]) == 3)
        # sender order, not arrival order; then the barrier that ends the flush, stamped with it
        assert [m.sender for m in rig.rx[2]] == [0, 1, RADIO_BARRIER]
        assert rig.rx[2][-1].header.stamp == Time(sec=20, nanosec=400_000_000)
        assert [m.sender for m in rig.rx[0]] == [1, RADIO_BARRIER]
        assert [m.sender for m in rig.rx[1]] == [0, RADIO_BARRIER]
    finally:
        rig.close()


def test_lockstep_draws_do_not_depend_on_arrival_order(ros_ctx):
    """Per-packet draws: the same packets sent in the opposite order lose the same copies."""
    def losses(order):
        rig = Rig([0, 1, 2, 3], {"loss": 0.5, "lockstep": True, "seed": 5})
        try:
            rig.world({k: (0.1 * k, 0.0, True) for k in range(4)})
            for k in order:
                for s in range(20):
                    rig.tx[k].publish(packet(seq=s, stamp=(1 + s, 0)))
            assert rig.spin_without_clock_until(lambda: rig.radio.channel.counters.sent == 80)
            flush(rig, 100 * 10**9)
            copies = rig.radio.channel.counters.sent * 3 - rig.radio.channel.counters.dropped_loss
            assert rig.spin_without_clock_until(lambda: sum(map(len, rig.rx.values())) == copies + 4)  # + barriers
            return {k: sorted((m.sender, m.seq) for m in v if m.sender != RADIO_BARRIER) for k, v in rig.rx.items()}
        finally:
            rig.close()

    a, b = losses([0, 1, 2, 3]), losses([3, 2, 1, 0])
    assert a == b and 0 < sum(map(len, a.values())) < 240
