"""The scenario's time-line (``events``): each event checked and converted to SI, robot ids checked
against the robots that exist at its time, events after the run's end dropped with a note. ROS-free."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from swarm_common.limits import RANGES
from swarm_sim_pkg.core.scenario_values import (
    ScenarioError,
    _finite,
    _int,
    _merge,
    _num,
    _vec5,
    scale_gains,
    scale_moments,
)

EVENT_KEYS = {"t", "goal", "robots_off", "robots_on", "radio", "add_robot", "fault", "label"}
FAULT_KINDS = ("drop", "delay", "corrupt")
"""Serial-link faults of the ``fault`` event (``--backend emulated`` only): the device gone for
``duration`` s; replies held ``delay`` s; ``bytes`` garbage bytes glued in front of every reply
(for ``duration`` s, 0 or absent: until the end)."""

@dataclass(frozen=True)
class Event:
    """One time-line entry (sim time ``t``, seconds); exactly one action is set."""

    t: float
    kind: str  # goal | robots_off | robots_on | radio | add_robot | fault
    value: Any
    label: str = ""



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
