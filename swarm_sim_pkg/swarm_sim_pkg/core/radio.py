"""The radio channel: range-limited broadcast with independent loss and delay per copy.

A robot's broadcast at time ``t`` becomes one *copy* per other active robot. A copy to a
receiver farther than ``range_m`` from the sender (positions at send time) is dropped for
range; an in-range copy is lost with probability ``loss_prob``, independently of every other
copy; a surviving copy is delivered at ``t + latency_s + jitter``, the jitter drawn per copy,
either uniform on ``[0, jitter_s]`` or half-normal (a zero-mean normal of std ``jitter_s``
truncated to ``>= 0``: mean ``jitter_s sqrt(2 / pi)``). Copies may overtake each other when
the jitter is large. ``range_m = inf`` makes the channel all-to-all.

``RadioChannel`` keeps the copies in flight in a priority queue; ``pop_due(t)`` hands out
every copy due by ``t`` in order of delivery time (ties in send order). The model can be
replaced at any time (radio degradation events); copies already in flight keep their
delivery times. Counters (``RadioCounters``) satisfy, at every moment,
``copies = delivered + in_flight + dropped_loss + dropped_range``.

Randomness comes only from the generator given to the channel: for each send, one uniform
(loss) and one jitter draw per in-range copy, in receiver order.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import KW_ONLY, dataclass, replace
from typing import Literal

import numpy as np
import numpy.typing as npt

from swarm_agent_pkg.core._validate import CoreValueError, as_array, check_nonnegative

__all__ = ["Delivery", "JitterKind", "RadioChannel", "RadioCounters", "RadioModel"]

FloatArray = npt.NDArray[np.float64]
JitterKind = Literal["uniform", "normal"]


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


@dataclass(frozen=True)
class Delivery:
    """One copy of a broadcast, on its way to (or handed to) one receiver.

    Attributes:
        receiver: index of the receiving robot.
        sender: index of the sending robot.
        payload_id: the caller's handle of the packet (the same for all copies of a send).
        send_time: time of the send (s).
        deliver_time: time the copy arrives (s), ``>= send_time``.
    """

    receiver: int
    sender: int
    payload_id: int
    send_time: float
    deliver_time: float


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


class RadioChannel:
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
        self._queue: list[tuple[float, int, Delivery]] = []
        self._seq = 0
        self._counters = RadioCounters()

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
        return replace(self._counters, in_flight=len(self._queue))

    @property
    def pending(self) -> int:
        """Copies in flight."""
        return len(self._queue)

    def next_due(self) -> float | None:
        """Delivery time of the earliest copy in flight (s), or None."""
        return self._queue[0][0] if self._queue else None

    def send(
        self,
        t: float,
        sender: int,
        payload_id: int,
        positions: npt.ArrayLike,
        *,
        active: npt.ArrayLike | None = None,
    ) -> list[Delivery]:
        """Broadcast one packet and schedule its surviving copies.

        Args:
            t: send time (s).
            sender: index of the sending robot, in ``[0, N)``.
            payload_id: the caller's handle of the packet.
            positions: ``(N, d)`` true positions at send time (m), one row per robot.
            active: ``(N,)`` bool, robots that can receive (switched-off ones cannot and are not
                counted as copies). Default: all.

        Returns:
            The scheduled copies, in receiver order (they are also queued for ``pop_due``).
        """
        t_send = float(t)
        if not math.isfinite(t_send):
            raise CoreValueError(f"t: expected a finite time, got {t!r}")
        pos = as_array("positions", positions, ndim=2)
        n = pos.shape[0]
        if isinstance(sender, bool) or not isinstance(sender, int | np.integer) or not 0 <= sender < n:
            raise CoreValueError(f"sender: expected a robot index in [0, {n}), got {sender!r}")
        if isinstance(payload_id, bool) or not isinstance(payload_id, int | np.integer):
            raise CoreValueError(f"payload_id: expected an integer, got {payload_id!r}")
        s = int(sender)
        if active is None:
            listening = np.ones(n, dtype=bool)
        else:
            a = np.asarray(active)
            if a.shape != (n,) or a.dtype.kind not in "bui":
                raise CoreValueError(f"active: expected ({n},) booleans, got {active!r}")
            listening = a.astype(bool)
        listening[s] = False
        candidates = np.flatnonzero(listening)
        m = self._model
        if math.isinf(m.range_m):
            in_range = candidates
        else:
            dist = np.linalg.norm(pos[candidates] - pos[s], axis=1)
            in_range = candidates[dist <= m.range_m]
        k = in_range.size
        lost = self._rng.random(k) < m.loss_prob
        if m.jitter == "uniform":
            jit = self._rng.uniform(0.0, m.jitter_s, k)
        else:
            jit = np.abs(self._rng.normal(0.0, m.jitter_s, k))
        out: list[Delivery] = []
        for rcv, delay in zip(in_range[~lost], (m.latency_s + jit)[~lost], strict=True):
            d = Delivery(
                receiver=int(rcv),
                sender=s,
                payload_id=int(payload_id),
                send_time=t_send,
                deliver_time=t_send + float(delay),
            )
            heapq.heappush(self._queue, (d.deliver_time, self._seq, d))
            self._seq += 1
            out.append(d)
        c = self._counters
        self._counters = replace(
            c,
            sent=c.sent + 1,
            copies=c.copies + int(candidates.size),
            dropped_range=c.dropped_range + int(candidates.size - k),
            dropped_loss=c.dropped_loss + int(np.count_nonzero(lost)),
        )
        return out

    def pop_due(self, t: float) -> list[Delivery]:
        """Hand out every copy due by ``t`` (s), earliest first (ties in send order)."""
        now = float(t)
        if math.isnan(now):
            raise CoreValueError(f"t: expected a time, got {t!r}")
        out: list[Delivery] = []
        while self._queue and self._queue[0][0] <= now:
            out.append(heapq.heappop(self._queue)[2])
        if out:
            self._counters = replace(self._counters, delivered=self._counters.delivered + len(out))
        return out
