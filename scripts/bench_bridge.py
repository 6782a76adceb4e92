"""Serial-bridge benchmark (not a test): cycle rate, round-trip time and CPU of the bridges.

``./scripts/swarm bench-bridge [--robots 8] [--rate 10] [--duration 30] [--out DIR]`` starts
the real ``epuck_emulator`` (the installed ``epuck_experiment`` scenario, or a copy of it with
``--robots`` e-pucks; free running: ``lockstep:=false``, ``speed:=1.0``, one pseudo-terminal
per robot in a temporary ``pty_dir``) and one ``bridge_node`` per robot on wall time
(``--ros-args -r __ns:=/epuck_<k> -p port:=<pty_dir>/epuck_<k> -p robot_id:=<k> -p
rate:=<rate>``), every process on its own ROS_DOMAIN_ID with discovery limited to localhost
(``runner.Run``: its environment, its logs in ``DIR/logs``, its stop: SIGINT, then kill).

This process drives the robots and watches them: a ``cmd_vel`` to every robot at 10 Hz
(0.02 m/s with +-0.4 rad/s turns that change sign every 4 s: small circles, the robots stay
where they are and the watchdog never stops them), and it subscribes every ``odom`` and
``diagnostics``. Once every bridge reports ``connected`` and its odometry arrives, and after
``--warmup`` seconds, it measures ``--duration`` wall seconds:

* **odom rate**: messages received per second (best effort, this process's receipts), and the
  path the odometry covered (``V`` times the window when the commands got through);
* **exchange rate**: the ``exchanges`` counter of the first and last diagnostics message of
  the window over their stamps' interval (``exchange_rate_hz_diag``: the mean of the bridge's
  own 1 s figures); timeouts, bad replies, rejected bytes, link losses and watchdog stops are
  the counters' increase over the window;
* **round-trip time**: the mean over the window from the diagnostics' cumulative mean and
  count (``rtt_mean_ms * exchanges`` is the bridge's sum); p50 / p95 / max from the
  ``rtt_last_ms`` samples, one per robot per second (the only per-exchange figure the
  bridge publishes; ``rtt_max_ms`` is cumulative since the bridge started, reported beside);
* **cycle timing** from the odometry stamps (the node clock when a cycle began, before its
  exchange): the period between cycles (mean / p50 / p95 / max: a mean above ``1/rate`` by
  about the cycle's own duration would be a timer that drifts) and the time from a cycle's
  start to the odometry's receipt here (the exchange, the publish and DDS);
* **CPU** seconds and share of one core of every bridge process, the emulator and this
  process over the window (``/proc/<pid>/stat`` utime + stime before and after), resident
  memory at the end; the whole machine's busy share over the window (``/proc/stat``) and the
  load average, since the machine may be shared.

Writes ``DIR/bench_bridge.json`` and ``DIR/bench_bridge.png``, prints a summary table.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from swarm_common import cli

ROOT = Path(__file__).resolve().parents[1]
V, W, TURN = 0.02, 0.4, 4.0  # m/s, rad/s, s between changes of the turn's sign


def say(msg: str) -> None:
    print(f"[bench_bridge] {msg}", file=sys.stderr, flush=True)


def pct(v: list[float] | np.ndarray, q: float) -> float | None:
    return float(np.percentile(v, q)) if len(v) else None


def machine_busy() -> tuple[float, float]:
    """(busy, total) jiffies of all cores since boot, from the first line of /proc/stat."""
    f = [int(x) for x in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
    idle = f[3] + (f[4] if len(f) > 4 else 0)
    return float(sum(f) - idle), float(sum(f))


def scenario_file(name: str, n: int, out: Path) -> Path:
    """The scenario as installed when it has ``n`` robots, else a copy with ``n`` robots in ``out``
    (placement area grown with the swarm, no events: the emulator does not apply them anyway)."""
    from swarm_sim_pkg.core.scenario import load_scenario
    from swarm_sim_pkg.tools.runner import scenario_path

    path = scenario_path(name)
    sc = load_scenario(path)
    if sc.n_robots == n:
        return path
    raw = dict(sc.raw)
    raw.pop("base", None)
    raw["name"] = f"{sc.name}_n{n}"
    half = min(1.4, 0.8 * math.sqrt(max(n, 8) / 8.0))
    raw["robots"] = {**raw["robots"], "count": n, "placement": "random", "area": [-half, half, -half, half]}
    raw["events"] = []
    p = out / f"{raw['name']}.yaml"
    p.write_text(yaml.safe_dump(raw))
    load_scenario(p)  # validate here rather than in the emulator's log
    return p


def code_version() -> dict[str, Any]:
    """The commit, whether the bridge package differs from it (the tree may be under work), and
    where the bridge package is imported from (a ``PYTHONPATH`` can put another version first)."""
    def git(*a: str) -> str:
        r = subprocess.run(["git", "-C", str(ROOT), *a], capture_output=True, text=True)
        return r.stdout.strip() if r.returncode == 0 else ""

    spec = importlib.util.find_spec("epuck_bridge_pkg")  # what the children import, with this environment
    return {"commit": git("rev-parse", "--short", "HEAD"),
            "epuck_bridge_pkg_modified": bool(git("status", "--porcelain", "--", "epuck_bridge_pkg")),
            "epuck_bridge_pkg_imported_from": str(Path(spec.origin).resolve().parent) if spec and spec.origin else None}


def diag_values(m: Any) -> dict[str, str]:
    return {kv.key: kv.value for st in m.status for kv in st.values}


def fnum(v: str | None) -> float:
    try:
        return float(v) if v is not None else math.nan
    except ValueError:
        return math.nan


def _interrupt(*_: Any) -> None:
    raise KeyboardInterrupt


# ------------------------------------------------------------------ the bench
def _main(argv: Any = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, default=8, help="e-pucks (emulated) and bridge processes")
    ap.add_argument("--rate", type=float, default=10.0, help="the bridges' rate parameter (exchanges per second)")
    ap.add_argument("--duration", type=float, default=30.0, help="measured wall seconds")
    ap.add_argument("--warmup", type=float, default=2.0, help="wall seconds after all bridges connected, not measured")
    ap.add_argument("--scenario", default="epuck_experiment", help="installed scenario name or YAML (e-pucks)")
    ap.add_argument("--connect-timeout", type=float, default=90.0)
    ap.add_argument("--out", type=Path, default=Path("out") / "bench-bridge")
    args = ap.parse_args(argv)
    if args.robots < 1:
        ap.error("--robots: expected >= 1")
    if not 0.1 <= args.rate <= 100.0:
        ap.error("--rate: the bridge accepts 0.1 .. 100 Hz")

    import rclpy
    from bench_radio import cpu_seconds  # scripts/ is on sys.path when this file runs as a script
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry
    from rclpy.signals import SignalHandlerOptions

    from swarm_common import qos
    from swarm_common.node_util import make_executor
    from swarm_sim_pkg.core.scenario import load_scenario
    from swarm_sim_pkg.tools.runner import Run, executable, ros_args

    n, out = args.robots, args.out
    if out.exists():
        shutil.rmtree(out / "logs", ignore_errors=True)
    out.mkdir(parents=True, exist_ok=True)
    scen = scenario_file(args.scenario, n, out)
    sc = load_scenario(scen)
    if sc.robot_model != "epuck":
        ap.error(f"--scenario: {scen} has robot_model {sc.robot_model!r}; the emulator needs e-pucks")
    domain = int(os.environ.get("SWARM_DOMAIN_ID", 100 + os.getpid() % 100))
    pty_dir = Path(tempfile.mkdtemp(prefix="bench-bridge-ptys-"))
    run = Run(sc=sc, out=out, speed=1.0, seed=sc.seed, estimator=None, domain=domain)
    os.environ.update({k: v for k, v in run.env().items()
                       if k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "RMW_IMPLEMENTATION")})
    load_start = os.getloadavg()
    say(f"{n} e-pucks ({scen.name}), bridges at {args.rate:g} Hz on wall time, {args.duration:g} s measured; "
        f"ROS_DOMAIN_ID {domain}, ptys in {pty_dir}, logs in {out / 'logs'}; load average "
        f"{' '.join(f'{x:.2f}' for x in load_start)}")

    # Ctrl-C raises KeyboardInterrupt here (no rclpy handler), SIGTERM too: the finally stops every child
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGTERM, _interrupt)
    odom: dict[int, list[tuple[float, float, float, float, float]]] = {k: [] for k in range(n)}  # mono wall stamp x y
    diags: dict[int, list[tuple[float, float, dict[str, str]]]] = {k: [] for k in range(n)}  # (mono, stamp, kv)
    node = rclpy.create_node("bench_bridge")
    pubs = [node.create_publisher(Twist, f"/epuck_{k}/cmd_vel", qos.COMMAND) for k in range(n)]

    def on_odom(k: int, m: Odometry) -> None:
        s = m.header.stamp
        p = m.pose.pose.position
        odom[k].append((time.monotonic(), time.time(), s.sec + s.nanosec * 1e-9, p.x, p.y))

    def on_diag(k: int, m: DiagnosticArray) -> None:
        s = m.header.stamp
        diags[k].append((time.monotonic(), s.sec + s.nanosec * 1e-9, diag_values(m)))

    for k in range(n):
        node.create_subscription(Odometry, f"/epuck_{k}/odom", lambda m, k=k: on_odom(k, m), qos.SENSOR)
        node.create_subscription(DiagnosticArray, f"/epuck_{k}/diagnostics", lambda m, k=k: on_diag(k, m),
                                 qos.COMMAND)
    t_cmd0 = time.monotonic()

    def send_cmds() -> None:
        sign = 1.0 if int((time.monotonic() - t_cmd0) / TURN) % 2 == 0 else -1.0
        for k, p in enumerate(pubs):
            t = Twist()
            t.linear.x, t.angular.z = V, sign * (W if k % 2 == 0 else -W)
            p.publish(t)

    node.create_timer(0.1, send_cmds)
    ex = make_executor()
    ex.add_node(node)

    def spin_for(seconds: float) -> None:
        end = time.monotonic() + seconds
        while (now := time.monotonic()) < end:
            ex.spin_once(timeout_sec=min(0.05, end - now))
            for c in run.children:
                if c.proc.poll() is not None:
                    raise RuntimeError(f"{c.name} exited with code {c.proc.returncode}; see {out}/logs/{c.name}.log")

    def connected(k: int) -> bool:
        return bool(diags[k]) and diags[k][-1][2].get("connected") == "true" and bool(odom[k])

    report: dict[str, Any] = {}
    try:
        run.start("emulator", [executable("epuck_bridge_pkg", "epuck_emulator"), *ros_args(
            {"scenario": str(scen), "seed": sc.seed, "speed": 1.0, "lockstep": False,
             "clock_every": sc.clock_every, "pty_dir": str(pty_dir)})], essential=True)
        for k in range(n):
            run.start(f"bridge_{k}", [executable("epuck_bridge_pkg", "bridge_node"), *ros_args(
                {"port": str(pty_dir / f"epuck_{k}"), "robot_id": k, "rate": float(args.rate)},
                ns=f"/epuck_{k}")], essential=True, robots=[k])
        t0 = time.monotonic()
        while not all(connected(k) for k in range(n)):
            if time.monotonic() - t0 > args.connect_timeout:
                missing = [k for k in range(n) if not connected(k)]
                raise RuntimeError(f"bridges {missing} not connected (diagnostics + odom) within "
                                   f"{args.connect_timeout:g} s; see {out}/logs")
            spin_for(0.2)
        say(f"all {n} bridges connected after {time.monotonic() - t0:.1f} s; warm-up {args.warmup:g} s")
        spin_for(args.warmup)

        # -- the measured window
        res0, me0, mach0 = run.resources(), cpu_seconds(os.getpid()), machine_busy()
        w0 = time.monotonic()
        end = w0 + args.duration
        last = w0
        while (now := time.monotonic()) < end:
            spin_for(min(0.5, end - now))
            if time.monotonic() - last >= 5.0 or time.monotonic() >= end:
                last = time.monotonic()
                el = last - w0
                got = sum(1 for k in range(n) for r in odom[k] if r[0] >= w0)
                rl = [fnum(d[-1][2].get("rtt_last_ms")) for d in diags.values() if d]
                rates = [fnum(d[-1][2].get("exchange_rate_hz")) for d in diags.values() if d]
                say(f"t = {el:4.1f} / {args.duration:g} s: odom {got / el / n:.2f} Hz per robot, exchange rate "
                    f"{min(rates):.2f}-{max(rates):.2f} Hz, rtt_last {np.nanmin(rl):.2f}-{np.nanmax(rl):.2f} ms, "
                    f"load {os.getloadavg()[0]:.2f}")
        w1 = time.monotonic()
        res1, me1, mach1 = run.resources(), cpu_seconds(os.getpid()), machine_busy()
        window = w1 - w0
        load_end = os.getloadavg()
        report = analyse(args, n, odom, diags, w0, w1)
        cpu: dict[str, dict[str, float]] = {}
        for name, r1 in res1.items():
            r0 = res0.get(name)
            if r0 is not None:
                c = r1["cpu_s"] - r0["cpu_s"]
                cpu[name] = {"cpu_s": c, "core_pct": 100.0 * c / window, "rss_mb": r1["rss_mb"]}
        cpu["bench (this process)"] = {"cpu_s": me1 - me0, "core_pct": 100.0 * (me1 - me0) / window,
                                       "rss_mb": float(next(int(x.split()[1]) for x in Path("/proc/self/status")
                                                            .read_text().splitlines() if x.startswith("VmRSS:")))
                                       / 1024.0}
        bridges = [v for k, v in cpu.items() if k.startswith("bridge_")]
        report["cpu"] = cpu
        report["cpu_bridges"] = {
            "processes": len(bridges), "cpu_s": sum(v["cpu_s"] for v in bridges),
            "core_pct_total": sum(v["core_pct"] for v in bridges),
            "core_pct_per_bridge_mean": float(np.mean([v["core_pct"] for v in bridges])) if bridges else None,
            "core_pct_per_bridge_max": max((v["core_pct"] for v in bridges), default=None),
            "rss_mb_per_bridge_mean": float(np.mean([v["rss_mb"] for v in bridges])) if bridges else None}
        busy, total = mach1[0] - mach0[0], mach1[1] - mach0[1]
        ours = sum(v["cpu_s"] for v in cpu.values())
        ncpu = os.cpu_count() or 1
        report["machine"] = {
            "cpus": ncpu, "load_avg_at_start": list(load_start), "load_avg_at_end": list(load_end),
            "busy_pct_of_all_cores_in_window": 100.0 * busy / total if total else None,
            "ours_pct_of_all_cores_in_window": 100.0 * ours / window / ncpu,
        }
        report["config"] = {
            "robots": n, "rate_hz": args.rate, "duration_s": args.duration, "warmup_s": args.warmup,
            "window_s": window, "scenario": str(scen), "seed": sc.seed, "ros_domain_id": domain,
            "cmd_vel": {"rate_hz": 10.0, "linear_x": V, "angular_z": f"+-{W} (sign changes every {TURN:g} s)"},
            "commands": {c.name: c.cmd for c in run.children}, "code": code_version()}
    finally:
        codes = run.stop()
        node.destroy_node()
        rclpy.try_shutdown()
        shutil.rmtree(pty_dir, ignore_errors=True)
    report["exit_codes"] = codes
    (out / "bench_bridge.json").write_text(json.dumps(report, indent=2) + "\n")
    plot(report, out / "bench_bridge.png")
    print(summary(report))
    print(f"{out / 'bench_bridge.json'}\n{out / 'bench_bridge.png'}")
    return 0


def analyse(args: Any, n: int, odom: dict[int, list[tuple[float, float, float, float, float]]],
            diags: dict[int, list[tuple[float, float, dict[str, str]]]], w0: float, w1: float) -> dict[str, Any]:
    """Per robot and overall figures of the window [w0, w1] (monotonic receipt times)."""
    window = w1 - w0
    rows: list[dict[str, Any]] = []
    all_rtt: list[float] = []
    all_period: list[float] = []
    all_lat: list[float] = []
    counters = ("timeouts", "bad_replies", "bytes_rejected", "link_losses", "reconnects", "implausible_readings",
                "watchdog_stops", "commands_sent_at_once")  # the last one: bridges from 06dd9cf on
    for k in range(n):
        o = [r for r in odom[k] if w0 <= r[0] <= w1]
        d = [r for r in diags[k] if w0 <= r[0] <= w1]
        xy = np.array([r[3:5] for r in o]).reshape(-1, 2)
        row: dict[str, Any] = {"robot": k, "odom_received": len(o), "odom_rate_hz": len(o) / window,
                               "odom_path_m": float(np.sum(np.hypot(*np.diff(xy, axis=0).T)))}
        stamps = np.array([r[2] for r in o])
        period = np.diff(stamps) * 1e3
        lat = np.array([r[1] - r[2] for r in o]) * 1e3
        row.update({"cycle_period_ms_mean": float(period.mean()) if period.size else None,
                    "cycle_period_ms_p50": pct(period, 50), "cycle_period_ms_p95": pct(period, 95),
                    "cycle_period_ms_max": float(period.max()) if period.size else None,
                    "cycle_start_to_odom_receipt_ms_p50": pct(lat, 50),
                    "cycle_start_to_odom_receipt_ms_p95": pct(lat, 95)})
        all_period += period.tolist()
        all_lat += lat.tolist()
        if len(d) >= 2:
            (_, s0, a), (_, s1, b) = d[0], d[-1]
            ex = int(b["exchanges"]) - int(a["exchanges"])
            sum0 = fnum(a["rtt_mean_ms"]) * int(a["exchanges"])
            sum1 = fnum(b["rtt_mean_ms"]) * int(b["exchanges"])
            rtt = [fnum(r[2].get("rtt_last_ms")) for r in d]
            rtt = [x for x in rtt if math.isfinite(x)]
            all_rtt += rtt
            row.update({
                "diag_messages": len(d), "diag_interval_s": s1 - s0, "exchanges": ex,
                "exchange_rate_hz": ex / (s1 - s0) if s1 > s0 else None,
                "exchange_rate_hz_diag": float(np.mean([fnum(r[2]["exchange_rate_hz"]) for r in d[1:]])),
                "exchange_rate_hz_diag_min": float(min(fnum(r[2]["exchange_rate_hz"]) for r in d[1:])),
                "cycles": int(b["cycles"]) - int(a["cycles"]),
                "rtt_mean_ms": (sum1 - sum0) / ex if ex > 0 else None,
                "rtt_samples": len(rtt), "rtt_p50_ms": pct(rtt, 50), "rtt_p95_ms": pct(rtt, 95),
                "rtt_max_ms_sampled": max(rtt, default=None),
                "rtt_max_ms_since_start": fnum(b["rtt_max_ms"]),
                "connected_throughout": all(r[2].get("connected") == "true" for r in d),
                "wheels_last": b.get("wheels"),
                **{c: int(b[c]) - int(a[c]) for c in counters if c in a and c in b}})
        rows.append(row)

    def tot(key: str) -> Any:
        vals = [r[key] for r in rows if r.get(key) is not None]
        return vals

    ex_total = sum(tot("exchanges"))
    rtt_means = [(r["rtt_mean_ms"], r["exchanges"]) for r in rows if r.get("rtt_mean_ms") is not None]
    overall = {
        "odom_rate_hz_mean": float(np.mean(tot("odom_rate_hz"))), "odom_rate_hz_min": min(tot("odom_rate_hz")),
        "odom_rate_hz_total": sum(tot("odom_rate_hz")),
        "odom_path_m_min": min(tot("odom_path_m")), "odom_path_m_expected": V * window,
        "exchange_rate_hz_mean": float(np.mean(tot("exchange_rate_hz"))) if tot("exchange_rate_hz") else None,
        "exchange_rate_hz_min": min(tot("exchange_rate_hz"), default=None),
        "exchange_rate_hz_max": max(tot("exchange_rate_hz"), default=None),
        "exchanges": ex_total,
        "rtt_mean_ms": (sum(m * e for m, e in rtt_means) / sum(e for _, e in rtt_means)) if rtt_means else None,
        "rtt_samples": len(all_rtt), "rtt_p50_ms": pct(all_rtt, 50), "rtt_p95_ms": pct(all_rtt, 95),
        "rtt_max_ms_sampled": max(all_rtt, default=None),
        "rtt_max_ms_since_start": max(tot("rtt_max_ms_since_start"), default=None),
        "cycle_period_ms_mean": float(np.mean(all_period)) if all_period else None,
        "cycle_period_ms_p50": pct(all_period, 50), "cycle_period_ms_p95": pct(all_period, 95),
        "cycle_period_ms_max": max(all_period, default=None),
        "cycle_start_to_odom_receipt_ms_p50": pct(all_lat, 50),
        "cycle_start_to_odom_receipt_ms_p95": pct(all_lat, 95),
        **{c: sum(tot(c)) for c in counters if any(c in r for r in rows)},
    }
    return {"rtt_percentiles_from": "diagnostics rtt_last_ms samples (one per robot per second in the window); "
                                    "rtt_mean_ms over every exchange of the window (cumulative mean x count)",
            "robots": rows, "overall": overall}


def fmt(v: Any, spec: str = ".2f") -> str:
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, spec)


def summary(rep: dict[str, Any]) -> str:
    cfg, o, m = rep["config"], rep["overall"], rep["machine"]
    lines = [f"serial bridge: {cfg['robots']} robots at {cfg['rate_hz']:g} Hz, {cfg['window_s']:.1f} s measured, "
             f"load average {m['load_avg_at_start'][0]:.2f} -> {m['load_avg_at_end'][0]:.2f}, "
             f"machine busy {fmt(m['busy_pct_of_all_cores_in_window'], '.0f')} % of {m['cpus']} cores",
             f"{'robot':>6} {'odom Hz':>8} {'exch Hz':>8} {'period':>7} {'rtt mean':>9} {'p50':>6} {'p95':>6} "
             f"{'max':>6} {'tmo':>4} {'bad':>4} {'CPU %':>6} {'RSS MB':>7}"]
    for r in rep["robots"]:
        c = rep["cpu"].get(f"bridge_{r['robot']}", {})
        lines.append(f"{r['robot']:>6} {fmt(r['odom_rate_hz']):>8} {fmt(r.get('exchange_rate_hz')):>8} "
                     f"{fmt(r.get('cycle_period_ms_mean'), '.1f'):>7} {fmt(r.get('rtt_mean_ms')):>9} "
                     f"{fmt(r.get('rtt_p50_ms')):>6} {fmt(r.get('rtt_p95_ms')):>6} "
                     f"{fmt(r.get('rtt_max_ms_sampled')):>6} {fmt(r.get('timeouts'), 'd'):>4} "
                     f"{fmt(r.get('bad_replies'), 'd'):>4} {fmt(c.get('core_pct'), '.1f'):>6} "
                     f"{fmt(c.get('rss_mb'), '.1f'):>7}")
    b = rep["cpu_bridges"]
    lines.append(f"{'all':>6} {fmt(o['odom_rate_hz_mean']):>8} {fmt(o['exchange_rate_hz_mean']):>8} "
                 f"{fmt(o['cycle_period_ms_mean'], '.1f'):>7} {fmt(o['rtt_mean_ms']):>9} {fmt(o['rtt_p50_ms']):>6} "
                 f"{fmt(o['rtt_p95_ms']):>6} {fmt(o['rtt_max_ms_sampled']):>6} {o['timeouts']:>4d} "
                 f"{o['bad_replies']:>4d} {fmt(b['core_pct_total'], '.1f'):>6} "
                 f"{fmt(b['rss_mb_per_bridge_mean'], '.1f'):>7}")
    lines.append("(period: mean ms between cycles from the odom stamps; rtt in ms, percentiles from the rtt_last "
                 "samples; 'all' CPU is the sum of the bridges, RSS their mean)")
    for name, c in rep["cpu"].items():
        if not name.startswith("bridge_"):
            lines.append(f"{name}: {c['cpu_s']:.2f} CPU s, {c['core_pct']:.1f} % of a core, {c['rss_mb']:.1f} MB")
    return "\n".join(lines)


def plot(rep: dict[str, Any], path: Path) -> None:
    if not rep.get("robots") or "cpu" not in rep:
        return
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows, cfg = rep["robots"], rep["config"]
    x = np.arange(len(rows))
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.2))

    def col(key: str) -> list[float]:
        return [np.nan if r.get(key) is None else r[key] for r in rows]

    ax[0].bar(x - 0.2, col("exchange_rate_hz"), 0.4, label="exchanges (diagnostics)")
    ax[0].bar(x + 0.2, col("odom_rate_hz"), 0.4, label="odom received")
    ax[0].axhline(cfg["rate_hz"], color="k", lw=0.8, ls="--", label=f"rate {cfg['rate_hz']:g} Hz")
    ax[0].set(xlabel="robot", ylabel="Hz", title="cycle rate", xticks=x, ylim=(0, 1.25 * cfg["rate_hz"]))
    for i, (key, lab) in enumerate((("rtt_mean_ms", "mean"), ("rtt_p50_ms", "p50"), ("rtt_p95_ms", "p95"),
                                    ("rtt_max_ms_sampled", "max (sampled)"))):
        ax[1].bar(x + (i - 1.5) * 0.2, col(key), 0.2, label=lab)
    ax[1].set(xlabel="robot", ylabel="round trip (ms)", title="round-trip time (rtt_last samples)", xticks=x)
    names = list(rep["cpu"])
    short = [nm.replace("bridge_", "b").replace(" (this process)", "") for nm in names]
    pcts = [rep["cpu"][nm]["core_pct"] for nm in names]
    bars = ax[2].bar(np.arange(len(names)), pcts, color=["C0" if nm.startswith("bridge_") else "C3" for nm in names])
    for bar, nm in zip(bars, names, strict=True):
        ax[2].annotate(f"{rep['cpu'][nm]['rss_mb']:.0f} MB", (bar.get_x() + bar.get_width() / 2, bar.get_height()),
                       ha="center", va="bottom", fontsize=7)
    ax[2].set_xticks(np.arange(len(names)), short, rotation=45, fontsize=8)
    ax[2].set(ylabel="CPU (% of one core)", title=f"CPU over {cfg['window_s']:.0f} s (labels: RSS)")
    for a in ax:
        a.grid(alpha=0.3, axis="y")
    ax[0].legend(fontsize=7, loc="lower right")
    ax[1].legend(fontsize=7)
    fig.suptitle(f"serial bridge vs emulator: {cfg['robots']} robots at {cfg['rate_hz']:g} Hz, load average "
                 f"{rep['machine']['load_avg_at_start'][0]:.2f}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: Any = None) -> int:
    """The command line (exit codes and errors: ``swarm_common.cli``)."""
    return cli.run("swarm bench-bridge", _main, argv)


if __name__ == "__main__":
    t_start = time.monotonic()
    try:
        rc = main()
    except KeyboardInterrupt:
        say("interrupted; every child was stopped")
        rc = 130
    say(f"done in {time.monotonic() - t_start:.0f} s")
    sys.exit(rc)
