"""``./scripts/swarm demo``: the project's main job.

Until the e-puck formation experiment lands (issue 3) the main job is the quick version of
the Ch. 3 consensus-weights study. The output directory is printed on the last line.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from swarm_agent_pkg.tools import weights_study


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="swarm demo", description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out") / time.strftime("demo-%Y%m%d-%H%M%S"),
                        help="output directory (default: out/demo-<time>)")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args(argv)
    rc = weights_study.main(["--quick", "--out", str(args.out), "--seed", str(args.seed)])
    if rc:
        return int(rc)
    print(f"plots (PNG) and data (CSV, JSON) of the quick Ch. 3 weights study are in {args.out}")
    print(args.out.resolve())
    return 0


if __name__ == "__main__":
    sys.exit(main())
