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
import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from swarm_common import cli
from swarm_sim_pkg.core import metrics as metrics_core
from swarm_sim_pkg.core.scenario import GAIN_KEYS, SEED_MAX, Event, Scenario, ScenarioError, load_scenario

PKG = "swarm_sim_pkg"


# ---------------------------------------------------------------- parameters from the scenario
def sensor_offset(sc: Scenario) -> float:
    """Where a robot's reference point (and target sensor) sits ahead of its centre (m): the agents'
    ``ref_offset`` on e-pucks, 0 on point robots."""
    return float(sc.section("agent")["ref_offset"]) if sc.robot_model == "epuck" else 0.0


def robot_ids(sc: Scenario) -> list[int]:
    """Every robot of the run: ``0 .. n-1`` and, in time order, those the events add."""
    ids = list(range(sc.n_robots))
    ids += [int(e.value["id"]) for e in sc.events if e.kind == "add_robot" and int(e.value["id"]) not in ids]
    return ids


def localization_params(sc: Scenario, k: int) -> dict[str, Any]:
    """Robot ``k``'s agent parameters of the localization task (``loc_*``, SI); empty without the task.

    ``loc_model`` is ``[a0, a1, a2, alpha, range_max]`` (an unlimited range passes as inf, which ROS
    double parameters carry); ``loc_q`` is ``[qxx, qxy, qyy]`` and ``loc_target_velocity`` ``[vx, vy]``
    per target, in ``loc_targets``' order; ``loc_linearize`` and ``loc_blend`` are ``[]`` when unset
    (an empty array on the command line leaves a ROS parameter unset)."""
    loc = sc.localization
    if "localization" not in sc.tasks or loc is None:
        return {}
    m = loc.sensor(k)
    team = loc.team_of(k, int(sc.n_robots), [int(t.id) for t in sc.targets])
    tracked = [t for tid in team.targets for t in sc.targets if int(t.id) == tid]
    return {
        "loc_scheme": loc.scheme, "loc_cost": loc.cost, "loc_gain": float(team.gain),
        "loc_consensus": [float(v) for v in loc.consensus], "loc_n": len(team.robots),
        "loc_targets": [int(t.id) for t in tracked], "loc_model_kind": str(m.kind),
        "loc_model": [float(m.a0), float(m.a1), float(m.a2), float(m.alpha), float(m.range_max)],
        "loc_q": [float(v) for t in tracked for v in t.q_upper],
        "loc_target_velocity": [float(v) for t in tracked for v in t.velocity],
        "loc_linearize": [float(v) for v in loc.linearize] if loc.linearize is not None else [],
        "loc_sample_dt": float(loc.sample_dt), "loc_max_speed": float(loc.max_speed),
        "loc_blend": [float(v) for v in loc.blend] if loc.blend is not None else [],
    }


def target_sensor_params(sc: Scenario, seed: int, *, sim_time: bool = True) -> dict[str, Any] | None:
    """``target_sensor_node``'s parameters (one model per robot of ``robot_ids``), None without targets."""
    loc = sc.localization
    if not sc.targets or loc is None:
        return None
    ids = robot_ids(sc) if loc.uniform else list(range(sc.n_robots))
    models = [loc.sensor(k) for k in ids]
    return {"use_sim_time": sim_time, "rate_hz": float(loc.rate_hz), "robot_ids": ids,
            "kinds": [str(m.kind) for m in models], "a0": [float(m.a0) for m in models],
            "a1": [float(m.a1) for m in models], "a2": [float(m.a2) for m in models],
            "alpha": [float(m.alpha) for m in models], "range_max": [float(m.range_max) for m in models],
            "sensor_offset": sensor_offset(sc), "seed": int(seed)}


# ---------------------------------------------------------------- locating things
def scenario_path(arg: str) -> Path:
    """A YAML path as given, or the name of a scenario installed with swarm_sim_pkg."""
    p = Path(arg)
    if p.suffix in (".yaml", ".yml") or p.exists():
        if not p.exists():
            raise ScenarioError(f"{p}: no such scenario file")
        return p
    share = installed_scenarios_dir()
    cand = share / f"{arg}.yaml"
    if cand.exists():
        return cand
    names = ", ".join(sorted(q.stem for q in share.glob("*.yaml")))
    raise ScenarioError(f"{arg}: not a file and not an installed scenario (installed: {names})")


def installed_scenarios_dir() -> Path:
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory(PKG)) / "scenarios"


def executable(pkg: str, exe: str) -> str:
    from ament_index_python.packages import get_package_prefix

    path = Path(get_package_prefix(pkg)) / "lib" / pkg / exe
    if not path.exists():
        raise FileNotFoundError(f"{path}: executable not installed; run ./scripts/swarm setup")
    return str(path)


# ---------------------------------------------------------------- processes
@dataclass
class Child:
    name: str
    cmd: list[str]
    proc: subprocess.Popen[bytes]
    log: Any
    essential: bool
    reported: bool = False
    robots: list[int] = field(default_factory=list)  # the robots whose agents this process hosts


@dataclass
class Run:
    sc: Scenario
    out: Path
    speed: float
    seed: int
    estimator: str | None
    domain: int
    agents_per_process: int = 0
    record_lockstep: bool = False
    record_exclude: str | None = None
    backend: str = "sim"
    ports: dict[int, str] = field(default_factory=dict)  # epuck backend: robot id -> serial device
    children: list[Child] = field(default_factory=list)

    @property
    def sim_time(self) -> bool:
        """Every node on /clock (the simulator or the emulator owns it); real robots run on wall time."""
        return self.backend != "epuck"

    def env(self) -> dict[str, str]:
        env = dict(os.environ)
        env["ROS_DOMAIN_ID"] = str(self.domain)
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
        env["PYTHONUNBUFFERED"] = "1"
        return env

    def start(self, name: str, cmd: list[str], *, essential: bool, robots: list[int] | None = None) -> None:
        logs = self.out / "logs"
        logs.mkdir(parents=True, exist_ok=True)
        log = open(logs / f"{name}.log", "wb")  # noqa: SIM115 - closed in stop()
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=self.env(),
                                start_new_session=True)
        self.children.append(Child(name, cmd, proc, log, essential, robots=list(robots or [])))

    def agent_params(self, k: int | None = None) -> dict[str, Any]:
        """The agent parameters of this run (``robot_id`` too when ``k`` is given)."""
        sc = self.sc
        params: dict[str, Any] = {"use_sim_time": self.sim_time}
        if k is not None:
            params["robot_id"] = k
        params.update({"robot_model": sc.robot_model, "lambda_diag": [float(v) for v in sc.lambda_diag]})
        params.update(sc.section("agent"))
        if self.estimator:
            params["estimator"] = self.estimator
        params["tasks"] = list(sc.tasks)
        if "connectivity" in sc.tasks:
            c = sc.section("connectivity")
            gains = c["gains"]
            if isinstance(gains, dict):
                params["conn_gain_values"] = [float(gains[k]) for k in GAIN_KEYS]
                params["conn_cap"] = bool(gains.get("cap", True))
            else:
                params["conn_gains"] = str(gains)
            params.update({"conn_radius": sc.connectivity_radius, "conn_epsilon": float(c["epsilon"]),
                           "conn_control_gain": float(c["control_gain"]), "conn_seed": int(sc.seed),
                           "conn_lambda_target": float(c["lambda_target"])})
            if c["leaders"]:
                params["leaders"] = [int(v) for v in c["leaders"]]
                params["leader_velocity"] = [float(v) for v in c["leader_velocity"]]
        if k is not None:  # a group's shared parameters are its first robot's (start_agents groups alike ones)
            params.update(localization_params(sc, k))
        return params

    def _groups(self, ids: list[int], per: int) -> list[list[int]]:
        """``ids`` in processes of at most ``per``; robots whose own parameters differ (heterogeneous
        sensors of the localization task) never share one, since a group's parameters are shared."""
        kinds: dict[str, list[int]] = {}
        for k in ids:
            kinds.setdefault(repr(localization_params(self.sc, k)), []).append(k)
        return [g[i:i + per] for g in kinds.values() for i in range(0, len(g), per)]

    def start_agents(self, ids: list[int]) -> None:
        """Agents of robots ``ids``, ``agents_per_process`` to a process (0: all in one).

        One per process is ``agent_node`` under ``/epuck_<k>`` (the ``ros2 run`` shape); a group
        is ``agent_group --ids ...`` (composition: one node per agent, one executor)."""
        per = self.agents_per_process or max(len(ids), 1)
        for group in self._groups(ids, per):
            if per == 1:
                k = group[0]
                self.start(f"agent_{k}", [executable("swarm_agent_pkg", "agent_node"),
                                          *ros_args(self.agent_params(k), ns=f"/epuck_{k}")],
                           essential=False, robots=group)
            else:
                name = f"agents_{group[0]}" + (f"-{group[-1]}" if len(group) > 1 else "")
                self.start(name, [executable("swarm_agent_pkg", "agent_group"), "--ids", *map(str, group),
                                  *ros_args(self.agent_params(group[0]), drop=("robot_id",))], essential=False,
                           robots=group)

    def start_bridges(self, ids: list[int]) -> None:
        """One ``bridge_node`` per robot (``ros2 run epuck_bridge_pkg bridge_node`` shape): to the
        emulator's pseudo-terminals (``emulated``) or the robots file's devices (``epuck``)."""
        for k in ids:
            port = self.ports.get(k) or str(self.out / "ptys" / f"epuck_{k}")
            self.start(f"bridge_{k}", [executable("epuck_bridge_pkg", "bridge_node"), *ros_args(
                {"port": port, "robot_id": k, "use_sim_time": self.sim_time}, ns=f"/epuck_{k}")],
                essential=False, robots=[k])

    def resources(self) -> dict[str, dict[str, float]]:
        """CPU seconds and resident memory (MB) of every live child, from /proc (Linux)."""
        out: dict[str, dict[str, float]] = {}
        tick = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100
        for c in self.children:
            try:
                stat = Path(f"/proc/{c.proc.pid}/stat").read_text().rsplit(")", 1)[1].split()
                rss_kb = next(int(line.split()[1]) for line in Path(f"/proc/{c.proc.pid}/status").read_text()
                              .splitlines() if line.startswith("VmRSS:"))
            except (OSError, StopIteration, IndexError, ValueError):
                continue
            out[c.name] = {"cpu_s": (int(stat[11]) + int(stat[12])) / tick, "rss_mb": rss_kb / 1024.0}
        return out

    def stop(self, timeout: float = 15.0) -> dict[str, int | None]:
        # agents first, the recorder last, so the bag holds the end of the run
        order = sorted(self.children, key=lambda c: (c.name == "recorder", not c.robots))
        for c in order:
            if c.proc.poll() is None:
                c.proc.send_signal(signal.SIGINT)
            if c.name == "recorder":
                break
        deadline = time.monotonic() + timeout
        for c in order:
            while c.proc.poll() is None and time.monotonic() < deadline:
                time.sleep(0.05)
            if c.proc.poll() is None:
                c.proc.kill()
                c.proc.wait()
        for c in self.children:
            c.log.close()
        return {c.name: c.proc.returncode for c in self.children}


def ros_args(params: dict[str, Any], ns: str | None = None, drop: tuple[str, ...] = ()) -> list[str]:
    out = ["--ros-args"]
    if ns:
        out += ["-r", f"__ns:={ns}"]
    for k, v in params.items():
        if k not in drop:
            out += ["-p", f"{k}:={_param_text(v)}"]
    return out


def _param_text(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float) and math.isinf(v):
        return ".inf" if v > 0 else "-.inf"
    if isinstance(v, (list, tuple)) and v and all(isinstance(x, str) for x in v):
        return "[" + ",".join(v) + "]"
    if isinstance(v, (list, tuple, np.ndarray)):
        ints = all(isinstance(x, (int, np.integer)) and not isinstance(x, bool) for x in v) and len(v) > 0
        return "[" + ",".join(str(int(x)) if ints else _param_text(float(x)) for x in v) + "]"
    return str(v)


def launch(run: Run, scenario_file: Path) -> None:
    """Start the run's processes for its backend (see ``BACKENDS``)."""
    sc = run.sc
    bag = run.out / "bag"
    from swarm_sim_pkg.recorder_node import DEFAULT_EXCLUDE

    rec: dict[str, Any] = {"output": str(bag), "use_sim_time": run.sim_time, "record_lockstep": run.record_lockstep}
    if run.record_exclude:
        rec["exclude"] = f"{DEFAULT_EXCLUDE}|{run.record_exclude}"
    run.start("recorder", [executable(PKG, "recorder_node"), *ros_args(rec)], essential=True)
    ids = list(range(sc.n_robots))
    if run.backend != "epuck":
        sim = sc.section("sim")
        params = {"scenario": str(scenario_file), "seed": run.seed, "speed": float(run.speed), "start_paused": True,
                  "lockstep": bool(sim["lockstep"]), "clock_every": sc.clock_every,
                  "lockstep_period": 1.0 / float(sc.section("agent")["rate_hz"])}
        # the sensors and the radio in lock step too: a step waits for the camera's and the target
        # sensor's reports of their sample instants and for every packet relayed (simulator_node)
        params["camera_lockstep_period"] = 1.0 / float(sc.section("camera")["rate"])
        params["radio_lockstep"] = True
        if sc.targets and sc.localization is not None:
            params["sensor_lockstep_period"] = float(sc.localization.sample_dt)
        if run.backend == "sim":
            run.start("simulator", [executable(PKG, "simulator_node"), *ros_args(params)], essential=True)
        else:
            params["pty_dir"] = str(run.out / "ptys")
            run.start("emulator", [executable("epuck_bridge_pkg", "epuck_emulator"), *ros_args(params)],
                      essential=True)
    radio = sc.section("radio")
    rparams: dict[str, Any] = {
        "use_sim_time": run.sim_time, "range": float(radio["range"]), "loss": float(radio["loss"]),
        "latency": float(radio["latency"]), "jitter": float(radio["jitter"]), "seed": run.seed + 1}
    if run.backend == "epuck":  # no ground truth: the radio gates on the external localizer's poses
        rparams.update({"pose_source": "camera", "robot_ids": ids})
    run.start("radio", [executable(PKG, "radio_node"), *ros_args(rparams)], essential=True)
    if run.backend != "epuck":  # real robots: camera_pose comes from the lab's own localizer
        cam = sc.section("camera")
        run.start("localizer", [executable("vision_localizer_pkg", "localizer_node"), *ros_args(
            {"use_sim_time": True, "rate": float(cam["rate"]), "noise": float(cam["noise"]),
             "heading_noise": float(cam["heading_noise"]), "dropout": float(cam["dropout"]),
             "seed": run.seed + 2})], essential=True)
        tparams = target_sensor_params(sc, run.seed + 3)
        if tparams is not None:  # the sensors read the ground truth: not on real robots
            run.start("target_sensor", [executable(PKG, "target_sensor_node"), *ros_args(tparams)], essential=True)
    if run.backend != "sim":
        run.start_bridges(ids)
    run.start_agents(ids)


BACKENDS = ("sim", "emulated", "epuck")
"""``sim``: the simulator; ``emulated``: the e-puck emulator (the simulator's physics behind the
serial protocol, one pseudo-terminal per robot) and one ``bridge_node`` per robot; ``epuck``:
real robots from a robots file, one ``bridge_node`` each, no simulator and no localizer (the
lab's localizer publishes ``/epuck_<k>/camera_pose``), everything on wall time."""


def param_origin(name: str, estimator: str | None) -> str:
    """The scenario key (or flag) an agent parameter comes from, for messages."""
    if name == "estimator" and estimator:
        return "--estimator"
    for prefix, section in (("conn_", "connectivity"), ("loc_", "localization")):
        if name.startswith(prefix):
            return f"{section}.{name[len(prefix):]}"
    named = {"robot_model": "robot_model", "lambda_diag": "goal.lambda_diag", "tasks": "tasks",
             "leaders": "connectivity.leaders", "leader_velocity": "connectivity.leader_velocity"}
    return named.get(name, f"agent.{name}")


def preflight(run: Run, seed: int) -> None:
    """Build, ROS-free, what the processes would build from this run's values, with the consumers'
    own checks: every agent (``Agent(AgentConfig.from_params(...))`` on the parameters its node
    will be given, as the node does) and the simulator's initial placement (the same seed).
    Raises ``ScenarioError`` naming the scenario key, before any process starts."""
    from swarm_agent_pkg.core.agent import Agent, AgentConfig
    from swarm_common.validate import CoreValueError
    from swarm_sim_pkg.core.scenario import initial_poses

    sc = run.sc
    for k in robot_ids(sc):
        try:
            Agent(AgentConfig.from_params(run.agent_params(k)))
        except CoreValueError as exc:
            name = str(exc).split(":", 1)[0]
            raise ScenarioError(f"{sc.path}: '{param_origin(name, run.estimator)}': robot {k}'s agent would refuse "
                                f"it: {exc}") from exc
    if run.backend != "epuck":
        initial_poses(sc, np.random.default_rng(seed))  # ScenarioError: the robots do not fit in robots.area


def check_robots(path: Path, sc: Scenario, say: Any) -> dict[int, str]:
    """The robots file's ports, every one of which answered ``V`` (else ``ScenarioError``)."""
    from epuck_bridge_pkg.robots import RobotsFileError, check_ports, load_robots_file

    try:
        ports = load_robots_file(path, range(sc.n_robots))
    except RobotsFileError as exc:
        raise ScenarioError(str(exc)) from exc
    say(f"asking {len(ports)} robots for their firmware version (V)")
    answers = check_ports(ports)
    bad = {k: v for k, v in answers.items() if not isinstance(v, str)}
    for k, v in answers.items():
        say(f"  robot {k} on {ports[k]}: {v if isinstance(v, str) else f'NO ANSWER: {v}'}")
    if bad:
        raise ScenarioError(f"{path}: robot(s) {', '.join(map(str, bad))} did not answer V: "
                            + "; ".join(str(v) for v in bad.values()))
    return ports


# ---------------------------------------------------------------- outcomes
class ProcessDiedError(RuntimeError):
    """A process of the run ended before the run's end in a way that fails it (``death``)."""


def check_seed(seed: object, where: str = "--seed") -> int:
    """``seed`` as an int in ``[0, SEED_MAX]`` (else ``ScenarioError`` naming ``where``)."""
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= SEED_MAX:
        raise ScenarioError(f"'{where}' must be an integer in [0, {SEED_MAX}] (the radio, camera and target sensor "
                            f"use seed + 1 .. + 3), got {seed!r}")
    return seed


LOST_SIGNALS = (signal.SIGKILL, signal.SIGTERM, signal.SIGINT, signal.SIGHUP, signal.SIGQUIT)
"""An agent or bridge process ended by one of these from outside the run is a robot lost (the
swarm goes on without it: the killed-agent behaviour); ending by itself with a nonzero code, or by
a crash signal (SIGSEGV, SIGABRT ...), is a failure of the run (exit code 3). Essential processes
(recorder, simulator or emulator, radio, localizer, target sensor) fail the run however they end."""


def death(c: Child, code: int) -> str | None:
    """Why process ``c``'s end (``code``) fails the run, or None for a robot lost (``LOST_SIGNALS``)."""
    if not c.essential and code < 0 and -code in [int(s) for s in LOST_SIGNALS]:
        return None
    how = f"was killed by {signal.Signals(-code).name}" if code < 0 and -code in signal.valid_signals() \
        else f"exited with code {code}"
    return f"{c.name} {how} before the run's end; see {c.log.name}"


def check_out(out: Path, *, force: bool) -> None:
    """Refuse an output path that exists and is not an empty directory (``force``: replace a previous
    run's output whole); a run never writes into, nor analyses, another run's files."""
    import shutil

    if not out.exists() and not out.is_symlink():
        return
    if not out.is_dir():
        raise ScenarioError(f"--out {out}: exists and is not a directory")
    entries = sorted(q.name for q in out.iterdir())
    if not entries:
        return
    if not force:
        raise ScenarioError(f"--out {out}: already exists and holds {', '.join(entries[:4])}"
                            f"{' ...' if len(entries) > 4 else ''}; choose another directory, or add --force to "
                            f"replace it")
    marks = {"run.json", "bag", "scenario.yaml", "seeds.json", "metrics.json"}
    if not marks & set(entries) and not any(e.startswith("seed-") for e in entries):
        raise ScenarioError(f"--out {out}: --force replaces only a previous run's output (run.json, bag/ ...), "
                            f"and this directory holds none; not removing it")
    shutil.rmtree(out)


def failures(metrics: dict[str, Any], sc: Scenario) -> list[str]:
    """What missed the scenario's thresholds: a phase whose final e is above ``metrics.pass_threshold``
    (or was never measured), a connectivity run that fell below ``connectivity.floor`` or apart."""
    out = []
    if sc.has_formation:
        limit = float(sc.section("metrics")["pass_threshold"])
        for ph in metrics.get("phases", []):
            fe = ph.get("final_error")
            if fe is None or not fe <= limit:
                out.append(f"phase {ph.get('index')}: final e "
                           f"{'not measured' if fe is None else f'{100 * fe:.2f} %'} > {100 * limit:g} %")
    conn = metrics.get("connectivity")
    if conn and "lambda2_min" in conn:
        floor = float(conn.get("floor") or 0.0)
        if conn.get("ever_disconnected"):
            out.append(f"connectivity: disconnected at {conn.get('first_disconnected_t')} s")
        elif floor > 0 and not float(conn["lambda2_min"]) >= floor:
            out.append(f"connectivity: true lambda_2 fell to {conn['lambda2_min']:.4g} < floor {floor:g}")
    return out


# ---------------------------------------------------------------- the run
def run_experiment(scenario: str, out: Path, *, speed: float, seed: int | None,
                   estimator: str | None = None, quiet: bool = False,
                   agents_per_process: int | None = None, record_lockstep: bool = False,
                   record_exclude: str | None = None, backend: str = "sim", robots: Path | None = None,
                   plots: bool = True, check: bool = False) -> int:
    """One run into ``out`` (an empty or new directory); returns its exit code (``swarm_common.cli``):
    0, 1 with ``check`` when a threshold is missed (``failures``), 3 when a process died
    (``death``), 130 when interrupted. Bad input raises ``ScenarioError`` before anything starts."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseWithCovarianceStamped
    from rclpy.executors import ExternalShutdownException
    from rclpy.parameter import Parameter
    from rclpy.signals import SignalHandlerOptions
    from std_msgs.msg import Float64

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
    run = Run(sc=sc, out=out, speed=speed, seed=seed, estimator=estimator, domain=domain,
              agents_per_process=per, record_lockstep=record_lockstep, record_exclude=record_exclude,
              backend=backend, ports=ports)
    preflight(run, seed)
    for note in sc.notes:
        say(f"note: {note}")
    out.mkdir(parents=True, exist_ok=True)  # only once every input is accepted
    (out / "scenario.yaml").write_text(path.read_text())
    os.environ.update({"ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"})

    say(f"{sc.name}: {sc.n_robots} {sc.robot_model} robots ({backend} backend), {sc.duration:g} s "
        f"{'sim time' if run.sim_time else 'wall time'} at speed {speed if run.sim_time else 1.0:g}, "
        f"seed {seed}, ROS_DOMAIN_ID {domain}, output {out}")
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
                why = death(c, c.proc.returncode)
                if why is not None:
                    raise ProcessDiedError(why)
                c.reported = True  # an agent killed before the start is not waited for
                say(f"{c.name} was killed ({signal.Signals(-c.proc.returncode).name}); the run goes on without "
                    f"robot(s) {', '.join(map(str, c.robots))}")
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
        wait_for_graph()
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
                    c.reported = True
                    why = death(c, code)
                    if why is not None:
                        raise ProcessDiedError(why)
                    say(f"{c.name} was killed ({signal.Signals(-code).name}); the run goes on without robot(s) "
                        f"{', '.join(map(str, c.robots))}")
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


def summarize(metrics: dict[str, Any], sc: Scenario, say: Any) -> None:
    from swarm_sim_pkg.core.epuck import EpuckModel
    from swarm_sim_pkg.tools.analyze import unit_text

    limit = float(sc.section("metrics")["pass_threshold"])
    scale = float(sc.section("units")["length_scale"])
    unit = unit_text(scale) + (" (the scenario's units.length_scale)" if scale != 1.0 else "")
    for ph in metrics.get("phases", []):
        fe = ph.get("final_error")
        st = ph.get("time_to_settle")
        ok = fe is not None and fe <= limit
        si, cen, cov = ph.get("final_error_si"), ph.get("final_centroid_error"), ph.get("final_covariance_error")
        say(f"phase {ph.get('index')} [{ph.get('t_start', 0):.0f}, {ph.get('t_end', 0):.0f}] s: "
            f"final e = {100 * fe if fe is not None else float('nan'):.2f} % {unit} "
            f"({'<=' if ok else '>'} {100 * limit:g} %), settled "
            f"{f'{st:.0f} s after the phase began' if st is not None else 'never'}; "
            f"centroid off by {1000 * cen if cen is not None else float('nan'):.1f} mm, covariance off by "
            f"{100 * cov if cov is not None else float('nan'):.2f} %; in SI e = "
            f"{100 * si if si is not None else float('nan'):.2f} %")
    run = metrics.get("run", {})
    sep = run.get("min_separation")
    if isinstance(sep, dict) and sep.get("distance") is not None:
        contacts = run.get("contacts")
        say(f"closest approach: {1000 * sep['distance']:.1f} mm between the centres of robots "
            f"{' and '.join(map(str, sep.get('ids', [])))} at t = {sep.get('t', float('nan')):.1f} s"
            + (f" (touching at {1000 * 2 * EpuckModel().body_radius:.0f} mm)" if sc.robot_model == "epuck" else "")
            + f"; contacts: {'n/a' if contacts is None else f'{contacts:.0f}'}")
    conn = metrics.get("connectivity")
    if conn and "lambda2_min" in conn:
        worst = conn.get("worst", {})

        def num(v: Any, fmt: str) -> str:
            return format(v, fmt) if isinstance(v, (int, float)) else "n/a"

        cut = (f"DISCONNECTED at {num(conn.get('first_disconnected_t'), '.1f')} s" if conn.get("ever_disconnected")
               else "never disconnected")
        above = num(100 * (conn.get("fraction_above_floor") or 0), ".1f")
        worst_e = num(100 * (worst.get("final_rel_error") or 0), ".2f")
        say(f"connectivity: true lambda_2 min {num(conn.get('lambda2_min'), '.4g')} (floor "
            f"{num(conn.get('floor'), 'g')}, above it {above} % of the run), final "
            f"{num(conn.get('lambda2_final'), '.4g')}; {cut}; every estimate within "
            f"{100 * float(conn.get('tolerance') or 0):g} % after {num(worst.get('within_t'), '.1f')} s, "
            f"worst final error {worst_e} %")
    for tgt in (metrics.get("localization") or {}).get("targets", []):
        agents = tgt.get("agents", [])
        fr = [a.get("P_within_tolerance_fraction") for a in agents if a.get("P_within_tolerance_fraction") is not None]
        gaps = ", ".join(f"{g:.0f}" for g in tgt.get("gaps_deg", []))
        say(f"target {tgt['id']}: sensors {tgt.get('group')}, bearing gaps {gaps} deg, spread "
            f"{tgt.get('spread', float('nan')):.3f}, ranges off a1 by up to "
            f"{100 * max(tgt.get('range_rel_error') or [float('nan')]):.1f} %; estimate error <= "
            f"{1000 * (tgt.get('error_bound_m') or float('nan')):.1f} mm after the transient; P_i within "
            f"{100 * float(metrics['localization'].get('tolerance', 0)):g} % of the centralized P "
            f"{100 * min(fr) if fr else float('nan'):.1f} % of the time (worst agent)")
    rtf = metrics.get("run", {}).get("achieved_rtf")
    say(f"real-time factor achieved: {rtf if rtf is not None else float('nan'):.2f}")


PHASE_KEYS = (("final_error", "e", 100.0, "%"), ("final_centroid_error", "centroid", 1000.0, "mm"),
              ("final_covariance_error", "covariance", 100.0, "%"))
"""Per-phase results the multi-seed summary takes the worst case of: key, label, factor, unit."""


def seeds_summary(results: dict[int, dict[str, Any]]) -> dict[str, Any]:
    """The per-phase worst case over runs of one scenario with different seeds.

    ``results`` maps seed -> that run's metrics.json. A missing value (a run stopped early,
    a phase never reached) counts as the worst and is reported as None.
    """
    n_phases = max((len(m.get("phases", [])) for m in results.values()), default=0)
    phases: list[dict[str, Any]] = []
    for i in range(n_phases):
        row: dict[str, Any] = {"index": i, "per_seed": {}}  # 0-based, as in metrics.json
        for key, _, _, _ in PHASE_KEYS:
            vals: list[float | None] = []
            for seed, m in results.items():
                ph = m.get("phases", [])
                v = ph[i].get(key) if i < len(ph) else None
                row["per_seed"].setdefault(str(seed), {})[key] = v
                vals.append(v)
            row[f"worst_{key}"] = None if any(v is None for v in vals) else max(float(v) for v in vals if v is not None)
        phases.append(row)
    return {"seeds": sorted(results), "phases": phases}


def _fmt(v: Any, factor: float) -> str:
    return "n/a" if v is None else f"{factor * float(v):.2f}"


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
            per = " ".join(_fmt(ph["per_seed"][str(s)][key], factor) for s in summary["seeds"])
            cells.append(f"{per} / {_fmt(ph[f'worst_{key}'], factor)}")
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
    if args.agents_per_process is not None and args.agents_per_process < 0:
        ap.error(f"--agents-per-process: expected K >= 0 (0: all in one process), got {args.agents_per_process}")
    try:
        path = scenario_path(args.scenario)
        sc = load_scenario(path)
        first = sc.seed if args.seed is None else check_seed(args.seed)
        check_seed(first + args.seeds - 1, "--seed + --seeds - 1" if args.seeds > 1 else "--seed")
        out = args.out or Path("out") / time.strftime(f"{_safe(sc.name)}-%Y%m%d-%H%M%S")
        check_out(out, force=args.force)
    except ScenarioError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return cli.BAD_INPUT
    kwargs: dict[str, Any] = {"speed": args.speed, "estimator": args.estimator, "quiet": args.quiet,
                              "agents_per_process": args.agents_per_process,
                              "record_lockstep": args.record_lockstep, "record_exclude": args.record_exclude,
                              "backend": args.backend, "robots": args.robots, "plots": not args.no_plots,
                              "check": args.check}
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
