"""A pinhole camera with plumb_bob distortion, in plain numpy (no OpenCV). ROS-free.

The renderer's own projection: it is written from the model's equations, not with OpenCV, so
that the detector (which uses OpenCV's ``undistortPoints`` and ``solvePnP``) is checked against
an independent implementation (the tests compare both with ``cv2.projectPoints`` and with
hand-computed projections).

Frames: the world is z up (REP 103); the camera frame is OpenCV's (x right, y down, z along the
optical axis). ``r_cw`` rotates world vectors into the camera frame and ``centre`` is the optical
centre in the world, so ``X_c = r_cw (X_w - centre)``.

Distortion (plumb_bob, Brown-Conrady; ``d = k1, k2, p1, p2, k3``) on normalised coordinates
``(x, y) = (X_c / Z_c, Y_c / Z_c)``, ``r^2 = x^2 + y^2``::

    x_d = x (1 + k1 r^2 + k2 r^4 + k3 r^6) + 2 p1 x y + p2 (r^2 + 2 x^2)
    y_d = y (1 + k1 r^2 + k2 r^4 + k3 r^6) + p1 (r^2 + 2 y^2) + 2 p2 x y
    u = fx x_d + s y_d + cx,   v = fy y_d + cy
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from swarm_common.validate import CoreValueError

__all__ = ["PinholeCamera", "distort", "look_down_rotation", "undistort"]

FloatArray = npt.NDArray[np.float64]


def distort(x: FloatArray, y: FloatArray, d: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Normalised ideal coordinates to distorted ones (module docstring)."""
    k1, k2, p1, p2, k3 = (float(v) for v in d)
    r2 = x * x + y * y
    radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
    yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
    return xd, yd


def undistort(xd: FloatArray, yd: FloatArray, d: FloatArray, iterations: int = 30) -> tuple[FloatArray, FloatArray]:
    """Distorted normalised coordinates back to ideal ones by Newton's method on :func:`distort`
    (converges in a few steps for the barrel and pincushion of ordinary lenses)."""
    k1, k2, p1, p2, k3 = (float(v) for v in d)
    x, y = xd.copy(), yd.copy()
    for _ in range(iterations):
        r2 = x * x + y * y
        radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
        dradial = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2)  # d radial / d r2
        fx_ = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x) - xd
        fy_ = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y - yd
        j11 = radial + 2.0 * x * x * dradial + 2.0 * p1 * y + 6.0 * p2 * x
        j12 = 2.0 * x * y * dradial + 2.0 * p1 * x + 2.0 * p2 * y
        j21 = 2.0 * x * y * dradial + 2.0 * p1 * x + 2.0 * p2 * y
        j22 = radial + 2.0 * y * y * dradial + 6.0 * p1 * y + 2.0 * p2 * x
        det = j11 * j22 - j12 * j21
        dx = (j22 * fx_ - j12 * fy_) / det
        dy = (j11 * fy_ - j21 * fx_) / det
        x -= dx
        y -= dy
        if float(np.max(np.abs(dx), initial=0.0)) < 1e-13 and float(np.max(np.abs(dy), initial=0.0)) < 1e-13:
            break
    return x, y


def look_down_rotation(tilt: float, tilt_toward: float = 0.0, yaw: float = 0.0) -> FloatArray:
    """``r_cw`` of a camera looking straight down (image x along world +x, image y along world -y,
    so the image shows the floor as a map with +y up), then tilted by ``tilt`` (rad) so that its
    optical axis leans toward the world direction ``tilt_toward`` (rad from +x), after turning it
    about the vertical by ``yaw`` (rad)."""
    down = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])  # world -> camera, looking down
    cz, sz = math.cos(yaw), math.sin(yaw)
    turn = np.array([[cz, -sz, 0.0], [sz, cz, 0.0], [0.0, 0.0, 1.0]])  # camera body turned about world z
    ax = np.array([-math.sin(tilt_toward), math.cos(tilt_toward), 0.0])  # tilting about this world axis
    # Rodrigues: rotate the camera body by -tilt about ax, leaning the axis (world -z) toward tilt_toward
    k = np.array([[0.0, -ax[2], ax[1]], [ax[2], 0.0, -ax[0]], [-ax[1], ax[0], 0.0]])
    lean = np.eye(3) + math.sin(-tilt) * k + (1.0 - math.cos(-tilt)) * (k @ k)
    body = lean @ turn  # camera-to-world of the body, as a rotation of the looking-down body
    return np.asarray(down @ body.T, dtype=np.float64)


@dataclass(frozen=True)
class PinholeCamera:
    """``k`` (3 x 3), ``d`` (5,), image ``width`` x ``height`` (px), ``r_cw`` (3 x 3) and ``centre`` (3,)."""

    k: FloatArray
    d: FloatArray
    width: int
    height: int
    r_cw: FloatArray
    centre: FloatArray

    def __post_init__(self) -> None:
        r = np.asarray(self.r_cw, dtype=np.float64)
        if r.shape != (3, 3) or not np.allclose(r @ r.T, np.eye(3), atol=1e-9) or np.linalg.det(r) < 0:
            raise CoreValueError(f"r_cw: expected a rotation matrix, got {r.tolist()}")

    def to_camera(self, points: FloatArray) -> FloatArray:
        """World points ``(..., 3)`` in the camera frame."""
        return np.asarray((np.asarray(points, dtype=np.float64) - self.centre) @ self.r_cw.T, dtype=np.float64)

    def project(self, points: FloatArray) -> FloatArray:
        """World points ``(..., 3)`` to pixels ``(..., 2)``; NaN behind the camera."""
        pc = self.to_camera(points)
        z = pc[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            x, y = pc[..., 0] / z, pc[..., 1] / z
        xd, yd = distort(x, y, self.d)
        k = self.k
        u = k[0, 0] * xd + k[0, 1] * yd + k[0, 2]
        v = k[1, 1] * yd + k[1, 2]
        out = np.stack([u, v], axis=-1)
        out[z <= 0] = np.nan
        return out

    def rays(self, u: FloatArray, v: FloatArray) -> FloatArray:
        """World directions ``(..., 3)`` (not normalised; camera z = 1) of the pixels ``(u, v)``."""
        k = self.k
        yd = (v - k[1, 2]) / k[1, 1]
        xd = (u - k[0, 2] - k[0, 1] * yd) / k[0, 0]
        x, y = undistort(np.asarray(xd, dtype=np.float64), np.asarray(yd, dtype=np.float64), self.d)
        dc = np.stack([x, y, np.ones_like(x)], axis=-1)
        return np.asarray(dc @ self.r_cw, dtype=np.float64)  # r_cw^T applied to row vectors
