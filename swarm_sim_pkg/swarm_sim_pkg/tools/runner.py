"""``./scripts/swarm run SCENARIO``: run one experiment end to end and analyse its bag.

Starts every process of the run (recorder, simulator, radio, localizer, the target sensor
when the scenario has targets, the agents) from the install tree, isolated on its own
ROS_DOMAIN_ID with discovery limited to localhost; applies the scenario's time-line (goal
changes, robots off/on/added, radio degradation); shows progress (sim time, real-time factor,
current goal error from ground truth); stops everything cleanly (also on Ctrl-C); then
writes ``DIR/metrics.json`` and ``DIR/*.png`` from the recorded bag (``DIR/bag``).

On a stock ROS 2 install each process is the equivalent of
``ros2 run <pkg> <exe> --ros-args ...``; the exact command lines are in ``DIR/run.json``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import re
import signal
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from swarm_common import cli
from swarm_sim_pkg.core import metrics as metrics_core
from swarm_sim_pkg.core.scenario import Event, Scenario, ScenarioError, load_scenario
from swarm_sim_pkg.tools.launch import (
    BACKENDS,
    CameraSource,
    Child,
    Run,
    executable,
    launch,
    localization_params,
    robot_ids,
    ros_args,
    scenario_path,
    sensor_offset,
    target_sensor_params,
)
from swarm_sim_pkg.tools.outcomes import (
    PHASE_KEYS,
    ProcessDiedError,
    check_out,
    check_robots,
    check_seed,
    death,
    failures,
    fmt_scaled,
    preflight,
    seeds_summary,
    summarize,
)
from swarm_sim_pkg.tools.remote import (
    JOIN_TOPIC,
    REPLY_TOPIC,
    RUN_TOPIC,
    JoinFile,
    RemoteAgents,
    discovery_env,
    parse_ids,
    parse_peers,
)

# the run's pieces, for the scripts and tests that drive parts of a run (launch.py, outcomes.py)
__all__ = ["BACKENDS", "Child", "Run", "check_out", "death", "executable", "failures", "launch",
           "localization_config", "localization_params", "main", "robot_ids", "ros_args", "run_experiment",
           "run_seeds", "scenario_path", "seeds_summary", "sensor_offset", "summarize", "target_sensor_params"]


# ---------------------------------------------------------------- the run
def run_experiment(scenario: str, out: Path, *, speed: float, seed: int | None,
                   estimator: str | None = None, quiet: bool = False,
                   agents_per_process: int | None = None, record_lockstep: bool = False,
                   record_exclude: str | None = None, backend: str = "sim", robots: Path | None = None,
                   plots: bool = True, check: bool = False, camera_source: CameraSource | None = None,
                   remote: RemoteAgents | None = None, live: tuple[str, int] | None = None,
                   scene: bool = True) -> int:
    """One run into ``out`` (an empty or new directory); returns its exit code (``swarm_common.cli``):
    0, 1 with ``check`` when a threshold is missed (``failures``), 3 when a process died
    (``death``), 130 when interrupted. Bad input raises ``ScenarioError`` before anything starts."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseWithCovarianceStamped
    from rclpy.duration import Duration as RclDuration
    from rclpy.executors import ExternalShutdownException
    from rclpy.parameter import Parameter
    from rclpy.signals import SignalHandlerOptions
    from std_msgs.msg import Float64, String

    from swarm_agent_pkg.core import formation, graph, motion
    from swarm_common import qos
    from swarm_common.node_util import yaw_of
    from swarm_msgs.msg import FormationGoal, RadioConfig, SimCommand, SwarmState
    from swarm_sim_pkg.tools.analyze import analyze

    path = scenario_path(scenario)
    sc = load_scenario(path)
    seed = sc.seed if seed is None else seed
    check_seed(seed)
    check_out(out, force=False)
    domain = int(os.environ.get("SWARM_DOMAIN_ID", 10 + os.getpid() % 200))
    if not 0 <= domain <= 232:
        raise ScenarioError(f"SWARM_DOMAIN_ID: expected a ROS domain id 0..232, got {domain}")
    per = int(sc.section("runtime")["agents_per_process"]) if agents_per_process is None else agents_per_process
    if per < 0:
        raise ScenarioError(f"agents_per_process: expected an integer >= 0 (0: all in one process), got {per}")
    if backend not in BACKENDS:
        raise ScenarioError(f"backend: expected one of {', '.join(BACKENDS)}, got {backend!r}")
    if backend == "emulated" and sc.robot_model != "epuck":
        raise ScenarioError(f"{path}: --backend emulated emulates e-pucks; this scenario has robot_model "
                            f"{sc.robot_model!r}")

    def say(msg: str) -> None:
        print(f"[run] {msg}", file=sys.stderr, flush=True)

    ports: dict[int, str] = {}
    if backend == "epuck":
        if robots is None:
            raise ScenarioError("--backend epuck needs --robots FILE (YAML: robot id -> serial device)")
        ports = check_robots(robots, sc, say)
    if camera_source is not None:
        if backend != "epuck":
            raise ScenarioError("--camera: only with --backend epuck (the simulator's camera is the scenario's "
                                "camera.pipeline)")
        camera_source.check()
    run = Run(sc=sc, out=out, speed=speed, seed=seed, estimator=estimator, domain=domain,
              agents_per_process=per, record_lockstep=record_lockstep, record_exclude=record_exclude,
              backend=backend, ports=ports, camera=camera_source, remote_ids=remote.ids if remote else [],
              live=live, scene=scene)
    preflight(run, seed)
    for note in sc.notes:
        say(f"note: {note}")
    out.mkdir(parents=True, exist_ok=True)  # only once every input is accepted
    (out / "scenario.yaml").write_text(path.read_text())
    os.environ.update({"ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"})
    join: JoinFile | None = None
    if remote is not None:  # some agents on other machines: discovery beyond this host, and their join file
        os.environ.pop("ROS_STATIC_PEERS", None)
        os.environ.update(discovery_env(remote.peers))
        run.key_file = (out / "radio.key").resolve()
        join = JoinFile.write(out / "join.json", scenario=sc.name, seed=seed, domain=domain, remote=remote,
                              agents={k: run.agent_params(k) for k in remote.ids}, agents_per_process=per,
                              key_file=out / "radio.key")
        hint = f" --peers {','.join(join.doc['base']['addresses'])}" if remote.peers else ""
        say(f"agents {', '.join(map(str, remote.ids))} are remote: on their machine run\n"
            f"    ./scripts/swarm join {join.path}{hint}\n"
            f"  (copy {join.path} there: it holds the run's key); sim time starts once they have joined "
            f"(up to {remote.join_timeout:g} s)")

    say(f"{sc.name}: {sc.n_robots} {sc.robot_model} robots ({backend} backend), {sc.duration:g} s "
        f"{'sim time' if run.sim_time else 'wall time'} at speed {speed if run.sim_time else 1.0:g}, "
        f"seed {seed}, ROS_DOMAIN_ID {domain}, output {out}")
    if live is not None:
        where = (f"ws://{live[0]}:{live[1]}" if live[1] else
                 f"the address {out / 'logs' / 'live.log'} names (port 0: any free one)")
        say(f"live view: open {where} in Foxglove (Open connection > Foxglove WebSocket; "
            f"layout docs/foxglove/swarm-layout.json)")
    # Ctrl-C and SIGTERM set a flag the loops below check between spins: rclpy's own handler would
    # shut the context down under a running spin (an RCLError at the next one), Python's default
    # raises wherever the main thread is, and a parent that ignores SIGINT leaves it ignored
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    stop_signal: list[int] = []
    previous = {sig: signal.signal(sig, lambda signum, _frame: stop_signal.append(signum))
                for sig in (signal.SIGINT, signal.SIGTERM)}

    def check_stop() -> None:
        if stop_signal:
            raise KeyboardInterrupt(signal.Signals(stop_signal[0]).name)
    node = rclpy.create_node("runner", parameter_overrides=[Parameter("use_sim_time", value=run.sim_time)])
    pub_goal = node.create_publisher(FormationGoal, "/swarm/goal", qos.LATCHED)
    pub_cmd = node.create_publisher(SimCommand, "/sim/command", qos.COMMAND)
    pub_radio = node.create_publisher(RadioConfig, "/radio/config", qos.LATCHED)
    pub_run = node.create_publisher(String, RUN_TOPIC, qos.LATCHED)
    pub_run.publish(String(data="waiting"))
    joined: dict[int, str] = {}  # remote robot id -> the host that runs its agent
    if join is not None:
        pub_reply = node.create_publisher(String, REPLY_TOPIC, qos.COMMAND)

        def on_join(m: Any) -> None:
            try:
                req = json.loads(m.data)
                token, ids, host = str(req["token"]), [int(k) for k in req["ids"]], str(req.get("host", "?"))
            except (ValueError, KeyError, TypeError):
                return  # not a join request: ignored
            if token != join.token:
                reply = {"ok": False, "reason": "the join file is of another run (its token differs from this "
                                                "run's); use the join.json this run wrote"}
            elif sorted(set(ids) - set(join.remote_ids)):
                reply = {"ok": False, "reason": f"robot(s) {sorted(set(ids) - set(join.remote_ids))} are not "
                                                f"remote in this run"}
            else:
                reply = {"ok": True}
                for k in ids:
                    if joined.get(k) != host:
                        joined[k] = host
                        say(f"agent {k} joins from {host}")
            pub_reply.publish(String(data=json.dumps({"nonce": req.get("nonce"), **reply})))

        node.create_subscription(String, JOIN_TOPIC, on_join, qos.COMMAND)
    latest: dict[str, Any] = {"truth": None, "rtf": float("nan")}
    node.create_subscription(SwarmState, "/sim/ground_truth", lambda m: latest.__setitem__("truth", m), qos.SENSOR)
    node.create_subscription(Float64, "/sim/rtf", lambda m: latest.__setitem__("rtf", m.data), qos.COMMAND)
    camera: dict[int, tuple[float, float, float]] = {}  # epuck backend: the lab localizer's poses
    connected: dict[int, bool] = {}  # bridges' diagnostics

    def on_camera(k: int, m: Any) -> None:
        p = m.pose.pose
        camera[k] = (p.position.x, p.position.y, yaw_of(p.orientation))
        truth = SwarmState()
        truth.ids = sorted(camera)
        truth.active = [True] * len(camera)
        truth.x, truth.y, truth.theta = ([camera[i][j] for i in truth.ids] for j in range(3))
        latest["truth"] = truth

    def on_diag(k: int, m: Any) -> None:
        values = {kv.key: kv.value for st in m.status for kv in st.values}
        connected[k] = values.get("connected") == "true"

    for k in range(sc.n_robots):
        if backend == "epuck":
            node.create_subscription(PoseWithCovarianceStamped, f"/epuck_{k}/camera_pose",
                                     lambda m, k=k: on_camera(k, m), qos.SENSOR)
        if backend != "sim":
            node.create_subscription(DiagnosticArray, f"/epuck_{k}/diagnostics", lambda m, k=k: on_diag(k, m),
                                     qos.COMMAND)

    goal: dict[str, Any] = {"f_star": sc.f_star, "gamma_diag": sc.gamma_diag, "lambda_diag": sc.lambda_diag, "id": 0}

    def publish_goal() -> None:
        msg = FormationGoal()
        msg.header.stamp = node.get_clock().now().to_msg()
        msg.f_star = [float(v) for v in goal["f_star"]]
        msg.gamma_diag = [float(v) for v in goal["gamma_diag"]]
        msg.lambda_diag = [float(v) for v in goal["lambda_diag"]]
        msg.goal_id = int(goal["id"])
        pub_goal.publish(msg)

    def apply(ev: Event) -> None:
        say(f"t = {ev.t:g} s: {ev.label or ev.kind} {ev.value if ev.kind != 'goal' else ''}")
        if ev.kind == "goal" and not sc.has_formation:
            say("goal event skipped: the scenario's tasks have no formation")
        elif ev.kind == "goal":
            goal.update({k: v for k, v in ev.value.items()})
            goal["id"] = int(goal["id"]) + 1
            publish_goal()
        elif ev.kind in ("robots_off", "robots_on"):
            for k in ev.value:
                cmd = SimCommand()
                cmd.action, cmd.robot_id = ("off" if ev.kind == "robots_off" else "on"), int(k)
                pub_cmd.publish(cmd)
        elif ev.kind == "fault":
            if backend != "emulated":
                say(f"  fault events need --backend emulated; ignored with the {backend} backend")
                return
            f = ev.value
            cmd = SimCommand()
            cmd.action, cmd.robot_id = f"link_{f['kind']}", int(f["robot"])
            cmd.x = float({"drop": f["duration"], "delay": f["delay"], "corrupt": f["bytes"]}[f["kind"]])
            cmd.y = float(f["duration"] or 0.0) if f["kind"] != "drop" else 0.0
            pub_cmd.publish(cmd)
        elif ev.kind in ("robots_off", "robots_on", "add_robot") and backend == "epuck":
            say(f"  {ev.kind} has no effect on real robots; ignored")
            return
        elif ev.kind == "add_robot":
            cmd = SimCommand()
            cmd.action, cmd.robot_id = "add", int(ev.value["id"])
            cmd.x, cmd.y, cmd.theta = (float(v) for v in ev.value["pose"])
            pub_cmd.publish(cmd)
            if backend == "emulated":
                run.start_bridges([int(ev.value["id"])])
            run.start_agents([int(ev.value["id"])])
        elif ev.kind == "radio":
            cfg = RadioConfig()
            cfg.range_m, cfg.loss_prob, cfg.latency_s, cfg.jitter_s = (
                float(ev.value[k]) if ev.value[k] is not None else -1.0
                for k in ("range", "loss", "latency", "jitter"))
            pub_radio.publish(cfg)

    wall0 = time.monotonic()
    wall_run = 0.0
    t_sim = 0.0
    t_first: float | None = None
    wall_first = wall0
    interrupted = False
    died: str | None = None  # why the run failed: a process that died (death)
    codes: dict[str, int | None] = {}
    pending = list(sc.events)
    start_wall = [time.monotonic()]  # wall time of the start (the epuck backend's time origin)
    start_epoch_ns = [time.time_ns()]  # the same as ROS (system) time: the epuck bag's time origin

    def ended(c: Child, code: int) -> None:
        """A process that ended: the run fails (``death``), or goes on without its robots."""
        c.reported = True
        why = death(c, code)
        if why is not None:
            raise ProcessDiedError(why)
        say(f"{c.name} was killed ({signal.Signals(-code).name}); the run goes on without robot(s) "
            f"{', '.join(map(str, c.robots))}")

    def wait_for_graph(timeout: float = 120.0) -> None:
        """Block until every process is connected (counted subscriptions), then start sim time."""
        ids = list(range(sc.n_robots))
        need = {"/swarm/goal": sc.n_robots + 1}
        if backend != "epuck":
            need["/sim/ground_truth"] = 3
        sensing = bool(sc.targets) and backend != "epuck"
        if sensing:
            need["/sim/targets"] = 2  # the target sensor and the recorder
        for k in ids:
            need.update({f"/epuck_{k}/camera_pose": 2, f"/epuck_{k}/odom": 2, f"/epuck_{k}/radio/rx": 2,
                         f"/epuck_{k}/radio/tx": 2, f"/epuck_{k}/cmd_vel": 2, f"/epuck_{k}/estimate": 1})
            if sensing:  # the recorder, and the agent when it localizes
                need[f"/epuck_{k}/target_measurements"] = 2 if "localization" in sc.tasks else 1
        settle = 1.0  # wall s: every condition must hold this long before sim time starts
        ready_since: float | None = None
        deadline = time.monotonic() + timeout
        missing = dict(need)
        while time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
            check_stop()
            for c in run.children:
                if c.proc.poll() is None or c.reported:
                    continue
                ended(c, c.proc.returncode)  # an agent killed before the start is not waited for
                for rid in c.robots:
                    need = {t: n for t, n in need.items() if not t.startswith(f"/epuck_{rid}/")}
                    need["/swarm/goal"] -= 1
            missing = {t: n for t, n in need.items() if node.count_subscribers(t) < n}
            # the publishers too: the localizer makes its camera_pose publishers only once it has
            # seen the robots in the ground truth, and an agent without fixes stands still
            pubs = [t for t in need if t.endswith(("/camera_pose", "/odom", "/sim/ground_truth", "/sim/targets",
                                                   "/target_measurements"))]
            missing.update({f"a publisher on {t}": 1 for t in pubs if node.count_publishers(t) < 1})
            alive = {r for c in run.children if c.proc.poll() is None for r in c.robots if c.name.startswith("bridge")}
            missing.update({f"bridge {k} connected": 1 for k in sorted(alive) if not connected.get(k)})
            if missing:
                ready_since = None
            elif ready_since is None:
                ready_since = time.monotonic()
            elif time.monotonic() - ready_since >= settle:
                break  # everyone is seen; DDS matching in the other processes has had time too
        else:
            absent = [k for k in run.remote_ids if any(t.startswith(f"/epuck_{k}/") for t in missing)]
            if absent:
                raise ProcessDiedError(
                    f"remote agent(s) {', '.join(map(str, absent))} did not join within {timeout:.0f} s "
                    f"(joined: {', '.join(map(str, sorted(joined))) or 'none'}; not yet seen: "
                    f"{', '.join(sorted(missing)[:4])}); on their machine run "
                    f"./scripts/swarm join {out / 'join.json'}; if they did, check the network (docs/multi-host.md)")
            raise ProcessDiedError(f"processes did not connect within {timeout:.0f} s: still waiting for "
                               f"{', '.join(sorted(missing)[:6])}; see {out}/logs")
        say(f"all {len(run.children)} processes connected after {time.monotonic() - wall0:.1f} s; starting sim time")
        start = SimCommand()
        start.action = "start"
        pub_cmd.publish(start)
        start_wall[0] = time.monotonic()
        start_epoch_ns[0] = time.time_ns()

    try:
        launch(run, path)
        if run.sim_time and sc.has_formation:
            publish_goal()  # sim time is paused until wait_for_graph starts it: nothing moves yet
        wait_for_graph(remote.join_timeout if remote is not None else 120.0)
        pub_run.publish(String(data="running"))
        if not run.sim_time and sc.has_formation:
            publish_goal()  # real robots move as soon as their agents have a goal: only once all are up
        last_print = 0.0
        h = float(sc.section("agent")["ref_offset"]) if sc.robot_model == "epuck" else 0.0
        while t_sim < sc.duration:
            rclpy.spin_once(node, timeout_sec=0.05)
            check_stop()
            t_sim = node.get_clock().now().nanoseconds * 1e-9 if run.sim_time else time.monotonic() - start_wall[0]
            if t_first is None and t_sim > 0:
                t_first, wall_first = t_sim, time.monotonic()
            if t_first is not None:
                wall_run = time.monotonic() - wall_first
            while pending and t_sim >= pending[0].t:
                apply(pending.pop(0))
            for c in run.children:
                code = c.proc.poll()
                if code is not None and not c.reported:
                    ended(c, code)
            if time.monotonic() - last_print > 2.0 and not quiet:
                last_print = time.monotonic()
                e = lam2 = float("nan")
                truth = latest["truth"]
                if truth is not None and any(truth.active):
                    poses = np.array([[x, y, th] for x, y, th, a in
                                      zip(truth.x, truth.y, truth.theta, truth.active, strict=False) if a])
                    refs = motion.reference_point(poses, offset=h) if h > 0 else poses[:, :2]
                    scale = float(sc.section("units")["length_scale"])
                    if sc.has_formation:
                        e = formation.relative_error(metrics_core.in_units(formation.statistics(refs), scale),
                                                     metrics_core.in_units(goal["f_star"], scale))
                    if "connectivity" in sc.tasks:
                        lam2 = graph.spectrum(graph.laplacian(graph.gaussian_weights(
                            refs, sc.connectivity_radius, float(sc.section("connectivity")["epsilon"])))).lambda2
                wall = time.monotonic() - wall0
                say(f"sim {t_sim:7.1f}/{sc.duration:g} s  wall {wall:6.1f} s  rtf {latest['rtf']:5.2f}"
                    + (f"  goal error {100 * e:6.2f} %" if sc.has_formation else "")
                    + (f"  true lambda_2 {lam2:.4g}" if "connectivity" in sc.tasks else ""))
    except (KeyboardInterrupt, ExternalShutdownException):
        interrupted = True
        say("interrupted: stopping every process and keeping the bag")
    except ProcessDiedError as exc:
        died = str(exc)
        say(f"run failed: {exc}")
    except RuntimeError:  # rclpy's RCLError when its SIGINT handler shut the context down between two spins
        if rclpy.ok():
            raise
        interrupted = True
        say("interrupted: stopping every process and keeping the bag")
    finally:
        with contextlib.suppress(Exception):  # the context may be gone already (Ctrl-C)
            pub_run.publish(String(data="ended"))  # the remote parts stop their agents
            if join is not None:  # over a lossy link a reliable sample needs its writer alive to be resent
                pub_run.wait_for_all_acked(RclDuration(seconds=5.0))
        resources = run.resources()
        codes = run.stop()
        node.destroy_node()
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    rec = next((c for c in run.children if c.name == "recorder"), None)
    if died is None and not interrupted and rec is not None and rec.proc.returncode != 0:  # the bag may be cut short
        died = f"the recorder exited with code {rec.proc.returncode} at the stop; see {rec.log.name}"
        say(f"run failed: {died}")
    wall = time.monotonic() - wall0
    h = float(sc.section("agent")["ref_offset"]) if sc.robot_model == "epuck" else 0.0
    info = {
        "scenario": sc.name, "scenario_file": str(path), "seed": seed, "speed_requested": speed,
        "ros_domain_id": domain, "wall_time_s": wall, "interrupted": interrupted, "failed": died,
        "exit_codes": codes,
        "commands": {c.name: c.cmd for c in run.children}, "estimator_override": estimator,
        "agents_per_process": per, "record_exclude": record_exclude, "backend": backend,
        "ports": {str(k): v for k, v in ports.items()},
        "sim_time_reached_s": t_sim, "achieved_rtf": (t_sim - (t_first or 0.0)) / wall_run if wall_run > 0 else None,
        "resources": resources, "bag": _bag_info(out / "bag", t_sim),
    }
    (out / "run.json").write_text(json.dumps(info, indent=2) + "\n")
    if not (out / "bag" / "metadata.yaml").exists():
        say(f"processes stopped after {wall:.1f} s wall; the recorder wrote no bag ({out / 'bag'}): nothing to "
            f"analyse")
        return cli.INTERRUPTED if interrupted else cli.PROCESS_DIED
    say(f"processes stopped after {wall:.1f} s wall; analysing {out / 'bag'}")
    # phases are the goal's and the robots': a link fault is a disturbance inside one
    events = [{"t": e.t, "kind": e.kind, "label": e.label} for e in sc.events if e.kind != "fault"]
    metrics = analyze(out / "bag", out, events=events, h=h if sc.robot_model == "epuck" else 0.0,
                      t0_ns=None if run.sim_time else start_epoch_ns[0],
                      settle_threshold=float(sc.section("metrics")["settle_threshold"]),
                      run_info=info, length_scale=float(sc.section("units")["length_scale"]),
                      connectivity=_connectivity_config(sc), localization=localization_config(sc),
                      make_plots=plots)
    summarize(metrics, sc, say)
    missed = failures(metrics, sc)
    if interrupted:
        return cli.INTERRUPTED
    if died is not None:
        say(f"FAILED: {died}")
        return cli.PROCESS_DIED
    if check and missed:
        say("check FAILED: " + "; ".join(missed))
        return cli.CHECK_FAILED
    if check:
        say("check passed: every phase met its thresholds")
    return cli.OK


def _bag_info(bag: Path, t_sim: float) -> dict[str, Any] | None:
    """Size, messages and MB per minute of sim time of the run's bag (None if unreadable)."""
    from swarm_sim_pkg import bagio

    try:
        return bagio.bag_stats(bag, duration_s=t_sim if t_sim > 0 else None).as_dict()
    except (bagio.BagError, OSError) as exc:
        print(f"[run] bag statistics unavailable: {exc}", file=sys.stderr)
        return None


def localization_config(sc: Scenario) -> Any:
    """The localization metrics' settings (``localization_metrics.LocalizationConfig``) of a
    scenario whose agents run the localization task; None otherwise."""
    from swarm_sim_pkg.core.localization_metrics import LocalizationConfig

    loc = sc.localization
    if "localization" not in sc.tasks or loc is None:
        return None
    trackers = None
    if loc.teams is not None:
        trackers = {tid: [k for team in loc.teams if tid in team.targets for k in team.robots]
                    for tid in (int(t.id) for t in sc.targets)}
    return LocalizationConfig(
        trackers=trackers,
        models={k: loc.sensor(k) for k in (robot_ids(sc) if loc.uniform else range(sc.n_robots))},
        scheme=loc.scheme, n=int(sc.n_robots), q={int(t.id): [float(v) for v in t.q_upper] for t in sc.targets},
        velocity={int(t.id): [float(v) for v in t.velocity] for t in sc.targets}, sample_dt=float(loc.sample_dt),
        x_lin=loc.linearize, transient=float(loc.transient), tolerance=float(loc.tolerance))


def _connectivity_config(sc: Scenario) -> dict[str, float] | None:
    """The connectivity metrics' settings of a scenario whose agents run the connectivity task."""
    if "connectivity" not in sc.tasks:
        return None
    c = sc.section("connectivity")
    return {"radius": sc.connectivity_radius, "epsilon": float(c["epsilon"]), "floor": float(c["floor"]),
            "tolerance": float(c["tolerance"])}


def run_seeds(path: Path, out: Path, seeds: list[int], say: Any, **kwargs: Any) -> int:
    """Run the scenario once per seed (one after another) into ``out/seed-<s>``; write
    ``out/seeds.json`` with the per-phase worst case and print it as a table."""
    results: dict[int, dict[str, Any]] = {}
    rc = 0
    for i, seed in enumerate(seeds):
        say(f"seed {seed} ({i + 1} of {len(seeds)})")
        sub = out / f"seed-{seed}"
        code = run_experiment(str(path), sub, seed=seed, **kwargs)
        rc = rc or code
        mfile = sub / "metrics.json"
        results[seed] = json.loads(mfile.read_text()) if mfile.exists() else {}
        if code == 130:
            break
    summary = seeds_summary(results)
    (out / "seeds.json").write_text(json.dumps(summary, indent=2) + "\n")
    head = "phase  " + "  ".join(f"{label} ({unit}) per seed / worst" for _, label, _, unit in PHASE_KEYS)
    say(head)
    for ph in summary["phases"]:
        cells = []
        for key, _, factor, _ in PHASE_KEYS:
            per = " ".join(fmt_scaled(ph["per_seed"][str(s)][key], factor) for s in summary["seeds"])
            cells.append(f"{per} / {fmt_scaled(ph[f'worst_{key}'], factor)}")
        say(f"{ph['index']:>5}  " + "  ".join(cells))
    return rc


def build_parser(prog: str = "swarm run") -> argparse.ArgumentParser:
    """The command line of ``swarm run`` (docs/commands.md's flag table is generated from it)."""
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    ap.add_argument("scenario", help="scenario YAML file, or the name of an installed scenario")
    ap.add_argument("--out", type=Path, default=None,
                    help="output directory, new or empty (default out/<name>-<time>)")
    ap.add_argument("--force", action="store_true",
                    help="replace an existing --out that holds a previous run's output (whole)")
    ap.add_argument("--check", action="store_true",
                    help="exit 1 when a phase misses its thresholds (metrics.pass_threshold, connectivity.floor)")
    ap.add_argument("--speed", type=float, default=100.0,
                    help="upper limit of sim seconds per wall second, in [0.001, 1000] (default 100; in lock step "
                         "the agents set the pace)")
    ap.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    ap.add_argument("--seeds", type=int, default=1, metavar="N",
                    help="run N seeds one after another (the seed, seed + 1, ...) into DIR/seed-<s> and "
                         "report the per-phase worst case (DIR/seeds.json)")
    ap.add_argument("--agents-per-process", type=int, default=None, metavar="K",
                    help="host K agents per process (composition; 0: all in one; 1: one process per agent, "
                         "the ros2 run shape; default: the scenario's runtime.agents_per_process)")
    ap.add_argument("--estimator", choices=["PI", "P", "central"], default=None,
                    help="override the agents' estimator (central: perfect global knowledge of f)")
    ap.add_argument("--record-lockstep", action="store_true",
                    help="also record the lock-step bookkeeping (/epuck_<k>/tick), left out by default")
    ap.add_argument("--record-exclude", default=None, metavar="REGEX",
                    help="also leave topics matching REGEX (re.search) out of the bag, e.g. '/radio/rx$' (the "
                         "per-receiver copies of the radio/tx packets; /radio/stats still counts them)")
    ap.add_argument("--backend", choices=BACKENDS, default="sim",
                    help="sim: the simulator (default); emulated: the e-puck emulator on pseudo-terminals behind one "
                         "bridge_node per robot; epuck: real e-pucks (needs --robots; poses from the lab's localizer "
                         "on /epuck_<k>/camera_pose)")
    ap.add_argument("--robots", type=Path, default=None, metavar="FILE",
                    help="--backend epuck: YAML robot id -> serial device, e.g. '0: /dev/rfcomm0'")
    ap.add_argument("--camera", default=None, metavar="SOURCE",
                    help="--backend epuck: run the overhead camera's localizer too, on SOURCE: a V4L2 device (0, "
                         "/dev/video0), a video file, or 'image' (a ROS camera driver's camera/image_raw); "
                         "default: the lab runs its own localizer")
    ap.add_argument("--calibration", type=Path, default=None, metavar="CAM.yaml",
                    help="--camera: the camera's ROS calibration YAML (needed for a device or a video file)")
    ap.add_argument("--arena", type=Path, default=None, metavar="ARENA.yaml",
                    help="--camera: the arena file (default: the shipped config/arena_epuck.yaml)")
    ap.add_argument("--remote-agents", default=None, metavar="IDS",
                    help="run these robots' agents on other machines (4-7 or 4,5,6,7): write DIR/join.json for "
                         "'swarm join' there, discover beyond this host, start sim time once they have joined "
                         "(docs/multi-host.md)")
    ap.add_argument("--peers", default=None, metavar="HOST,...",
                    help="--remote-agents: also discover these hosts by unicast (ROS_STATIC_PEERS), for networks "
                         "without multicast")
    ap.add_argument("--join-timeout", type=float, default=300.0, metavar="S",
                    help="--remote-agents: how long to wait for them to join (wall s)")
    ap.add_argument("--live", action="store_true",
                    help="serve the run's topics to Foxglove while it runs (WebSocket; docs/viewing.md)")
    ap.add_argument("--port", type=int, default=8765, help="--live: the WebSocket port (default 8765; 0: any free)")
    ap.add_argument("--live-host", default="127.0.0.1", metavar="ADDR",
                    help="--live: the address to listen on (default 127.0.0.1; 0.0.0.0 for other machines)")
    ap.add_argument("--no-scene", action="store_true",
                    help="no /swarm/markers (the recorder's scene; docs/viewing.md)")
    ap.add_argument("--quiet", action="store_true", help="no progress lines")
    ap.add_argument("--no-plots", action="store_true", help="metrics.json only, no PNGs (quicker for many runs)")
    return ap


def main(argv: list[str] | None = None, prog: str = "swarm run") -> int:
    """``swarm run`` (``prog``: the name the messages give, e.g. ``swarm demo``): exit codes as in
    ``swarm_common.cli`` (0 ok, 1 check failed, 2 bad input, 3 a process died, 130 interrupted)."""
    return cli.run(prog, lambda a: _main(a, prog), argv)


def _main(argv: Any = None, prog: str = "swarm run") -> int:
    ap = build_parser(prog)
    args = ap.parse_args(argv)
    if args.record_exclude:
        try:
            re.compile(args.record_exclude)
        except re.error as exc:
            ap.error(f"--record-exclude: not a regular expression: {exc}")
    if not 1e-3 <= args.speed <= 1000:
        ap.error(f"--speed: expected a number in [0.001, 1000], got {args.speed}")
    if args.seeds < 1:
        ap.error(f"--seeds: expected N >= 1, got {args.seeds}")
    if args.backend == "epuck" and args.robots is None:
        ap.error("--backend epuck: give the robots file with --robots FILE (YAML: robot id -> serial device)")
    if args.robots is not None and args.backend != "epuck":
        ap.error("--robots: only with --backend epuck")
    if args.remote_agents is None and args.peers is not None:
        ap.error("--peers: only with --remote-agents")
    if not args.join_timeout > 0:
        ap.error(f"--join-timeout: expected seconds > 0, got {args.join_timeout}")
    if args.camera is None and (args.calibration is not None or args.arena is not None):
        ap.error("--calibration, --arena: only with --camera")
    if not 0 <= args.port <= 65535:
        ap.error(f"--port: expected 0-65535, got {args.port}")
    if args.agents_per_process is not None and args.agents_per_process < 0:
        ap.error(f"--agents-per-process: expected K >= 0 (0: all in one process), got {args.agents_per_process}")
    try:
        path = scenario_path(args.scenario)
        sc = load_scenario(path)
        first = sc.seed if args.seed is None else check_seed(args.seed)
        check_seed(first + args.seeds - 1, "--seed + --seeds - 1" if args.seeds > 1 else "--seed")
        out = args.out or Path("out") / time.strftime(f"{_safe(sc.name)}-%Y%m%d-%H%M%S")
        check_out(out, force=args.force)
        remote = (None if args.remote_agents is None else
                  RemoteAgents(parse_ids(args.remote_agents, sc.n_robots), parse_peers(args.peers), args.join_timeout))
        if remote is not None and args.seeds > 1:
            raise ScenarioError("--remote-agents: one run at a time (not with --seeds)")
    except ScenarioError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return cli.BAD_INPUT
    kwargs: dict[str, Any] = {"speed": args.speed, "estimator": args.estimator, "quiet": args.quiet,
                              "agents_per_process": args.agents_per_process,
                              "record_lockstep": args.record_lockstep, "record_exclude": args.record_exclude,
                              "backend": args.backend, "robots": args.robots, "plots": not args.no_plots,
                              "check": args.check,
                              "remote": remote, "live": (args.live_host, args.port) if args.live else None,
                              "scene": not args.no_scene,
                              "camera_source": (None if args.camera is None
                                                else CameraSource(args.camera, args.calibration, args.arena))}
    try:
        if args.seeds > 1:
            rc = run_seeds(path, out, [first + i for i in range(args.seeds)],
                           lambda m: print(f"[run] {m}", file=sys.stderr, flush=True), **kwargs)
        else:
            rc = run_experiment(str(path), out, seed=args.seed, **kwargs)
    except ScenarioError as exc:  # a robots file, a backend that does not fit the scenario ...
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return cli.BAD_INPUT
    print(out.resolve())
    return rc


def _safe(name: str) -> str:
    """A scenario name as a file name (the default output directory): no '/', no strftime '%'."""
    return re.sub(r"[^A-Za-z0-9_.+-]", "_", name) or "run"


if __name__ == "__main__":
    sys.exit(main())
