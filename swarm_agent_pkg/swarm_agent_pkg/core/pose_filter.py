"""Pose estimate of one robot: odometry increments fused with absolute camera fixes (EKF).

State ``(x, y, theta)`` of the robot centre in the world frame. Prediction applies the
*increment* between consecutive odometry poses (dead reckoning drifts in absolute terms,
but its short-term increments are good); process noise grows with the distance and angle
travelled. A camera fix ``(x, y, theta)`` with its covariance is a direct measurement of
the state. Between the 1 Hz fixes the estimate follows odometry instead of freezing at the
last fix, and every fix pulls it back by the Kalman gain instead of jumping.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from swarm_agent_pkg.core._validate import CoreValueError, as_array, check_nonnegative

__all__ = ["PoseFilter", "PoseFilterConfig", "wrap_angle"]

FloatArray = npt.NDArray[np.float64]


def wrap_angle(a: float) -> float:
    """Angle wrapped to ``[-pi, pi)``."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@dataclass(frozen=True)
class PoseFilterConfig:
    """Noise model.

    Attributes:
        trans_noise: std of odometry translation error per metre travelled (m / sqrt(m)).
        rot_noise: std of heading error per radian turned (rad / sqrt(rad)).
        drift_noise: std of heading error per metre travelled (rad / sqrt(m)) (axle error).
        init_std: initial position std (m) before the first fix.
    """

    trans_noise: float = 0.02
    rot_noise: float = 0.05
    drift_noise: float = 0.05
    init_std: float = 10.0

    def __post_init__(self) -> None:
        for name in ("trans_noise", "rot_noise", "drift_noise", "init_std"):
            check_nonnegative(name, getattr(self, name))


class PoseFilter:
    """Extended Kalman filter on the unicycle, driven by odometry increments."""

    def __init__(self, config: PoseFilterConfig | None = None) -> None:
        self.config = config or PoseFilterConfig()
        self.x = np.zeros(3)
        s = self.config.init_std
        self.P = np.diag([s * s, s * s, math.pi**2])
        self._last_odom: FloatArray | None = None
        self.initialised = False

    def predict_odom(self, odom_pose: object) -> None:
        """Apply the motion between the previous and this odometry pose ``(x, y, theta)``."""
        o = as_array("odom_pose", odom_pose, shape=(3,))
        if self._last_odom is None:
            self._last_odom = o.copy()
            return
        p = self._last_odom
        dx, dy = o[0] - p[0], o[1] - p[1]
        # increment in the previous odometry body frame
        c, s = math.cos(p[2]), math.sin(p[2])
        fwd, lat = c * dx + s * dy, -s * dx + c * dy
        dth = wrap_angle(float(o[2] - p[2]))
        self._last_odom = o.copy()
        th = float(self.x[2])
        ct, st = math.cos(th), math.sin(th)
        self.x = np.array(
            [self.x[0] + ct * fwd - st * lat, self.x[1] + st * fwd + ct * lat, wrap_angle(th + dth)]
        )
        F = np.array([[1.0, 0.0, -st * fwd - ct * lat], [0.0, 1.0, ct * fwd - st * lat], [0.0, 0.0, 1.0]])
        dist = math.hypot(fwd, lat)
        cfg = self.config
        q_t = cfg.trans_noise**2 * dist
        q_r = cfg.rot_noise**2 * abs(dth) + cfg.drift_noise**2 * dist
        Q = np.diag([q_t + 1e-12, q_t + 1e-12, q_r + 1e-12])
        self.P = F @ self.P @ F.T + Q

    def update_fix(self, fix: object, cov: object) -> None:
        """Fuse an absolute fix ``(x, y, theta)`` with its ``3 x 3`` covariance."""
        z = as_array("fix", fix, shape=(3,))
        R = as_array("cov", cov, shape=(3, 3))
        if np.any(np.diag(R) <= 0.0):
            raise CoreValueError(f"cov: expected positive variances on the diagonal, got {np.diag(R)!r}")
        if not self.initialised:
            self.x = z.copy()
            self.x[2] = wrap_angle(float(z[2]))
            self.P = R.copy()
            self.initialised = True
            return
        innov = z - self.x
        innov[2] = wrap_angle(float(innov[2]))
        S = self.P + R
        K = self.P @ np.linalg.inv(S)
        self.x = self.x + K @ innov
        self.x[2] = wrap_angle(float(self.x[2]))
        IK = np.eye(3) - K
        self.P = IK @ self.P @ IK.T + K @ R @ K.T

    def pose(self) -> FloatArray:
        """Current estimate ``(x, y, theta)``."""
        return self.x.copy()
