"""The overhead camera: noisy planar pose fixes of every robot, with dropouts.

Each frame, each robot is seen with probability ``1 - dropout_prob`` (independently); a seen
robot's fix is its true ``(x, y)`` plus independent Gaussian noise of std ``position_std``
per axis and its true heading plus Gaussian noise of std ``heading_std``, wrapped to
``[-pi, pi)``. The covariance that goes with a fix is the 6 x 6 matrix of
``geometry_msgs/PoseWithCovariance`` (order ``x, y, z, rot_x, rot_y, rot_z``, row-major, 36
floats): the x, y and yaw variances on the diagonal and ``unobserved_variance`` for z, roll
and pitch, which a planar camera does not measure.

Randomness only from the generator passed to ``observe``: per frame, ``N`` uniforms
(dropout), then ``(N, 3)`` standard normals (noise), drawn for all robots whether seen or not
so the noise of one robot does not depend on the dropouts of the others.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from swarm_common.validate import CoreValueError, as_array, check_nonnegative, check_positive

__all__ = ["CameraFixes", "CameraModel", "wrap_angles", "yaw_to_quaternion"]

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


def wrap_angles(a: npt.ArrayLike) -> FloatArray:
    """Angles (rad) wrapped to ``[-pi, pi)``, any shape."""
    arr = as_array("a", a)
    return np.mod(arr + math.pi, 2.0 * math.pi) - math.pi


def yaw_to_quaternion(yaw: npt.ArrayLike) -> FloatArray:
    """Quaternions ``(x, y, z, w)`` of rotations by ``yaw`` (rad) about z; shape ``(..., 4)``."""
    half = 0.5 * as_array("yaw", yaw)
    zero = np.zeros_like(half)
    return np.stack([zero, zero, np.sin(half), np.cos(half)], axis=-1)


@dataclass(frozen=True)
class CameraFixes:
    """One camera frame.

    Attributes:
        poses: ``(N, 3)`` fixes ``(x, y, yaw)`` (m, m, rad, yaw in ``[-pi, pi)``); NaN rows
            for robots not seen.
        seen: ``(N,)`` bool, robot seen in this frame.
        covariance: ``(36,)`` row-major ``PoseWithCovariance`` covariance shared by all fixes.
    """

    poses: FloatArray
    seen: BoolArray
    covariance: FloatArray


@dataclass(frozen=True, kw_only=True)
class CameraModel:
    """Noise and dropout of the overhead camera.

    Attributes:
        position_std: std of the position noise per axis (m).
        heading_std: std of the heading noise (rad).
        dropout_prob: probability that a robot is missing from a frame, in ``[0, 1]``.
        unobserved_variance: variance reported for z (m^2), roll and pitch (rad^2), > 0.
    """

    position_std: float = 0.02
    heading_std: float = 0.05
    dropout_prob: float = 0.0
    unobserved_variance: float = 1e6

    def __post_init__(self) -> None:
        check_nonnegative("position_std", self.position_std)
        check_nonnegative("heading_std", self.heading_std)
        check_positive("unobserved_variance", self.unobserved_variance)
        p = float(self.dropout_prob)
        if not 0.0 <= p <= 1.0:
            raise CoreValueError(f"dropout_prob: expected a probability in [0, 1], got {self.dropout_prob!r}")

    def covariance_matrix(self) -> FloatArray:
        """The ``(6, 6)`` covariance over ``x, y, z, rot_x, rot_y, rot_z``."""
        big = float(self.unobserved_variance)
        return np.diag([self.position_std**2, self.position_std**2, big, big, big, self.heading_std**2])

    def covariance(self) -> FloatArray:
        """The covariance as the 36 row-major floats of ``PoseWithCovariance.covariance``."""
        return self.covariance_matrix().reshape(36)

    def observe(self, poses: npt.ArrayLike, rng: np.random.Generator) -> CameraFixes:
        """One frame of fixes from the true poses.

        Args:
            poses: ``(N, 3)`` true poses ``(x, y, theta)`` (m, m, rad; heading any range).
            rng: generator for dropouts and noise.

        Returns:
            The fixes, the seen mask and the covariance.
        """
        p = as_array("poses", poses, ndim=2)
        if p.shape[1] != 3:
            raise CoreValueError(f"poses: expected shape (N, 3), got {p.shape}")
        if not isinstance(rng, np.random.Generator):
            raise CoreValueError(f"rng: expected a numpy.random.Generator, got {rng!r}")
        n = p.shape[0]
        seen: BoolArray = np.asarray(rng.random(n) >= self.dropout_prob, dtype=bool)
        std = np.array([self.position_std, self.position_std, self.heading_std])
        noise = rng.standard_normal((n, 3)) * std
        fix = p + noise
        fix[:, 2] = wrap_angles(fix[:, 2])
        fix[~seen] = np.nan
        return CameraFixes(poses=fix, seen=seen, covariance=self.covariance())
