"""Swarm benchmarks (not tests): run real multi-process experiments and measure them.

``./scripts/swarm bench-swarm [--sizes 8 16 32 64] [--groupings 1 half 0] [--out DIR]`` reports,
for each swarm size and each way of grouping agents into processes (``--agents-per-process``
K: ``1`` one process per agent, the ``ros2 run`` shape; ``half`` two processes; ``0`` all
agents in one process):

* **free running** (lock step off, speed 1: sim time paced to wall time, as on real robots):
  the fraction of late control cycles (an agent's consecutive estimate stamps more than 1.5
  periods apart; 10 Hz control, the e-pucks' 2.5 Hz broadcasts, all-to-all radio with 20 %
  loss) and whether the simulator held real time (achieved real-time factor >= 0.95); the
  largest size with < 5 % late cycles;
* CPU (share of one core) and resident memory per agent (a process's numbers divided by the
  agents it hosts);
* radio latency in **wall time**: a probe process subscribes every ``radio/tx`` and
  ``radio/rx`` and stamps each on receipt with the steady clock; latency = receipt of a copy
  minus receipt of its packet (the model's 5 ms latency and 2 ms jitter included; the probe is
  one more reader on every radio topic, so this is a slight overestimate);
* a **lock-step** run of 32 point-robot agents at 10 Hz for 60 s of sim time: wall time of the
  whole run including start-up and analysis, for each grouping;
* decentralized (PI) vs central (true f) time to goal on the end-to-end scenario, as a ratio;
* the demo (``epuck_experiment``): wall time with start-up and analysis, real-time factor, bag
  size and the per-phase errors; ``fig5_pi``'s bag size (MB, MB per minute of sim time);
  with ``--parts ... tests`` the wall time of ``./scripts/swarm test``.

Everything is read back from the runs' bags, ``run.json`` and the probe's records, and written to
``DIR/bench_swarm.json`` and ``DIR/bench_swarm.png``.

``python scripts/bench_swarm.py --probe N FILE`` is the probe itself (started by the bench).
"""

from __future__ import annotations

import argparse
import copy
import json
import os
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
PARTS = ("free", "lockstep", "ttg", "demo", "bag", "tests")
DEFAULT_PARTS = ("free", "lockstep", "ttg", "demo", "bag")
E2E = ROOT / "tests" / "data" / "e2e_epuck.yaml"


# ------------------------------------------------------------------ scenarios
def scaling_scenario(n: int, duration: float) -> dict[str, Any]:
    """``n`` e-pucks, free running, 10 Hz control, 2.5 Hz broadcasts, the e2e radio and camera."""
    sc = copy.deepcopy(yaml.safe_load(E2E.read_text()))
    sc["name"] = f"bench_n{n}"
    sc["duration"] = duration
    half = 1.2 if n <= 32 else 1.4
    sc["robots"] = {"count": n, "placement": "random", "area": [-half, half, -half, half], "min_separation": 0.2}
    sc["agent"]["rate_hz"] = 10.0
    sc["agent"]["broadcast_hz"] = 2.5
    sc["events"] = []
    # Free running, as on real robots: in lock step the simulator waits for every agent, no
    # cycle is ever late and the late-cycle count would measure nothing.
    sc["sim"] = {**sc.get("sim", {}), "lockstep": False, "clock_every": 2}
    return sc


def lockstep_scenario(n: int, duration: float) -> dict[str, Any]:
    """``n`` point robots in lock step at 10 Hz (2.5 Hz broadcasts, 20 % loss)."""
    sc = scaling_scenario(n, duration)
    sc["name"] = f"bench_lockstep_point_n{n}"
    sc["robot_model"] = "point"
    sc["sim"] = {"step": 0.05, "odom_rate": 10.0, "ground_truth_rate": 10.0, "lockstep": True, "clock_every": 2}
    sc["goal"] = {"f_star": [0.0, 0.0, 0.25, 0.0, 0.25], "gamma_diag": [1.0, 1.0, 2.0, 2.0, 2.0],
                  "lambda_diag": [0.0, 0.0, 0.0, 0.0, 0.0]}
    return sc


def groupings(n: int, spec: list[str]) -> list[int]:
    out: list[int] = []
    for s in spec:
        k = max(1, (n + 1) // 2) if s == "half" else int(s)
        if k == 1 and n > 16:
            continue  # one interpreter per agent beyond 16 agents only measures memory exhaustion
        if k not in out and not (k == n and 0 in out):
            out.append(k)
    return out


# ------------------------------------------------------------------ the probe
def probe_main(n: int, path: Path) -> int:
    """Stamp every radio/tx packet and radio/rx copy of robots 0..n-1 on the steady clock."""
    import rclpy
    from rclpy.executors import ExternalShutdownException

    from swarm_common import qos
    from swarm_common.node_util import make_executor
    from swarm_msgs.msg import RadioPacket

    rclpy.init()
    node = rclpy.create_node("bench_radio_probe")
    sent: dict[tuple[int, int], int] = {}
    lat: list[float] = []

    from bench_radio import unpack_ids  # scripts/ is on sys.path when this file runs as a script

    # raw subscriptions: the probe reads sender and seq from the CDR bytes and deserializes
    # nothing, so its own queueing adds as little as it can to what it measures
    def on_tx(k: int, raw: bytes) -> None:
        sent[(k, unpack_ids(raw)[3])] = time.monotonic_ns()

    def on_rx(raw: bytes) -> None:
        t = time.monotonic_ns()
        _, _, sender, seq = unpack_ids(raw)
        t0 = sent.get((sender, seq))
        if t0 is not None:
            lat.append((t - t0) * 1e-9)

    for k in range(n):
        node.create_subscription(RadioPacket, f"/epuck_{k}/radio/tx", lambda m, k=k: on_tx(k, m), qos.RADIO,
                                 raw=True)
        node.create_subscription(RadioPacket, f"/epuck_{k}/radio/rx", on_rx, qos.RADIO, raw=True)
    ex = make_executor()
    ex.add_node(node)
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    try:
        while not stop and rclpy.ok():
            ex.spin_once(timeout_sec=0.2)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    path.write_text(json.dumps({"latencies_s": lat}))
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


class Probe:
    def __init__(self, n: int, out: Path, domain: str) -> None:
        self.path = out / "probe.json"
        out.mkdir(parents=True, exist_ok=True)
        env = dict(os.environ, ROS_DOMAIN_ID=domain, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        self.proc = subprocess.Popen([sys.executable, __file__, "--probe", str(n), str(self.path)], env=env)

    def stop(self) -> list[float]:
        self.proc.send_signal(signal.SIGTERM)
        try:
            self.proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            self.proc.kill()
        if not self.path.exists():
            return []
        return list(json.loads(self.path.read_text())["latencies_s"])


# ------------------------------------------------------------------ reading the runs back
def late_fraction(bag: Path, n: int, rate: float, t_skip: float) -> float:
    from swarm_sim_pkg import bagio

    stamps: dict[str, list[float]] = {}
    topics = [f"/epuck_{k}/estimate" for k in range(n)]
    for topic, _, msg in bagio.read_bag(bag, topics=topics):
        stamps.setdefault(topic, []).append(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)
    late = total = 0
    for k in range(n):
        ts = np.asarray([t for t in stamps.get(f"/epuck_{k}/estimate", []) if t >= t_skip])
        d = np.diff(ts)
        total += d.size
        late += int(np.count_nonzero(d > 1.5 / rate))
    return late / total if total else 1.0


def per_agent(info: dict[str, Any], n: int) -> tuple[float | None, float | None]:
    """CPU (share of a core) and RSS (MB) per agent from run.json: agent processes / agents."""
    wall = max(float(info.get("sim_time_reached_s") or 0.0), 1e-9) / max(float(info.get("achieved_rtf") or 1.0), 1e-9)
    procs = {k: v for k, v in info["resources"].items() if k.startswith("agent")}
    if not procs:
        return None, None
    return (sum(v["cpu_s"] for v in procs.values()) / wall / n, sum(v["rss_mb"] for v in procs.values()) / n)


def pct(v: list[float], q: float) -> float | None:
    return float(np.percentile(v, q)) if v else None


# ------------------------------------------------------------------ the bench
def _main(argv: Any = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[8, 16, 32, 64])
    ap.add_argument("--groupings", nargs="+", default=["1", "half", "0"],
                    help="agents per process to try: integers, 'half' (two processes); 0 = all in one")
    ap.add_argument("--duration", type=float, default=20.0, help="sim seconds per free-running run")
    ap.add_argument("--lockstep-agents", type=int, default=32)
    ap.add_argument("--lockstep-duration", type=float, default=60.0)
    ap.add_argument("--parts", nargs="+", choices=PARTS, default=list(DEFAULT_PARTS),
                    help="what to run (default: all but tests). free: the free-running scaling; lockstep: the "
                         "32 point robots; ttg: PI vs central; demo: the demo scenario (wall time, real-time "
                         "factor, errors); bag: fig5_pi's bag size; tests: ./scripts/swarm test's wall time. "
                         "Parts not run keep their entries of an earlier bench_swarm.json in DIR")
    ap.add_argument("--skip-ttg", action="store_true", help="the default parts without ttg")
    ap.add_argument("--record-exclude", default="/radio/rx$", metavar="REGEX",
                    help="topics the free-running runs leave out of their bags (default '/radio/rx$': the "
                         "n (n - 1) per-receiver copies, which /radio/stats counts; '' records everything)")
    ap.add_argument("--out", type=Path, default=Path("out") / "bench-swarm")
    ap.add_argument("--probe", nargs=2, metavar=("N", "FILE"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.probe:
        return probe_main(int(args.probe[0]), Path(args.probe[1]))
    for g in args.groupings:
        if g != "half" and not (g.isdigit()):
            ap.error(f"--groupings: expected integers >= 0 or 'half', got {g!r}")

    from swarm_sim_pkg.tools.runner import check_out, run_experiment

    args.out.mkdir(parents=True, exist_ok=True)
    domain = str(60 + os.getpid() % 60)
    os.environ["SWARM_DOMAIN_ID"] = domain
    parts = [p for p in args.parts if not (args.skip_ttg and p == "ttg")]
    old = args.out / "bench_swarm.json"
    report: dict[str, Any] = json.loads(old.read_text()) if old.exists() else {}
    report["machine"] = {"cpus": os.cpu_count(), "load_avg_at_start": os.getloadavg()}
    report["parts_last_run"] = parts

    def say(msg: str) -> None:
        print(f"[bench] {msg}", file=sys.stderr, flush=True)

    t_start = time.monotonic()
    if "free" in parts:
        report["free_running"] = []
    for n in (args.sizes if "free" in parts else []):
        for k in groupings(n, args.groupings):
            say(f"{n} agents, {k or 'all'} per process, free running at 10 Hz ...")
            d = args.out / f"free_n{n}_k{k}"
            scen = args.out / f"bench_n{n}.yaml"
            scen.write_text(yaml.safe_dump(scaling_scenario(n, args.duration)))
            check_out(d, force=True)  # the previous bench's run of this case, replaced
            probe = Probe(n, d, domain)
            run_experiment(str(scen), d, speed=1.0, seed=None, quiet=True, agents_per_process=k,
                           record_exclude=args.record_exclude or None)
            lat = probe.stop()
            info = json.loads((d / "run.json").read_text())
            frac = late_fraction(d / "bag", n, 10.0, t_skip=2.0)
            cpu, rss = per_agent(info, n)
            rtf = float(info.get("achieved_rtf") or 0.0)
            row = {"agents": n, "agents_per_process": k, "record_exclude": args.record_exclude or None,
                   "late_fraction": frac, "achieved_rtf": rtf,
                   "ok": frac < 0.05 and rtf >= 0.95, "cpu_per_agent_core_share": cpu, "rss_mb_per_agent": rss,
                   "radio_latency_wall_p50_s": pct(lat, 50), "radio_latency_wall_p99_s": pct(lat, 99),
                   "radio_copies_probed": len(lat)}
            report["free_running"].append(row)
            say(json.dumps(row))
    if "free" in parts:
        ok = [r["agents"] for r in report["free_running"] if r["ok"]]
        report["largest_swarm_at_10hz_under_5pct_late"] = max(ok) if ok else 0

    n = args.lockstep_agents
    if "lockstep" in parts:
        report["lockstep"] = []
    for k in (groupings(n, args.groupings) if "lockstep" in parts else []):
        say(f"lock step: {n} point robots, {k or 'all'} per process, {args.lockstep_duration:g} s sim ...")
        d = args.out / f"lockstep_n{n}_k{k}"
        scen = args.out / f"bench_lockstep_n{n}.yaml"
        scen.write_text(yaml.safe_dump(lockstep_scenario(n, args.lockstep_duration)))
        check_out(d, force=True)
        t0 = time.monotonic()
        run_experiment(str(scen), d, speed=1000.0, seed=None, quiet=True, agents_per_process=k)
        wall = time.monotonic() - t0
        info = json.loads((d / "run.json").read_text())
        cpu, rss = per_agent(info, n)
        row = {"agents": n, "agents_per_process": k, "wall_incl_startup_and_analysis_s": wall,
               "achieved_rtf": info.get("achieved_rtf"), "cpu_per_agent_core_share": cpu, "rss_mb_per_agent": rss,
               "bag_mb_per_minute": (info.get("bag") or {}).get("mb_per_minute")}
        report["lockstep"].append(row)
        say(json.dumps(row))

    if "ttg" in parts:
        ttg: dict[str, Any] = {}
        for est in ("PI", "central"):
            say(f"time to goal, estimator {est} ...")
            d = args.out / f"ttg_{est}"
            check_out(d, force=True)
            run_experiment(str(E2E), d, speed=100.0, seed=None, estimator=est, quiet=True)
            m = json.loads((d / "metrics.json").read_text())
            ttg[est] = [ph.get("time_to_settle") for ph in m["phases"]]
        report["time_to_goal_s"] = ttg
        report["decentralized_over_central_per_phase"] = [
            (a / c) if a is not None and c else None for a, c in zip(ttg["PI"], ttg["central"], strict=False)]
    if "demo" in parts:
        say("the demo (epuck_experiment, lock step) ...")
        report["demo"] = scenario_run(run_experiment, "epuck_experiment", args.out / "demo")
        say(json.dumps(report["demo"]))
    if "bag" in parts:
        say("fig5_pi (500 s of sim time) for its bag ...")
        report["fig5_pi"] = scenario_run(run_experiment, "fig5_pi", args.out / "fig5_pi")
        say(json.dumps(report["fig5_pi"]))
    if "tests" in parts:
        say("./scripts/swarm test ...")
        t0 = time.monotonic()
        res = subprocess.run([str(ROOT / "scripts" / "swarm"), "test", "-q"], capture_output=True, text=True)
        report["test_suite"] = {"wall_s": time.monotonic() - t0, "returncode": res.returncode,
                                "summary": (res.stdout.strip().splitlines() or [""])[-1]}
        say(json.dumps(report["test_suite"]))
    report["bench_wall_s"] = time.monotonic() - t_start
    text = json.dumps(report, indent=2)
    (args.out / "bench_swarm.json").write_text(text + "\n")
    if report.get("free_running"):
        plot(report, args.out / "bench_swarm.png")
    print(text)
    return 0


def scenario_run(run_experiment: Any, name: str, d: Path) -> dict[str, Any]:
    """One installed scenario through the runner: wall time (start-up and analysis included),
    real-time factor, the bag, and per phase e, the centroid and the covariance error."""
    import shutil

    shutil.rmtree(d, ignore_errors=True)
    t0 = time.monotonic()
    run_experiment(name, d, speed=100.0, seed=None, quiet=True)
    wall = time.monotonic() - t0
    info = json.loads((d / "run.json").read_text())
    m = json.loads((d / "metrics.json").read_text())
    return {"scenario": name, "wall_incl_startup_and_analysis_s": wall, "achieved_rtf": info.get("achieved_rtf"),
            "agents_per_process": info.get("agents_per_process"), "bag": info.get("bag"),
            "phases": [{k: ph.get(k) for k in ("index", "final_error", "final_centroid_error",
                                                "final_covariance_error")} for ph in m.get("phases", [])]}


def plot(report: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(14, 4))
    rows = report["free_running"]
    for k in sorted({r["agents_per_process"] for r in rows}):
        rs = sorted((r for r in rows if r["agents_per_process"] == k), key=lambda r: r["agents"])
        label = "1 per process" if k == 1 else ("all in one" if k == 0 else f"{k} per process")
        x = [r["agents"] for r in rs]
        ax[0].plot(x, [100 * r["late_fraction"] for r in rs], "o-", label=label)
        ax[1].plot(x, [100 * (r["cpu_per_agent_core_share"] or np.nan) for r in rs], "o-", label=label)
        ax[2].plot(x, [1000 * (r["radio_latency_wall_p99_s"] or np.nan) for r in rs], "o-", label=label)
    ax[0].axhline(5, color="k", lw=0.8, ls="--")
    ax[0].set(xlabel="agents", ylabel="late control cycles (%)", title="free running, 10 Hz")
    ax[1].set(xlabel="agents", ylabel="CPU per agent (% of a core)", title="cost per agent")
    ax[2].set(xlabel="agents", ylabel="radio latency p99 (ms, wall)", title="radio latency")
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: Any = None) -> int:
    """The command line (exit codes and errors: ``swarm_common.cli``)."""
    return cli.run("swarm bench-swarm", _main, argv)


if __name__ == "__main__":
    t0 = time.monotonic()
    rc = main()
    print(f"[bench] done in {time.monotonic() - t0:.0f} s", file=sys.stderr)
    sys.exit(rc)
