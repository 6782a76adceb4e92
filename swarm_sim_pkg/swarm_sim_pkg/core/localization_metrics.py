"""Target-localization metrics of a run from recorded arrays (thesis Ch. 6; ROS-free, numpy only).

Inputs (times in seconds on one clock, non-decreasing):

* ``GroundTruth`` (``core.metrics``): the robots' true poses; a robot's sensor sits at its
  controlled point (``core.metrics.reference_points`` with the run's ``h``).
* ``TargetTruth``: the targets' true positions (``/sim/targets``).
* ``BlockSeries`` (``core.connectivity_metrics``): the agents' estimate blocks ``target_<id>``
  (``[x, y]``) and ``target_<id>_P`` (``[Pxx, Pxy, Pyy]``).
* ``LocalizationConfig``: the robots' sensor models (SI), the fusion scheme, the number of
  sensors ``n``, the Kalman model (per target ``Q`` and known velocity), the sample period, the
  range-only linearisation point, the transient to leave out and the tolerance on ``P``.

The centralized covariance (``central_covariance``) is computed here from the truth at every
ground-truth sample, over the *active* robots, with each robot's model about the true target
(out of its range: no information): one-time ``(sum_i Y_i)^-1``; Kalman the centralized
Kalman-Bucy filter (6.33) integrated along the recorded geometry (``Y`` held between samples),
started from the one-time value. An agent's estimate at time ``t`` is compared with the truth of
the last sample at or before ``t`` (sample and hold, at most one ground-truth period old).

Geometry at a sample: each sensor's bearing about the true target ``theta_k = angle(p_k - x_t)``,
the spread ``|sum_k exp(2j theta_k)| / n`` (0 for the D-optimal arrangement of identical
range-bearing sensors at equal ranges), the gaps between consecutive bearings around the
target, and each range against its model's sweet spot ``a1``. With several targets the robots
are grouped by their nearest target at the end of the run, and a target's geometry is that of
its group.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from swarm_agent_pkg.core import localization as lc
from swarm_common.validate import as_array, check_positive
from swarm_sim_pkg.core.connectivity_metrics import BlockSeries, held_truth_index
from swarm_sim_pkg.core.metrics import GroundTruth, MetricsError, check_times, reference_points

__all__ = [
    "LocalizationConfig",
    "TargetTruth",
    "bearing_geometry",
    "central_covariance",
    "localization_summary",
    "target_at",
]

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class TargetTruth:
    """True target positions: ``T`` samples of ``M`` targets (``xy``: ``T x M x 2``, NaN if absent)."""

    t: FloatArray
    ids: tuple[int, ...]
    xy: FloatArray

    def __post_init__(self) -> None:
        t = check_times("t", self.t)
        xy = as_array("xy", self.xy, ndim=3, finite=False)
        if xy.shape != (t.size, len(self.ids), 2):
            raise MetricsError(f"xy: expected shape ({t.size}, {len(self.ids)}, 2), got {xy.shape}")
        if len(set(self.ids)) != len(self.ids):
            raise MetricsError(f"ids: expected distinct target ids, got {list(self.ids)}")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "xy", xy)

    def column(self, target: int) -> int:
        if target not in self.ids:
            raise MetricsError(f"target {target}: not in the recorded targets {list(self.ids)}")
        return self.ids.index(target)


@dataclass(frozen=True)
class LocalizationConfig:
    """What the metrics need to know of the run (SI)."""

    models: Mapping[int, lc.SensorModel]
    scheme: str = "onetime"
    n: int | None = None  # the agents' n; default: the number of robots with a model
    q: Mapping[int, Sequence[float]] = field(default_factory=dict)  # target -> [qxx, qxy, qyy]
    velocity: Mapping[int, Sequence[float]] = field(default_factory=dict)  # target -> [vx, vy]
    sample_dt: float = 0.1
    x_lin: tuple[float, float] | None = None
    transient: float = 10.0
    tolerance: float = 0.05
    # target -> the robots that track it (their information is the centralized P's, they are its
    # group); default: every robot with a model, grouped by the nearest target at the end
    trackers: Mapping[int, Sequence[int]] | None = None

    def __post_init__(self) -> None:
        if self.scheme not in lc.SCHEMES:
            raise MetricsError(f"scheme: expected one of {', '.join(lc.SCHEMES)}, got {self.scheme!r}")
        if not self.models:
            raise MetricsError("models: expected a sensor model per robot, got none")
        check_positive("sample_dt", self.sample_dt)
        if not (self.transient >= 0 and 0 < self.tolerance < 1):
            raise MetricsError(f"transient/tolerance: expected >= 0 and in (0, 1), got {self.transient}, "
                               f"{self.tolerance}")

    @property
    def sensors(self) -> int:
        return int(self.n) if self.n is not None else len(self.models)


def target_at(targets: TargetTruth, target: int, times: npt.ArrayLike) -> FloatArray:
    """The target's true position at ``times`` (the last sample at or before each; NaN before the first)."""
    col = targets.column(target)
    idx = np.searchsorted(targets.t, np.asarray(times, dtype=np.float64), side="right") - 1
    out = np.full((idx.size, 2), math.nan)
    ok = idx >= 0
    out[ok] = targets.xy[idx[ok], col]
    return out


def central_covariance(truth: GroundTruth, targets: TargetTruth, target: int, cfg: LocalizationConfig, *,
                       h: float = 0.0) -> FloatArray:
    """The centralized ``P`` at every ground-truth sample, ``K x 2 x 2`` (NaN where singular)."""
    refs = reference_points(truth, h=h)
    xt = target_at(targets, target, truth.t)
    k = truth.t.size
    out = np.full((k, 2, 2), math.nan)
    n = cfg.sensors
    q = np.asarray(cfg.q.get(target, (0.0, 0.0, 0.0)), dtype=np.float64)
    kb = lc.KalmanBucy(n, Q=np.array([[q[0], q[1]], [q[1], q[2]]]),
                       u_t=np.asarray(cfg.velocity.get(target, (0.0, 0.0)), dtype=np.float64), sample_dt=cfg.sample_dt)
    state: lc.KalmanState | None = None
    for s in range(k):
        total = np.zeros((2, 2))
        if np.all(np.isfinite(xt[s])):
            for r, rid in enumerate(truth.ids):
                model = cfg.models.get(int(rid))
                if model is None or not truth.active[s, r] or not np.all(np.isfinite(refs[s, r])):
                    continue
                if cfg.trackers is not None and int(rid) not in cfg.trackers.get(target, ()):
                    continue
                x_lin = np.asarray(cfg.x_lin, dtype=np.float64) if cfg.x_lin is not None else xt[s]
                if float(np.linalg.norm(refs[s, r] - xt[s])) == 0.0:
                    continue
                total += lc.information(model, refs[s, r], xt[s], x_lin).Y
        if cfg.scheme == "kalman" and state is not None:
            state = kb.step(state, total / n, np.zeros(2), np.zeros((2, 2)), np.zeros((2, 2)),
                            max(float(truth.t[s] - truth.t[s - 1]), 1e-9))
            out[s] = state.P
            continue
        p, _ = lc.fuse([total], [np.zeros(2)])
        if p is not None:
            out[s] = p
            if cfg.scheme == "kalman":
                state = lc.KalmanState(p, np.zeros(2), np.zeros((2, 2)), np.zeros((2, 2)))
    return out


def bearing_geometry(points: FloatArray, target: FloatArray, a1: Sequence[float]) -> dict[str, Any]:
    """Bearings (deg, ``angle(p_k - x_t)``), spread, gaps between consecutive bearings (deg) and the
    ranges against the sweet spots ``a1`` for the sensors at ``points`` (``k x 2``) about ``target``."""
    d = np.asarray(points, dtype=np.float64) - np.asarray(target, dtype=np.float64)
    th = np.arctan2(d[:, 1], d[:, 0])
    r = np.hypot(d[:, 0], d[:, 1])
    srt = np.sort(np.mod(th, 2 * math.pi))
    gaps = np.diff(np.concatenate([srt, srt[:1] + 2 * math.pi])) if srt.size > 1 else np.zeros(0)
    a = np.asarray(a1, dtype=np.float64)
    return {
        "bearings_deg": np.degrees(th).tolist(),
        "spread": float(abs(np.exp(2j * th).sum()) / max(th.size, 1)),
        "gaps_deg": np.degrees(np.sort(gaps)).tolist(),
        "ranges_m": r.tolist(),
        "range_rel_error": (np.abs(r - a) / a).tolist(),
    }


def _finite(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def _geomean(v: FloatArray) -> float | None:
    ok = v[np.isfinite(v) & (v > 0)]
    return float(np.exp(np.mean(np.log(ok)))) if ok.size else None


def _p_matrix(v: FloatArray) -> FloatArray:
    return np.array([[v[0], v[1]], [v[1], v[2]]])


def localization_summary(truth: GroundTruth, targets: TargetTruth, estimates: Mapping[int, BlockSeries],
                         covariances: Mapping[int, BlockSeries], cfg: LocalizationConfig, *,
                         h: float = 0.0) -> dict[str, Any]:
    """Per target: each agent's estimate error and ``P`` against the centralized one, and the
    sensors' geometry about the target (module docstring). ``estimates`` / ``covariances``: target
    id -> the ``target_<id>`` / ``target_<id>_P`` blocks."""
    refs = reference_points(truth, h=h)
    t0 = float(truth.t[0]) + cfg.transient
    last = truth.t.size - 1
    # groups: each active robot's nearest target at the end
    ends = {tid: target_at(targets, tid, truth.t[-1:])[0] for tid in targets.ids}
    robots = [r for r, rid in enumerate(truth.ids) if truth.active[last, r] and int(rid) in cfg.models]
    nearest = {}
    for r in robots:
        dists = {tid: float(np.linalg.norm(refs[last, r] - xy)) for tid, xy in ends.items() if np.all(np.isfinite(xy))}
        if dists:
            nearest[int(truth.ids[r])] = min(dists, key=lambda k: dists[k])
    out_targets = []
    for tid in targets.ids:
        if tid not in estimates:
            continue
        pc = central_covariance(truth, targets, tid, cfg, h=h)
        est = estimates[tid]
        cov = covariances.get(tid)
        agents = []
        for aid in est.agents:
            te, xe = est.of(aid)
            x_true = target_at(targets, tid, te)
            err = np.linalg.norm(xe[:, :2] - x_true, axis=1)
            late = te >= t0
            row: dict[str, Any] = {
                "id": aid,
                "estimates": int(np.sum(np.all(np.isfinite(xe[:, :2]), axis=1))),
                "final_error_m": _finite(float(err[-1])) if err.size else None,
                "mean_error_m": _finite(float(np.nanmean(err[late]))) if np.any(late & np.isfinite(err)) else None,
                "max_error_m": _finite(float(np.nanmax(err[late]))) if np.any(late & np.isfinite(err)) else None,
            }
            if cov is not None and aid in cov.agents:
                tp, pv = cov.of(aid)
                idx = held_truth_index(truth.t, tp)
                rel = np.full(tp.size, math.nan)
                det_i = np.full(tp.size, math.nan)
                for e in range(tp.size):
                    if idx[e] < 0 or not np.all(np.isfinite(pv[e])) or not np.all(np.isfinite(pc[idx[e]])):
                        continue
                    pm = _p_matrix(pv[e])
                    det_i[e] = float(np.linalg.det(pm))
                    rel[e] = float(np.linalg.norm(pm - pc[idx[e]]) / np.linalg.norm(pc[idx[e]]))
                lp = tp >= t0
                ok = rel <= cfg.tolerance  # NaN: outside
                bad = np.flatnonzero(lp & ~ok)
                settle = None
                if np.any(lp):
                    first = int(np.flatnonzero(lp)[0])
                    after = bad[-1] + 1 if bad.size else first
                    settle = float(tp[after]) if after < tp.size else None
                row.update({
                    "P_rel_error_final": _finite(float(rel[-1])) if rel.size else None,
                    "P_rel_error_max_after_transient": _finite(float(np.nanmax(rel[lp])))
                    if np.any(lp & np.isfinite(rel)) else None,
                    "P_within_tolerance_fraction": float(np.mean(ok[lp])) if np.any(lp) else None,
                    "P_within_tolerance_from_s": settle,
                    "det_P_final": _finite(float(det_i[-1])) if det_i.size else None,
                })
            agents.append(row)
        if cfg.trackers is not None:
            group = [r for r in robots if int(truth.ids[r]) in cfg.trackers.get(tid, ())]
        elif len(targets.ids) > 1:
            group = [r for r in robots if nearest.get(int(truth.ids[r])) == tid]
        else:
            group = robots
        geo: dict[str, Any] = {}
        if group and np.all(np.isfinite(ends[tid])):
            geo = bearing_geometry(refs[last, group], ends[tid], [cfg.models[int(truth.ids[r])].a1 for r in group])
            series = []
            xt = target_at(targets, tid, truth.t)
            for s in range(truth.t.size):
                if truth.t[s] >= t0 and np.all(np.isfinite(xt[s])) and np.all(np.isfinite(refs[s, group])):
                    d = refs[s, group] - xt[s]
                    series.append(abs(np.exp(2j * np.arctan2(d[:, 1], d[:, 0])).sum()) / len(group))
            geo["spread_mean_after_transient"] = float(np.mean(series)) if series else None
        finite_pc = np.flatnonzero(np.all(np.isfinite(pc.reshape(pc.shape[0], -1)), axis=1))
        errs = [a["max_error_m"] for a in agents if a["max_error_m"] is not None]
        det_c = np.array([np.linalg.det(m) if np.all(np.isfinite(m)) else math.nan for m in pc])
        out_targets.append({
            "id": tid,
            "group": [int(truth.ids[r]) for r in group],
            "det_P_central_final": float(np.linalg.det(pc[finite_pc[-1]])) if finite_pc.size else None,
            # det P over the run: its mean, its geometric mean after the transient (the mean is the
            # first readings'), and the value at a few times, for comparing runs or teams
            "det_P_central_mean": _finite(float(np.nanmean(det_c))) if np.any(np.isfinite(det_c)) else None,
            "det_P_central_geomean_after_transient": _geomean(det_c[truth.t >= t0]),
            "det_P_central_at": {f"{tt:g}": _finite(float(det_c[min(int(np.searchsorted(truth.t, tt)), last)]))
                                 for tt in (1.0, 2.0, 5.0, 10.0, 20.0, 50.0) if tt <= truth.t[-1]},
            "P_central_final": pc[finite_pc[-1]].tolist() if finite_pc.size else None,
            "error_bound_m": max(errs) if errs else None,
            "agents": agents,
            **geo,
        })
    return {"scheme": cfg.scheme, "n": cfg.sensors, "transient_s": cfg.transient, "tolerance": cfg.tolerance,
            "targets": out_targets}
