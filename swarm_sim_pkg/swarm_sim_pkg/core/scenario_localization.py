"""The scenario's moving targets and the localization task (``targets``, ``localization``): checked,
in SI (or the thesis's unit with ``localization.units: thesis``). ROS-free."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from swarm_agent_pkg.core import localization
from swarm_sim_pkg.core.scenario_events import Event
from swarm_sim_pkg.core.scenario_values import (
    ScenarioError,
    _finite,
    _merge,
    _num,
    _pair,
    _process_noise,
    _ranged,
)
from swarm_sim_pkg.core.targets import Target

_INF = math.inf

LOCALIZATION_UNITS = ("si", "thesis")
SENSOR_DEFAULTS: dict[str, Any] = {"kind": "range_bearing", "a0": None, "a1": None, "a2": None, "alpha": 5.0,
                                   "range_max": _INF}
"""A sensor mapping's keys: a0, a1, a2 are required; alpha (the bearing variance factor) is the thesis's 5."""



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
