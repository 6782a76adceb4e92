"""Radio packet payloads and the neighbour table, ROS-free.

A packet carries named blocks of floats (``layout_names`` / ``layout_sizes`` / ``data`` in
``swarm_msgs/RadioPacket``) so one packet type serves every task. Receivers check a packet
against the layout they expect before any of it reaches an estimator: wrong names or sizes,
NaN or inf make it invalid (dropped and counted by the caller).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from swarm_common.validate import CoreValueError, check_positive

__all__ = [
    "LEDGER_BLOCKS",
    "LedgerSpec",
    "NeighborTable",
    "PacketError",
    "Received",
    "ledger_entry",
    "pack_blocks",
    "pack_ledger",
    "unpack_blocks",
    "unpack_layout",
]

FloatArray = npt.NDArray[np.float64]
Layout = Sequence[tuple[str, int]]


class PacketError(CoreValueError):
    """A received packet that does not match the expected layout or holds non-finite values."""


def pack_blocks(blocks: Sequence[tuple[str, object]]) -> tuple[list[str], list[int], list[float]]:
    """Flatten named blocks into ``(names, sizes, data)`` for a RadioPacket."""
    names: list[str] = []
    sizes: list[int] = []
    data: list[float] = []
    for name, value in blocks:
        arr = np.asarray(value, dtype=np.float64).ravel()
        names.append(name)
        sizes.append(int(arr.size))
        data.extend(float(v) for v in arr)
    return names, sizes, data


LEDGER_BLOCKS = ("peers", "ledger")
"""Trailing blocks of a packet that carries edge-ledger entries: ``peers`` (``k`` ids) and
``ledger`` (``k`` entries of ``entry_size`` values, one per peer, in the same order)."""


def pack_ledger(peers: Sequence[int], entries: object) -> list[tuple[str, object]]:
    """The two ledger blocks for :func:`pack_blocks`: ``peers`` ids and their ``(k, s)`` entries."""
    return [("peers", [float(p) for p in peers]), ("ledger", np.asarray(entries, dtype=np.float64).ravel())]


@dataclass(frozen=True)
class LedgerSpec:
    """A ledger segment of a packet layout: ``peers`` (``k`` ids) then ``ledger`` (``k * entry`` values)."""

    peers: str
    ledger: str
    entry: int


Spec = Sequence["tuple[str, int] | LedgerSpec"]


def unpack_layout(
    names: Sequence[str], sizes: Sequence[int], data: Sequence[float], spec: Spec
) -> dict[str, FloatArray]:
    """Check a packet's blocks against ``spec`` and split them.

    ``spec`` lists the blocks in order: ``(name, size)`` for a fixed block, :class:`LedgerSpec`
    for a ledger segment whose ``k`` (0 allowed) is read from the packet. Every task's blocks
    follow each other in one packet (the agent's layout is the tasks' layouts in order).

    Raises:
        PacketError: naming what was expected and what came.
    """
    if len(names) != len(sizes):
        raise PacketError(f"layout: {len(names)} names but {len(sizes)} sizes")
    got = list(zip(list(names), [int(s) for s in sizes], strict=True))
    want: list[tuple[str, int]] = []
    ledgers: list[LedgerSpec] = []
    for item in spec:
        if isinstance(item, LedgerSpec):
            at = len(want)
            k = got[at][1] if at < len(got) and got[at][0] == item.peers else -1
            if k < 0 or k > 10000:
                shown = [*want, (item.peers, "k"), (item.ledger, f"k x {item.entry}")]
                raise PacketError(f"layout: expected {shown}..., got {got}")
            want += [(item.peers, k), (item.ledger, k * item.entry)]
            ledgers.append(item)
        else:
            want.append((item[0], int(item[1])))
    if got != want:
        raise PacketError(f"layout: expected {want}, got {got}")
    arr = np.asarray(data, dtype=np.float64)
    total = sum(s for _, s in want)
    if arr.shape != (total,):
        raise PacketError(f"data: expected {total} values, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise PacketError("data: expected finite values, got NaN or inf")
    out: dict[str, FloatArray] = {}
    k = 0
    for name, size in want:
        out[name] = arr[k : k + size].copy()
        k += size
    for led in ledgers:
        peers = out[led.peers]
        if np.any(peers < 0) or np.any(peers != np.round(peers)) or len(set(peers.tolist())) != peers.size:
            raise PacketError(f"{led.peers}: expected distinct non-negative integer ids, got {peers.tolist()}")
    return out


def unpack_blocks(
    names: Sequence[str], sizes: Sequence[int], data: Sequence[float], expected: Layout,
    *, ledger_size: int = 0,
) -> dict[str, FloatArray]:
    """:func:`unpack_layout` for one task: its ``expected`` blocks, then with ``ledger_size > 0`` the
    :data:`LEDGER_BLOCKS` (``peers``, ``ledger``)."""
    spec: list[tuple[str, int] | LedgerSpec] = list(expected)
    if ledger_size > 0:
        spec.append(LedgerSpec(*LEDGER_BLOCKS, ledger_size))
    return unpack_layout(names, sizes, data, spec)


def ledger_entry(blocks: dict[str, FloatArray], receiver: int, size: int, *,
                 names: tuple[str, str] = LEDGER_BLOCKS) -> FloatArray | None:
    """The sender's ledger entry for ``receiver`` from checked blocks (its ``names`` = peers and
    ledger blocks), or None if it has none."""
    hits = np.flatnonzero(blocks[names[0]] == float(receiver))
    if hits.size == 0:
        return None
    i = int(hits[0])
    return blocks[names[1]][i * size : (i + 1) * size].copy()


@dataclass(frozen=True)
class Received:
    """One neighbour's last valid packet.

    Attributes:
        sender: the sender id set by the radio.
        t: when it was heard (s): the receive time on the node clock; in the agent's synchronous
            rounds (``AgentConfig.rounds``, on a shared clock) the sender's stamp.
        stamp: the sender's time of the packet (its cycle; s), or None if unknown.
        ref: ``(2,)`` the sender's reference-point position (m).
        degree: the sender's neighbour count.
        blocks: the checked payload blocks.
        messages: per task name, its estimator blocks concatenated in layout order (the row
            the task's estimator step takes), made once at receipt rather than every cycle.
    """

    sender: int
    t: float
    ref: FloatArray
    degree: int
    blocks: dict[str, FloatArray]
    messages: dict[str, FloatArray] = field(default_factory=dict)
    stamp: float | None = None


class NeighborTable:
    """Holds each neighbour's last packets until ``timeout`` seconds pass without a new one.

    Per neighbour the last two are kept, for ``current(before=t)``: a cycle at ``t`` in
    synchronous rounds takes the newest packet *sent* before ``t``, and the one sent at ``t``
    itself may already have come."""

    def __init__(self, timeout: float) -> None:
        self.timeout = check_positive("timeout", timeout)
        self._last: dict[int, list[Received]] = {}  # per sender, oldest first, at most 2

    def update(self, packet: Received) -> None:
        """Store ``packet`` as the sender's latest (an older packet never replaces a newer one)."""
        held = self._last.setdefault(packet.sender, [])
        if held and packet.t < held[-1].t:
            return
        held.append(packet)
        del held[:-2]

    def expire(self, t: float) -> list[int]:
        """Drop neighbours silent for longer than the timeout at time ``t``; returns their ids."""
        return [p.sender for p in self.expire_packets(t)]

    def expire_packets(self, t: float) -> list[Received]:
        """:meth:`expire`, returning each dropped neighbour's last packet (ordered by sender id)."""
        gone = sorted(s for s, held in self._last.items() if t - held[-1].t > self.timeout)
        return [self._last.pop(s)[-1] for s in gone]

    def current(self, before: float | None = None) -> list[Received]:
        """Per neighbour (ordered by sender id) its latest packet; with ``before``, its latest
        with a sender's stamp before that time (a packet without a stamp counts as before), and
        no packet for a neighbour that has none."""
        out = []
        for s in sorted(self._last):
            held = self._last[s]
            if before is not None:
                held = [p for p in held if p.stamp is None or p.stamp < before - 1e-9]
            if held:
                out.append(held[-1])
        return out

    def __len__(self) -> int:
        return len(self._last)
