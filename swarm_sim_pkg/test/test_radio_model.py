"""Radio channel: range gating, loss statistics, delay statistics, queue order, counters."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from swarm_agent_pkg.core._validate import CoreValueError
from swarm_sim_pkg.core.radio import Delivery, RadioChannel, RadioModel


def fresh():
    return RadioChannel(RadioModel(), np.random.default_rng(0))


def drain(channel):
    return channel.pop_due(math.inf)


def check_counters(channel):
    c = channel.counters
    assert c.copies == c.delivered + c.in_flight + c.dropped_loss + c.dropped_range
    return c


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
        for d in ch.send(t, sender, k, pos):
            assert d.sender == sender and d.receiver != sender and d.payload_id == k
            assert math.dist(pos[d.receiver], pos[sender]) <= rng_m
        check_counters(ch)
    delivered = drain(ch)
    c = check_counters(ch)
    assert c.dropped_range == want_range_drops
    assert c.in_flight == 0 and c.delivered == len(delivered)
    assert c.sent == 300 and c.copies == 300 * (n - 1)
    for d in delivered:
        t, sender, pos = sends[d.payload_id]
        assert math.dist(pos[d.receiver], pos[sender]) <= rng_m


def test_infinite_range_is_all_to_all():
    ch = RadioChannel(RadioModel(math.inf, 0.0, 0.05, 0.0), np.random.default_rng(0))
    pos = np.array([[0.0, 0.0], [100.0, 0.0], [0.0, 1e6], [-5.0, 3.0]])
    out = ch.send(1.0, 2, 7, pos)
    assert [d.receiver for d in out] == [0, 1, 3]
    assert all(d.deliver_time == pytest.approx(1.05) for d in out)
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
        delays += [d.deliver_time - t for d in ch.send(t, k % 6, k, pos)]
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
    assert [d.deliver_time for d in out] == [2.25, 2.25]


def test_pop_due_hands_out_in_delivery_time_order_exactly_once():
    ch = RadioChannel(RadioModel(math.inf, 0.1, 0.02, 0.3), np.random.default_rng(3))
    pos = np.zeros((8, 2))
    scheduled: list[Delivery] = []
    got: list[Delivery] = []
    t = 0.0
    for k in range(400):
        t = 0.01 * k
        scheduled += ch.send(t, k % 8, k, pos)
        batch = ch.pop_due(t)
        assert all(d.deliver_time <= t for d in batch)
        got += batch
        nxt = ch.next_due()
        assert nxt is None or nxt > t
        check_counters(ch)
    got += drain(ch)
    times = [d.deliver_time for d in got]
    assert times == sorted(times)
    assert sorted(got, key=id) == sorted(scheduled, key=id)  # same objects, each once
    assert len(got) == len(scheduled) == ch.counters.delivered
    assert ch.pending == 0 and ch.next_due() is None


def test_equal_delivery_times_keep_send_order():
    ch = RadioChannel(RadioModel(math.inf, 0.0, 0.1, 0.0), np.random.default_rng(0))
    pos = np.zeros((3, 2))
    ch.send(1.0, 2, 10, pos)
    ch.send(1.0, 0, 11, pos)
    assert [(d.payload_id, d.receiver) for d in ch.pop_due(1.1)] == [(10, 0), (10, 1), (11, 1), (11, 2)]


def test_switched_off_robots_do_not_receive_and_are_not_copies():
    ch = RadioChannel(RadioModel(), np.random.default_rng(0))
    out = ch.send(0.0, 1, 0, np.zeros((4, 2)), active=[True, True, False, True])
    assert [d.receiver for d in out] == [0, 3]
    assert ch.counters.copies == 2


def test_degradation_applies_to_later_sends_only():
    ch = RadioChannel(RadioModel(1.0, 0.0, 0.01, 0.0), np.random.default_rng(0))
    pos = np.array([[0.0, 0.0], [0.5, 0.0], [2.0, 0.0]])
    first = ch.send(0.0, 0, 1, pos)
    new = ch.update(loss_prob=1.0, latency_s=0.5)
    assert new == RadioModel(1.0, 1.0, 0.5, 0.0) == ch.model
    assert ch.send(0.1, 0, 2, pos) == []
    ch.update(loss_prob=0.0, range_m=math.inf)
    late = ch.send(0.2, 0, 3, pos)
    assert [d.deliver_time for d in late] == [pytest.approx(0.7), pytest.approx(0.7)]
    assert ch.pop_due(0.05) == first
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
        return drain(ch)

    assert traffic(5) == traffic(5)
    assert traffic(5) != traffic(6)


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
        (lambda: fresh().send(math.inf, 0, 0, np.zeros((3, 2))), "t"),
        (lambda: fresh().send(0.0, 0, 0, np.zeros(3)), "positions"),
        (lambda: fresh().update(loss_prob=-0.1), "loss_prob"),
    ],
)
def test_invalid_arguments_raise_core_value_error(call, match):
    with pytest.raises(CoreValueError, match=match):
        call()
