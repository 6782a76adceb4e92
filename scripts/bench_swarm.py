"""Swarm benchmarks (not tests): run real multi-process experiments and measure them.

``./scripts/swarm bench-swarm [--sizes 4 8 12 16] [--out DIR]`` reports:

* the largest swarm of agent processes that keeps a 10 Hz control rate with < 5 % late
  cycles (speed 1, lock step off: sim time paced to wall time; a cycle is late when the interval between
  two of an agent's estimates, by their stamps, exceeds 1.5 periods, or when the simulator
  itself cannot hold real time);
* CPU (share of one core) and resident memory per agent process;
* radio latency p50 / p99 (sender stamp to receipt, as each agent measures it);
* decentralized (PI) vs central (true f) time to goal on the same scenario, as a ratio.

Everything is read back from the runs' bags and ``run.json``.
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from swarm_sim_pkg import bagio
from swarm_sim_pkg.tools.runner import run_experiment

ROOT = Path(__file__).resolve().parents[1]
E2E = ROOT / "tests" / "data" / "e2e_epuck.yaml"


def scaling_scenario(n: int, duration: float) -> dict[str, Any]:
    base = yaml.safe_load(E2E.read_text())
    sc = copy.deepcopy(base)
    sc["name"] = f"bench_n{n}"
    sc["duration"] = duration
    sc["robots"] = {"count": n, "placement": "random", "area": [-1.2, 1.2, -1.2, 1.2], "min_separation": 0.2}
    sc["agent"]["rate_hz"] = 10.0
    sc["agent"]["broadcast_hz"] = 10.0
    sc["events"] = []
    # Free running, as on real robots: in lock step the simulator waits for every agent, no
    # cycle is ever late and the late-cycle count would measure nothing.
    sc["sim"] = {**sc.get("sim", {}), "lockstep": False}
    return sc


def late_fraction(bag: Path, n: int, rate: float, t_skip: float) -> tuple[float, list[float]]:
    stamps: dict[str, list[float]] = {}
    lat: list[tuple[float, float]] = []
    topics = [f"/epuck_{k}/estimate" for k in range(n)]
    for topic, _, msg in bagio.read_bag(bag, topics=topics):
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        stamps.setdefault(topic, []).append(t)
        if list(msg.layout_names) == ["rx_latency_p50_p99"]:
            lat.append((float(msg.data[0]), float(msg.data[1])))
    late = total = 0
    for ts in stamps.values():
        d = np.diff(np.asarray([t for t in ts if t >= t_skip]))
        total += d.size
        late += int(np.count_nonzero(d > 1.5 / rate))
    p50 = float(np.median([a for a, _ in lat])) if lat else float("nan")
    p99 = float(np.median([b for _, b in lat])) if lat else float("nan")
    return (late / total if total else 1.0), [p50, p99]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[4, 8, 12, 16])
    ap.add_argument("--duration", type=float, default=30.0, help="sim seconds per scaling run")
    ap.add_argument("--out", type=Path, default=Path("out") / "bench-swarm")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    report: dict[str, Any] = {"scaling": []}
    largest_ok = 0
    for n in args.sizes:
        print(f"[bench] {n} agents at 10 Hz, speed 1 ...", file=sys.stderr, flush=True)
        d = args.out / f"n{n}"
        scen = args.out / f"bench_n{n}.yaml"
        scen.write_text(yaml.safe_dump(scaling_scenario(n, args.duration)))
        run_experiment(str(scen), d, speed=1.0, seed=None, quiet=True)
        info = json.loads((d / "run.json").read_text())
        wall = float(info["wall_time_s"])
        frac, (p50, p99) = late_fraction(d / "bag", n, 10.0, t_skip=2.0)
        agents = {k: v for k, v in info["resources"].items() if k.startswith("agent_")}
        cpu = [v["cpu_s"] / max(wall, 1e-9) for v in agents.values()]
        rss = [v["rss_mb"] for v in agents.values()]
        rtf = info.get("achieved_rtf") or 0.0
        ok = frac < 0.05 and rtf >= 0.95
        largest_ok = n if ok else largest_ok
        row = {"agents": n, "late_fraction": frac, "achieved_rtf": rtf, "ok": ok,
               "cpu_per_agent_core_share": float(np.mean(cpu)) if cpu else None,
               "rss_mb_per_agent": float(np.mean(rss)) if rss else None,
               "radio_latency_p50_s": p50, "radio_latency_p99_s": p99}
        report["scaling"].append(row)
        print(f"[bench] {json.dumps(row)}", file=sys.stderr, flush=True)
    report["largest_swarm_at_10hz_under_5pct_late"] = largest_ok

    ttg: dict[str, Any] = {}
    for est in ("PI", "central"):
        print(f"[bench] time to goal, estimator {est} ...", file=sys.stderr, flush=True)
        d = args.out / f"ttg_{est}"
        run_experiment(str(E2E), d, speed=4.0, seed=None, estimator=est, quiet=True)
        m = json.loads((d / "metrics.json").read_text())
        ttg[est] = [ph.get("time_to_settle") for ph in m["phases"]]
    report["time_to_goal_s"] = ttg
    report["decentralized_over_central_per_phase"] = [
        (d / c) if d is not None and c else None for d, c in zip(ttg["PI"], ttg["central"], strict=False)]
    text = json.dumps(report, indent=2)
    (args.out / "bench_swarm.json").write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    t0 = time.monotonic()
    rc = main()
    print(f"[bench] done in {time.monotonic() - t0:.0f} s", file=sys.stderr)
    sys.exit(rc)
