"""Moving targets and a target sensor's readings (thesis Ch. 6), ROS-free, SI units.

A target is a point (it collides with nothing) moving by ``x' = u_t + w`` with a known
velocity ``u_t`` and white process noise ``w`` of density ``Q`` (m^2/s), integrated by
Euler-Maruyama: ``x_{k+1} = x_k + dt u_t + sqrt(dt) L n_k`` with ``L L^T = Q`` and ``n_k``
standard normal, so each step's increment has mean ``dt u_t`` and covariance ``dt Q``
(:class:`TargetMotion`; the simulator steps it with its own step and publishes ``/sim/targets``).

A reading (:func:`reading`) is one draw of ``swarm_agent_pkg.core.localization.sample_measurement``
from the sensor's true position (the robot's reference point: its centre plus ``offset`` along
its heading, :func:`sensor_position`), turned into what a sensor on the robot reports: the range
``|z - p|`` and the bearing of ``z - p`` in the robot's body frame (its true heading; NaN for a
range-only sensor, whose sample is the range itself). ``implied_position`` (the core's
``localization.reading_position``, which the agents use too) inverts it: the world-frame point a
range-bearing reading puts the target at, which is the sample ``z``. The motion and the noise
factor are the core's (``localization.TargetMotion``, ``noise_factor``), here for the scenario's
targets.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from swarm_agent_pkg.core import localization
from swarm_agent_pkg.core.localization import SensorModel, noise_factor, sample_measurement
from swarm_agent_pkg.core.localization import reading_position as implied_position
from swarm_common.validate import CoreValueError, as_array

__all__ = ["Target", "TargetMotion", "implied_position", "noise_factor", "reading", "sensor_position"]

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Target:
    """One target: its id, start ``(x, y)`` (m), velocity ``(vx, vy)`` (m/s) and process noise
    density ``q`` (2 x 2, m^2/s)."""

    id: int
    start: tuple[float, float]
    velocity: tuple[float, float] = (0.0, 0.0)
    q: tuple[tuple[float, float], tuple[float, float]] = ((0.0, 0.0), (0.0, 0.0))

    def __post_init__(self) -> None:
        if isinstance(self.id, bool) or not isinstance(self.id, (int, np.integer)) or not 0 <= self.id < 2**32:
            raise CoreValueError(f"id: expected an integer in [0, 2^32), got {self.id!r}")
        for name in ("start", "velocity"):
            a = as_array(name, getattr(self, name), shape=(2,))
            if not np.all(np.isfinite(a)):
                raise CoreValueError(f"{name}: expected finite numbers, got {a.tolist()}")
        noise_factor(self.q)

    @property
    def q_upper(self) -> tuple[float, float, float]:
        """``(qxx, qxy, qyy)``."""
        return float(self.q[0][0]), float(self.q[0][1]), float(self.q[1][1])


class TargetMotion(localization.TargetMotion):
    """:class:`swarm_agent_pkg.core.localization.TargetMotion` of the scenario's targets."""

    def __init__(self, targets: Sequence[Target]) -> None:
        self.targets = tuple(targets)
        super().__init__(np.array([t.start for t in self.targets], dtype=np.float64).reshape(-1, 2),
                         np.array([t.velocity for t in self.targets], dtype=np.float64).reshape(-1, 2),
                         [t.q for t in self.targets], ids=[t.id for t in self.targets])


def sensor_position(pose: object, offset: float) -> FloatArray:
    """The sensor's world position: the centre ``(x, y)`` of ``pose = (x, y, theta)`` plus ``offset``
    (m) along the heading."""
    p = as_array("pose", pose, shape=(3,))
    return np.array([p[0] + offset * math.cos(p[2]), p[1] + offset * math.sin(p[2])])


def _wrap(a: float) -> float:
    """An angle in [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def reading(model: SensorModel, p: object, heading: float, x_t: object,
            rng: np.random.Generator) -> tuple[float, float] | None:
    """One reading ``(range (m), body-frame bearing (rad))`` of the target at ``x_t`` by a sensor at
    ``p`` on a robot heading ``heading``; ``None`` out of range. Range-only: ``(range, nan)``; its
    range is the Gaussian sample, clipped at 0 (a sample near the target may fall below it, and a
    range sensor reports no negative range; the agent refuses one)."""
    z = sample_measurement(model, p, x_t, rng)
    if z is None:
        return None
    if model.kind == "range_only":
        return max(float(z[0]), 0.0), math.nan
    pa = as_array("p", p, shape=(2,))
    d = z - pa
    return float(math.hypot(d[0], d[1])), _wrap(math.atan2(d[1], d[0]) - heading)
