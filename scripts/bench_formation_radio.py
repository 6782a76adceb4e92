"""Benchmark (not a test): the demo's formation experiment against the radio's latency and loss.

Runs the demo's experiment (``epuck_experiment``: eight e-pucks, goal 1, goal 2, two robots off)
through the whole stack (``swarm run``, lock step) with the radio changed one way at a time:
latency 0.005 (the demo's), 0.1, 0.3, 0.5 and 1 s with jitter latency / 6 at the demo's 20 % loss,
and loss 0, 20, 40, 50 and 60 % at the demo's 5 ms. From each run's bag (``metrics.json``, ground
truth) it keeps per phase the settle time (e within ``metrics.settle_threshold``, 2 %, for good),
the final e, centroid and covariance errors and whether the phase lands (centroid <= 30 mm,
covariance <= 5 %, e <= 3 %), and per run the contacts and the closest centres. Writes
``DIR/bench_formation_radio.json``, ``DIR/bench_formation_radio.png`` (settle time against latency
and against loss) and prints the table in Markdown.

    ./scripts/swarm bench-formation-radio [--seeds 1] [--jobs 2] [--out DIR] [--reuse]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

from swarm_common import cli

LATENCIES = (0.005, 0.1, 0.3, 0.5, 1.0)
LOSSES = (0.0, 0.2, 0.4, 0.5, 0.6)
DEMO = (0.005, 0.2)  # the demo's radio: latency (s), loss
#: a phase lands with these (issue 20): centroid (m), covariance (relative), e (relative)
LAND = (0.03, 0.05, 0.03)


def radios() -> list[tuple[float, float]]:
    """The (latency, loss) cases: the latency sweep at the demo's loss, the loss sweep at its latency."""
    cases = [(lat, DEMO[1]) for lat in LATENCIES] + [(DEMO[0], loss) for loss in LOSSES]
    return list(dict.fromkeys(cases))


def scenario_text(latency: float, loss: float) -> str:
    jitter = 0.002 if latency == DEMO[0] else latency / 6.0
    return (f"# the demo's experiment with latency {latency:g} s (jitter {jitter:g} s) and loss {loss:g}\n"
            "base: epuck_experiment.yaml\n"
            f"name: epuck_experiment_radio_{latency:g}_{loss:g}\n"
            f"radio: {{latency: {latency}, jitter: {jitter}, loss: {loss}}}\n")


def one(job: tuple[Path, float, float, int, bool]) -> dict[str, Any]:
    out, latency, loss, seed, reuse = job
    tag = f"lat{latency:g}_loss{loss:g}_seed{seed}"
    scen = out / "scenarios" / f"{tag}.yaml"
    text = scenario_text(latency, loss)
    run_dir = out / "runs" / tag
    metrics = run_dir / "metrics.json"
    row: dict[str, Any] = {"latency": latency, "loss": loss, "seed": seed, "run": str(run_dir)}
    if reuse and metrics.exists() and scen.exists() and scen.read_text() == text:
        row["reused"] = True
    else:
        scen.write_text(text)
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "swarm_sim_pkg.tools.runner", str(scen), "--seed", str(seed),
                               "--out", str(run_dir), "--force", "--quiet", "--no-plots", "--no-scene"],
                              capture_output=True, text=True, check=False)
        row.update(wall_s=round(time.perf_counter() - t0, 1), exit_code=proc.returncode)
        if proc.returncode != 0 or not metrics.exists():
            row["error"] = (proc.stderr or proc.stdout).strip().splitlines()[-5:]
            if not metrics.exists():
                return row
    m = json.loads(metrics.read_text())
    phases = []
    for p in m["phases"]:
        c, v, e = p["final_centroid_error"], p["final_covariance_error"], p["final_error"]
        phases.append({"settle_s": p["time_to_settle"], "e": e, "centroid_m": c, "covariance": v,
                       "max_e": p["max_error"], "lands": c <= LAND[0] and v <= LAND[1] and e <= LAND[2]})
    sep = m["run"]["min_separation"]
    row.update(phases=phases, lands=all(p["lands"] for p in phases), contacts=m["run"]["contacts"],
               closest_m=None if sep is None else sep["distance"])
    return row


def plot(path: Path, rows: list[dict[str, Any]]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.4), sharey=True)
    never = max((p["settle_s"] or 0.0 for r in rows for p in r.get("phases", [])), default=60.0) * 1.15 + 5.0
    for ax, key, fixed, xs, label in ((axes[0], "latency", ("loss", DEMO[1]), LATENCIES, "radio latency (s)"),
                                      (axes[1], "loss", ("latency", DEMO[0]), LOSSES, "packet loss")):
        sel = [r for r in rows if r[fixed[0]] == fixed[1] and "phases" in r]
        for k, color in enumerate(("tab:blue", "tab:orange", "tab:green")):
            pts = [(r[key], r["phases"][k]["settle_s"]) for r in sel if len(r["phases"]) > k]
            ok = [(x, s) for x, s in pts if s is not None]
            ax.plot(*zip(*sorted(ok), strict=True), "o", color=color, label=f"phase {k}") if ok else None
            bad = [x + (k - 1) * 0.015 * (max(xs) - min(xs)) for x, s in pts if s is None]  # side by side
            if bad:
                ax.plot(bad, [never] * len(bad), "x", color=color, ms=8)
        ax.axhline(never, color="0.6", lw=0.6, ls=":")
        ax.text(min(xs), never, "  x: never settled", fontsize=8, va="bottom")
        ax.set_xlabel(label)
        ax.set_title(f"{fixed[0]} {fixed[1]:g}", fontsize=9)
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel("settle time: e within 2 % for good (s after the phase began)")
    axes[0].legend(fontsize=8)
    fig.suptitle("the demo's experiment (8 e-pucks) against the radio, from the bags", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def table(rows: list[dict[str, Any]]) -> str:
    lines = ["| latency (s) | loss | seed | settle time per phase (s) | final e / centroid / covariance per phase "
             "| lands | closest, contacts |", "|---|---|---|---|---|---|---|"]
    for r in sorted(rows, key=lambda r: (r["latency"], r["loss"], r["seed"])):
        if "phases" not in r:
            lines.append(f"| {r['latency']:g} | {100 * r['loss']:g} % | {r['seed']} | failed: {r.get('error')} |")
            continue
        settle = " / ".join("never" if p["settle_s"] is None else f"{p['settle_s']:.0f}" for p in r["phases"])
        final = "; ".join(f"{100 * p['e']:.2f} % / {1000 * p['centroid_m']:.1f} mm / {100 * p['covariance']:.2f} %"
                          for p in r["phases"])
        closest = "-" if r["closest_m"] is None else f"{1000 * r['closest_m']:.1f} mm"
        lines.append(f"| {r['latency']:g} | {100 * r['loss']:g} % | {r['seed']} | {settle} | {final} | "
                     f"{'all' if r['lands'] else 'NOT all'} | {closest}, {r['contacts']:g} |")
    return "\n".join(lines)


def _main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="swarm bench-formation-radio", description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", type=int, default=1, help="seeds 1..N per radio (default: 1)")
    p.add_argument("--jobs", type=int, default=2, help="runs at a time (default: 2)")
    p.add_argument("--out", type=Path, default=Path("bench-formation-radio"), help="output folder")
    p.add_argument("--reuse", action="store_true",
                   help="keep the runs already in --out whose scenario is the same (a stopped benchmark goes on)")
    args = p.parse_args(argv)
    if args.seeds < 1 or args.jobs < 1:
        p.error("--seeds and --jobs: expected integers >= 1")
    (args.out / "scenarios").mkdir(parents=True, exist_ok=True)
    jobs = [(args.out, lat, loss, s, args.reuse) for lat, loss in radios() for s in range(1, args.seeds + 1)]
    rows: list[dict[str, Any]] = []
    t0 = time.perf_counter()
    with ThreadPoolExecutor(max_workers=args.jobs) as pool:
        for r in pool.map(one, jobs):
            rows.append(r)
            state = "lands" if r.get("lands") else "does NOT land" if "phases" in r else "FAILED"
            print(f"[bench-formation-radio] {len(rows)} / {len(jobs)}: latency {r['latency']:g} s, loss "
                  f"{r['loss']:g}, seed {r['seed']}: {state} ({time.perf_counter() - t0:.0f} s)",
                  file=sys.stderr, flush=True)
    (args.out / "bench_formation_radio.json").write_text(json.dumps({"rows": rows}, indent=1) + "\n")
    plot(args.out / "bench_formation_radio.png", rows)
    print(table(rows))
    return 0 if all("phases" in r for r in rows) else 1


def main(argv: list[str] | None = None) -> int:
    return cli.run("swarm bench-formation-radio", _main, argv)


if __name__ == "__main__":
    sys.exit(main())
