"""A frame with what the locator found drawn on it (``locate --annotate``, the node's annotated image). ROS-free."""

from __future__ import annotations

import math

import cv2
import numpy as np
import numpy.typing as npt

from vision_localizer_pkg.core.locate import Frame, MarkerLocator

__all__ = ["annotate"]


def annotate(grey: npt.NDArray[np.uint8], frame: Frame, locator: MarkerLocator) -> npt.NDArray[np.uint8]:
    """The frame in colour with every detection outlined and labelled, each robot's axes (x red,
    y green) and the world origin's axes."""
    img = cv2.cvtColor(grey, cv2.COLOR_GRAY2BGR)
    arena, cal = locator.arena, locator.calibration
    for mid, c in frame.detections.items():
        colour = (0, 200, 0) if mid in arena.robots else (255, 160, 0) if mid in arena.floor else (0, 0, 255)
        pts = np.rint(c).astype(np.int32)
        cv2.polylines(img, [pts], True, colour, 1, cv2.LINE_AA)
        cv2.circle(img, (int(pts[0, 0]), int(pts[0, 1])), 3, colour, -1, cv2.LINE_AA)  # the top-left corner
        tag = f"robot {arena.robots[mid].robot_id}" if mid in arena.robots else f"floor {mid}" if mid in arena.floor \
            else f"? {mid}"
        cv2.putText(img, tag, (int(pts[:, 0].max()) + 4, int(pts[:, 1].min())), cv2.FONT_HERSHEY_SIMPLEX, 0.45,
                    colour, 1, cv2.LINE_AA)
    pose = frame.camera
    if pose is not None:
        rvec, _ = cv2.Rodrigues(pose.r_cw)
        cv2.drawFrameAxes(img, cal.k, cal.d, rvec, pose.t, 0.2, 2)
        for f in frame.robots:
            h = arena.robots[f.marker_id].height
            cy, sy = math.cos(f.yaw), math.sin(f.yaw)
            r_wr = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
            r_cr = pose.r_cw @ r_wr
            t_cr = pose.r_cw @ np.array([f.x, f.y, h]) + pose.t
            rv, _ = cv2.Rodrigues(r_cr)
            cv2.drawFrameAxes(img, cal.k, cal.d, rv, t_cr, 0.05, 1)
    y = 18
    for w in frame.warnings:
        cv2.putText(img, w[:110], (8, y), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 255), 1, cv2.LINE_AA)
        y += 16
    return np.asarray(img, dtype=np.uint8)
