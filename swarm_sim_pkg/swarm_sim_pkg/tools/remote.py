"""One run over several machines (docs/multi-host.md): the base's remote agents, the join file, discovery.

The base (``swarm run ... --remote-agents IDS``) starts everything but those agents, with DDS
discovery beyond localhost, and writes ``DIR/join.json``; ``swarm join DIR/join.json`` on another
machine starts them with the run's parameters. The join file holds what the remote part needs
and nothing it could get wrong: the run's domain id, token and packet key, each remote agent's
parameters, how the agents are grouped into processes, the base's addresses, and the hashes of
the message definitions the run was built with.

Joining is a handshake on the run's domain: the remote part says ``{"token", "ids", "host"}`` on
``/swarm/join`` (std_msgs/String, JSON) and the base answers on ``/swarm/join_reply`` whether it
takes those agents (a wrong token: the join file of another run; ids that are not remote in this
run). The base holds sim time until every remote agent is connected, then runs; at its end it says
``ended`` on ``/swarm/run`` (latched), and the remote parts stop their agents and exit.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import secrets
import socket
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from swarm_sim_pkg.core.scenario import ScenarioError

__all__ = ["JOIN_VERSION", "JoinFile", "RemoteAgents", "discovery_env", "local_addresses", "message_hashes",
           "parse_ids", "parse_peers"]

JOIN_VERSION = 1
JOIN_TOPIC, REPLY_TOPIC, RUN_TOPIC = "/swarm/join", "/swarm/join_reply", "/swarm/run"


def parse_ids(text: str, n: int, what: str = "--remote-agents") -> list[int]:
    """``4-7`` or ``4,5,6,7`` (or a mix, ``0,4-6``) as sorted robot ids, each in ``[0, n)``."""
    ids: set[int] = set()
    for part in str(text).split(","):
        m = re.fullmatch(r"\s*(\d+)\s*(?:-\s*(\d+)\s*)?", part)
        if not m:
            raise ScenarioError(f"{what}: expected robot ids like 4-7 or 4,5,6,7, got {text!r}")
        lo, hi = int(m.group(1)), int(m.group(2) or m.group(1))
        if hi < lo:
            raise ScenarioError(f"{what}: the range {part.strip()!r} runs backwards")
        ids.update(range(lo, hi + 1))
    bad = sorted(k for k in ids if k >= n)
    if bad:
        raise ScenarioError(f"{what}: robot(s) {', '.join(map(str, bad))} not in this run (robots 0-{n - 1})")
    return sorted(ids)


def parse_peers(text: str | None) -> list[str]:
    """``--peers HOST,...`` as a list (empty: multicast discovery only)."""
    if not text:
        return []
    peers = [p.strip() for p in str(text).split(",") if p.strip()]
    for p in peers:
        if not re.fullmatch(r"[A-Za-z0-9_.:-]+", p):
            raise ScenarioError(f"--peers: expected host names or addresses separated by commas, got {p!r}")
    return peers


def discovery_env(peers: list[str]) -> dict[str, str]:
    """DDS discovery beyond this host: the subnet by multicast, and the ``peers`` by unicast
    (Jazzy's ``ROS_AUTOMATIC_DISCOVERY_RANGE`` and ``ROS_STATIC_PEERS``), for a network without
    multicast."""
    env = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}
    if peers:
        env["ROS_STATIC_PEERS"] = ";".join(peers)
    return env


def local_addresses() -> list[str]:
    """This machine's IPv4 addresses other than loopback (``ip -j -4 addr``), for the join file."""
    try:
        out = subprocess.run(["ip", "-j", "-4", "addr"], capture_output=True, text=True, timeout=5, check=True).stdout
        addrs = [a["local"] for itf in json.loads(out) for a in itf.get("addr_info", [])
                 if not str(a.get("local", "")).startswith("127.")]
    except (OSError, subprocess.SubprocessError, ValueError, KeyError):
        addrs = []
    return addrs or [socket.gethostname()]


def message_hashes() -> dict[str, str]:
    """SHA-256 of every installed swarm_msgs message definition (``msg/*.msg``): two machines with
    the same hashes read each other's messages the same way."""
    from ament_index_python.packages import get_package_share_directory

    share = Path(get_package_share_directory("swarm_msgs")) / "msg"
    return {p.stem: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(share.glob("*.msg"))}


@dataclass(frozen=True)
class RemoteAgents:
    """``--remote-agents``: the robot ids whose agents run elsewhere, and ``--peers``."""

    ids: list[int]
    peers: list[str]
    join_timeout: float = 300.0


@dataclass(frozen=True)
class JoinFile:
    """``DIR/join.json`` (module docstring)."""

    path: Path
    doc: dict[str, Any]

    @staticmethod
    def write(path: Path, *, scenario: str, seed: int, domain: int, remote: RemoteAgents,
              agents: dict[int, dict[str, Any]], agents_per_process: int, key_file: Path) -> JoinFile:
        key = secrets.token_hex(32)
        key_file.write_text(key + "\n")
        key_file.chmod(0o600)
        doc = {"version": JOIN_VERSION, "scenario": scenario, "seed": seed, "domain_id": domain,
               "token": secrets.token_hex(16), "key": key, "remote_ids": remote.ids,
               "agents": {str(k): agents[k] for k in remote.ids}, "agents_per_process": agents_per_process,
               "base": {"hostname": socket.gethostname(), "addresses": local_addresses()},
               "peers": remote.peers, "messages": message_hashes()}
        path.write_text(json.dumps(doc, indent=1) + "\n")
        path.chmod(0o600)  # it holds the run's key
        return JoinFile(path, doc)

    @staticmethod
    def read(path: Path) -> JoinFile:
        try:
            doc = json.loads(Path(path).read_text())
        except OSError as exc:
            raise ScenarioError(f"{path}: cannot read the join file ({exc.strerror})") from exc
        except ValueError as exc:
            raise ScenarioError(f"{path}: not a join file (not JSON: {exc})") from exc
        keys = ("version", "token", "key", "domain_id", "remote_ids", "agents", "agents_per_process", "messages")
        if not isinstance(doc, dict) or any(k not in doc for k in keys):
            raise ScenarioError(f"{path}: not a join file of swarm run --remote-agents (needs {', '.join(keys)})")
        if doc["version"] != JOIN_VERSION:
            raise ScenarioError(f"{path}: join file version {doc['version']!r}; this checkout reads {JOIN_VERSION}")
        return JoinFile(Path(path), doc)

    @property
    def token(self) -> str:
        return str(self.doc["token"])

    @property
    def remote_ids(self) -> list[int]:
        return [int(k) for k in self.doc["remote_ids"]]

    def check_messages(self) -> None:
        """Refuse a run built with other message definitions than this machine's."""
        ours, theirs = message_hashes(), dict(self.doc["messages"])
        differ = sorted(k for k in set(ours) | set(theirs) if ours.get(k) != theirs.get(k))
        if differ:
            raise ScenarioError(f"{self.path}: the base's message definitions differ from this machine's "
                                f"({', '.join(differ)}): check out the base's commit here and run "
                                "./scripts/swarm setup")

    def select(self, ids: list[int] | None) -> list[int]:
        """The ids to start here (default: every remote one); refuses ids not remote in the run."""
        if ids is None:
            return self.remote_ids
        bad = sorted(set(ids) - set(self.remote_ids))
        if bad:
            raise ScenarioError(f"--ids: robot(s) {', '.join(map(str, bad))} are not remote in this run (remote: "
                                f"{', '.join(map(str, self.remote_ids))})")
        return sorted(ids)

    def agent_params(self, ids: list[int], key_file: Path) -> dict[int, dict[str, Any]]:
        out = {}
        for k in ids:
            p = dict(self.doc["agents"][str(k)])
            if "radio_key_file" in p:
                p["radio_key_file"] = str(key_file)
            out[k] = p
        return out

    def write_key(self, directory: Path) -> Path:
        path = directory / "radio.key"
        path.write_text(str(self.doc["key"]) + "\n")
        os.chmod(path, 0o600)
        return path
