"""The e-puck differential-drive model, its step counters and its odometry; an ideal point robot.

Kinematics (one row per robot; wheel columns are ``[left, right]``). A twist command
``(v, omega)`` (m/s, rad/s) becomes wheel step rates with the *nominal* geometry (the one the
controller and the odometry believe in)::

    rate_l = (v - omega b / 2) / s,   rate_r = (v + omega b / 2) / s,   s = 2 pi r / steps_per_rev

The pair is scaled down together when either wheel exceeds ``max_step_rate`` (the turning
ratio is kept), rounded to whole steps/s (the sercom ``D`` command carries integers) and
quantized as the e-puck1 firmware does: the motor timer counts 100 us ticks, so the real
rate is ``tick_hz / floor(tick_hz / |rate|)`` with the sign kept, and 0 below
``min_step_rate`` (800 -> 833.3, 700 -> 714.3, 600 -> 625 steps/s).

Stepper motors move in whole steps. Each wheel carries a fractional step phase in
``[0, 1)`` (initially 0.5, so rounding is symmetric in both directions); over a step of
``dt`` seconds the phase advances by ``rate dt`` and every integer crossed is one step. The
**step counters** count these commanded steps as signed 16-bit integers that wrap
(32767 + 1 -> -32768); ``unwrap_counter`` undoes the wrap for a reader that polls often
enough (less than 30000 steps, i.e. 30 s at full speed, between reads).

**Odometry** integrates the counted steps with the nominal geometry. The **true pose**
integrates the same steps with the robot's true geometry (per-wheel radius and axle length
differ from the nominal ones by systematic, per-robot relative errors drawn once) plus
per-wheel slip: zero-mean Gaussian with variance ``slip_std**2 * |d|`` for a wheel travel of
``|d|`` metres, so the slip accumulated over a distance does not depend on ``dt``. Slip and
stalls never show in the counters. Both poses use the exact arc of a constant-curvature
motion (``x += ds sinc(dth/2) cos(theta + dth/2)`` ...), which is what a differential drive
with constant wheel speeds over ``dt`` traces; with zero errors odometry equals the true
pose bit for bit. Headings are continuous (not wrapped) so total rotations can be read off.

``PointModel`` is an ideal holonomic point (first order: velocity command; second order:
acceleration command with a velocity state), integrated exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import overload

import numpy as np
import numpy.typing as npt

from swarm_common.validate import (
    CoreValueError,
    as_array,
    check_nonnegative,
    check_positive,
)

__all__ = [
    "COUNTER_MAX",
    "COUNTER_MIN",
    "COUNTER_WRAP_THRESHOLD",
    "EpuckModel",
    "EpuckState",
    "PointModel",
    "PointState",
    "arc_step",
    "quantize_step_rate",
    "unwrap_counter",
    "wrap_counter",
]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

COUNTER_MIN = -32768
"""Smallest value of an e-puck step counter (signed 16 bit)."""
COUNTER_MAX = 32767
"""Largest value of an e-puck step counter (signed 16 bit)."""
COUNTER_SPAN = 65536
COUNTER_WRAP_THRESHOLD = 30000
"""A counter jump larger than this (in steps) between two reads is taken as a wrap."""


# -- counters ---------------------------------------------------------------------------------
def wrap_counter(value: npt.ArrayLike) -> npt.NDArray[np.int16]:
    """Integers wrapped to the signed 16-bit range ``[-32768, 32767]`` (as ``int16``).

    Args:
        value: integer step counts of any size, any shape.

    Returns:
        ``value`` modulo 65536, shifted into the int16 range; same shape.
    """
    arr = _as_int("value", value)
    wrapped = np.mod(arr + 32768, COUNTER_SPAN) - 32768
    return wrapped.astype(np.int16)


@overload
def unwrap_counter(prev: int, now: int) -> int: ...
@overload
def unwrap_counter(prev: npt.ArrayLike, now: npt.ArrayLike) -> IntArray: ...
def unwrap_counter(prev: npt.ArrayLike, now: npt.ArrayLike) -> int | IntArray:
    """Unwrapped counter value from the previous value and a new raw 16-bit reading.

    The jump ``now - wrap(prev)`` is corrected by 65536 when its magnitude exceeds
    ``COUNTER_WRAP_THRESHOLD`` (30000 steps). ``prev`` may be the previous raw reading or the
    previous *unwrapped* value (any size); the difference of two results is the number of
    steps made in between.

    Args:
        prev: previous value (raw int16 reading or unwrapped count), scalar or array.
        now: new raw reading in ``[-32768, 32767]``, same shape as ``prev``.

    Returns:
        ``prev + jump``: an ``int`` for two ``int`` arguments, else an int64 array.

    Raises:
        CoreValueError: non-integer values, ``now`` outside the int16 range, shape mismatch.
    """
    p = _as_int("prev", prev)
    n = _as_int("now", now)
    if p.shape != n.shape:
        raise CoreValueError(f"now: expected shape {p.shape} (that of prev), got {n.shape}")
    if np.any((n < COUNTER_MIN) | (n > COUNTER_MAX)):
        raise CoreValueError(f"now: expected raw 16-bit counter values in [-32768, 32767], got {now!r}")
    jump = n - (np.mod(p + 32768, COUNTER_SPAN) - 32768)
    jump = np.where(jump > COUNTER_WRAP_THRESHOLD, jump - COUNTER_SPAN, jump)
    jump = np.where(jump < -COUNTER_WRAP_THRESHOLD, jump + COUNTER_SPAN, jump)
    out: IntArray = (p + jump).astype(np.int64)
    if isinstance(prev, int | np.integer) and isinstance(now, int | np.integer):
        return int(out)
    return out


def _as_int(name: str, value: npt.ArrayLike) -> IntArray:
    arr = np.asarray(value)
    if arr.dtype.kind in "iu":
        return arr.astype(np.int64)
    if arr.dtype.kind == "f" and np.all(np.isfinite(arr)) and np.all(arr == np.round(arr)):
        return arr.astype(np.int64)
    raise CoreValueError(f"{name}: expected integer step counts, got {value!r}")


# -- quantization ------------------------------------------------------------------------------
def quantize_step_rate(
    rate: npt.ArrayLike, *, tick_hz: float = 10000.0, min_rate: float = 1.0
) -> FloatArray:
    """The step rate an e-puck1 motor really runs at for a commanded rate.

    ``tick_hz / floor(tick_hz / |rate|)`` with the sign of ``rate``; 0 where
    ``|rate| < min_rate``. The result is never slower than the command.

    Args:
        rate: commanded step rates (steps/s), any shape.
        tick_hz: motor timer tick frequency (Hz); the e-puck1 uses 10 kHz.
        min_rate: smallest magnitude (steps/s) that moves the motor, > 0.

    Returns:
        Real step rates (steps/s), same shape as ``rate``.
    """
    r = as_array("rate", rate)
    tick = check_positive("tick_hz", tick_hz)
    lo = check_positive("min_rate", min_rate)
    mag = np.abs(r)
    moving = mag >= lo
    period = np.maximum(np.floor(tick / np.where(moving, mag, 1.0)), 1.0)
    return np.where(moving, np.sign(r) * (tick / period), 0.0)


# -- kinematics ---------------------------------------------------------------------------------
def arc_step(
    pose: npt.ArrayLike, d_left: npt.ArrayLike, d_right: npt.ArrayLike, axle: npt.ArrayLike
) -> FloatArray:
    """Poses after the wheels travel ``d_left``, ``d_right`` on a constant-curvature arc.

    ``ds = (d_l + d_r) / 2``, ``dth = (d_r - d_l) / b``;
    ``x += ds sinc(dth / 2) cos(theta + dth / 2)``, ``y += ds sinc(dth / 2) sin(theta + dth / 2)``,
    ``theta += dth`` (exact for any ``dth``; no branch at ``dth = 0``).

    Args:
        pose: ``(N, 3)`` poses ``(x, y, theta)`` (m, m, rad).
        d_left: ``(N,)`` left-wheel travel (m).
        d_right: ``(N,)`` right-wheel travel (m).
        axle: axle length(s) ``b`` (m), scalar or ``(N,)``, > 0.

    Returns:
        ``(N, 3)`` new poses; heading not wrapped.
    """
    p = as_array("pose", pose, ndim=2)
    if p.shape[1] != 3:
        raise CoreValueError(f"pose: expected shape (N, 3), got {p.shape}")
    n = p.shape[0]
    dl = as_array("d_left", d_left, shape=(n,))
    dr = as_array("d_right", d_right, shape=(n,))
    b = as_array("axle", axle)
    if b.ndim > 1 or (b.ndim == 1 and b.shape != (n,)) or np.any(b <= 0.0):
        raise CoreValueError(f"axle: expected a positive scalar or shape ({n},), got {axle!r}")
    return _arc(p, dl, dr, b)


def _arc(p: FloatArray, dl: FloatArray, dr: FloatArray, b: FloatArray | float) -> FloatArray:
    ds = 0.5 * (dl + dr)
    dth = (dr - dl) / b
    chord = ds * np.sinc(dth / (2.0 * np.pi))  # np.sinc(x) = sin(pi x) / (pi x)
    mid = p[:, 2] + 0.5 * dth
    return np.column_stack([p[:, 0] + chord * np.cos(mid), p[:, 1] + chord * np.sin(mid), p[:, 2] + dth])


# -- e-puck -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class EpuckState:
    """State of ``N`` simulated e-pucks (see the module docstring).

    Attributes:
        pose: ``(N, 3)`` true poses ``(x, y, theta)`` (m, m, rad); heading continuous.
        odom: ``(N, 3)`` odometry poses from the counted steps and the nominal geometry.
        counters: ``(N, 2)`` int16 step counters ``[left, right]`` (wrap at 16 bit).
        step_phase: ``(N, 2)`` fractional step position of each wheel, in ``[0, 1)``.
        odom_twist: ``(N, 2)`` ``(v, omega)`` (m/s, rad/s) from the steps counted in the
            last step (nominal geometry): what ``nav_msgs/Odometry.twist`` reports.
        wheel_radius: ``(N, 2)`` true wheel radii ``[left, right]`` (m).
        axle: ``(N,)`` true axle lengths (m).
    """

    pose: FloatArray
    odom: FloatArray
    counters: npt.NDArray[np.int16]
    step_phase: FloatArray
    odom_twist: FloatArray
    wheel_radius: FloatArray
    axle: FloatArray

    @property
    def n(self) -> int:
        """Number of robots."""
        return int(self.pose.shape[0])

    def with_positions(self, xy: npt.ArrayLike) -> EpuckState:
        """A copy with the true positions replaced (after collision resolution).

        The odometry and the counters are left alone: a blocked robot keeps counting steps.

        Args:
            xy: ``(N, 2)`` true positions (m).
        """
        arr = as_array("xy", xy, shape=(self.n, 2))
        pose = self.pose.copy()
        pose[:, :2] = arr
        return replace(self, pose=pose)


@dataclass(frozen=True, kw_only=True)
class EpuckModel:
    """Nominal e-puck parameters and the error model; ``init_state`` and ``step`` use them.

    Attributes:
        wheel_radius: nominal wheel radius (m).
        axle_length: nominal wheel separation (m).
        steps_per_rev: motor steps per wheel revolution.
        max_step_rate: wheel speed limit (steps/s); commands are scaled down to it.
        body_radius: robot disc radius for collisions (m).
        round_command: round commanded rates to whole steps/s (as the sercom ``D`` command).
        quantize: apply the e-puck1 step-rate quantization.
        tick_hz: motor timer tick frequency of the quantization (Hz).
        min_step_rate: commanded magnitudes below this do not move the motor (steps/s).
        wheel_radius_std: std of the per-wheel relative radius error (1 = 100 %).
        axle_std: std of the per-robot relative axle-length error.
        slip_std: slip std of one wheel per square root of its travel (m / sqrt(m)); the slip
            over a travel ``|d|`` has variance ``slip_std**2 |d|``.
    """

    wheel_radius: float = 0.0205
    axle_length: float = 0.053
    steps_per_rev: int = 1000
    max_step_rate: float = 1000.0
    body_radius: float = 0.035
    round_command: bool = True
    quantize: bool = True
    tick_hz: float = 10000.0
    min_step_rate: float = 1.0
    wheel_radius_std: float = 0.01
    axle_std: float = 0.02
    slip_std: float = 0.002

    def __post_init__(self) -> None:
        positive = ("wheel_radius", "axle_length", "max_step_rate", "body_radius", "tick_hz", "min_step_rate")
        for name in positive:
            check_positive(name, getattr(self, name))
        for name in ("wheel_radius_std", "axle_std", "slip_std"):
            check_nonnegative(name, getattr(self, name))
        if not isinstance(self.steps_per_rev, int) or self.steps_per_rev < 1:
            raise CoreValueError(f"steps_per_rev: expected an integer >= 1, got {self.steps_per_rev!r}")

    # -- geometry ----------------------------------------------------------------------------
    @property
    def step_length(self) -> float:
        """Nominal wheel travel per motor step (m); about 0.129 mm."""
        return _step_length(self.wheel_radius, self.steps_per_rev)

    @property
    def max_speed(self) -> float:
        """Nominal forward speed at ``max_step_rate`` on both wheels (m/s)."""
        return self.max_step_rate * self.step_length

    def twist_to_step_rates(self, cmd: npt.ArrayLike) -> FloatArray:
        """Commanded wheel step rates for twist commands, saturated, not yet quantized.

        Args:
            cmd: ``(N, 2)`` commands ``(v, omega)`` (m/s, rad/s).

        Returns:
            ``(N, 2)`` step rates ``[left, right]`` (steps/s); a row whose larger magnitude
            exceeds ``max_step_rate`` is scaled down as a whole (the wheel ratio is kept).
        """
        c = _as_rows("cmd", cmd, 2)
        half = 0.5 * self.axle_length * c[:, 1]
        rates = np.column_stack([c[:, 0] - half, c[:, 0] + half]) / self.step_length
        peak = np.max(np.abs(rates), axis=1, initial=0.0)
        scale = np.where(peak > self.max_step_rate, self.max_step_rate / np.maximum(peak, 1e-300), 1.0)
        return rates * scale[:, None]

    def executed_step_rates(self, cmd: npt.ArrayLike) -> FloatArray:
        """The step rates the motors really run at: saturated, rounded, quantized.

        Args:
            cmd: ``(N, 2)`` commands ``(v, omega)`` (m/s, rad/s).

        Returns:
            ``(N, 2)`` real step rates ``[left, right]`` (steps/s).
        """
        rates = self.twist_to_step_rates(cmd)
        if self.round_command:
            rates = np.round(rates)
        if self.quantize:
            return quantize_step_rate(rates, tick_hz=self.tick_hz, min_rate=self.min_step_rate)
        return np.where(np.abs(rates) >= self.min_step_rate, rates, 0.0)

    def step_rates_to_twist(self, rates: npt.ArrayLike) -> FloatArray:
        """Twist ``(v, omega)`` of wheel step rates under the nominal geometry.

        Args:
            rates: ``(N, 2)`` step rates ``[left, right]`` (steps/s).

        Returns:
            ``(N, 2)`` ``(v, omega)`` (m/s, rad/s).
        """
        r = _as_rows("rates", rates, 2) * self.step_length
        return np.column_stack([0.5 * (r[:, 0] + r[:, 1]), (r[:, 1] - r[:, 0]) / self.axle_length])

    # -- state -------------------------------------------------------------------------------
    def init_state(
        self,
        poses: npt.ArrayLike,
        *,
        rng: np.random.Generator | None = None,
        wheel_radius_error: npt.ArrayLike | None = None,
        axle_error: npt.ArrayLike | None = None,
        odom: npt.ArrayLike | None = None,
        counters: npt.ArrayLike | None = None,
    ) -> EpuckState:
        """Robots at rest with their systematic calibration errors.

        Errors not given are drawn from ``rng`` (radius errors first, ``(N, 2)`` normals with
        std ``wheel_radius_std``, then axle errors, ``(N,)`` with std ``axle_std``).

        Args:
            poses: ``(N, 3)`` initial true poses ``(x, y, theta)`` (m, m, rad).
            rng: generator for the errors; needed when an error is drawn with std > 0.
            wheel_radius_error: ``(N, 2)`` relative radius errors: true = nominal (1 + e).
            axle_error: ``(N,)`` relative axle errors: true = nominal (1 + e).
            odom: ``(N, 3)`` initial odometry poses (default: the true poses).
            counters: ``(N, 2)`` initial raw counter values (default 0).

        Returns:
            The initial state.
        """
        p = _as_rows("poses", poses, 3).copy()
        n = p.shape[0]
        e_r = self._error("wheel_radius_error", wheel_radius_error, (n, 2), self.wheel_radius_std, rng)
        e_b = self._error("axle_error", axle_error, (n,), self.axle_std, rng)
        radius = self.wheel_radius * (1.0 + e_r)
        axle = self.axle_length * (1.0 + e_b)
        if np.any(radius <= 0.0) or np.any(axle <= 0.0):
            raise CoreValueError(
                f"wheel_radius_error / axle_error: expected errors > -1 (positive true geometry), "
                f"got radii {radius!r}, axles {axle!r}"
            )
        o = p.copy() if odom is None else as_array("odom", odom, shape=(n, 3)).copy()
        if counters is None:
            c = np.zeros((n, 2), dtype=np.int16)
        else:
            raw = _as_int("counters", counters)
            if raw.shape != (n, 2) or np.any((raw < COUNTER_MIN) | (raw > COUNTER_MAX)):
                raise CoreValueError(f"counters: expected ({n}, 2) int16 values, got {counters!r}")
            c = raw.astype(np.int16)
        return EpuckState(
            pose=p,
            odom=o,
            counters=c,
            step_phase=np.full((n, 2), 0.5),
            odom_twist=np.zeros((n, 2)),
            wheel_radius=radius,
            axle=axle,
        )

    def _error(
        self,
        name: str,
        value: npt.ArrayLike | None,
        shape: tuple[int, ...],
        std: float,
        rng: np.random.Generator | None,
    ) -> FloatArray:
        if value is not None:
            return as_array(name, value, shape=shape)
        if std == 0.0:
            return np.zeros(shape)
        if rng is None:
            raise CoreValueError(
                f"rng: expected a numpy.random.Generator to draw {name} (std {std}), got None"
            )
        return rng.normal(0.0, std, size=shape)

    # -- update ------------------------------------------------------------------------------
    def step(
        self,
        state: EpuckState,
        cmd: npt.ArrayLike,
        dt: float,
        rng: np.random.Generator | None = None,
    ) -> EpuckState:
        """Advance all robots by ``dt`` seconds under held commands.

        Args:
            state: current state (not modified).
            cmd: ``(N, 2)`` commands ``(v, omega)`` (m/s, rad/s), held over the step.
            dt: step length (s), > 0; at most 30000 steps may be counted per wheel.
            rng: generator for the slip noise; required when ``slip_std > 0``.

        Returns:
            The new state.
        """
        n = state.n
        h = check_positive("dt", dt)
        c = _as_rows("cmd", cmd, 2)
        if c.shape[0] != n:
            raise CoreValueError(f"cmd: expected shape ({n}, 2), got {c.shape}")
        if self.slip_std > 0.0 and rng is None:
            raise CoreValueError(
                f"rng: expected a numpy.random.Generator (slip_std {self.slip_std}), got None"
            )
        rates = self.executed_step_rates(c)
        phase = state.step_phase + rates * h
        steps = np.floor(phase)
        if np.any(np.abs(steps) > COUNTER_WRAP_THRESHOLD):
            raise CoreValueError(
                f"dt: expected at most {COUNTER_WRAP_THRESHOLD} steps per wheel per step "
                f"(so counters can be unwrapped), got dt = {dt!r} s"
            )
        counters = wrap_counter(state.counters.astype(np.int64) + steps.astype(np.int64))
        # odometry: counted steps, nominal geometry
        d_nom = steps * self.step_length
        odom = _arc(state.odom, d_nom[:, 0], d_nom[:, 1], self.axle_length)
        # truth: the same steps, true geometry, plus slip
        d_true = steps * _step_length(state.wheel_radius, self.steps_per_rev)
        if self.slip_std > 0.0 and rng is not None:
            d_true = d_true + self.slip_std * np.sqrt(np.abs(d_true)) * rng.standard_normal((n, 2))
        pose = _arc(state.pose, d_true[:, 0], d_true[:, 1], state.axle)
        return replace(
            state,
            pose=pose,
            odom=odom,
            counters=counters,
            step_phase=phase - steps,
            odom_twist=self.step_rates_to_twist(steps / h),
        )


@overload
def _step_length(radius: float, steps_per_rev: int) -> float: ...
@overload
def _step_length(radius: FloatArray, steps_per_rev: int) -> FloatArray: ...
def _step_length(radius: float | FloatArray, steps_per_rev: int) -> float | FloatArray:
    # one expression for nominal and true geometry: zero errors give bit-identical results
    return radius * (2.0 * math.pi / steps_per_rev)


def _as_rows(name: str, value: npt.ArrayLike, cols: int) -> FloatArray:
    arr = as_array(name, value, ndim=2)
    if arr.shape[1] != cols:
        raise CoreValueError(f"{name}: expected shape (N, {cols}), got {arr.shape}")
    return arr


# -- ideal point robot -----------------------------------------------------------------------------
@dataclass(frozen=True)
class PointState:
    """State of ``N`` point robots.

    Attributes:
        position: ``(N, d)`` positions (m).
        velocity: ``(N, d)`` velocities (m/s); for first order, the last command.
    """

    position: FloatArray
    velocity: FloatArray


@dataclass(frozen=True, kw_only=True)
class PointModel:
    """Ideal holonomic point robot, integrated exactly.

    First order: ``p' = u`` (``u`` a velocity, m/s). Second order: ``p'' = u`` (``u`` an
    acceleration, m/s^2), ``p += (v0 + v1) dt / 2`` with ``v1 = v0 + u dt`` (exact for a held
    acceleration).

    Attributes:
        order: 1 (velocity command) or 2 (acceleration command).
        dim: number of position components ``d``.
        max_speed: speed limit (m/s): first order scales each command row down to it, second
            order clips the end-of-step velocity (the trapezoid then uses the clipped value).
        max_accel: second order only: acceleration-command norm limit (m/s^2).
    """

    order: int = 1
    dim: int = 2
    max_speed: float = math.inf
    max_accel: float = math.inf

    def __post_init__(self) -> None:
        if self.order not in (1, 2):
            raise CoreValueError(f"order: expected 1 or 2, got {self.order!r}")
        if not isinstance(self.dim, int) or self.dim < 1:
            raise CoreValueError(f"dim: expected an integer >= 1, got {self.dim!r}")
        for name in ("max_speed", "max_accel"):
            v = float(getattr(self, name))
            if not v > 0.0:
                raise CoreValueError(f"{name}: expected a value > 0 (inf for no limit), got {v!r}")

    def init_state(self, positions: npt.ArrayLike, *, velocities: npt.ArrayLike | None = None) -> PointState:
        """Points at ``positions`` (``(N, d)``, m) with ``velocities`` (``(N, d)``, default 0)."""
        p = _as_rows("positions", positions, self.dim).copy()
        v = np.zeros_like(p) if velocities is None else as_array("velocities", velocities, shape=p.shape).copy()
        return PointState(position=p, velocity=v)

    def step(self, state: PointState, u: npt.ArrayLike, dt: float) -> PointState:
        """Advance by ``dt`` seconds under the held input.

        Args:
            state: current state (not modified).
            u: ``(N, d)`` velocity (order 1, m/s) or acceleration (order 2, m/s^2) commands.
            dt: step length (s), > 0.

        Returns:
            The new state.
        """
        h = check_positive("dt", dt)
        cmd = as_array("u", u, shape=state.position.shape)
        if self.order == 1:
            v = _limit_norm(cmd, self.max_speed)
            return PointState(position=state.position + v * h, velocity=v)
        a = _limit_norm(cmd, self.max_accel)
        v1 = _limit_norm(state.velocity + a * h, self.max_speed)
        return PointState(position=state.position + 0.5 * (state.velocity + v1) * h, velocity=v1)


def _limit_norm(rows: FloatArray, limit: float) -> FloatArray:
    if math.isinf(limit):
        return rows
    norm = np.linalg.norm(rows, axis=1)
    scale = np.where(norm > limit, limit / np.maximum(norm, 1e-300), 1.0)
    return rows * scale[:, None]
