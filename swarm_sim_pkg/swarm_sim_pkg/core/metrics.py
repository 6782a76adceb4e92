"""Run metrics of a formation experiment from recorded arrays (ROS-free, numpy only).

Inputs (all times in seconds on one clock, non-decreasing):

* ``GroundTruth``: ``K`` samples of ``R`` robots (the union of every id ever seen):
  ``x, y, theta`` are ``K x R`` (NaN where a robot is not in that sample, e.g. before it was
  added), ``active`` is ``K x R`` (False for switched-off or absent robots).
* ``Goals``: the goal messages, ``t`` (``G``) and ``f_star`` (``G x 5``), optional ``goal_id``.
* ``Estimates``: every agent estimate, ``t`` (``E``), ``ids`` (``E``), ``f_hat`` (``E x 5``).
* ``Counters``: cumulative counters sampled at ``t`` (radio statistics, contact count).

The true statistics are ``f(t) = statistics(reference_point(pose_i, h))`` over the *active*
robots (``formation.statistics``: mean of ``phi = [x, y, x^2, x y, y^2]``; reference point
``h`` ahead of the axle centre, ``motion.reference_point``), and the relative goal error is
``e(t) = |f(t) - f*(t)| / |f*(t)|`` (``formation.relative_error``) with ``f*(t)`` the last goal
received at or before ``t`` (NaN before the first goal).

Units of ``e``. ``f`` mixes first moments (m) and second moments (m^2), so ``e`` depends on
the length unit: with ``length_scale`` ``s`` metres, both vectors are taken in units of ``s``
(``in_units``) before the norms. Runs pass their scenario's ``units.length_scale``, the unit
their goal is written in: millimetres for the thesis's e-puck experiment (where the second
moments, ~1e5 mm^2, outweigh the centroid, ~1e2 mm, in ``|f*|``, as in the thesis's gains
Gamma = diag(8, 8, 0.01, 0.01, 0.01)), the thesis's own length unit for the Ch. 5.5 figures.
Every phase also reports ``e`` in SI, the centroid error in metres and the covariance's
relative error (``formation_errors``), so nothing the unit choice hides is lost: in mm units
the second moments (~1e5 mm^2) also contain the centroid, and ``e`` can be below 1 % with
the centroid 0.2 m off and the spread about it 40 % wrong.

A run is split into *phases* at every goal change (a goal message whose ``goal_id`` or
``f_star`` differs from the previous one) and at given event times (robots switched off,
radio degraded, ...). The first phase starts at the first goal; the last ends at the run's
end. A phase ``[start, end)`` (the last one closed) holds the samples with ``start <= t <
end``. Per phase (``PhaseSummary``):

* settle time: the first sample time after which ``e`` stays ``<= tol`` (2 %) up to the end
  of the phase, ``None`` if the last sample is above it (NaN counts as above);
* final ``e``: at the phase's last sample;
* final centroid and covariance errors at the phase's last sample (``formation_errors``):
  ``|mu - mu*|`` (m) and ``|C - C*|_F / |C*|_F`` with ``mu``, ``C`` the mean and the
  (population) covariance of the active robots' reference points;
* estimate spread: over the agents active at the phase's last sample, each agent's last
  estimate in the phase; the largest pairwise distance ``|f_hat_i - f_hat_j|`` and the largest
  ``|f_hat_i - f(t_i)| / |f(t_i)|`` (``f(t_i)`` the true statistics at the last ground-truth
  sample at or before the estimate's time ``t_i``);
* minimum separation of robot centres (every robot on the floor, switched off or not);
* the increase of each counter over the phase (value at the last sample ``<= end`` minus the
  value at the last sample ``<= start``; a counter is 0 before its first sample).

``metrics_dict`` returns all of it as a JSON-ready dict (NaN / inf as ``None``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field, is_dataclass
from typing import cast

import numpy as np
import numpy.typing as npt

from swarm_agent_pkg.core import formation, motion
from swarm_common.validate import CoreValueError, as_array, check_nonnegative, check_positive

__all__ = [
    "DEFAULT_TOL",
    "Counters",
    "Estimates",
    "Event",
    "Goals",
    "GroundTruth",
    "MetricsError",
    "Phase",
    "PhaseSummary",
    "Separation",
    "check_times",
    "estimate_spread",
    "formation_errors",
    "goal_at",
    "goal_error",
    "in_units",
    "json_ready",
    "metrics_dict",
    "min_separation",
    "phase_summaries",
    "phases",
    "reference_points",
    "settle_time",
    "true_statistics",
]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

DEFAULT_TOL = 0.02
"""Settled when the relative goal error is at most 2 %."""

_N = formation.N_MOMENTS


class MetricsError(CoreValueError):
    """Invalid metric input; the message names the argument, the expected and the actual value."""


def check_times(name: str, value: object) -> FloatArray:
    t = as_array(name, value, ndim=1)
    if t.size > 1 and np.any(np.diff(t) < 0.0):
        k = int(np.argmax(np.diff(t) < 0.0))
        raise MetricsError(f"{name}: expected non-decreasing times, got t[{k}]={t[k]} > t[{k + 1}]={t[k + 1]}")
    return t


def _ints(name: str, value: object, n: int) -> IntArray:
    arr = np.asarray(value)
    if arr.shape != (n,):
        raise MetricsError(f"{name}: expected shape ({n},), got {arr.shape}")
    if arr.size and not np.issubdtype(arr.dtype, np.integer):
        raise MetricsError(f"{name}: expected integers, got dtype {arr.dtype}")
    return arr.astype(np.int64)


@dataclass(frozen=True, eq=False)
class GroundTruth:
    """True poses: ``K`` samples of ``R`` robots.

    Attributes:
        t: sample times (s), shape ``(K,)``, non-decreasing.
        ids: robot ids, shape ``(R,)``, distinct.
        x: robot centre x (m), ``K x R``, NaN where the robot is not in the sample.
        y: robot centre y (m), ``K x R``, NaN where ``x`` is.
        theta: heading (rad), ``K x R``, NaN where ``x`` is.
        active: ``K x R`` bool; only robots in the sample can be active.
    """

    t: FloatArray
    ids: IntArray
    x: FloatArray
    y: FloatArray
    theta: FloatArray
    active: BoolArray

    def __post_init__(self) -> None:
        t = check_times("t", self.t)
        k = t.shape[0]
        if np.ndim(self.ids) != 1:
            raise MetricsError(f"ids: expected shape (R,), got {np.shape(self.ids)}")
        ids = _ints("ids", self.ids, int(np.shape(self.ids)[0]))
        if np.unique(ids).size != ids.size:
            raise MetricsError(f"ids: expected distinct robot ids, got {ids.tolist()}")
        r = ids.shape[0]
        arrs = {}
        for name in ("x", "y", "theta"):
            arrs[name] = as_array(name, getattr(self, name), shape=(k, r), finite=False)
        act = np.asarray(self.active)
        if act.shape != (k, r) or act.dtype != np.bool_:
            raise MetricsError(f"active: expected a bool array of shape ({k}, {r}), got {act.dtype} {act.shape}")
        present = np.isfinite(arrs["x"])
        for name in ("y", "theta"):
            if not np.array_equal(np.isfinite(arrs[name]), present):
                raise MetricsError(f"{name}: expected finite values exactly where x is finite")
        if np.any(act & ~present):
            raise MetricsError("active: expected only robots present in a sample (finite x) to be active")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "ids", ids)
        for name, v in arrs.items():
            object.__setattr__(self, name, v)
        object.__setattr__(self, "active", act)

    @property
    def present(self) -> BoolArray:
        """``K x R``: the robot is on the floor in that sample (active or switched off)."""
        out: BoolArray = np.isfinite(self.x)
        return out

    @classmethod
    def from_dense(
        cls, t: npt.ArrayLike, poses: npt.ArrayLike, *, ids: npt.ArrayLike | None = None,
        active: npt.ArrayLike | None = None,
    ) -> GroundTruth:
        """From ``K x R x 3`` poses ``(x, y, theta)`` (all robots in every sample).

        Args:
            t: times (s), ``(K,)``.
            poses: ``K x R x 3`` (m, m, rad).
            ids: ``(R,)`` (default ``0 .. R-1``).
            active: ``K x R`` bool (default all True).
        """
        p = as_array("poses", poses, ndim=3)
        if p.shape[2] != 3:
            raise MetricsError(f"poses: expected shape (K, R, 3), got {p.shape}")
        k, r = p.shape[0], p.shape[1]
        idv = np.arange(r, dtype=np.int64) if ids is None else np.asarray(ids)
        act = np.ones((k, r), dtype=bool) if active is None else np.asarray(active, dtype=bool)
        return cls(t=np.asarray(t, dtype=np.float64), ids=np.asarray(idv), x=p[:, :, 0].copy(),
                   y=p[:, :, 1].copy(), theta=p[:, :, 2].copy(), active=act)


@dataclass(frozen=True, eq=False)
class Goals:
    """Goal messages as received.

    Attributes:
        t: receive times (s), ``(G,)``, non-decreasing.
        f_star: goal statistics, ``G x 5`` (SI units), each nonzero.
        goal_id: ``(G,)`` ints, or ``None`` (then only ``f_star`` changes split phases).
    """

    t: FloatArray
    f_star: FloatArray
    goal_id: IntArray | None = None

    def __post_init__(self) -> None:
        t = check_times("t", self.t)
        fs = as_array("f_star", self.f_star, shape=(t.shape[0], _N))
        if np.any(np.linalg.norm(fs, axis=1) == 0.0):
            raise MetricsError("f_star: expected nonzero goals (e is relative to |f*|), got an all-zero row")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "f_star", fs)
        if self.goal_id is not None:
            object.__setattr__(self, "goal_id", _ints("goal_id", self.goal_id, t.shape[0]))


@dataclass(frozen=True, eq=False)
class Estimates:
    """Agents' estimates of ``f``.

    Attributes:
        t: times (s), ``(E,)``, non-decreasing.
        ids: agent (robot) id of each estimate, ``(E,)``.
        f_hat: ``E x 5``.
    """

    t: FloatArray
    ids: IntArray
    f_hat: FloatArray

    def __post_init__(self) -> None:
        t = check_times("t", self.t)
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "ids", _ints("ids", self.ids, t.shape[0]))
        object.__setattr__(self, "f_hat", as_array("f_hat", self.f_hat, shape=(t.shape[0], _N), finite=False))


@dataclass(frozen=True, eq=False)
class Counters:
    """Cumulative counters sampled over time (radio statistics, contact count).

    Attributes:
        t: sample times (s), ``(S,)``, non-decreasing.
        values: ``{name: (S,) values}``.
    """

    t: FloatArray
    values: Mapping[str, FloatArray]

    def __post_init__(self) -> None:
        t = check_times("t", self.t)
        vals = {str(k): as_array(f"values[{k!r}]", v, shape=(t.shape[0],)) for k, v in self.values.items()}
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "values", vals)

    def at(self, time: float) -> dict[str, float]:
        """Each counter's value at its last sample ``<= time`` (0 before the first sample)."""
        i = int(np.searchsorted(self.t, time, side="right")) - 1
        return {k: (float(v[i]) if i >= 0 else 0.0) for k, v in self.values.items()}

    def last(self) -> dict[str, float]:
        """The final values (0 for a counter never sampled)."""
        return {k: (float(v[-1]) if v.size else 0.0) for k, v in self.values.items()}

    def increase(self, start: float, end: float) -> dict[str, float]:
        """``at(end) - at(start)`` per counter."""
        a, b = self.at(start), self.at(end)
        return {k: b[k] - a[k] for k in b}


@dataclass(frozen=True)
class Event:
    """A time-line event that starts a new phase (robot switched off, radio degraded, ...)."""

    t: float
    label: str = ""


@dataclass(frozen=True)
class Phase:
    """A stretch of the run with one goal and no event inside.

    Attributes:
        index: 0, 1, ...
        start: start time (s), end: end time (s).
        f_star: the goal during the phase.
        goal_id: its id (``None`` if the goals carry none).
        labels: what started the phase (``"goal"`` and / or event labels).
    """

    index: int
    start: float
    end: float
    f_star: tuple[float, ...]
    goal_id: int | None
    labels: tuple[str, ...]


@dataclass(frozen=True)
class Separation:
    """The closest approach of two robot centres.

    Attributes:
        distance: centre-to-centre distance (m).
        t: when (s).
        ids: the two robots' ids.
    """

    distance: float
    t: float
    ids: tuple[int, int]


@dataclass(frozen=True)
class PhaseSummary:
    """Metrics of one phase (see the module docstring for the definitions).

    Attributes:
        index, labels, goal_id, f_star: as in ``Phase``.
        t_start, t_end: the phase's start and end (s); ``duration = t_end - t_start``.
        samples: ground-truth samples in the phase.
        n_active: active robots at the phase's last sample.
        settle_time: absolute time (s) after which ``e <= tol`` to the end, or ``None``.
        time_to_settle: ``settle_time - t_start`` (s), or ``None``.
        final_error: ``e`` at the last sample (``None`` without samples).
        max_error: the largest ``e`` in the phase.
        final_f: true statistics at the last sample (SI).
        final_error_si: ``e`` at the last sample with f and f* in SI (= ``final_error`` when the
            length scale is 1 m).
        final_centroid_error: ``|centroid - centroid*|`` at the last sample (m).
        final_covariance_error: ``|C - C*|_F / |C*|_F`` at the last sample (``C`` the covariance
            of the active robots' reference points; ``None`` if ``C* = 0``).
        n_estimators: agents whose estimates entered the spread.
        estimate_spread: largest ``|f_hat_i - f_hat_j|`` (``None`` without estimates).
        estimate_max_rel_error: largest ``|f_hat_i - f| / |f|``.
        min_separation: closest approach of two robot centres in the phase.
        contacts: contacts counted in the phase (``None`` without a contact counter).
        radio: counter increases in the phase (empty without radio statistics).
    """

    index: int
    t_start: float
    t_end: float
    duration: float
    labels: tuple[str, ...]
    goal_id: int | None
    f_star: tuple[float, ...]
    samples: int
    n_active: int
    settle_time: float | None
    time_to_settle: float | None
    final_error: float | None
    max_error: float | None
    final_f: tuple[float, ...] | None
    final_error_si: float | None
    final_centroid_error: float | None
    final_covariance_error: float | None
    n_estimators: int
    estimate_spread: float | None
    estimate_max_rel_error: float | None
    min_separation: Separation | None
    contacts: float | None
    radio: dict[str, float] = field(default_factory=dict)


# --------------------------------------------------------------------------- series


def reference_points(truth: GroundTruth, *, h: float = motion.DEFAULT_OFFSET) -> FloatArray:
    """Reference points ``h`` ahead of the axle centres, ``K x R x 2`` (m), NaN where absent.

    ``h = 0`` (point robots) gives the centres themselves.
    """
    h = check_nonnegative("h", h)
    poses = np.stack([truth.x, truth.y, truth.theta], axis=2)
    out = np.full((*poses.shape[:2], 2), math.nan)
    present = truth.present
    if np.any(present):
        out[present] = motion.reference_point(poses[present], offset=h) if h > 0.0 else poses[present][:, :2]
    return out


def true_statistics(truth: GroundTruth, *, h: float = motion.DEFAULT_OFFSET) -> FloatArray:
    """``f(t)`` over the active robots' reference points, ``K x 5``; NaN rows with none active.

    Row ``k`` is ``formation.statistics`` of the active robots' reference points in sample ``k``
    (computed for all samples at once: the mean of ``formation.moments`` over the active rows).
    """
    ref = reference_points(truth, h=h)
    k, r = truth.active.shape
    phi = np.zeros((k, r, _N))
    act = truth.active
    if np.any(act):
        phi[act] = formation.moments(ref[act])
    count = act.sum(axis=1)
    out = np.full((k, _N), math.nan)
    some = count > 0
    out[some] = phi[some].sum(axis=1) / count[some, None]
    return out


def goal_at(t: npt.ArrayLike, goals: Goals) -> FloatArray:
    """The goal in force at each time (last goal received at or before it), ``K x 5``, NaN before any."""
    tv = as_array("t", t, ndim=1)
    idx = np.searchsorted(goals.t, tv, side="right") - 1
    out = np.full((tv.shape[0], _N), math.nan)
    ok = idx >= 0
    out[ok] = goals.f_star[idx[ok]]
    return out


def in_units(f: npt.ArrayLike, length_scale: float) -> FloatArray:
    """SI statistics ``[x, y, x^2, x y, y^2]`` (m, m^2) in units of ``length_scale`` metres.

    ``length_scale = 0.001`` gives millimetres (the thesis's e-puck units); 1 leaves SI.
    """
    s = check_positive("length_scale", length_scale)
    return np.asarray(f, dtype=np.float64) / np.array([s, s, s * s, s * s, s * s])


def formation_errors(f: npt.ArrayLike, f_star: npt.ArrayLike) -> tuple[float, float]:
    """The centroid's and the covariance's error of statistics ``f`` against the goal ``f*``.

    With ``(mu, C) = formation.centroid_and_covariance(f)`` (the mean and the population
    covariance of the points whose statistics ``f`` is) and ``(mu*, C*)`` the goal's:
    ``(|mu - mu*|, |C - C*|_F / |C*|_F)``. The first is in the length unit of ``f`` (m for SI
    statistics), the second is unit-free (NaN when ``C* = 0``, a goal with every robot at
    one point).

    Args:
        f: statistics ``[x, y, x^2, x y, y^2]``, shape ``(5,)``.
        f_star: goal statistics, shape ``(5,)``, same unit.

    Returns:
        ``(centroid_error, relative_covariance_error)``.
    """
    mu, cov = formation.centroid_and_covariance(as_array("f", f, shape=(_N,)))
    mu_s, cov_s = formation.centroid_and_covariance(as_array("f_star", f_star, shape=(_N,)))
    norm = float(np.linalg.norm(cov_s))
    rel = float(np.linalg.norm(cov - cov_s)) / norm if norm > 0.0 else math.nan
    return float(np.linalg.norm(mu - mu_s)), rel


def goal_error(
    truth: GroundTruth, goals: Goals, *, h: float = motion.DEFAULT_OFFSET, f_true: FloatArray | None = None,
    length_scale: float = 1.0,
) -> FloatArray:
    """``e(t) = |f(t) - f*(t)| / |f*(t)|`` at the ground-truth samples, ``(K,)``; NaN where undefined.

    ``f_true``: ``true_statistics(truth, h=h)`` if already computed. ``length_scale``: the
    unit (m) in which the vectors are compared (see the module docstring); 1 = SI.
    """
    f = true_statistics(truth, h=h) if f_true is None else f_true
    fs = goal_at(truth.t, goals)
    if length_scale != 1.0:
        f, fs = in_units(f, length_scale), in_units(fs, length_scale)
    out = np.full(truth.t.shape[0], math.nan)
    for k in range(out.shape[0]):
        if np.all(np.isfinite(f[k])) and np.all(np.isfinite(fs[k])):
            out[k] = formation.relative_error(f[k], fs[k])
    return out


# --------------------------------------------------------------------------- phases


def _events(events: Sequence[float | Event]) -> list[Event]:
    out = []
    for k, ev in enumerate(events):
        e = ev if isinstance(ev, Event) else Event(float(ev))
        if not math.isfinite(float(e.t)):
            raise MetricsError(f"events[{k}]: expected a finite time, got {e.t!r}")
        out.append(Event(float(e.t), str(e.label)))
    return sorted(out, key=lambda e: e.t)


def phases(
    goals: Goals, *, end: float, events: Sequence[float | Event] = (), merge_window: float = 0.0
) -> list[Phase]:
    """Split ``[first goal, end]`` at goal changes and event times.

    Args:
        goals: the goal messages (at least one).
        end: the run's end (s), >= the first goal's time.
        events: event times (s) or ``Event``s; those outside ``(first goal, end)`` are ignored.
        merge_window: boundaries less than this (s) after the first boundary of a cluster are
            one boundary, at the cluster's goal change if it has one, else at its first event
            (a time-line goal event and the goal message it makes, received a little later,
            start one phase, not two), >= 0.

    Returns:
        The phases in time order, each labelled with what started it.
    """
    if goals.t.shape[0] == 0:
        raise MetricsError("goals: expected at least one goal message, got none")
    window = check_nonnegative("merge_window", merge_window)
    t0 = float(goals.t[0])
    if not end >= t0:
        raise MetricsError(f"end: expected a time >= the first goal ({t0}), got {end}")
    marks: list[tuple[float, str, bool]] = [(t0, "goal", True)]
    for g in range(1, goals.t.shape[0]):
        new_id = goals.goal_id is not None and goals.goal_id[g] != goals.goal_id[g - 1]
        if new_id or not np.array_equal(goals.f_star[g], goals.f_star[g - 1]):
            marks.append((float(goals.t[g]), "goal", True))
    marks += [(e.t, e.label or "event", False) for e in _events(events) if t0 < e.t < end]
    marks.sort(key=lambda m: (m[0], not m[2]))
    clusters: list[list[tuple[float, str, bool]]] = []
    for mark in marks:
        if clusters and mark[0] - clusters[-1][0][0] <= max(window, 1e-9):
            clusters[-1].append(mark)
        elif mark[0] < end or not clusters:
            clusters.append([mark])
    starts = []
    for c in clusters:
        goal_times = [m[0] for m in c if m[2]]
        starts.append((goal_times[0] if goal_times else c[0][0], tuple(dict.fromkeys(m[1] for m in c))))
    out = []
    for i, (s, labels) in enumerate(starts):
        e = starts[i + 1][0] if i + 1 < len(starts) else float(end)
        g = int(np.searchsorted(goals.t, s + 1e-9, side="right")) - 1
        gid = None if goals.goal_id is None else int(goals.goal_id[g])
        out.append(Phase(i, s, e, tuple(float(v) for v in goals.f_star[g]), gid, labels))
    return out


def _in_phase(t: FloatArray, start: float, end: float, last: bool) -> npt.NDArray[np.bool_]:
    mask: npt.NDArray[np.bool_] = (t >= start) & ((t <= end) if last else (t < end))
    return mask


def settle_time(
    t: npt.ArrayLike, e: npt.ArrayLike, *, tol: float = DEFAULT_TOL, start: float = -math.inf,
    end: float = math.inf, closed: bool = True,
) -> float | None:
    """First sample time in ``[start, end]`` after which ``e <= tol`` up to ``end``.

    Args:
        t: sample times (s), ``(K,)``, non-decreasing.
        e: relative errors, ``(K,)``; NaN counts as above ``tol``.
        tol: threshold, >= 0.
        start: window start (s); end: window end (s).
        closed: include samples at ``t == end``.

    Returns:
        The time, or ``None`` if there are no samples or the last one is above ``tol``.
    """
    tv = check_times("t", t)
    ev = as_array("e", e, shape=(tv.shape[0],), finite=False)
    tol = check_nonnegative("tol", tol)
    m = _in_phase(tv, start, end, closed)
    tt, ee = tv[m], ev[m]
    if tt.size == 0:
        return None
    bad = ~(ee <= tol)  # NaN -> bad
    if bad[-1]:
        return None
    if not np.any(bad):
        return float(tt[0])
    return float(tt[int(np.nonzero(bad)[0][-1]) + 1])


def min_separation(
    truth: GroundTruth, *, start: float = -math.inf, end: float = math.inf, closed: bool = True
) -> Separation | None:
    """Closest approach of two robot centres in ``[start, end]`` (every robot present).

    Returns:
        ``None`` if no sample in the window has two robots.
    """
    m = _in_phase(truth.t, start, end, closed)
    r = truth.ids.shape[0]
    if r < 2 or not np.any(m):
        return None
    x, y = truth.x[m], truth.y[m]
    iu, ju = np.triu_indices(r, k=1)
    d = np.hypot(x[:, iu] - x[:, ju], y[:, iu] - y[:, ju])  # samples x pairs, NaN if a robot is absent
    if not np.any(np.isfinite(d)):
        return None
    flat = int(np.nanargmin(d))
    k, p = divmod(flat, d.shape[1])
    return Separation(float(d[k, p]), float(truth.t[m][k]), (int(truth.ids[iu[p]]), int(truth.ids[ju[p]])))


def estimate_spread(
    estimates: Estimates, truth: GroundTruth | None, *, start: float, end: float, closed: bool = True,
    agents: Sequence[int] | None = None, h: float = motion.DEFAULT_OFFSET, f_true: FloatArray | None = None,
) -> tuple[int, float | None, float | None]:
    """Agreement of the agents' last estimates in ``[start, end]``.

    Args:
        estimates: all estimates.
        truth: ground truth for the relative error (``None``: not computed).
        start, end, closed: the window.
        agents: only these agent ids (default: every agent with an estimate in the window).
        h: reference-point offset (m) for the true statistics.
        f_true: ``true_statistics(truth, h=h)`` if already computed (``K x 5``).

    Returns:
        ``(n_agents, max pairwise |f_hat_i - f_hat_j|, max |f_hat_i - f(t_i)| / |f(t_i)|)``;
        ``None`` entries when not computable.
    """
    m = _in_phase(estimates.t, start, end, closed)
    idx = np.nonzero(m)[0]
    last: dict[int, int] = {}
    for i in idx:  # time order: the last one wins
        last[int(estimates.ids[i])] = int(i)
    if agents is not None:
        keep = {int(a) for a in agents}
        last = {a: i for a, i in last.items() if a in keep}
    if not last:
        return 0, None, None
    rows = np.array(sorted(last.values()))
    fh = estimates.f_hat[rows]
    diff = fh[:, None, :] - fh[None, :, :]
    spread = float(np.max(np.linalg.norm(diff, axis=2)))
    rel: float | None = None
    if truth is not None and truth.t.size:
        f = true_statistics(truth, h=h) if f_true is None else as_array("f_true", f_true,
                                                                         shape=(truth.t.shape[0], _N), finite=False)
        errs = []
        for r in rows:
            k = int(np.searchsorted(truth.t, estimates.t[r], side="right")) - 1
            if k >= 0 and np.all(np.isfinite(f[k])) and np.linalg.norm(f[k]) > 0.0:
                errs.append(float(np.linalg.norm(estimates.f_hat[r] - f[k]) / np.linalg.norm(f[k])))
        rel = max(errs) if errs else None
    if not math.isfinite(spread):
        spread = math.nan
    return len(last), spread, rel


def _maybe(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def phase_summaries(
    truth: GroundTruth,
    goals: Goals,
    *,
    estimates: Estimates | None = None,
    radio: Counters | None = None,
    contacts: Counters | None = None,
    events: Sequence[float | Event] = (),
    end: float | None = None,
    h: float = motion.DEFAULT_OFFSET,
    tol: float = DEFAULT_TOL,
    merge_window: float = 0.0,
    length_scale: float = 1.0,
) -> list[PhaseSummary]:
    """Per-phase metrics (module docstring).

    Args:
        truth: ground truth.
        goals: goal messages (at least one).
        estimates: agents' estimates (optional).
        radio: cumulative radio counters (optional).
        contacts: cumulative contact count, a single counter (optional).
        events: phase-splitting event times (s) or ``Event``s.
        end: the run's end (s); default the last ground-truth sample.
        h: reference-point offset (m), >= 0 (0: the robot centres, for point robots).
        tol: settle threshold on ``e``, >= 0.
        merge_window: see ``phases`` (s).
        length_scale: unit (m) of the goal error ``e`` (module docstring); the SI error and the
            centroid error are reported as well.
    """
    check_nonnegative("h", h)
    tol = check_nonnegative("tol", tol)
    if truth.t.size == 0:
        raise MetricsError("truth: expected at least one ground-truth sample, got none")
    run_end = float(truth.t[-1]) if end is None else float(end)
    run_end = max(run_end, float(goals.t[0])) if goals.t.size else run_end
    f = true_statistics(truth, h=h)
    e = goal_error(truth, goals, h=h, f_true=f, length_scale=length_scale)
    e_si = e if length_scale == 1.0 else goal_error(truth, goals, h=h, f_true=f)
    f_goal = goal_at(truth.t, goals)
    out = []
    ph = phases(goals, end=run_end, events=events, merge_window=merge_window)
    for p in ph:
        last = p.index == len(ph) - 1
        m = _in_phase(truth.t, p.start, p.end, last)
        ks = np.nonzero(m)[0]
        settle = settle_time(truth.t, e, tol=tol, start=p.start, end=p.end, closed=last)
        n_active, final_e, max_e, final_f, final_si, final_c, final_cov = 0, None, None, None, None, None, None
        agents: list[int] | None = None
        if ks.size:
            k_end = int(ks[-1])
            n_active = int(np.sum(truth.active[k_end]))
            final_e = _maybe(float(e[k_end]))
            final_si = _maybe(float(e_si[k_end]))
            if np.all(np.isfinite(f[k_end])) and np.all(np.isfinite(f_goal[k_end])):
                cen, cov = formation_errors(f[k_end], f_goal[k_end])
                final_c, final_cov = _maybe(cen), _maybe(cov)
            max_e = _maybe(float(np.nanmax(e[ks]))) if np.any(np.isfinite(e[ks])) else None
            final_f = tuple(float(v) for v in f[k_end]) if np.all(np.isfinite(f[k_end])) else None
            agents = [int(i) for i in truth.ids[truth.active[k_end]]]
        n_est, spread, rel = 0, None, None
        if estimates is not None:
            # agents that are not in the ground truth at all (no id match) are kept
            if agents is not None:
                known = {int(i) for i in truth.ids}
                agents = agents + [int(a) for a in np.unique(estimates.ids) if int(a) not in known]
            n_est, spread, rel = estimate_spread(estimates, truth, start=p.start, end=p.end, closed=last,
                                                 agents=agents, h=h, f_true=f)
        n_contacts = None
        if contacts is not None:
            inc = contacts.increase(p.start, p.end)
            n_contacts = next(iter(inc.values())) if inc else None
        out.append(PhaseSummary(
            index=p.index, t_start=p.start, t_end=p.end, duration=p.end - p.start, labels=p.labels,
            goal_id=p.goal_id, f_star=p.f_star, samples=int(ks.size), n_active=n_active,
            settle_time=settle, time_to_settle=None if settle is None else settle - p.start,
            final_error=final_e, max_error=max_e, final_f=final_f, final_error_si=final_si,
            final_centroid_error=final_c, final_covariance_error=final_cov, n_estimators=n_est,
            estimate_spread=None if spread is None else _maybe(spread), estimate_max_rel_error=rel,
            min_separation=min_separation(truth, start=p.start, end=p.end, closed=last),
            contacts=n_contacts, radio={} if radio is None else radio.increase(p.start, p.end),
        ))
    return out


# --------------------------------------------------------------------------- JSON


def json_ready(value: object) -> object:
    """Dataclasses, tuples, numpy scalars / arrays -> plain JSON types; NaN and inf -> ``None``."""
    if isinstance(value, float | np.floating):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, np.ndarray):
        return [json_ready(v) for v in value.tolist()]
    if isinstance(value, Mapping):
        return {str(k): json_ready(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_ready(v) for v in value]
    if is_dataclass(value) and not isinstance(value, type):
        return json_ready(asdict(value))
    return value


def metrics_dict(
    truth: GroundTruth,
    goals: Goals | None,
    *,
    estimates: Estimates | None = None,
    radio: Counters | None = None,
    contacts: Counters | int | None = None,
    events: Sequence[float | Event] = (),
    end: float | None = None,
    h: float = motion.DEFAULT_OFFSET,
    tol: float = DEFAULT_TOL,
    merge_window: float = 0.0,
    summaries: Sequence[PhaseSummary] | None = None,
    length_scale: float = 1.0,
) -> dict[str, object]:
    """All metrics of a run as a JSON-ready dict.

    Keys: ``tolerance``, ``h``, ``merge_window``, ``run`` (t_start, t_end, duration, samples,
    robots, final active count, final ``e``, minimum separation, contacts, radio totals,
    estimate messages), ``events`` and ``phases`` (``PhaseSummary`` fields; an empty list
    without goals). ``contacts`` may be a cumulative counter (per-phase counts) or a total.
    ``summaries``: the ``phase_summaries`` of the same inputs, if already computed.
    """
    if truth.t.size == 0:
        raise MetricsError("truth: expected at least one ground-truth sample, got none")
    run_end = float(truth.t[-1]) if end is None else float(end)
    counter = contacts if isinstance(contacts, Counters) else None
    final_e: float | None = None
    if goals is not None and goals.t.size:
        if summaries is None:
            summaries = phase_summaries(truth, goals, estimates=estimates, radio=radio, contacts=counter,
                                        events=events, end=run_end, h=h, tol=tol, merge_window=merge_window,
                                        length_scale=length_scale)
        if summaries and summaries[-1].samples:  # the run's last sample is the last phase's
            final_e = summaries[-1].final_error
    summaries = list(summaries or [])
    total_contacts: float | None
    if isinstance(contacts, Counters):
        vals = contacts.last()
        total_contacts = next(iter(vals.values())) if vals else None
    else:
        total_contacts = None if contacts is None else float(contacts)
    run = {
        "t_start": float(truth.t[0]),
        "t_end": run_end,
        "duration": run_end - float(truth.t[0]),
        "samples": int(truth.t.size),
        "robots": [int(i) for i in truth.ids],
        "n_active_final": int(np.sum(truth.active[-1])),
        "final_error": final_e,
        "min_separation": min_separation(truth),
        "contacts": total_contacts,
        "radio": {} if radio is None else radio.last(),
        "estimate_messages": 0 if estimates is None else int(estimates.t.size),
    }
    out = {
        "tolerance": tol,
        "h": h,
        "error_length_scale": length_scale,
        "merge_window": merge_window,
        "run": run,
        "events": _events(events),
        "phases": summaries,
    }
    return cast("dict[str, object]", json_ready(out))  # json_ready maps a dict to a dict
