"""What the live view costs a run (issue 23): the demo's real-time factor with and without ``--live``.

``./scripts/swarm bench-live [--runs N] [--duration S] [--seed N] [--out DIR]`` runs the demo's
experiment (``epuck_experiment``, 8 e-pucks, lock step, cut to ``--duration`` s of sim time) in
four variants, interleaved ``--runs`` times (so a drift of the machine's speed falls on all
alike):

* ``no scene``: with ``--no-scene`` (no ``/swarm/markers``: what the scene costs);
* ``plain``: as ``swarm demo`` (the scene included: it is part of every run);
* ``live``: with ``--live`` and no viewer;
* ``live, stalled viewer``: with ``--live`` and a stock Foxglove client (tests/foxglove_client)
  subscribed to every channel that stops reading its socket after the first message (a viewer
  on a link that cannot keep up): the server's queue for it fills and drops, the run must not
  wait for it.

For each run: the real-time factor achieved (``run.json``: sim seconds per wall second; in lock
step every agent runs every cycle, so this is what the run costs), the same normalized to the
median machine speed (a fixed Python loop timed before and after each run: this machine's speed
drifts by up to 40 % within minutes), and the CPU seconds of the live node and of the recorder
(which draws the scene).
Writes ``DIR/bench_live.json`` and ``DIR/bench_live.png`` (the normalized real-time factors)
and prints a table.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from swarm_common import cli

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_multi_host import scenario  # the demo's experiment cut to a duration

ROOT = Path(__file__).resolve().parents[1]
CLIENT = ROOT / "tests" / "foxglove_client" / "client.mjs"
VARIANTS = ("no scene", "plain", "live", "live, stalled viewer")


def free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def calibration_s() -> float:
    """Seconds of a fixed pure-Python loop (this machine's speed drifts by up to 40 % within
    minutes, docs/testing.md): taken before and after each run to normalize its real-time factor."""
    t = time.process_time()
    x = 0
    for i in range(3_000_000):
        x += i & 7
    return time.process_time() - t


def one_run(sc: Path, out: Path, seed: int, variant: str) -> dict[str, Any]:
    cmd = [sys.executable, "-m", "swarm_sim_pkg.tools.runner", str(sc), "--out", str(out), "--seed", str(seed),
           "--quiet", "--no-plots"]
    client = None
    if variant == "no scene":
        cmd.append("--no-scene")
    elif variant != "plain":
        port = free_port()
        cmd += ["--live", "--port", str(port)]
        if variant == "live, stalled viewer":
            node = shutil.which("node")
            if node is None or not (CLIENT.parent / "node_modules").is_dir():
                raise FileNotFoundError("the stalled-viewer variant needs node and tests/foxglove_client's packages "
                                        "(./scripts/swarm test installs them)")
            log = (out.parent / f"{out.name}_client.jsonl").open("w")
            client = subprocess.Popen([node, str(CLIENT), "--url", f"ws://127.0.0.1:{port}", "--topics", "/clock",
                                       "--all", "--stall", "--timeout", "3600", "--retry", "120"],
                                      stdout=log, stderr=subprocess.STDOUT)
    calib = [calibration_s()]
    try:
        res = subprocess.run(cmd, capture_output=True, text=True, timeout=3600)
        calib.append(calibration_s())
    finally:
        if client is not None:
            client.kill()
            client.wait()
    if res.returncode != 0:
        raise RuntimeError(f"{variant}: the run failed ({res.returncode}): {res.stderr[-2000:]}")
    info = json.loads((out / "run.json").read_text())
    cpu = {k: v["cpu_s"] for k, v in info["resources"].items()}
    stalled = None
    if client is not None:
        text = (out.parent / f"{out.name}_client.jsonl").read_text()
        stalled = '"event":"stalled"' in text
    return {"variant": variant, "out": str(out), "achieved_rtf": info["achieved_rtf"], "wall_s": info["wall_time_s"],
            "cpu_s": cpu, "cpu_total_s": round(sum(cpu.values()), 2), "viewer_stalled": stalled,
            "calibration_s": statistics.mean(calib)}


def plot(rows: list[dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.4, 3.6))
    for i, v in enumerate(VARIANTS):
        ys = [r["normalized_rtf"] for r in rows if r["variant"] == v]
        ax.plot([i] * len(ys), ys, "o", alpha=0.7)
        ax.plot([i - 0.2, i + 0.2], [statistics.median(ys)] * 2, "k-", lw=2)
    ax.set_xticks(range(len(VARIANTS)), VARIANTS)
    ax.set_ylabel("real-time factor, normalized")
    ax.set_title("the demo's experiment: scene, --live (median: bar)")
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="swarm bench-live", description=__doc__.split("\n\n")[0])
    p.add_argument("--runs", type=int, default=3, help="runs of each variant, interleaved (default 3)")
    p.add_argument("--duration", type=float, default=120.0, help="sim seconds of each run (default 120)")
    p.add_argument("--seed", type=int, default=1, help="the runs' seed (default 1)")
    p.add_argument("--out", type=Path, default=ROOT / "out" / "bench_live", help="output directory")
    args = p.parse_args(argv)
    if args.runs < 1:
        p.error(f"--runs: expected N >= 1, got {args.runs}")
    if not args.duration > 0:
        p.error(f"--duration: expected sim seconds > 0, got {args.duration:g}")
    args.out.mkdir(parents=True, exist_ok=True)
    sc = scenario(args.duration, args.out)
    rows = []
    for i in range(args.runs):
        for v in VARIANTS:
            print(f"[bench-live] run {i + 1}/{args.runs}: {v} ...", file=sys.stderr, flush=True)
            out = args.out / f"{v.replace(', ', '_').replace(' ', '_')}_{i}"
            if out.exists():
                shutil.rmtree(out)
            rows.append(one_run(sc, out, args.seed, v))
            r = rows[-1]
            print(f"[bench-live]   real-time factor {r['achieved_rtf']:.2f}, live CPU "
                  f"{r['cpu_s'].get('live', 0.0):.1f} s, recorder CPU {r['cpu_s'].get('recorder', 0.0):.1f} s",
                  file=sys.stderr, flush=True)
    ref = statistics.median(r["calibration_s"] for r in rows)
    for r in rows:  # the factor the run would have had at the median machine speed
        r["normalized_rtf"] = r["achieved_rtf"] * r["calibration_s"] / ref
    med = {v: statistics.median(r["achieved_rtf"] for r in rows if r["variant"] == v) for v in VARIANTS}
    nmed = {v: statistics.median(r["normalized_rtf"] for r in rows if r["variant"] == v) for v in VARIANTS}
    doc = {"duration_s": args.duration, "seed": args.seed, "runs_per_variant": args.runs, "median_rtf": med,
           "relative_to_plain": {v: round(med[v] / med["plain"] - 1.0, 4) for v in VARIANTS},
           "median_normalized_rtf": nmed,
           "normalized_relative_to_plain": {v: round(nmed[v] / nmed["plain"] - 1.0, 4) for v in VARIANTS},
           "load_average": os.getloadavg(), "runs": rows}
    (args.out / "bench_live.json").write_text(json.dumps(doc, indent=2))
    plot(rows, args.out / "bench_live.png")
    lines = ["| variant | real-time factor (runs) | median | vs plain | normalized median, vs plain | live CPU (s) "
             "| recorder CPU (s) |", "|---|---|---|---|---|---|---|"]
    for v in VARIANTS:
        rs = [r for r in rows if r["variant"] == v]
        rtfs = ", ".join(f"{r['achieved_rtf']:.2f}" for r in rs)
        lines.append(f"| {v} | {rtfs} | {med[v]:.2f} | "
                     f"{doc['relative_to_plain'][v] * 100:+.1f} % | "
                     f"{nmed[v]:.2f}, {doc['normalized_relative_to_plain'][v] * 100:+.1f} % | "
                     f"{statistics.median(r['cpu_s'].get('live', 0.0) for r in rs):.1f} | "
                     f"{statistics.median(r['cpu_s'].get('recorder', 0.0) for r in rs):.1f} |")
    print("\n".join(lines))
    print(args.out)
    return 0


def main(argv: list[str] | None = None) -> int:
    return cli.run("swarm bench-live", _main, argv)


if __name__ == "__main__":
    sys.exit(main())
