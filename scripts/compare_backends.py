"""The same scenario on two backends, side by side: per phase final e, centroid and covariance
error, time to settle, contacts; worst case over seeds. Every number comes from the runs' bags
(their metrics.json).

    ./scripts/swarm compare-backends [SCENARIO] [--backends sim emulated] [--seeds N] [--out DIR]
    ./scripts/swarm compare-backends --from sim=DIR_A emulated=DIR_B     # runs already made

Writes DIR/compare_backends.json and DIR/compare_backends.png, prints a markdown table.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from swarm_common import cli

KEYS = (("final_error", "final e", 100.0, "%"), ("final_centroid_error", "centroid", 1000.0, "mm"),
        ("final_covariance_error", "covariance", 100.0, "%"), ("time_to_settle", "settled after", 1.0, "s"),
        ("contacts", "contacts", 1.0, ""))


def seed_metrics(run_dir: Path) -> dict[str, dict[str, Any]]:
    """seed -> metrics.json of a run directory (one run, or ``run --seeds N``'s seed-<s>/)."""
    subs = sorted(run_dir.glob("seed-*/metrics.json"))
    files = subs or [run_dir / "metrics.json"]
    out = {}
    for f in files:
        if not f.exists():
            raise FileNotFoundError(f"{f}: no metrics.json (did the run finish?)")
        m = json.loads(f.read_text())
        out[str(m.get("run", {}).get("seed", f.parent.name))] = m
    return out


def phase_rows(per_seed: dict[str, dict[str, Any]]) -> list[dict[str, Any]]:
    """Per phase: each key's value per seed and the worst (max; None if a seed lacks it)."""
    n = max(len(m.get("phases", [])) for m in per_seed.values())
    rows = []
    for i in range(n):
        row: dict[str, Any] = {"index": i}
        for key, *_ in KEYS:
            vals = []
            for m in per_seed.values():
                ph = m.get("phases", [])
                vals.append(ph[i].get(key) if i < len(ph) else None)
            row[key] = {"per_seed": vals, "worst": None if any(v is None for v in vals) else max(vals)}
        rows.append(row)
    return rows


def runtime(per_seed: dict[str, dict[str, Any]]) -> dict[str, Any]:
    rtf = [m.get("run", {}).get("achieved_rtf") for m in per_seed.values()]
    wall = [m.get("run", {}).get("wall_time_s") for m in per_seed.values()]
    return {"achieved_rtf": rtf, "wall_time_s": wall}


def table(result: dict[str, Any]) -> str:
    names = list(result["backends"])
    head = "| phase | measure | " + " | ".join(f"{b} (worst of {len(result['backends'][b]['seeds'])})"
                                               for b in names) + " |"
    lines = [head, "|---|---|" + "---|" * len(names)]
    n = max(len(result["backends"][b]["phases"]) for b in names)
    for i in range(n):
        for key, label, factor, unit in KEYS:
            cells = []
            for b in names:
                ph = result["backends"][b]["phases"]
                w = ph[i][key]["worst"] if i < len(ph) else None
                cells.append("n/a" if w is None else f"{factor * w:.2f} {unit}".strip())
            lines.append(f"| {i} | {label} | " + " | ".join(cells) + " |")
    for b in names:
        rt = result["backends"][b]["runtime"]
        rtf = ", ".join(f"{v:.2f}" for v in rt["achieved_rtf"] if v is not None)
        lines.append(f"\n{b}: real-time factor {rtf}; wall "
                     + ", ".join(f"{v:.0f} s" for v in rt["wall_time_s"] if v is not None))
    return "\n".join(lines)


def plot(result: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    names = list(result["backends"])
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6))
    for ax, (key, label, factor, unit) in zip(axes, KEYS[:3], strict=True):
        n = max(len(result["backends"][b]["phases"]) for b in names)
        x = np.arange(n)
        width = 0.8 / len(names)
        for j, b in enumerate(names):
            ph = result["backends"][b]["phases"]
            vals = [factor * (ph[i][key]["worst"] or np.nan) if i < len(ph) else np.nan for i in range(n)]
            ax.bar(x + j * width, vals, width, label=b)
        ax.set_xticks(x + width * (len(names) - 1) / 2, [f"phase {i}" for i in range(n)])
        ax.set_title(f"{label} ({unit}), worst over seeds")
    axes[0].legend()
    fig.suptitle(f"{result['scenario']}: the same scenario on each backend (from the bags)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="swarm compare-backends", description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", default="epuck_experiment", help="scenario (default epuck_experiment)")
    ap.add_argument("--backends", nargs="+", default=["sim", "emulated"], choices=["sim", "emulated"])
    ap.add_argument("--seeds", type=int, default=1, help="seeds per backend (default 1)")
    ap.add_argument("--seed", type=int, default=None, help="first seed (default: the scenario's)")
    ap.add_argument("--from", dest="existing", nargs="+", metavar="BACKEND=DIR",
                    help="compare runs already made instead of running")
    ap.add_argument("--out", type=Path, default=Path("out/compare-backends"))
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    dirs: dict[str, Path] = {}
    if args.existing:
        for item in args.existing:
            name, sep, d = item.partition("=")
            if not sep or not d:
                ap.error(f"--from: expected BACKEND=DIR, got {item!r}")
            dirs[name] = Path(d)
    else:
        from swarm_sim_pkg.core.scenario import load_scenario
        from swarm_sim_pkg.tools.runner import check_out, run_experiment, run_seeds, scenario_path

        path = scenario_path(args.scenario)
        first = load_scenario(path).seed if args.seed is None else args.seed
        for b in args.backends:
            d = args.out / b
            check_out(d, force=True)  # this backend's runs of an earlier comparison, replaced
            print(f"[compare] {args.scenario} on the {b} backend, {args.seeds} seed(s) -> {d}", file=sys.stderr)
            kw: dict[str, Any] = {"speed": 100.0, "quiet": True, "backend": b}
            if args.seeds > 1:
                rc = run_seeds(path, d, [first + i for i in range(args.seeds)],
                               lambda m: print(f"[run] {m}", file=sys.stderr, flush=True), **kw)
            else:
                rc = run_experiment(str(path), d, seed=first, **kw)
            if rc:
                print(f"[compare] the {b} run failed (exit {rc}); see {d}", file=sys.stderr)
                return rc
            dirs[b] = d
    result: dict[str, Any] = {"scenario": args.scenario, "backends": {}}
    for b, d in dirs.items():
        per = seed_metrics(d)
        result["backends"][b] = {"dir": str(d), "seeds": list(per), "phases": phase_rows(per), "runtime": runtime(per)}
    (args.out / "compare_backends.json").write_text(json.dumps(result, indent=2) + "\n")
    plot(result, args.out / "compare_backends.png")
    print(table(result))
    print(f"\n{args.out / 'compare_backends.json'}, {args.out / 'compare_backends.png'}")
    return 0


def main(argv: Any = None) -> int:
    """The command line (exit codes and errors: ``swarm_common.cli``)."""
    return cli.run("swarm compare-backends", _main, argv)


if __name__ == "__main__":
    sys.exit(main())
