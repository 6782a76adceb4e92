"""Radio channel: range gating, loss and delay statistics, queue order, groups, counters, clock.

``reference_traffic`` is the channel written the plain way, one copy at a time with a heap of
copies (the implementation before issue 9); the vectorised channel must produce exactly its
traffic from the same generator.
"""

from __future__ import annotations

import copy
import heapq
import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from swarm_common.validate import CoreValueError
from swarm_sim_pkg.core.radio import Copies, DeliveryClock, RadioChannel, RadioModel


def fresh():
    return RadioChannel(RadioModel(), np.random.default_rng(0))


def flat(groups):
    """[(payload, receiver, deliver_time)] in the order handed out."""
    if isinstance(groups, Copies):
        groups = [groups]
    return [(c.payload, r, d) for c in groups for r, d in zip(c.receivers.tolist(), c.deliver_times.tolist(),
                                                              strict=True)]


def drain(channel):
    return channel.pop_due(math.inf)


def check_counters(channel):
    c = channel.counters
    assert c.copies == c.delivered + c.in_flight + c.dropped_loss + c.dropped_range
    assert c.in_flight == channel.pending
    return c


class ReferenceChannel:
    """One copy at a time: the model's definition, with the same draws in the same order."""

    def __init__(self, model, rng):
        self.model, self.rng, self.queue, self.seq = model, rng, [], 0

    def send(self, t, sender, payload, pos, active):
        m = self.model
        cand = [j for j in range(len(pos)) if j != sender and active[j]]
        in_range = [j for j in cand if math.isinf(m.range_m)
                    or float(np.linalg.norm(pos[j] - pos[sender])) <= m.range_m]
        k = len(in_range)
        lost = self.rng.random(k) < m.loss_prob
        if m.jitter == "uniform":
            jit = self.rng.uniform(0.0, m.jitter_s, k)
        else:
            jit = np.abs(self.rng.normal(0.0, m.jitter_s, k))
        for j, gone, dj in zip(in_range, lost, jit, strict=True):
            if not gone:
                heapq.heappush(self.queue, (t + float(m.latency_s + dj), self.seq, payload, j))
                self.seq += 1

    def pop_due(self, t):
        out = []
        while self.queue and self.queue[0][0] <= t:
            d, _, payload, j = heapq.heappop(self.queue)
            out.append((payload, j, d))
        return out


def random_traffic(seed, jitter, ordered):
    """The same random traffic through both channels: [(vectorised batch, reference batch)]."""
    rng = np.random.default_rng(seed)
    n = 9
    model = RadioModel(0.9, 0.3, 0.01, 0.08, jitter=jitter)
    ch = RadioChannel(model, np.random.default_rng(seed + 100))
    ref = ReferenceChannel(model, np.random.default_rng(seed + 100))
    t, batches = 0.0, []
    for k in range(400):
        t += float(rng.exponential(0.01))
        if k == 200:  # a degradation event half way
            ch.update(latency_s=0.0, jitter_s=0.02, range_m=math.inf)
            ref.model = ch.model
        pos = rng.uniform(0, 1.5, (n, 2))
        active = rng.random(n) < 0.85
        sender = int(rng.integers(n))
        ch.send(t, sender, k, pos, active=active)
        ref.send(t, sender, k, pos, active)
        if rng.random() < 0.5:
            tp = t + float(rng.uniform(-0.01, 0.03))
            batches.append((ch.pop_due(tp, ordered=ordered), ref.pop_due(tp)))
        check_counters(ch)
    batches.append((ch.pop_due(math.inf, ordered=ordered), ref.pop_due(math.inf)))
    return ch, batches


@pytest.mark.parametrize("jitter", ["uniform", "normal"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_same_traffic_in_the_same_order_as_the_per_copy_reference(seed, jitter):
    ch, batches = random_traffic(seed, jitter, ordered=True)
    total = 0
    for got, want in batches:
        assert flat(got) == want  # same copies, same times, same order
        total += len(want)
        for a, b in itertools.pairwise(got):
            assert a.payload != b.payload  # a group is a maximal run of one packet's copies
    c = check_counters(ch)
    assert total == c.delivered > 1000 and c.in_flight == 0
    assert c.dropped_loss > 0 and c.dropped_range > 0


@pytest.mark.parametrize("jitter", ["uniform", "normal"])
@pytest.mark.parametrize("seed", [0, 3])
def test_grouped_by_packet_each_call_hands_out_the_reference_copies(seed, jitter):
    _, batches = random_traffic(seed, jitter, ordered=False)
    interleaved = 0
    for got, want in batches:
        assert sorted(flat(got)) == sorted(want)  # the same copies at the same times
        payloads = [g.payload for g in got]
        assert len(set(payloads)) == len(payloads)  # one group per packet
        firsts = [(float(g.deliver_times[0]), g.payload) for g in got]
        assert firsts == sorted(firsts)  # by earliest copy (payload = send order here)
        for g in got:
            assert np.all(np.diff(g.deliver_times) >= 0)
        interleaved += flat(got) != want
    assert interleaved > 0  # the jitter did interleave packets within one call


def test_ordered_groups_hold_one_packet_sorted_by_delivery_time():
    ch = RadioChannel(RadioModel(math.inf, 0.0, 0.0, 0.05, jitter="normal"), np.random.default_rng(4))
    pos = np.zeros((12, 2))
    sent = {k: ch.send(0.001 * k, k % 12, f"p{k}", pos) for k in range(12)}
    groups = ch.pop_due(0.03, ordered=True) + ch.pop_due(0.06, ordered=True) + ch.pop_due(math.inf, ordered=True)
    assert len(groups) > 12  # interleaved: several groups per packet
    for g in groups:
        assert np.all(np.diff(g.deliver_times) >= 0)
        s = sent[int(g.payload[1:])]
        assert g.sender == s.sender and g.send_time == s.send_time
        assert set(g.receivers.tolist()) <= set(s.receivers.tolist())
    times = [d for _, _, d in flat(groups)]
    assert times == sorted(times)
    assert sorted(flat(groups)) == sorted(x for s in sent.values() for x in flat(s))


def test_without_jitter_a_send_stays_one_group():
    ch = RadioChannel(RadioModel(math.inf, 0.2, 0.1, 0.0), np.random.default_rng(0))
    pos = np.zeros((64, 2))
    for k in range(64):
        ch.send(0.0, k, k, pos)
    groups = ch.pop_due(0.1)
    assert [g.payload for g in groups] == list(range(64))
    assert sum(len(g) for g in groups) == ch.counters.delivered == ch.counters.copies - ch.counters.dropped_loss


def test_copies_are_read_only():
    ch = fresh()
    out = ch.send(0.0, 0, "x", np.zeros((3, 2)))
    with pytest.raises(ValueError, match="read-only"):
        out.receivers[0] = 2
    with pytest.raises(ValueError, match="read-only"):
        ch.pop_due(0.0)[0].deliver_times[0] = 1.0


def test_out_of_range_is_never_delivered_and_counted_as_range_drops():
    rng = np.random.default_rng(0)
    n, rng_m = 20, 0.5
    ch = RadioChannel(RadioModel(rng_m, 0.2, 0.01, 0.02), np.random.default_rng(1))
    want_range_drops = 0
    sends = []
    for k in range(300):
        pos = rng.uniform(0, 1.5, (n, 2))
        sender = int(rng.integers(n))
        t = 0.01 * k
        sends.append((t, sender, pos))
        want_range_drops += sum(
            1 for j in range(n) if j != sender and math.dist(pos[j], pos[sender]) > rng_m
        )
        out = ch.send(t, sender, k, pos)
        assert out.sender == sender and out.payload == k and out.send_time == t
        for _, rcv, _ in flat(out):
            assert rcv != sender
            assert math.dist(pos[rcv], pos[sender]) <= rng_m
        check_counters(ch)
    delivered = flat(drain(ch))
    c = check_counters(ch)
    assert c.dropped_range == want_range_drops
    assert c.in_flight == 0 and c.delivered == len(delivered)
    assert c.sent == 300 and c.copies == 300 * (n - 1)
    for pid, rcv, _ in delivered:
        t, sender, pos = sends[pid]
        assert math.dist(pos[rcv], pos[sender]) <= rng_m


def test_infinite_range_is_all_to_all():
    ch = RadioChannel(RadioModel(math.inf, 0.0, 0.05, 0.0), np.random.default_rng(0))
    pos = np.array([[0.0, 0.0], [100.0, 0.0], [0.0, 1e6], [-5.0, 3.0]])
    out = ch.send(1.0, 2, 7, pos)
    assert out.receivers.tolist() == [0, 1, 3]
    assert out.deliver_times.tolist() == pytest.approx([1.05] * 3)
    assert ch.counters.dropped_range == 0


@pytest.mark.parametrize("p", [0.05, 0.3, 0.8])
def test_loss_rate_is_within_binomial_confidence(p):
    n = 11
    ch = RadioChannel(RadioModel(math.inf, p, 0.0, 0.0), np.random.default_rng(42))
    pos = np.zeros((n, 2))
    for k in range(2000):
        ch.send(0.001 * k, k % n, k, pos)
    c = check_counters(ch)
    copies = 2000 * (n - 1)
    assert c.copies == copies
    # 4.5 sigma of Binomial(copies, p)
    assert abs(c.dropped_loss - p * copies) < 4.5 * math.sqrt(copies * p * (1 - p))
    assert stats.binomtest(c.dropped_loss, copies, p).pvalue > 1e-4


def test_losses_are_independent_between_copies():
    # the number of lost copies of one packet is Binomial(n - 1, p): chi-square on its histogram
    n, p, packets = 9, 0.3, 4000
    ch = RadioChannel(RadioModel(math.inf, p, 0.0, 0.0), np.random.default_rng(8))
    pos = np.zeros((n, 2))
    lost = np.array([n - 1 - len(ch.send(0.0, k % n, k, pos)) for k in range(packets)])
    observed = np.bincount(lost, minlength=n)
    expected = packets * stats.binom.pmf(np.arange(n), n - 1, p)
    big = expected >= 5
    obs = np.append(observed[big], observed[~big].sum())
    exp = np.append(expected[big], expected[~big].sum())
    assert stats.chisquare(obs, exp * obs.sum() / exp.sum()).pvalue > 1e-4


@pytest.mark.parametrize(
    ("jitter", "dist"),
    [("uniform", stats.uniform(loc=0.0, scale=0.04)), ("normal", stats.halfnorm(scale=0.04))],
)
def test_delay_statistics(jitter, dist):
    model = RadioModel(math.inf, 0.0, 0.1, 0.04, jitter=jitter)
    ch = RadioChannel(model, np.random.default_rng(7))
    pos = np.zeros((6, 2))
    delays = []
    for k in range(2000):
        t = 0.37 * k
        delays += (ch.send(t, k % 6, k, pos).deliver_times - t).tolist()
    jit = np.array(delays) - 0.1
    assert jit.size == 10000
    assert jit.min() >= -1e-12  # float rounding of (t + delay) - t
    if jitter == "uniform":
        assert jit.max() <= 0.04 + 1e-12
    assert np.mean(jit) == pytest.approx(dist.mean(), abs=5 * dist.std() / math.sqrt(jit.size))
    assert np.std(jit) == pytest.approx(dist.std(), rel=0.04)
    assert model.mean_delay == pytest.approx(0.1 + dist.mean(), rel=1e-12)
    assert stats.kstest(jit, dist.cdf).pvalue > 1e-4


def test_zero_jitter_gives_exact_latency():
    ch = RadioChannel(RadioModel(math.inf, 0.0, 0.25, 0.0), np.random.default_rng(0))
    out = ch.send(2.0, 0, 1, np.zeros((3, 2)))
    assert out.deliver_times.tolist() == [2.25, 2.25]


def test_pop_due_hands_out_in_delivery_time_order_exactly_once():
    ch = RadioChannel(RadioModel(math.inf, 0.1, 0.02, 0.3), np.random.default_rng(3))
    pos = np.zeros((8, 2))
    scheduled, got = [], []
    t = 0.0
    for k in range(400):
        t = 0.01 * k
        scheduled += flat(ch.send(t, k % 8, k, pos))
        batch = flat(ch.pop_due(t, ordered=True))
        assert all(d <= t for _, _, d in batch)
        got += batch
        nxt = ch.next_due()
        assert nxt is None or nxt > t
        check_counters(ch)
    got += flat(ch.pop_due(math.inf, ordered=True))
    times = [d for _, _, d in got]
    assert times == sorted(times)
    assert sorted(got) == sorted(scheduled) and len(set(got)) == len(got)  # each copy once
    assert len(got) == ch.counters.delivered
    assert ch.pending == 0 and ch.next_due() is None


def test_equal_delivery_times_keep_send_order():
    ch = RadioChannel(RadioModel(math.inf, 0.0, 0.1, 0.0), np.random.default_rng(0))
    pos = np.zeros((3, 2))
    ch.send(1.0, 2, 10, pos)
    ch.send(1.0, 0, 11, pos)
    groups = ch.pop_due(1.1)
    assert [(g.payload, g.receivers.tolist()) for g in groups] == [(10, [0, 1]), (11, [1, 2])]


def test_switched_off_robots_do_not_receive_and_are_not_copies():
    ch = RadioChannel(RadioModel(), np.random.default_rng(0))
    out = ch.send(0.0, 1, 0, np.zeros((4, 2)), active=[True, True, False, True])
    assert out.receivers.tolist() == [0, 3]
    assert ch.counters.copies == 2


def test_degradation_applies_to_later_sends_only():
    ch = RadioChannel(RadioModel(1.0, 0.0, 0.01, 0.0), np.random.default_rng(0))
    pos = np.array([[0.0, 0.0], [0.5, 0.0], [2.0, 0.0]])
    first = flat(ch.send(0.0, 0, 1, pos))
    new = ch.update(loss_prob=1.0, latency_s=0.5)
    assert new == RadioModel(1.0, 1.0, 0.5, 0.0) == ch.model
    assert len(ch.send(0.1, 0, 2, pos)) == 0
    ch.update(loss_prob=0.0, range_m=math.inf)
    late = ch.send(0.2, 0, 3, pos)
    assert late.deliver_times.tolist() == [pytest.approx(0.7), pytest.approx(0.7)]
    assert flat(ch.pop_due(0.05)) == first
    c = check_counters(ch)
    assert (c.sent, c.copies, c.dropped_range, c.dropped_loss, c.in_flight) == (3, 6, 2, 1, 2)
    ch.set_model(RadioModel())
    assert ch.model.latency_s == 0.0


def test_same_seed_same_traffic():
    def traffic(seed):
        ch = RadioChannel(RadioModel(0.8, 0.3, 0.01, 0.05, jitter="normal"), np.random.default_rng(seed))
        pos = np.random.default_rng(99).uniform(0, 1, (10, 2))
        for k in range(50):
            ch.send(0.1 * k, k % 10, k, pos)
        return flat(drain(ch))

    assert traffic(5) == traffic(5)
    assert traffic(5) != traffic(6)


@settings(max_examples=40, deadline=None)
@given(
    ops=st.lists(
        st.tuples(st.integers(0, 5), st.floats(0.0, 0.2), st.booleans(), st.lists(st.booleans(), min_size=6,
                                                                                   max_size=6)),
        min_size=1, max_size=40),
    loss=st.floats(0.0, 1.0), jitter=st.floats(0.0, 0.1), rng_m=st.floats(0.1, 2.0),
)
def test_counters_are_conserved_at_every_step(ops, loss, jitter, rng_m):
    ch = RadioChannel(RadioModel(rng_m, loss, 0.01, jitter), np.random.default_rng(0))
    pos = np.random.default_rng(1).uniform(0, 1.5, (6, 2))
    t, popped = 0.0, 0
    for sender, dt, pop, active in ops:
        t += dt
        out = ch.send(t, sender, None, pos, active=active)
        assert np.all(out.deliver_times >= t)
        if pop:
            popped += sum(len(g) for g in ch.pop_due(t))
        c = check_counters(ch)
        assert c.delivered == popped
    popped += sum(len(g) for g in drain(ch))
    c = check_counters(ch)
    assert c.in_flight == 0 and c.delivered == popped and c.sent == len(ops)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: RadioModel(0.0), "range_m"),
        (lambda: RadioModel(1.0, 1.5), "loss_prob"),
        (lambda: RadioModel(1.0, 0.1, -0.1), "latency_s"),
        (lambda: RadioModel(1.0, 0.1, 0.0, math.nan), "jitter_s"),
        (lambda: RadioModel(jitter="pareto"), "jitter"),
        (lambda: RadioChannel(RadioModel(), None), "rng"),
        (lambda: fresh().send(0.0, 3, 0, np.zeros((3, 2))), "sender"),
        (lambda: fresh().send(0.0, True, 0, np.zeros((3, 2))), "sender"),
        (lambda: fresh().send(math.inf, 0, 0, np.zeros((3, 2))), "t"),
        (lambda: fresh().send(0.0, 0, 0, np.zeros(3)), "positions"),
        (lambda: fresh().send(0.0, 0, 0, np.zeros((3, 2)), active=[True, False]), "active"),
        (lambda: fresh().pop_due(math.nan), "t"),
        (lambda: fresh().update(loss_prob=-0.1), "loss_prob"),
        (lambda: DeliveryClock(-1.0), "lead"),
        (lambda: DeliveryClock(math.nan), "lead"),
    ],
)
def test_invalid_arguments_raise_core_value_error(call, match):
    with pytest.raises(CoreValueError, match=match):
        call()


# -- the delivery clock ---------------------------------------------------------------------------
def test_delivery_clock_runs_on_with_the_wall_clock_between_steps_up_to_the_lead():
    c = DeliveryClock(0.05)
    assert c.wall_time_at(1.0) is None  # nothing seen yet
    assert c.now(10.0, 100.0) == 10.0
    assert c.now(10.0, 100.02) == pytest.approx(10.02)
    assert c.now(10.0, 100.3) == pytest.approx(10.05)  # the lead caps it
    assert c.wall_time_at(10.04) == pytest.approx(100.04)
    assert c.wall_time_at(10.06) is None  # needs the next step
    assert c.now(10.02, 100.31) == pytest.approx(10.05)  # a step below e: e stays
    assert c.now(10.02, 100.35) == pytest.approx(10.06)  # and runs on from that step
    assert c.now(10.1, 100.36) == pytest.approx(10.1)
    assert c.now(3.0, 100.4) == 3.0  # the node clock went back: restart


def test_delivery_clock_with_lead_zero_is_the_node_clock():
    c = DeliveryClock(0.0)
    for t, w in [(0.0, 5.0), (0.0, 6.0), (0.05, 6.1), (0.05, 9.0)]:
        assert c.now(t, w) == t
    assert c.wall_time_at(0.05) == pytest.approx(6.1) and c.wall_time_at(0.06) is None


def test_delivery_clock_on_a_continuous_clock_is_that_clock_and_plans_any_delay():
    c = DeliveryClock(math.inf)
    for w in np.linspace(50.0, 51.0, 7):
        assert c.now(w + 1e3, w) == w + 1e3
    assert c.wall_time_at(1e3 + 51.0 + 30.0) == pytest.approx(51.0 + 30.0)


@settings(max_examples=60, deadline=None)
@given(steps=st.lists(st.tuples(st.floats(0.0, 0.1), st.floats(0.0, 0.1), st.booleans()), min_size=1, max_size=60),
       lead=st.floats(0.0, 0.2))
def test_delivery_clock_is_between_node_time_and_node_time_plus_lead_and_never_goes_back(steps, lead):
    c = DeliveryClock(lead)
    t, w, last = 0.0, 0.0, -math.inf
    for dw, dt, advance in steps:
        w += dw
        if advance:
            t += dt
        e = c.now(t, w)
        assert t <= e <= t + lead + 1e-12 and e >= last
        target = e + dt
        at = c.wall_time_at(target)
        if at is not None:  # reached at that wall time if the node clock stays
            assert target - t <= lead + 1e-12
            probe = copy.copy(c)
            assert probe.now(t, max(at, w)) >= target - 1e-9
        last = e
