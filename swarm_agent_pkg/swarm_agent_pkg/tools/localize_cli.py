"""Cooperative target localization (thesis Ch. 6) in one process: ``./scripts/swarm localize``.

Every sensor runs the decentralized fusion of :mod:`swarm_agent_pkg.core.localization` (a PI
average-consensus estimator on its information ``[Y11, Y12, Y22, y1, y2]``, then one-time fusion
(6.23-6.24) or a Kalman-Bucy filter (6.33-6.44)) and moves by the gradient law (6.10) of
``det P`` or ``tr P``, as a synchronous network over the disc graph of ``--radius``
(:func:`~swarm_agent_pkg.core.localization.simulate_localization`), for ``--duration`` seconds
in steps of ``--dt``. Units and sensor parameters are the thesis's by default (lengths in its
unit, ``a0 = 0.3528``, ``a1 = 15.625``, ``a2 = 0.0008``, ``alpha = 5``, ``Gamma = 20 I``); the
consensus gains, the gain and the step default to those of ``simulate_localization``
(:data:`CORE_DEFAULTS`: ``gamma = K_p = K_i = 10``, not the thesis's ``K_p = 50, K_i = 0.5``,
which are stable on three sensors only below ``dt = 0.013 s``). Prints one JSON object on stdout::

    {"n": 3, "scheme": "onetime", "cost": "det", "gain": 20.0, "duration_s": 60.0, "dt_s": 0.01,
     "seed": 0, "steps": 6000, "radius": null, "max_speed": null, "linearize": null,
     "consensus": {"gamma": 10.0, "kp": 10.0, "ki": 10.0, "spectral_radius": 0.9048,
                   "min_real_eigenvalue": 0.81},
     "models": [{"kind": "range_bearing", "a0": 0.3528, "a1": 15.625, "a2": 0.0008,
                 "alpha": 5.0, "range_max": null}, ...],
     "targets_start": [[100, 100]], "velocities": [[0.1, 0.1]], "q": [[0.05, 0.05]],
     "sensors_start": [[x, y], ...], "sensors_final": [[x, y], ...],
     "target_final": [x, y], "targets_final": [[x, y], ...],
     "estimates_final": [[x, y] or null, ...], "P_final": [[[..], [..]] or null, ...],
     "P_central_final": [[..], [..]], "det_P_final": [...], "det_P_central_final": ...,
     "det_P_central_mean": ..., "P_rel_error_final": ..., "estimate_error_final": [...],
     "bearings_deg": [...], "spread": ..., "ranges_final": [...], "range_error_rel": ...,
     "per_target": [{...the same per-target keys for every target...}, ...]}

The keys from ``target_final`` to ``range_error_rel`` are about the first target; ``per_target``
has them (``target_final`` to ``range_error_rel``) for every target, the first one equal to the
top level:

* ``estimates_final``, ``P_final``: each agent's ``x^_i`` and ``P_i`` at the end (null while an
  agent has none); ``P_central_final``: the centralized ``P`` of the same scheme from the true
  information at the sensors' positions (one-time ``(sum_i Y_i)^-1``; Kalman: the centralized
  Kalman-Bucy filter). ``det_P_final`` / ``det_P_central_final``: their determinants;
  ``det_P_central_mean``: the time mean of ``det P_central`` over the run.
* ``P_rel_error_final``: ``max_i ||P_i - P_central||_F / ||P_central||_F`` (null if an agent has
  no ``P_i``); ``estimate_error_final``: each agent's distance to the true target.
* ``bearings_deg``: each sensor's angle ``angle(p_i - x_t)`` about the true target, in degrees;
  ``spread = |sum_k exp(2j theta_k)| / n`` (0 at the D-optimal geometry of identical
  range-bearing sensors, e.g. 60 degrees apart for three); ``ranges_final``: ``|p_i - x_t|``;
  ``range_error_rel = max_i |r_i - a1_i| / a1_i`` over the sensors with ``a1_i > 0`` (null if none).
* ``consensus``: the PI gains and, for the communication graph at the start, the per-step
  contraction of the estimator's synchronous update (``spectral_radius``, the core's
  :func:`~swarm_agent_pkg.core.estimators.consensus_radius`: the largest eigenvalue modulus over
  the non-zero Laplacian modes and the forgetting ``exp(-gamma dt)`` of the mean) and the most
  negative real part of those modes' eigenvalues (``min_real_eigenvalue``,
  :func:`~swarm_agent_pkg.core.estimators.consensus_eigenvalues`; null for a graph without edges).
* Non-finite values are null; ``radius`` null means the complete graph.

Inputs:

* ``--sensors FILE``: one sensor per line, ``x y [model] [key=value ...]``; blank lines and
  ``#`` comments are ignored. ``model`` is ``range_bearing`` (alias ``rb``, the default) or
  ``range_only`` (alias ``ro``); the ``key=value`` pairs override ``a0``, ``a1``, ``a2``,
  ``alpha`` (range-bearing only) and ``range_max`` (``inf`` allowed) of that sensor
  (heterogeneous sensors, thesis Sec. 6.5). At least one sensor. Errors name the file, the
  line and the offending token.
* ``--target X,Y``: a target's start; repeat it for several targets (the sensors then blend
  their controls with equal weights, 6.49). ``--velocity VX,VY`` (the target's known velocity
  ``u_t``) and ``--q QX,QY`` (process noise ``Q = diag(qx, qy)``, per second) are given once
  for all targets or once per target, in the order of ``--target``.
* ``--linearize X,Y``: a fixed range-only linearisation point for every target (the thesis:
  (100, 100)). Without it each range-only agent linearises at its own estimate; until it has
  one (from the consensus, that is from the range-bearing sensors) it has no input, so a
  network of range-only sensors alone never gets an estimate without ``--linearize``. The
  centralized ``P`` linearises at the fixed point, or else at the true target.
* ``--consensus GAMMA,KP,KI``: the PI consensus gains (1/s). The core's estimator has no
  stability cap: when its update diverges on the starting graph at this ``--dt`` the command
  refuses (exit 2; the core would raise too) and names the largest stable ``--dt`` (on the
  complete graph of ``n`` sensors the default gains are stable below about 0.075 s for
  ``n = 2``, 0.031 s for 4, 0.011 s for 10; the thesis's ``10,50,0.5`` below 0.013 s for 3 and
  0.010 s for 4). When it is stable but rings (an eigenvalue below -0.9 per step, noise
  amplified ``1 / (1 - e^2)`` times in variance in that mode) it warns. With a finite
  ``--radius`` it also warns if the complete graph (the densest the sensors can form) would be
  unstable.
* ``--out DIR`` (created if missing): also writes ``localize.json`` (the JSON above, with
  ``files`` and ``static_run``), ``localize.csv`` (one row per sample: ``t_s``, per target
  ``target_<j>_x, target_<j>_y``, per sensor ``sensor_<i>_x, sensor_<i>_y``, per target and
  agent ``est_<j>_<i>_x, est_<j>_<i>_y, detP_<j>_<i>``, per target ``detP_central_<j>``; NaN
  where an agent has no estimate) and the PNGs of thesis Figs 6.2-6.4: ``trajectories.png``
  (sensor and target paths, start and end markers, equal axes), ``uncertainty.png``
  (``det P_i`` of every agent against ``det P_central`` over time, log scale) and
  ``static_vs_mobile.png`` (``det P`` and the estimate error over time for static sensors
  against mobile ones, Fig 6.4). The static run is a second run of the same set-up with
  gain 0 and the same seed, so ``--out`` doubles the run time (not with ``--gain 0``, where the
  run is its own static run); its numbers are in ``static_run`` of the JSON (``gain``,
  ``sensors_final``, ``target_final``, ``targets_final``, ``det_P_final``, ``det_P_central_final``,
  ``det_P_central_mean``, ``estimate_error_final``, and ``per_target``). The same seed gives the
  same target path (the draws do not depend on where the sensors are, while they all see it).

A value of a list option may start with a minus (``--target -5,3``; argparse alone would take
``-5,3`` for an option).

A sensor without neighbours (a single one, or one alone within ``--radius``) fuses only its own
readings: its consensus input is its own, so its P_i is its own measurement's.

Progress lines on stderr once a run takes more than a few seconds (measured: about 0.7 ms per
sensor and step with one target for one-time, twice that for Kalman). Exit status: 0 on success, 2 for bad
arguments or a bad file (the message names the argument, or the file, the line and the token),
1 if the core fails during the run (the message says why).
"""

from __future__ import annotations

import argparse
import inspect
import json
import math
import re
import sys
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np
import numpy.typing as npt

from swarm_agent_pkg.core.estimators import consensus_eigenvalues, consensus_radius
from swarm_agent_pkg.core.graph import laplacian
from swarm_agent_pkg.core.localization import (
    COSTS,
    SCHEMES,
    LocalizationRun,
    SensorModel,
    TargetSpec,
    polar,
    radius_adjacency,
    simulate_localization,
)
from swarm_agent_pkg.tools.cli_util import InputError, Progress, data_lines, finite_or_none, nonnegative_int, ranged
from swarm_common import cli
from swarm_common.validate import CoreValueError

__all__ = ["CORE_DEFAULTS", "MODEL_ALIASES", "SensorLine", "largest_stable_dt", "main",
           "min_real_eigenvalue", "read_sensors"]

PROG = "swarm localize"

#: the model names of the sensors file and what they mean
MODEL_ALIASES = {"range_bearing": "range_bearing", "rb": "range_bearing", "range_only": "range_only",
                 "ro": "range_only"}
#: the parameters a sensor line may override
MODEL_KEYS = ("a0", "a1", "a2", "alpha", "range_max")
MAX_DURATION_S = 3600.0
MAX_DT_S = 1.0
#: the run keeps every sample in memory (about 0.1 kB per sensor and target): a limit on the steps
MAX_STEPS = 200_000
#: a consensus eigenvalue below minus this (per step) rings: the command warns
RINGING = 0.9

FloatArray = npt.NDArray[np.float64]

#: the core's defaults of simulate_localization for the consensus gains (1/s), the gain and the step
CORE_DEFAULTS: dict[str, float] = {
    k: float(inspect.signature(simulate_localization).parameters[k].default)
    for k in ("gamma", "kp", "ki", "gain", "dt")
}


@dataclass(frozen=True)
class SensorLine:
    """One sensor of the sensors file: its start, its model and the line it came from."""

    position: tuple[float, float]
    model: SensorModel
    line: int


def read_sensors(path: Path) -> list[SensorLine]:
    """The sensors of a sensors file (module docstring), in file order.

    Raises:
        InputError: for a line that is not ``x y [model] [key=value ...]``, an unknown model
            or key, a repeated key, ``alpha`` on a range-only sensor, a value the sensor model
            rejects, or a file without sensors; the message names the file, the line and the token.
    """
    sensors = []
    for lineno, line in data_lines(path):
        where = f"{path}: line {lineno}"
        parts = line.split()
        if len(parts) < 2 or "=" in parts[0] or "=" in parts[1]:
            raise InputError(f"{where}: expected 'x y [model] [key=value ...]', got {line!r}")
        xy = []
        for tok in parts[:2]:
            v = _float(tok)
            if v is None or not math.isfinite(v):
                raise InputError(f"{where}: expected a finite number for the position, got {tok!r}")
            xy.append(v)
        rest = parts[2:]
        kind = "range_bearing"
        if rest and "=" not in rest[0]:
            if rest[0] not in MODEL_ALIASES:
                raise InputError(f"{where}: unknown sensor model {rest[0]!r} "
                                 f"(expected one of {', '.join(MODEL_ALIASES)})")
            kind = MODEL_ALIASES[rest[0]]
            rest = rest[1:]
        params: dict[str, float] = {}
        for tok in rest:
            key, eq, val = tok.partition("=")
            if not eq:
                raise InputError(f"{where}: expected key=value after the model, got {tok!r}")
            if key not in MODEL_KEYS:
                raise InputError(f"{where}: unknown parameter {key!r} in {tok!r} (expected one of "
                                 f"{', '.join(MODEL_KEYS)})")
            if key in params:
                raise InputError(f"{where}: parameter {key!r} given twice ({tok!r})")
            if key == "alpha" and kind == "range_only":
                raise InputError(f"{where}: {tok!r}: alpha (the bearing variance factor) is for "
                                 "range_bearing sensors, not range_only")
            v = _float(val)
            if v is None:
                raise InputError(f"{where}: expected a number in {tok!r}")
            params[key] = v
        try:
            model = SensorModel(kind, **params)  # type: ignore[arg-type]
        except CoreValueError as exc:
            key = str(exc).split(":", 1)[0]
            tok = next((t for t in rest if t.partition("=")[0] == key), line)
            raise InputError(f"{where}: {tok!r}: {exc}") from None
        sensors.append(SensorLine((xy[0], xy[1]), model, lineno))
    if not sensors:
        raise InputError(f"{path}: no sensors (expected one 'x y [model] [key=value ...]' per line)")
    return sensors


def _float(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


# ------------------------------------------------------------------ consensus stability
def min_real_eigenvalue(gamma: float, kp: float, ki: float, dt: float, lams: Sequence[float]) -> float:
    """The most negative real part of the eigenvalues over the modes ``lams`` (NaN for none)."""
    if not lams:
        return math.nan
    return float(np.min(consensus_eigenvalues(gamma, kp, ki, dt, lams).real))


def _laplacian_modes(positions: FloatArray, radius: float) -> list[float]:
    """The non-zero eigenvalues of the (unweighted) Laplacian of the disc graph of ``radius``."""
    return [float(v) for v in np.linalg.eigvalsh(laplacian(radius_adjacency(positions, radius))) if v > 1e-9]


def largest_stable_dt(gamma: float, kp: float, ki: float, lams: Sequence[float], below: float, *,
                      ringing: float | None = None) -> float | None:
    """About the largest ``dt <= below`` at which every mode of ``lams`` is stable (bisection), or None.

    With ``ringing``: also no eigenvalue's real part below ``-ringing``.
    """

    def ok(dt: float) -> bool:
        low = min_real_eigenvalue(gamma, kp, ki, dt, lams)
        return consensus_radius(gamma, kp, ki, dt, lams) < 1.0 and (ringing is None or not low < -ringing)

    lo, hi = 0.0, below
    if ok(hi):
        return hi
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if ok(mid):
            lo = mid
        else:
            hi = mid
    return lo if lo > 0.0 else None


# ------------------------------------------------------------------ the run and its report
def _vec(a: object) -> list[float | None] | None:
    """A vector as a list, or None when it has no finite value (an agent without an estimate)."""
    arr = np.asarray(a, dtype=np.float64)
    if not np.any(np.isfinite(arr)):
        return None
    return [finite_or_none(v) for v in arr.reshape(-1)]


def _mat(a: object) -> list[list[float | None]] | None:
    arr = np.asarray(a, dtype=np.float64)
    if not np.any(np.isfinite(arr)):
        return None
    return [[finite_or_none(v) for v in row] for row in arr]


def _det(p: FloatArray) -> float:
    """``det`` of a 2 x 2 matrix (NaN if it has a NaN)."""
    return float(p[0, 0] * p[1, 1] - p[0, 1] * p[1, 0])


def det_series(run: LocalizationRun) -> tuple[FloatArray, FloatArray]:
    """``det P_i`` ``(T, M, n)`` and ``det P_central`` ``(T, M)`` over the run (NaN where missing)."""
    p, c = run.P, run.P_central
    dp = p[..., 0, 0] * p[..., 1, 1] - p[..., 0, 1] * p[..., 1, 0]
    dc = c[..., 0, 0] * c[..., 1, 1] - c[..., 0, 1] * c[..., 1, 0]
    return np.asarray(dp, dtype=np.float64), np.asarray(dc, dtype=np.float64)


def error_series(run: LocalizationRun) -> FloatArray:
    """Each agent's estimate error ``|x^_i - x_t|`` ``(T, M, n)`` (NaN where it has no estimate)."""
    d = run.estimates - run.targets[:, :, None, :]
    return np.asarray(np.hypot(d[..., 0], d[..., 1]), dtype=np.float64)


def target_report(run: LocalizationRun, j: int, models: Sequence[SensorModel]) -> dict[str, Any]:
    """The per-target part of the JSON (module docstring) for target ``j`` at the end of the run."""
    sensors = run.sensors[-1]
    xt = run.targets[-1, j]
    n = sensors.shape[0]
    pol = [polar(sensors[i], xt) for i in range(n)]
    ranges = np.array([r for r, _ in pol])
    theta = np.array([th for _, th in pol])
    spread = float(abs(np.sum(np.exp(2j * theta)))) / n
    a1 = np.array([m.a1 for m in models])
    ok = a1 > 0.0
    p_i = run.P[-1, j]
    pc = run.P_central[-1, j]
    dets = [_det(p_i[i]) for i in range(n)]
    rel: float | None = None
    if np.all(np.isfinite(p_i)) and np.all(np.isfinite(pc)):
        ref = float(np.linalg.norm(pc))
        rel = max(float(np.linalg.norm(p_i[i] - pc)) for i in range(n)) / ref if ref > 0.0 else None
    _, dc = det_series(run)
    dcj = dc[:, j][np.isfinite(dc[:, j])]
    err = error_series(run)[-1, j]
    return {
        "target_final": _vec(xt),
        "estimates_final": [_vec(run.estimates[-1, j, i]) for i in range(n)],
        "P_final": [_mat(p_i[i]) for i in range(n)],
        "P_central_final": _mat(pc),
        "det_P_final": [finite_or_none(d) for d in dets],
        "det_P_central_final": finite_or_none(_det(pc)),
        "det_P_central_mean": finite_or_none(np.mean(dcj)) if dcj.size else None,
        "P_rel_error_final": None if rel is None else finite_or_none(rel),
        "estimate_error_final": [finite_or_none(e) for e in err],
        "bearings_deg": [finite_or_none(math.degrees(th)) for th in theta],
        "spread": finite_or_none(spread),
        "ranges_final": [finite_or_none(r) for r in ranges],
        "range_error_rel": finite_or_none(np.max(np.abs(ranges[ok] - a1[ok]) / a1[ok])) if np.any(ok) else None,
    }


def _model_dict(m: SensorModel) -> dict[str, Any]:
    return {"kind": m.kind, "a0": m.a0, "a1": m.a1, "a2": m.a2,
            "alpha": m.alpha if m.kind == "range_bearing" else None, "range_max": finite_or_none(m.range_max)}


@dataclass(frozen=True)
class Setup:
    """Everything one run needs, from the command line and the sensors file."""

    sensors: list[SensorLine]
    targets: list[TargetSpec]
    scheme: str
    cost: str
    gain: float
    duration: float
    dt: float
    seed: int
    radius: float
    gamma: float
    kp: float
    ki: float
    linearize: tuple[float, float] | None
    max_speed: float = math.inf

    @property
    def models(self) -> list[SensorModel]:
        return [s.model for s in self.sensors]

    def run(self, gain: float, label: str) -> LocalizationRun:
        progress = Progress("localize", self.duration, label)
        with np.errstate(all="ignore"):
            out = simulate_localization(
                np.array([s.position for s in self.sensors], dtype=np.float64), self.models, self.targets,
                scheme=cast(Any, self.scheme), cost_kind=cast(Any, self.cost), gain=gain, gamma=self.gamma,
                kp=self.kp, ki=self.ki, dt=self.dt, t_end=self.duration, radius=self.radius, seed=self.seed,
                x_lin=self.linearize, max_speed=self.max_speed, progress=progress.at)
        progress.done()
        return out


def report(setup: Setup, run: LocalizationRun, modes: tuple[float, float]) -> dict[str, Any]:
    """The command's JSON object (module docstring) from a finished run."""
    m_t = len(setup.targets)
    per = [target_report(run, j, setup.models) for j in range(m_t)]
    out: dict[str, Any] = {
        "n": len(setup.sensors),
        "scheme": setup.scheme,
        "cost": setup.cost,
        "gain": setup.gain,
        "duration_s": setup.duration,
        "dt_s": setup.dt,
        "seed": setup.seed,
        "steps": len(run.t) - 1,
        "radius": finite_or_none(setup.radius),
        "max_speed": finite_or_none(setup.max_speed),
        "linearize": None if setup.linearize is None else list(setup.linearize),
        "consensus": {"gamma": setup.gamma, "kp": setup.kp, "ki": setup.ki,
                      "spectral_radius": finite_or_none(modes[0]), "min_real_eigenvalue": finite_or_none(modes[1])},
        "models": [_model_dict(m) for m in setup.models],
        "targets_start": [list(t.start) for t in setup.targets],
        "velocities": [list(t.velocity) for t in setup.targets],
        "q": [[t.Q[0][0], t.Q[1][1]] for t in setup.targets],
        "sensors_start": [list(s.position) for s in setup.sensors],
        "sensors_final": [_vec(p) for p in run.sensors[-1]],
        "targets_final": [_vec(x) for x in run.targets[-1]],
    }
    out.update(per[0])
    out["per_target"] = per
    return out


def static_report(run: LocalizationRun) -> dict[str, Any]:
    """The static run's numbers (``static_run`` of the JSON with ``--out``), per target."""
    dp, dc = det_series(run)
    err = error_series(run)
    per = []
    for j in range(run.targets.shape[1]):
        dcj = dc[:, j][np.isfinite(dc[:, j])]
        per.append({"det_P_final": [finite_or_none(d) for d in dp[-1, j]],
                    "det_P_central_final": finite_or_none(dc[-1, j]),
                    "det_P_central_mean": finite_or_none(np.mean(dcj)) if dcj.size else None,
                    "estimate_error_final": [finite_or_none(e) for e in err[-1, j]]})
    return {"gain": 0.0, "sensors_final": [_vec(p) for p in run.sensors[-1]],
            "targets_final": [_vec(x) for x in run.targets[-1]], "target_final": _vec(run.targets[-1, 0]),
            **per[0], "per_target": per}


# ------------------------------------------------------------------ files
def write_csv(path: Path, run: LocalizationRun) -> None:
    """One row per sample (module docstring for the columns)."""
    n, m_t = run.sensors.shape[1], run.targets.shape[1]
    dp, dc = det_series(run)
    cols = ["t_s"]
    data = [run.t[:, None]]
    for j in range(m_t):
        cols += [f"target_{j}_x", f"target_{j}_y"]
        data.append(run.targets[:, j, :])
    for i in range(n):
        cols += [f"sensor_{i}_x", f"sensor_{i}_y"]
        data.append(run.sensors[:, i, :])
    for j in range(m_t):
        for i in range(n):
            cols += [f"est_{j}_{i}_x", f"est_{j}_{i}_y", f"detP_{j}_{i}"]
            data += [run.estimates[:, j, i, :], dp[:, j, i, None]]
    for j in range(m_t):
        cols.append(f"detP_central_{j}")
        data.append(dc[:, j, None])
    np.savetxt(path, np.hstack(data), delimiter=",", header=",".join(cols), comments="", fmt="%.10g")


def _colors(n: int) -> list[Any]:
    import matplotlib.pyplot as plt

    cmap = plt.get_cmap("tab10" if n <= 10 else "viridis")
    return [cmap(i if n <= 10 else i / max(n - 1, 1)) for i in range(n)]


def plot_trajectories(path: Path, run: LocalizationRun, models: Sequence[SensorModel], title: str) -> None:
    """Sensor and target paths with start (hollow) and end (filled) markers, equal axes (Fig 6.2)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    n, m_t = run.sensors.shape[1], run.targets.shape[1]
    colors = _colors(n)
    fig, ax = plt.subplots(figsize=(7.5, 7.0))
    for i in range(n):
        s = run.sensors[:, i, :]
        label = f"sensor {i} ({models[i].kind})" if n <= 10 else None
        ax.plot(s[:, 0], s[:, 1], lw=1.4, color=colors[i], label=label)
        ax.plot(s[0, 0], s[0, 1], "o", mfc="none", mec=colors[i], ms=8)
        ax.plot(s[-1, 0], s[-1, 1], "o", color=colors[i], ms=7)
    a1s = sorted({m.a1 for m in models if m.a1 > 0.0})
    for j in range(m_t):
        x = run.targets[:, j, :]
        ax.plot(x[:, 0], x[:, 1], "k-", lw=1.2, label="target path" if j == 0 else None)
        ax.plot(x[0, 0], x[0, 1], "kx", ms=9, mew=2, label="target start" if j == 0 else None)
        ax.plot(x[-1, 0], x[-1, 1], "k*", ms=12, label="target end" if j == 0 else None)
        for a1 in a1s:
            circ = Circle((float(x[-1, 0]), float(x[-1, 1])), a1, fill=False, ls=":", color="0.5", lw=1.0)
            ax.add_patch(circ)
    ax.plot([], [], "o", mfc="none", mec="0.3", label="sensor start")
    ax.plot([], [], "o", color="0.3", label="sensor end")
    if a1s:
        ax.plot([], [], ":", color="0.5", label="sweet spot r = a1 about the target's end")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (length unit of the sensor model)")
    ax.set_ylabel("y")
    ax.set_title(title, fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_uncertainty(path: Path, run: LocalizationRun, title: str) -> None:
    """``det P_i`` of every agent against ``det P_central`` over time, log scale, one panel per target (Fig 6.3)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n, m_t = run.sensors.shape[1], run.targets.shape[1]
    dp, dc = det_series(run)
    colors = _colors(n)
    fig, axes = plt.subplots(m_t, 1, figsize=(9.0, 4.2 * m_t), squeeze=False)
    for j in range(m_t):
        ax = axes[j, 0]
        for i in range(n):
            y = np.where(dp[:, j, i] > 0.0, dp[:, j, i], np.nan)
            ax.plot(run.t, y, lw=1.2, color=colors[i], label=f"agent {i}: det $P_i$" if n <= 10 else None)
        ax.plot(run.t, np.where(dc[:, j] > 0.0, dc[:, j], np.nan), "k--", lw=1.6, label="centralized det $P$")
        if np.any(dp[:, j] > 0.0) or np.any(dc[:, j] > 0.0):
            ax.set_yscale("log")
        ax.set_xlabel("time t (s)")
        ax.set_ylabel("det P (length$^4$)")
        ax.set_title(f"target {j}: " + title if m_t > 1 else title, fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _running_mean(y: FloatArray, window: int) -> FloatArray:
    """The trailing mean over ``window`` samples, ignoring NaN (NaN where the window has none)."""
    ok = np.isfinite(y)
    c = np.concatenate([[0.0], np.cumsum(np.where(ok, y, 0.0))])
    k = np.concatenate([[0], np.cumsum(ok)])
    idx = np.arange(1, y.size + 1)
    lo = np.maximum(idx - window, 0)
    cnt = k[idx] - k[lo]
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(cnt > 0, (c[idx] - c[lo]) / np.maximum(cnt, 1), np.nan)
    return np.asarray(out, dtype=np.float64)


def plot_static_vs_mobile(path: Path, mobile: LocalizationRun, static: LocalizationRun, gain: float,
                          title: str) -> None:
    """``det P`` and the mean estimate error over time, static (gain 0) against mobile sensors (Fig 6.4)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    m_t = mobile.targets.shape[1]
    dt = float(mobile.t[1] - mobile.t[0]) if mobile.t.size > 1 else 1.0
    window_s = min(1.0, float(mobile.t[-1]) / 10.0) or dt
    window = max(1, round(window_s / dt))
    window_s = window * dt
    fig, axes = plt.subplots(m_t, 2, figsize=(12.0, 4.2 * m_t), squeeze=False)
    for j in range(m_t):
        ax_p, ax_e = axes[j, 0], axes[j, 1]
        for run, name, color in ((static, "static ($\\Gamma$ = 0)", "tab:red"),
                                 (mobile, f"mobile ($\\Gamma$ = {gain:g} I)", "tab:blue")):
            dp, dc = det_series(run)
            with warnings.catch_warnings():  # an all-NaN sample (no agent has an estimate yet) stays NaN
                warnings.simplefilter("ignore", RuntimeWarning)
                mean_dp = np.nanmean(np.where(dp[:, j] > 0.0, dp[:, j], np.nan), axis=1)
                mean_err = np.nanmean(error_series(run)[:, j], axis=1)
            ax_p.plot(run.t, np.where(dc[:, j] > 0.0, dc[:, j], np.nan), "-", color=color, lw=1.6,
                      label=f"{name}: centralized det $P$")
            ax_p.plot(run.t, mean_dp, "--", color=color, lw=1.0, label=f"{name}: mean of the agents' det $P_i$")
            ax_e.plot(run.t, mean_err, "-", color=color, lw=0.5, alpha=0.35)
            ax_e.plot(run.t, _running_mean(mean_err, window), "-", color=color, lw=1.6,
                      label=f"{name}: mean agent estimate error ({window_s:g} s running mean; thin: raw)")
        ax_p.set_yscale("log")
        ax_p.set_xlabel("time t (s)")
        ax_p.set_ylabel("det P (length$^4$)")
        ax_e.set_xlabel("time t (s)")
        ax_e.set_ylabel("$|\\hat x_i - x_t|$ (length)")
        for ax in (ax_p, ax_e):
            ax.grid(True, which="both", alpha=0.3)
            ax.legend(fontsize=7)
            ax.set_title(f"target {j}: " + title if m_t > 1 else title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ------------------------------------------------------------------ arguments
def _tuple(what: str, count: int, check: Callable[[float], bool] = math.isfinite, need: str = "finite numbers",
           ) -> Callable[[str], tuple[float, ...]]:
    def parse(text: str) -> tuple[float, ...]:
        parts = text.split(",")
        vals = [_float(p.strip()) for p in parts]
        if len(parts) != count or any(v is None or not check(v) for v in vals):
            raise argparse.ArgumentTypeError(f"expected {what}: {count} comma-separated {need}, got {text!r}")
        return tuple(cast(float, v) for v in vals)

    return parse


def _nonneg(v: float) -> bool:
    return math.isfinite(v) and v >= 0.0


def _pos(v: float) -> bool:
    return math.isfinite(v) and v > 0.0


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=PROG,
        description="Decentralized cooperative target localization (thesis Ch. 6) as a synchronous network (JSON).",
    )
    p.add_argument("--sensors", type=Path, required=True, metavar="FILE",
                   help="one sensor per line: 'x y [range_bearing|rb|range_only|ro] [key=value ...]' "
                        f"(keys {', '.join(MODEL_KEYS)})")
    p.add_argument("--target", type=_tuple("X,Y", 2), action="append", required=True, metavar="X,Y",
                   help="a target's start; repeat for several targets")
    p.add_argument("--velocity", type=_tuple("VX,VY", 2), action="append", default=None, metavar="VX,VY",
                   help="target velocity u_t, once for all targets or once per target (default: 0,0)")
    p.add_argument("--q", type=_tuple("QX,QY", 2, _nonneg, "finite numbers >= 0"), action="append", default=None,
                   metavar="QX,QY", help="process noise Q = diag(qx, qy) per second, once or per target (default: 0,0)")
    p.add_argument("--scheme", choices=SCHEMES, default="onetime", help="fusion scheme (default: onetime)")
    p.add_argument("--cost", choices=COSTS, default="det", help="det (D-optimal) or trace (A-optimal) (default: det)")
    p.add_argument("--gain", type=ranged("a gain", 0.0, 1e9, "", lo_open=False), default=CORE_DEFAULTS["gain"],
                   metavar="G", help=f"motion gain Gamma = G I of (6.10); 0: static sensors "
                                     f"(default: {CORE_DEFAULTS['gain']:g})")
    p.add_argument("--duration", type=ranged("a duration", 0.0, MAX_DURATION_S, " s"), default=60.0,
                   metavar="S", help="simulated seconds (default: 60)")
    p.add_argument("--dt", type=ranged("a time step", 0.0, MAX_DT_S, " s"), default=CORE_DEFAULTS["dt"],
                   metavar="S", help=f"step of the synchronous network, s (default: {CORE_DEFAULTS['dt']:g})")
    p.add_argument("--seed", type=nonnegative_int, default=0, metavar="N", help="seed of the noise (default: 0)")
    p.add_argument("--max-speed", type=ranged("a speed", 0.0, math.inf, ""), default=math.inf, metavar="V",
                   help="speed limit of the sensors (length unit per s; default: inf, the thesis's kinematic "
                        "p' = u); a large gain throws the sensors while P_i is still large without one")
    p.add_argument("--radius", type=ranged("a radius", 0.0, math.inf, ""), default=math.inf, metavar="R",
                   help="communication radius of the disc graph (default: inf, the complete graph)")
    gains = tuple(CORE_DEFAULTS[k] for k in ("gamma", "kp", "ki"))
    p.add_argument("--consensus", type=_tuple("GAMMA,KP,KI", 3, _pos, "finite numbers > 0"), default=gains,
                   metavar="GAMMA,KP,KI",
                   help=f"PI consensus gains, 1/s (default: the core's {','.join(f'{g:g}' for g in gains)})")
    p.add_argument("--linearize", type=_tuple("X,Y", 2), default=None, metavar="X,Y",
                   help="fixed range-only linearisation point (the thesis: 100,100); default: each agent's estimate")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="also write localize.json, localize.csv, trajectories.png, uncertainty.png and "
                        "static_vs_mobile.png to DIR (a second, static run: twice the time)")
    return p


def _warn(msg: str) -> None:
    print(f"{PROG}: warning: {msg}", file=sys.stderr, flush=True)


def _error(msg: str) -> int:
    print(f"{PROG}: error: {msg}", file=sys.stderr)
    return 2


def _per_target(name: str, values: list[tuple[float, ...]] | None, m_t: int,
                parser: argparse.ArgumentParser) -> list[tuple[float, float]]:
    if values is None:
        return [(0.0, 0.0)] * m_t
    if len(values) == 1:
        return [(values[0][0], values[0][1])] * m_t
    if len(values) != m_t:
        parser.error(f"{name}: expected once for all targets or once per target ({m_t}), got {len(values)}")
    return [(v[0], v[1]) for v in values]


def _check_geometry(setup: Setup, path: Path) -> str | None:
    """A message for a sensor that sits on a target's start or on the linearisation point, else None."""
    for s in setup.sensors:
        for j, t in enumerate(setup.targets):
            if s.position == t.start:
                return f"{path}: line {s.line}: the sensor at {s.position[0]:g} {s.position[1]:g} sits on target " \
                       f"{j}'s start (r = 0: its bearing is undefined)"
        if s.model.kind == "range_only" and setup.linearize is not None and s.position == setup.linearize:
            return f"{path}: line {s.line}: the range_only sensor sits on the --linearize point"
    return None


#: the options whose value is a comma-separated list of numbers (which may start with a minus)
_LIST_OPTIONS = ("--target", "--velocity", "--q", "--consensus", "--linearize")
_NUMBER_LIST = re.compile(r"^-[0-9.]")


def _join_negative(argv: Sequence[str]) -> list[str]:
    """``--target -5,3`` as ``--target=-5,3``: argparse takes ``-5,3`` for an option otherwise."""
    out: list[str] = []
    i = 0
    while i < len(argv):
        if argv[i] in _LIST_OPTIONS and i + 1 < len(argv) and _NUMBER_LIST.match(argv[i + 1]):
            out.append(f"{argv[i]}={argv[i + 1]}")
            i += 2
        else:
            out.append(argv[i])
            i += 1
    return out


def _main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    parser = _parser()
    args = parser.parse_args(_join_negative(sys.argv[1:] if argv is None else argv))
    duration, dt = float(args.duration), float(args.dt)
    steps = round(duration / dt)
    if steps < 1:
        parser.error(f"--duration: expected at least one step (--dt {dt:g} s), got {duration:g}")
    if steps > MAX_STEPS:
        parser.error(f"--duration / --dt: expected at most {MAX_STEPS} steps, got {steps} "
                     f"({duration:g} s / {dt:g} s)")
    m_t = len(args.target)
    velocities = _per_target("--velocity", args.velocity, m_t, parser)
    qs = _per_target("--q", args.q, m_t, parser)
    targets = [TargetSpec((t[0], t[1]), v, ((q[0], 0.0), (0.0, q[1])))
               for t, v, q in zip(args.target, velocities, qs, strict=True)]
    try:
        sensors = read_sensors(args.sensors)
    except InputError as exc:
        return _error(str(exc))
    gamma, kp, ki = args.consensus
    lin = None if args.linearize is None else (float(args.linearize[0]), float(args.linearize[1]))
    setup = Setup(sensors, targets, args.scheme, args.cost, float(args.gain), duration, dt, args.seed,
                  float(args.radius), gamma, kp, ki, lin, float(args.max_speed))
    geometry = _check_geometry(setup, args.sensors)
    if geometry is not None:
        return _error(geometry)
    start = np.array([s.position for s in sensors], dtype=np.float64)
    # the consensus of the core is uncapped: check its update on the starting graph
    lams = _laplacian_modes(start, setup.radius)
    modes = (consensus_radius(gamma, kp, ki, dt, lams), min_real_eigenvalue(gamma, kp, ki, dt, lams))
    if modes[0] >= 1.0:
        best = largest_stable_dt(gamma, kp, ki, lams, dt)
        calm = largest_stable_dt(gamma, kp, ki, lams, dt, ringing=RINGING)
        hint = (f"the largest stable --dt is about {best:.4g} s ({calm:.4g} s without ringing, below)"
                if best is not None and calm is not None else "no --dt is stable")
        return _error(f"--dt {dt:g} with --consensus {gamma:g},{kp:g},{ki:g}: the PI consensus of the "
                      f"n = {len(sensors)} sensors diverges on the starting graph (spectral radius "
                      f"{modes[0]:.4g} >= 1 of its update); {hint}, or lower KP")
    if modes[1] < -RINGING:
        e = modes[1]
        calm = largest_stable_dt(gamma, kp, ki, lams, dt, ringing=RINGING)
        calm_hint = f"it stops ringing below --dt {calm:.4g} s" if calm is not None else "no --dt stops it"
        _warn(f"--dt {dt:g} with --consensus {gamma:g},{kp:g},{ki:g}: the PI consensus rings on the starting "
              f"graph (an eigenvalue of {e:.4g} per step; its noise is amplified {1.0 / (1.0 - e * e):.3g} times "
              "in variance): expect noisy P_i, and a large --gain can throw the sensors off; a smaller --dt or "
              f"KP helps ({calm_hint})")
    if math.isfinite(setup.radius) and len(sensors) > 1:
        grid = list(np.linspace(0.0, float(len(sensors)), 201)[1:])
        if consensus_radius(gamma, kp, ki, dt, grid) >= 1.0:
            _warn(f"--radius {setup.radius:g}: should the sensors come to form a denser graph (at most the "
                  f"complete one of {len(sensors)}), the PI consensus at --dt {dt:g} would diverge")
    if args.out is not None:
        try:
            args.out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            return _error(f"--out: cannot create {args.out}: {exc.strerror or exc}")
    try:
        run = setup.run(setup.gain, "mobile run" if args.out is not None else "run")
        static = None
        if args.out is not None:
            static = run if setup.gain == 0.0 else setup.run(0.0, "static run")
    except CoreValueError as exc:
        print(f"{PROG}: error: the run failed: {exc}", file=sys.stderr)
        return 1
    out = report(setup, run, modes)
    if args.out is not None:
        assert static is not None
        out["static_run"] = static_report(static)
        files = {"json": args.out / "localize.json", "csv": args.out / "localize.csv",
                 "trajectories": args.out / "trajectories.png", "uncertainty": args.out / "uncertainty.png",
                 "static_vs_mobile": args.out / "static_vs_mobile.png"}
        out["files"] = {k: str(v) for k, v in files.items()}
        kinds = sorted({m.kind for m in setup.models})
        title = (f"{setup.scheme} fusion, {setup.cost} P, $\\Gamma$ = {setup.gain:g} I, n = {len(sensors)} "
                 f"({'/'.join(kinds)}), {duration:g} s at dt = {dt:g} s, seed {setup.seed}")
        try:
            write_csv(files["csv"], run)
            plot_trajectories(files["trajectories"], run, setup.models, title)
            plot_uncertainty(files["uncertainty"], run, title)
            plot_static_vs_mobile(files["static_vs_mobile"], run, static, setup.gain, title)
            files["json"].write_text(json.dumps(out, indent=2) + "\n", encoding="utf-8")
        except OSError as exc:
            return _error(f"--out: cannot write to {args.out}: {exc.strerror or exc}")
    json.dump(out, sys.stdout, indent=2)
    sys.stdout.write("\n")
    return 0


def main(argv: Any = None) -> int:
    """The command line (exit codes and errors: ``swarm_common.cli``)."""
    return cli.run(PROG, _main, argv)


if __name__ == "__main__":
    sys.exit(main())
