"""The connectivity estimator's default gains, designed by every agent from what it can know. ROS-free.

The named gain sets of :mod:`connectivity` are made for one graph (``fast``: Fig 4.1) or for
continuous time (the thesis's); on another graph at 10 Hz they may diverge. Here each agent
designs its own gains from quantities it can compute: its degree and weights, its neighbours'
(their packets carry them), the rate, and a stated bound ``n_max`` on the swarm's size. The
network-wide extremes it needs travel by a hop-limited max / min flood (:class:`Flood`, a few
floats per packet, settled after ``n_max + 1`` exchanges); until then the agent's estimator
holds its state.

**Bounds** (all local; ``d_i`` neighbour counts, ``s_i = sum_j a_ij`` weighted degrees):

- ``lambda_hi = max_i (d_i + m_i)``, ``m_i`` the mean degree of ``i``'s neighbours, bounds the
  largest eigenvalue of the unweighted Laplacian (Merris 1998), the consensus's graph (4.9).
- ``lambda_w = max_(i~j) (s_i + s_j)`` bounds the weighted Laplacian's (Anderson-Morley), whose
  step the power iteration takes.
- ``lambda2_up = n_lo / (n_lo - 1) min_i s_i`` bounds lambda_2 of the weighted Laplacian
  (Fiedler: ``lambda_2 <= n / (n - 1) min_i L_ii``, decreasing in ``n``, so any ``n_lo <= n``
  will do: ``n_lo = max_i d_i + 1``).

**Gains** (:meth:`AutoDesign.gains`; ``dt`` the update period):

1. Consensus: ``K_P = KP_HAT / (dt lambda_hi)``, ``K_I = KI_HAT / (dt lambda_hi)`` and
   ``gamma = gamma_hat(ratio) / dt``. In these units the sampled PI consensus (the closed form
   per Laplacian mode, ``estimators.consensus_eigenvalues``) depends on the mode only through
   ``lambda / lambda_hi`` in ``(0, 1]``. ``KP_HAT``, ``KI_HAT`` minimise the per-step contraction
   over the modes in ``[1 / ratio, 1]`` (a search over all three gains, ratios 2-100, always ends
   there: the valley is flat in them), and ``gamma_hat`` is then the best forgetting rate for
   ``ratio`` (:func:`gamma_hat`; about ``1 / ratio``: the network mean relaxes as
   ``exp(-gamma dt)``, and faster forgetting leaves the slowest disagreement mode behind). The
   design is stable for every mode in ``(0, lambda_hi]`` (checked on construction), so for any
   graph within the bound, and fast on graphs with ``lambda_max / lambda_2 <= ratio``.
2. Power iteration, with the radial term on ``x_i - z1_i`` (``ConnectivityGains.deflate``):
   ``k3 = gamma / M3``, ``k1 = M1 k3``, ``k2 = min(k3 / (M2 lambda2_up), LAP / (dt lambda_w))``.
   Theorem 4 ((4.7), (4.8)) then holds with margin ``M2`` for every lambda_2 up to ``lambda2_up``
   (``k1 > k3 > M2 k2 lambda2_up``), and the Laplacian step satisfies ``k2 dt lambda_max <= LAP``.
   In the thesis's form, ``x_i' = ... - k3 (z2_i - 1) x_i``, the network mean grows through the
   radial term while ``z2 < 1`` and the deflation ``-k1 z1`` acts through the lagging consensus,
   which holds ``k3`` below ``gamma`` (``connectivity.fast_gains``: ``k3 = gamma / 2.5``). On the
   deflated component the mean no longer feeds the radial term; the fixed points are the same
   (``z1 = 0`` there), and ``k3 = gamma`` is measured fastest.
3. The whole sampled loop (consensus, deflation, Laplacian step, radial term) is not covered by
   1 and 2; its stability is measured: the spectral radius of the linearised network map
   (``connectivity.spectral_radius``) on lines, rings, stars, complete graphs, rings with chords
   and random geometric graphs of 3-32 nodes, and the full nonlinear network from random
   starts with and without packet loss (``test_connectivity_auto.py``, docs/connectivity.md).

**Online.** The agent recomputes its gains whenever its flooded bounds, rounded up to steps of
5 %, change (robots that move change the graph); between changes its gains are constant. The
gains are a function of the bounds alone, so once the flood has settled every agent uses the
same gains (the consensus's edge gains are symmetric, which keeps its fixed point the exact
average). The bounds only move when the graph does, and each is bounded by ``n_max``, so on a
graph that stops changing the gains stop changing after at most ``n_max - 1`` exchanges and
the estimator is the stable time-invariant map of point 3.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from swarm_agent_pkg.core.connectivity import READOUTS, ConnectivityGains, PowerIteration, PowerState
from swarm_agent_pkg.core.estimators import ConsensusEstimator, consensus_radius
from swarm_common.limits import RANGES
from swarm_common.validate import CoreValueError, as_array, check_positive

__all__ = [
    "FLOOD_SIZE",
    "KI_HAT",
    "KP_HAT",
    "AutoDesign",
    "AutoPowerIteration",
    "Bounds",
    "Flood",
    "gamma_hat",
    "graph_bounds",
]

FloatArray = npt.NDArray[np.float64]

#: the consensus gains in units of ``1 / (dt lambda_hi)`` (module docstring, 1)
KP_HAT = 3.6033
KI_HAT = 1.8714
#: the power iteration's rules (module docstring, 2): k3 = gamma / M3, k1 = M1 k3, Theorem 4's
#: margin M2 on lambda2_up, the Laplacian step's bound LAP
M3, M1, M2, LAP = 1.0, 1.2, 1.7, 0.5
#: the bounds are rounded up to powers of this before the gains are made (few switches)
QUANTUM = 1.05
#: ``ratio`` may be chosen in this range (the agent parameter conn_ratio's, the scenario's connectivity.ratio)
RATIO_RANGE = RANGES["connectivity.ratio"]


def _speed_modes(ratio: float) -> FloatArray:
    return np.geomspace(1.0 / ratio, 1.0, 48)


def _stability_modes(ratio: float) -> FloatArray:
    return np.concatenate([np.geomspace(1e-5, 1.0 / ratio, 24), _speed_modes(ratio)])


def gamma_hat(ratio: float) -> float:
    """``gamma dt`` minimising the sampled PI consensus's contraction over the normalised modes
    ``[1 / ratio, 1]`` at ``KP_HAT``, ``KI_HAT`` (golden section on ``log gamma_hat``)."""
    if not RATIO_RANGE[0] <= ratio <= RATIO_RANGE[1]:
        raise CoreValueError(f"ratio: expected lambda_max / lambda_2 in [{RATIO_RANGE[0]:g}, {RATIO_RANGE[1]:g}], "
                             f"got {ratio!r}")
    modes = _speed_modes(ratio)

    def cost(lg: float) -> float:
        return consensus_radius(math.exp(lg), KP_HAT, KI_HAT, 1.0, modes)

    lo, hi = math.log(1e-5), math.log(3.0)
    phi = (math.sqrt(5.0) - 1.0) / 2.0
    a, b = hi - phi * (hi - lo), lo + phi * (hi - lo)
    fa, fb = cost(a), cost(b)
    while hi - lo > 1e-6:
        if fa <= fb:
            hi, b, fb = b, a, fa
            a = hi - phi * (hi - lo)
            fa = cost(a)
        else:
            lo, a, fa = a, b, fb
            b = lo + phi * (hi - lo)
            fb = cost(b)
    return math.exp(0.5 * (lo + hi))


@dataclass(frozen=True)
class Bounds:
    """The flooded bounds an agent designs with (module docstring): ``lambda_hi`` (unweighted
    Laplacian), ``lambda_w`` (weighted), ``lambda2_up`` (weighted lambda_2)."""

    lambda_hi: float
    lambda_w: float
    lambda2_up: float

    def rounded(self) -> Bounds:
        """Each bound rounded up to a power of ``QUANTUM`` (0 stays 0)."""
        def up(v: float) -> float:
            return 0.0 if v <= 0.0 else QUANTUM ** math.ceil(math.log(v) / math.log(QUANTUM) - 1e-9)
        return Bounds(up(self.lambda_hi), up(self.lambda_w), up(self.lambda2_up))


@dataclass(frozen=True)
class AutoDesign:
    """The default gain design at ``rate_hz`` for swarms of at most ``n_max`` agents, fast on
    graphs with ``lambda_max / lambda_2 <= ratio`` and stable on all (module docstring)."""

    rate_hz: float
    n_max: int
    ratio: float = 15.0
    readout: str = "rayleigh"
    g_hat: float = field(init=False)

    def __post_init__(self) -> None:
        check_positive("rate_hz", self.rate_hz)
        if isinstance(self.n_max, bool) or not isinstance(self.n_max, (int, np.integer)) or self.n_max < 2:
            raise CoreValueError(f"n_max: expected the largest swarm size, an integer >= 2, got {self.n_max!r}")
        if self.readout not in READOUTS:
            raise CoreValueError(f"readout: expected one of {', '.join(READOUTS)}, got {self.readout!r}")
        g = gamma_hat(float(self.ratio))
        if consensus_radius(g, KP_HAT, KI_HAT, 1.0, _stability_modes(float(self.ratio))) >= 1.0:
            raise CoreValueError(f"ratio {self.ratio:g}: the consensus design is not stable on every mode")
        object.__setattr__(self, "g_hat", g)

    @property
    def dt(self) -> float:
        return 1.0 / self.rate_hz

    @property
    def hops(self) -> int:
        """The flood's hop limit: a swarm of ``n_max`` agents has a diameter of at most ``n_max - 1``."""
        return int(self.n_max) - 1

    @property
    def settle_rounds(self) -> int:
        """The exchanges the estimator holds for (:attr:`Flood.settled`)."""
        return self.hops + 2

    def agent(self, x0: float) -> AutoPowerIteration:
        """One agent of this design starting at the component ``x0``."""
        return AutoPowerIteration(self, x0)

    def gains(self, bounds: Bounds) -> ConnectivityGains:
        """The gains for these bounds (module docstring, 1-2)."""
        if not bounds.lambda_hi > 0.0 or not bounds.lambda_w > 0.0:
            raise CoreValueError(f"bounds: expected a graph with an edge (lambda_hi, lambda_w > 0), got {bounds}")
        dt = self.dt
        gamma = self.g_hat / dt
        k3 = gamma / M3
        k2 = LAP / (dt * bounds.lambda_w)
        if bounds.lambda2_up > 0.0:
            k2 = min(k2, k3 / (M2 * bounds.lambda2_up))
        return ConnectivityGains(gamma=gamma, kp=KP_HAT / (dt * bounds.lambda_hi), ki=KI_HAT / (dt * bounds.lambda_hi),
                                 k1=M1 * k3, k2=k2, k3=k3, cap=False, deflate=True)


#: the flood's block: own degree and weighted degree, then four (value, hops) pairs
FLOOD_SIZE = 10
_MAX, _MIN = 1.0, -1.0
#: the hop count of a slot nothing has been flooded into yet (finite: packets carry finite values)
NOT_YET = 1e9
#: values this close (relative) count as the same in the flood, the fewer hops winning: a source's
#: own fresh value displaces an old copy of nearly the same value (camera noise moves the weights
#: a little every fix); otherwise the old copy, a hair better, circulated until it expired and the
#: bound jumped (count-to-infinity). Below the bounds' quantum, so the gains do not notice.
SAME = 0.02
#: the flooded quantities: (slot, direction) for lambda_hi, lambda_w, min weighted degree, max degree
_SLOTS = ((2, _MAX), (4, _MAX), (6, _MIN), (8, _MAX))


class Flood:
    """One agent's hop-limited max / min flood of the bounds' ingredients.

    Each exchange the agent takes, per quantity, the best of its own value (0 hops) and its
    neighbours' flooded values (their hops + 1, only while within ``hops``), the fewest hops
    among values within ``SAME`` of each other. A value whose source stopped holding it dies out
    within ``hops`` exchanges (its hop count grows as it circulates), so the flood follows a
    changing graph; on a static one every agent holds the network's extremes after ``diameter``
    exchanges.
    """

    def __init__(self, hops: int) -> None:
        self.hops = int(hops)
        self.block = np.zeros(FLOOD_SIZE)
        self.block[3::2] = NOT_YET  # nothing flooded yet: no neighbour takes these values
        self.rounds = 0

    def update(self, degree: int, weights: object, neighbor_blocks: object) -> None:
        """One exchange: this agent's ``degree`` (neighbours heard), its edge weights ``(k,)`` and
        the neighbours' last flood blocks ``(k, FLOOD_SIZE)``."""
        a = np.asarray(weights, dtype=np.float64).reshape(-1)
        nb = np.asarray(neighbor_blocks, dtype=np.float64).reshape(-1, FLOOD_SIZE)
        if nb.shape[0] != a.size:
            raise CoreValueError(f"neighbor_blocks: expected {a.size} flood blocks, got {nb.shape[0]}")
        s = float(a.sum())
        k = a.size
        own = np.zeros(FLOOD_SIZE)
        own[0], own[1] = float(degree), s
        if k:
            own[2] = degree + float(nb[:, 0].mean())  # Merris: d_i + mean neighbour degree
            own[4] = s + float(nb[:, 1].max())  # Anderson-Morley: s_i + s_j
        own[6] = s
        own[8] = float(degree)
        for slot, sign in _SLOTS:
            # an agent that hears nobody offers nothing (its zero degree is a start-up transient,
            # which as a minimum would circulate for ``hops`` exchanges)
            best, hops = own[slot], (0.0 if k else NOT_YET)
            for v, h in zip(nb[:, slot].tolist(), nb[:, slot + 1].tolist(), strict=True):
                if h + 1.0 > self.hops or not math.isfinite(v):
                    continue
                near = abs(v - best) <= SAME * abs(best)
                if hops >= NOT_YET or (not near and sign * v > sign * best) or (near and h + 1.0 < hops):
                    best, hops = v, h + 1.0
            own[slot], own[slot + 1] = best, hops
        self.block = own
        self.rounds += 1

    @property
    def settled(self) -> bool:
        """Whether ``hops + 2`` exchanges have passed: one to hear the neighbours' degrees, one to
        make and send the local terms, then ``hops`` for them to reach every agent."""
        return self.rounds >= self.hops + 2

    def bounds(self) -> Bounds:
        """The bounds from what the flood holds (module docstring)."""
        b = self.block
        n_lo = max(b[8] + 1.0, 2.0)
        return Bounds(lambda_hi=float(b[2]), lambda_w=float(b[4]), lambda2_up=float(n_lo / (n_lo - 1.0) * b[6]))


def graph_bounds(weights: object) -> Bounds:
    """The bounds a settled flood holds on the graph ``weights`` (``n x n``, symmetric)."""
    a = np.asarray(weights, dtype=np.float64).copy()
    np.fill_diagonal(a, 0.0)
    adj = a > 0.0
    d = adj.sum(axis=1).astype(np.float64)
    s = a.sum(axis=1)
    if not np.all(d > 0):
        raise CoreValueError("weights: a node without neighbours; the graph is disconnected")
    merris = d + np.array([d[adj[i]].mean() for i in range(d.size)])
    pair = max(float(s[i] + s[j]) for i, j in zip(*np.nonzero(adj), strict=True))
    n_lo = max(float(d.max()) + 1.0, 2.0)
    return Bounds(lambda_hi=float(merris.max()), lambda_w=pair, lambda2_up=n_lo / (n_lo - 1.0) * float(s.min()))


class AutoPowerIteration:
    """One agent's power iteration with its own gains (:class:`AutoDesign`).

    Its broadcast is :class:`~connectivity.PowerIteration`'s ``[x, v, w]`` followed by the flood
    block (``FLOOD_SIZE``). The estimator holds its state until the flood has settled; then it
    steps with the gains of its rounded bounds, remade when they change (``switches`` counts it).
    """

    def __init__(self, design: AutoDesign, x0: float) -> None:
        self.design = design
        self.flood = Flood(design.hops)
        self.bounds: Bounds | None = None
        self.pi: PowerIteration | None = None
        self.switches = 0
        # before the first design: an iteration whose layout, ledger and init are the same (they
        # do not depend on the gains: v = the input, w = 0)
        self._blank = PowerIteration(_PLACEHOLDER_GAINS, design.readout)
        self.state = self._blank.init(x0)
        self._base = self._blank.message_size

    @property
    def layout(self) -> list[tuple[str, int]]:
        return [*self._blank.layout, ("net", FLOOD_SIZE)]

    @property
    def message_size(self) -> int:
        return self._base + FLOOD_SIZE

    @property
    def gains(self) -> ConnectivityGains | None:
        return None if self.pi is None else self.pi.gains

    @property
    def consensus(self) -> ConsensusEstimator:
        """The consensus of the current gains (before the first design: one whose ledger and
        layout are the same; those do not depend on the gains)."""
        return (self.pi or self._blank).consensus

    def message(self) -> FloatArray:
        x, est = self.state.x, self.state.est
        return np.concatenate([[x], est.v, est.w, self.flood.block])

    def lambda2(self) -> float:
        """The design's read-out with the current gains; NaN before the first design."""
        return math.nan if self.pi is None else self.pi.lambda2(self.state)

    def reconcile(self, sender: int, entry: object) -> None:
        self.state = PowerState(self.state.x, self.consensus.reconcile(self.state.est, sender, entry))

    def step(self, messages: object, weights: object, dt: float, *, degree: int | None = None,
             neighbor_degrees: object | None = None, neighbor_ids: Sequence[int] | None = None) -> None:
        """One exchange from the neighbours' messages ``(k, message_size)`` and edge weights ``(k,)``.

        The degrees the flood uses are the neighbours heard and the ones their blocks carry;
        ``degree`` and ``neighbor_degrees`` are accepted for the interface and not used.
        """
        msgs = as_array("messages", messages)
        if msgs.size == 0:
            msgs = np.zeros((0, self.message_size))
        if msgs.ndim != 2 or msgs.shape[1] != self.message_size:
            raise CoreValueError(f"messages: expected shape (k, {self.message_size}) ([x, v, w, net] per neighbour), "
                                 f"got {msgs.shape}")
        a = as_array("weights", weights).reshape(-1)
        k = msgs.shape[0]
        self.flood.update(k, a, msgs[:, self._base:])
        if not self.flood.settled:
            return
        b = self.flood.bounds().rounded()
        if b != self.bounds:
            if not (b.lambda_hi > 0.0 and b.lambda_w > 0.0):
                return  # nobody has a neighbour: nothing to estimate yet
            self.pi = PowerIteration(self.design.gains(b), self.design.readout)
            self.switches += self.bounds is not None
            self.bounds = b
        assert self.pi is not None
        nd = np.maximum(msgs[:, self._base], 1.0)  # the degree each neighbour's flood block carries
        self.state = self.pi.step(self.state, msgs[:, :self._base], a, dt, degree=k, neighbor_degrees=nd,
                                  neighbor_ids=neighbor_ids)


_PLACEHOLDER_GAINS = ConnectivityGains(gamma=1.0, kp=1.0, ki=1.0, k1=1.0, k2=1.0, k3=1.0)
