"""Scenario files: load, validate, fill defaults, convert units. ROS-free.

A scenario is a YAML mapping. Every key is checked: an unknown or misspelt key is an error
that names the key, where it is, and the file. All values end up in SI units: with
``units.length_scale: s`` (metres per scenario length unit, e.g. 0.001 for the thesis's
millimetres) the goal moments and the gains ``Gamma`` / ``Lambda`` are converted so that
the closed loop is the same trajectory scaled by ``s`` (see ``scale_moments`` /
``scale_gains``); positions, ranges and noise are always given in metres. The target sensors
of ``localization`` are the one exception that may be written in that unit too
(``localization.units: thesis``, see ``parse_localization``).

See ``swarm_sim_pkg/scenarios/*.yaml`` for complete examples.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import yaml

from swarm_agent_pkg.core import connectivity
from swarm_agent_pkg.core.agent import ESTIMATORS, EXCHANGES, TASKS
from swarm_agent_pkg.core.control import CONTROLLERS
from swarm_agent_pkg.core.weights import EDGE_SCHEMES
from swarm_common import strict_yaml
from swarm_common.limits import RANGES
from swarm_sim_pkg.core.scenario_events import EVENT_KEYS, FAULT_KINDS, ROBOT_ID_MAX, Event, _events
from swarm_sim_pkg.core.scenario_localization import (
    LOCALIZATION_UNITS,
    SENSOR_DEFAULTS,
    Localization,
    Team,
    parse_localization,
    parse_targets,
)
from swarm_sim_pkg.core.scenario_values import (
    DEGREES,
    ScenarioError,
    _bool,
    _finite,
    _int,
    _merge,
    _num,
    _ranged,
    _vec5,
    interval,
    scale_gains,
    scale_moments,
)
from swarm_sim_pkg.core.targets import Target

__all__ = [  # the scenario's parts live in scenario_values, scenario_events, scenario_localization
    "DEGREES",
    "EVENT_KEYS",
    "FAULT_KINDS",
    "LOCALIZATION_UNITS",
    "ROBOT_ID_MAX",
    "SCHEMA",
    "SENSOR_DEFAULTS",
    "Event",
    "Localization",
    "Scenario",
    "ScenarioError",
    "Team",
    "initial_poses",
    "installed_dirs",
    "interval",
    "load_scenario",
    "parse_localization",
    "parse_scenario",
    "parse_targets",
    "scale_gains",
    "scale_moments",
]

FloatArray = npt.NDArray[np.float64]

SEED_MAX = 2**31 - 1 - 3
"""The largest seed: the radio, the camera and the target sensor take seed + 1, + 2, + 3, and the
nodes' ROS integer seed parameters stop at 2^31 - 1."""

#: the agents' settings that name one of a list, with the list their consumer accepts
AGENT_CHOICES: dict[str, tuple[str, ...]] = {"estimator": ESTIMATORS, "exchange": EXCHANGES,
                                             "weight_scheme": tuple(EDGE_SCHEMES), "controller": CONTROLLERS}


# ------------------------------------------------------------------ schema and defaults
_INF = math.inf
#: every accepted key with its default (None: required or optional without default)
SCHEMA: dict[str, Any] = {
    "name": None,
    "description": "",
    "duration": None,
    "seed": 1,
    "robot_model": "epuck",
    "units": {"length_scale": 1.0},
    "robots": {
        "count": None,
        "placement": "random",
        "area": [-1.0, 1.0, -1.0, 1.0],
        "min_separation": 0.15,
        "poses": None,
    },
    "arena": {"width": 3.0, "height": 3.0},
    "sim": {"step": 0.02, "odom_rate": 10.0, "ground_truth_rate": 10.0, "point_order": 1,
            "point_damping": 0.0, "point_max_speed": 0.0, "lockstep": True, "clock_every": 0},
    "drift": {"wheel_radius_std": 0.01, "axle_std": 0.02, "slip_std": 0.02},
    "agent": {
        "rate_hz": 2.5,
        "broadcast_hz": 0.0,
        "broadcast_stagger": True,
        "delay_aware": True,
        "estimator": "PI",
        "gamma": 0.02,
        "a0": 0.23,
        "b0": 0.03,
        "weight_scheme": "equal",
        "exchange": "ledger",
        "neighbor_timeout": 2.0,
        "edge_hold": 0.0,
        "controller": "first_order",
        "avoidance": True,
        "safe_dist": 0.2,
        "alpha_wt": 0.5,
        "avoid_radius": 0.07,
        "avoid_predict": True,
        "avoid_hold": 0.15,
        "ref_offset": 0.035,
        "damping": 0.0,
        "zeta_gain": 0.0,
    },
    # the agents' tasks: formation (needs a goal), connectivity (thesis Ch. 4), or both
    "tasks": ["formation"],
    "goal": {"f_star": None, "gamma_diag": None, "lambda_diag": [0.0, 0.0, 0.0, 0.0, 0.0]},
    # the connectivity task (swarm_agent_pkg/core/connectivity.py), SI units: gains auto (every agent
    # designs its own, core/connectivity_auto.py, for swarms of at most n_max (null: the robot count),
    # fast where lambda_max / lambda_2 <= ratio), a set name (fast | thesis | thesis_leaders) or a
    # mapping {gamma, kp, ki, k1, k2, k3[, cap]}; radius (m) of the
    # Gaussian weights (null: radio.range); epsilon the weight at the radius; control_gain (m^2/s)
    # the weight of the maintenance law (4.23) in the command (0: estimate only); leaders: robot ids
    # that move by leader_velocity [vx (m/s), ay (m/s), kx (1/m)]: x' = vx, y' = ay cos(kx x),
    # instead of by the tasks' laws; floor: the true lambda_2 the run must stay above (metrics);
    # tolerance: relative error for "within" in the metrics (time to come within it)
    # lambda_target > 0 makes (4.23)'s weight control_gain x max(0, 1 - lambda2^i / lambda_target)
    "connectivity": {"gains": "auto", "n_max": None, "ratio": 15.0, "radius": None, "epsilon": 0.01,
                     "control_gain": 0.0, "lambda_target": 0.0,
                     "leaders": [],
                     "leader_velocity": [0.0, 0.0, 0.0], "floor": 0.0, "tolerance": 0.05},
    # moving point targets (thesis Ch. 6; the simulator moves them, /sim/targets), SI: a list of
    # {id (default: the index), start [x, y] (m), velocity [vx, vy] (m/s, default 0),
    #  q [qxx, qyy] or [[qxx, qxy], [qxy, qyy]] (m^2/s, the process noise density, default 0)}
    "targets": [],
    # the robots' target sensors (target_sensor_node) and the localization task (agent loc_* parameters,
    # swarm_agent_pkg/core/localization.py): sensors one mapping {kind, a0, a1, a2, alpha, range_max} for
    # every robot or a list of one per robot (f_r(r) = a2 (r - a1)^2 + a0); units si (metres) or thesis (a0,
    # a1, range_max and gain in units.length_scale); rate_hz the sensor rate (sim time); scheme onetime |
    # kalman; cost det | trace; gain Gamma of (6.10); consensus [gamma, kp, ki] (1/s); linearize [x, y] (m)
    # the range-only linearisation point (null: each agent's estimate); blend one weight per target (6.49);
    # metrics: transient (s) left out, tolerance on P_i against the centralized P (relative); teams: null (every
    # robot tracks every target with gain) or a list of {robots: [ids], targets: [ids], gain} splitting them;
    # max_speed: limit of the task's velocity term (m/s, or units.length_scale per s with units thesis)
    "localization": {"units": "si", "sensors": None, "rate_hz": 10.0, "scheme": "onetime", "cost": "det",
                     "gain": None, "consensus": [10.0, 10.0, 10.0], "linearize": None, "blend": None,
                     "transient": 10.0, "tolerance": 0.05, "teams": None, "max_speed": None},
    "radio": {"range": _INF, "loss": 0.0, "latency": 0.0, "jitter": 0.0},
    # the camera: pipeline standin (localizer_node adds noise, dropouts to the ground truth: rate, noise,
    # heading_noise, dropout) or rendered (camera_render_node renders frames of the arena file's markers at
    # rate from a camera height m up, tilted tilt deg, with blur px and image_noise grey levels, and
    # localizer_node finds the markers in them: docs/camera.md)
    "camera": {"rate": 1.0, "noise": 0.02, "heading_noise": 0.05, "dropout": 0.0, "pipeline": "standin",
               "height": 2.0, "tilt": 4.0, "blur": 0.8, "image_noise": 2.0},
    "events": [],
    "metrics": {"settle_threshold": 0.02, "pass_threshold": 0.03},
    # how the runner hosts the agents: K per process (composition; 0 = all in one process,
    # 1 = one process per agent, the ``ros2 run`` shape)
    "runtime": {"agents_per_process": 0},
}
ROBOT_MODELS = ("epuck", "point")
#: camera.pipeline: the stand-in (noise on the ground truth) or rendered frames through the real localizer
CAMERA_PIPELINES = ("standin", "rendered")
GAIN_KEYS = connectivity.GAIN_NAMES
GAIN_SET_NAMES = tuple(connectivity.GAIN_SETS)
@dataclass
class Scenario:
    """A validated scenario in SI units. ``raw`` keeps the merged mapping (for the record)."""

    name: str
    path: str
    duration: float
    seed: int
    robot_model: str
    n_robots: int
    f_star: FloatArray
    gamma_diag: FloatArray
    lambda_diag: FloatArray
    events: list[Event]
    raw: dict[str, Any] = field(repr=False)
    tasks: tuple[str, ...] = ("formation",)
    targets: tuple[Target, ...] = ()
    localization: Localization | None = None
    notes: tuple[str, ...] = ()  # what the loader changed and the user should hear (events dropped ...)

    @property
    def has_formation(self) -> bool:
        """Whether the agents run the formation task (and the run has a goal)."""
        return "formation" in self.tasks

    @property
    def connectivity_radius(self) -> float:
        """The Gaussian weights' radius (m): ``connectivity.radius``, else the radio range."""
        r = self.raw["connectivity"]["radius"]
        return float(self.raw["radio"]["range"] if r is None else r)

    @property
    def clock_every(self) -> int:
        """Publish /clock every n-th step: ``sim.clock_every``, or with 0 (the default) the
        agents' control period in steps when it is a whole number of them (sim time is then
        published no faster than its fastest consumer, the agents' control timers, needs), else 1."""
        sim = self.raw["sim"]
        if int(sim["clock_every"]) > 0:
            return int(sim["clock_every"])
        steps = 1.0 / (float(self.raw["agent"]["rate_hz"]) * float(sim["step"]))
        return max(1, round(steps)) if abs(steps - round(steps)) < 1e-6 else 1

    def section(self, key: str) -> dict[str, Any]:
        """A defaults-filled section (``agent``, ``radio``, ``camera``, ``sim`` ...)."""
        value = self.raw[key]
        if not isinstance(value, dict):
            raise ScenarioError(f"{self.path}: '{key}' is not a mapping")
        return value


def parse_scenario(data: Any, *, path: str = "<scenario>") -> Scenario:
    """Validate a loaded YAML mapping and convert it to SI units.

    Raises:
        ScenarioError: naming the file (``path``) and the offending key.
    """
    if not isinstance(data, dict):
        raise ScenarioError(f"{path}: expected a mapping at the top level, got {type(data).__name__}")
    raw = _merge(SCHEMA, data, "", path)
    for req in ("name", "duration"):
        if raw[req] is None:
            raise ScenarioError(f"{path}: missing key '{req}'")
    duration = _num(path, "duration", raw["duration"], lo=0.0, hi=_INF, inclusive=False)
    _int(path, "seed", raw["seed"], 0, SEED_MAX, " (the radio, camera and target sensor use seed + 1 .. + 3)")
    model = raw["robot_model"]
    if model not in ROBOT_MODELS:
        raise ScenarioError(f"{path}: 'robot_model' must be one of {', '.join(ROBOT_MODELS)}, got {model!r}")
    robots = raw["robots"]
    if robots["placement"] not in ("random", "list"):
        raise ScenarioError(f"{path}: 'robots.placement' must be random or list, got {robots['placement']!r}")
    if robots["placement"] == "list":
        poses = robots["poses"]
        if not isinstance(poses, list) or not poses:
            raise ScenarioError(f"{path}: 'robots.poses' must be a non-empty list of [x, y, theta], got {poses!r}")
        for i, p in enumerate(poses):
            if not isinstance(p, list) or len(p) != 3:
                raise ScenarioError(f"{path}: 'robots.poses[{i}]' must be [x, y, theta], got {p!r}")
            for j, v in enumerate(p):
                _num(path, f"robots.poses[{i}][{j}]", v)
        n = len(poses)
        if robots["count"] is not None and robots["count"] != n:
            raise ScenarioError(f"{path}: 'robots.count' is {robots['count']} but {n} poses are listed")
    else:
        if robots["count"] is None:
            raise ScenarioError(f"{path}: missing key 'robots.count'")
        n = _int(path, "robots.count", robots["count"], 1, 1000)
        area = robots["area"]
        if not isinstance(area, list) or len(area) != 4:
            raise ScenarioError(f"{path}: 'robots.area' must be [xmin, xmax, ymin, ymax], got {area!r}")
        xmin, xmax, ymin, ymax = (_finite(path, f"robots.area[{i}]", v) for i, v in enumerate(area))
        if not (xmin < xmax and ymin < ymax):
            raise ScenarioError(f"{path}: 'robots.area' must be [xmin, xmax, ymin, ymax] with xmin < xmax and "
                                f"ymin < ymax, got {area!r}")
        _num(path, "robots.min_separation", robots["min_separation"], lo=0.0)
    s = _num(path, "units.length_scale", raw["units"]["length_scale"], lo=0.0, inclusive=False)
    tasks = _tasks(path, raw["tasks"])
    _connectivity(path, raw, n, tasks)
    goal = raw["goal"]
    if "formation" not in tasks:  # no formation task: no goal (the fields stay zero and unused)
        for k in ("f_star", "gamma_diag"):
            if goal[k] is not None:
                raise ScenarioError(f"{path}: 'goal.{k}' is given but 'tasks' has no formation")
            goal[k] = [0.0] * 5
    for k in ("f_star", "gamma_diag"):
        if goal[k] is None:
            raise ScenarioError(f"{path}: missing key 'goal.{k}'")
    f_star = scale_moments(_vec5(path, "goal.f_star", goal["f_star"]), s)
    gamma_diag = scale_gains(_vec5(path, "goal.gamma_diag", goal["gamma_diag"]), s)
    lambda_diag = scale_gains(_vec5(path, "goal.lambda_diag", goal["lambda_diag"]), s)
    if np.any(gamma_diag < 0) or np.any(lambda_diag < 0):
        raise ScenarioError(f"{path}: 'goal.gamma_diag' and 'goal.lambda_diag' must be >= 0, got "
                            f"{goal['gamma_diag']!r} and {goal['lambda_diag']!r}")
    agent = raw["agent"]
    for k in [k for k in RANGES if k.startswith("agent.")]:
        agent[k[6:]] = _ranged(path, k, agent[k[6:]])  # a float: ROS declares these DOUBLE (5 -> 5.0)
    for k, allowed in AGENT_CHOICES.items():
        if agent[k] not in allowed:
            raise ScenarioError(f"{path}: 'agent.{k}' must be one of {', '.join(allowed)}, got {agent[k]!r}")
    for k in ("broadcast_stagger", "avoidance", "delay_aware", "avoid_predict"):
        _bool(path, f"agent.{k}", agent[k])
    sim = raw["sim"]
    sim["step"] = _ranged(path, "sim.step", sim["step"])
    for k in ("odom_rate", "ground_truth_rate"):
        _num(path, f"sim.{k}", sim[k], lo=0.0, hi=_INF, inclusive=False)
    _int(path, "sim.point_order", sim["point_order"], 1, 2)
    _num(path, "sim.point_damping", sim["point_damping"], lo=0.0, hi=0.0)  # the core PointModel has none
    _num(path, "sim.point_max_speed", sim["point_max_speed"], lo=0.0)
    for k in ("wheel_radius_std", "axle_std", "slip_std"):
        _num(path, f"drift.{k}", raw["drift"][k], lo=0.0, hi=0.1)  # relative: 10 % is far beyond a real e-puck
    for k in ("width", "height"):
        _num(path, f"arena.{k}", raw["arena"][k], lo=0.07, hi=1e4)  # at least one e-puck across
    for k in ("settle_threshold", "pass_threshold"):
        _num(path, f"metrics.{k}", raw["metrics"][k], lo=0.0, hi=_INF, inclusive=False)
    _bool(path, "sim.lockstep", sim["lockstep"])
    every = sim["clock_every"]
    if isinstance(every, bool) or not isinstance(every, int) or not 0 <= every <= 1000:
        raise ScenarioError(f"{path}: 'sim.clock_every' must be an integer in [0, 1000] (0: the agents' "
                            f"control period), got {every!r}")
    if every == 0:  # /clock once per control period: the simulator publishes at most every 1000th step
        steps = 1.0 / (float(agent["rate_hz"]) * float(sim["step"]))
        if abs(steps - round(steps)) < 1e-6 and round(steps) > 1000:
            raise ScenarioError(f"{path}: 'sim.step' {sim['step']:g} s and 'agent.rate_hz' {agent['rate_hz']:g} Hz "
                                f"make a control period of {round(steps)} steps, and /clock at most every 1000th step: "
                                f"set 'sim.clock_every' in [1, 1000]")
    app = raw["runtime"]["agents_per_process"]
    if isinstance(app, bool) or not isinstance(app, int) or app < 0:
        raise ScenarioError(f"{path}: 'runtime.agents_per_process' must be an integer >= 0 (0: all agents in "
                            f"one process), got {app!r}")
    for sec in ("radio", "camera"):
        for k in [k for k in RANGES if k.startswith(f"{sec}.")]:
            raw[sec][k.split(".")[1]] = _ranged(path, k, raw[sec][k.split(".")[1]])
    if raw["camera"]["pipeline"] not in CAMERA_PIPELINES:
        raise ScenarioError(f"{path}: 'camera.pipeline' must be one of {', '.join(CAMERA_PIPELINES)}, got "
                            f"{raw['camera']['pipeline']!r}")
    notes: list[str] = []
    events = _events(raw["events"], path, s, n, duration, notes)
    targets = parse_targets(path, raw["targets"])
    loc = parse_localization(path, raw, n, tasks, targets, events)
    return Scenario(name=str(raw["name"]), path=path, duration=duration, seed=int(raw["seed"]),
                    robot_model=model, n_robots=n, f_star=f_star, gamma_diag=gamma_diag,
                    lambda_diag=lambda_diag, events=events, raw=raw, tasks=tasks, targets=targets,
                    localization=loc, notes=tuple(notes))


def _tasks(path: str, value: Any) -> tuple[str, ...]:
    if not isinstance(value, list) or not value or len(set(map(str, value))) != len(value):
        raise ScenarioError(f"{path}: 'tasks' must be a non-empty list of distinct tasks ({', '.join(TASKS)}), "
                            f"got {value!r}")
    for i, t in enumerate(value):
        if t not in TASKS:
            raise ScenarioError(f"{path}: 'tasks[{i}]' must be one of {', '.join(TASKS)}, got {t!r}")
    return tuple(str(t) for t in value)


def _connectivity(path: str, raw: dict[str, Any], n: int, tasks: tuple[str, ...]) -> None:
    c = raw["connectivity"]
    g = c["gains"]
    if isinstance(g, dict):
        unknown = sorted(set(g) - set(GAIN_KEYS) - {"cap"})
        if unknown:
            raise ScenarioError(f"{path}: unknown key 'connectivity.gains.{unknown[0]}' "
                                f"(known keys here: {', '.join(GAIN_KEYS)})")
        for k in GAIN_KEYS:
            if k not in g:
                raise ScenarioError(f"{path}: missing key 'connectivity.gains.{k}'")
            _num(path, f"connectivity.gains.{k}", g[k], lo=0.0, inclusive=False)
        if not isinstance(g.get("cap", True), bool):
            raise ScenarioError(f"{path}: 'connectivity.gains.cap' must be true or false, got {g['cap']!r}")
    elif g != "auto" and g not in GAIN_SET_NAMES:
        raise ScenarioError(f"{path}: 'connectivity.gains' must be auto, one of {', '.join(GAIN_SET_NAMES)} or a "
                            f"mapping {{{', '.join(GAIN_KEYS)}}}, got {g!r}")
    if c["n_max"] is not None:
        if isinstance(c["n_max"], bool) or not isinstance(c["n_max"], int) or c["n_max"] < 2:
            raise ScenarioError(f"{path}: 'connectivity.n_max' must be a whole number of robots >= 2, "
                                f"got {c['n_max']!r}")
        if c["n_max"] < n:
            raise ScenarioError(f"{path}: 'connectivity.n_max' is {c['n_max']}, below the scenario's {n} robots")
    _ranged(path, "connectivity.ratio", c["ratio"])
    if c["radius"] is not None:
        _num(path, "connectivity.radius", c["radius"], lo=0.0, inclusive=False)
    elif "connectivity" in tasks and not math.isfinite(float(raw["radio"]["range"])):
        raise ScenarioError(f"{path}: 'connectivity.radius' is needed when the radio range is unlimited")
    _num(path, "connectivity.epsilon", c["epsilon"], lo=0.0, hi=1.0, inclusive=False)
    _num(path, "connectivity.control_gain", c["control_gain"], lo=0.0)
    _num(path, "connectivity.lambda_target", c["lambda_target"], lo=0.0)
    _num(path, "connectivity.floor", c["floor"], lo=0.0)
    _num(path, "connectivity.tolerance", c["tolerance"], lo=0.0, inclusive=False)
    lv = c["leader_velocity"]
    if not isinstance(lv, list) or len(lv) != 3:
        raise ScenarioError(f"{path}: 'connectivity.leader_velocity' must be [vx, ay, kx], got {lv!r}")
    for i, v in enumerate(lv):
        _num(path, f"connectivity.leader_velocity[{i}]", v)
    leaders = c["leaders"]
    if not isinstance(leaders, list):
        raise ScenarioError(f"{path}: 'connectivity.leaders' must be a list of robot ids, got {leaders!r}")
    for i, k in enumerate(leaders):
        if isinstance(k, bool) or not isinstance(k, int) or not 0 <= k < n:
            raise ScenarioError(f"{path}: 'connectivity.leaders[{i}]' must be a robot id in 0..{n - 1}, got {k!r}")


def load_scenario(path: str | Path, search: Sequence[Path] | None = None) -> Scenario:
    """Read and validate a scenario YAML file.

    A file may start from another one with ``base: OTHER``: a path relative to the file's own
    directory (``.yaml`` may be left out), else the name of a scenario in ``search`` (default: the
    scenarios installed with swarm_sim_pkg, ``installed_dirs``), so a copied scenario keeps its
    base. The base is read first, then this file's mappings are laid over it key by key; lists
    and values replace the base's whole (``events`` included). A file with a ``base`` must set its
    own ``name``. A key given twice in one mapping is an error (naming its lines).
    """
    p = Path(path)
    return parse_scenario(_read_with_bases(p, (), search), path=str(p))


def installed_dirs() -> tuple[Path, ...]:
    """Where the installed scenarios are (``share/swarm_sim_pkg/scenarios``), if the package is installed."""
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    except ImportError:  # no ROS index: only files next to the scenario
        return ()
    try:
        return (Path(get_package_share_directory("swarm_sim_pkg")) / "scenarios",)
    except (PackageNotFoundError, ValueError, LookupError):
        return ()


def _find_base(p: Path, ref: str, search: Sequence[Path] | None) -> Path:
    """The file ``base: ref`` of ``p`` names (see ``load_scenario``)."""
    rel = p.parent / ref
    cands = [rel] if rel.suffix in (".yaml", ".yml") else [rel, rel.with_name(rel.name + ".yaml")]
    for c in cands:
        if c.is_file():
            return c.resolve()
    name = Path(ref).name if Path(ref).suffix in (".yaml", ".yml") else Path(ref).name + ".yaml"
    dirs = installed_dirs() if search is None else tuple(search)
    for d in dirs:
        if (d / name).is_file():
            return (d / name).resolve()
    where = f" nor an installed scenario (in {', '.join(map(str, dirs))})" if dirs else ""
    raise ScenarioError(f"{p}: 'base: {ref}': no such scenario file next to it ({cands[-1]}){where}")


def _read_yaml(p: Path) -> Any:
    try:
        text = p.read_text()
    except OSError as exc:
        raise ScenarioError(f"{p}: cannot read scenario file: {exc.strerror}") from exc
    try:
        return strict_yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ScenarioError(f"{p}: not valid YAML: {exc}") from exc


def _read_with_bases(p: Path, chain: tuple[Path, ...], search: Sequence[Path] | None) -> Any:
    data = _read_yaml(p)
    if not isinstance(data, dict):
        return data
    if "base" not in data:
        if chain:  # a base's own keys, checked against its own file name
            _merge(SCHEMA, data, "", str(p))
        return data
    data = dict(data)
    ref = data.pop("base")
    if not isinstance(ref, str) or not ref.strip():
        raise ScenarioError(f"{p}: 'base' must be the file name of another scenario, got {ref!r}")
    if "name" not in data:
        raise ScenarioError(f"{p}: a scenario with a 'base' must set its own 'name'")
    _merge(SCHEMA, data, "", str(p))  # this file's own keys, checked against this file's name
    bp = _find_base(p, ref, search)
    if bp in (*chain, p.resolve()):
        raise ScenarioError(f"{p}: 'base: {ref}' makes a cycle ({' -> '.join(q.name for q in (*chain, p, bp))})")
    base = _read_with_bases(bp, (*chain, p.resolve()), search)
    if not isinstance(base, dict):
        raise ScenarioError(f"{bp}: expected a mapping at the top level, got {type(base).__name__}")
    return _overlay(base, data)


def _overlay(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    out = copy.deepcopy(base)
    for k, v in over.items():
        out[k] = _overlay(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else copy.deepcopy(v)
    return out


def initial_poses(sc: Scenario, rng: np.random.Generator) -> FloatArray:
    """``n x 3`` start poses: the listed ones, or a seeded random placement with min separation."""
    robots = sc.section("robots")
    if robots["placement"] == "list":
        return np.array(robots["poses"], dtype=np.float64)
    xmin, xmax, ymin, ymax = (float(v) for v in robots["area"])
    sep = float(robots["min_separation"])
    poses: list[list[float]] = []
    for _ in range(200000):
        if len(poses) == sc.n_robots:
            break
        x, y = rng.uniform(xmin, xmax), rng.uniform(ymin, ymax)
        if all(math.hypot(x - q[0], y - q[1]) >= sep for q in poses):
            poses.append([x, y, rng.uniform(-math.pi, math.pi)])
    if len(poses) < sc.n_robots:
        raise ScenarioError(
            f"{sc.path}: cannot place {sc.n_robots} robots {sep} m apart in robots.area {robots['area']}"
        )
    return np.array(poses)
