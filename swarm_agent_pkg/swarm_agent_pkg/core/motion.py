"""From a reference-point velocity to e-puck wheel speeds (thesis Ch. 5.7.3, Fig. 5.7 (c)).

The formation law commands the velocity of a *reference point* ``r`` a distance ``h`` ahead
of the axle centre (thesis: ``h = 35 mm``). For a unicycle at pose ``(x, y, th)``::

    r = (x + h cos th, y + h sin th)
    r' = R(th) [v, h omega]^T,     R(th) = [[cos th, -sin th], [sin th, cos th]]

so any world-frame reference velocity ``(vx, vy)`` is realised *exactly* by::

    v = cos(th) vx + sin(th) vy,     omega = (-sin(th) vx + cos(th) vy) / h

(``reference_velocity_to_unicycle``): the off-axis point is fully actuated, the heading
follows as internal dynamics.

The thesis's own controller (5.33-5.41) instead picks, once per control period ``dt``, the
circular arc (pure rotation about a centre on the axle line) that carries the reference
point exactly to ``r + (vx, vy) dt`` at the end of the period (``arc_to_reference_target``).
Holding the ``(v, omega)`` of the instantaneous transform over a period misses that end
point by ``O(dt^2)``; the arc hits it exactly, at any ``dt``. Our derivation, in the robot
frame (``X`` forward, ``Y`` left), with the displacement ``(dx, dy) = R(th)^T (vx, vy) dt``:
the centre of rotation ``(0, R)`` must be equidistant from ``(h, 0)`` and ``(h + dx, dy)``,
so ``R = (2 h dx + dx^2 + dy^2) / (2 dy)``; the turn ``phi`` is the angle between the two
radii; the axle centre moves the arc length ``s = R phi``; ``v = s / dt``,
``omega = phi / dt``. This is (5.37) with the thesis's axes relabelled (its ``x`` is our
``-Y``, its ``y`` our ``X``, its ``w + L`` our ``-R``); its wheel speeds (5.40-5.41) are
``omega (R -+ axle / 2)`` once (5.41)'s ``alpha_2 + alpha_1`` is read as
``alpha_2 - alpha_1`` (the turn angle of (5.33); as printed, a straight run at speed ``v``
would give the right wheel ``2 h / dt + v``). We compute ``phi`` and ``s`` in a form that stays finite
for straight-line motion (``dy -> 0``).

Differential drive (``DiffDrive``, e-puck defaults from EPUCK.md)::

    v_left = v - omega b / 2,   v_right = v + omega b / 2           (m/s, axle length b)
    steps/s = wheel speed / (2 pi r_wheel / steps_per_rev)

Saturation divides both wheels by the same factor so that the faster wheel is at the limit:
the ratio ``v_right / v_left``, hence the turning radius and the path, are kept; only the
speed along it drops. Rounding to the firmware's integer steps/s and the e-puck1 step-rate
quantization are left to the bridge.

Units: metres, radians, seconds; wheel speeds in m/s or steps/s as named.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from swarm_common.validate import CoreValueError, as_array, check_positive

__all__ = [
    "DEFAULT_OFFSET",
    "EPUCK",
    "DiffDrive",
    "arc_to_reference_target",
    "pose_from_reference_point",
    "reference_point",
    "reference_velocity_to_unicycle",
    "saturate_unicycle",
    "saturate_wheels",
    "steps_to_unicycle",
    "steps_to_wheel_speed",
    "unicycle_to_reference_velocity",
    "unicycle_to_steps",
    "unicycle_to_wheels",
    "wheel_speed_to_steps",
    "wheels_to_unicycle",
]

FloatArray = npt.NDArray[np.float64]

DEFAULT_OFFSET = 0.035
"""Reference-point offset ``h`` ahead of the axle centre (m), thesis Fig. 5.7 (c)."""


@dataclass(frozen=True)
class DiffDrive:
    """Differential-drive geometry and wheel limit (defaults: the e-puck, EPUCK.md).

    Attributes:
        wheel_radius: wheel radius (m), > 0.
        axle_length: distance between the wheel contact points (m), > 0.
        steps_per_rev: motor steps per wheel revolution, > 0.
        max_steps_per_s: wheel speed limit (steps/s), > 0.
    """

    wheel_radius: float = 0.0205
    axle_length: float = 0.053
    steps_per_rev: float = 1000.0
    max_steps_per_s: float = 1000.0

    def __post_init__(self) -> None:
        for name in ("wheel_radius", "axle_length", "steps_per_rev", "max_steps_per_s"):
            check_positive(name, getattr(self, name))

    @property
    def metres_per_step(self) -> float:
        """Wheel travel per motor step (m); about 1.288e-4 for the e-puck."""
        return 2.0 * math.pi * self.wheel_radius / self.steps_per_rev

    @property
    def max_wheel_speed(self) -> float:
        """Wheel speed limit (m/s); about 0.1288 for the e-puck."""
        return self.max_steps_per_s * self.metres_per_step


EPUCK = DiffDrive()
"""The e-puck defaults."""


def _offset(offset: float) -> float:
    return check_positive("offset", offset)


def _finite(name: str, value: float) -> float:
    v = float(value)
    if not math.isfinite(v):
        raise CoreValueError(f"{name}: expected a finite number, got {value!r}")
    return v


def _poses(name: str, value: object, width: int) -> tuple[FloatArray, bool]:
    arr = as_array(name, value)
    if arr.shape == (width,):
        return arr[None, :], True
    if arr.ndim == 2 and arr.shape[1] == width:
        return arr, False
    raise CoreValueError(f"{name}: expected shape ({width},) or (N, {width}), got {arr.shape}")


def reference_point(pose: npt.ArrayLike, *, offset: float = DEFAULT_OFFSET) -> FloatArray:
    """Reference point ``(x + h cos th, y + h sin th)`` of a pose.

    Args:
        pose: ``(x, y, th)`` (m, m, rad), shape ``(3,)``, or ``N x 3``.
        offset: ``h`` (m), > 0.

    Returns:
        Shape ``(2,)`` or ``N x 2`` (m).
    """
    h = _offset(offset)
    poses, single = _poses("pose", pose, 3)
    th = poses[:, 2]
    out = poses[:, :2] + h * np.stack([np.cos(th), np.sin(th)], axis=1)
    return out[0] if single else out


def pose_from_reference_point(
    ref: npt.ArrayLike, theta: npt.ArrayLike, *, offset: float = DEFAULT_OFFSET
) -> FloatArray:
    """Inverse of ``reference_point``: the pose whose reference point is ``ref`` at heading ``theta``.

    Args:
        ref: reference point(s), ``(2,)`` or ``N x 2`` (m).
        theta: heading(s) (rad), a scalar or shape ``(N,)``.
        offset: ``h`` (m), > 0.

    Returns:
        ``(x, y, th)``, shape ``(3,)`` or ``N x 3``.
    """
    h = _offset(offset)
    pts, single = _poses("ref", ref, 2)
    th = as_array("theta", theta)
    if th.ndim > 1 or (th.ndim == 1 and th.shape[0] != pts.shape[0]):
        raise CoreValueError(f"theta: expected a scalar or shape ({pts.shape[0]},), got {th.shape}")
    th = np.broadcast_to(th, (pts.shape[0],))
    xy = pts - h * np.stack([np.cos(th), np.sin(th)], axis=1)
    out = np.column_stack([xy, th])
    return out[0] if single else out


def reference_velocity_to_unicycle(
    theta: float, velocity: npt.ArrayLike, *, offset: float = DEFAULT_OFFSET
) -> tuple[float, float]:
    """Exact off-axis transform: the ``(v, omega)`` that moves the reference point at ``velocity``.

    ``v = cos(th) vx + sin(th) vy``, ``omega = (-sin(th) vx + cos(th) vy) / h``.

    Args:
        theta: robot heading (rad).
        velocity: desired reference-point velocity ``(vx, vy)`` in the world frame (m/s).
        offset: ``h`` (m), > 0.

    Returns:
        ``(v, omega)``: forward speed of the axle centre (m/s) and turn rate (rad/s).
    """
    h = _offset(offset)
    th = _finite("theta", theta)
    vx, vy = as_array("velocity", velocity, shape=(2,))
    c, s = math.cos(th), math.sin(th)
    return float(c * vx + s * vy), float((-s * vx + c * vy) / h)


def unicycle_to_reference_velocity(
    theta: float, v: float, omega: float, *, offset: float = DEFAULT_OFFSET
) -> FloatArray:
    """Reference-point velocity ``R(th) [v, h omega]`` of a unicycle (world frame, m/s), shape ``(2,)``.

    Args:
        theta: heading (rad).
        v: forward speed (m/s).
        omega: turn rate (rad/s).
        offset: ``h`` (m), > 0.
    """
    h = _offset(offset)
    th, vv, w = _finite("theta", theta), _finite("v", v), _finite("omega", omega)
    c, s = math.cos(th), math.sin(th)
    return np.array([c * vv - s * h * w, s * vv + c * h * w])


def arc_to_reference_target(
    theta: float, velocity: npt.ArrayLike, dt: float, *, offset: float = DEFAULT_OFFSET
) -> tuple[float, float]:
    """Thesis motion controller (5.33-5.41): the arc that ends the reference point at ``r + velocity dt``.

    Holding the returned ``(v, omega)`` for ``dt`` rotates the robot about a centre on its
    axle line so that its reference point arrives exactly at ``r + velocity * dt`` (turn
    angle ``omega dt`` in ``(-pi, pi]``). As ``dt -> 0`` it tends to
    ``reference_velocity_to_unicycle``.

    Args:
        theta: heading at the start of the period (rad).
        velocity: desired reference-point velocity ``(vx, vy)``, world frame (m/s).
        dt: control period (s), > 0.
        offset: ``h`` (m), > 0.

    Returns:
        ``(v, omega)`` (m/s, rad/s) to hold for the period.
    """
    h = _offset(offset)
    th = _finite("theta", theta)
    step = check_positive("dt", dt)
    vx, vy = (float(a) for a in as_array("velocity", velocity, shape=(2,)))
    c, s = math.cos(th), math.sin(th)
    dx = (c * vx + s * vy) * step  # forward
    dy = (-s * vx + c * vy) * step  # left
    # centre of rotation (0, R), R = n / (2 dy); phi = angle from (h, -R) to (h + dx, dy - R).
    # Both atan2 arguments multiplied by (2 dy)^2 > 0, which removes the pole at dy = 0.
    n = 2.0 * h * dx + dx * dx + dy * dy
    cross = 4.0 * h * dy**3 + 2.0 * dy * n * dx
    dot = 4.0 * dy * dy * (h * h + h * dx) - 2.0 * dy * dy * n + n * n
    phi = math.atan2(cross, dot)
    # the axle centre ends at (h + dx, dy) - h (cos phi, sin phi); its signed arc length s
    # satisfies chord . (cos phi/2, sin phi/2) = s sinc(phi/2), sinc >= 2/pi on (-pi/2, pi/2].
    ex, ey = h + dx - h * math.cos(phi), dy - h * math.sin(phi)
    half = 0.5 * phi
    sinc = 1.0 if half == 0.0 else math.sin(half) / half
    arc = (ex * math.cos(half) + ey * math.sin(half)) / sinc
    return arc / step, phi / step


def unicycle_to_wheels(v: float, omega: float, *, drive: DiffDrive = EPUCK) -> tuple[float, float]:
    """``(v_left, v_right) = (v - omega b / 2, v + omega b / 2)`` (m/s)."""
    vv, w = _finite("v", v), _finite("omega", omega)
    half = 0.5 * drive.axle_length * w
    return vv - half, vv + half


def wheels_to_unicycle(left: float, right: float, *, drive: DiffDrive = EPUCK) -> tuple[float, float]:
    """``(v, omega) = ((l + r) / 2, (r - l) / b)`` from wheel speeds (m/s)."""
    lv, rv = _finite("left", left), _finite("right", right)
    return 0.5 * (lv + rv), (rv - lv) / drive.axle_length


def wheel_speed_to_steps(speed: float, *, drive: DiffDrive = EPUCK) -> float:
    """Wheel surface speed (m/s) to motor steps/s (not rounded, not saturated)."""
    return _finite("speed", speed) / drive.metres_per_step


def steps_to_wheel_speed(steps: float, *, drive: DiffDrive = EPUCK) -> float:
    """Motor steps/s to wheel surface speed (m/s)."""
    return _finite("steps", steps) * drive.metres_per_step


def saturate_wheels(left: float, right: float, *, limit: float) -> tuple[float, float]:
    """Scale both wheel speeds by one factor so that ``max(|left|, |right|) <= limit``.

    The ratio of the two speeds (hence the turning radius) is kept. Any unit, as long as
    ``limit`` uses the same one.

    Args:
        left: left wheel speed.
        right: right wheel speed.
        limit: maximum magnitude, > 0.

    Returns:
        ``(left, right)``, unchanged when already within the limit.
    """
    lim = check_positive("limit", limit)
    lv, rv = _finite("left", left), _finite("right", right)
    peak = max(abs(lv), abs(rv))
    if peak <= lim:
        return lv, rv
    k = lim / peak
    return lv * k, rv * k


def unicycle_to_steps(
    v: float, omega: float, *, drive: DiffDrive = EPUCK, saturate: bool = True
) -> tuple[float, float]:
    """``(v, omega)`` to ``(left, right)`` wheel speeds in steps/s, saturated at ``drive.max_steps_per_s``.

    Args:
        v: forward speed (m/s).
        omega: turn rate (rad/s).
        drive: geometry and limit.
        saturate: apply ``saturate_wheels`` (keeps the turning radius).
    """
    lm, rm = unicycle_to_wheels(v, omega, drive=drive)
    left, right = lm / drive.metres_per_step, rm / drive.metres_per_step
    if saturate:
        left, right = saturate_wheels(left, right, limit=drive.max_steps_per_s)
    return left, right


def steps_to_unicycle(left: float, right: float, *, drive: DiffDrive = EPUCK) -> tuple[float, float]:
    """Wheel speeds in steps/s to ``(v, omega)`` (m/s, rad/s)."""
    return wheels_to_unicycle(
        steps_to_wheel_speed(left, drive=drive), steps_to_wheel_speed(right, drive=drive), drive=drive
    )


def saturate_unicycle(v: float, omega: float, *, drive: DiffDrive = EPUCK) -> tuple[float, float]:
    """Scale ``(v, omega)`` by one factor so that neither wheel exceeds ``drive.max_steps_per_s``.

    The turning radius ``v / omega`` is kept (same factor on both). For a ``cmd_vel`` that
    the wheels can follow exactly.
    """
    vv, w = _finite("v", v), _finite("omega", omega)
    lm, rm = unicycle_to_wheels(vv, w, drive=drive)
    peak = max(abs(lm), abs(rm))
    if peak <= drive.max_wheel_speed:
        return vv, w
    k = drive.max_wheel_speed / peak
    return vv * k, w * k
