"""One run over two machines against the same run on one (issue 22): real-time factor and radio latency.

``./scripts/swarm bench-multi-host [--duration S] [--seed N] [--out DIR]`` runs the demo's
experiment (``epuck_experiment``, 8 e-pucks, lock step, cut to ``--duration`` seconds of sim time)
twice in a network namespace made here ("the base"): once with every agent local, once with agents
4-7 started by ``swarm join`` in a second namespace ("the other machine") joined to the base by a
veth pair, discovery over static peers. For each it reports, from ``run.json`` and a probe:

* the real-time factor achieved (sim seconds per wall second, lock step: every agent runs every
  cycle, so this is the price of the network);
* radio latency in wall time, p50 and p99: a probe in the base namespace stamps every
  ``radio/tx`` packet and ``radio/rx`` copy on the steady clock (bench_swarm.py's probe); a
  remote sender's packet is stamped after it crossed the link, a copy for a remote receiver
  before it crosses back, so one crossing of the veth (no delay added) is not in it;
* whether the two runs' ground truths are equal sample for sample (they must be: lock step
  repeats to the bit, also across hosts).

Writes ``DIR/bench_multi_host.json`` and ``DIR/bench_multi_host.md``. Needs root (namespaces).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from swarm_common import cli

ROOT = Path(__file__).resolve().parents[1]


def ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, timeout=20)


def make_hosts(tag: str) -> dict[str, str]:
    h = {"base": f"swbb{tag}", "remote": f"swbr{tag}", "base_ip": "10.251.0.1", "remote_ip": "10.251.0.2"}
    ip("netns", "add", h["base"])
    ip("netns", "add", h["remote"])
    ip("link", "add", f"{h['base']}v", "type", "veth", "peer", "name", f"{h['remote']}v")
    for ns, addr in ((h["base"], h["base_ip"]), (h["remote"], h["remote_ip"])):
        ip("link", "set", f"{ns}v", "netns", ns)
        ip("-n", ns, "addr", "add", f"{addr}/24", "dev", f"{ns}v")
        ip("-n", ns, "link", "set", f"{ns}v", "up")
        ip("-n", ns, "link", "set", "lo", "up")
    return h


def drop_hosts(h: dict[str, str]) -> None:
    for ns in (h["base"], h["remote"]):
        subprocess.run(["ip", "netns", "del", ns], capture_output=True)


def scenario(duration: float, out: Path) -> Path:
    from swarm_sim_pkg.core.scenario import installed_dirs

    src = next(d / "epuck_experiment.yaml" for d in installed_dirs() if (d / "epuck_experiment.yaml").exists())
    doc = yaml.safe_load(src.read_text())
    doc["base"] = str(src)
    doc["duration"] = duration
    doc["name"] = f"{doc['name']}_{duration:g}s"
    doc["events"] = [e for e in doc.get("events", []) if float(e["t"]) < duration]
    path = out / "scenario.yaml"
    path.write_text(yaml.safe_dump({k: doc[k] for k in ("base", "name", "duration", "events")}))
    return path


def in_ns(ns: str, cmd: list[str], log: Path, env: dict[str, str]) -> subprocess.Popen[bytes]:
    return subprocess.Popen(["ip", "netns", "exec", ns, *cmd], stdout=log.open("wb"), stderr=subprocess.STDOUT,
                            env=env)


def one_run(h: dict[str, str], sc: Path, out: Path, seed: int, remote: bool, domain: str) -> dict[str, Any]:
    env = dict(os.environ, PYTHONUNBUFFERED="1", SWARM_DOMAIN_ID=domain, ROS_DOMAIN_ID=domain)
    probe_env = dict(env, ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET" if remote else "LOCALHOST")
    if remote:
        probe_env["ROS_STATIC_PEERS"] = h["remote_ip"]
    out.mkdir(parents=True, exist_ok=True)
    probe = in_ns(h["base"], [sys.executable, str(ROOT / "scripts" / "bench_swarm.py"), "--probe", "8",
                              str(out / "probe.json")], out / "probe.log", probe_env)
    extra = ["--remote-agents", "4-7", "--peers", h["remote_ip"]] if remote else []
    t0 = time.monotonic()
    base = in_ns(h["base"], [sys.executable, "-m", "swarm_sim_pkg.tools.runner", str(sc), "--seed", str(seed),
                             "--out", str(out / "run"), "--no-plots", "--quiet", *extra], out / "base.log", env)
    join = None
    try:
        if remote:
            end = time.monotonic() + 120
            while not (out / "run" / "join.json").exists():
                if base.poll() is not None or time.monotonic() > end:
                    raise SystemExit(f"bench-multi-host: no join.json; see {out / 'base.log'}")
                time.sleep(0.1)
            join = in_ns(h["remote"], [sys.executable, "-m", "swarm_sim_pkg.tools.join",
                                       str(out / "run" / "join.json"), "--peers", h["base_ip"]],
                         out / "join.log", dict(env, ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET"))
        if base.wait(1800) != 0:
            raise SystemExit(f"bench-multi-host: the run failed; see {out / 'base.log'}")
        if join is not None:
            join.wait(120)
    finally:
        for p in (base, join):
            if p is not None and p.poll() is None:
                p.kill()
        probe.send_signal(signal.SIGTERM)  # ip netns exec execs the probe: this is its pid
        try:
            probe.wait(20)
        except subprocess.TimeoutExpired:
            probe.kill()
    wall = time.monotonic() - t0
    info = json.loads((out / "run" / "run.json").read_text())
    lat = json.loads((out / "probe.json").read_text())["latencies_s"] if (out / "probe.json").exists() else []
    return {"remote_agents": [4, 5, 6, 7] if remote else [], "achieved_rtf": info["achieved_rtf"],
            "wall_s": round(wall, 1), "sim_time_s": info["sim_time_reached_s"],
            "radio_latency_wall_p50_ms": round(1e3 * float(np.percentile(lat, 50)), 2) if lat else None,
            "radio_latency_wall_p99_ms": round(1e3 * float(np.percentile(lat, 99)), 2) if lat else None,
            "radio_copies_probed": len(lat), "out": str(out / "run")}


def truth(run: Path) -> dict[int, np.ndarray]:
    from swarm_sim_pkg import rundata

    t = rundata.load_run(run / "bag").truth
    assert t is not None
    return {round(float(ts) * 1e9): np.stack([t.x[i], t.y[i], t.theta[i]]) for i, ts in enumerate(t.t)}


def _main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="swarm bench-multi-host", description=__doc__.split("\n\n")[0])
    p.add_argument("--duration", type=float, default=30.0, help="sim seconds of the run (default 30)")
    p.add_argument("--seed", type=int, default=1, help="the runs' seed (default 1)")
    p.add_argument("--out", type=Path, default=ROOT / "out" / "bench_multi_host", help="output directory")
    args = p.parse_args(argv)
    if not args.duration > 0:
        p.error(f"--duration: expected sim seconds > 0, got {args.duration:g}")
    if shutil.which("ip") is None or os.geteuid() != 0:
        print("bench-multi-host: error: needs root and iproute2 ('ip') to make network namespaces", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    sc = scenario(args.duration, args.out)
    h = make_hosts(str(os.getpid() % 10000))
    try:
        rows = []
        for remote in (False, True):
            label = "half remote (agents 4-7)" if remote else "all local"
            print(f"[bench-multi-host] {label}: {args.duration:g} s of the demo's experiment ...", file=sys.stderr)
            rows.append(one_run(h, sc, args.out / ("remote" if remote else "local"), args.seed, remote,
                                str(100 + os.getpid() % 100)))
            print(f"[bench-multi-host]   real-time factor {rows[-1]['achieved_rtf']:.2f}, radio latency p99 "
                  f"{rows[-1]['radio_latency_wall_p99_ms']} ms", file=sys.stderr)
    finally:
        drop_hosts(h)
    a, b = truth(Path(rows[0]["out"])), truth(Path(rows[1]["out"]))
    both = sorted(set(a) & set(b))
    equal = sum(np.array_equal(a[t], b[t]) for t in both)
    doc = {"duration_s": args.duration, "seed": args.seed,
           "runs": rows, "ground_truth_equal": f"{equal} of {len(both)}"}
    (args.out / "bench_multi_host.json").write_text(json.dumps(doc, indent=2))
    lines = ["| agents | real-time factor | radio latency p50 / p99 (ms, wall) | wall (s) |", "|---|---|---|---|"]
    for r, label in zip(rows, ("all local", "4-7 in the other namespace"), strict=True):
        lines.append(f"| {label} | {r['achieved_rtf']:.2f} | {r['radio_latency_wall_p50_ms']} / "
                     f"{r['radio_latency_wall_p99_ms']} | {r['wall_s']} |")
    lines.append(f"\nground truth equal at {doc['ground_truth_equal']} instants")
    (args.out / "bench_multi_host.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    print(args.out)
    return 0


def main(argv: list[str] | None = None) -> int:
    return cli.run("swarm bench-multi-host", _main, argv)


if __name__ == "__main__":
    sys.exit(main())
