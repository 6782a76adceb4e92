"""The radio node spun in-process with real rclpy: range, loss, latency, invalid packets, stats."""

from __future__ import annotations

import math
import time

import pytest

rclpy = pytest.importorskip("rclpy")

from builtin_interfaces.msg import Time  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402

from swarm_agent_pkg import qos  # noqa: E402
from swarm_msgs.msg import RadioConfig, RadioPacket, RadioStats, SwarmState  # noqa: E402
from swarm_sim_pkg.radio_node import RadioNode  # noqa: E402

DOMAIN_ID = 222  # outside the runner's 10..209 so a concurrent run cannot cross-talk


@pytest.fixture
def ctx(monkeypatch):
    monkeypatch.setenv("ROS_DOMAIN_ID", str(DOMAIN_ID))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    rclpy.init(domain_id=DOMAIN_ID)
    yield
    rclpy.try_shutdown()


def packet(sender=99, seq=0, names=("v",), sizes=(2,), data=(1.0, 2.0), x=0.1, y=0.2):
    p = RadioPacket()
    p.sender, p.seq, p.x, p.y, p.degree = sender, seq, x, y, 1
    p.layout_names, p.layout_sizes, p.data = list(names), list(sizes), [float(v) for v in data]
    return p


class Rig:
    """A radio node on sim time, a fake world (clock, ground truth) and every robot's tx / rx."""

    def __init__(self, robots, params):
        self.radio = RadioNode(parameter_overrides=[Parameter("use_sim_time", value=True),
                                                    *(Parameter(k, value=v) for k, v in params.items())])
        self.io = rclpy.create_node("io")
        self.t = 10.0
        self.pub_clock = self.io.create_publisher(Clock, "/clock", qos.COMMAND)
        self.pub_gt = self.io.create_publisher(SwarmState, "/sim/ground_truth", qos.SENSOR)
        self.pub_cfg = self.io.create_publisher(RadioConfig, "/radio/config", qos.COMMAND)
        self.stats: list[RadioStats] = []
        self.io.create_subscription(RadioStats, "/radio/stats", self.stats.append, qos.COMMAND)
        self.rx: dict[int, list[RadioPacket]] = {}
        self.tx = {}
        for k in robots:
            self.rx[k] = []
            self.io.create_subscription(RadioPacket, f"/epuck_{k}/radio/rx", self.rx[k].append, qos.RADIO)
            self.tx[k] = self.io.create_publisher(RadioPacket, f"/epuck_{k}/radio/tx", qos.RADIO)
        self.ex = SingleThreadedExecutor()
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

    def close(self):
        self.ex.shutdown()
        self.radio.destroy_node()
        self.io.destroy_node()


def test_sender_range_inactive_invalid_and_stats(ctx):
    rig = Rig([0, 1, 2, 3], {"range": 1.0})
    try:
        # 0 and 1 in range; 2 far from everyone; 3 next to 0 but switched off
        rig.world({0: (0.0, 0.0, True), 1: (0.5, 0.0, True), 2: (5.0, 0.0, True), 3: (0.2, 0.0, False)})
        n = 20
        for i in range(n):
            rig.tx[0].publish(packet(sender=99, seq=i))  # claims to be robot 99
            rig.tx[2].publish(packet(sender=0, seq=i))  # out of range of all
            rig.tx[3].publish(packet(sender=3, seq=i))  # switched off: not sent at all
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
        assert rig.rx[0] == [] and rig.rx[2] == [] and rig.rx[3] == []  # nothing from 1, 2 or 3
        s = rig.stats[-1]
        assert s.sent == 2 * n  # valid packets of active senders
        assert s.delivered == n and s.dropped_loss == 0
        assert s.dropped_range == n * 1 + n * 2  # 0 -> {2}, 2 -> {0, 1}; 3 is off, no copy
        assert s.dropped_invalid == 4
    finally:
        rig.close()


def test_loss_rate_over_hundreds_of_copies(ctx):
    p_loss, n = 0.3, 300
    rig = Rig([0, 1, 2], {"loss": p_loss, "seed": 7})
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


def test_latency_on_sim_time_and_runtime_config(ctx):
    rig = Rig([0, 1], {"latency": 0.5, "range": 2.0})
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


def test_bad_jitter_model_is_refused(ctx):
    with pytest.raises(ValueError, match="jitter_model"):
        RadioNode(parameter_overrides=[Parameter("jitter_model", value="gaussian")])
