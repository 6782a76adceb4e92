"""Benchmark (not a test): the lambda_2 estimator's default design on graphs nobody tuned it for.

Runs ``connectivity_auto.AutoDesign`` (every agent designs its own gains) as a synchronous
network at ``--rate`` on ``graph_models.lambda2_graphs`` (lines, rings, stars, complete graphs,
rings with chords, Fig 4.1 and ``--random`` seeded random geometric graphs of 3-32 nodes),
lossless and with ``--loss``, and records per graph and case: the time after which every
agent stays within 1 % of numpy's lambda_2, whether it diverged, the final worst error and
the number of gain switches. Writes ``DIR/bench_lambda2.json`` and ``DIR/bench_lambda2.png``
(time to 1 % against lambda_max / lambda_2).

    ./scripts/swarm bench-lambda2 [--random 100] [--loss 0.2] [--duration 60] [--ratio 15] [--readout rayleigh]
                                  [--jobs 2] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from swarm_agent_pkg.core.connectivity import READOUTS, simulate_connectivity
from swarm_agent_pkg.core.connectivity_auto import AutoDesign
from swarm_agent_pkg.core.graph import laplacian
from swarm_agent_pkg.core.graph_models import lambda2_graphs
from swarm_common import cli


def one(args: tuple[str, list[list[float]], float, float, float, int, float, str]) -> dict[str, Any]:
    name, weights, rate, duration, loss, seed, ratio, readout = args
    a = np.asarray(weights)
    ev = np.linalg.eigvalsh(laplacian(a))
    n = a.shape[0]
    t0 = time.perf_counter()
    design = AutoDesign(rate, n, ratio, readout)
    run = simulate_connectivity(a, design, dt=1.0 / rate, t_end=duration, loss=loss, seed=seed)
    final = run.estimates[-1]
    err = np.abs(final - ev[1]) / ev[1]
    return {"graph": name, "n": n, "loss": loss, "lambda2": float(ev[1]), "lambda_max": float(ev[-1]),
            "ratio": float(ev[-1] / ev[1]), "time_to_1pct": run.time_within(0.01),
            "diverged": run.diverged, "final_max_rel_error": float(np.max(err)) if np.all(np.isfinite(err)) else None,
            "wall_s": time.perf_counter() - t0}


def plot(path: Path, rows: list[dict[str, Any]], duration: float, design: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8.5, 5.0))
    losses = sorted({r["loss"] for r in rows})
    colors = ["tab:blue", "tab:orange", "tab:green"]
    for k, loss in enumerate(losses):
        sel = [r for r in rows if r["loss"] == loss]
        ok = [r for r in sel if r["time_to_1pct"] is not None]
        bad = [r for r in sel if r["time_to_1pct"] is None]
        ax.scatter([r["ratio"] for r in ok], [r["time_to_1pct"] for r in ok], s=18, color=colors[k % 3],
                   label=f"loss {100 * loss:g} %: within 1 % ({len(ok)} of {len(sel)})")
        ax.scatter([r["ratio"] for r in bad], [duration * 1.05] * len(bad), s=30, marker="x", color=colors[k % 3],
                   label=f"loss {100 * loss:g} %: not within 1 % by {duration:g} s ({len(bad)})")
    ax.axvline(15.0, color="k", lw=0.8, ls=":")
    ax.text(15.0, duration * 0.02, " lambda_max / lambda_2 = 15", fontsize=8)
    ax.set_xscale("log")
    ax.set_xlabel("lambda_max / lambda_2 of the graph (numpy)")
    ax.set_ylabel("time until every agent stays within 1 % (s)")
    ax.set_title(f"lambda_2 estimation, the agents' own design (connectivity_auto, {design}) at 10 Hz", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="swarm bench-lambda2", description=__doc__.split("\n\n")[0])
    p.add_argument("--random", type=int, default=100, help="random geometric graphs (default: 100)")
    p.add_argument("--loss", type=float, default=0.2, help="the lossy case's loss probability (default: 0.2)")
    p.add_argument("--rate", type=float, default=10.0, help="updates per second (default: 10)")
    p.add_argument("--duration", type=float, default=60.0, help="simulated seconds (default: 60)")
    p.add_argument("--ratio", type=float, default=15.0, help="the design's ratio R (default: 15, AutoDesign's)")
    p.add_argument("--readout", choices=READOUTS, default="rayleigh",
                   help="the read-out (default: rayleigh, AutoDesign's)")
    p.add_argument("--jobs", type=int, default=2, help="worker processes (default: 2)")
    p.add_argument("--out", type=Path, default=Path("bench-lambda2"), help="output folder")
    args = p.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    graphs = lambda2_graphs(args.random)
    jobs = [(name, a.tolist(), args.rate, args.duration, loss, k, args.ratio, args.readout)
            for k, (name, a) in enumerate(graphs.items()) for loss in (0.0, args.loss)]
    rows: list[dict[str, Any]] = []
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        for r in pool.map(one, jobs):
            rows.append(r)
            if len(rows) % 20 == 0 or len(rows) == len(jobs):
                print(f"[bench-lambda2] {len(rows)} / {len(jobs)} runs, {time.perf_counter() - t0:.0f} s",
                      file=sys.stderr, flush=True)
    within = [r for r in rows if r["ratio"] <= 15.0]
    summary = {
        "runs": len(rows), "graphs": len(graphs), "rate_hz": args.rate, "duration_s": args.duration,
        "ratio": args.ratio, "readout": args.readout,
        "diverged": sum(r["diverged"] is not None for r in rows),
        "ratio_le_15": {"runs": len(within), "within_1pct": sum(r["time_to_1pct"] is not None for r in within),
                        "time_to_1pct_max": max((r["time_to_1pct"] for r in within if r["time_to_1pct"] is not None),
                                                default=None)},
        "not_within_1pct": [(r["graph"], r["loss"], round(r["ratio"], 2), r["final_max_rel_error"])
                            for r in within if r["time_to_1pct"] is None],
    }
    out = {"summary": summary, "rows": rows}
    (args.out / "bench_lambda2.json").write_text(json.dumps(out, indent=1) + "\n")
    plot(args.out / "bench_lambda2.png", rows, args.duration, f"R = {args.ratio:g}, {args.readout} read-out")
    print(json.dumps(summary, indent=2))
    return 0


def main(argv: list[str] | None = None) -> int:
    return cli.run("swarm bench-lambda2", _main, argv)


if __name__ == "__main__":
    sys.exit(main())
