"""Where a run's time goes: one experiment under py-spy, its samples summed per process and per kind.

``./scripts/swarm profile SCENARIO [--duration S] [--agents-per-process K] [--out DIR]`` runs
the scenario (shortened to ``--duration`` seconds of sim time, events beyond it dropped) through
the runner under ``py-spy record --subprocesses`` (100 samples per second and process) and
writes ``DIR/profile.json`` and ``DIR/profile.md``: for every process of the run its CPU
seconds (from ``run.json``) and the share of its samples in each kind of work:

* start-up (imports, node creation), executor (rclpy's spin machinery and the C++ below it:
  waiting, taking and deserializing messages), ``/clock`` handling (rclpy's TimeSource),
* the agent's control cycle (compute / publish), radio packets, sensor and command callbacks,
* the simulator's lock step and its step (models, arena, publishing), the recorder's bag writes,
* other (named by its innermost frame).

py-spy sees Python frames: time inside a C++ call is charged to the Python frame that made it
(``Publisher.publish`` includes serialization and the DDS write; the executor's spin includes
the EventsExecutor's C++ queue). Sampling slows the processes down, so the run's own real-time
factor under the profiler is lower than without it; the shares are what matter.
"""

from __future__ import annotations

import argparse
import collections
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import yaml

from swarm_common import cli

KINDS = (
    ("start-up (imports, node creation)", ("importlib", "Node.__init__", "_find_and_load")),
    ("bag write", ("BagWriter", "Writer.write", "Writer.close")),
    ("control cycle: publish", ("AgentNode._cycle>publish", "AgentNode._tick>publish")),
    ("control cycle: compute", ("AgentNode._cycle", "Agent.step")),
    ("/clock handling", ("clock_callback", "TimeSource")),
    ("sim step (models, arena, publish)", ("SimulatorNode._step", "SimulatorNode._publish")),
    ("lock step", ("_on_tick_report", "_lockstep_ready", "_lagging")),
    ("radio packets", ("_on_packet", "_on_tx", "_deliver")),
    ("sensor / command callbacks", ("_on_odom", "_on_fix", "_on_truth", "_on_cmd", "_on_frame")),
    ("publish (other)", ("publish",)),
    ("executor (spin, take, deserialize)", ("spin_once", "spin_nodes", "wait_for_ready", "_take", "handler")),
)


def process_name(label: str) -> str:
    m = re.search(r"(agent_group|agent_node|simulator_node|radio_node|recorder_node|localizer_node)", label)
    if m is None:
        return "runner"
    if m.group(1) in ("agent_group", "agent_node"):
        ns = re.search(r"__ns:=/(epuck_\d+)", label)
        if ns:
            return f"agent {ns.group(1)}"
        m_ids = re.search(r"--ids ([\d ]+)", label)
        ids = m_ids.group(1).split() if m_ids else ["?"]
        return f"agents {ids[0]}-{ids[-1]}" if len(ids) > 1 else f"agents {ids[0]}"
    return m.group(1).removesuffix("_node")


def kind_of(frames: list[str]) -> str:
    names = [f.split(" (")[0] for f in frames]
    joined = ">".join(names)
    for kind, needles in KINDS:
        for needle in needles:
            if ">" in needle:
                a, b = needle.split(">")
                if a in joined and b in joined.split(a, 1)[1]:
                    return kind
            elif needle in joined:
                return kind
    return "other: " + (names[-1] if names else "idle")


def aggregate(raw: Path) -> dict[str, collections.Counter[str]]:
    out: dict[str, collections.Counter[str]] = collections.defaultdict(collections.Counter)
    for line in raw.read_text().splitlines():
        stack, _, count = line.rpartition(" ")
        frames = stack.split(";")
        procs = [f for f in frames if f.startswith("process ")]
        name = process_name(procs[-1]) if procs else "runner"
        out[name][kind_of([f for f in frames if not f.startswith("process ")])] += int(count)
    return out


def table(agg: dict[str, collections.Counter[str]], cpu: dict[str, float], top: int = 6) -> str:
    lines = ["| process | CPU s | where its samples went |", "|---|---|---|"]
    for name in sorted(agg, key=lambda n: -cpu.get(n, 0.0)):
        c = agg[name]
        total = sum(c.values())
        parts = ", ".join(f"{k} {100 * v / total:.0f} %" for k, v in c.most_common(top))
        lines.append(f"| {name} | {cpu.get(name, float('nan')):.1f} | {parts} |")
    return "\n".join(lines)


def _main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="swarm profile", description=__doc__.splitlines()[0])
    ap.add_argument("scenario", help="scenario YAML file or installed name")
    ap.add_argument("--duration", type=float, default=60.0, help="sim seconds to run (default 60)")
    ap.add_argument("--agents-per-process", type=int, default=None, metavar="K")
    ap.add_argument("--rate", type=int, default=100, help="py-spy samples per second (default 100)")
    ap.add_argument("--speed", type=float, default=None,
                    help="the runner's --speed (default: 100 in lock step, 1 for a free-running scenario)")
    ap.add_argument("--out", type=Path, default=Path("out") / "profile")
    args = ap.parse_args(argv)
    from swarm_sim_pkg.tools.runner import scenario_path

    src = scenario_path(args.scenario)
    sc: dict[str, Any] = yaml.safe_load(src.read_text())
    if "base" in sc:
        sc["base"] = str((src.parent / sc["base"]).resolve())
    sc["duration"] = args.duration
    sc["events"] = [e for e in sc.get("events", []) if float(e["t"]) < args.duration]
    args.out.mkdir(parents=True, exist_ok=True)
    scen = args.out / "scenario.yaml"
    scen.write_text(yaml.safe_dump(sc))
    raw = args.out / "pyspy.txt"
    run_dir = args.out / "run"
    shutil.rmtree(run_dir, ignore_errors=True)  # the recorder refuses an existing bag
    cmd = ["py-spy", "record", "--subprocesses", "--format", "raw", "-r", str(args.rate), "-o", str(raw), "--",
           sys.executable, "-m", "swarm_sim_pkg.tools.runner", str(scen), "--out", str(run_dir), "--quiet"]
    if args.agents_per_process is not None:
        cmd += ["--agents-per-process", str(args.agents_per_process)]
    lockstep = (sc.get("sim") or {}).get("lockstep", True)
    cmd += ["--speed", str(args.speed if args.speed is not None else (100.0 if lockstep else 1.0))]
    print(f"[profile] {' '.join(cmd)}", file=sys.stderr, flush=True)
    subprocess.run(cmd, check=True)
    info = json.loads((run_dir / "run.json").read_text())
    agg = aggregate(raw)
    cpu = {}
    for child, res in info["resources"].items():
        key = ("agents " + child.removeprefix("agents_")) if child.startswith("agents_") \
            else ("agent epuck_" + child.removeprefix("agent_")) if child.startswith("agent_") else child
        cpu[key] = res["cpu_s"]
    report = {"scenario": sc["name"], "duration_s": args.duration, "agents_per_process": info["agents_per_process"],
              "achieved_rtf_under_profiler": info["achieved_rtf"], "cpu_s": cpu,
              "samples": {k: dict(v.most_common()) for k, v in agg.items()}}
    (args.out / "profile.json").write_text(json.dumps(report, indent=2) + "\n")
    text = table(agg, cpu)
    (args.out / "profile.md").write_text(text + "\n")
    print(text)
    return 0


def main(argv: Any = None) -> int:
    """The command line (exit codes and errors: ``swarm_common.cli``)."""
    return cli.run("swarm profile", _main, argv)


if __name__ == "__main__":
    sys.exit(main())
