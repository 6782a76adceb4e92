"""The numbers behind the thesis's Ch. 3 figures (3.2(c), 3.3, 3.5, 3.8).

Each ``fig3_*`` function returns a :class:`StudyTable` (one row per x-axis point). Monte-Carlo
figures draw their graphs from ``numpy.random.SeedSequence(seed)``: one child sequence per
figure and one per point, so the numbers do not depend on the order or the process in which
points are computed. Disconnected samples (tau undefined) are rejected and redrawn; the count
is reported in the ``rejected`` column.

No I/O here: progress is reported through a callback and points may be farmed out to a
``concurrent.futures.Executor`` (the tasks are module-level functions, so a process pool works).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import Executor, Future, as_completed
from dataclasses import dataclass, field
from functools import lru_cache
from typing import TypeVar

import numpy as np
import numpy.typing as npt
import scipy.linalg as sla
from scipy.linalg import lapack

from swarm_agent_pkg.core.graph_models import (
    random_ring_radius_graph,
    triangular_degree_graph,
    triangular_degree_histogram,
    watts_strogatz,
)
from swarm_agent_pkg.core.weights import circulant_eigenvalues, circulant_lp
from swarm_common.validate import CoreValueError

__all__ = [
    "FIGURES",
    "WS_PS",
    "Progress",
    "StudyConfig",
    "StudyTable",
    "fast_spectrum",
    "fig3_2c",
    "fig3_3",
    "fig3_5",
    "fig3_8",
    "full_config",
    "quick_config",
]

FloatArray = npt.NDArray[np.float64]

#: ``progress(done, total)`` after each finished x-axis point
Progress = Callable[[int, int], None]

#: redraws allowed per sample before giving up on a point
MAX_REJECTIONS = 1000

#: default rewiring probabilities of Fig 3.8: 16 points, log-spaced over 1e-3..1
WS_PS: tuple[float, ...] = tuple(float(v) for v in np.logspace(-3.0, 0.0, 16))

#: lambda_2 below this times lambda_max counts as 0 (disconnected)
_ZERO = 1e-9


@dataclass(frozen=True)
class StudyTable:
    """One figure's numbers.

    Attributes:
        name: file stem, e.g. ``"fig3_3"``.
        title: human-readable title.
        x: name of the x-axis column.
        columns: column names.
        data: ``rows x len(columns)`` float64 table.
        params: the parameters used (JSON-serialisable).
    """

    name: str
    title: str
    x: str
    columns: tuple[str, ...]
    data: FloatArray
    params: Mapping[str, object] = field(default_factory=dict)

    def column(self, name: str) -> FloatArray:
        """The column called ``name``, shape ``(rows,)``."""
        if name not in self.columns:
            raise CoreValueError(f"name: expected one of {', '.join(self.columns)}, got {name!r}")
        out: FloatArray = self.data[:, self.columns.index(name)]
        return out


@lru_cache(maxsize=16)
def _sytrd_lwork(n: int) -> int:
    work, info = lapack.dsytrd_lwork(n, lower=1)
    return max(1, int(work)) if info == 0 else max(1, 32 * n)


def fast_spectrum(weights: FloatArray) -> tuple[float, float]:
    """``(lambda_2, lambda_max)`` of the Laplacian of trusted symmetric ``weights``.

    No validation (for inner loops); ``lambda_2`` is 0 for a disconnected graph. Only the two
    eigenvalues needed are computed: one Householder tridiagonalisation (LAPACK ``dsytrd``,
    blocked) and bisection (``dstebz``) for eigenvalues 2 and n, about 30 % faster than a full
    ``eigvalsh`` and as accurate.

    Args:
        weights: ``n x n`` symmetric weights with zero diagonal, ``n >= 2``; not modified.
    """
    n = weights.shape[0]
    lap = -weights
    lap[np.diag_indices_from(lap)] = weights.sum(axis=1)
    _, d, e, _, info = lapack.dsytrd(lap, lower=1, lwork=_sytrd_lwork(n), overwrite_a=1)
    if info != 0:  # pragma: no cover - LAPACK argument error
        raise CoreValueError(f"weights: LAPACK dsytrd failed with info = {info}")
    l2, lmax = (
        float(sla.eigvalsh_tridiagonal(d, e, select="i", select_range=(i, i), check_finite=False)[0])
        for i in (1, n - 1)
    )
    return (l2 if l2 > _ZERO * max(1.0, abs(lmax)) else 0.0), lmax


def _tau(weights: FloatArray) -> float:
    l2, lmax = fast_spectrum(weights)
    return lmax / l2 if l2 > 0.0 else float("inf")


def _inverse_degree_fast(a: FloatArray) -> FloatArray:
    deg = a.sum(axis=1)
    out: FloatArray = a / (deg[:, None] + deg[None, :])
    return out


def _mean_std(values: list[float]) -> tuple[float, float]:
    arr = np.asarray(values, dtype=np.float64)
    return float(arr.mean()), float(arr.std(ddof=1)) if arr.size > 1 else 0.0


def _seedseq(seed: int | np.random.SeedSequence) -> np.random.SeedSequence:
    return seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)


def _sweep(
    task: Callable[..., list[float]],
    values: Sequence[float],
    args_of: Callable[[float, np.random.SeedSequence], tuple[object, ...]],
    ss: np.random.SeedSequence,
    progress: Progress | None,
    executor: Executor | None,
) -> list[list[float]]:
    """One row per x value, each with its own child seed (reproducible however points are split)."""
    xs = [float(v) for v in values]
    kids = ss.spawn(len(xs))
    return _run_points(task, [args_of(x, k) for x, k in zip(xs, kids, strict=True)], progress, executor)


def _run_points(
    task: Callable[..., list[float]],
    args: Sequence[tuple[object, ...]],
    progress: Progress | None,
    executor: Executor | None,
) -> list[list[float]]:
    total = len(args)
    if executor is None:
        rows = []
        for i, a in enumerate(args):
            rows.append(task(*a))
            if progress is not None:
                progress(i + 1, total)
        return rows
    futures: dict[Future[list[float]], int] = {executor.submit(task, *a): i for i, a in enumerate(args)}
    results: list[list[float]] = [[] for _ in range(total)]
    for done, fut in enumerate(as_completed(futures), start=1):
        results[futures[fut]] = fut.result()
        if progress is not None:
            progress(done, total)
    return results


# --------------------------------------------------------------------------- Fig 3.2(c)


def fig3_2c(
    *, n: int = 150, k_halves: Sequence[int] | None = None, progress: Progress | None = None
) -> StudyTable:
    """Fig 3.2(c): tau on the k-regular ring vs ``k/2`` for four weightings.

    Equal (``u_p = 1``) and distance-proportional (``u_p = p``: the arc distance between
    evenly spaced nodes at ring offset ``p``) from the closed form (3.5); optimal and optimal
    nonnegative from the LP (:func:`~swarm_agent_pkg.core.weights.circulant_lp`).

    Args:
        n: ring size (thesis: 150).
        k_halves: values of ``k/2`` (default ``1 .. (n-1)//2``).
        progress: callback ``(done, total)``.

    Returns:
        Columns ``k_half, k, tau_equal, tau_distance, tau_optimal, tau_optimal_nonnegative,
        speedup_distance, speedup_optimal, speedup_optimal_nonnegative`` (speedup = tau_equal /
        tau_scheme).
    """
    halves = list(range(1, (n - 1) // 2 + 1)) if k_halves is None else [int(h) for h in k_halves]
    rows: list[list[float]] = []
    for i, h in enumerate(halves):
        p = np.arange(1, h + 1, dtype=np.float64)
        lam_eq = circulant_eigenvalues(n, np.ones(h))[1:]
        lam_d = circulant_eigenvalues(n, p)[1:]
        t_eq = float(lam_eq.max() / lam_eq.min())
        t_d = float(lam_d.max() / lam_d.min())
        t_o = circulant_lp(n, 2 * h).tau
        t_on = circulant_lp(n, 2 * h, nonnegative=True).tau
        rows.append([h, 2 * h, t_eq, t_d, t_o, t_on, t_eq / t_d, t_eq / t_o, t_eq / t_on])
        if progress is not None:
            progress(i + 1, len(halves))
    cols = (
        "k_half",
        "k",
        "tau_equal",
        "tau_distance",
        "tau_optimal",
        "tau_optimal_nonnegative",
        "speedup_distance",
        "speedup_optimal",
        "speedup_optimal_nonnegative",
    )
    return StudyTable(
        "fig3_2c",
        f"Fig 3.2(c): k-regular ring, n = {n}",
        "k_half",
        cols,
        np.asarray(rows, dtype=np.float64).reshape(len(rows), len(cols)),
        {"n": n, "k_halves": halves},
    )

T = TypeVar("T")


@dataclass
class _Connected:
    """Draws until ``count`` connected graphs came; counts the rejected (disconnected) draws."""

    count: int
    what: str
    rejected: int = 0

    def draws(self, draw: Callable[[], T]) -> Iterator[tuple[T, float, float]]:
        """Yield ``(sample, lambda2, lambda_max)`` of connected samples (a matrix or a ``.adjacency``)."""
        got = 0
        while got < self.count:
            sample = draw()
            l2, lmax = fast_spectrum(_adjacency_of(sample))
            if l2 <= 0.0:
                self.rejected += 1
                if self.rejected > MAX_REJECTIONS * self.count:
                    raise CoreValueError(f"{self.what}: expected connected graphs, got none")
                continue
            got += 1
            yield sample, l2, lmax


def _adjacency_of(sample: object) -> FloatArray:
    adj = getattr(sample, "adjacency", sample)
    return np.asarray(adj, dtype=np.float64)


# --------------------------------------------------------------------------- Fig 3.3


def _radius_point(n: int, radius: float, samples: int, seed: np.random.SeedSequence) -> list[float]:
    rng = np.random.default_rng(seed)
    te: list[float] = []
    td: list[float] = []
    ti: list[float] = []
    deg: list[float] = []
    sampler = _Connected(samples, f"radius_deg = {radius}")
    for g, l2, lmax in sampler.draws(lambda: random_ring_radius_graph(n, radius, rng)):
        a = g.adjacency
        te.append(lmax / l2)
        td.append(_tau(a * g.distances))
        ti.append(_tau(_inverse_degree_fast(a)))
        deg.append(float(a.sum()) / n)
    e, d, i = np.asarray(te), np.asarray(td), np.asarray(ti)
    return [
        radius,
        float(np.mean(deg)),
        *_mean_std(te),
        *_mean_std(td),
        *_mean_std(ti),
        *_mean_std(list(e / d)),
        *_mean_std(list(e / i)),
        float(sampler.rejected),
    ]


def fig3_3(
    *,
    n: int = 500,
    radii_deg: Sequence[float] = (5, 10, 15, 20, 25, 30, 40, 50, 60, 75, 90),
    samples: int = 100,
    seed: np.random.SeedSequence | int = 0,
    progress: Progress | None = None,
    executor: Executor | None = None,
) -> StudyTable:
    """Fig 3.3: random radius graphs on the ring, tau vs radius for three weightings.

    ``n`` nodes uniform on the circle, linked within ``radius`` degrees of arc; equal,
    distance-proportional (arc distance) and inverse-degree weights; mean and standard
    deviation over ``samples`` connected graphs per radius.

    Args:
        n: number of nodes (thesis: 500).
        radii_deg: communication radii, degrees.
        samples: connected graphs per radius (thesis: 100).
        seed: seed or ``SeedSequence``.
        progress: callback ``(done, total)``.
        executor: optional executor for the points.

    Returns:
        Columns ``radius_deg, mean_degree, tau_{equal,distance,inverse_degree}_{mean,std},
        speedup_{distance,inverse_degree}_{mean,std}`` (per-graph ``tau_equal / tau_scheme``)
        and ``rejected`` (disconnected draws).
    """
    ss, radii = _seedseq(seed), [float(r) for r in radii_deg]
    rows = _sweep(_radius_point, radii, lambda r, kid: (n, r, samples, kid), ss, progress, executor)
    cols = (
        "radius_deg",
        "mean_degree",
        "tau_equal_mean",
        "tau_equal_std",
        "tau_distance_mean",
        "tau_distance_std",
        "tau_inverse_degree_mean",
        "tau_inverse_degree_std",
        "speedup_distance_mean",
        "speedup_distance_std",
        "speedup_inverse_degree_mean",
        "speedup_inverse_degree_std",
        "rejected",
    )
    return StudyTable(
        "fig3_3",
        f"Fig 3.3: random radius graphs on a ring, n = {n}, {samples} samples",
        "radius_deg",
        cols,
        np.asarray(rows, dtype=np.float64).reshape(len(rows), len(cols)),
        {"n": n, "radii_deg": radii, "samples": samples, "entropy": str(ss.entropy)},
    )


# --------------------------------------------------------------------------- Fig 3.5


def _degree_point(n: int, mean: int, peak: float, trials: int, seed: np.random.SeedSequence) -> list[float]:
    rng = np.random.default_rng(seed)
    hist = triangular_degree_histogram(n, mean, peak)
    at_peak = hist.counts[hist.degree == mean]
    te: list[float] = []
    ti: list[float] = []
    sampler = _Connected(trials, f"peak = {peak}")
    for a, l2, lmax in sampler.draws(lambda: triangular_degree_graph(n, mean, peak, rng)):
        te.append(lmax / l2)
        ti.append(_tau(_inverse_degree_fast(a)))
    e, i = np.asarray(te), np.asarray(ti)
    return [
        float(peak),
        float(at_peak[0]) if at_peak.size else 0.0,
        float(hist.degree.min()),
        float(hist.degree.max()),
        *_mean_std(te),
        *_mean_std(ti),
        *_mean_std(list(e / i)),
        float(sampler.rejected),
    ]


def fig3_5(
    *,
    n: int = 500,
    mean_degree: int = 50,
    peaks: Sequence[float] = (5, 6, 7, 8, 9, 10, 11, 12, 14, 16, 18, 20, 25, 30, 35, 40),
    trials: int = 100,
    seed: np.random.SeedSequence | int = 0,
    progress: Progress | None = None,
    executor: Executor | None = None,
) -> StudyTable:
    """Fig 3.5: tau vs the peak height of a triangular degree histogram.

    Graphs from :func:`~swarm_agent_pkg.core.graph_models.triangular_degree_graph` (see
    :func:`~swarm_agent_pkg.core.graph_models.triangular_degree_histogram` for the family),
    equal vs inverse-degree weights.

    Args:
        n: number of nodes (thesis: 500).
        mean_degree: peak and mean degree (thesis: 50).
        peaks: nodes at the peak (thesis: 5..40).
        trials: connected graphs per point (thesis: 100).
        seed: seed or ``SeedSequence``.
        progress: callback ``(done, total)``.
        executor: optional executor for the points.

    Returns:
        Columns ``peak, peak_nodes`` (actual count at the peak), ``min_degree, max_degree,
        tau_{equal,inverse_degree}_{mean,std}, ratio_{mean,std}`` (per-graph ``tau_equal /
        tau_inverse_degree``) and ``rejected``.
    """
    ss, pk = _seedseq(seed), [float(p) for p in peaks]
    rows = _sweep(_degree_point, pk, lambda p, kid: (n, mean_degree, p, trials, kid), ss, progress, executor)
    cols = (
        "peak",
        "peak_nodes",
        "min_degree",
        "max_degree",
        "tau_equal_mean",
        "tau_equal_std",
        "tau_inverse_degree_mean",
        "tau_inverse_degree_std",
        "ratio_mean",
        "ratio_std",
        "rejected",
    )
    return StudyTable(
        "fig3_5",
        f"Fig 3.5: triangular degree histograms, n = {n}, mean degree {mean_degree}, {trials} trials",
        "peak",
        cols,
        np.asarray(rows, dtype=np.float64).reshape(len(rows), len(cols)),
        {"n": n, "mean_degree": mean_degree, "peaks": pk, "trials": trials, "entropy": str(ss.entropy)},
    )


# --------------------------------------------------------------------------- Fig 3.8


def _ws_point(n: int, k: int, p: float, samples: int, seed: np.random.SeedSequence) -> list[float]:
    rng = np.random.default_rng(seed)
    te: list[float] = []
    ti: list[float] = []
    l2s: list[float] = []
    lms: list[float] = []
    sampler = _Connected(samples, f"p = {p}")
    for a, l2, lmax in sampler.draws(lambda: watts_strogatz(n, k, p, rng)):
        te.append(lmax / l2)
        ti.append(_tau(_inverse_degree_fast(a)))
        l2s.append(l2)
        lms.append(lmax)
    e, i = np.asarray(te), np.asarray(ti)
    return [
        p,
        *_mean_std(te),
        *_mean_std(ti),
        *_mean_std(list(e / i)),
        float(np.mean(l2s)),
        float(np.mean(lms)),
        float(sampler.rejected),
    ]


def fig3_8(
    *,
    n: int = 100,
    k: int = 20,
    ps: Sequence[float] = WS_PS,
    samples: int = 100,
    seed: np.random.SeedSequence | int = 0,
    progress: Progress | None = None,
    executor: Executor | None = None,
) -> StudyTable:
    """Fig 3.8: Watts-Strogatz rewiring, tau vs ``p`` for equal and inverse-degree weights.

    Args:
        n: ring size (thesis: 100).
        k: lattice neighbours per node (thesis: 20).
        ps: rewiring probabilities (plotted on a log axis).
        samples: connected graphs per point (thesis: 100).
        seed: seed or ``SeedSequence``.
        progress: callback ``(done, total)``.
        executor: optional executor for the points.

    Returns:
        Columns ``p, tau_{equal,inverse_degree}_{mean,std}, ratio_{mean,std}``,
        ``lambda2_equal_mean, lambda_max_equal_mean`` and ``rejected``.
    """
    ss, pl = _seedseq(seed), [float(p) for p in ps]
    rows = _sweep(_ws_point, pl, lambda p, kid: (n, k, p, samples, kid), ss, progress, executor)
    cols = (
        "p",
        "tau_equal_mean",
        "tau_equal_std",
        "tau_inverse_degree_mean",
        "tau_inverse_degree_std",
        "ratio_mean",
        "ratio_std",
        "lambda2_equal_mean",
        "lambda_max_equal_mean",
        "rejected",
    )
    return StudyTable(
        "fig3_8",
        f"Fig 3.8: Watts-Strogatz rewiring, n = {n}, k = {k}, {samples} samples",
        "p",
        cols,
        np.asarray(rows, dtype=np.float64).reshape(len(rows), len(cols)),
        {"n": n, "k": k, "ps": pl, "samples": samples, "entropy": str(ss.entropy)},
    )


# --------------------------------------------------------------------------- configurations


@dataclass(frozen=True)
class StudyConfig:
    """Keyword arguments for each figure function (``seed`` and callbacks added by the caller)."""

    fig3_2c: Mapping[str, object]
    fig3_3: Mapping[str, object]
    fig3_5: Mapping[str, object]
    fig3_8: Mapping[str, object]


def full_config() -> StudyConfig:
    """The thesis's sizes: n = 150 ring; 500-node graphs with 100 samples; WS n = 100, k = 20."""
    return StudyConfig({}, {}, {}, {})


def quick_config() -> StudyConfig:
    """Small sizes and few samples (seconds), for tests and smoke runs."""
    return StudyConfig(
        fig3_2c={"n": 30, "k_halves": list(range(1, 15))},
        fig3_3={"n": 80, "radii_deg": [15.0, 30.0, 60.0], "samples": 4},
        fig3_5={"n": 100, "mean_degree": 10, "peaks": [5.0, 10.0, 20.0, 40.0], "trials": 4},
        fig3_8={"n": 40, "k": 6, "ps": [0.001, 0.01, 0.1, 1.0], "samples": 4},
    )


#: figure name -> function
FIGURES: Mapping[str, Callable[..., StudyTable]] = {
    "fig3_2c": fig3_2c,
    "fig3_3": fig3_3,
    "fig3_5": fig3_5,
    "fig3_8": fig3_8,
}
