"""``probe``: ask e-pucks for their firmware version (``V``) over their serial ports.

    probe /dev/rfcomm0 /dev/rfcomm1 ...
    probe --robots robots.yaml

Prints one JSON object, device or robot id -> version or error; exit status 1 when a port
does not answer.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

import yaml

from epuck_bridge_pkg.robots import RobotsFileError, check_ports, load_robots_file
from swarm_common import cli, strict_yaml


def _main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="probe", description=__doc__.splitlines()[0])
    ap.add_argument("ports", nargs="*", help="serial devices")
    ap.add_argument("--robots", help="a robots file (YAML id -> device); all its robots are probed")
    ap.add_argument("--timeout", type=float, default=3.0, help="seconds to wait for each answer (default 3)")
    args = ap.parse_args(argv)
    if not args.ports and not args.robots:
        ap.error("give serial devices or --robots FILE")
    if not 0 < args.timeout <= 600:
        ap.error(f"--timeout: expected seconds in (0, 600], got {args.timeout:g}")
    ports = dict(enumerate(args.ports))
    if args.robots:
        try:
            with open(args.robots) as f:
                ids = [int(k) for k in (strict_yaml.safe_load(f.read()) or {}) if isinstance(k, int)]
            ports = load_robots_file(args.robots, ids, check_devices=False)
        except (RobotsFileError, OSError, yaml.YAMLError) as exc:
            print(f"probe: error: {exc}", file=sys.stderr)
            return 2
    res = check_ports(ports, args.timeout)
    out = {(str(k) if args.robots else ports[k]): (v if isinstance(v, str) else f"error: {v}") for k, v in res.items()}
    print(json.dumps(out, indent=2))
    return 0 if all(isinstance(v, str) for v in res.values()) else 1


def main(argv: Any = None) -> int:
    """The command line (exit codes and errors: ``swarm_common.cli``)."""
    return cli.run("probe", _main, argv)


if __name__ == "__main__":
    sys.exit(main())
