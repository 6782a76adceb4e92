"""The camera's intrinsics: the ROS calibration file, and calibration from chessboard views. ROS-free.

The file is the one ROS's ``camera_calibration`` writes and ``camera_info_manager`` reads
(``image_width``, ``image_height``, ``camera_name``, ``camera_matrix``, ``distortion_model``,
``distortion_coefficients``, ``rectification_matrix``, ``projection_matrix``; each matrix as
``{rows, cols, data}`` row-major). Only ``plumb_bob`` (OpenCV's five coefficients
``k1, k2, p1, p2, k3``) is accepted: it is what ``cv2.calibrateCamera`` fits and what the
detector undoes.

Calibration (:func:`calibrate_chessboard`) is OpenCV's: inner corners found by
``cv2.findChessboardCorners`` and refined to sub-pixel, then ``cv2.calibrateCamera``. A view
whose corners are not all found is not used; fewer than :data:`MIN_VIEWS` usable views is
refused (the five distortion terms and four intrinsics need views at several tilts and
places in the image).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt
import yaml

from swarm_common import strict_yaml
from swarm_common.validate import CoreValueError

__all__ = ["MIN_VIEWS", "CalibrationResult", "CameraCalibration", "calibrate_chessboard", "load_calibration",
           "parse_board"]

FloatArray = npt.NDArray[np.float64]

#: fewest usable chessboard views a calibration accepts
MIN_VIEWS = 10
_KEYS = ("image_width", "image_height", "camera_name", "camera_matrix", "distortion_model",
         "distortion_coefficients", "rectification_matrix", "projection_matrix")


@dataclass(frozen=True)
class CameraCalibration:
    """A calibrated pinhole camera with ``plumb_bob`` distortion (module docstring).

    Attributes:
        width, height: image size (px).
        name: ``camera_name``.
        k: ``3 x 3`` camera matrix; d: ``(5,)`` distortion ``k1, k2, p1, p2, k3``;
        r: ``3 x 3`` rectification; p: ``3 x 4`` projection (monocular: ``[k' | 0]``).
    """

    width: int
    height: int
    name: str
    k: FloatArray
    d: FloatArray
    r: FloatArray
    p: FloatArray

    @staticmethod
    def from_intrinsics(width: int, height: int, k: object, d: object, name: str = "camera") -> CameraCalibration:
        """A calibration with identity rectification and ``P = [K | 0]``."""
        km = np.asarray(k, dtype=np.float64).reshape(3, 3)
        p = np.zeros((3, 4))
        p[:, :3] = km
        return CameraCalibration(int(width), int(height), str(name), km, np.asarray(d, dtype=np.float64).reshape(5),
                                 np.eye(3), p)

    @property
    def fx(self) -> float:
        return float(self.k[0, 0])

    @property
    def fy(self) -> float:
        return float(self.k[1, 1])

    @property
    def cx(self) -> float:
        return float(self.k[0, 2])

    @property
    def cy(self) -> float:
        return float(self.k[1, 2])

    def as_dict(self) -> dict[str, Any]:
        """The ROS YAML's mapping."""
        def mat(m: FloatArray) -> dict[str, Any]:
            a = np.atleast_2d(m)
            return {"rows": int(a.shape[0]), "cols": int(a.shape[1]), "data": [float(v) for v in a.ravel()]}
        return {"image_width": self.width, "image_height": self.height, "camera_name": self.name,
                "camera_matrix": mat(self.k), "distortion_model": "plumb_bob",
                "distortion_coefficients": mat(self.d.reshape(1, 5)), "rectification_matrix": mat(self.r),
                "projection_matrix": mat(self.p)}

    def save(self, path: Path) -> None:
        """Write the ROS YAML (``camera_info_manager`` reads it)."""
        path.write_text(yaml.safe_dump(self.as_dict(), sort_keys=False, default_flow_style=None))


def _matrix(doc: dict[str, Any], key: str, rows: int, cols: int, where: str) -> FloatArray:
    m = doc[key]
    if not isinstance(m, dict) or set(m) != {"rows", "cols", "data"}:
        raise CoreValueError(f"{where}: {key}: expected a mapping with rows, cols and data, got {m!r}")
    if (m["rows"], m["cols"]) != (rows, cols):
        raise CoreValueError(f"{where}: {key}: expected rows {rows}, cols {cols}, got rows {m['rows']!r}, "
                             f"cols {m['cols']!r}")
    data = m["data"]
    if (not isinstance(data, list) or len(data) != rows * cols
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in data)):
        raise CoreValueError(f"{where}: {key}: data: expected {rows * cols} finite numbers, got {data!r}")
    return np.asarray(data, dtype=np.float64).reshape(rows, cols)


def load_calibration(path: Path) -> CameraCalibration:
    """Read a ROS calibration YAML; ``CoreValueError`` names the file and the offending key."""
    where = str(path)
    doc = strict_yaml.load_mapping(where, "calibration file")
    missing = [k for k in _KEYS if k not in doc]
    if missing:
        raise CoreValueError(f"{where}: missing key(s) {', '.join(missing)} (a ROS camera_calibration file has "
                             f"{', '.join(_KEYS)})")
    for key in ("image_width", "image_height"):
        v = doc[key]
        if isinstance(v, bool) or not isinstance(v, int) or v <= 0:
            raise CoreValueError(f"{where}: {key}: expected a positive integer (pixels), got {v!r}")
    if doc["distortion_model"] != "plumb_bob":
        raise CoreValueError(f"{where}: distortion_model: only plumb_bob is supported, got {doc['distortion_model']!r}")
    k = _matrix(doc, "camera_matrix", 3, 3, where)
    if not (k[0, 0] > 0 and k[1, 1] > 0 and k[2, 2] == 1.0 and k[1, 0] == k[2, 0] == k[2, 1] == 0.0):
        raise CoreValueError(f"{where}: camera_matrix: expected [fx, s, cx, 0, fy, cy, 0, 0, 1] with fx, fy > 0, "
                             f"got {k.ravel().tolist()}")
    d = _matrix(doc, "distortion_coefficients", 1, 5, where).reshape(5)
    r = _matrix(doc, "rectification_matrix", 3, 3, where)
    p = _matrix(doc, "projection_matrix", 3, 4, where)
    return CameraCalibration(int(doc["image_width"]), int(doc["image_height"]), str(doc["camera_name"]), k, d, r, p)


def parse_board(text: str) -> tuple[int, int]:
    """``COLSxROWS`` (inner corners, OpenCV's convention) as ``(cols, rows)``."""
    parts = text.lower().split("x")
    if len(parts) != 2 or not all(p.isdigit() for p in parts) or min(int(p) for p in parts) < 2:
        raise CoreValueError(f"board: expected COLSxROWS inner corners, each >= 2 (e.g. 9x6), got {text!r}")
    return int(parts[0]), int(parts[1])


@dataclass(frozen=True)
class CalibrationResult:
    """:func:`calibrate_chessboard`'s outcome: the calibration, the RMS reprojection error (px), the
    views used and the ones refused (with why)."""

    calibration: CameraCalibration
    rms_px: float
    used: list[str]
    refused: list[tuple[str, str]]


def calibrate_chessboard(views: Sequence[tuple[str, npt.NDArray[np.uint8]]], board: tuple[int, int],
                         square: float, name: str = "camera") -> CalibrationResult:
    """Calibrate from chessboard views ``[(label, grey or BGR image)]``; ``board`` is ``(cols, rows)``
    inner corners, ``square`` the square's side (m). ``CoreValueError`` when the images differ in
    size or fewer than :data:`MIN_VIEWS` show the whole board."""
    if not square > 0.0:
        raise CoreValueError(f"square: expected the square's side in metres, > 0, got {square!r}")
    cols, rows = board
    obj = np.zeros((rows * cols, 3), np.float32)
    obj[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * square
    size: tuple[int, int] | None = None
    obj_pts: list[npt.NDArray[np.float32]] = []
    img_pts: list[npt.NDArray[np.float32]] = []
    used: list[str] = []
    refused: list[tuple[str, str]] = []
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-4)
    for label, image in views:
        grey = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        here = (int(grey.shape[1]), int(grey.shape[0]))
        if size is None:
            size = here
        elif here != size:
            raise CoreValueError(f"{label}: image is {here[0]}x{here[1]} px, the first view {size[0]}x{size[1]}; "
                                 "calibrate one camera at one resolution")
        found, corners = cv2.findChessboardCorners(
            grey, (cols, rows), flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
        if not found:
            refused.append((label, f"the {cols}x{rows} inner corners were not all found"))
            continue
        corners = cv2.cornerSubPix(grey, corners, (5, 5), (-1, -1), crit)
        obj_pts.append(obj)
        img_pts.append(corners.astype(np.float32))
        used.append(label)
    if len(used) < MIN_VIEWS:
        why = "; ".join(f"{lbl}: {msg}" for lbl, msg in refused[:5])
        raise CoreValueError(f"calibration needs at least {MIN_VIEWS} views showing the whole {cols}x{rows} board, "
                             f"got {len(used)} of {len(views)}" + (f" ({why})" if why else ""))
    assert size is not None
    rms, k, d, _, _ = cv2.calibrateCamera(obj_pts, img_pts, size, None, None)
    calib = CameraCalibration.from_intrinsics(size[0], size[1], k, np.asarray(d).ravel()[:5], name)
    return CalibrationResult(calib, float(rms), used, refused)
