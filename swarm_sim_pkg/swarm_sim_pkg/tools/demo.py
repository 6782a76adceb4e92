"""``./scripts/swarm demo``: the project's main job - the thesis's e-puck formation experiment.

Runs the installed ``epuck_experiment`` scenario (8 simulated e-pucks, two goals, two robots
switched off; every robot its own agent node, all agents hosted in one process by default;
radio with 20 % loss, 1 Hz camera, lock step) through the runner, writes the bag,
``metrics.json`` and plots, prints per phase the goal error e, the centroid error and the
covariance error read from the bag's ground truth, and the output directory on its last line.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from swarm_common import cli
from swarm_sim_pkg.tools import runner


def _main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="swarm demo", description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None, help="output directory (default out/demo-<time>)")
    parser.add_argument("--speed", type=float, default=100.0,
                        help="upper limit of sim seconds per wall second (default 100; the lock step sets the pace)")
    parser.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    parser.add_argument("--seeds", type=int, default=1, metavar="N", help="run N seeds, report the worst case")
    parser.add_argument("--agents-per-process", type=int, default=None, metavar="K",
                        help="agents per process (default: the scenario's, all in one; 1: one process per agent)")
    parser.add_argument("--scenario", default="epuck_experiment", help="scenario to run (default epuck_experiment)")
    parser.add_argument("--check", action="store_true", help="exit 1 when a phase misses its thresholds")
    parser.add_argument("--force", action="store_true", help="replace an existing --out holding a previous run")
    parser.add_argument("--live", action="store_true", help="serve the run to Foxglove while it runs (docs/viewing.md)")
    parser.add_argument("--port", type=int, default=8765, help="--live: the WebSocket port (default 8765)")
    args = parser.parse_args(argv)
    out = args.out or Path("out") / time.strftime("demo-%Y%m%d-%H%M%S")
    extra = ["--seed", str(args.seed)] if args.seed is not None else []
    if args.agents_per_process is not None:
        extra += ["--agents-per-process", str(args.agents_per_process)]
    extra += [flag for flag, on in (("--check", args.check), ("--force", args.force), ("--live", args.live)) if on]
    if args.live:
        extra += ["--port", str(args.port)]
    return runner.main([args.scenario, "--out", str(out), "--speed", str(args.speed),
                        "--seeds", str(args.seeds), *extra], prog="swarm demo")


def main(argv: Any = None) -> int:
    """The command line (exit codes and errors: ``swarm_common.cli``)."""
    return cli.run("swarm demo", _main, argv)


if __name__ == "__main__":
    sys.exit(main())
