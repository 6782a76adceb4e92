"""sensor_msgs/Image and CameraInfo to and from the vision core's arrays and calibration.

Encodings taken in: ``mono8``, ``bgr8``, ``rgb8``, ``bgra8``, ``rgba8`` and ``mono16`` (the top
8 bits); others (Bayer, YUV) are refused with :class:`ImageError`, which the node counts and drops.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt
from sensor_msgs.msg import CameraInfo, Image

from vision_localizer_pkg.core.calibration import CameraCalibration

__all__ = ["ENCODINGS", "ImageError", "calibration_from_info", "camera_info", "config_file", "grey_from_image",
           "image_message"]

_CHANNELS = {"mono8": 1, "bgr8": 3, "rgb8": 3, "bgra8": 4, "rgba8": 4, "mono16": 1}
ENCODINGS = tuple(_CHANNELS)


class ImageError(ValueError):
    """An image message the localizer cannot use (the message says why)."""


def config_file(name: str) -> Path:
    """A file of this package's installed ``config`` folder (the shipped arena file and calibration)."""
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory("vision_localizer_pkg")) / "config" / name


def grey_from_image(msg: Any) -> npt.NDArray[np.uint8]:
    """The image as an 8-bit grey array; :class:`ImageError` for an unusable message."""
    enc = str(msg.encoding)
    if enc not in _CHANNELS:
        raise ImageError(f"encoding {enc!r} is not supported (use one of {', '.join(ENCODINGS)})")
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    depth = 2 if enc == "mono16" else 1
    row = w * _CHANNELS[enc] * depth
    data = np.frombuffer(bytes(msg.data), dtype=np.uint8)
    if h <= 0 or w <= 0 or step < row or data.size != h * step:
        raise ImageError(f"{w}x{h} {enc} with step {step} needs {h * step} bytes, got {data.size}")
    rows = data.reshape(h, step)[:, :row]
    if enc == "mono16":
        big = bool(msg.is_bigendian)
        v = rows.reshape(h, w, 2).astype(np.uint16)
        return np.asarray(((v[..., 0] << 8 | v[..., 1]) if big else (v[..., 1] << 8 | v[..., 0])) >> 8, dtype=np.uint8)
    img = rows.reshape(h, w, _CHANNELS[enc]) if _CHANNELS[enc] > 1 else rows.reshape(h, w)
    code = {"bgr8": cv2.COLOR_BGR2GRAY, "rgb8": cv2.COLOR_RGB2GRAY, "bgra8": cv2.COLOR_BGRA2GRAY,
            "rgba8": cv2.COLOR_RGBA2GRAY}.get(enc)
    return np.ascontiguousarray(img if code is None else cv2.cvtColor(img, code), dtype=np.uint8)


def image_message(img: npt.NDArray[np.uint8], stamp: Any, frame_id: str) -> Any:
    """A ``mono8`` (2-D) or ``bgr8`` (3-D) Image message of ``img``."""
    msg = Image()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.height, msg.width = int(img.shape[0]), int(img.shape[1])
    msg.encoding = "mono8" if img.ndim == 2 else "bgr8"
    msg.is_bigendian = 0
    msg.step = int(img.shape[1]) * (1 if img.ndim == 2 else 3)
    msg.data = np.ascontiguousarray(img).tobytes()
    return msg


def camera_info(cal: CameraCalibration, stamp: Any, frame_id: str) -> Any:
    """The calibration as a CameraInfo message."""
    msg = CameraInfo()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.width, msg.height = cal.width, cal.height
    msg.distortion_model = "plumb_bob"
    msg.d = [float(v) for v in cal.d]
    msg.k = [float(v) for v in cal.k.ravel()]
    msg.r = [float(v) for v in cal.r.ravel()]
    msg.p = [float(v) for v in cal.p.ravel()]
    return msg


def calibration_from_info(msg: Any) -> CameraCalibration:
    """A CameraInfo as a calibration; :class:`ImageError` if it is not a calibrated plumb_bob camera."""
    d = list(msg.d)
    if msg.distortion_model != "plumb_bob" or len(d) != 5:
        raise ImageError(f"camera_info: distortion_model {msg.distortion_model!r} with {len(d)} coefficients; "
                         "expected plumb_bob (5)")
    k = np.asarray(msg.k, dtype=np.float64).reshape(3, 3)
    if not (k[0, 0] > 0 and k[1, 1] > 0):
        raise ImageError("camera_info: the camera matrix K is not set (an uncalibrated camera)")
    return CameraCalibration(int(msg.width), int(msg.height), str(msg.header.frame_id or "camera"), k,
                             np.asarray(d, dtype=np.float64), np.asarray(msg.r, dtype=np.float64).reshape(3, 3),
                             np.asarray(msg.p, dtype=np.float64).reshape(3, 4))
