"""The robots file of a lab: which serial device each robot id answers on. ROS-free.

YAML, one entry per robot, id -> device path::

    # robots.yaml: e-pucks paired over Bluetooth and bound with `sudo rfcomm bind <n> <MAC> 1`
    0: /dev/rfcomm0
    1: /dev/rfcomm1

``load_robots_file`` checks the file against the scenario's robot ids (every id present,
none unknown, no device listed twice) and that every device exists; ``check_ports`` asks every
port for its version (``V``) and says which do not answer.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import yaml

from epuck_bridge_pkg.link import LinkError, probe_version
from swarm_common import strict_yaml

__all__ = ["RobotsFileError", "check_ports", "load_robots_file"]


class RobotsFileError(ValueError):
    """A robots file that cannot be used; the message names the file and the entry."""


def load_robots_file(path: str | Path, ids: Iterable[int], *, check_devices: bool = True) -> dict[int, str]:
    """Robot id -> device path, checked against the scenario's ``ids``.

    Raises:
        RobotsFileError: unreadable file, not a mapping, an id that is not an integer or not in
            the scenario, a robot of the scenario without a device, a device listed twice, or
            (``check_devices``) a device that does not exist.
    """
    p = Path(path)
    try:
        data = strict_yaml.safe_load(p.read_text())
    except OSError as exc:
        raise RobotsFileError(f"{p}: cannot read the robots file: {exc.strerror}") from exc
    except yaml.YAMLError as exc:
        raise RobotsFileError(f"{p}: not valid YAML: {exc}") from exc
    if not isinstance(data, dict) or not data:
        raise RobotsFileError(f"{p}: expected a mapping robot id -> serial device (e.g. '0: /dev/rfcomm0')")
    want = sorted(set(int(k) for k in ids))
    out: dict[int, str] = {}
    for key, dev in data.items():
        if isinstance(key, bool) or not isinstance(key, int):
            raise RobotsFileError(f"{p}: entry {key!r}: the robot id must be an integer, e.g. '0: /dev/rfcomm0'")
        if key not in want:
            raise RobotsFileError(f"{p}: entry {key}: unknown robot id (the scenario has robots "
                                  f"{', '.join(map(str, want))})")
        if not isinstance(dev, str) or not dev.strip():
            raise RobotsFileError(f"{p}: entry {key}: expected a device path, got {dev!r}")
        out[key] = dev.strip()
    seen: dict[str, int] = {}
    for k, dev in out.items():  # before the missing ones: a shared device is named in any file
        if dev in seen:
            raise RobotsFileError(f"{p}: entries {seen[dev]} and {k}: both name {dev}")
        seen[dev] = k
    missing = [k for k in want if k not in out]
    if missing:
        raise RobotsFileError(f"{p}: no device for robot(s) {', '.join(map(str, missing))} of the scenario")
    if check_devices:
        gone = [f"{k}: {dev}" for k, dev in sorted(out.items()) if not os.path.exists(dev)]
        if gone:
            raise RobotsFileError(f"{p}: no such device for {'; '.join(gone)} (robot off or not paired/bound?)")
    return dict(sorted(out.items()))


def check_ports(ports: dict[int, str], timeout: float = 3.0) -> dict[int, str | LinkError]:
    """Robot id -> firmware version, or the error of a port that did not answer ``V`` (in parallel)."""
    def one(dev: str) -> str | LinkError:
        try:
            return probe_version(dev, timeout)
        except LinkError as exc:
            return exc

    with ThreadPoolExecutor(max_workers=max(1, len(ports))) as pool:
        results = dict(zip(ports, pool.map(one, ports.values()), strict=True))
    return results
