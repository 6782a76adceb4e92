"""Connectivity: decentralized estimation of lambda_2 and its maintenance (thesis Ch. 4), ROS-free.

The network estimates the Fiedler vector of its weighted Laplacian ``L`` by the continuous
power iteration (4.3), one component per agent::

    x_i' = -k1 z1_i - k2 sum_j a_ij (x_i - x_j) - k3 (z2_i - 1) x_i

where ``z1_i``, ``z2_i`` are agent ``i``'s PI average-consensus estimates (4.9-4.10) of
``Ave(x)`` and ``Ave(x^2)``. Theorem 4: with ``k1 > k2 lambda_2`` and ``k3 > k2 lambda_2``
(:func:`check_theorem4`) ``x`` converges to an eigenvector of ``lambda_2`` with
``|x|^2 / n = (k3 - k2 lambda_2) / k3``, so every agent reads ``lambda_2^i = (k3 / k2)(1 - z2_i)``
(4.12, :func:`readout`); (4.11), ``(L x)_i / x_i``, is given for comparison (:func:`readout_ratio`;
the thesis prints it as ``-sum_j L_ij x^j / x^i``, whose sign is a misprint: ``L v_2 = lambda_2 v_2``).

A third read-out (ours, ``PowerIteration(readout="rayleigh")``, the default design's): the
consensus also averages ``x_i (L x)_i`` (the agent has ``(L x)_i``: it is the Laplacian term of its
own update), and ``lambda_2^i = z3_i / (z2_i - z1_i^2)``, the Rayleigh quotient
``x^T L x / |x - Ave(x)|^2`` of the current ``x`` (``L 1 = 0``, so the mean does not count). At the
fixed point it is exactly ``lambda_2``. It does not wait for the norm of ``x`` to settle, which
(4.12) reads and which settles only as fast as the loop through the lagging consensus; an error of
angle ``theta`` off the Fiedler direction costs at most ``(lambda_n - lambda_2) sin^2 theta``
(second order), and none where ``x`` mixes eigenvectors of nearly equal eigenvalues. The
consensus carries three channels instead of two (two more floats per packet); the loop (4.3) is
unchanged (the third channel feeds nothing back).
Weights are the Gaussian ``a_ij = exp(-d_ij^2 / (2 sigma^2))`` within the radius
(``graph.gaussian_weight``), and the maintenance law (4.23), :func:`control`, moves agent ``k`` by
``u_k = sum_j -a_kj (x_k - x_j)^2 (p_k - p_j) / sigma^2``.

Discretization (ours; the thesis gives only continuous time). Each agent updates once per
period ``dt`` from its own state and its neighbours' last packets ``[x_j, v_j, w_j]``:

1. The consensus on ``alpha_i = [x_i, x_i^2]`` is ``estimators.ConsensusEstimator("PI", gamma, 2)``
   with edge weights ``K_P`` and ``K_I`` (4.9-4.10 sum over neighbours unweighted): exact
   forgetting, edge fluxes, the stability cap (``ConnectivityGains.cap``; the designed ``fast``
   sets are stable without it and turn it off) and, asynchronously, the edge ledger, all as for
   the formation estimate. Its fixed point is the exact average at any gains and rate.
2. The eigenvector update holds ``z`` and the neighbours' ``x_j`` over the step and integrates
   the agent's own linear term exactly: with ``mu = k3 (z2_i - 1)`` and
   ``u = -k1 z1_i - k2 sum_j a_ij (x_i - x_j)``,
   ``x_i <- exp(-mu dt) x_i + h(mu) u``, ``h(mu) = (1 - exp(-mu dt)) / mu`` (``dt`` at ``mu = 0``).
   A fixed point of this map is a fixed point of (4.3): ``mu x = u``. So the read-out (4.12) has
   no discretization bias, and the radial term (rate ``2 (k3 - k2 lambda_2)``) is exact for the
   held ``z2``; what limits the rate is the loop through the lagging consensus (see
   :func:`fast_gains`). The Laplacian term is not capped: a cap would change the graph whose
   lambda_2 is found.
3. Stability condition for the rate (stated and tested): the linearisation of the synchronous
   network map at its fixed point must have spectral radius below one
   (:func:`spectral_radius`, computed from the map itself by finite differences). A sufficient
   rule for the eigenvector part alone is ``k2 dt lambda_max(L) < 1``; with
   ``lambda_max <= max_(i~j) (d_i + d_j)`` (weighted degrees, Anderson-Morley; neighbour counts
   bound them for weights <= 1) it can be checked edge by edge (:func:`laplacian_step_ok`).

Gain sets (:data:`GAIN_SETS`): ``thesis`` is Example 1 (Fig 4.1: gamma = 25, K_P = 50, K_I = 10,
k1 = 6, k2 = 1, k3 = 20), ``thesis_leaders`` Example 2 (gamma = 100, K_P = 50, K_I = 200, k1 = 18,
k2 = 3, k3 = 60), ``fast`` the design of :func:`fast_gains` (see there), made for 10 Hz updates.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from swarm_agent_pkg.core.estimators import ConsensusEstimator, EstimatorState, consensus_radius
from swarm_agent_pkg.core.graph import laplacian
from swarm_common.validate import CoreValueError, as_array, as_symmetric, check_positive

__all__ = [
    "GAIN_NAMES",
    "GAIN_SETS",
    "READOUTS",
    "ConnectivityGains",
    "ConnectivityRun",
    "FixedPowerIteration",
    "GainError",
    "PowerIteration",
    "PowerState",
    "check_theorem4",
    "consensus_radius",
    "control",
    "fast_gains",
    "fixed_point",
    "fixed_point_norm",
    "laplacian_step_ok",
    "network_map",
    "rayleigh_readout",
    "readout",
    "readout_ratio",
    "simulate_connectivity",
    "spectral_radius",
]

FloatArray = npt.NDArray[np.float64]

#: how an agent reads lambda_2 (module docstring): the thesis's (4.12), or the Rayleigh quotient
READOUTS = ("4.12", "rayleigh")


class GainError(CoreValueError):
    """Gains that violate Theorem 4 (or the stability condition); the message says which."""


@dataclass(frozen=True)
class ConnectivityGains:
    """The estimator's gains: PI consensus ``gamma, kp, ki`` (1/s) and power iteration ``k1..k3`` (1/s)."""

    gamma: float
    kp: float
    ki: float
    k1: float
    k2: float
    k3: float
    cap: bool = True  # the consensus's edge-gain cap (estimators module docstring, 3)
    #: the radial term acts on ``x_i - z1_i`` instead of ``x_i`` (``connectivity_auto``; the same
    #: fixed points, ``z1 = 0`` there): the network mean no longer grows through it, so ``k3`` is not
    #: held below the consensus rate ``gamma``
    deflate: bool = False

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if name in ("cap", "deflate"):
                continue
            if isinstance(value, bool) or not (isinstance(value, (int, float, np.integer, np.floating))
                                               and math.isfinite(value) and value > 0):
                raise CoreValueError(f"{name}: expected a finite gain > 0, got {value!r}")

    def as_dict(self) -> dict[str, float]:
        return {k: (bool(v) if k in ("cap", "deflate") else float(v)) for k, v in asdict(self).items()}


def fast_gains(rate_hz: float, modes: object, lambda2: float, lambda_max: float | None = None,
               lambda2_max: float | None = None) -> ConnectivityGains:
    """The fast design for updates at ``rate_hz`` on a graph whose consensus Laplacian (unweighted)
    has the nonzero eigenvalues ``modes`` and whose weighted Laplacian has ``lambda2``; ``lambda_max``
    bounds the weighted Laplacian's largest eigenvalue over the run (default ``max(modes)``, a
    bound for any weights <= 1 on that graph; give the largest graph the robots may form), and
    ``lambda2_max`` the largest lambda_2 the graph may reach while the robots move (default: the
    design value; Theorem 4 must hold there too).

    At 10 Hz the thesis's gains are unstable (their consensus and radial terms are far stiffer
    than one exchange per 0.1 s can follow), and scaling them down as a whole leaves their
    slowest loop, the PI estimate of the mean, setting the pace. The design works back from what
    the sampled exchange allows:

    1. Consensus (4.9-4.10): ``gamma, kp, ki`` minimise :func:`consensus_radius` at this rate on
       this graph (a search over a log grid, then a local refinement). The network mean of the
       estimates lags the inputs' mean with time constant ``1 / gamma`` (exactly, by the edge-flux
       construction), and the disagreement modes are limited by the spread of the Laplacian's
       eigenvalues; the optimum balances the two (Fig 4.1 at 10 Hz: gamma 1.89, K_P 4.9, K_I 3.2,
       0.83 per step; the valley is flat: gamma 1.95, K_P 8.5, K_I 4.3 gives 0.82 but fails under
       20 % packet loss, where held packets make the stronger coupling unstable; the thesis's
       K_P = 50 is far beyond the stable range).
    2. The mean of ``x``: while the norm is small (``z2`` near 0) the radial term makes the
       all-ones mode grow at up to ``k3`` against the deflation ``k1`` acting through the lagging
       mean estimate: ``xbar' = k3 (1 - z2) xbar - k1 z1bar``, ``z1bar' = gamma (xbar - z1bar)`` is
       stable for every ``z2`` only if ``k3 < gamma`` and ``k3 < k1``. Faster gains than that end in
       a limit cycle of the network mean (measured). ``k3 = gamma / 2.5``, ``k1 = 1.2 k3``.
    3. Theorem 4 with margin: ``k2 = k3 / (3.3 lambda_2)`` (4.8 holds for any lambda_2 up to 3.3
       times the design value; the read-out (4.12) multiplies consensus errors by
       ``k3 / k2 = 3.3 lambda_2``, 2.7 on Fig 4.1 against the thesis's 20), but no more than
       ``0.5 / (dt lambda_max)``: the Laplacian step's stability condition with margin 2, and
       no more than ``k3 / (1.3 lambda2_max)``: (4.8) with margin 1.3 on the best-connected graph
       of the run.

    The constants 2.5, 1.2 and 3.3 came out of a search of the full nonlinear network (10
    random starts per candidate, time for every agent to stay within 1 %): its optimum on
    Fig 4.1 at 10 Hz was gamma 1.66, K_P 7.5, K_I 3.96, k1 0.93, k2 0.28, k3 0.78, and k1, k2, k3
    follow from its gamma by the rule. What it achieves is measured in the tests and by the
    ``lambda2`` command (docs/connectivity.md). On Fig 4.1 at 10 Hz every agent is within 1 % of
    lambda_2 after 9-22 s (12 random starts, the same with 20 % loss); the thesis's own gains
    need 45 s at 100 Hz and diverge below 50 Hz. The issue's aim of 5 s is not reached: with one
    exchange per 0.1 s the PI consensus on this graph contracts by at best 0.82 per step
    (:func:`consensus_radius`, minimised over all gains), and the loops through it must be slower
    still (point 2); with exact averages instead of consensus the same iteration gets there in
    0.6 s, so the consensus, not the power iteration, sets the pace.
    """
    dt = 1.0 / check_positive("rate_hz", rate_hz)
    lams = np.asarray(modes, dtype=np.float64).ravel()
    lams = lams[lams > 1e-9]
    if lams.size == 0:
        raise CoreValueError("modes: expected the nonzero Laplacian eigenvalues of a connected graph, got none")
    lam2 = check_positive("lambda2", lambda2)

    def cost(p: FloatArray) -> float:
        return consensus_radius(float(math.exp(p[0])), float(math.exp(p[1])), float(math.exp(p[2])), dt, lams)

    grid = np.log(np.geomspace(0.02, 20.0, 16) / dt / 10.0)  # gains in units of the rate
    best = min(((cost(np.array([g, k, i])), (g, k, i)) for g in grid for k in grid for i in grid),
               key=lambda c: c[0])
    p = np.array(best[1])
    moves = [np.array(m, dtype=float) for m in np.ndindex(3, 3, 3) if m != (1, 1, 1)]
    step = float(grid[1] - grid[0])
    while step > 1e-3:  # pattern search on the log gains (the cost is a max: not smooth)
        here = cost(p)
        trial = min(((cost(p + step * (m - 1.0)), tuple(p + step * (m - 1.0))) for m in moves), key=lambda c: c[0])
        if trial[0] < here:
            p = np.array(trial[1])
        else:
            step /= 2.0
    gamma, kp, ki = (float(math.exp(v)) for v in p)
    k3 = gamma / 2.5
    lmax = float(lams.max()) if lambda_max is None else check_positive("lambda_max", lambda_max)
    l2max = lam2 if lambda2_max is None else check_positive("lambda2_max", lambda2_max)
    k2 = min(k3 / (3.3 * lam2), k3 / (1.3 * l2max), 0.5 / (dt * lmax))
    return ConnectivityGains(gamma=gamma, kp=kp, ki=ki, k1=1.2 * k3, k2=k2, k3=k3, cap=False)


#: the gains' names, in the order of the six-value forms (agent parameter, scenario mapping)
GAIN_NAMES = ("gamma", "kp", "ki", "k1", "k2", "k3")

#: named gain sets: the thesis's two examples and the fast design at 10 Hz
GAIN_SETS: dict[str, ConnectivityGains] = {
    "thesis": ConnectivityGains(gamma=25.0, kp=50.0, ki=10.0, k1=6.0, k2=1.0, k3=20.0),
    "thesis_leaders": ConnectivityGains(gamma=100.0, kp=50.0, ki=200.0, k1=18.0, k2=3.0, k3=60.0),
    # fast_gains(10.0, spectrum[1:], spectrum[1]) of the Fig 4.1 graph (swarm_agent_pkg/graphs/
    # fig4_1.edges; spectrum 0, 0.8299, 2.6889, 4, 4.4812) to 4 digits; a test checks it (the
    # search takes half a second, too long for every import)
    "fast": ConnectivityGains(gamma=1.888, kp=4.916, ki=3.193, k1=0.9063, k2=0.2758, k3=0.7552, cap=False),
}


def check_theorem4(gains: ConnectivityGains, lambda2: float) -> None:
    """Raise ``GainError`` unless ``k1 > k2 lambda_2`` (4.7) and ``k3 > k2 lambda_2`` (4.8)."""
    bad = []
    if not gains.k1 > gains.k2 * lambda2:
        bad.append(f"k1 > k2 lambda_2 (4.7): {gains.k1:g} <= {gains.k2:g} x {lambda2:g}")
    if not gains.k3 > gains.k2 * lambda2:
        bad.append(f"k3 > k2 lambda_2 (4.8): {gains.k3:g} <= {gains.k2:g} x {lambda2:g}")
    if bad:
        raise GainError("gains violate Theorem 4: " + "; ".join(bad))


def fixed_point_norm(gains: ConnectivityGains, lambda2: float, n: int) -> float:
    """Theorem 4's ``|v~_2| = sqrt(n (k3 - k2 lambda_2) / k3)``."""
    return math.sqrt(n * (gains.k3 - gains.k2 * lambda2) / gains.k3)


def readout(gains: ConnectivityGains, z2: object) -> FloatArray:
    """(4.12): ``lambda_2^i = (k3 / k2) (1 - z2_i)``."""
    return np.asarray((gains.k3 / gains.k2) * (1.0 - np.asarray(z2, dtype=np.float64)), dtype=np.float64)


def rayleigh_readout(z: object) -> float:
    """The Rayleigh read-out ``z3 / (z2 - z1^2)`` from ``z = [Ave(x), Ave(x^2), Ave(x L x)]``
    estimates (module docstring); NaN while ``z2 - z1^2 <= 0``."""
    v = np.asarray(z, dtype=np.float64).reshape(-1)
    den = float(v[1] - v[0] * v[0])
    return float(v[2] / den) if den > 0.0 else math.nan


def readout_ratio(x_i: float, x_j: object, a_ij: object) -> float:
    """(4.11) as ``(L x)_i / x_i = sum_j a_ij (x_i - x_j) / x_i``; NaN where ``x_i = 0``."""
    lx = float(np.sum(np.asarray(a_ij, dtype=np.float64) * (x_i - np.asarray(x_j, dtype=np.float64))))
    return lx / x_i if x_i != 0.0 else math.nan


def control(p_k: object, x_k: float, p_j: object, x_j: object, a_kj: object, sigma: float) -> FloatArray:
    """(4.23): ``u_k = sum_j -a_kj (x_k - x_j)^2 (p_k - p_j) / sigma^2`` for the ``k`` neighbours' rows."""
    p = as_array("p_k", p_k, shape=(2,))
    pj = as_array("p_j", p_j, ndim=2)
    xj = np.asarray(x_j, dtype=np.float64).reshape(-1)
    a = np.asarray(a_kj, dtype=np.float64).reshape(-1)
    s = check_positive("sigma", sigma)
    if not (pj.shape[0] == xj.size == a.size):
        raise CoreValueError(f"p_j/x_j/a_kj: expected one row per neighbour, got {pj.shape[0]}, {xj.size}, {a.size}")
    coef = -a * (x_k - xj) ** 2 / s**2
    u: FloatArray = (coef[:, None] * (p[None, :] - pj)).sum(axis=0)
    return u


def laplacian_step_ok(gains: ConnectivityGains, dt: float, degree: float, neighbor_degrees: object) -> bool:
    """The local sufficient rule ``k2 dt max_j (d_i + d_j) < 1`` (weighted degrees; with weights <= 1
    the neighbour counts the packets carry bound them). A check for a design, not run by the agents."""
    nd = np.asarray(neighbor_degrees, dtype=np.float64).reshape(-1)
    bound = float(degree + (nd.max() if nd.size else 0.0))
    return bool(gains.k2 * dt * bound < 1.0)


# ------------------------------------------------------------------ one agent
@dataclass
class PowerState:
    """One agent's estimator state: its eigenvector component ``x`` and the consensus on ``[x, x^2]``."""

    x: float
    est: EstimatorState

    @property
    def z(self) -> FloatArray:
        """``[z1, z2]``: the estimates of ``Ave(x)`` and ``Ave(x^2)``."""
        return self.est.v


@dataclass(frozen=True)
class PowerIteration:
    """One agent's decentralized power iteration (module docstring), read out by (4.12) or, with
    ``readout="rayleigh"``, by the Rayleigh quotient of a third consensus channel."""

    gains: ConnectivityGains
    readout: str = "4.12"
    consensus: ConsensusEstimator = field(init=False)

    def __post_init__(self) -> None:
        if self.readout not in READOUTS:
            raise CoreValueError(f"readout: expected one of {', '.join(READOUTS)}, got {self.readout!r}")
        object.__setattr__(self, "consensus", ConsensusEstimator("PI", self.gains.gamma, self.dim, cap=self.gains.cap))

    @property
    def dim(self) -> int:
        """The consensus's channels: ``[x, x^2]``, and ``x (L x)_i`` for the Rayleigh read-out."""
        return 3 if self.readout == "rayleigh" else 2

    @property
    def layout(self) -> list[tuple[str, int]]:
        """Broadcast blocks: the component x, the consensus states v (= z) and w."""
        return [("x", 1), ("v", self.dim), ("w", self.dim)]

    @property
    def message_size(self) -> int:
        return 1 + 2 * self.dim

    def _inputs(self, x: float, lx: float) -> list[float]:
        return [x, x * x, x * lx] if self.dim == 3 else [x, x * x]

    def init(self, x0: float) -> PowerState:
        """A fresh state from the component ``x0`` (random, nonzero in the Fiedler direction)."""
        x = float(x0)
        if not math.isfinite(x):
            raise CoreValueError(f"x0: expected a finite value, got {x0!r}")
        return PowerState(x=x, est=self.consensus.init(self._inputs(x, 0.0)))  # no neighbour heard: (L x)_i unknown

    def message(self, state: PowerState) -> FloatArray:
        return np.concatenate([[state.x], state.est.v, state.est.w])

    def lambda2(self, state: PowerState) -> float:
        """This agent's estimate of lambda_2: (4.12), or the Rayleigh quotient (module docstring),
        which falls back to (4.12) while its denominator ``z2 - z1^2`` is not positive (the
        consensus's first exchanges, before its estimates are averages of anything)."""
        if self.dim == 3:
            lam = rayleigh_readout(state.est.v)
            if math.isfinite(lam):
                return lam
        return float(readout(self.gains, state.est.v[1]))

    def step(
        self,
        state: PowerState,
        messages: object,
        weights: object,
        dt: float,
        *,
        degree: int | None = None,
        neighbor_degrees: object | None = None,
        neighbor_ids: Sequence[int] | None = None,
    ) -> PowerState:
        """Advance by ``dt`` from the ``k`` neighbours' messages ``(k, message_size)`` and edge weights
        ``a_ij`` ``(k,)``."""
        g = self.gains
        size = self.message_size
        msgs = as_array("messages", messages)
        if msgs.size == 0:
            msgs = np.zeros((0, size))
        if msgs.ndim != 2 or msgs.shape[1] != size:
            raise CoreValueError(f"messages: expected shape (k, {size}) ([x, v, w] per neighbour, v and w of "
                                 f"{self.dim}), got {msgs.shape}")
        k = msgs.shape[0]
        a = as_array("weights", weights).reshape(-1)
        if a.size != k:
            raise CoreValueError(f"weights: expected {k} edge weights, got {a.size}")
        step = check_positive("dt", dt)
        x = state.x
        ones = np.ones(k)
        ids = None if neighbor_ids is None else np.asarray(neighbor_ids, dtype=np.int64)
        lx = float(np.sum(a * (x - msgs[:, 0])))  # (L x)_i
        est = self.consensus.step(state.est, self._inputs(x, lx), msgs[:, 1:], g.kp * ones, step, b=g.ki * ones,
                                  degree=degree, neighbor_degrees=neighbor_degrees, neighbor_ids=ids)
        # the eigenvector step uses the averages just updated (one step less delay in the loop)
        z1, z2 = float(est.v[0]), float(est.v[1])
        u = -g.k1 * z1 - g.k2 * lx
        mu = g.k3 * (z2 - 1.0)
        arg = min(-mu * step, 700.0)  # a diverging run (gains unstable at this rate) ends in inf, not an exception
        decay = math.exp(arg)
        h = step if abs(mu * step) < 1e-12 else -math.expm1(arg) / mu
        if g.deflate:  # x' = -mu (x - z1) + u with z1 held: the radial term on the deflated component
            return PowerState(x=decay * (x - z1) + h * u + z1, est=est)
        return PowerState(x=decay * x + h * u, est=est)


# ------------------------------------------------------------------ a synchronous network
@dataclass(frozen=True)
class ConnectivityRun:
    """Result of :func:`simulate_connectivity`.

    Attributes:
        t: ``(T,)`` times (s); ``x``: ``(T, n)`` eigenvector components; ``z``: ``(T, n, 2)``;
        estimates: ``(T, n)`` every agent's lambda_2 by (4.12); ``ratio``: by (4.11);
        lambda2: ``(T,)`` the true lambda_2 of the graph at each time (numpy eigenvalues);
        delivered: fraction of the copies that arrived.
        diverged: the time at which the estimator blew up (|x| > 1e6 or non-finite), else None;
            samples after it are NaN.
    """

    t: FloatArray
    x: FloatArray
    z: FloatArray
    estimates: FloatArray
    ratio: FloatArray
    lambda2: FloatArray
    delivered: float
    diverged: float | None = None

    def time_within(self, tol: float = 0.01) -> float | None:
        """The time after which every agent stays within ``tol`` (relative) of the truth, or None."""
        rel = np.abs(self.estimates - self.lambda2[:, None]) / np.maximum(self.lambda2[:, None], 1e-12)
        bad = np.flatnonzero(np.any(~(rel <= tol), axis=1))  # NaN (diverged) counts as outside
        if bad.size == 0:
            return float(self.t[0])
        if bad[-1] == self.t.size - 1:
            return None
        return float(self.t[bad[-1] + 1])


class FixedPowerIteration:
    """One agent's power iteration with fixed gains, holding its state: the interface it shares
    with ``connectivity_auto.AutoPowerIteration`` (``state``, ``layout``, ``message_size``,
    ``consensus``, ``gains``, ``switches``, ``message``, ``step``, ``reconcile``, ``lambda2``),
    which the agent's connectivity task and :func:`simulate_connectivity` drive."""

    switches = 0

    def __init__(self, gains: ConnectivityGains, x0: float, readout: str = "4.12") -> None:
        self.pi = PowerIteration(gains, readout)
        self.state = self.pi.init(x0)
        self.message_size = self.pi.message_size

    @property
    def layout(self) -> list[tuple[str, int]]:
        return self.pi.layout

    @property
    def consensus(self) -> ConsensusEstimator:
        return self.pi.consensus

    @property
    def gains(self) -> ConnectivityGains:
        return self.pi.gains

    def message(self) -> FloatArray:
        return self.pi.message(self.state)

    def lambda2(self) -> float:
        return self.pi.lambda2(self.state)

    def reconcile(self, sender: int, entry: object) -> None:
        self.state = PowerState(self.state.x, self.pi.consensus.reconcile(self.state.est, sender, entry))

    def step(self, messages: object, weights: object, dt: float, *, degree: int | None = None,
             neighbor_degrees: object | None = None, neighbor_ids: Sequence[int] | None = None) -> None:
        self.state = self.pi.step(self.state, messages, weights, dt, degree=degree, neighbor_degrees=neighbor_degrees,
                                  neighbor_ids=neighbor_ids)


def simulate_connectivity(
    weights: object | Callable[[float], object],
    gains: ConnectivityGains | object,
    *,
    dt: float,
    t_end: float,
    loss: float = 0.0,
    seed: int = 0,
    x0: object | None = None,
    ledger: bool | None = None,
) -> ConnectivityRun:
    """Run one power iteration per node in synchronous rounds over the graph ``weights``.

    ``gains`` is a :class:`ConnectivityGains` (every agent a :class:`PowerIteration` with them) or
    a design with ``agent(x0)`` (``connectivity_auto.AutoDesign``: every agent makes its own).
    Every round each agent broadcasts its message; each directed copy is lost with probability
    ``loss`` (the receiver keeps the sender's last message it got, as the neighbour table does).
    Then every agent steps from what it holds. With ``ledger`` (default: when ``loss > 0``) the
    consensus keeps the edge ledger and reconciles with each received entry.

    Args:
        weights: ``n x n`` symmetric ``a_ij`` (or ``t -> n x n`` for a changing graph).
        x0: ``(n,)`` initial components (default: uniform on [-1, 1] from ``seed``).
    """
    if callable(weights):
        wfun = weights
    else:
        fixed = as_symmetric("weights", weights)

        def wfun(_t: float) -> object:
            return fixed

    a0 = as_symmetric("weights", wfun(0.0))
    n = a0.shape[0]
    if not 0.0 <= loss < 1.0:
        raise CoreValueError(f"loss: expected a probability in [0, 1), got {loss!r}")
    rng = np.random.default_rng(seed)
    x_init = np.asarray(rng.uniform(-1.0, 1.0, n) if x0 is None else as_array("x0", x0, shape=(n,)), dtype=np.float64)
    use_ledger = loss > 0.0 if ledger is None else ledger
    if isinstance(gains, ConnectivityGains):
        agents: list[Any] = [FixedPowerIteration(gains, float(v)) for v in x_init.tolist()]
    elif callable(getattr(gains, "agent", None)):
        agents = [gains.agent(float(v)) for v in x_init.tolist()]  # type: ignore[attr-defined]
    else:
        raise CoreValueError(f"gains: expected ConnectivityGains or a design with agent(x0), got {gains!r}")
    size = agents[0].message_size
    held: list[dict[int, FloatArray]] = [{} for _ in range(n)]  # receiver -> sender -> message
    steps = round(check_positive("t_end", t_end) / check_positive("dt", dt))
    t: FloatArray = np.arange(steps + 1, dtype=np.float64) * dt
    xs = np.zeros((steps + 1, n))
    zs = np.zeros((steps + 1, n, 2))
    est = np.full((steps + 1, n), np.nan)
    lam = np.zeros(steps + 1)
    ratio = np.full((steps + 1, n), np.nan)
    sent = got = 0
    diverged = None

    last: list[tuple[FloatArray, FloatArray, FloatArray, float]] = []  # (raw, a, L, lambda_2) of the last step

    def graph_at(s: int) -> tuple[FloatArray, FloatArray]:
        raw = np.asarray(wfun(float(t[s])), dtype=np.float64)
        if last and np.array_equal(raw, last[0][0]):  # the same graph as the step before (by value)
            _, a, lap, lam[s] = last[0]
            return a, lap
        a = as_symmetric("weights(t)", raw, n).copy()
        np.fill_diagonal(a, 0.0)
        lap = laplacian(a)
        lam[s] = float(np.linalg.eigvalsh(lap)[1])
        last[:] = [(raw.copy(), a, lap, float(lam[s]))]
        return a, lap

    for s in range(steps + 1):
        a, lap = graph_at(s)
        xs[s] = [ag.state.x for ag in agents]
        zs[s] = [ag.state.est.v[:2] for ag in agents]
        est[s] = [ag.lambda2() for ag in agents]
        if not (np.all(np.isfinite(xs[s])) and np.all(np.isfinite(zs[s]))
                and np.max(np.abs(xs[s])) < 1e6 and np.max(np.abs(zs[s])) < 1e12):
            diverged = float(t[s])
            xs[s:] = np.nan
            zs[s:] = np.nan
            est[s:] = np.nan
            for rest in range(s + 1, steps + 1):  # the truth goes on
                graph_at(rest)
            break
        lx = lap @ xs[s]
        ratio[s] = np.where(xs[s] != 0.0, lx / np.where(xs[s] != 0.0, xs[s], 1.0), np.nan)
        if s == steps:
            break
        msgs = [ag.message() for ag in agents]
        entries = [dict(ag.state.est.ledger) for ag in agents]  # what each sender's packet carries this round
        for i in range(n):
            for j in (int(v) for v in np.flatnonzero(a[i] > 0.0)):
                sent += 1
                if loss == 0.0 or rng.random() >= loss:
                    got += 1
                    held[i][j] = msgs[j]
                    if use_ledger and i in entries[j]:
                        agents[i].reconcile(j, entries[j][i])
            for gone in [j for j in held[i] if a[i, j] <= 0.0]:  # neighbours that left the graph
                del held[i][gone]
        deg = (a > 0.0).sum(axis=1).astype(np.float64)
        for i in range(n):
            ids = sorted(held[i])
            m = np.array([held[i][j] for j in ids]).reshape(len(ids), size)
            agents[i].step(m, a[i, ids], dt, degree=int(deg[i]), neighbor_degrees=deg[ids],
                           neighbor_ids=ids if use_ledger else None)
    return ConnectivityRun(t=t, x=xs, z=zs, estimates=est, ratio=ratio, lambda2=lam,
                           delivered=got / sent if sent else 1.0, diverged=diverged)


def network_map(gains: ConnectivityGains, weights: object, dt: float) -> Callable[[FloatArray], FloatArray]:
    """The synchronous lossless network update as a map on the stacked state ``[x, v1, v2, w1, w2]`` ``(5n,)``."""
    a = as_symmetric("weights", weights).copy()
    np.fill_diagonal(a, 0.0)
    n = a.shape[0]
    pi = PowerIteration(gains)
    deg = (a > 0.0).sum(axis=1)

    def f(s: FloatArray) -> FloatArray:
        st = s.reshape(5, n)
        states = [PowerState(float(st[0, i]), EstimatorState(w=st[3:5, i].copy(), v=st[1:3, i].copy()))
                  for i in range(n)]
        msgs = np.array([pi.message(q) for q in states])
        out = np.zeros((5, n))
        for i in range(n):
            ids = np.flatnonzero(a[i] > 0.0)
            q = pi.step(states[i], msgs[ids], a[i, ids], dt, degree=int(deg[i]),
                        neighbor_degrees=deg[ids].astype(np.float64))
            out[:, i] = [q.x, *q.est.v, *q.est.w]
        return out.ravel()

    return f


def fixed_point_guess(gains: ConnectivityGains, weights: object) -> FloatArray:
    """Theorem 4's fixed point (numpy's Fiedler vector scaled to its norm, ``z = [0, |x|^2 / n]``,
    ``w = 0``) as a stacked state of :func:`network_map`; exact in ``x`` and ``z``, while the PI
    integral states of the true fixed point differ from 0 (they carry ``gamma (alpha_i - z)``)."""
    lap = laplacian(weights)
    n = lap.shape[0]
    ev, vec = np.linalg.eigh(lap)
    x = vec[:, 1] * fixed_point_norm(gains, float(ev[1]), n)
    return np.concatenate([x, np.zeros(n), np.full(n, float(np.mean(x**2))), np.zeros(n), np.zeros(n)])


def fixed_point(gains: ConnectivityGains, weights: object, dt: float) -> FloatArray:
    """The fixed point of :func:`network_map` in the subspace ``sum(w) = 0``.

    ``x`` and ``z`` are Theorem 4's (:func:`fixed_point_guess`); the map is linear in the PI
    integral states ``w``, whose fixed values are solved for by least squares.
    """
    f = network_map(gains, weights, dt)
    s0 = fixed_point_guess(gains, weights)
    n = s0.size // 5
    eps = 1e-3
    # the consensus rows (v) are linear in w; with v held at the consensus value z the x rows
    # hold by Theorem 4, so w solves "v unchanged" (the x rows depend on w only through v)
    rows = slice(n, 3 * n)
    res0 = (f(s0) - s0)[rows]
    cols = []
    for c in range(3 * n, 5 * n):
        e = np.zeros(s0.size)
        e[c] = eps
        cols.append(((f(s0 + e) - (s0 + e))[rows] - res0) / eps)
    dw = np.linalg.lstsq(np.array(cols).T, -res0, rcond=None)[0]
    dw[: n] -= dw[: n].mean()
    dw[n:] -= dw[n:].mean()
    s = s0.copy()
    s[3 * n :] += dw
    return s


def spectral_radius(gains: ConnectivityGains, weights: object, dt: float) -> float:
    """Spectral radius of the synchronous network map's Jacobian at its fixed point.

    Below one: the discrete estimator is locally asymptotically stable at this rate, and
    the error shrinks by about this factor per step; above one it is unstable. The Jacobian is
    taken by central differences of the map itself (:func:`network_map`).
    """
    lam2 = float(np.linalg.eigvalsh(laplacian(weights))[1])
    if not gains.k3 > gains.k2 * lam2:  # no Fiedler fixed point at all (with (4.7) violated it exists, unstable)
        raise GainError(f"gains violate Theorem 4: k3 > k2 lambda_2 (4.8): {gains.k3:g} <= {gains.k2:g} x {lam2:g}; "
                        "there is no fixed point to linearise at")
    f = network_map(gains, weights, dt)
    s = fixed_point(gains, weights, dt)
    m = s.size
    jac = np.zeros((m, m))
    eps = 1e-6
    for c in range(m):
        e = np.zeros(m)
        e[c] = eps
        jac[:, c] = (f(s + e) - f(s - e)) / (2 * eps)
    # sum(w1) and sum(w2) are conserved (eigenvalue 1 twice, left eigenvectors e_w): the map
    # keeps the subspace sum(w) = 0 where the fixed point lies; its eigenvalues there decide
    n = m // 5
    ew = np.zeros((2, m))
    ew[0, 3 * n : 4 * n] = ew[1, 4 * n :] = 1.0
    q = np.linalg.svd(ew)[2][2:].T  # orthonormal basis of {s : e_w . s = 0}
    return float(np.max(np.abs(np.linalg.eigvals(q.T @ jac @ q))))
