"""The arena file: which ArUco markers lie on the floor where, and which marks which robot. ROS-free.

```yaml
dictionary: DICT_4X4_50          # an OpenCV predefined dictionary
floor_markers:                   # id: centre in the world frame (m), side (m); lies flat, top edge toward +y
  40: {x: -0.8, y: -0.6, size: 0.10}
robots:                          # marker id: the robot it marks; centre on the robot's centre,
  10: {robot_id: 0, size: 0.05, height: 0.052}   # top edge toward the robot's front (+x of base_link)
```

``size`` is the side of the marker's black square (what OpenCV's ``generateImageMarker`` draws
edge to edge), not of the paper around it. Corner order is OpenCV's (top-left, top-right,
bottom-right, bottom-left as printed): :meth:`MarkerArena.floor_corners` and
:meth:`RobotMarker.corners_local` give them in the world and in the robot's frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from swarm_common import strict_yaml
from swarm_common.validate import CoreValueError

__all__ = ["DICTIONARIES", "FloorMarker", "MarkerArena", "RobotMarker", "load_arena"]

FloatArray = npt.NDArray[np.float64]

#: OpenCV's predefined ArUco dictionaries by name (``DICT_4X4_50`` ...; AprilTag ones included)
DICTIONARIES: dict[str, int] = {name: int(getattr(cv2.aruco, name)) for name in dir(cv2.aruco)
                                if name.startswith("DICT_") and isinstance(getattr(cv2.aruco, name), int)}
_EXAMPLES = ["DICT_4X4_50", "DICT_5X5_100", "DICT_6X6_250"]
#: corner offsets of a unit square in its own (right, up) axes, OpenCV's order TL, TR, BR, BL
_UNIT = np.array([[-0.5, 0.5], [0.5, 0.5], [0.5, -0.5], [-0.5, -0.5]])


@dataclass(frozen=True)
class FloorMarker:
    """A marker lying flat on the floor, top edge toward +y: centre ``(x, y)`` (m), side ``size`` (m)."""

    marker_id: int
    x: float
    y: float
    size: float

    def corners(self) -> FloatArray:
        """``4 x 3`` world corners (z = 0), OpenCV's order."""
        xy = np.array([self.x, self.y]) + self.size * _UNIT  # right = +x, up = +y
        return np.column_stack([xy, np.zeros(4)])


@dataclass(frozen=True)
class RobotMarker:
    """The marker on a robot's top: side ``size`` (m), ``height`` above the floor (m), centred on the
    robot, top edge toward the robot's front (+x of base_link)."""

    marker_id: int
    robot_id: int
    size: float
    height: float

    def corners_local(self) -> FloatArray:
        """``4 x 2`` corners in the robot's frame (x forward, y left), OpenCV's order: the marker's
        up is +x and its right is -y."""
        right, up = _UNIT[:, 0], _UNIT[:, 1]
        return self.size * np.column_stack([up, -right])

    def corners_world(self, x: float, y: float, yaw: float) -> FloatArray:
        """``4 x 3`` world corners for the robot at ``(x, y, yaw)``."""
        c, s = math.cos(yaw), math.sin(yaw)
        loc = self.corners_local()
        xy = np.column_stack([x + c * loc[:, 0] - s * loc[:, 1], y + s * loc[:, 0] + c * loc[:, 1]])
        return np.column_stack([xy, np.full(4, self.height)])


@dataclass(frozen=True)
class MarkerArena:
    """The arena file (module docstring)."""

    dictionary: str
    floor: dict[int, FloorMarker]
    robots: dict[int, RobotMarker]
    source: str = "<arena>"

    @property
    def dictionary_id(self) -> int:
        return DICTIONARIES[self.dictionary]

    def aruco_dictionary(self) -> cv2.aruco.Dictionary:
        return cv2.aruco.getPredefinedDictionary(self.dictionary_id)

    def robot_marker(self, robot_id: int) -> RobotMarker | None:
        for m in self.robots.values():
            if m.robot_id == robot_id:
                return m
        return None

    def as_dict(self) -> dict[str, Any]:
        return {"dictionary": self.dictionary,
                "floor_markers": {k: {"x": m.x, "y": m.y, "size": m.size} for k, m in self.floor.items()},
                "robots": {k: {"robot_id": m.robot_id, "size": m.size, "height": m.height}
                           for k, m in self.robots.items()}}


def _number(where: str, key: str, value: object, *, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise CoreValueError(f"{where}: {key}: expected a number, got {value!r}")
    if positive and not value > 0:
        raise CoreValueError(f"{where}: {key}: expected a value > 0 (m), got {value!r}")
    return float(value)


def _entries(where: str, doc: dict[str, Any], key: str, fields: tuple[str, ...],
             max_id: int) -> dict[int, dict[str, Any]]:
    section = doc.get(key) or {}
    if not isinstance(section, dict):
        raise CoreValueError(f"{where}: {key}: expected a mapping of marker id to {{{', '.join(fields)}}}")
    out: dict[int, dict[str, Any]] = {}
    for mid, spec in section.items():
        if isinstance(mid, bool) or not isinstance(mid, int) or not 0 <= mid < max_id:
            raise CoreValueError(f"{where}: {key}: marker id {mid!r}: expected an integer in [0, {max_id}) "
                                 f"(the dictionary's size)")
        if not isinstance(spec, dict) or set(spec) != set(fields):
            got = sorted(spec) if isinstance(spec, dict) else spec
            raise CoreValueError(f"{where}: {key}.{mid}: expected exactly the keys {', '.join(fields)}, got {got!r}")
        out[mid] = spec
    return out


def load_arena(path: Path | None = None, *, text: str | None = None) -> MarkerArena:
    """Read an arena file (or its ``text``); ``CoreValueError`` names the file and the offending key."""
    where = str(path) if path is not None else "<arena>"
    doc = strict_yaml.load_mapping(where, "arena file", text)
    unknown = sorted(set(doc) - {"dictionary", "floor_markers", "robots"})
    if unknown:
        raise CoreValueError(f"{where}: unknown key(s) {', '.join(map(str, unknown))} (expected dictionary, "
                             "floor_markers, robots)")
    name = doc.get("dictionary")
    if name not in DICTIONARIES:
        close = sorted(k for k in DICTIONARIES if isinstance(name, str) and name.upper()[:8] in k)[:4]
        raise CoreValueError(f"{where}: dictionary: unknown ArUco dictionary {name!r}; expected one of OpenCV's "
                             f"predefined ones, e.g. {', '.join(close or _EXAMPLES)}")
    max_id = int(cv2.aruco.getPredefinedDictionary(DICTIONARIES[name]).bytesList.shape[0])
    floor_raw = _entries(where, doc, "floor_markers", ("x", "y", "size"), max_id)
    robots_raw = _entries(where, doc, "robots", ("robot_id", "size", "height"), max_id)
    both = sorted(set(floor_raw) & set(robots_raw))
    if both:
        raise CoreValueError(f"{where}: marker id(s) {', '.join(map(str, both))} in both floor_markers and robots; "
                             "each printed marker is one or the other")
    floor = {mid: FloorMarker(mid, _number(where, f"floor_markers.{mid}.x", s["x"]),
                              _number(where, f"floor_markers.{mid}.y", s["y"]),
                              _number(where, f"floor_markers.{mid}.size", s["size"], positive=True))
             for mid, s in floor_raw.items()}
    robots: dict[int, RobotMarker] = {}
    owner: dict[int, int] = {}
    for mid, s in robots_raw.items():
        rid = s["robot_id"]
        if isinstance(rid, bool) or not isinstance(rid, int) or rid < 0:
            raise CoreValueError(f"{where}: robots.{mid}.robot_id: expected an integer >= 0, got {rid!r}")
        if rid in owner:
            raise CoreValueError(f"{where}: robots.{mid}.robot_id: robot {rid} already has marker {owner[rid]}")
        owner[rid] = mid
        robots[mid] = RobotMarker(mid, rid, _number(where, f"robots.{mid}.size", s["size"], positive=True),
                                  _number(where, f"robots.{mid}.height", s["height"]))
    return MarkerArena(str(name), floor, robots, where)
