"""Dynamic average-consensus estimators (thesis Ch. 2.2, 5.3-5.4), in discrete time.

Continuous-time models (per agent ``i``, vector input ``r_i``, weights ``a_ij = a_ji``):

* **P** (high-pass, 2.8-2.9 / 5.13-5.14)::

      w_i' = -gamma w_i - sum_j a_ij (x_i - x_j),      x_i = w_i + r_i

* **PI** (2.19-2.20 / 5.25-5.27)::

      v_i' = -gamma v_i - sum_j a_ij (v_i - v_j) + sum_j b_ij (w_i - w_j) + gamma r_i
      w_i' = -sum_j b_ij (v_i - v_j),                   y_i = v_i

  In matrix form ``[v; w]' = [[-gamma I - L_P, L_I], [-L_I, 0]] [v; w] + [gamma r; 0]``:
  the integral coupling is skew, which makes the pair stable (the thesis's 2.21 with
  symmetric ``L_I``).

Discretization (ours; the thesis gives only continuous time). An agent updates once per
period ``dt`` (its packet / control rate) from its own state and the last packet of every
current neighbour:

1. The forgetting term is integrated exactly: over one step the local ``-gamma`` dynamics
   with a held input give ``exp(-gamma dt)``; the same exact factor
   ``h = (1 - exp(-gamma dt)) / gamma`` (``h = dt`` for ``gamma = 0``) scales the
   coupling terms, so a fixed point of the discrete update is a fixed point of the ODE.
2. Every coupling term is an *edge flux* computed from the two ends' broadcast values,
   ``c_ij (x_i - x_j)``, with the same ``c_ij`` at both ends. Fluxes cancel in sums over
   agents, so on a symmetric graph the network averages evolve *exactly* as in continuous
   time at any rate: ``mean(w)`` of P decays by ``exp(-gamma dt)`` (is conserved for
   ``gamma = 0``), ``mean(v)`` of PI relaxes to ``mean(r)`` by ``exp(-gamma dt)``, and
   ``mean(w)`` of PI is conserved.
3. Edge gains are limited for stability: ``c_ij = min(h a_ij, cap_ij)`` with
   ``cap_ij = (1 + exp(-gamma dt)) / (2 (1 + max(d_i, d_j)))`` (``d`` = current neighbour
   counts, carried in packets). By Gershgorin the capped consensus matrix ``W`` then has
   ``0 <= lambda(W) < 1 + exp(-gamma dt)``, so ``exp(-gamma dt) I - W`` has spectral radius
   below one at any gains and rate (for ``gamma = 0`` this is the Metropolis bound). The
   integral coupling uses ``min(dt b_ij, cap_ij / 2)`` and ``min(h b_ij, cap_ij / 2)`` (see
   4 for the factor 1/2). The cap is
   inactive for the e-puck gain set at 2.5 Hz (``h a_ij = 0.092 < 0.125``); it engages for
   the thesis's stiff simulation gains (``a0 = 20``) at any rate below about
   ``a0 (1 + d_max)`` Hz, where a sampled-data estimator cannot realise the continuous gain.
   PI and P(gamma = 0) still reach the exact steady state then (their fixed points do not
   depend on the gains); P(gamma > 0) has a larger steady-state error than in continuous
   time, ``gamma / (gamma + eps_eff)`` with ``eps_eff`` set by the cap.
4. The PI integral coupling is skew (an undamped rotation in every mode), which explicit
   steps amplify; the damping ``a`` and ``gamma`` must outweigh it. Per Laplacian mode the
   step is stable iff ``beta^2 < alpha + 1 - exp(-gamma dt)`` (``alpha``, ``beta`` the
   mode's eigenvalues of the capped ``a`` and ``b`` gain matrices). For the usual choice
   ``b_ij = rho a_ij`` on one graph this holds for every rate when ``rho <= 0.7`` (both
   thesis gain sets have ``rho = b0 / a0 <= 0.13``); the tests check it on random graphs.
   Larger ``rho`` needs ``dt < (a lambda + gamma) / (b lambda)^2``.

Neighbours can appear and disappear between steps: a step only sums over the neighbours
given to it. Weights may change every step.

Asynchronous exchange: the edge ledger (ours). Point 2 needs both ends of an edge to compute
its flux from the same values at the same time. Agents that run on their own clocks, lose
packets and hear each other with a delay compute ``c_ij (x_i - x_j)`` and ``c_ji (x_j - x_i)``
from different packets, the two no longer cancel, and the sums the estimator relies on drift:
with P(gamma = 0) the bias is permanent (an 81 % goal error in a multi-process run of the
thesis's Fig 5.2 that a synchronous run ends at 0). The fix keeps, per neighbour ``j``, the
cumulative outflow ``L_ij`` of the state over that edge (decaying like the state); the state
is this agent's own part minus ``sum_j L_ij``. Agents broadcast their entries for their
current neighbours, and on receipt an agent *splits the difference*,
``L_ij <- (L_ij - L_ji) / 2``, moving its state by the change (:meth:`ConsensusEstimator.reconcile`).
The own parts are never touched, and ``L_ij + L_ji`` halves at every received packet instead
of accumulating, so the network sums are kept up to the flux of the last packet interval and
errors vanish as the estimates agree. With a synchronous, lossless exchange ``L_ij = -L_ji``
already and reconciling changes nothing: it is the estimator above, repaired for asynchrony.
A neighbour that falls silent keeps its entry (frozen, forgetting with gamma): the state
keeps what flowed over that edge, as the continuous model does when an agent leaves (the
thesis's Fig 5.2 behaviour of P(gamma = 0)); if it comes back, reconciling resumes.

Array convention: an agent's input, output and each state block are length-``d``
vectors; neighbour messages are ``k x s`` arrays (one row per neighbour).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import numpy.typing as npt

from swarm_common.validate import (
    CoreValueError,
    as_array,
    as_symmetric,
    check_nonnegative,
    check_positive,
)

__all__ = [
    "ConsensusEstimator",
    "EstimatorState",
    "NetworkRun",
    "consensus_eigenvalues",
    "consensus_radius",
    "delay_scale",
    "exact_factors",
    "simulate_network",
    "stability_cap",
]

FloatArray = npt.NDArray[np.float64]
Kind = Literal["P", "PI"]


def exact_factors(gamma: float, dt: float) -> tuple[float, float]:
    """``(exp(-gamma dt), h)`` with ``h = (1 - exp(-gamma dt)) / gamma`` (``dt`` if gamma = 0).

    ``h`` is the step length that integrates ``x' = -gamma x + u`` exactly for a held ``u``.
    """
    decay = math.exp(-gamma * dt)
    h = dt if gamma * dt < 1e-12 else -math.expm1(-gamma * dt) / gamma
    return decay, h


def consensus_eigenvalues(gamma: float, kp: float, ki: float, dt: float, modes: object) -> npt.NDArray[np.complex128]:
    """Eigenvalues of one synchronous step of the discrete PI consensus (uncapped, ``a_ij = kp``,
    ``b_ij = ki`` on every edge) on a graph with Laplacian eigenvalues ``modes`` (unweighted, the
    consensus's edges; zero excluded): two per mode, ``(len(modes), 2)``.

    A Laplacian mode ``lambda`` of ``(v, w)`` steps by ``[[d - h kp lambda, h ki lambda],
    [-dt ki lambda, 1]]`` with ``d = exp(-gamma dt)``, ``h = (1 - d) / gamma``.
    """
    d, h = math.exp(-gamma * dt), -math.expm1(-gamma * dt) / gamma
    lams = np.asarray(modes, dtype=np.float64).ravel()
    out = np.zeros((lams.size, 2), dtype=np.complex128)
    for k, lam in enumerate(lams):
        out[k] = np.linalg.eigvals(np.array([[d - h * kp * lam, h * ki * lam], [-dt * ki * lam, 1.0]]))
    return out


def consensus_radius(gamma: float, kp: float, ki: float, dt: float, modes: object) -> float:
    """Per-step contraction of the discrete PI consensus: the largest modulus of
    :func:`consensus_eigenvalues` and of the network mean's relaxation ``exp(-gamma dt)``."""
    ev = consensus_eigenvalues(gamma, kp, ki, dt, modes)
    return max(math.exp(-gamma * dt), float(np.max(np.abs(ev))) if ev.size else 0.0)


def delay_scale(a: float, lambda_hi: float, delay: float, phase_margin: float = math.pi / 4,
                quantum: float = 1.25) -> float:
    """The factor (<= 1) on a consensus's edge gains ``a`` for messages ``delay`` seconds old.

    Delayed consensus ``x' = -a L x(t - tau)`` is stable if and only if
    ``tau < pi / (2 a lambda_max(L))`` (Olfati-Saber and Murray 2004, Theorem 10; the thesis's
    Ch. 3 quotes it). Per Laplacian mode its loop ``a lambda exp(-s tau) / s`` crosses over at
    ``a lambda`` with phase margin ``pi / 2 - a lambda tau``: at the boundary none is left, and
    the sampled, lossy, PI loop of the agents rings there (the disagreement the formation then
    acts on). With ``lambda_hi >= lambda_max`` (``graph.local_lambda_max_bound``, from the
    neighbours' degrees and peers) the factor ``min(1, (pi / 2 - phase_margin) / (a lambda_hi
    tau))`` keeps ``phase_margin`` on every mode (45 degrees: half the gain the boundary allows).
    It is rounded down to a power of ``1 / quantum`` so that agents whose measured delays differ a
    little still use the same gains (the edge fluxes stay symmetric). ``delay`` <= 0 or
    ``a lambda_hi`` = 0 give 1.
    """
    if not 0.0 <= phase_margin < math.pi / 2:
        raise CoreValueError(f"phase_margin: expected a value in [0, pi / 2) rad, got {phase_margin!r}")
    if not (delay > 0.0 and a * lambda_hi > 0.0):
        return 1.0
    raw = (math.pi / 2.0 - phase_margin) / (a * lambda_hi * delay)
    if raw >= 1.0:
        return 1.0
    return float(quantum ** math.floor(math.log(raw) / math.log(quantum)))


def stability_cap(degree: int, neighbor_degrees: FloatArray, decay: float) -> FloatArray:
    """Per-edge gain cap ``(1 + decay) / (2 (1 + max(d_i, d_j)))`` (shape ``(k,)``).

    ``decay = exp(-gamma dt)``; for ``decay = 1`` this is the Metropolis weight.
    """
    return (1.0 + decay) / (2.0 * (1.0 + np.maximum(float(degree), neighbor_degrees)))


@dataclass
class EstimatorState:
    """Internal state of one agent's estimator.

    Attributes:
        w: P: the high-pass state ``w_i``; PI: the integral state ``w_i``. Shape ``(d,)``.
        v: PI only: the proportional state ``v_i`` (= the output). Shape ``(d,)``; empty for P.
        limited_edges: number of edges whose gain the stability cap reduced at the last step.
        ledger: per neighbour id ``j``, the cumulative outflow ``L_ij`` of the state over the edge
            to ``j`` (shape ``(message_size,)``, forgetting like the state); see
            :meth:`ConsensusEstimator.reconcile`.
    """

    w: FloatArray
    v: FloatArray = field(default_factory=lambda: np.zeros(0))
    limited_edges: int = 0
    ledger: dict[int, FloatArray] = field(default_factory=dict)


@dataclass(frozen=True)
class ConsensusEstimator:
    """One agent's P or PI dynamic average-consensus estimator.

    Attributes:
        kind: ``"P"`` or ``"PI"``.
        gamma: forgetting factor (1/s), >= 0 for P, > 0 for PI.
        dim: length ``d`` of the input vector.
        cap: apply the stability cap to edge gains (see module docstring).
    """

    kind: Kind
    gamma: float
    dim: int
    cap: bool = True

    def __post_init__(self) -> None:
        if self.kind not in ("P", "PI"):
            raise CoreValueError(f"kind: expected 'P' or 'PI', got {self.kind!r}")
        if self.kind == "PI":
            check_positive("gamma", self.gamma)
        else:
            check_nonnegative("gamma", self.gamma)
        if not isinstance(self.dim, int) or self.dim < 1:
            raise CoreValueError(f"dim: expected an integer >= 1, got {self.dim!r}")

    # -- layout -------------------------------------------------------------------------
    @property
    def message_size(self) -> int:
        """Length of the broadcast vector: ``d`` for P (``x_i``), ``2d`` for PI (``[v_i, w_i]``)."""
        return self.dim if self.kind == "P" else 2 * self.dim

    @property
    def layout(self) -> list[tuple[str, int]]:
        """Named blocks of the broadcast vector, for packing into radio packets."""
        return [("x", self.dim)] if self.kind == "P" else [("v", self.dim), ("w", self.dim)]

    # -- state ----------------------------------------------------------------------------
    def init(
        self, r: object | None = None, *, w0: object | None = None, v0: object | None = None
    ) -> EstimatorState:
        """A fresh state.

        Args:
            r: current input ``(d,)``; PI starts with ``v = r`` when ``v0`` is not given.
            w0: initial ``w`` (default zeros: the correct initialisation of P).
            v0: PI only, initial ``v``.
        """
        d = self.dim
        w = np.zeros(d) if w0 is None else as_array("w0", w0, shape=(d,)).copy()
        if self.kind == "P":
            return EstimatorState(w=w)
        if v0 is not None:
            v = as_array("v0", v0, shape=(d,)).copy()
        elif r is not None:
            v = as_array("r", r, shape=(d,)).copy()
        else:
            v = np.zeros(d)
        return EstimatorState(w=w, v=v)

    def output(self, state: EstimatorState, r: object) -> FloatArray:
        """The agent's estimate ``y_i`` of the network average of the inputs, shape ``(d,)``."""
        if self.kind == "P":
            return state.w + as_array("r", r, shape=(self.dim,))
        return state.v.copy()

    def message(self, state: EstimatorState, r: object) -> FloatArray:
        """The vector this agent broadcasts, shape ``(message_size,)``."""
        if self.kind == "P":
            return state.w + as_array("r", r, shape=(self.dim,))
        return np.concatenate([state.v, state.w])

    # -- update ---------------------------------------------------------------------------
    def step(
        self,
        state: EstimatorState,
        r: object,
        neighbor_messages: object,
        a: object,
        dt: float,
        *,
        b: object | None = None,
        degree: int | None = None,
        neighbor_degrees: object | None = None,
        neighbor_ids: object | None = None,
    ) -> EstimatorState:
        """Advance one agent by ``dt`` seconds.

        Args:
            state: this agent's current state (not modified).
            r: this agent's input ``(d,)`` over the step (held).
            neighbor_messages: ``(k, message_size)`` last messages of the ``k`` current neighbours.
            a: ``(k,)`` proportional weights ``a_ij`` (1/s), >= 0.
            dt: step length (s), > 0.
            b: PI only: ``(k,)`` integral weights ``b_ij`` (1/s), >= 0.
            degree: this agent's neighbour count for the cap (default ``k``).
            neighbor_degrees: ``(k,)`` the neighbours' neighbour counts (default ``k`` each).
            neighbor_ids: ``(k,)`` distinct integer ids of the neighbours: keep the edge ledger
                (see :meth:`reconcile`). Without ids the ledger is left as it is.

        Returns:
            The new state.
        """
        d = self.dim
        r_arr = as_array("r", r, shape=(d,))
        msgs = as_array("neighbor_messages", neighbor_messages)
        if msgs.size == 0:
            msgs = np.zeros((0, self.message_size))
        elif msgs.ndim != 2:
            raise CoreValueError(f"neighbor_messages: expected 2 dimensions, got shape {msgs.shape}")
        k = msgs.shape[0]
        if msgs.shape[1] != self.message_size:
            raise CoreValueError(
                f"neighbor_messages: expected shape ({k}, {self.message_size}), got {msgs.shape}"
            )
        step = check_positive("dt", dt)
        ids = None if neighbor_ids is None else self._ids(neighbor_ids, k)
        decay, h, dec = self._factors(step)
        out, limited = self._edge_outflows(state, r_arr, msgs, a, b, step, degree, neighbor_degrees, decay, h)
        if self.kind == "PI":
            new = np.concatenate([state.v * decay + (1.0 - decay) * r_arr, state.w])
        else:
            new = state.w * decay
        if k:
            new -= out.sum(axis=0)
        if ids is None:  # the ledger is left as it is (shared: no state's ledger is changed in place)
            return self._from_flat(new, limited, state.ledger)
        ledger = {j: dec * entry for j, entry in state.ledger.items()}  # entries forget like the state
        for row, j in enumerate(ids):
            if j in ledger:
                ledger[j] += out[row]
            else:
                ledger[j] = out[row].copy()
        return self._from_flat(new, limited, ledger)

    # -- pairwise-consistent exchange (the edge ledger) ----------------------------------
    def ledger_entries(self, state: EstimatorState, ids: object) -> FloatArray:
        """This agent's ledger entries ``L_ij`` for the neighbours ``ids``, shape ``(k, message_size)``.

        An unknown id gets a zero entry.
        """
        idx = [int(j) for j in np.asarray(ids, dtype=np.int64).ravel()]
        rows = [state.ledger.get(j, np.zeros(self.message_size)) for j in idx]
        return np.array(rows).reshape(len(idx), self.message_size)

    def reconcile(self, state: EstimatorState, sender: int, their_entry: object) -> EstimatorState:
        """Split the difference with a neighbour's view of our common edge.

        ``their_entry`` is the sender's ledger entry ``L_ji`` for this agent, as last received.
        The entry becomes ``(L_ij - L_ji) / 2`` and the state moves by the change, so this
        agent's own part ``S_i + sum_j L_ij`` is untouched and ``L_ij + L_ji`` halves at every
        received packet. The received entry is used as it is, not aged: where the edge carries
        a steady flow (PI at equilibrium, P with gamma > 0) the sender's entry has stopped
        changing, and ageing it by the forgetting alone (without the inflow it kept getting)
        would bias every reconciliation.
        """
        theirs = as_array("their_entry", their_entry, shape=(self.message_size,))  # finite, or an error
        mine = state.ledger.get(int(sender), np.zeros(self.message_size))
        agreed = 0.5 * (mine - theirs)
        ledger = dict(state.ledger)
        ledger[int(sender)] = agreed
        return self._from_flat(self._flat(state) - (agreed - mine), state.limited_edges, ledger)

    # -- internals ------------------------------------------------------------------------
    def _edge_outflows(
        self,
        state: EstimatorState,
        r_arr: FloatArray,
        msgs: FloatArray,
        a: object,
        b: object | None,
        step: float,
        degree: int | None,
        neighbor_degrees: object | None,
        decay: float,
        h: float,
    ) -> tuple[FloatArray, int]:
        """Per-edge outflows ``E_ij`` (``(k, message_size)``) over one step, and the capped-edge count.

        The state moves by ``-sum_j E_ij``; ``E_ij = -E_ji`` when both ends use the same values.
        """
        d = self.dim
        k = msgs.shape[0]
        a_arr = self._weights("a", a, k)
        deg = k if degree is None else int(degree)
        if deg < 0:
            raise CoreValueError(f"degree: expected >= 0, got {degree!r}")
        nd = (
            np.full(k, float(k))
            if neighbor_degrees is None
            else as_array("neighbor_degrees", neighbor_degrees, shape=(k,))
        )
        ha = h * a_arr
        if self.cap:
            cap = stability_cap(deg, nd, decay)
            ca = np.minimum(ha, cap)
            limited = int(np.count_nonzero(ha > cap))
        else:
            cap, ca, limited = None, ha, 0
        if self.kind == "P":
            return ca[:, None] * ((state.w + r_arr) - msgs), limited
        if b is None:
            raise CoreValueError("b: the PI estimator needs integral weights b (shape (k,)), got None")
        b_arr = self._weights("b", b, k)
        hb, sb = h * b_arr, step * b_arr
        if cap is not None:
            half = 0.5 * cap
            hb = np.minimum(hb, half)
            limited += int(np.count_nonzero(sb > half))
            sb = np.minimum(sb, half)
        dv = state.v - msgs[:, :d]
        out = np.empty((k, 2 * d))
        np.multiply(sb[:, None], dv, out=out[:, d:])
        out[:, :d] = ca[:, None] * dv - hb[:, None] * (state.w - msgs[:, d:])
        return out, limited

    def _factors(self, step: float) -> tuple[float, float, FloatArray]:
        """``exact_factors(gamma, step)`` and the per-element forgetting of the flat state, kept
        for the last step length (agents step with one ``dt``)."""
        cached: tuple[float, tuple[float, float, FloatArray]] | None = self.__dict__.get("_factor_cache")
        if cached is not None and cached[0] == step:
            return cached[1]
        decay, h = exact_factors(self.gamma, step)
        value = (decay, h, self._block_decay(decay))
        value[2].setflags(write=False)
        object.__setattr__(self, "_factor_cache", (step, value))
        return value

    def _block_decay(self, decay: float) -> FloatArray:
        """Per-element forgetting of the state blocks: P ``w`` and PI ``v`` forget, PI ``w`` does not."""
        if self.kind == "P":
            return np.full(self.dim, decay)
        out = np.ones(2 * self.dim)
        out[: self.dim] = decay
        return out

    def _flat(self, state: EstimatorState) -> FloatArray:
        return state.w.copy() if self.kind == "P" else np.concatenate([state.v, state.w])

    def _from_flat(self, flat: FloatArray, limited: int, ledger: dict[int, FloatArray]) -> EstimatorState:
        if self.kind == "P":
            return EstimatorState(w=flat, limited_edges=limited, ledger=ledger)
        return EstimatorState(w=flat[self.dim :].copy(), v=flat[: self.dim].copy(), limited_edges=limited,
                              ledger=ledger)

    @staticmethod
    def _ids(value: object, k: int) -> list[int]:
        arr = np.asarray(value)
        if arr.shape != (k,) or (k and arr.dtype.kind not in "iu"):
            raise CoreValueError(f"neighbor_ids: expected {k} integer ids, got {value!r}")
        ids: list[int] = arr.tolist()
        if len(set(ids)) != k:
            raise CoreValueError(f"neighbor_ids: expected distinct ids, got {ids}")
        return ids

    @staticmethod
    def _weights(name: str, value: object, k: int) -> FloatArray:
        arr = as_array(name, value, shape=(k,)) if k else np.zeros(0)
        if k and np.minimum.reduce(arr) < 0.0:
            raise CoreValueError(f"{name}: expected weights >= 0, got {arr!r}")
        return arr


@dataclass(frozen=True)
class NetworkRun:
    """Result of :func:`simulate_network`.

    Attributes:
        t: ``(T,)`` sample times (s), the first is 0.
        y: ``(T, n, d)`` every agent's output at those times (NaN for inactive agents).
        r: ``(T, n, d)`` the inputs used.
        active: ``(T, n)`` which agents took part.
        limited_edges: ``(T,)`` number of capped edge gains summed over agents at each step.
    """

    t: FloatArray
    y: FloatArray
    r: FloatArray
    active: npt.NDArray[np.bool_]
    limited_edges: npt.NDArray[np.int64]


Signal = Callable[[float], object]


def simulate_network(
    estimator: ConsensusEstimator,
    *,
    n: int,
    inputs: Signal,
    a_weights: Signal,
    dt: float,
    t_end: float,
    b_weights: Signal | None = None,
    active: Signal | None = None,
    w0: object | None = None,
    v0: object | None = None,
) -> NetworkRun:
    """Run ``n`` copies of one estimator in lock step, as if every packet arrived each step.

    Each agent updates from its own state and its neighbours' messages of the previous
    step (a synchronous round). This is the vectorised network form of
    :meth:`ConsensusEstimator.step` (the tests check that the two agree); an agent process
    does the same step with the packets it actually received.

    Args:
        estimator: the per-agent estimator (all agents share it).
        n: number of agents.
        inputs: ``t -> (n, d)`` inputs.
        a_weights: ``t -> (n, n)`` symmetric proportional weights (1/s); edges are nonzeros.
        dt: step (s).
        t_end: duration (s).
        b_weights: PI only: ``t -> (n, n)`` integral weights (1/s).
        active: ``t -> (n,)`` bools; an inactive agent neither talks nor updates.
        w0: ``(n, d)`` initial ``w`` (default zeros).
        v0: ``(n, d)`` initial PI ``v`` (default: the inputs at t = 0).
    """
    d = estimator.dim
    step = check_positive("dt", dt)
    steps = round(check_positive("t_end", t_end) / step)
    if estimator.kind == "PI" and b_weights is None:
        raise CoreValueError("b_weights: the PI estimator needs integral weights, got None")
    r0 = as_array("inputs(0)", inputs(0.0), shape=(n, d))
    w = np.zeros((n, d)) if w0 is None else as_array("w0", w0, shape=(n, d)).copy()
    v = r0.copy() if v0 is None else as_array("v0", v0, shape=(n, d)).copy()
    decay, h = exact_factors(estimator.gamma, step)
    ts: FloatArray = np.arange(steps + 1, dtype=np.float64) * step
    ys = np.full((steps + 1, n, d), np.nan)
    rs = np.zeros((steps + 1, n, d))
    acts = np.zeros((steps + 1, n), dtype=bool)
    lim = np.zeros(steps + 1, dtype=np.int64)
    # the edge gains of the last step, rebuilt only when the weights or the membership change
    # (compared by value: a signal may return a new array with the same entries every step)
    seen: tuple[FloatArray, FloatArray, npt.NDArray[np.bool_]] | None = None
    no_b: FloatArray = np.zeros(0)  # the P estimator's (absent) integral weights
    la = lbh = lbd = np.zeros((n, n))
    n_lim = 0
    all_on = np.ones(n, dtype=bool)
    for s in range(steps + 1):
        t = float(ts[s])
        r_t = as_array("inputs(t)", inputs(t), shape=(n, d))
        act = all_on if active is None else np.asarray(active(t), dtype=bool)
        rs[s], acts[s] = r_t, act
        ys[s, act] = (w + r_t)[act] if estimator.kind == "P" else v[act]
        if s == steps:
            break
        a_raw = np.asarray(a_weights(t), dtype=np.float64)
        b_raw = no_b if b_weights is None else np.asarray(b_weights(t), dtype=np.float64)
        if seen is None or not (np.array_equal(act, seen[2]) and np.array_equal(a_raw, seen[0])
                                and np.array_equal(b_raw, seen[1])):
            seen = (a_raw.copy(), b_raw.copy(), act.copy())
            a_t = as_symmetric("a_weights(t)", a_raw, n)
            b_t = np.zeros((n, n)) if b_weights is None else as_symmetric("b_weights(t)", b_raw, n)
            if np.any(a_t < 0.0) or np.any(b_t < 0.0):
                raise CoreValueError("a_weights/b_weights: expected weights >= 0, got a negative entry")
            link = ((a_t != 0.0) | (b_t != 0.0)) & act[:, None] & act[None, :]
            np.fill_diagonal(link, False)
            deg = link.sum(axis=1).astype(np.float64)
            if estimator.cap:
                cap = (1.0 + decay) / (2.0 * (1.0 + np.maximum(deg[:, None], deg[None, :])))
            else:
                cap = np.full((n, n), np.inf)
            la = _lap(np.where(link, np.minimum(h * a_t, cap), 0.0))
            lbh = _lap(np.where(link, np.minimum(h * b_t, 0.5 * cap), 0.0))
            lbd = _lap(np.where(link, np.minimum(step * b_t, 0.5 * cap), 0.0))
            n_lim = int(np.count_nonzero(link & (h * a_t > cap)))
            if estimator.kind == "PI":
                n_lim += int(np.count_nonzero(link & (step * b_t > 0.5 * cap)))
        lim[s] = n_lim
        frozen = ~act[:, None]  # an inactive agent keeps its state
        if estimator.kind == "P":
            w_new = decay * w - la @ (w + r_t)
            w = np.where(frozen, w, w_new)
        else:
            v_new = decay * v + (1.0 - decay) * r_t - la @ v + lbh @ w
            w_new = w - lbd @ v
            v, w = np.where(frozen, v, v_new), np.where(frozen, w, w_new)
    return NetworkRun(t=ts, y=ys, r=rs, active=acts, limited_edges=lim)


def _lap(c: FloatArray) -> FloatArray:
    return np.diag(c.sum(axis=1)) - c
