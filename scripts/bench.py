"""Benchmarks (not tests): estimator cost per agent-update, one agent's whole control cycle
(``core.agent.Agent``: packets in, estimator, law, avoidance, packet out) and the weights-study
wall time.

Run with ``./scripts/swarm bench [--study full|quick|none] [--out DIR]``. Prints a JSON report
and writes it to ``DIR/bench.json``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from swarm_agent_pkg.core.agent import Agent, AgentConfig, Goal, InPacket
from swarm_agent_pkg.core.estimators import ConsensusEstimator, simulate_network
from swarm_common import cli


def time_per_call(fn, min_seconds: float = 1.0) -> float:
    n, t0 = 0, time.perf_counter()
    while True:
        fn()
        n += 1
        el = time.perf_counter() - t0
        if el >= min_seconds:
            return el / n


def bench_estimator(kind: str, neighbours: int, dim: int = 5) -> dict[str, float]:
    rng = np.random.default_rng(0)
    est = ConsensusEstimator(kind, 0.02 if kind == "PI" else 0.0, dim)
    state = est.init(rng.normal(size=dim))
    r = rng.normal(size=dim)
    msgs = rng.normal(size=(neighbours, est.message_size))
    a = np.full(neighbours, 0.23)
    b = np.full(neighbours, 0.03)
    nd = np.full(neighbours, float(neighbours))

    def one() -> None:
        est.step(state, r, msgs, a, 0.4, b=b if kind == "PI" else None, degree=neighbours,
                 neighbor_degrees=nd)

    us = time_per_call(one) * 1e6
    return {"kind": kind, "neighbours": neighbours, "dim": dim, "us_per_agent_update": us}


def bench_network(n: int, dim: int = 5) -> dict[str, float]:
    rng = np.random.default_rng(1)
    a = np.ones((n, n)) - np.eye(n)
    r = rng.normal(size=(n, dim))
    est = ConsensusEstimator("PI", 0.02, dim)
    steps = 2000
    t0 = time.perf_counter()
    simulate_network(est, n=n, inputs=lambda t: r, a_weights=lambda t: 0.23 * a, b_weights=lambda t: 0.03 * a,
                     dt=0.4, t_end=steps * 0.4)
    el = time.perf_counter() - t0
    return {"n": n, "us_per_agent_update_vectorised": el / steps / n * 1e6}


def bench_agent(neighbours: int) -> dict[str, float]:
    """One agent's cycle with ``neighbours`` packets received per cycle (the agent node's work
    without the messages): the cost the stack pays per robot per control period."""
    rng = np.random.default_rng(2)
    agent = Agent(AgentConfig(robot_id=0, rate_hz=10.0, gamma=0.6, a0=1.0, b0=0.5, controller="first_order_central",
                              neighbor_timeout=5.0))
    agent.fix([0.0, 0.0, 0.0], np.diag([1e-4, 1e-4, 4e-4]), 0.0)
    agent.set_goal(Goal(f_star=np.array([0.0, 0.0, 0.1, 0.0, 0.1]), gamma_diag=np.array([0.15, 0.15, 1.5, 3, 1.5]),
                        lambda_diag=np.zeros(5)))
    others = [Agent(AgentConfig(robot_id=j, rate_hz=10.0, gamma=0.6, a0=1.0, b0=0.5)) for j in range(1, neighbours + 1)]
    packets = []
    for o in others:
        o.fix([*rng.uniform(-0.5, 0.5, 2), 0.0], np.diag([1e-4, 1e-4, 4e-4]), 0.0)
        pk = o.step(0.1).packet  # type: ignore[union-attr]
        packets.append(InPacket(sender=o.cfg.robot_id, ref=(float(pk.ref[0]), float(pk.ref[1])), degree=pk.degree,
                                names=pk.names, sizes=pk.sizes, data=pk.data, stamp=0.1))
    clock = [0.0]

    def one() -> None:
        clock[0] += 0.1
        for pk in packets:
            agent.receive(pk, clock[0])
        agent.step(clock[0])

    us = time_per_call(one) * 1e6
    return {"neighbours": neighbours, "us_per_agent_cycle": us}


def _main(argv: Any = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--study", choices=["full", "quick", "none"], default="full")
    ap.add_argument("--out", type=Path, default=Path("out") / "bench")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    report: dict[str, object] = {}
    print("[bench] estimator step cost ...", file=sys.stderr)
    report["estimator"] = [bench_estimator(k, nb) for k in ("P", "PI") for nb in (1, 7, 20)]
    report["network"] = [bench_network(n) for n in (8, 50)]
    print("[bench] agent cycle cost (core.agent.Agent) ...", file=sys.stderr)
    report["agent_cycle"] = [bench_agent(nb) for nb in (1, 7, 31)]
    if args.study != "none":
        print(f"[bench] weights study ({args.study}) ...", file=sys.stderr)
        cmd = [sys.executable, "-m", "swarm_agent_pkg.tools.weights_study", "--out", str(args.out / "study")]
        if args.study == "quick":
            cmd.append("--quick")
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True)
        report["weights_study"] = {"mode": args.study, "wall_s": time.perf_counter() - t0}
    text = json.dumps(report, indent=2)
    (args.out / "bench.json").write_text(text + "\n")
    print(text)
    return 0


def main(argv: Any = None) -> int:
    """The command line (exit codes and errors: ``swarm_common.cli``)."""
    return cli.run("swarm bench", _main, argv)


if __name__ == "__main__":
    sys.exit(main())
