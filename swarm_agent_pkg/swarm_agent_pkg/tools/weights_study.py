"""Reproduce the thesis's Ch. 3 weight figures: ``./scripts/swarm weights-study --out DIR``.

Writes, in ``DIR``, one PNG and one CSV per figure (``fig3_2c``, ``fig3_3``, ``fig3_5``,
``fig3_8``) and ``summary.json`` (parameters, timings and every table row). Progress goes to
stderr. The numbers come from :mod:`swarm_agent_pkg.core.weights_study`; this module only
schedules, plots and writes.

Options: ``--quick`` (small graphs and few samples: seconds), ``--seed N`` (default 0),
``--jobs J`` (worker processes for the Monte-Carlo points; default: all CPUs),
``--only NAME ...`` (a subset of the figures).
"""

from __future__ import annotations

import os

# Dense 500 x 500 eigenproblems are faster single-threaded, one process per CPU, and
# multi-threaded OpenBLAS degrades badly when the CPUs are shared. Must precede numpy.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import csv
import json
import sys
import time
from collections.abc import Sequence
from concurrent.futures import Executor, ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from swarm_agent_pkg.core.graph_models import triangular_degree_histogram
from swarm_agent_pkg.core.weights_study import (
    FIGURES,
    StudyConfig,
    StudyTable,
    full_config,
    quick_config,
)
from swarm_common import cli

__all__ = ["main", "plot_table", "write_csv"]

PROG = "swarm weights-study"


def write_csv(table: StudyTable, path: Path) -> None:
    """One header row (the column names), then one row per x-axis point (``%.10g``)."""
    with path.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(table.columns)
        for row in table.data:
            w.writerow([f"{v:.10g}" for v in row])


def _errorbar(ax: Any, t: StudyTable, stem: str, label: str, fmt: str) -> None:
    ax.errorbar(t.column(t.x), t.column(f"{stem}_mean"), yerr=t.column(f"{stem}_std"), fmt=fmt,
                capsize=2, label=label, markersize=4)


def plot_table(table: StudyTable, path: Path) -> None:
    """Plot one figure's table to ``path`` (PNG, Agg backend)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = table
    ncols = 3 if t.name == "fig3_5" else 2
    fig, axes = plt.subplots(1, ncols, figsize=(5.2 * ncols, 4.2))
    ax, ax2 = axes[0], axes[1]
    if t.name == "fig3_2c":
        x = t.column("k_half")
        for col, label, fmt, lw in (
            ("tau_equal", "equal", "-", 1.5),
            ("tau_distance", "distance", "--", 1.5),
            ("tau_optimal", "optimal (LP)", "-", 3.0),
            ("tau_optimal_nonnegative", "optimal, nonnegative (LP)", ":", 1.5),
        ):
            ax.plot(x, t.column(col), fmt, label=label, lw=lw)
        for col, label, fmt, lw in (
            ("speedup_distance", "distance", "--", 1.5),
            ("speedup_optimal", "optimal", "-", 3.0),
            ("speedup_optimal_nonnegative", "optimal, nonnegative", ":", 1.5),
        ):
            ax2.plot(x, t.column(col), fmt, label=label, lw=lw)
        ax.set_xlabel("k/2")
        ax2.set_xlabel("k/2")
    elif t.name == "fig3_3":
        _errorbar(ax, t, "tau_equal", "equal", "o-")
        _errorbar(ax, t, "tau_distance", "distance", "s--")
        _errorbar(ax, t, "tau_inverse_degree", "inverse degree", "^-")
        _errorbar(ax2, t, "speedup_distance", "distance", "s--")
        _errorbar(ax2, t, "speedup_inverse_degree", "inverse degree", "^-")
        ax.set_xlabel("communication radius (degrees)")
        ax2.set_xlabel("communication radius (degrees)")
    elif t.name == "fig3_5":
        _errorbar(ax, t, "tau_equal", "equal", "o-")
        _errorbar(ax, t, "tau_inverse_degree", "inverse degree", "^-")
        _errorbar(ax2, t, "ratio", "tau_equal / tau_inverse_degree", "^-")
        ax.set_xlabel("nodes at the peak (degree histogram height)")
        ax2.set_xlabel("nodes at the peak (degree histogram height)")
        ax3 = axes[2]
        n = int(t.params.get("n", 500))  # type: ignore[call-overload]
        mean = int(t.params.get("mean_degree", 50))  # type: ignore[call-overload]
        peaks = t.column("peak")
        for pk in sorted({float(peaks[0]), float(peaks[len(peaks) // 2]), float(peaks[-1])}):
            h = triangular_degree_histogram(n, mean, pk)
            ax3.step(h.degree, h.counts, where="mid", label=f"peak {pk:g}")
        ax3.set_xlabel("degree")
        ax3.set_ylabel("nodes")
        ax3.set_title("degree histograms")
        ax3.legend(fontsize=8)
    elif t.name == "fig3_8":
        _errorbar(ax, t, "tau_equal", "equal", "o-")
        _errorbar(ax, t, "tau_inverse_degree", "inverse degree", "^-")
        _errorbar(ax2, t, "ratio", "tau_equal / tau_inverse_degree", "^-")
        for a in (ax, ax2):
            a.set_xscale("log")
            a.set_xlabel("rewiring probability p")
    ax.set_yscale("log")
    ax.set_ylabel("time constant tau = lambda_max / lambda_2")
    ax2.set_ylabel("speedup over equal weights (tau_equal / tau)")
    ax.set_title(t.title, fontsize=9)
    ax2.axhline(1.0, color="0.6", lw=0.8)
    for a in (ax, ax2):
        a.grid(True, which="both", alpha=0.3)
        a.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=PROG, description="Reproduce thesis Figs 3.2(c), 3.3, 3.5, 3.8.")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="output directory (created)")
    p.add_argument("--quick", action="store_true", help="small graphs, few samples (seconds)")
    p.add_argument("--seed", type=int, default=0, metavar="N", help="random seed (default 0)")
    p.add_argument("--jobs", type=int, default=None, metavar="J", help="worker processes (default: all CPUs)")
    p.add_argument("--only", nargs="+", choices=sorted(FIGURES), default=None, metavar="NAME",
                   help=f"figures to make (default all: {' '.join(sorted(FIGURES))})")
    return p


def _rows(table: StudyTable) -> list[dict[str, float | None]]:
    return [
        {c: (float(v) if np.isfinite(v) else None) for c, v in zip(table.columns, row, strict=True)}
        for row in table.data
    ]


def _main(argv: Sequence[str] | None = None) -> int:
    """Run the study; returns the exit status."""
    args = _parser().parse_args(argv)
    if args.jobs is not None and args.jobs < 1:
        _parser().error(f"--jobs: expected at least 1, got {args.jobs}")
    out: Path = args.out
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        print(f"{PROG}: error: cannot create {out}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    cfg: StudyConfig = quick_config() if args.quick else full_config()
    names = [n for n in FIGURES if args.only is None or n in args.only]
    jobs = args.jobs if args.jobs is not None else (1 if args.quick else (os.cpu_count() or 1))
    seeds = dict(zip(FIGURES, np.random.SeedSequence(args.seed).spawn(len(FIGURES)), strict=True))
    t_all = time.perf_counter()
    summary: dict[str, object] = {"seed": args.seed, "quick": bool(args.quick), "jobs": jobs, "figures": {}}
    figs: dict[str, object] = {}
    executor: Executor | None = ProcessPoolExecutor(max_workers=jobs) if jobs > 1 else None
    try:
        for name in names:
            t0 = time.perf_counter()

            def progress(done: int, total: int, name: str = name, t0: float = t0) -> None:
                print(f"[weights-study] {name}: point {done}/{total}, {time.perf_counter() - t0:.1f} s "
                      f"(total {time.perf_counter() - t_all:.1f} s)", file=sys.stderr, flush=True)

            kwargs: dict[str, object] = dict(getattr(cfg, name))
            kwargs["progress"] = progress
            if name != "fig3_2c":
                kwargs["seed"] = seeds[name]
                kwargs["executor"] = executor
            table = FIGURES[name](**kwargs)
            elapsed = time.perf_counter() - t0
            write_csv(table, out / f"{name}.csv")
            plot_table(table, out / f"{name}.png")
            figs[name] = {
                "title": table.title,
                "params": dict(table.params),
                "elapsed_s": round(elapsed, 3),
                "csv": f"{name}.csv",
                "png": f"{name}.png",
                "rows": _rows(table),
            }
            print(f"[weights-study] {name}: done in {elapsed:.1f} s -> {out / name}.{{csv,png}}",
                  file=sys.stderr, flush=True)
    finally:
        if executor is not None:
            executor.shutdown(cancel_futures=True)
    summary["figures"] = figs
    summary["total_s"] = round(time.perf_counter() - t_all, 3)
    with (out / "summary.json").open("w", encoding="utf-8") as fh:
        json.dump(summary, fh, indent=2)
        fh.write("\n")
    print(f"[weights-study] all done in {summary['total_s']} s -> {out / 'summary.json'}", file=sys.stderr)
    return 0


def main(argv: Any = None) -> int:
    """The command line (exit codes and errors: ``swarm_common.cli``)."""
    return cli.run(PROG, _main, argv)


if __name__ == "__main__":
    sys.exit(main())
