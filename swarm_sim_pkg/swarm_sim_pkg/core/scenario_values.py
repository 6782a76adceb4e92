"""Checking one value of a scenario and naming it (ROS-free): the message form of every scenario
error is ``FILE: 'key' must be ..., got VALUE`` (``ScenarioError``), ranges written as intervals
(``interval``); and the unit conversion of the goal (``scale_moments``, ``scale_gains``)."""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np
import numpy.typing as npt

from swarm_common.limits import RANGES

FloatArray = npt.NDArray[np.float64]
_INF = math.inf

#: degree of each moment of phi = [x, y, x^2, xy, y^2]
DEGREES = np.array([1, 1, 2, 2, 2])



class ScenarioError(ValueError):
    """A scenario file that cannot be used; the message names the file and the key."""



def scale_moments(f: object, length_scale: float) -> FloatArray:
    """Moments from scenario length units to metres: degree ``q`` scales by ``s^q``."""
    return np.asarray(f, dtype=np.float64) * length_scale ** DEGREES.astype(np.float64)


def scale_gains(g: object, length_scale: float) -> FloatArray:
    """Diagonal gains (Gamma, Lambda) so that ``p_m(t) = s p_unit(t)``: scales by ``s^(2 - 2q)``.

    For ``s = 1e-3`` this is ``swarm_agent_pkg.core.formation.gains_mm_to_m`` (the e-puck
    Gamma diag(8, 8, 0.01, 0.01, 0.01) in mm becomes diag(8, 8, 1e4, 1e4, 1e4) in m).
    """
    return np.asarray(g, dtype=np.float64) * length_scale ** (2.0 - 2.0 * DEGREES.astype(np.float64))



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



def _bool(path: str, where: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise ScenarioError(f"{path}: '{where}' must be true or false, got {value!r}")
    return value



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
