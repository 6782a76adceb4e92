"""``./scripts/swarm join JOIN.json``: this machine's part of a run spread over several (docs/multi-host.md).

Starts the agents that the base (``swarm run ... --remote-agents IDS``) left to other machines,
with the run's parameters from its join file, on the run's ROS domain with discovery beyond this
host (``--peers`` for networks without multicast), and exits when the run ends. Before starting
anything it refuses a join file whose message definitions differ from this machine's, ids that
are not remote in that run, and (the base's answer to its join request) a join file of another
run. A killed agent does not stop the run: the base's lock step goes on without it.

    ./scripts/swarm join JOIN.json [--ids IDS] [--agents-per-process K] [--peers HOST,...]
"""

from __future__ import annotations

import argparse
import json
import os
import secrets
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from swarm_common import cli
from swarm_sim_pkg.core.scenario import ScenarioError
from swarm_sim_pkg.tools.launch import agent_commands, executable, interrupt
from swarm_sim_pkg.tools.remote import (
    JOIN_TOPIC,
    REPLY_TOPIC,
    RUN_TOPIC,
    JoinFile,
    discovery_env,
    parse_ids,
    parse_peers,
)

PROG = "swarm join"
#: how long to wait for the base's answer to the join request (wall s)
ANSWER_TIMEOUT = 60.0



BASE_GONE_S = 5.0  # the base missing this long (wall s) ends the remote part, as its "ended" would

def say(msg: str) -> None:
    print(f"[join] {msg}", file=sys.stderr, flush=True)


def _main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[0])
    p.add_argument("join_file", type=Path, metavar="JOIN.json", help="the join file the base wrote (DIR/join.json)")
    p.add_argument("--ids", default=None, help="only these of the run's remote agents (4-7 or 4,5); default: all")
    p.add_argument("--agents-per-process", type=int, default=None, metavar="K",
                   help="K agents per process (0: all in one); default: the run's")
    p.add_argument("--peers", default=None, metavar="HOST,...",
                   help="also discover these hosts by unicast (ROS_STATIC_PEERS), e.g. the base's address")
    p.add_argument("--log-dir", type=Path, default=None, help="the agents' logs (default: a temporary folder)")
    args = p.parse_args(argv)
    join = JoinFile.read(args.join_file)
    join.check_messages()
    n = max(join.remote_ids) + 1
    ids = join.select(None if args.ids is None else parse_ids(args.ids, n, "--ids"))
    per = join.doc["agents_per_process"] if args.agents_per_process is None else args.agents_per_process
    if per < 0:
        raise ScenarioError(f"--agents-per-process: expected K >= 0 (0: all in one process), got {per}")
    os.environ.pop("ROS_STATIC_PEERS", None)
    os.environ.update({"ROS_DOMAIN_ID": str(join.doc["domain_id"]),
                       **discovery_env(parse_peers(args.peers) or list(join.doc.get("peers") or []))})
    logs = args.log_dir or Path(tempfile.mkdtemp(prefix="swarm-join-"))
    logs.mkdir(parents=True, exist_ok=True)
    return _run(join, ids, per, logs)


def _run(join: JoinFile, ids: list[int], per: int, logs: Path) -> int:
    import rclpy
    from std_msgs.msg import String

    from swarm_common import qos

    rclpy.init()
    node = rclpy.create_node(f"join_{os.getpid()}")
    replies: list[dict[str, Any]] = []
    state: list[str] = []
    nonce = secrets.token_hex(8)
    node.create_subscription(String, REPLY_TOPIC, lambda m: replies.append(json.loads(m.data)), qos.COMMAND)
    node.create_subscription(String, RUN_TOPIC, lambda m: state.append(m.data), qos.LATCHED)
    pub = node.create_publisher(String, JOIN_TOPIC, qos.COMMAND)
    request = String(data=json.dumps({"token": join.token, "ids": ids, "host": socket.gethostname(), "nonce": nonce}))
    procs: list[tuple[str, subprocess.Popen[bytes]]] = []
    stop: list[int] = []
    previous = {s: signal.signal(s, lambda signum, _f: stop.append(signum)) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        say(f"asking the base (domain {join.doc['domain_id']}, {', '.join(join.doc['base']['addresses'])}) to take "
            f"agents {', '.join(map(str, ids))}")
        deadline = time.monotonic() + ANSWER_TIMEOUT
        answer: dict[str, Any] | None = None
        last = 0.0
        while answer is None and time.monotonic() < deadline and not stop:
            if time.monotonic() - last > 1.0:
                last = time.monotonic()
                pub.publish(request)
            rclpy.spin_once(node, timeout_sec=0.1)
            answer = next((r for r in replies if r.get("nonce") == nonce), None)
        if stop:
            return cli.INTERRUPTED
        if answer is None:
            raise ScenarioError(f"no base answered within {ANSWER_TIMEOUT:g} s on domain {join.doc['domain_id']}: is "
                                f"the run still waiting for its remote agents? Without multicast between the "
                                f"machines give --peers {','.join(join.doc['base']['addresses'])} (docs/multi-host.md)")
        if not answer.get("ok"):
            raise ScenarioError(f"{join.path}: the base refused: {answer.get('reason')}")
        if state and state[-1] == "ended":
            raise ScenarioError(f"{join.path}: that run has ended")
        key_file = join.write_key(logs)
        for name, exe, args, robots in agent_commands(join.agent_params(ids, key_file), per):
            log = (logs / f"{name}.log").open("wb")
            procs.append((name, subprocess.Popen([executable("swarm_agent_pkg", exe), *args], stdout=log,
                                                 stderr=subprocess.STDOUT)))
            say(f"started {name} (robots {', '.join(map(str, robots))}); log {log.name}")
        gone: set[str] = set()
        base_seen = False
        base_left: float | None = None  # since when the base's runner has been missing from the graph
        while not stop:
            rclpy.spin_once(node, timeout_sec=0.2)
            if state and state[-1] == "ended":
                say("the run has ended")
                break
            # the base's runner gone from the graph for BASE_GONE_S: the run is over even if its
            # "ended" was lost (a graph query over a lossy link can miss it for a moment: not at once)
            base_up = node.count_publishers(RUN_TOPIC) > 0
            base_seen = base_seen or base_up
            base_left = None if base_up or not base_seen else (base_left or time.monotonic())
            if base_left is not None and time.monotonic() - base_left >= BASE_GONE_S:
                say(f"the base's runner has been gone for {BASE_GONE_S:g} s: the run has ended")
                break
            for name, proc in procs:
                if name not in gone and proc.poll() is not None:
                    gone.add(name)
                    say(f"{name} ended with code {proc.returncode}; the run goes on without it")
            if all(proc.poll() is not None for _, proc in procs):
                say("every agent here has ended")
                break
        return cli.INTERRUPTED if stop else cli.OK
    finally:
        interrupt([proc for _, proc in procs])
        node.destroy_node()
        rclpy.try_shutdown()
        for s, h in previous.items():
            signal.signal(s, h)


def main(argv: Sequence[str] | None = None) -> int:
    return cli.run(PROG, _main, argv)


if __name__ == "__main__":
    sys.exit(main())
