"""Packet payload checks and the neighbour table."""

from __future__ import annotations

import math

import numpy as np
import pytest

from swarm_agent_pkg.core.packets import NeighborTable, PacketError, Received, pack_blocks, unpack_blocks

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
