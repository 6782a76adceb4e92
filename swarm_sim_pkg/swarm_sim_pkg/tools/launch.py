"""What a run starts: each process's parameters from the scenario and the ``ros2 run``-shaped
command lines (``Run``, ``launch``). ROS-free: it builds command lines, the runner starts them.

On a stock ROS 2 install each process is the equivalent of ``ros2 run <pkg> <exe> --ros-args ...``;
the exact command lines of a run are in its ``run.json``.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from swarm_sim_pkg.core.scenario import GAIN_KEYS, Scenario, ScenarioError, installed_dirs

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
    dirs = installed_dirs()
    for share in dirs:
        if (share / f"{arg}.yaml").exists():
            return share / f"{arg}.yaml"
    names = ", ".join(sorted(q.stem for share in dirs for q in share.glob("*.yaml"))) or "none found"
    raise ScenarioError(f"{arg}: not a file and not an installed scenario (installed: {names})")


def executable(pkg: str, exe: str) -> str:
    from ament_index_python.packages import get_package_prefix

    path = Path(get_package_prefix(pkg)) / "lib" / pkg / exe
    if not path.exists():
        raise FileNotFoundError(f"{path}: executable not installed; run ./scripts/swarm setup")
    return str(path)


# ---------------------------------------------------------------- processes
@dataclass(frozen=True)
class CameraSource:
    """``--camera``: the real localizer on real robots (``--backend epuck``): ``source`` a device, a video
    file or ``image``, with the ``calibration`` and ``arena`` files (None: the shipped arena file)."""

    source: str
    calibration: Path | None = None
    arena: Path | None = None

    def check(self) -> None:
        """Refuse what the localizer would refuse, before anything starts (``ScenarioError``)."""
        from vision_localizer_pkg.core.arena_file import load_arena
        from vision_localizer_pkg.core.calibration import load_calibration

        try:
            if self.calibration is not None:
                load_calibration(self.calibration)
            if self.arena is not None:
                load_arena(self.arena)
        except ValueError as exc:
            raise ScenarioError(f"--camera: {exc}") from exc
        if self.source != "image" and self.calibration is None:
            raise ScenarioError(f"--camera {self.source}: a device or a video file needs --calibration CAM.yaml "
                                "(./scripts/swarm camera calibrate makes one)")
        if not (self.source == "image" or self.source.isdigit() or self.source.startswith("/dev/")
                or Path(self.source).is_file()):
            raise ScenarioError(f"--camera {self.source}: no such video file or device")

    def params(self) -> dict[str, Any]:
        source = str(Path(self.source).resolve()) if Path(self.source).is_file() else self.source
        out: dict[str, Any] = {"use_sim_time": False, "source": source}
        if self.calibration is not None:
            out["calibration"] = str(self.calibration.resolve())
        if self.arena is not None:
            out["arena"] = str(self.arena.resolve())
        return out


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
    camera: CameraSource | None = None  # epuck backend: the real localizer the runner starts (--camera)
    remote_ids: list[int] = field(default_factory=list)  # agents another machine runs (swarm join)
    key_file: Path | None = None  # the run's radio key (with remote agents): every agent signs its packets
    live: tuple[str, int] | None = None  # --live: (host, port) of the Foxglove WebSocket server
    scene: bool = True  # the scene (/swarm/markers, drawn by the recorder); --no-scene leaves it out
    children: list[Child] = field(default_factory=list)

    @property
    def sim_time(self) -> bool:
        """Every node on /clock (the simulator or the emulator owns it); real robots run on wall time."""
        return self.backend != "epuck"

    def env(self) -> dict[str, str]:
        env = dict(os.environ)
        env["ROS_DOMAIN_ID"] = str(self.domain)
        if not self.remote_ids:  # one host; with remote agents the runner has set discovery beyond it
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
        if self.key_file is not None:
            params["radio_key_file"] = str(self.key_file)
        if self.remote_ids and self.backend == "sim":  # odometry over a network: reliable, acknowledged
            params["reliable_sensors"] = True
        params["tasks"] = list(sc.tasks)
        if "connectivity" in sc.tasks:
            c = sc.section("connectivity")
            gains = c["gains"]
            if isinstance(gains, dict):
                params["conn_gain_values"] = [float(gains[k]) for k in GAIN_KEYS]
                params["conn_cap"] = bool(gains.get("cap", True))
            else:
                params["conn_gains"] = str(gains)
            params["conn_n_max"] = int(c["n_max"]) if c["n_max"] is not None else int(sc.n_robots)
            params["conn_ratio"] = float(c["ratio"])
            params.update({"conn_radius": sc.connectivity_radius, "conn_epsilon": float(c["epsilon"]),
                           "conn_control_gain": float(c["control_gain"]), "conn_seed": int(sc.seed),
                           "conn_lambda_target": float(c["lambda_target"])})
            if c["leaders"]:
                params["leaders"] = [int(v) for v in c["leaders"]]
                params["leader_velocity"] = [float(v) for v in c["leader_velocity"]]
        if k is not None:  # a group's shared parameters are its first robot's (start_agents groups alike ones)
            params.update(localization_params(sc, k))
        return params

    def start_agents(self, ids: list[int]) -> None:
        """Agents of robots ``ids``, ``agents_per_process`` to a process (0: all in one): see
        :func:`agent_commands`."""
        for name, exe, args, robots in agent_commands({k: self.agent_params(k) for k in ids}, self.agents_per_process):
            self.start(name, [executable("swarm_agent_pkg", exe), *args], essential=False, robots=robots)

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


def interrupt(procs: list[subprocess.Popen[Any]], grace: float = 10.0) -> None:
    """SIGINT every process still running, then wait ``grace`` s for all, killing the ones left."""
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    deadline = time.monotonic() + grace
    for p in procs:
        try:
            p.wait(max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def agent_commands(params: dict[int, dict[str, Any]], per: int) -> list[tuple[str, str, list[str], list[int]]]:
    """How to start the agents of ``params`` (robot id -> its parameters), ``per`` to a process
    (0: all in one): ``(name, executable of swarm_agent_pkg, arguments, robots)`` each.

    One per process is ``agent_node`` under ``/epuck_<k>`` (the ``ros2 run`` shape); a group is
    ``agent_group --ids ...`` (composition: one node per agent, one executor), whose parameters
    are shared, so robots whose own parameters differ (heterogeneous sensors of the localization
    task) never share one. The base of a run and ``swarm join`` on another machine both use it."""
    ids = sorted(params)
    per = per or max(len(ids), 1)
    kinds: dict[str, list[int]] = {}
    for k in ids:
        kinds.setdefault(repr({p: v for p, v in params[k].items() if p != "robot_id"}), []).append(k)
    out: list[tuple[str, str, list[str], list[int]]] = []
    for group in (g[i:i + per] for g in kinds.values() for i in range(0, len(g), per)):
        if per == 1:
            k = group[0]
            out.append((f"agent_{k}", "agent_node", ros_args(params[k], ns=f"/epuck_{k}"), group))
        else:
            name = f"agents_{group[0]}" + (f"-{group[-1]}" if len(group) > 1 else "")
            args = ["--ids", *map(str, group), *ros_args(params[group[0]], drop=("robot_id",))]
            out.append((name, "agent_group", args, group))
    return out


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
    if run.scene:
        # the scene on /swarm/markers (docs/viewing.md), drawn by the recorder from the ground truth
        # (real robots: the camera's poses) and the estimates it records anyway (scene_node docstring:
        # a node of its own cost 18 % RTF)
        rec.update({"scene_robot_ids": robot_ids(sc), "scene_ref_offset": sensor_offset(sc),
                    "scene_rate_hz": float(sc.section("agent")["rate_hz"]),
                    "scene_truth": "camera_pose" if run.backend == "epuck" else "ground_truth"})
    if run.record_exclude:
        rec["exclude"] = f"{DEFAULT_EXCLUDE}|{run.record_exclude}"
    run.start("recorder", [executable(PKG, "recorder_node"), *ros_args(rec)], essential=True)
    if run.live is not None:  # a viewer's aid, not the experiment: the run goes on should it fail
        run.start("live", [executable(PKG, "live_node"), *ros_args(
            {"use_sim_time": run.sim_time, "host": run.live[0], "port": run.live[1]})], essential=False)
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
            # agents on other hosts: each /clock waits until every agent has the odometry before it
            params["odom_ack"] = bool(run.remote_ids)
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
    else:  # in the simulator's lock step the radio delivers in sim time: runs repeat to the bit
        rparams["lockstep"] = bool(sc.section("sim")["lockstep"])
    run.start("radio", [executable(PKG, "radio_node"), *ros_args(rparams)], essential=True)
    if run.backend != "epuck":  # real robots: camera_pose comes from the lab's own localizer
        cam = sc.section("camera")
        if cam["pipeline"] == "rendered":  # frames rendered from the ground truth, located by the real pipeline
            run.start("camera", [executable("vision_localizer_pkg", "camera_render_node"), *ros_args(
                {"use_sim_time": True, "rate": float(cam["rate"]), "height": float(cam["height"]),
                 "tilt": float(cam["tilt"]), "blur": float(cam["blur"]), "image_noise": float(cam["image_noise"]),
                 "seed": run.seed + 2})], essential=True)
            lparams: dict[str, Any] = {"use_sim_time": True, "source": "image", "rate": float(cam["rate"])}
        else:
            lparams = {"use_sim_time": True, "rate": float(cam["rate"]), "noise": float(cam["noise"]),
                       "heading_noise": float(cam["heading_noise"]), "dropout": float(cam["dropout"]),
                       "seed": run.seed + 2}
        run.start("localizer", [executable("vision_localizer_pkg", "localizer_node"), *ros_args(lparams)],
                  essential=True)
        tparams = target_sensor_params(sc, run.seed + 3)
        if tparams is not None:  # the sensors read the ground truth: not on real robots
            run.start("target_sensor", [executable(PKG, "target_sensor_node"), *ros_args(tparams)], essential=True)
    if run.backend == "epuck" and run.camera is not None:  # the overhead camera's real localizer, on wall time
        run.start("localizer", [executable("vision_localizer_pkg", "localizer_node"), *ros_args(run.camera.params())],
                  essential=True)
    if run.backend != "sim":
        run.start_bridges(ids)
    run.start_agents([k for k in ids if k not in run.remote_ids])


BACKENDS = ("sim", "emulated", "epuck")
"""``sim``: the simulator; ``emulated``: the e-puck emulator (the simulator's physics behind the
serial protocol, one pseudo-terminal per robot) and one ``bridge_node`` per robot; ``epuck``:
real robots from a robots file, one ``bridge_node`` each, no simulator and no localizer (the
lab's localizer publishes ``/epuck_<k>/camera_pose``), everything on wall time."""

