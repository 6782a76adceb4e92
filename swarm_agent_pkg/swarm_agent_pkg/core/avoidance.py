"""Nearest-neighbour obstacle avoidance of the e-puck experiment (thesis Ch. 5.7.4, 5.42-5.43).

Each robot knows the reference points of its neighbours (from their packets) and its own,
and the reference-point velocity its formation law commands. With ``dist`` the distance
between its reference point and the nearest neighbour's, the distance weight (5.42) is::

    wt = 1                                               dist <= collision_dist
    wt = (safe_dist - dist) / (safe_dist - collision_dist)   collision_dist < dist <= safe_dist
    wt = 0                                               dist > safe_dist

(continuous; thesis: ``collision_dist = 120 mm``, e-puck radius 35 mm). The commanded heading
``th`` is pulled toward a collision-safe heading ``th0`` (5.43)::

    th <- th - wrap(th - th0) * wt^alpha_wt,     0 < alpha_wt <= 1

keeping the commanded speed. Smaller ``alpha_wt`` turns harder at the same distance.

The collision-safe heading (our precise reading of Fig. 5.11 and "changes its heading
direction to the right of its nearest neighbor"): a robot only knows the neighbour's
reference point, so the neighbour's body may be anywhere in the disc of radius
``neighbour_radius`` (Fig. 5.11: r = 70 mm, one e-puck diameter) around it. Seen from our
reference point at bearing ``beta`` and distance ``dist``, that disc blocks the headings
within ``delta = asin(min(1, neighbour_radius / dist))`` of ``beta`` (``delta = 90 deg``
once ``dist <= neighbour_radius``). Then

* a heading inside the blocked cone, ``|wrap(th - beta)| < delta``, has ``th0 = beta - delta``:
  the right-hand tangent to the disc. Every robot passes its nearest neighbour on the
  neighbour's right side (the turn is clockwise), whichever side of ``beta`` it points to,
  so two robots meeting head-on both turn right and pass instead of mirroring each other;
* a heading outside the cone already clears the disc: ``th0 = th``, no change.

At ``wt = 1`` the heading is set to the tangent, which lies on the cone's edge and is
left alone afterwards. In a head-on encounter the two reference points therefore pass about
``neighbour_radius`` apart (tested): with Fig. 5.11's 70 mm the body centres also pass about
70 mm apart, i.e. two 35 mm-radius e-pucks just graze; ``neighbour_radius = 0.105``
(disc plus one body radius) leaves about 35 mm between the bodies. Setting
``neighbour_radius >= safe_dist`` gives the simpler rule "``th0`` = bearing - 90 deg whenever
the heading points toward the neighbour". A neighbour exactly at our reference point (no
bearing) is treated as straight ahead.

Array convention: points and velocities are ``(2,)`` (m, m/s, world frame); neighbours are
``k x 2`` (one row per neighbour, ``k >= 0``, never the robot itself).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from swarm_common.validate import CoreValueError, as_array, check_nonnegative, check_positive

__all__ = [
    "DEFAULT_CONFIG",
    "Avoidance",
    "AvoidanceConfig",
    "avoid",
    "avoidance_weight",
    "safe_heading",
    "wrap_angle",
]

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class AvoidanceConfig:
    """Parameters of (5.42-5.43).

    Attributes:
        safe_dist: SAFEDIST (m): no avoidance beyond it; > collision_dist.
        collision_dist: reference-point distance at which ``wt`` reaches 1 (m); thesis 0.12.
        alpha_wt: turning exponent, ``0 < alpha_wt <= 1``.
        neighbour_radius: radius of the disc around a neighbour's reference point that may
            hold its body (m); thesis Fig. 5.11: 0.07.
        hold_dist: nearer than this to a neighbour's reference point (m) the velocity loses its
            component toward it, after the turn (ours; 0, the default, leaves the thesis's rule,
            which keeps the speed and may close in at the cone's edge). It acts only within
            ``safe_dist``.
    """

    safe_dist: float = 0.2
    collision_dist: float = 0.12
    alpha_wt: float = 1.0
    neighbour_radius: float = 0.07
    hold_dist: float = 0.0

    def __post_init__(self) -> None:
        check_positive("collision_dist", self.collision_dist)
        check_positive("neighbour_radius", self.neighbour_radius)
        check_nonnegative("hold_dist", self.hold_dist)
        if not (math.isfinite(self.safe_dist) and self.safe_dist > self.collision_dist):
            raise CoreValueError(
                f"safe_dist: expected a finite value > collision_dist = {self.collision_dist!r}, "
                f"got {self.safe_dist!r}"
            )
        if not (0.0 < self.alpha_wt <= 1.0):
            raise CoreValueError(f"alpha_wt: expected 0 < alpha_wt <= 1, got {self.alpha_wt!r}")


DEFAULT_CONFIG = AvoidanceConfig()
"""Defaults: the thesis's 0.12 m and 70 mm; SAFEDIST = 0.2 m and alpha_wt = 1 are ours (not given)."""


class Avoidance(NamedTuple):
    """Result of ``avoid``; unpacks as ``velocity, weight``.

    Attributes:
        velocity: the modified reference-point velocity, shape ``(2,)`` (m/s), same speed.
        weight: the ``wt`` of (5.42) that was used (``wt^alpha_wt`` scaled the turn).
    """

    velocity: FloatArray
    weight: float


def wrap_angle(angle: float) -> float:
    """``angle`` wrapped to ``[-pi, pi)`` (rad)."""
    a = float(angle)
    if not math.isfinite(a):
        raise CoreValueError(f"angle: expected a finite number, got {angle!r}")
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def avoidance_weight(dist: float, *, config: AvoidanceConfig = DEFAULT_CONFIG) -> float:
    """Distance weight ``wt`` of (5.42) in ``[0, 1]``; ``dist`` (m) >= 0, may be ``inf``."""
    d = float(dist)
    if math.isnan(d) or d < 0.0:
        raise CoreValueError(f"dist: expected a distance >= 0, got {dist!r}")
    if d <= config.collision_dist:
        return 1.0
    if d >= config.safe_dist:
        return 0.0
    return (config.safe_dist - d) / (config.safe_dist - config.collision_dist)


def safe_heading(
    heading: float,
    bearing: float,
    dist: float,
    *,
    config: AvoidanceConfig = DEFAULT_CONFIG,
) -> float:
    """Collision-safe heading ``th0`` (rad) for a neighbour at ``bearing`` (rad) and ``dist`` (m).

    ``bearing - asin(min(1, neighbour_radius / dist))`` (wrapped) when ``heading`` points
    into the blocked cone, else ``heading`` itself. See the module docstring.
    """
    th = wrap_angle(heading)
    tangent = _right_tangent(th, wrap_angle(bearing), check_nonnegative("dist", dist), config)
    return th if tangent is None else tangent


def _right_tangent(th: float, beta: float, dist: float, config: AvoidanceConfig) -> float | None:
    """The right-hand tangent heading if ``th`` points into the blocked cone, else ``None``."""
    if dist == 0.0:
        beta = th
    r = config.neighbour_radius
    delta = math.pi / 2.0 if dist <= r else math.asin(r / dist)
    if abs(wrap_angle(th - beta)) < delta:
        return wrap_angle(beta - delta)
    return None


def avoid(
    ref: npt.ArrayLike,
    velocity: npt.ArrayLike,
    neighbours: npt.ArrayLike,
    *,
    config: AvoidanceConfig = DEFAULT_CONFIG,
) -> Avoidance:
    """Turn the commanded reference-point velocity away from the nearest neighbour (5.42-5.43).

    Args:
        ref: own reference point, shape ``(2,)`` (m).
        velocity: commanded reference-point velocity, shape ``(2,)`` (m/s, world frame).
        neighbours: other robots' reference points, ``k x 2`` (m); ``k = 0`` (or an empty
            sequence) means no neighbour.
        config: parameters.

    Returns:
        ``Avoidance(velocity, weight)``: the velocity with the same speed and the heading
        ``th - wrap(th - th0) wt^alpha_wt``, and the ``wt`` used. A zero velocity stays zero.
    """
    own = as_array("ref", ref, shape=(2,))
    vel = as_array("velocity", velocity, shape=(2,))
    nb = as_array("neighbours", neighbours)
    if nb.size == 0:
        return Avoidance(vel.copy(), 0.0)
    if nb.ndim != 2 or nb.shape[1] != 2:
        raise CoreValueError(f"neighbours: expected shape (k, 2), got {nb.shape}")
    offsets = nb - own
    dists = np.hypot(offsets[:, 0], offsets[:, 1])
    j = int(np.argmin(dists))
    dist = float(dists[j])
    wt = avoidance_weight(dist, config=config)
    speed = float(np.hypot(vel[0], vel[1]))
    if wt == 0.0 or speed == 0.0:
        return Avoidance(vel.copy(), wt)
    th = math.atan2(vel[1], vel[0])
    bearing = math.atan2(offsets[j, 1], offsets[j, 0])
    th0 = _right_tangent(th, bearing, dist, config)
    if th0 is None:  # the heading already clears the neighbour's disc
        return Avoidance(_hold_off(vel.copy(), offsets, dists, config), wt)
    new = th - wrap_angle(th - th0) * wt**config.alpha_wt
    return Avoidance(_hold_off(np.array([speed * math.cos(new), speed * math.sin(new)]), offsets, dists, config), wt)


def _hold_off(vel: FloatArray, offsets: FloatArray, dists: FloatArray, config: AvoidanceConfig) -> FloatArray:
    """``vel`` without its component toward each neighbour nearer than ``hold_dist``."""
    for j in np.flatnonzero((dists < config.hold_dist) & (dists > 0.0)):
        b = offsets[j] / dists[j]
        toward = float(vel @ b)
        if toward > 0.0:
            vel = vel - toward * b
    return vel
