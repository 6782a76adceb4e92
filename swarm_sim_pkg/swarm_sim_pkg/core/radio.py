"""The radio channel: range-limited broadcast with independent loss and delay per copy.

A robot's broadcast at time ``t`` becomes one *copy* per other active robot. A copy to a
receiver farther than ``range_m`` from the sender (positions at send time) is dropped for
range; an in-range copy is lost with probability ``loss_prob``, independently of every other
copy; a surviving copy is delivered at ``t + latency_s + jitter``, the jitter drawn per copy,
either uniform on ``[0, jitter_s]`` or half-normal (a zero-mean normal of std ``jitter_s``
truncated to ``>= 0``: mean ``jitter_s sqrt(2 / pi)``). Copies may overtake each other when
the jitter is large. ``range_m = inf`` makes the channel all-to-all.

``RadioChannel`` handles the copies of a packet together, with numpy: one ``send`` gates the
range of every other robot, draws the loss and the jitter of all in-range copies at once and
queues the survivors as one block (their receivers and delivery times, sorted by delivery
time) in a priority queue of blocks; ``pop_due(t)`` hands out every copy due by ``t`` as
``Copies`` groups (one packet, its due receivers), one group per packet in order of its
earliest due copy, or (``ordered=True``) every copy in order of delivery time (ties in send
order, then receiver order). No Python work or object is spent per copy. The model can be
replaced at any time (radio degradation events); copies already in flight keep their
delivery times. Counters (``RadioCounters``) satisfy, at every moment,
``copies = delivered + in_flight + dropped_loss + dropped_range``.

Randomness comes only from the generator given to the channel: for each send, one uniform
(loss) and one jitter draw per in-range copy, in receiver order (drawn as two arrays).

``DeliveryClock`` is a time base for the channel when the caller's own clock moves in steps
(sim time, which advances with each ``/clock`` message): between steps it runs on with the wall
clock, at most ``lead`` ahead, so that copies can be delivered on time instead of at the next
step.
"""

from __future__ import annotations

import heapq
import itertools
import math
from dataclasses import KW_ONLY, dataclass, replace
from typing import Generic, Literal, TypeVar

import numpy as np
import numpy.typing as npt

from swarm_common.validate import CoreValueError, as_array, check_nonnegative

__all__ = ["Copies", "DeliveryClock", "JitterKind", "RadioChannel", "RadioCounters", "RadioModel"]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]
JitterKind = Literal["uniform", "normal"]
P = TypeVar("P")


@dataclass(frozen=True)
class RadioModel:
    """Parameters of the channel.

    Attributes:
        range_m: communication radius (m), > 0; ``math.inf`` for all-to-all.
        loss_prob: probability that an in-range copy is lost, in ``[0, 1]``.
        latency_s: fixed delay of every copy (s), >= 0.
        jitter_s: jitter scale (s), >= 0: the width of the uniform jitter or the std of the
            normal one.
        jitter: ``"uniform"`` (on ``[0, jitter_s]``) or ``"normal"`` (half-normal), keyword only.
    """

    range_m: float = math.inf
    loss_prob: float = 0.0
    latency_s: float = 0.0
    jitter_s: float = 0.0
    _: KW_ONLY
    jitter: JitterKind = "uniform"

    def __post_init__(self) -> None:
        r = float(self.range_m)
        if math.isnan(r) or r <= 0.0:
            raise CoreValueError(f"range_m: expected a value > 0 (inf for all-to-all), got {self.range_m!r}")
        p = float(self.loss_prob)
        if not 0.0 <= p <= 1.0:
            raise CoreValueError(f"loss_prob: expected a probability in [0, 1], got {self.loss_prob!r}")
        check_nonnegative("latency_s", self.latency_s)
        check_nonnegative("jitter_s", self.jitter_s)
        if self.jitter not in ("uniform", "normal"):
            raise CoreValueError(f"jitter: expected 'uniform' or 'normal', got {self.jitter!r}")

    @property
    def mean_delay(self) -> float:
        """Expected delay of a delivered copy (s)."""
        if self.jitter == "uniform":
            return self.latency_s + 0.5 * self.jitter_s
        return self.latency_s + self.jitter_s * math.sqrt(2.0 / math.pi)


@dataclass(frozen=True, eq=False)
class Copies(Generic[P]):
    """Copies of one packet to several receivers (read-only arrays).

    Attributes:
        payload: the caller's packet, the same object for every copy of a send.
        sender: index of the sending robot.
        send_time: time of the send (s).
        receivers: ``(k,)`` indices of the receiving robots.
        deliver_times: ``(k,)`` delivery time of each copy (s), ``>= send_time``.
    """

    payload: P
    sender: int
    send_time: float
    receivers: IntArray
    deliver_times: FloatArray

    def __len__(self) -> int:
        return int(self.receivers.size)


@dataclass(frozen=True)
class RadioCounters:
    """Channel statistics since the channel was made.

    Attributes:
        sent: number of ``send`` calls (packets).
        copies: copies considered, one per other active robot per packet.
        delivered: copies handed out by ``pop_due``.
        in_flight: copies scheduled and not yet handed out.
        dropped_loss: in-range copies lost.
        dropped_range: copies to receivers out of range.
    """

    sent: int = 0
    copies: int = 0
    delivered: int = 0
    in_flight: int = 0
    dropped_loss: int = 0
    dropped_range: int = 0


class _Block(Generic[P]):
    """The copies of one send still in flight, sorted by delivery time (ties in receiver order)."""

    __slots__ = ("due", "payload", "receivers", "send_time", "sender")

    def __init__(self, payload: P, sender: int, send_time: float, receivers: IntArray, due: FloatArray) -> None:
        self.payload, self.sender, self.send_time = payload, sender, send_time
        self.receivers, self.due = receivers, due


def _frozen(a: npt.NDArray[np.generic]) -> None:
    a.flags.writeable = False


def _positions(positions: npt.ArrayLike) -> FloatArray:
    """``positions`` as a finite ``(N, d)`` float64 array (fast path: such an array already)."""
    if (isinstance(positions, np.ndarray) and positions.dtype == np.float64 and positions.ndim == 2
            and math.isfinite(positions.sum())):
        return positions
    return as_array("positions", positions, ndim=2)  # converts, or raises naming the problem


class RadioChannel(Generic[P]):
    """A broadcast channel between ``N`` robots under a ``RadioModel``.

    Args:
        model: the initial channel parameters.
        rng: the generator for loss and jitter draws (seed it for reproducible runs).
    """

    def __init__(self, model: RadioModel, rng: np.random.Generator) -> None:
        if not isinstance(model, RadioModel):
            raise CoreValueError(f"model: expected a RadioModel, got {model!r}")
        if not isinstance(rng, np.random.Generator):
            raise CoreValueError(f"rng: expected a numpy.random.Generator, got {rng!r}")
        self._model = model
        self._rng = rng
        self._queue: list[tuple[float, int, _Block[P]]] = []  # (first due time, send number, block)
        self._seq = 0
        self._sent = self._copies = self._delivered = self._in_flight = 0
        self._dropped_loss = self._dropped_range = 0

    # -- model ------------------------------------------------------------------------------
    @property
    def model(self) -> RadioModel:
        """The current channel parameters."""
        return self._model

    def set_model(self, model: RadioModel) -> None:
        """Replace the parameters for later sends (copies in flight are not affected)."""
        if not isinstance(model, RadioModel):
            raise CoreValueError(f"model: expected a RadioModel, got {model!r}")
        self._model = model

    def update(
        self,
        *,
        range_m: float | None = None,
        loss_prob: float | None = None,
        latency_s: float | None = None,
        jitter_s: float | None = None,
        jitter: JitterKind | None = None,
    ) -> RadioModel:
        """Change some parameters (a degradation event); the others stay. Returns the new model."""
        m = self._model
        self.set_model(
            replace(
                m,
                range_m=m.range_m if range_m is None else range_m,
                loss_prob=m.loss_prob if loss_prob is None else loss_prob,
                latency_s=m.latency_s if latency_s is None else latency_s,
                jitter_s=m.jitter_s if jitter_s is None else jitter_s,
                jitter=m.jitter if jitter is None else jitter,
            )
        )
        return self._model

    # -- traffic ------------------------------------------------------------------------------
    @property
    def counters(self) -> RadioCounters:
        """A snapshot of the statistics."""
        return RadioCounters(
            sent=self._sent,
            copies=self._copies,
            delivered=self._delivered,
            in_flight=self._in_flight,
            dropped_loss=self._dropped_loss,
            dropped_range=self._dropped_range,
        )

    @property
    def pending(self) -> int:
        """Copies in flight."""
        return self._in_flight

    def next_due(self) -> float | None:
        """Delivery time of the earliest copy in flight (s), or None."""
        return self._queue[0][0] if self._queue else None

    def send(
        self,
        t: float,
        sender: int,
        payload: P,
        positions: npt.ArrayLike,
        *,
        active: npt.ArrayLike | None = None,
        rng: np.random.Generator | None = None,
    ) -> Copies[P]:
        """Broadcast one packet and schedule its surviving copies.

        Args:
            t: send time (s).
            sender: index of the sending robot, in ``[0, N)``.
            payload: the caller's packet (handed back with every copy).
            positions: ``(N, d)`` true positions at send time (m), one row per robot.
            active: ``(N,)`` bool, robots that can receive (switched-off ones cannot and are not
                counted as copies). Default: all.
            rng: this packet's own generator for its loss and jitter draws (default: the
                channel's, drawn in send order); one made from the packet (sender, stamp) makes
                the draws independent of the order packets arrive in.

        Returns:
            The scheduled copies, in receiver order (they are also queued for ``pop_due``).
        """
        t_send = float(t)
        if not math.isfinite(t_send):
            raise CoreValueError(f"t: expected a finite time, got {t!r}")
        pos = _positions(positions)
        n = pos.shape[0]
        if isinstance(sender, bool) or not isinstance(sender, int | np.integer) or not 0 <= sender < n:
            raise CoreValueError(f"sender: expected a robot index in [0, {n}), got {sender!r}")
        s = int(sender)
        if active is None:
            listening = np.ones(n, dtype=bool)
        else:
            a = np.asarray(active)
            if a.shape != (n,) or a.dtype.kind not in "bui":
                raise CoreValueError(f"active: expected ({n},) booleans, got {active!r}")
            listening = a.astype(bool)
        listening[s] = False
        candidates = listening.nonzero()[0]
        m = self._model
        if math.isinf(m.range_m):
            in_range = candidates
        else:
            d = pos[candidates] - pos[s]
            in_range = candidates[np.sqrt((d * d).sum(axis=1)) <= m.range_m]
        k = in_range.size
        gen = self._rng if rng is None else rng
        lost = gen.random(k) < m.loss_prob
        jit = (gen.uniform(0.0, m.jitter_s, k) if m.jitter == "uniform"
               else np.abs(gen.normal(0.0, m.jitter_s, k)))
        kept = ~lost
        receivers = in_range[kept]
        due = t_send + (m.latency_s + jit[kept])
        _frozen(receivers)
        _frozen(due)
        n_kept = receivers.size
        if n_kept:
            if n_kept > 1 and m.jitter_s > 0.0:
                order = due.argsort(kind="stable")
                block = _Block(payload, s, t_send, receivers[order], due[order])
            else:
                block = _Block(payload, s, t_send, receivers, due)
            heapq.heappush(self._queue, (float(block.due[0]), self._seq, block))
            self._seq += 1
            self._in_flight += n_kept
        self._sent += 1
        self._copies += int(candidates.size)
        self._dropped_range += int(candidates.size - k)
        self._dropped_loss += k - n_kept
        return Copies(payload, s, t_send, receivers, due)

    def pop_due(self, t: float, *, ordered: bool = False) -> list[Copies[P]]:
        """Hand out every copy due by ``t`` (s), grouped by packet.

        Args:
            t: the time (s).
            ordered: False (default): one group per packet with all its copies due by ``t``
                (in delivery-time order, ties in receiver order), the groups in order of their
                earliest copy (ties in send order). Copies of different packets handed out by
                one call may then come out of delivery-time order among themselves (all of
                them are due); across calls the order is always kept. True: every copy in
                delivery-time order (ties in send order, then receiver order), consecutive
                copies of one packet sharing a group, so that jitter that interleaves packets
                makes more and smaller groups.
        """
        now = float(t)
        if math.isnan(now):
            raise CoreValueError(f"t: expected a time, got {t!r}")
        queue = self._queue
        if not queue or queue[0][0] > now:
            return []
        parts: list[tuple[int, _Block[P], IntArray, FloatArray]] = []
        while queue and queue[0][0] <= now:
            _, seq, block = queue[0]
            due = block.due
            if due[-1] <= now:
                heapq.heappop(queue)
                parts.append((seq, block, block.receivers, due))
            else:
                k = int(np.searchsorted(due, now, side="right"))
                parts.append((seq, block, block.receivers[:k], due[:k]))
                block.receivers, block.due = block.receivers[k:], due[k:]
                heapq.heapreplace(queue, (float(block.due[0]), seq, block))
        total = sum(p[2].size for p in parts)
        self._delivered += total
        self._in_flight -= total
        if ordered and len(parts) > 1 and not all(
            (a[3][-1], a[0]) < (b[3][0], b[0]) for a, b in itertools.pairwise(parts)
        ):
            return self._merge(parts)
        return [Copies(b.payload, b.sender, b.send_time, r, d) for _, b, r, d in parts]

    @staticmethod
    def _merge(parts: list[tuple[int, _Block[P], IntArray, FloatArray]]) -> list[Copies[P]]:
        """Interleave the due copies of several blocks by (delivery time, send, receiver)."""
        sizes = [p[2].size for p in parts]
        owner = np.repeat(np.arange(len(parts)), sizes)
        seq = np.repeat(np.array([p[0] for p in parts]), sizes)
        rcv = np.concatenate([p[2] for p in parts])
        due = np.concatenate([p[3] for p in parts])
        order = np.lexsort((rcv, seq, due))
        owner, rcv, due = owner[order], rcv[order], due[order]
        _frozen(rcv)
        _frozen(due)
        cuts = [0, *(np.flatnonzero(owner[1:] != owner[:-1]) + 1).tolist(), owner.size]
        out: list[Copies[P]] = []
        for a, b in itertools.pairwise(cuts):
            block = parts[int(owner[a])][1]
            out.append(Copies(block.payload, block.sender, block.send_time, rcv[a:b], due[a:b]))
        return out


class DeliveryClock:
    """The channel's time when the caller's clock moves in steps (sim time from ``/clock``).

    Between two values of the node clock ``t`` (s), the delivery time runs on with the steady
    wall clock ``w`` (s), at most ``lead`` past ``t``::

        e = max(e_before, t + min(w - w_t, lead))

    where ``w_t`` is the wall time at which the current ``t`` was first seen. So
    ``t <= e <= t + lead``; ``e`` does not go back while ``t`` does not (a node clock that goes
    back, a restarted simulation, restarts ``e`` at ``t``); ``lead = 0`` gives ``e = t``; and on a
    node clock that runs with the wall clock (real time, seen anew at every call) ``e = t`` for
    any lead, where ``lead = inf`` lets ``wall_time_at`` plan any delay ahead.

    A copy due at ``e`` on this clock arrives on time in wall time when the simulation runs at
    least as fast as real time; when it runs slower (or waits, in lock step), the copy may
    arrive up to ``lead`` early in sim time instead of at the next step.

    Args:
        lead: how far the delivery time may run ahead of the node clock (s), >= 0 or inf.
    """

    def __init__(self, lead: float) -> None:
        self._lead = 0.0
        self.lead = lead
        self._t: float | None = None  # the latest node time seen
        self._w = 0.0  # the wall time it was first seen at
        self._e = -math.inf

    @property
    def lead(self) -> float:
        """How far (s) the delivery time may run ahead of the node clock."""
        return self._lead

    @lead.setter
    def lead(self, value: float) -> None:
        v = float(value)
        if math.isnan(v) or v < 0.0:
            raise CoreValueError(f"lead: expected a value >= 0 (s) or inf, got {value!r}")
        self._lead = v

    def now(self, t: float, w: float) -> float:
        """The delivery time (s) at node time ``t`` (s) and wall time ``w`` (s, steady clock)."""
        if t != self._t:
            if self._t is not None and t < self._t:
                self._e = -math.inf
            self._t, self._w = t, w
        e = t + min(max(w - self._w, 0.0), self._lead)
        if e > self._e:
            self._e = e
        return self._e

    def wall_time_at(self, e: float) -> float | None:
        """The wall time (s) at which ``now`` reaches ``e`` (s) if the node clock stays where it is.

        None when only a later value of the node clock can get it there (``e`` beyond the lead).
        A result in the past means that ``e`` is already reached.
        """
        if self._t is None:
            return None
        ahead = e - self._t
        if ahead > self._lead:
            return None
        return self._w + ahead
