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

from swarm_agent_pkg.core import connectivity, localization
from swarm_agent_pkg.core.agent import ESTIMATORS, EXCHANGES, TASKS
from swarm_agent_pkg.core.control import CONTROLLERS
from swarm_agent_pkg.core.weights import EDGE_SCHEMES
from swarm_common import strict_yaml
from swarm_common.limits import RANGES
from swarm_sim_pkg.core.targets import Target

__all__ = [
    "SCHEMA",
    "Event",
    "Localization",
    "Scenario",
    "ScenarioError",
    "initial_poses",
    "installed_dirs",
    "load_scenario",
    "parse_localization",
    "parse_scenario",
    "parse_targets",
    "scale_gains",
    "scale_moments",
]

FloatArray = npt.NDArray[np.float64]

#: degree of each moment of phi = [x, y, x^2, xy, y^2]
DEGREES = np.array([1, 1, 2, 2, 2])


class ScenarioError(ValueError):
    """A scenario file that cannot be used; the message names the file and the key."""


SEED_MAX = 2**31 - 1 - 3
"""The largest seed: the radio, the camera and the target sensor take seed + 1, + 2, + 3, and the
nodes' ROS integer seed parameters stop at 2^31 - 1."""

#: the agents' settings that name one of a list, with the list their consumer accepts
AGENT_CHOICES: dict[str, tuple[str, ...]] = {"estimator": ESTIMATORS, "exchange": EXCHANGES,
                                             "weight_scheme": tuple(EDGE_SCHEMES), "controller": CONTROLLERS}


def scale_moments(f: object, length_scale: float) -> FloatArray:
    """Moments from scenario length units to metres: degree ``q`` scales by ``s^q``."""
    return np.asarray(f, dtype=np.float64) * length_scale ** DEGREES.astype(np.float64)


def scale_gains(g: object, length_scale: float) -> FloatArray:
    """Diagonal gains (Gamma, Lambda) so that ``p_m(t) = s p_unit(t)``: scales by ``s^(2 - 2q)``.

    For ``s = 1e-3`` this is ``swarm_agent_pkg.core.formation.gains_mm_to_m`` (the e-puck
    Gamma diag(8, 8, 0.01, 0.01, 0.01) in mm becomes diag(8, 8, 1e4, 1e4, 1e4) in m).
    """
    return np.asarray(g, dtype=np.float64) * length_scale ** (2.0 - 2.0 * DEGREES.astype(np.float64))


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
        "ref_offset": 0.035,
        "damping": 0.0,
        "zeta_gain": 0.0,
    },
    # the agents' tasks: formation (needs a goal), connectivity (thesis Ch. 4), or both
    "tasks": ["formation"],
    "goal": {"f_star": None, "gamma_diag": None, "lambda_diag": [0.0, 0.0, 0.0, 0.0, 0.0]},
    # the connectivity task (swarm_agent_pkg/core/connectivity.py), SI units: gains a set name
    # (fast | thesis | thesis_leaders) or a mapping {gamma, kp, ki, k1, k2, k3[, cap]}; radius (m) of the
    # Gaussian weights (null: radio.range); epsilon the weight at the radius; control_gain (m^2/s)
    # the weight of the maintenance law (4.23) in the command (0: estimate only); leaders: robot ids
    # that move by leader_velocity [vx (m/s), ay (m/s), kx (1/m)]: x' = vx, y' = ay cos(kx x),
    # instead of by the tasks' laws; floor: the true lambda_2 the run must stay above (metrics);
    # tolerance: relative error for "within" in the metrics (time to come within it)
    # lambda_target > 0 makes (4.23)'s weight control_gain x max(0, 1 - lambda2^i / lambda_target)
    "connectivity": {"gains": "fast", "radius": None, "epsilon": 0.01, "control_gain": 0.0, "lambda_target": 0.0,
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
    "camera": {"rate": 1.0, "noise": 0.02, "heading_noise": 0.05, "dropout": 0.0},
    "events": [],
    "metrics": {"settle_threshold": 0.02, "pass_threshold": 0.03},
    # how the runner hosts the agents: K per process (composition; 0 = all in one process,
    # 1 = one process per agent, the ``ros2 run`` shape)
    "runtime": {"agents_per_process": 0},
}
EVENT_KEYS = {"t", "goal", "robots_off", "robots_on", "radio", "add_robot", "fault", "label"}
FAULT_KINDS = ("drop", "delay", "corrupt")
"""Serial-link faults of the ``fault`` event (``--backend emulated`` only): the device gone for
``duration`` s; replies held ``delay`` s; ``bytes`` garbage bytes glued in front of every reply
(for ``duration`` s, 0 or absent: until the end)."""
ROBOT_MODELS = ("epuck", "point")
GAIN_KEYS = connectivity.GAIN_NAMES
GAIN_SET_NAMES = tuple(connectivity.GAIN_SETS)
LOCALIZATION_UNITS = ("si", "thesis")
SENSOR_DEFAULTS: dict[str, Any] = {"kind": "range_bearing", "a0": None, "a1": None, "a2": None, "alpha": 5.0,
                                   "range_max": _INF}
"""A sensor mapping's keys: a0, a1, a2 are required; alpha (the bearing variance factor) is the thesis's 5."""


@dataclass(frozen=True)
class Event:
    """One time-line entry (sim time ``t``, seconds); exactly one action is set."""

    t: float
    kind: str  # goal | robots_off | robots_on | radio | add_robot | fault
    value: Any
    label: str = ""


@dataclass(frozen=True)
class Team:
    """Robots that track the same targets with one gain (``localization.teams``; SI)."""

    robots: tuple[int, ...]
    targets: tuple[int, ...]
    gain: float


@dataclass(frozen=True)
class Localization:
    """The ``localization`` section in SI units (``parse_localization``).

    Attributes:
        sensors: the sensor models (SI): one for every robot (``uniform``) or one per robot ``0..n-1``.
        uniform: whether one model serves every robot (robots added during the run included).
        rate_hz: the sensor rate (sim time); ``sample_dt`` is its period.
        scheme, cost, gain: the fusion scheme, the cost of the gradient law (6.10) and its gain (SI).
        consensus: ``(gamma, kp, ki)`` (1/s) of the PI consensus (6.21-6.22).
        linearize: the range-only linearisation point (m), or None (each agent's own estimate).
        blend: one weight per target (6.49), summing to 1, or None (equal).
        transient, tolerance: the metrics leave the first ``transient`` s out and count ``P_i``
            within ``tolerance`` (relative) of the centralized ``P``.
        teams: None (one team: every robot tracks every target with ``gain``) or teams that
            split the robots: each tracks its ``targets`` with its own ``gain`` (SI) and fuses
            over its own members (``n`` = its size); e.g. static against mobile sensors in one run.
        max_speed: the limit of the task's velocity term (m/s; inf: none).
    """

    sensors: tuple[localization.SensorModel, ...]
    uniform: bool
    rate_hz: float
    scheme: str
    cost: str
    gain: float
    consensus: tuple[float, float, float]
    linearize: tuple[float, float] | None
    blend: tuple[float, ...] | None
    transient: float = 10.0
    tolerance: float = 0.05
    teams: tuple[Team, ...] | None = None
    max_speed: float = math.inf

    def team_of(self, k: int, n: int, targets: Sequence[int]) -> Team:
        """Robot ``k``'s team (the whole swarm of ``n`` robots without ``teams``)."""
        if self.teams is None:
            return Team(robots=tuple(range(n)), targets=tuple(targets), gain=self.gain)
        for team in self.teams:
            if k in team.robots:
                return team
        raise ScenarioError(f"'localization.teams': robot {k} is in no team")

    @property
    def sample_dt(self) -> float:
        return 1.0 / self.rate_hz

    def sensor(self, k: int) -> localization.SensorModel:
        """Robot ``k``'s sensor model.

        Raises:
            ScenarioError: a per-robot list without robot ``k``.
        """
        if self.uniform:
            return self.sensors[0]
        if not 0 <= k < len(self.sensors):
            raise ScenarioError(f"'localization.sensors': no sensor for robot {k} (the list has {len(self.sensors)})")
        return self.sensors[k]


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


def _merge(defaults: Any, given: Any, where: str, path: str) -> Any:
    if isinstance(defaults, dict):
        if given is None:
            given = {}
        if not isinstance(given, dict):
            raise ScenarioError(f"{path}: '{where}' must be a mapping, got {given!r}")
        unknown = sorted(set(given) - set(defaults))
        if unknown == ["base"] and not where:
            raise ScenarioError(f"{path}: 'base' is only understood in a scenario file (load_scenario)")
        if unknown:
            known = ", ".join(sorted(defaults))
            raise ScenarioError(
                f"{path}: unknown key '{_join(where, unknown[0])}' (known keys here: {known})"
            )
        return {k: _merge(v, given.get(k), _join(where, k), path) for k, v in defaults.items()}
    return copy.deepcopy(defaults) if given is None else given


def _join(where: str, key: str) -> str:
    return f"{where}.{key}" if where else key


def _num(
    path: str, where: str, value: Any, *, lo: float = -_INF, hi: float = _INF, inclusive: bool = True
) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f"{path}: '{where}' must be a number, got {value!r}")
    v = float(value)
    ok = (lo <= v <= hi) if inclusive else (lo < v < hi)
    if math.isnan(v) or not ok:
        raise ScenarioError(f"{path}: '{where}' must be a number in {interval(lo, hi, inclusive)}, got {value!r}")
    return v


def interval(lo: float, hi: float, inclusive: bool = True) -> str:
    """``[lo, hi]`` (``inclusive``) or ``(lo, hi)``: the form of every range in the messages."""
    return f"{'[' if inclusive else '('}{lo:g}, {hi:g}{']' if inclusive else ')'}"


def _ranged(path: str, key: str, value: Any) -> float:
    """A value its node declares with the range ``limits.RANGES[key]`` (both ends allowed)."""
    lo, hi = RANGES[key]
    return _num(path, key, value, lo=lo, hi=hi)


def _int(path: str, where: str, value: Any, lo: int, hi: int, what: str = "") -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ScenarioError(f"{path}: '{where}' must be an integer in [{lo}, {hi}]{what}, got {value!r}")
    return value


def _vec5(path: str, where: str, value: Any) -> FloatArray:
    if not isinstance(value, (list, tuple)) or len(value) != 5:
        raise ScenarioError(f"{path}: '{where}' must be a list of 5 numbers, got {value!r}")
    return np.array([_num(path, f"{where}[{i}]", v) for i, v in enumerate(value)])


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
    for k in ("broadcast_stagger", "avoidance"):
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
    notes: list[str] = []
    events = _events(raw["events"], path, s, n, duration, notes)
    targets = parse_targets(path, raw["targets"])
    loc = parse_localization(path, raw, n, tasks, targets, events)
    return Scenario(name=str(raw["name"]), path=path, duration=duration, seed=int(raw["seed"]),
                    robot_model=model, n_robots=n, f_star=f_star, gamma_diag=gamma_diag,
                    lambda_diag=lambda_diag, events=events, raw=raw, tasks=tasks, targets=targets,
                    localization=loc, notes=tuple(notes))


def _bool(path: str, where: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise ScenarioError(f"{path}: '{where}' must be true or false, got {value!r}")
    return value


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
    elif g not in GAIN_SET_NAMES:
        raise ScenarioError(f"{path}: 'connectivity.gains' must be one of {', '.join(GAIN_SET_NAMES)} or a mapping "
                            f"{{{', '.join(GAIN_KEYS)}}}, got {g!r}")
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


def _finite(path: str, where: str, value: Any, *, lo: float = -_INF, positive: bool = False) -> float:
    v = _num(path, where, value, lo=lo)
    if not math.isfinite(v) or (positive and not v > 0.0):
        raise ScenarioError(f"{path}: '{where}' must be a finite number {'> 0' if positive else f'>= {lo}'}, "
                            f"got {value!r}")
    return v


def _pair(path: str, where: str, value: Any, what: str = "[x, y]") -> tuple[float, float]:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise ScenarioError(f"{path}: '{where}' must be {what}, got {value!r}")
    return _finite(path, f"{where}[0]", value[0]), _finite(path, f"{where}[1]", value[1])


def _process_noise(path: str, where: str, value: Any) -> tuple[tuple[float, float], tuple[float, float]]:
    """``[qxx, qyy]`` (diagonal) or ``[[qxx, qxy], [qxy, qyy]]`` (symmetric, positive semi-definite)."""
    if isinstance(value, (list, tuple)) and len(value) == 2 and all(isinstance(r, (list, tuple)) for r in value):
        rows = [_pair(path, f"{where}[{i}]", r, "a row [a, b] of a 2 x 2 matrix") for i, r in enumerate(value)]
        q = np.array(rows)
        if abs(q[0, 1] - q[1, 0]) > 1e-12 * (1.0 + float(np.abs(q).max())):
            raise ScenarioError(f"{path}: '{where}' must be symmetric, got {value!r}")
        if q[0, 0] < 0 or q[1, 1] < 0 or float(np.linalg.eigvalsh(0.5 * (q + q.T)).min()) < -1e-12 * (
                1.0 + float(np.abs(q).max())):
            raise ScenarioError(f"{path}: '{where}' must be positive semi-definite, got {value!r}")
        return (rows[0][0], 0.5 * (rows[0][1] + rows[1][0])), (0.5 * (rows[0][1] + rows[1][0]), rows[1][1])
    if isinstance(value, (list, tuple)) and len(value) == 2:
        qxx, qyy = (_finite(path, f"{where}[{i}]", v, lo=0.0) for i, v in enumerate(value))
        return (qxx, 0.0), (0.0, qyy)
    raise ScenarioError(f"{path}: '{where}' must be [qxx, qyy] or [[qxx, qxy], [qxy, qyy]] (m^2/s), got {value!r}")


def parse_targets(path: str, items: Any) -> tuple[Target, ...]:
    """The ``targets`` list (SI): each ``{id, start, velocity, q}``; ids default to the index and are distinct.

    Raises:
        ScenarioError: naming the key (``targets[i].start`` ...).
    """
    if not isinstance(items, list):
        raise ScenarioError(f"{path}: 'targets' must be a list of {{id, start, velocity, q}}, got {items!r}")
    out: list[Target] = []
    seen: dict[int, int] = {}
    for i, item in enumerate(items):
        where = f"targets[{i}]"
        t = _merge({"id": None, "start": None, "velocity": [0.0, 0.0], "q": [0.0, 0.0]}, item, where, path)
        tid = i if t["id"] is None else t["id"]
        if isinstance(tid, bool) or not isinstance(tid, int) or not 0 <= tid < 2**32:
            raise ScenarioError(f"{path}: '{where}.id' must be an integer in [0, 2^32), got {tid!r}")
        if tid in seen:
            raise ScenarioError(f"{path}: '{where}.id' {tid} is already the id of targets[{seen[tid]}]")
        seen[tid] = i
        if t["start"] is None:
            raise ScenarioError(f"{path}: missing key '{where}.start'")
        out.append(Target(id=tid, start=_pair(path, f"{where}.start", t["start"]),
                          velocity=_pair(path, f"{where}.velocity", t["velocity"], "[vx, vy] (m/s)"),
                          q=_process_noise(path, f"{where}.q", t["q"])))
    return tuple(out)


def _sensor(path: str, where: str, item: Any, scale: float | None) -> localization.SensorModel:
    m = _merge(SENSOR_DEFAULTS, item, where, path)
    if m["kind"] not in localization.MODEL_KINDS:
        raise ScenarioError(f"{path}: '{where}.kind' must be one of {', '.join(localization.MODEL_KINDS)}, "
                            f"got {m['kind']!r}")
    for k in ("a0", "a1", "a2"):
        if m[k] is None:
            raise ScenarioError(f"{path}: missing key '{where}.{k}' (f_r(r) = a2 (r - a1)^2 + a0)")
    a0 = _finite(path, f"{where}.a0", m["a0"], positive=True)
    a1 = _finite(path, f"{where}.a1", m["a1"], lo=0.0)
    a2 = _finite(path, f"{where}.a2", m["a2"], lo=0.0)
    alpha = _finite(path, f"{where}.alpha", m["alpha"], positive=True)
    rmax = _INF if m["range_max"] is None else _num(path, f"{where}.range_max", m["range_max"], lo=0.0)
    if not rmax > 0.0:
        raise ScenarioError(f"{path}: '{where}.range_max' must be > 0 (m; .inf or null: unlimited), "
                            f"got {m['range_max']!r}")
    model = localization.SensorModel(m["kind"], a0, a1, a2, alpha, rmax)
    return model if scale is None else model.scaled(scale)


def parse_localization(path: str, raw: dict[str, Any], n: int, tasks: tuple[str, ...],
                       targets: tuple[Target, ...], events: list[Event]) -> Localization | None:
    """The ``localization`` section (SI), or None for a scenario without targets.

    It is needed (and ``localization.sensors`` required) when the scenario has ``targets`` (the
    sensor stand-in measures them) and when ``tasks`` has ``localization`` (which needs targets).
    ``sensors`` is one mapping for every robot (robots added by events too) or a list of one per
    robot ``0 .. n-1`` (then no ``add_robot`` events). With ``units: thesis`` the sensors' lengths
    (``a0`` in length^2, ``a1``, ``range_max``) and ``gain`` are in ``units.length_scale``: the
    models are ``SensorModel.scaled(s)`` and the gain scales by ``s^-2`` for ``cost: det`` (``J = det P``
    is a length^4, its gradient a length^3) and stays for ``trace`` (a length^2), so that the
    trajectories are the thesis's scaled by ``s``. Targets, ``linearize`` and ``Q`` stay in metres.
    ``rate_hz`` must divide ``sim.ground_truth_rate``: readings are taken at ground-truth instants.

    Raises:
        ScenarioError: naming the key.
    """
    c = raw["localization"]
    if "localization" in tasks and not targets:
        raise ScenarioError(f"{path}: 'tasks' has localization but 'targets' lists none")
    if not targets:
        if c["sensors"] is not None:
            raise ScenarioError(f"{path}: 'localization.sensors' is given but 'targets' lists none")
        return None
    if c["units"] not in LOCALIZATION_UNITS:
        raise ScenarioError(f"{path}: 'localization.units' must be one of {', '.join(LOCALIZATION_UNITS)}, "
                            f"got {c['units']!r}")
    s = float(raw["units"]["length_scale"])
    scale = s if c["units"] == "thesis" else None
    sensors = c["sensors"]
    if sensors is None:
        raise ScenarioError(f"{path}: missing key 'localization.sensors' (the scenario has targets)")
    if isinstance(sensors, list):
        if len(sensors) != n:
            raise ScenarioError(f"{path}: 'localization.sensors' lists {len(sensors)} sensors for {n} robots "
                                f"(one per robot, or one mapping for all)")
        added = [e for e in events if e.kind == "add_robot"]
        if added:
            raise ScenarioError(f"{path}: 'localization.sensors' is a list (one per robot) but the events add "
                                f"robot {added[0].value['id']}: give one mapping for all robots")
        models = tuple(_sensor(path, f"localization.sensors[{i}]", v, scale) for i, v in enumerate(sensors))
        uniform = False
    elif isinstance(sensors, dict):
        models, uniform = (_sensor(path, "localization.sensors", sensors, scale),), True
    else:
        raise ScenarioError(f"{path}: 'localization.sensors' must be a mapping {{kind, a0, a1, a2, alpha, "
                            f"range_max}} or a list of them (one per robot), got {sensors!r}")
    rate = _ranged(path, "localization.rate_hz", c["rate_hz"])
    gt_rate = _num(path, "sim.ground_truth_rate", raw["sim"]["ground_truth_rate"], lo=0.0, inclusive=False)
    ratio = gt_rate / rate
    if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-6:
        raise ScenarioError(f"{path}: 'localization.rate_hz' ({rate:g}) must divide 'sim.ground_truth_rate' "
                            f"({gt_rate:g}): the sensors read the ground truth at its instants")
    if c["scheme"] not in localization.SCHEMES:
        raise ScenarioError(f"{path}: 'localization.scheme' must be one of {', '.join(localization.SCHEMES)}, "
                            f"got {c['scheme']!r}")
    if c["cost"] not in localization.COSTS:
        raise ScenarioError(f"{path}: 'localization.cost' must be one of {', '.join(localization.COSTS)}, "
                            f"got {c['cost']!r}")
    if c["gain"] is None and "localization" in tasks and c["teams"] is None:
        raise ScenarioError(f"{path}: missing key 'localization.gain' (Gamma of the gradient law; 0: static sensors)")
    gain = 0.0 if c["gain"] is None else _finite(path, "localization.gain", c["gain"], lo=0.0)
    if scale is not None and c["cost"] == "det":
        gain /= scale * scale
    cons = c["consensus"]
    if not isinstance(cons, list) or len(cons) != 3:
        raise ScenarioError(f"{path}: 'localization.consensus' must be [gamma, kp, ki] (1/s), got {cons!r}")
    gamma = _finite(path, "localization.consensus[0]", cons[0], lo=0.0)
    kp = _finite(path, "localization.consensus[1]", cons[1], positive=True)
    ki = _finite(path, "localization.consensus[2]", cons[2], positive=True)
    lin = None if c["linearize"] is None else _pair(path, "localization.linearize", c["linearize"], "[x, y] (m)")
    blend = c["blend"]
    weights: tuple[float, ...] | None = None
    if blend is not None:
        if not isinstance(blend, list) or len(blend) != len(targets):
            raise ScenarioError(f"{path}: 'localization.blend' must list one weight per target ({len(targets)}), "
                                f"got {blend!r}")
        w = [_finite(path, f"localization.blend[{i}]", v, positive=True) for i, v in enumerate(blend)]
        if abs(sum(w) - 1.0) > 1e-6:
            raise ScenarioError(f"{path}: 'localization.blend' must sum to 1, got {blend!r} (sum {sum(w):g})")
        weights = tuple(v / sum(w) for v in w)
    transient = _num(path, "localization.transient", c["transient"], lo=0.0)
    tolerance = _num(path, "localization.tolerance", c["tolerance"], lo=0.0, hi=1.0, inclusive=False)
    teams = _teams(path, c["teams"], n, [t.id for t in targets], events,
                   1.0 / (scale * scale) if scale is not None and c["cost"] == "det" else 1.0)
    if teams is not None and weights is not None:
        raise ScenarioError(f"{path}: 'localization.blend' and 'localization.teams' do not go together "
                            f"(blend weighs every target of one team)")
    vmax = math.inf if c["max_speed"] is None else _num(path, "localization.max_speed", c["max_speed"], lo=0.0,
                                                          inclusive=False) * (scale if scale is not None else 1.0)
    return Localization(sensors=models, uniform=uniform, rate_hz=rate, scheme=str(c["scheme"]), cost=str(c["cost"]),
                        gain=gain, consensus=(gamma, kp, ki), linearize=lin, blend=weights, transient=transient,
                        tolerance=tolerance, teams=teams, max_speed=vmax)


def _teams(path: str, value: Any, n: int, target_ids: list[int], events: list[Event],
           gain_scale: float) -> tuple[Team, ...] | None:
    """``localization.teams``: every robot ``0 .. n-1`` in exactly one team, known targets, gains >= 0."""
    if value is None:
        return None
    if not isinstance(value, list) or not value:
        raise ScenarioError(f"{path}: 'localization.teams' must be a list of {{robots, targets, gain}}, got {value!r}")
    added = [e for e in events if e.kind == "add_robot"]
    if added:
        raise ScenarioError(f"{path}: 'localization.teams' splits robots 0..{n - 1} but the events add robot "
                            f"{added[0].value['id']}")
    seen: dict[int, int] = {}
    out = []
    for i, team in enumerate(value):
        where = f"localization.teams[{i}]"
        if not isinstance(team, dict) or set(team) != {"robots", "targets", "gain"}:
            raise ScenarioError(f"{path}: '{where}' must be a mapping with exactly robots, targets, gain, got {team!r}")
        ids = []
        for key, known in (("robots", list(range(n))), ("targets", target_ids)):
            v = team[key]
            if not isinstance(v, list) or not v or any(isinstance(x, bool) or not isinstance(x, int) for x in v):
                raise ScenarioError(f"{path}: '{where}.{key}' must be a non-empty list of ids, got {v!r}")
            bad = [x for x in v if x not in known]
            if bad or len(set(v)) != len(v):
                raise ScenarioError(f"{path}: '{where}.{key}': {bad[0] if bad else 'a repeated id'} is not one of "
                                    f"{known}" if bad else f"{path}: '{where}.{key}' repeats an id: {v!r}")
            ids.append(tuple(int(x) for x in v))
        for k in ids[0]:
            if k in seen:
                raise ScenarioError(f"{path}: '{where}.robots': robot {k} is already in teams[{seen[k]}]")
            seen[k] = i
        gain = _finite(path, f"{where}.gain", team["gain"], lo=0.0) * gain_scale
        out.append(Team(robots=ids[0], targets=ids[1], gain=gain))
    missing = [k for k in range(n) if k not in seen]
    if missing:
        raise ScenarioError(f"{path}: 'localization.teams': robot {missing[0]} is in no team")
    return tuple(out)


ROBOT_ID_MAX = 9999
"""The largest robot id (the bridge node's range; namespaces /epuck_0 .. /epuck_9999)."""


def _events(items: Any, path: str, s: float, n: int, duration: float, notes: list[str]) -> list[Event]:
    """The time-line, sorted by ``t``; events after ``duration`` are dropped with a note (a
    shortened copy of a scenario keeps its events), robot ids are checked against the robots
    that exist at the event (``0 .. n-1`` and those added before)."""
    if not isinstance(items, list):
        raise ScenarioError(f"{path}: 'events' must be a list, got {items!r}")
    out: list[Event] = []
    where_of: dict[int, str] = {}
    for i, ev in enumerate(items):
        where = f"events[{i}]"
        if not isinstance(ev, dict):
            raise ScenarioError(f"{path}: '{where}' must be a mapping, got {ev!r}")
        unknown = sorted(set(ev) - EVENT_KEYS)
        if unknown:
            known = ", ".join(sorted(EVENT_KEYS))
            raise ScenarioError(f"{path}: unknown key '{where}.{unknown[0]}' (known keys here: {known})")
        if "t" not in ev:
            raise ScenarioError(f"{path}: missing key '{where}.t'")
        t = _num(path, f"{where}.t", ev["t"], lo=0.0)
        if t > duration:
            notes.append(f"{where} (t = {t:g} s) is after the end of the run ({duration:g} s): dropped")
            continue
        actions = [k for k in ev if k not in ("t", "label")]
        if len(actions) != 1:
            raise ScenarioError(f"{path}: '{where}' needs exactly one action, got {actions}")
        kind = actions[0]
        value = ev[kind]
        if kind == "goal":
            merged = _merge(
                {"f_star": None, "gamma_diag": None, "lambda_diag": None}, value, f"{where}.goal", path
            )
            if merged["f_star"] is None:
                raise ScenarioError(f"{path}: missing key '{where}.goal.f_star'")
            value = {"f_star": scale_moments(_vec5(path, f"{where}.goal.f_star", merged["f_star"]), s)}
            for k in ("gamma_diag", "lambda_diag"):
                if merged[k] is not None:
                    value[k] = scale_gains(_vec5(path, f"{where}.goal.{k}", merged[k]), s)
                    if np.any(value[k] < 0):
                        raise ScenarioError(f"{path}: '{where}.goal.{k}' must be >= 0, got {merged[k]!r}")
        elif kind in ("robots_off", "robots_on"):
            if not isinstance(value, list) or not value or not all(
                    isinstance(k, int) and not isinstance(k, bool) for k in value):
                raise ScenarioError(f"{path}: '{where}.{kind}' must be a non-empty list of robot ids, got {value!r}")
        elif kind == "radio":
            value = _merge({"range": None, "loss": None, "latency": None, "jitter": None}, value,
                           f"{where}.radio", path)
            for k in ("range", "loss", "latency", "jitter"):
                if value[k] is not None:
                    value[k] = _num(path, f"{where}.radio.{k}", value[k], lo=RANGES[f"radio.{k}"][0],
                                    hi=RANGES[f"radio.{k}"][1])
            if all(v is None for v in value.values()):
                raise ScenarioError(f"{path}: '{where}.radio' must set at least one of range, loss, latency, jitter")
        elif kind == "add_robot":
            value = _merge({"id": None, "pose": None}, value, f"{where}.add_robot", path)
            pose = value["pose"]
            _int(path, f"{where}.add_robot.id", value["id"], 0, ROBOT_ID_MAX)
            if not isinstance(pose, list) or len(pose) != 3:
                raise ScenarioError(f"{path}: '{where}.add_robot.pose' must be [x, y, theta], got {pose!r}")
            value["pose"] = [_finite(path, f"{where}.add_robot.pose[{i}]", v) for i, v in enumerate(pose)]
        elif kind == "fault":
            value = _merge({"robot": None, "kind": None, "duration": None, "delay": None, "bytes": None}, value,
                           f"{where}.fault", path)
            _int(path, f"{where}.fault.robot", value["robot"], 0, ROBOT_ID_MAX)
            if value["kind"] not in FAULT_KINDS:
                raise ScenarioError(f"{path}: '{where}.fault.kind' must be one of {', '.join(FAULT_KINDS)}, "
                                    f"got {value['kind']!r}")
            need = {"drop": "duration", "delay": "delay", "corrupt": "bytes"}[value["kind"]]
            if value[need] is None:
                raise ScenarioError(f"{path}: missing key '{where}.fault.{need}' (needed by kind {value['kind']})")
            for k in ("duration", "delay"):
                if value[k] is not None:
                    _finite(path, f"{where}.fault.{k}", value[k], lo=0.0)
            if value["bytes"] is not None:
                _int(path, f"{where}.fault.bytes", value["bytes"], 0, 10**6)
        where_of[len(out)] = where
        out.append(Event(t=t, kind=kind, value=value, label=str(ev.get("label", ""))))
    order = sorted(range(len(out)), key=lambda i: out[i].t)  # stable: same-t events keep the file's order
    robots = set(range(n))
    for i in order:  # robot ids against the robots that exist then
        ev, where = out[i], where_of[i]
        if ev.kind == "add_robot":
            new = int(ev.value["id"])
            if new in robots:
                raise ScenarioError(f"{path}: '{where}.add_robot.id' {new} is already a robot at t = {ev.t:g} s "
                                    f"(robots {_ids(robots)})")
            robots.add(new)
        ids = ev.value if ev.kind in ("robots_off", "robots_on") else [ev.value["robot"]] if ev.kind == "fault" else []
        key = f"{where}.{ev.kind}" + (".robot" if ev.kind == "fault" else "")
        for k in ids:
            if k not in robots:
                raise ScenarioError(f"{path}: '{key}' names robot {k}, which does not exist at t = {ev.t:g} s "
                                    f"(robots {_ids(robots)})")
    return [out[i] for i in order]


def _ids(ids: set[int]) -> str:
    """Robot ids as ranges: ``0-7, 12``."""
    out: list[str] = []
    for k in sorted(ids):
        if out and out[-1].split("-")[-1] == str(k - 1):
            out[-1] = f"{out[-1].split('-')[0]}-{k}"
        else:
            out.append(str(k))
    return ", ".join(out)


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
