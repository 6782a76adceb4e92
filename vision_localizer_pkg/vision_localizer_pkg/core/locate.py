"""Robot poses from one overhead frame: ArUco detection, the camera's pose, the markers' planes. ROS-free.

:class:`MarkerLocator` per frame:

1. **Detection**: OpenCV's ArUco detector (``cv2.aruco.ArucoDetector``, corners refined on the
   marker's contour lines) with
   the arena file's dictionary. Markers that are in neither list of the arena file are ignored
   (reported); a marker seen twice keeps the detection whose corners fit its square best.
2. **The camera's pose** from the floor markers' corners (``cv2.solvePnP``, SQPnP then
   Levenberg-Marquardt) against their positions in the arena file, every frame. With
   ``fixed_camera`` a frame without a floor marker keeps the last pose (and says so); without it,
   or before any pose, such a frame gives no fixes.
3. **Each robot's pose**: its marker's four corners are undistorted (``cv2.undistortPointsIter``)
   into rays, and each ray is intersected with the plane of the marker (z = its ``height``), not
   with the floor: a floor homography would put a 52 mm-high marker 2.6 mm off for every 0.1 m it
   sits from the point under a 2 m-high camera. The centre is the mean of the four points, the
   yaw the mean direction of the marker's up edge pair and its right edge pair turned by +90 deg.
4. **Covariance per fix** (the 36-float ``PoseWithCovariance`` layout the agents use: x, y and
   yaw variances at 0, 7 and 35, the x-y covariance at 1 and 6; z, roll and pitch unobserved):
   corner noise of ``sigma_px`` pixels mapped to the floor through this fix's own geometry
   (``J``, metres per pixel at the marker, from the same ray intersection), plus the misfit of
   the four points to a square of the marker's size (detection quality: blur, partial
   occlusion): ``cov_xy = sigma_px^2 J J^T / 4 + misfit^2 I / 4``, ``var_yaw = g^2 / (2 side^2)``
   with ``g^2 = sigma_px^2 tr(J J^T) / 2 + misfit^2``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from swarm_common.validate import CoreValueError
from vision_localizer_pkg.core.arena_file import MarkerArena
from vision_localizer_pkg.core.calibration import CameraCalibration

__all__ = ["UNOBSERVED_VARIANCE", "CameraPose", "Frame", "MarkerLocator", "RobotFix", "covariance36"]

FloatArray = npt.NDArray[np.float64]

#: variance reported for z, roll and pitch, which a planar camera does not measure
UNOBSERVED_VARIANCE = 1e6
#: a robot marker whose four floor points miss its square by more than this fraction of its side is dropped
MAX_MISFIT = 0.2
_CRIT = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-12)


@dataclass(frozen=True)
class RobotFix:
    """One robot seen in a frame: pose ``(x, y, yaw)`` (m, rad) in the world frame, ``cov`` the
    ``3 x 3`` covariance of ``(x, y, yaw)``, the marker's side in the image (px) and its misfit (m)."""

    robot_id: int
    marker_id: int
    x: float
    y: float
    yaw: float
    cov: FloatArray
    side_px: float
    misfit_m: float

    def as_dict(self) -> dict[str, Any]:
        c = self.cov
        return {"robot_id": self.robot_id, "x": self.x, "y": self.y, "yaw": self.yaw, "marker_id": self.marker_id,
                "std_x": math.sqrt(c[0, 0]), "std_y": math.sqrt(c[1, 1]), "std_yaw": math.sqrt(c[2, 2]),
                "cov_xy": float(c[0, 1]), "side_px": self.side_px, "misfit_m": self.misfit_m}


@dataclass(frozen=True)
class CameraPose:
    """The camera in the world: ``r_cw`` (world to camera), ``t`` (``X_c = r_cw X_w + t``), how it was
    found (``"floor markers"`` or ``"held"``), from which markers, and the reprojection RMS (px)."""

    r_cw: FloatArray
    t: FloatArray
    source: str
    markers: tuple[int, ...]
    rms_px: float

    @property
    def centre(self) -> FloatArray:
        return np.asarray(-self.r_cw.T @ self.t, dtype=np.float64)

    def as_dict(self) -> dict[str, Any]:
        axis = self.r_cw.T @ np.array([0.0, 0.0, 1.0])
        return {"source": self.source, "floor_markers": list(self.markers), "reprojection_rms_px": self.rms_px,
                "position": [float(v) for v in self.centre],
                "tilt_deg": math.degrees(math.acos(max(-1.0, min(1.0, -float(axis[2])))))}


@dataclass(frozen=True)
class Frame:
    """One frame's result: the robots seen, the camera pose used (None: no fixes), warnings."""

    robots: list[RobotFix]
    camera: CameraPose | None
    warnings: list[str] = field(default_factory=list)
    #: marker id -> the ``4 x 2`` corners (px) of its first detection (for drawing)
    detections: dict[int, FloatArray] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return {"robots": [r.as_dict() for r in sorted(self.robots, key=lambda r: r.robot_id)],
                "camera": None if self.camera is None else self.camera.as_dict(), "warnings": list(self.warnings)}


def covariance36(cov: FloatArray) -> list[float]:
    """The ``3 x 3`` ``(x, y, yaw)`` covariance in ``PoseWithCovariance``'s row-major 6 x 6 layout."""
    out = np.zeros((6, 6))
    idx = (0, 1, 5)
    for a, i in enumerate(idx):
        for b, j in enumerate(idx):
            out[i, j] = cov[a, b]
    out[2, 2] = out[3, 3] = out[4, 4] = UNOBSERVED_VARIANCE
    return [float(v) for v in out.ravel()]


class MarkerLocator:
    """Fixes from frames of one calibrated camera over one arena (module docstring)."""

    def __init__(self, calibration: CameraCalibration, arena: MarkerArena, *, fixed_camera: bool = True,
                 sigma_px: float = 0.3) -> None:
        if not sigma_px > 0:
            raise CoreValueError(f"sigma_px: expected the corner noise in pixels, > 0, got {sigma_px!r}")
        if not arena.floor:
            raise CoreValueError(f"{arena.source}: floor_markers: the camera's pose needs at least one floor marker")
        self.calibration = calibration
        self.arena = arena
        self.fixed_camera = fixed_camera
        self.sigma_px = float(sigma_px)
        params = cv2.aruco.DetectorParameters()
        # corners from lines fitted to the marker's contour: on rendered 25 px markers the yaw error
        # was 0.16 deg median against 1.0 deg with CORNER_REFINE_SUBPIX (docs/camera.md)
        params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_CONTOUR
        self.detector = cv2.aruco.ArucoDetector(arena.aruco_dictionary(), params)
        self.pose: CameraPose | None = None
        self._k = calibration.k
        self._d = calibration.d
        self._k_id = np.eye(3)  # undistorted points in normalised coordinates

    # -- steps -----------------------------------------------------------------------------
    def detect(self, grey: npt.NDArray[np.uint8]) -> dict[int, list[FloatArray]]:
        """Marker id -> every detection's ``4 x 2`` corners (px), OpenCV's order."""
        corners, ids, _ = self.detector.detectMarkers(grey)
        out: dict[int, list[FloatArray]] = {}
        if ids is None:
            return out
        for c, i in zip(corners, ids.ravel().tolist(), strict=True):
            out.setdefault(int(i), []).append(np.asarray(c, dtype=np.float64).reshape(4, 2))
        return out

    def camera_pose(self, found: dict[int, list[FloatArray]]) -> CameraPose | None:
        """The pose from the floor markers in ``found`` (their first detection each), or None."""
        seen = sorted(m for m in found if m in self.arena.floor)
        if not seen:
            return None
        obj = np.concatenate([self.arena.floor[m].corners() for m in seen])
        img = np.concatenate([found[m][0] for m in seen])
        ok, rvec, tvec = cv2.solvePnP(obj, img, self._k, self._d, flags=cv2.SOLVEPNP_SQPNP)
        if not ok:
            return None
        rvec, tvec = cv2.solvePnPRefineLM(obj, img, self._k, self._d, rvec, tvec, criteria=_CRIT)
        proj, _ = cv2.projectPoints(obj, rvec, tvec, self._k, self._d)
        rms = float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - img) ** 2, axis=1))))
        r, _ = cv2.Rodrigues(rvec)
        return CameraPose(np.asarray(r, dtype=np.float64), np.asarray(tvec, dtype=np.float64).reshape(3),
                          "floor markers", tuple(seen), rms)

    def to_plane(self, pixels: FloatArray, height: float, pose: CameraPose) -> FloatArray:
        """Pixels ``(k, 2)`` to the world points ``(k, 2)`` where their rays meet the plane z = ``height``."""
        pts = np.asarray(pixels, dtype=np.float64).reshape(-1, 1, 2)
        norm = np.asarray(cv2.undistortPointsIter(pts, self._k, self._d, np.eye(3), self._k_id, _CRIT)).reshape(-1, 2)
        dirs = np.column_stack([norm, np.ones(norm.shape[0])]) @ pose.r_cw  # r_cw^T d for row vectors
        c = pose.centre
        s = (height - c[2]) / dirs[:, 2]
        return np.asarray(c[:2] + s[:, None] * dirs[:, :2], dtype=np.float64)

    def robot_fix(self, marker_id: int, corners: FloatArray, pose: CameraPose) -> RobotFix:
        m = self.arena.robots[marker_id]
        pts = self.to_plane(corners, m.height, pose)
        centre = pts.mean(axis=0)
        up = 0.5 * (pts[0] + pts[1]) - 0.5 * (pts[3] + pts[2])  # bottom edge -> top edge: the robot's front
        right = 0.5 * (pts[1] + pts[2]) - 0.5 * (pts[0] + pts[3])  # the marker's right: the robot's -y
        v = up + np.array([-right[1], right[0]])  # right turned by +90 deg points forward too
        yaw = math.atan2(float(v[1]), float(v[0]))
        c, s = math.cos(yaw), math.sin(yaw)
        loc = m.corners_local()
        ideal = centre + np.column_stack([c * loc[:, 0] - s * loc[:, 1], s * loc[:, 0] + c * loc[:, 1]])
        misfit = float(np.sqrt(np.mean(np.sum((pts - ideal) ** 2, axis=1))))
        # metres per pixel at the marker, through the same rays
        mid = corners.mean(axis=0)
        probe = mid + np.array([[0.5, 0.0], [-0.5, 0.0], [0.0, 0.5], [0.0, -0.5]])
        g = self.to_plane(probe, m.height, pose)
        jac = np.column_stack([g[0] - g[1], g[2] - g[3]])
        sp2 = self.sigma_px ** 2
        cov_xy = sp2 * (jac @ jac.T) / 4.0 + (misfit ** 2 / 4.0) * np.eye(2)
        g2 = sp2 * float(np.trace(jac @ jac.T)) / 2.0 + misfit ** 2
        cov = np.zeros((3, 3))
        cov[:2, :2] = cov_xy
        cov[2, 2] = g2 / (2.0 * m.size ** 2)
        side = float(np.mean(np.linalg.norm(np.roll(corners, -1, axis=0) - corners, axis=1)))
        return RobotFix(m.robot_id, marker_id, float(centre[0]), float(centre[1]), yaw, cov, side, misfit)

    # -- a frame ---------------------------------------------------------------------------
    def check_image(self, image: npt.NDArray[np.uint8], label: str = "image") -> npt.NDArray[np.uint8]:
        """The frame as grey; ``CoreValueError`` if its size is not the calibration's."""
        cal = self.calibration
        h, w = int(image.shape[0]), int(image.shape[1])
        if (w, h) != (cal.width, cal.height):
            raise CoreValueError(f"{label}: the image is {w}x{h} px but the calibration ({cal.name}) is for "
                                 f"{cal.width}x{cal.height}; calibrate at this resolution or set the camera to it")
        if image.ndim == 2:
            return image
        return np.asarray(cv2.cvtColor(image, cv2.COLOR_BGR2GRAY), dtype=np.uint8)

    def locate(self, image: npt.NDArray[np.uint8], label: str = "image") -> Frame:
        """The fixes of one frame (grey or BGR, the calibration's size)."""
        grey = self.check_image(image, label)
        found = self.detect(grey)
        warnings: list[str] = []
        unknown = sorted(m for m in found if m not in self.arena.floor and m not in self.arena.robots)
        if unknown:
            warnings.append(f"markers not in the arena file, ignored: {', '.join(map(str, unknown))}")
        pose = self.camera_pose(found)
        if pose is not None:
            self.pose = pose
        elif self.fixed_camera and self.pose is not None:
            held = self.pose
            pose = CameraPose(held.r_cw, held.t, "held", held.markers, held.rms_px)
            warnings.append("no floor marker visible: the last camera pose is kept (fixed camera)")
        else:
            why = "no floor marker visible" + ("" if self.fixed_camera else " (the camera is not declared fixed)")
            warnings.append(f"{why}: no camera pose, so no robot fixes in this frame")
            return Frame([], None, warnings, {m: c[0] for m, c in found.items()})
        fixes: list[RobotFix] = []
        for mid in sorted(m for m in found if m in self.arena.robots):
            cands = [self.robot_fix(mid, c, pose) for c in found[mid]]
            best = min(cands, key=lambda f: f.misfit_m)
            if len(cands) > 1:
                warnings.append(f"marker {mid} seen {len(cands)} times; kept the best-fitting one")
            size = self.arena.robots[mid].size
            if best.misfit_m > MAX_MISFIT * size:
                warnings.append(f"marker {mid} (robot {best.robot_id}): its corners miss a {1000 * size:g} mm square "
                                f"by {1000 * best.misfit_m:.1f} mm; dropped")
                continue
            fixes.append(best)
        return Frame(fixes, pose, warnings, {m: c[0] for m, c in found.items()})
