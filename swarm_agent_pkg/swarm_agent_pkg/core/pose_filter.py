"""Pose estimate of one robot: odometry increments fused with absolute camera fixes (EKF).

State ``(x, y, theta)`` of the robot centre in the world frame. Prediction applies the
*increment* between consecutive odometry poses (dead reckoning drifts in absolute terms,
but its short-term increments are good); process noise grows with the distance and angle
travelled. A camera fix ``(x, y, theta)`` with its covariance is a direct measurement of
the state. Between the 1 Hz fixes the estimate follows odometry instead of freezing at the
last fix, and every fix pulls it back by the Kalman gain instead of jumping.

Fixes arrive late (camera processing, transport, a 1 Hz camera fed by a 10 Hz ground truth).
A fix stamped ``t_fix`` is moved forward by the odometry travelled since ``t_fix`` before it
is fused, so a moving robot is not pulled back to where it was (delayed-measurement
compensation; the odometry increments over the delay are taken as exact).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from swarm_common.validate import CoreValueError, as_array, check_nonnegative

__all__ = ["PoseFilter", "PoseFilterConfig", "check_fix", "wrap_angle"]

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
        self._history: deque[tuple[float, FloatArray]] = deque(maxlen=200)
        self.initialised = False

    def predict_odom(self, odom_pose: object, t: float | None = None) -> None:
        """Apply the motion between the previous and this odometry pose ``(x, y, theta)``.

        Args:
            odom_pose: dead-reckoning pose ``(3,)`` in the odometry frame (m, rad).
            t: its time stamp (s); kept to compensate late fixes.
        """
        o = as_array("odom_pose", odom_pose, shape=(3,))
        if t is not None:
            self._history.append((float(t), o.copy()))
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

    def _odom_at(self, t: float) -> FloatArray | None:
        """The odometry pose at time ``t`` (the latest one not after ``t``), if remembered."""
        best = None
        for ts, pose in self._history:
            if ts <= t + 1e-9:
                best = pose
            else:
                break
        return best

    def update_fix(self, fix: object, cov: object, t_fix: float | None = None) -> None:
        """Fuse an absolute fix ``(x, y, theta)`` with its ``3 x 3`` covariance.

        Args:
            fix: the measured pose (m, rad).
            cov: its covariance.
            t_fix: when the fix was taken (s, same clock as ``predict_odom``'s ``t``); the fix
                is moved by the odometry travelled since then. None: no compensation.
        """
        z, R = check_fix(fix, cov)
        if t_fix is not None and self._history:
            then, now = self._odom_at(float(t_fix)), self._history[-1][1]
            if then is not None:
                z = _compose(z, _relative(then, now))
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

    def pose_at(self, t: float) -> FloatArray:
        """The estimate at time ``t`` (s, ``predict_odom``'s clock): the current one moved back by
        the odometry travelled since ``t`` (the reverse of a late fix's compensation). The
        current estimate when ``t`` is not after the remembered odometry's start or is now."""
        if not self._history:
            return self.x.copy()
        then, now = self._odom_at(float(t)), self._history[-1][1]
        if then is None:
            return self.x.copy()
        return _compose(self.x, _relative(now, then))


def check_fix(fix: object, cov: object) -> tuple[FloatArray, FloatArray]:
    """A fix ``(3,)`` and its covariance ``(3, 3)`` as arrays; ``CoreValueError`` if unusable."""
    z = as_array("fix", fix, shape=(3,))
    R = as_array("cov", cov, shape=(3, 3))
    if np.any(np.diag(R) <= 0.0):
        raise CoreValueError(f"cov: expected positive variances on the diagonal, got {np.diag(R)!r}")
    return z, R


def _relative(a: FloatArray, b: FloatArray) -> FloatArray:
    """Pose of ``b`` in the frame of ``a`` (both ``(x, y, theta)``)."""
    c, s = math.cos(float(a[2])), math.sin(float(a[2]))
    dx, dy = float(b[0] - a[0]), float(b[1] - a[1])
    return np.array([c * dx + s * dy, -s * dx + c * dy, wrap_angle(float(b[2] - a[2]))])


def _compose(a: FloatArray, d: FloatArray) -> FloatArray:
    """Pose ``a`` moved by the body-frame increment ``d``."""
    c, s = math.cos(float(a[2])), math.sin(float(a[2]))
    return np.array([a[0] + c * d[0] - s * d[1], a[1] + s * d[0] + c * d[1], wrap_angle(float(a[2] + d[2]))])
