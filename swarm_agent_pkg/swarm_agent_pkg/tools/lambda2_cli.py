"""Decentralized lambda_2 estimation on one graph: ``./scripts/swarm lambda2 EDGES``.

Runs one decentralized power iteration (thesis (4.3) with the PI consensus (4.9-4.10),
:mod:`swarm_agent_pkg.core.connectivity`) per node as a synchronous network over the graph,
at ``--rate`` updates per second for ``--duration`` seconds, and prints one JSON object on
stdout::

    {"n": 5, "edges": 6, "lambda2": 0.8299, "spectrum": [0, 0.83, 2.69, 4.0, 4.48],
     "estimates": [...], "estimates_ratio": [...], "max_rel_error": ...,
     "time_to_1pct": 44.9, "time_to_5pct": ..., "rate_hz": 200.0, "duration_s": 60.0,
     "loss": 0.0, "seed": 0, "delivered": 1.0, "gains_name": "auto", "gains": {...},
     "design": {"n_max": 5, "ratio": 15.0, "bounds": {...}, "settled_after_s": 0.4},
     "theorem4": {"ok": true, "message": null}, "spectral_radius": 0.9994, "stable": true,
     "asymptotic_time_constant_s": 8.0, "stable_rate_hz": null,
     "diverged": false, "diverged_at_s": null}

* ``lambda2`` and ``spectrum``: numpy's eigenvalues of the weighted Laplacian (the truth).
* ``estimates``: each agent's final lambda_2 estimate by (4.12), ``(k3 / k2)(1 - z2_i)``;
  ``estimates_ratio`` the same by (4.11), ``(L x)_i / x_i``; null where not finite.
* ``time_to_1pct`` / ``time_to_5pct``: seconds after which every agent's (4.12) estimate stays
  within 1 % / 5 % of the truth until the end of the run, or null.
* ``delivered``: the fraction of the broadcast copies that arrived (``--loss``).
* ``gains``: the gains used; with ``--gains auto`` (the default) every agent designs its own
  from its flooded bounds (:mod:`~swarm_agent_pkg.core.connectivity_auto`), and ``gains`` are
  those every agent holds once the flood has settled (``design.settled_after_s``, ``n_max + 1``
  exchanges, the estimators hold until then); ``design.bounds`` are the bounds they came from.
  Theorem 4, the spectral radius and the stable rate are those of these gains.
* ``theorem4``: whether the gains satisfy Theorem 4 on this graph, ``k1 > k2 lambda_2`` (4.7)
  and ``k3 > k2 lambda_2`` (4.8); if not, the message names the condition with the numbers.
* ``spectral_radius``: of the linearised synchronous map at its fixed point at this rate
  (:func:`~swarm_agent_pkg.core.connectivity.spectral_radius`); < 1 is stable, and
  ``asymptotic_time_constant_s = -dt / ln(spectral_radius)`` is the final e-fold time of the
  error. When it is >= 1, ``stable_rate_hz`` is the smallest rate of ``STABLE_RATES`` above
  the requested one at which the gains are stable (null if none). Skipped (null) for graphs
  of more than ``SPECTRAL_MAX_N`` nodes, whose cost grows as ``n^3``.
* ``diverged`` / ``diverged_at_s``: whether and when the estimator blew up; its estimates and
  times are then null.

Inputs:

* ``EDGES``: text file as for ``swarm weights``, one ``i j`` pair of 0-based node numbers per
  line, with an optional third column, the edge weight ``a_ij`` (finite, > 0, default 1);
  blank lines and ``#`` comments are ignored, a repeated edge counts once. The nodes are
  ``0 .. max node``; every one of them must be on an edge and the graph must be connected.
* ``--weights FILE``: per-edge weights in the same format (``i j w`` per line); each listed
  edge must be an edge of EDGES, and its weight replaces the one EDGES gives. Edges that are
  not listed keep theirs.
* ``--out DIR``: also writes ``lambda2.png`` (every agent's estimate over time against the
  true lambda_2, like thesis Fig 4.1(b), with an inset of the first seconds), ``lambda2.csv``
  (one row per update: ``t_s, lambda2_true, est_<i>..., x_<i>..., ratio_<i>...``) and
  ``lambda2.json`` (the JSON above).

Warnings on stderr (the run still goes ahead): gains that violate Theorem 4 on this graph,
gains unstable at the requested rate. Progress lines on stderr once a run takes more than a
few seconds. Exit status: 0 on success (also for a diverged run), 2 for bad arguments or a
bad file (the message on stderr names the argument, or the file and the line).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from swarm_agent_pkg.core.connectivity import (
    GAIN_SETS,
    ConnectivityGains,
    ConnectivityRun,
    GainError,
    check_theorem4,
    simulate_connectivity,
    spectral_radius,
)
from swarm_agent_pkg.core.connectivity_auto import RATIO_RANGE, AutoDesign, graph_bounds
from swarm_agent_pkg.tools.cli_util import InputError, Progress, finite_or_none, nonnegative_int, ranged
from swarm_agent_pkg.tools.weights_cli import read_weighted_edges
from swarm_common import cli
from swarm_common.validate import CoreValueError

__all__ = ["STABLE_RATES", "Graph", "load_graph", "main", "stable_rate"]

PROG = "swarm lambda2"

#: the rates (Hz) tried, in this order, when the gains are unstable at the requested one
STABLE_RATES = (10.0, 20.0, 50.0, 100.0, 200.0, 500.0, 1000.0)
#: above this many nodes the spectral radius (cost ~ n^3) is not computed
SPECTRAL_MAX_N = 40
MAX_RATE_HZ = 10000.0
MAX_DURATION_S = 3600.0

FloatArray = npt.NDArray[np.float64]


class Graph:
    """A weighted graph read from an edge file: ``n`` nodes, its edges and ``n x n`` weights."""

    def __init__(self, n: int, edges: list[tuple[int, int, float]]) -> None:
        self.n = n
        self.edges = edges
        a = np.zeros((n, n))
        for i, j, w in edges:
            a[i, j] = a[j, i] = w
        self.weights: FloatArray = a

    def spectrum(self) -> FloatArray:
        """numpy's eigenvalues of the weighted Laplacian, ascending."""
        lap = np.diag(self.weights.sum(axis=1)) - self.weights
        return np.asarray(np.linalg.eigvalsh(lap), dtype=np.float64)


def _ids(ids: Sequence[int], limit: int = 20) -> str:
    s = ", ".join(str(i) for i in ids[:limit])
    return s + (f", ... ({len(ids)} in all)" if len(ids) > limit else "")


def _components(n: int, edges: Sequence[tuple[int, int, float]]) -> list[list[int]]:
    nbrs: list[list[int]] = [[] for _ in range(n)]
    for i, j, _ in edges:
        nbrs[i].append(j)
        nbrs[j].append(i)
    seen = [False] * n
    comps = []
    for s in range(n):
        if seen[s]:
            continue
        seen[s] = True
        comp, stack = [], [s]
        while stack:
            v = stack.pop()
            comp.append(v)
            for u in nbrs[v]:
                if not seen[u]:
                    seen[u] = True
                    stack.append(u)
        comps.append(sorted(comp))
    return comps


def load_graph(edges_path: Path, weights_path: Path | None = None) -> Graph:
    """The graph of an edge file, its weights replaced by those of ``weights_path`` if given.

    Raises:
        InputError: for a malformed file (as :func:`~swarm_agent_pkg.tools.weights_cli.read_weighted_edges`),
            an edge of the weights file that is not in EDGES, node numbers with gaps (naming
            the missing ones) or a disconnected graph (naming its components).
    """
    edges = read_weighted_edges(edges_path)
    if weights_path is not None:
        index = {(i, j): k for k, (i, j, _) in enumerate(edges)}
        for i, j, w in read_weighted_edges(weights_path):
            if (i, j) not in index:
                raise InputError(f"{weights_path}: edge {i} {j} is not an edge of {edges_path}")
            edges[index[(i, j)]] = (i, j, w)
    n = max(max(i, j) for i, j, _ in edges) + 1
    used = {v for i, j, _ in edges for v in (i, j)}
    missing = [v for v in range(n) if v not in used]
    if missing:
        raise InputError(f"{edges_path}: node numbers have gaps: {_ids(missing)} on no edge "
                         f"(expected every node 0..{n - 1} on an edge)")
    comps = _components(n, edges)
    if len(comps) > 1:
        parts = "; ".join("{" + _ids(c, 10) + "}" for c in comps[:5]) + ("; ..." if len(comps) > 5 else "")
        raise InputError(f"{edges_path}: the graph is disconnected ({len(comps)} components: {parts}); "
                         "lambda_2 is 0 and there is no Fiedler vector to estimate")
    return Graph(n, edges)


def _spectral_radius(gains: ConnectivityGains, weights: FloatArray, rate: float) -> float:
    """:func:`spectral_radius` at ``rate``; ``inf`` where the map cannot be linearised (non-finite)."""
    try:
        with np.errstate(all="ignore"):
            r = spectral_radius(gains, weights, 1.0 / rate)
    except (CoreValueError, np.linalg.LinAlgError, OverflowError, ValueError):
        return math.inf
    return r if math.isfinite(r) else math.inf


def stable_rate(gains: ConnectivityGains, weights: FloatArray, above: float,
                rates: Sequence[float] = STABLE_RATES) -> float | None:
    """The smallest rate of ``rates`` above ``above`` (Hz) at which the gains are stable, or None."""
    for r in rates:
        if r > above and _spectral_radius(gains, weights, r) < 1.0:
            return float(r)
    return None


class _Weights:
    """The graph's weights as ``t -> n x n`` for :func:`simulate_connectivity`, reporting its progress."""

    def __init__(self, weights: FloatArray, progress: Progress) -> None:
        self.weights = weights
        self.progress = progress

    def __call__(self, t: float) -> FloatArray:
        self.progress.at(t)
        return self.weights


def _time(t: float | None) -> float | None:
    """A time in s, rounded to 1 ns (the sample times are multiples of ``dt``)."""
    return None if t is None else round(float(t), 9)


def _nums(xs: object) -> list[float | None]:
    return [finite_or_none(v) for v in np.asarray(xs, dtype=np.float64).reshape(-1)]


def report(graph: Graph, gains_name: str, gains: ConnectivityGains, run: ConnectivityRun, *, rate: float,
           duration: float, loss: float, seed: int, radius: float | None, stable_at: float | None,
           theorem4: str | None, design: dict[str, Any] | None = None) -> dict[str, Any]:
    """The command's JSON object (module docstring) from a finished run."""
    sp = graph.spectrum()
    lam = float(sp[1])
    final = run.estimates[-1]
    rel = np.abs(final - lam) / lam
    dt = 1.0 / rate
    tc = None
    if radius is not None and 0.0 < radius < 1.0:
        tc = dt / -math.log(radius)
    return {
        "n": graph.n,
        "edges": len(graph.edges),
        "lambda2": lam,
        "spectrum": _nums(sp),
        "estimates": _nums(final),
        "estimates_ratio": _nums(run.ratio[-1]),
        "max_rel_error": finite_or_none(np.max(rel)) if np.all(np.isfinite(rel)) else None,
        "time_to_1pct": _time(run.time_within(0.01)),
        "time_to_5pct": _time(run.time_within(0.05)),
        "rate_hz": rate,
        "dt_s": dt,
        "duration_s": duration,
        "loss": loss,
        "seed": seed,
        "delivered": run.delivered,
        "gains_name": gains_name,
        "gains": gains.as_dict(),
        "design": design,
        "theorem4": {"ok": theorem4 is None, "message": theorem4},
        "spectral_radius": None if radius is None else finite_or_none(radius),
        "stable": None if radius is None else bool(radius < 1.0),
        "asymptotic_time_constant_s": tc,
        "stable_rate_hz": stable_at,
        "diverged": run.diverged is not None,
        "diverged_at_s": _time(run.diverged),
    }


def write_csv(path: Path, run: ConnectivityRun) -> None:
    """The traces, one row per update: ``t_s, lambda2_true, est_<i>..., x_<i>..., ratio_<i>...``."""
    n = run.x.shape[1]
    cols = ["t_s", "lambda2_true"] + [f"est_{i}" for i in range(n)] + [f"x_{i}" for i in range(n)] \
        + [f"ratio_{i}" for i in range(n)]
    data = np.column_stack([run.t, run.lambda2, run.estimates, run.x, run.ratio])
    np.savetxt(path, data, delimiter=",", header=",".join(cols), comments="", fmt="%.10g")


def plot(path: Path, run: ConnectivityRun, title: str) -> None:
    """Every agent's (4.12) estimate over time against the true lambda_2 (thesis Fig 4.1(b)), PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t, est, lam = run.t, run.estimates, run.lambda2
    n = est.shape[1]
    t_end = float(t[-1])
    t_in = min(5.0, t_end / 4.0)  # the inset's window: the first seconds
    fig, ax = plt.subplots(figsize=(9.0, 5.0))
    cmap = plt.get_cmap("tab10" if n <= 10 else "viridis")
    colors = [cmap(i if n <= 10 else i / max(n - 1, 1)) for i in range(n)]
    for i in range(n):
        ax.plot(t, est[:, i], lw=1.3, color=colors[i], label=f"agent {i}" if n <= 10 else None)
    ax.plot(t, lam, "k--", lw=1.6, label=f"true $\\lambda_2$ = {lam[-1]:.4g} (numpy)")
    # the main axes: the settling part of the run; the inset shows the start at full range
    late = est[t >= t_in]
    finite = late[np.isfinite(late)]
    ref = float(lam[-1])
    lo, hi = ref * 0.75, ref * 1.25
    if finite.size:
        lo, hi = min(lo, float(finite.min())), max(hi, float(finite.max()))
    bound = 4.0 * max(ref, 1.0)
    lo, hi = max(lo, ref - bound), min(hi, ref + bound)
    pad = 0.08 * (hi - lo)
    ax.set_ylim(lo - pad, hi + pad)
    ax.set_xlim(0.0, t_end)
    if run.diverged is not None:
        ax.axvline(run.diverged, color="r", lw=1.0)
        ax.text(run.diverged, hi, f" diverged at {run.diverged:g} s", color="r", va="top", fontsize=9)
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("estimate of $\\lambda_2$ by (4.12), $(k_3/k_2)(1 - z_2^i)$ (dimensionless)")
    ax.set_title(title, fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    # the inset on the right, on the side of the truth line away from it (the run has settled there)
    frac = (ref - (lo - pad)) / (hi - lo + 2 * pad)
    ins = ax.inset_axes((0.5, 0.5, 0.46, 0.44) if frac < 0.45 else (0.5, 0.06, 0.46, 0.40))
    sel = t <= t_in
    for i in range(n):
        ins.plot(t[sel], est[sel, i], lw=1.0, color=colors[i])
    ins.plot(t[sel], lam[sel], "k--", lw=1.2)
    early = est[sel][np.isfinite(est[sel])]
    if early.size:
        e_lo, e_hi = float(early.min()), float(early.max())
        e_lo, e_hi = min(e_lo, ref), max(e_hi, ref)
        e_lo, e_hi = max(e_lo, ref - 10 * bound), min(e_hi, ref + 10 * bound)
        e_pad = 0.05 * (e_hi - e_lo) or 0.1
        ins.set_ylim(e_lo - e_pad, e_hi + e_pad)
    ins.set_xlim(0.0, t_in)
    ins.set_title(f"first {t_in:g} s", fontsize=8)
    ins.tick_params(labelsize=7)
    ins.set_xlabel("t (s)", fontsize=7)
    ins.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=PROG,
        description="Decentralized lambda_2 estimation (thesis Ch. 4) as a synchronous network over one graph (JSON).",
    )
    p.add_argument("edges", type=Path, metavar="EDGES",
                   help="edge list: one 'i j' (or 'i j w', w the weight) of 0-based node numbers per line")
    p.add_argument("--weights", type=Path, default=None, metavar="FILE",
                   help="per-edge weights 'i j w' replacing those of EDGES for the edges listed")
    p.add_argument("--gains", choices=["auto", *sorted(GAIN_SETS)], default="auto",
                   help="auto: every agent designs its own gains (core.connectivity_auto); or a named set of "
                        "core.connectivity.GAIN_SETS (default: auto)")
    p.add_argument("--n-max", type=nonnegative_int, default=None,
                   metavar="N", help="auto: the largest swarm size the agents assume (default: the graph's nodes)")
    p.add_argument("--ratio", type=ranged("a ratio", RATIO_RANGE[0], RATIO_RANGE[1], "", lo_open=False),
                   default=15.0, metavar="R",
                   help="auto: the consensus is fast on graphs with lambda_max / lambda_2 <= R (default: 15)")
    p.add_argument("--rate", type=ranged("a rate", 0.0, MAX_RATE_HZ, " Hz"), default=10.0, metavar="HZ",
                   help="updates per second of every agent (default: 10)")
    p.add_argument("--duration", type=ranged("a duration", 0.0, MAX_DURATION_S, " s"), default=60.0,
                   metavar="S", help="simulated time in seconds (default: 60)")
    p.add_argument("--loss", type=ranged("a probability", 0.0, 1.0, "", lo_open=False, hi_open=True),
                   default=0.0, metavar="P", help="probability that a broadcast copy is lost (default: 0)")
    p.add_argument("--seed", type=nonnegative_int, default=0, metavar="N",
                   help="seed of the initial eigenvector components and the losses (default: 0)")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="also write lambda2.png, lambda2.csv and lambda2.json to DIR")
    return p


def _warn(msg: str) -> None:
    print(f"{PROG}: warning: {msg}", file=sys.stderr, flush=True)


def _main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    parser = _parser()
    args = parser.parse_args(argv)
    rate, duration = float(args.rate), float(args.duration)
    if round(duration * rate) < 1:
        parser.error(f"--duration: expected at least one update period (1 / rate = {1.0 / rate:g} s), "
                     f"got {duration:g}")
    try:
        graph = load_graph(args.edges, args.weights)
    except InputError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    if args.out is not None:
        try:
            args.out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            print(f"{PROG}: error: --out: cannot create {args.out}: {exc.strerror or exc}", file=sys.stderr)
            return 2
    design: AutoDesign | None = None
    design_info = None
    if args.gains == "auto":
        n_max = graph.n if args.n_max is None else int(args.n_max)
        if graph.n > n_max:
            parser.error(f"--n-max: the graph has {graph.n} nodes, more than the {n_max} the agents assume")
        design = AutoDesign(rate, n_max, float(args.ratio))
        bounds = graph_bounds(graph.weights)
        gains = design.gains(bounds.rounded())
        design_info = {"n_max": n_max, "ratio": float(args.ratio), "bounds": dataclasses.asdict(bounds),
                       "settled_after_s": design.settle_rounds / rate}
    else:
        gains = GAIN_SETS[args.gains]
    lam = float(graph.spectrum()[1])
    theorem4 = None
    try:
        check_theorem4(gains, lam)
    except GainError as exc:
        theorem4 = str(exc)
        _warn(f"gains {args.gains!r} on {args.edges}: {exc}; the estimate need not converge to lambda_2")
    radius = stable_at = None
    if graph.n <= SPECTRAL_MAX_N:
        radius = _spectral_radius(gains, graph.weights, rate)
        if radius >= 1.0:
            stable_at = stable_rate(gains, graph.weights, rate)
            tried = ", ".join(f"{r:g}" for r in STABLE_RATES if r > rate)
            where = (f"the smallest stable rate of {tried} Hz is {stable_at:g} Hz" if stable_at is not None
                     else f"none of {tried} Hz is stable either" if tried else "no faster rate was tried")
            _warn(f"gains {args.gains!r} are unstable at {rate:g} Hz on this graph (spectral radius of the "
                  f"linearised update {radius:.4g} >= 1); {where}")
    else:
        _warn(f"spectral radius not computed for n = {graph.n} > {SPECTRAL_MAX_N} nodes (cost ~ n^3)")
    progress = Progress("lambda2", duration)
    with np.errstate(all="ignore"):
        run = simulate_connectivity(_Weights(graph.weights, progress), design or gains, dt=1.0 / rate, t_end=duration,
                                    loss=float(args.loss), seed=args.seed)
    progress.done()
    if run.diverged is not None:
        # the run stops computing the truth where it diverged (zeros after); the graph is static
        lam_t = run.lambda2.copy()
        lam_t[run.t >= run.diverged] = lam
        run = dataclasses.replace(run, lambda2=lam_t)
        _warn(f"the estimator diverged at t = {run.diverged:g} s; its estimates are null")
    out = report(graph, args.gains, gains, run, rate=rate, duration=duration, loss=float(args.loss),
                 seed=args.seed, radius=radius, stable_at=stable_at, theorem4=theorem4, design=design_info)
    if args.out is not None:
        files = {"png": args.out / "lambda2.png", "csv": args.out / "lambda2.csv", "json": args.out / "lambda2.json"}
        out["files"] = {k: str(v) for k, v in files.items()}
        title = (f"decentralized $\\lambda_2$ estimation: {args.gains} gains, {rate:g} Hz, loss {100 * args.loss:g} %, "
                 f"n = {graph.n} ({args.edges.name})")
        try:
            write_csv(files["csv"], run)
            plot(files["png"], run, title)
            files["json"].write_text(json.dumps(out, indent=2) + "\n", encoding="utf-8")
        except OSError as exc:
            print(f"{PROG}: error: --out: cannot write to {args.out}: {exc.strerror or exc}", file=sys.stderr)
            return 2
    json.dump(out, sys.stdout, indent=2)
    sys.stdout.write("\n")
    return 0


def main(argv: Any = None) -> int:
    """The command line (exit codes and errors: ``swarm_common.cli``)."""
    return cli.run(PROG, _main, argv)


if __name__ == "__main__":
    sys.exit(main())
