"""``./scripts/swarm demo``: the project's main job - the thesis's e-puck formation experiment.

Runs the installed ``epuck_experiment`` scenario (8 simulated e-pucks, every robot its own
agent process, radio with 20 % loss, 1 Hz camera) through the runner, writes the bag,
``metrics.json`` and plots, and prints the output directory on its last line.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from swarm_sim_pkg.tools import runner


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="swarm demo", description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None, help="output directory (default out/demo-<time>)")
    parser.add_argument("--speed", type=float, default=8.0, help="sim seconds per wall second (default 8)")
    parser.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    parser.add_argument("--scenario", default="epuck_experiment", help="scenario to run (default epuck_experiment)")
    args = parser.parse_args(argv)
    out = args.out or Path("out") / time.strftime("demo-%Y%m%d-%H%M%S")
    extra = ["--seed", str(args.seed)] if args.seed is not None else []
    return runner.main([args.scenario, "--out", str(out), "--speed", str(args.speed), *extra])


if __name__ == "__main__":
    sys.exit(main())
