"""Connectivity metrics of a run from recorded arrays (thesis Ch. 4; ROS-free, numpy only).

Inputs (times in seconds on one clock, non-decreasing):

* ``GroundTruth`` (``core.metrics``): the true poses.
* ``RadioStates``: the radio model in effect (``/radio/state``): from each state's time on,
  until the next; before the first state, the first one (the radio's start-up model).
* ``BlockSeries``: one named block of the agents' estimates (``/epuck_<k>/estimate``'s
  ``layout_names`` / ``layout_sizes`` / ``data``), e.g. ``lambda2`` (one value per estimate:
  the agent's lambda_2 read-out (4.12)) or ``lambda2_ratio`` ((4.11), may be NaN).
* ``ConnectivityConfig``: the Gaussian weights' radius ``r`` (m) and ``epsilon``, the ``floor``
  the true lambda_2 must stay above and the relative ``tolerance`` of an estimate.

The true graph at a ground-truth sample (``true_connectivity``) is the one the agents' task
builds, over the *active* robots: at their controlled points (``core.metrics.reference_points``:
``h`` ahead of the axle for e-pucks, the centres for point robots, ``h = 0``) the Gaussian
weights ``a_ij = exp(-d_ij^2 / (2 sigma^2))`` for ``d_ij <= r``, 0 beyond, with
``exp(-r^2 / (2 sigma^2)) = epsilon`` (``swarm_agent_pkg.core.graph.gaussian_weights``), and an
edge only while the radio links the two robots: the distance of their *centres* (the radio
gates on centres, ``radio_node``) within the range in effect (``graph.radius_graph``). For
point robots this is the radius ``min(r, range)``; for e-pucks the two gates differ by at most
``2 h`` at the edge of the range. lambda_2 is the Laplacian's second smallest eigenvalue
(``graph.spectrum``, 0 when disconnected); the graph is disconnected when that is <= 1e-9
relative to lambda_max or a breadth-first search finds it split (``graph.is_connected``).
With fewer than two active robots there is no graph: lambda_2 is NaN, and the sample counts
neither as disconnected nor as above the floor.

An agent's estimate at time ``t`` is compared with the true lambda_2 of the last ground-truth
sample at or before ``t`` (sample and hold, as ``core.metrics.estimate_spread`` does; at the
simulator's 10 Hz ground truth the truth used is at most 0.1 s old). Only estimates made while
the agent's robot is active in that sample are compared (a switched-off robot's agent may keep
running); an agent whose id is not in the ground truth is compared throughout. The relative
error is ``|lambda2_i - lambda2| / lambda2`` (undefined, NaN, where the true lambda_2 is 0).

Times over the run are sample and hold: each ground-truth sample stands until the next, so the
fraction of time above the floor is over ``[first sample, last sample]``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
import numpy.typing as npt

from swarm_agent_pkg.core import graph
from swarm_common.validate import as_array, check_positive
from swarm_sim_pkg.core.metrics import (
    GroundTruth,
    MetricsError,
    check_times,
    json_ready,
    reference_points,
    settle_time,
)

__all__ = [
    "BLOCK_LAMBDA2",
    "BLOCK_RATIO",
    "DEFAULT_EPSILON",
    "DEFAULT_TOLERANCE",
    "BlockSeries",
    "ConnectivityConfig",
    "RadioStates",
    "TrueConnectivity",
    "agent_summary",
    "connectivity_summary",
    "disconnected_intervals",
    "held_truth_index",
    "true_connectivity",
]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

BLOCK_LAMBDA2 = "lambda2"
"""The estimate block of an agent's lambda_2 read-out (4.12), one value."""
BLOCK_RATIO = "lambda2_ratio"
"""The estimate block of the (4.11) read-out, one value (NaN where undefined)."""
DEFAULT_EPSILON = 0.01
"""The Gaussian weight at the radius when none is given (the scenarios' default)."""
DEFAULT_TOLERANCE = 0.05
"""An estimate within 5 % of the true lambda_2 counts as within tolerance."""
TRUTH_AT_ESTIMATE = "last ground-truth sample at or before the estimate's time"
"""How an estimate is matched with the true lambda_2 (module docstring)."""


@dataclass(frozen=True, eq=False)
class RadioStates:
    """The radio model in effect over time (``/radio/state``), one entry per state message.

    Attributes:
        t: times the states took effect (s), ``(S,)``, non-decreasing, ``S >= 1``.
        range_m: communication range (m), ``(S,)``, > 0; ``inf`` for all-to-all.
        loss_prob: loss probability of a copy, ``(S,)``, in ``[0, 1]``.
        latency_s: fixed delay (s), ``(S,)``, >= 0.
        jitter_s: jitter scale (s), ``(S,)``, >= 0.
    """

    t: FloatArray
    range_m: FloatArray
    loss_prob: FloatArray
    latency_s: FloatArray
    jitter_s: FloatArray

    def __post_init__(self) -> None:
        t = check_times("t", self.t)
        if t.size == 0:
            raise MetricsError("t: expected at least one radio state, got none")
        n = t.shape[0]
        r = as_array("range_m", self.range_m, shape=(n,), finite=False)
        if np.any(np.isnan(r)) or np.any(r <= 0.0):
            raise MetricsError(f"range_m: expected ranges > 0 (inf for all-to-all), got {r.tolist()}")
        loss = as_array("loss_prob", self.loss_prob, shape=(n,))
        if np.any((loss < 0.0) | (loss > 1.0)):
            raise MetricsError(f"loss_prob: expected probabilities in [0, 1], got {loss.tolist()}")
        vals = {"latency_s": as_array("latency_s", self.latency_s, shape=(n,)),
                "jitter_s": as_array("jitter_s", self.jitter_s, shape=(n,))}
        for name, v in vals.items():
            if np.any(v < 0.0):
                raise MetricsError(f"{name}: expected values >= 0, got {v.tolist()}")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "range_m", r)
        object.__setattr__(self, "loss_prob", loss)
        for name, v in vals.items():
            object.__setattr__(self, name, v)

    def index_at(self, times: npt.ArrayLike) -> IntArray:
        """Index of the state in effect at each time: the last at or before it, the first before any."""
        tv = as_array("times", times, ndim=1)
        idx: IntArray = np.clip(np.searchsorted(self.t, tv, side="right") - 1, 0, None).astype(np.int64)
        return idx

    def range_at(self, times: npt.ArrayLike) -> FloatArray:
        """The range in effect (m) at each time, ``(K,)`` (``inf``: all-to-all)."""
        out: FloatArray = self.range_m[self.index_at(times)]
        return out

    def as_records(self) -> list[dict[str, float]]:
        """One ``{t, range_m, loss_prob, latency_s, jitter_s}`` per state (plain floats)."""
        return [{"t": float(self.t[k]), "range_m": float(self.range_m[k]), "loss_prob": float(self.loss_prob[k]),
                 "latency_s": float(self.latency_s[k]), "jitter_s": float(self.jitter_s[k])}
                for k in range(self.t.shape[0])]


@dataclass(frozen=True, eq=False)
class BlockSeries:
    """One named estimate block of every agent over time.

    Attributes:
        t: estimate times (s), ``(E,)``, non-decreasing.
        ids: agent (robot) id of each estimate, ``(E,)``.
        values: ``E x n`` (the block's ``n`` values; NaN allowed).
    """

    t: FloatArray
    ids: IntArray
    values: FloatArray

    def __post_init__(self) -> None:
        t = check_times("t", self.t)
        ids = np.asarray(self.ids)
        if ids.shape != t.shape or (ids.size and not np.issubdtype(ids.dtype, np.integer)):
            raise MetricsError(f"ids: expected {t.shape[0]} integers, got {ids.dtype} {ids.shape}")
        vals = as_array("values", self.values, ndim=2, finite=False)
        if vals.shape[0] != t.shape[0]:
            raise MetricsError(f"values: expected {t.shape[0]} rows, got shape {vals.shape}")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "ids", ids.astype(np.int64))
        object.__setattr__(self, "values", vals)

    @property
    def agents(self) -> list[int]:
        """The agent ids, ascending."""
        return [int(a) for a in np.unique(self.ids)]

    def of(self, agent: int) -> tuple[FloatArray, FloatArray]:
        """``(t, values)`` of one agent's estimates (``(m,)``, ``m x n``)."""
        sel = self.ids == int(agent)
        return self.t[sel], self.values[sel]


@dataclass(frozen=True)
class ConnectivityConfig:
    """What the true graph and the metrics are computed with.

    Attributes:
        radius: the Gaussian weights' radius r (m), > 0 and finite.
        epsilon: the weight at the radius, in (0, 1).
        floor: the true lambda_2 the run must stay above, >= 0.
        tolerance: relative error of an estimate counted as within, > 0.
    """

    radius: float
    epsilon: float = DEFAULT_EPSILON
    floor: float = 0.0
    tolerance: float = DEFAULT_TOLERANCE

    def __post_init__(self) -> None:
        checks = (("radius", "a finite radius (m) > 0", 0.0, False, math.inf),
                  ("epsilon", "0 < epsilon < 1", 0.0, False, 1.0),
                  ("floor", "a finite lambda_2 >= 0", 0.0, True, math.inf),
                  ("tolerance", "a finite relative error > 0", 0.0, False, math.inf))
        for name, what, lo, closed, hi in checks:
            value = getattr(self, name)
            number = not isinstance(value, bool) and isinstance(value, int | float) and math.isfinite(value)
            if not number or not ((value >= lo) if closed else (value > lo)) or not value < hi:
                raise MetricsError(f"{name}: expected {what}, got {value!r}")
            object.__setattr__(self, name, float(value))

    @property
    def sigma(self) -> float:
        """sigma of the weights (m): ``exp(-r^2 / (2 sigma^2)) = epsilon``."""
        return graph.gaussian_sigma(self.radius, self.epsilon)


@dataclass(frozen=True, eq=False)
class TrueConnectivity:
    """The true graph's connectivity at every ground-truth sample.

    Attributes:
        t: sample times (s), ``(K,)``.
        lambda2: true lambda_2, ``(K,)``; 0 when disconnected, NaN with fewer than two active robots.
        connected: ``(K,)`` bool; True with fewer than two active robots.
        n_active: active robots, ``(K,)``.
        range_m: the radio range in effect (m), ``(K,)`` (``inf``: all-to-all or no radio states).
    """

    t: FloatArray
    lambda2: FloatArray
    connected: BoolArray
    n_active: IntArray
    range_m: FloatArray

    def at(self, times: npt.ArrayLike) -> FloatArray:
        """The true lambda_2 held at each time (``held_truth_index``), NaN before the first sample."""
        idx = held_truth_index(self.t, times)
        out = np.full(idx.shape[0], math.nan)
        ok = idx >= 0
        out[ok] = self.lambda2[idx[ok]]
        return out


def held_truth_index(t_truth: npt.ArrayLike, times: npt.ArrayLike) -> IntArray:
    """Index of the last ground-truth sample at or before each time, -1 before the first."""
    tt = as_array("t_truth", t_truth, ndim=1)
    tv = as_array("times", times, ndim=1, finite=False)
    idx: IntArray = (np.searchsorted(tt, tv, side="right") - 1).astype(np.int64)
    return idx


def true_connectivity(
    truth: GroundTruth, config: ConnectivityConfig, *, h: float = 0.0, radio: RadioStates | None = None,
) -> TrueConnectivity:
    """lambda_2 of the true graph (module docstring) at every ground-truth sample.

    Args:
        truth: ground truth.
        config: radius and epsilon of the weights (floor and tolerance unused here).
        h: reference-point offset (m), >= 0; 0 for point robots.
        radio: the radio model over time; ``None``: no range gate beyond the radius.
    """
    pts = reference_points(truth, h=h)
    cen = np.stack([truth.x, truth.y], axis=2)
    k_n = truth.t.shape[0]
    rng = np.full(k_n, math.inf) if radio is None else radio.range_at(truth.t)
    lam = np.full(k_n, math.nan)
    conn = np.ones(k_n, dtype=bool)
    n_act = truth.active.sum(axis=1).astype(np.int64)
    for k in range(k_n):
        act = truth.active[k]
        if int(n_act[k]) < 2:
            continue
        a = graph.gaussian_weights(pts[k, act], config.radius, config.epsilon)
        if math.isfinite(float(rng[k])):
            a = a * graph.radius_graph(cen[k, act], float(rng[k]))
        spec = graph.spectrum(graph.laplacian(a))
        lam[k] = spec.lambda2
        conn[k] = spec.connected and graph.is_connected(a)
        if not conn[k]:
            lam[k] = 0.0
    return TrueConnectivity(t=truth.t, lambda2=lam, connected=conn, n_active=n_act, range_m=rng)


def _durations(t: FloatArray) -> FloatArray:
    """Sample-and-hold duration of each sample over ``[t[0], t[-1]]`` (the last one 0)."""
    d = np.zeros(t.shape[0])
    if t.shape[0] > 1:
        d[:-1] = np.diff(t)
    return d


def disconnected_intervals(t: npt.ArrayLike, connected: npt.ArrayLike) -> list[tuple[float, float]]:
    """Stretches ``[start, end]`` (s) of disconnected samples, each ending at the next connected sample
    (or at the last sample if the graph stays disconnected to the end)."""
    tv = check_times("t", t)
    c = np.asarray(connected, dtype=bool)
    if c.shape != tv.shape:
        raise MetricsError(f"connected: expected shape {tv.shape}, got {c.shape}")
    out: list[tuple[float, float]] = []
    start: float | None = None
    for k in range(tv.shape[0]):
        if not c[k] and start is None:
            start = float(tv[k])
        elif c[k] and start is not None:
            out.append((start, float(tv[k])))
            start = None
    if start is not None:
        out.append((start, float(tv[-1])))
    return out


def _maybe(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def agent_summary(
    agent: int, t: npt.ArrayLike, estimate: npt.ArrayLike, true: TrueConnectivity, *, tolerance: float,
    active: npt.ArrayLike | None = None, ratio: tuple[npt.ArrayLike, npt.ArrayLike] | None = None,
) -> dict[str, Any]:
    """One agent's estimate against the truth (module docstring).

    Args:
        agent: the agent's id.
        t: its estimate times (s), ``(m,)``; estimate: its lambda_2 estimates, ``(m,)``.
        true: the true connectivity.
        tolerance: relative error counted as within (> 0).
        active: ``(m,)`` bool, whether its robot was active at the truth sample of each estimate
            (default: all True); estimates with False, or before the first ground-truth sample,
            are left out.
        ratio: ``(t, values)`` of its (4.11) read-out (the estimates compared), for the final value
            only.

    Returns:
        ``{id, estimates, final_t, final_estimate, final_true, final_abs_error, final_rel_error,
        max_rel_error_after_within, within_t, final_ratio_estimate}`` (see ``connectivity_summary``).
    """
    tol = check_positive("tolerance", tolerance)
    tv = check_times("t", t)
    est = as_array("estimate", estimate, shape=(tv.shape[0],), finite=False)
    keep = held_truth_index(true.t, tv) >= 0
    if active is not None:
        act = np.asarray(active, dtype=bool)
        if act.shape != tv.shape:
            raise MetricsError(f"active: expected shape {tv.shape}, got {act.shape}")
        keep &= act
    tv, est = tv[keep], est[keep]
    truth_v = true.at(tv)
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(truth_v > 0.0, np.abs(est - truth_v) / truth_v, math.nan)
    out: dict[str, Any] = {"id": int(agent), "estimates": int(tv.shape[0]), "final_t": None, "final_estimate": None,
                           "final_true": None, "final_abs_error": None, "final_rel_error": None, "within_t": None,
                           "final_ratio_estimate": None}
    if tv.shape[0]:
        out.update(final_t=float(tv[-1]), final_estimate=_maybe(float(est[-1])),
                   final_true=_maybe(float(truth_v[-1])), final_abs_error=_maybe(float(abs(est[-1] - truth_v[-1]))),
                   final_rel_error=_maybe(float(rel[-1])),
                   within_t=settle_time(tv, rel, tol=tol))  # NaN (truth 0 or no estimate) counts as out
    if ratio is not None:
        rt = check_times("ratio t", ratio[0])
        rv = as_array("ratio values", ratio[1], shape=(rt.shape[0],), finite=False)
        if rt.shape[0]:
            out["final_ratio_estimate"] = _maybe(float(rv[-1]))
    return out


def _active_at(truth: GroundTruth, agent: int, times: FloatArray) -> BoolArray | None:
    """Whether the agent's robot was active at the held truth sample of each time; None if unknown id."""
    col = np.nonzero(truth.ids == int(agent))[0]
    if col.size == 0:
        return None
    idx = held_truth_index(truth.t, times)
    out: BoolArray = np.zeros(times.shape[0], dtype=bool)
    ok = idx >= 0
    out[ok] = truth.active[idx[ok], int(col[0])]
    return out


def connectivity_summary(
    truth: GroundTruth, config: ConnectivityConfig, *, h: float = 0.0, radio: RadioStates | None = None,
    blocks: Mapping[str, BlockSeries] | None = None, true: TrueConnectivity | None = None,
) -> dict[str, Any]:
    """The connectivity section of ``metrics.json`` (JSON-ready: NaN / inf as ``None``).

    Keys:
        ``radius``, ``epsilon``, ``sigma`` (m), ``floor``, ``tolerance``: as used.
        ``range_source``: ``"radio_state"`` (``radio`` given) or ``"none"`` (the radius only).
        ``radio_states``: ``[{t, range_m, loss_prob, latency_s, jitter_s}]`` (``range_m`` null:
            all-to-all).
        ``samples``: ground-truth samples; ``t_start``, ``t_end``: the first and last.
        ``lambda2_min``, ``lambda2_min_t``: the smallest true lambda_2 and when (first time).
        ``lambda2_max``; ``lambda2_final``, ``lambda2_final_t``: at the last sample with a graph.
        ``ever_disconnected``; ``first_disconnected_t``; ``disconnected_intervals``
            (``[[start, end]]``, s); ``disconnected_time`` (s, sample and hold).
        ``fraction_above_floor``: of ``[t_start, t_end]`` (sample and hold) with the true
            lambda_2 > ``floor``; ``above_floor_whole_run``: every sample above it;
            ``first_below_floor_t``: the first sample at or below it (null if none).
        ``truth_at_estimate``: how an estimate meets the truth (``TRUTH_AT_ESTIMATE``).
        ``agents``: per agent with a ``lambda2`` block, ascending ids (``agent_summary``):
            ``id``, ``estimates`` (compared), ``final_t``, ``final_estimate``, ``final_true``,
            ``final_abs_error``, ``final_rel_error``, ``within_t`` (the first estimate time after
            which its relative error stays <= ``tolerance``; null if its last estimate is out),
            ``final_ratio_estimate`` (its last (4.11) value, null without one).
        ``worst``: ``final_rel_error`` (largest over agents, null if an agent has none) and
            ``final_rel_error_agent``; ``within_t`` (latest over agents: every agent stays within
            from then on; null if some agent never does or there are no agents) and
            ``within_t_agent``; ``never_within`` (ids whose ``within_t`` is null).
    """
    tc = true if true is not None else true_connectivity(truth, config, h=h, radio=radio)
    lam, t = tc.lambda2, tc.t
    have = np.isfinite(lam)
    out: dict[str, Any] = {
        "radius": config.radius, "epsilon": config.epsilon, "sigma": config.sigma, "floor": config.floor,
        "tolerance": config.tolerance, "range_source": "radio_state" if radio is not None else "none",
        "radio_states": [] if radio is None else radio.as_records(),
        "samples": int(t.shape[0]), "t_start": float(t[0]) if t.size else None,
        "t_end": float(t[-1]) if t.size else None,
        "lambda2_min": None, "lambda2_min_t": None, "lambda2_max": None, "lambda2_final": None,
        "lambda2_final_t": None,
    }
    if np.any(have):
        k_min = int(np.nanargmin(np.where(have, lam, np.inf)))
        k_fin = int(np.nonzero(have)[0][-1])
        out.update(lambda2_min=float(lam[k_min]), lambda2_min_t=float(t[k_min]),
                   lambda2_max=float(np.max(lam[have])), lambda2_final=float(lam[k_fin]),
                   lambda2_final_t=float(t[k_fin]))
    gaps = disconnected_intervals(t, tc.connected) if t.size else []
    dur = _durations(t)
    span = float(t[-1] - t[0]) if t.size else 0.0
    above = have & (np.where(have, lam, -np.inf) > config.floor)
    if span > 0.0:
        frac: float | None = float(np.sum(dur[above]) / span)
    else:
        frac = float(np.mean(above)) if t.size else None
    below = np.nonzero(have & ~above)[0]
    out.update(
        ever_disconnected=bool(gaps), first_disconnected_t=gaps[0][0] if gaps else None,
        disconnected_intervals=[list(g) for g in gaps], disconnected_time=float(np.sum(dur[~tc.connected])),
        fraction_above_floor=frac, above_floor_whole_run=bool(t.size) and bool(np.all(above)),
        first_below_floor_t=float(t[below[0]]) if below.size else None,
        truth_at_estimate=TRUTH_AT_ESTIMATE,
    )
    agents: list[dict[str, Any]] = []
    series = (blocks or {}).get(BLOCK_LAMBDA2)
    ratio = (blocks or {}).get(BLOCK_RATIO)
    if series is not None:
        for a in series.agents:
            ta, va = series.of(a)
            r = None
            if ratio is not None:
                tr, vr = ratio.of(a)
                act_r = _active_at(truth, a, tr)
                on = (held_truth_index(tc.t, tr) >= 0) & (act_r if act_r is not None else True)
                r = (tr[on], vr[on, 0])
            agents.append(agent_summary(a, ta, va[:, 0], tc, tolerance=config.tolerance,
                                        active=_active_at(truth, a, ta), ratio=r))
    out["agents"] = agents
    out["worst"] = _worst(agents)
    return cast("dict[str, Any]", json_ready(out))  # json_ready maps a dict to a dict


def _worst(agents: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    never = [int(a["id"]) for a in agents if a["within_t"] is None]
    errs = [(a["final_rel_error"], int(a["id"])) for a in agents]
    worst: dict[str, Any] = {"final_rel_error": None, "final_rel_error_agent": None, "within_t": None,
                             "within_t_agent": None, "never_within": never}
    if errs and all(e is not None for e, _ in errs):
        e, i = max(errs, key=lambda p: (p[0], -p[1]))
        worst.update(final_rel_error=e, final_rel_error_agent=i)
    if agents and not never:
        w, i = max(((float(a["within_t"]), int(a["id"])) for a in agents), key=lambda p: (p[0], -p[1]))
        worst.update(within_t=w, within_t_agent=i)
    elif never:
        worst["within_t_agent"] = never[0]
    return worst
