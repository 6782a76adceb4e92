"""Packet payload checks and the neighbour table."""

from __future__ import annotations

import math

import numpy as np
import pytest

from swarm_agent_pkg.core.packets import (
    NeighborTable,
    PacketError,
    Received,
    ledger_entry,
    pack_blocks,
    pack_ledger,
    unpack_blocks,
)

LAYOUT = [("v", 5), ("w", 5)]


def test_pack_unpack_round_trip():
    v, w = np.arange(5.0), -np.arange(5.0)
    names, sizes, data = pack_blocks([("v", v), ("w", w)])
    assert names == ["v", "w"] and sizes == [5, 5] and len(data) == 10
    out = unpack_blocks(names, sizes, data, LAYOUT)
    assert np.array_equal(out["v"], v) and np.array_equal(out["w"], w)


@pytest.mark.parametrize(
    ("names", "sizes", "data", "match"),
    [
        (["v", "w"], [5, 5], [0.0] * 9, "data: expected 10 values, got 9"),
        (["v", "w"], [5, 4], [0.0] * 9, r"layout: expected \[\('v', 5\), \('w', 5\)\]"),
        (["x"], [10], [0.0] * 10, "layout: expected"),
        (["v", "w"], [5], [0.0] * 10, "layout: 2 names but 1 sizes"),
        (["v", "w"], [5, 5], [0.0] * 9 + [math.nan], "data: expected finite values"),
        (["v", "w"], [5, 5], [math.inf] + [0.0] * 9, "data: expected finite values"),
    ],
)
def test_bad_packets_are_rejected_with_reason(names, sizes, data, match):
    with pytest.raises(PacketError, match=match):
        unpack_blocks(names, sizes, data, LAYOUT)


def test_ledger_blocks_round_trip_and_give_each_receiver_its_entry():
    entries = np.arange(20.0).reshape(2, 10)
    names, sizes, data = pack_blocks([("v", np.zeros(5)), ("w", np.ones(5)), *pack_ledger([7, 2], entries)])
    out = unpack_blocks(names, sizes, data, LAYOUT, ledger_size=10)
    assert np.array_equal(ledger_entry(out, 2, 10), entries[1])
    assert np.array_equal(ledger_entry(out, 7, 10), entries[0])
    assert ledger_entry(out, 3, 10) is None
    empty = pack_blocks([("v", np.zeros(5)), ("w", np.ones(5)), *pack_ledger([], np.zeros((0, 10)))])
    assert ledger_entry(unpack_blocks(*empty, LAYOUT, ledger_size=10), 2, 10) is None


@pytest.mark.parametrize(
    ("peers", "ledger", "match"),
    [
        ([1.0, 1.0], [0.0] * 20, "peers: expected distinct"),
        ([1.5], [0.0] * 10, "peers: expected distinct non-negative integer"),
        ([-1.0], [0.0] * 10, "peers: expected distinct non-negative integer"),
        ([1.0, 2.0], [0.0] * 10, "layout: expected"),
        ([1.0], [0.0] * 9 + [math.nan], "data: expected finite values"),
    ],
)
def test_bad_ledger_blocks_are_rejected(peers, ledger, match):
    names, sizes, data = pack_blocks([("v", np.zeros(5)), ("w", np.zeros(5)), ("peers", peers), ("ledger", ledger)])
    with pytest.raises(PacketError, match=match):
        unpack_blocks(names, sizes, data, LAYOUT, ledger_size=10)
    with pytest.raises(PacketError, match="layout"):  # a ledger-less packet where one is expected
        unpack_blocks(["v", "w"], [5, 5], [0.0] * 10, LAYOUT, ledger_size=10)


def rec(sender: int, t: float) -> Received:
    return Received(sender=sender, t=t, ref=np.zeros(2), degree=1, blocks={})


def test_neighbours_time_out_and_never_go_back_in_time():
    tab = NeighborTable(timeout=1.0)
    tab.update(rec(3, 0.0))
    tab.update(rec(1, 0.5))
    tab.update(rec(3, 0.9))
    tab.update(rec(3, 0.2))  # late, older packet: ignored
    assert [p.sender for p in tab.current()] == [1, 3]
    assert tab.current()[1].t == 0.9
    assert tab.expire(1.6) == [1]
    assert len(tab) == 1
    assert tab.expire(1.95) == [3]
    assert len(tab) == 0


def test_timeout_must_be_positive():
    with pytest.raises(ValueError, match="timeout: expected a finite value > 0"):
        NeighborTable(timeout=0.0)


def test_current_before_a_time_takes_the_latest_packet_sent_before_it():
    tab = NeighborTable(timeout=1.0)
    tab.update(Received(sender=2, t=0.1, ref=np.zeros(2), degree=1, blocks={}, stamp=0.1))
    tab.update(Received(sender=2, t=0.2, ref=np.zeros(2), degree=1, blocks={}, stamp=0.2))
    tab.update(Received(sender=4, t=0.2, ref=np.zeros(2), degree=1, blocks={}, stamp=0.2))
    tab.update(Received(sender=5, t=0.15, ref=np.zeros(2), degree=1, blocks={}))  # no stamp: counts as before
    assert [(p.sender, p.stamp) for p in tab.current()] == [(2, 0.2), (4, 0.2), (5, None)]
    assert [(p.sender, p.stamp) for p in tab.current(before=0.2)] == [(2, 0.1), (5, None)]
    assert [(p.sender, p.stamp) for p in tab.current(before=0.3)] == [(2, 0.2), (4, 0.2), (5, None)]
    tab.update(Received(sender=2, t=0.3, ref=np.zeros(2), degree=1, blocks={}, stamp=0.3))
    assert [p.stamp for p in tab.current(before=0.2)] == [None]  # only the last two are kept: 0.1 is gone
