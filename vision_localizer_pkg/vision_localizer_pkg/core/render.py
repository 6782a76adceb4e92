"""Overhead camera frames rendered from ground truth, by ray casting. ROS-free.

What the simulator's camera shows (:class:`OverheadRenderer`): a grey floor with the arena
file's floor markers on white paper; each robot as a dark cylinder (e-puck: radius 35 mm) up
to its marker's height, with the marker on a white paper square on top (centred, top edge
toward the robot's front); the camera (:class:`~camera_model.PinholeCamera`: the calibration's
intrinsics and plumb_bob distortion, any pose, e.g. 2 m up and tilted a few degrees); then
uneven light (a vignette and a gradient), optical blur (Gaussian), sensor noise (Gaussian)
and 8-bit quantisation. :meth:`OverheadRenderer.chessboard` renders a calibration board held
in front of the same camera.

Each pixel is the mean of ``supersample^2`` rays through it (anti-aliased edges, so that the
detector's sub-pixel corners are not biased by the pixel grid). A ray meets, nearest first, a
robot's top (the plane at its marker's height), its side (the cylinder) or the floor (z = 0);
the floor with its markers does not move, so it is cast once (:meth:`OverheadRenderer.background`),
and each frame only recasts the pixels around each robot. The geometry is this module's and
:mod:`camera_model`'s (numpy); OpenCV only draws the marker bit patterns
(``aruco.generateImageMarker``, the dictionary's definition) and blurs.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from swarm_common.validate import CoreValueError
from vision_localizer_pkg.core.arena_file import MarkerArena
from vision_localizer_pkg.core.camera_model import PinholeCamera

__all__ = ["FLOOR", "INK", "PAPER", "ROBOT_RADIUS", "ImageEffects", "OverheadRenderer", "board_image"]

FloatArray = npt.NDArray[np.float64]
F32 = npt.NDArray[np.float32]

#: grey levels (0-255) of the floor, the paper around markers, a marker's black, the robot's body
FLOOR, PAPER, INK, BODY = 120.0, 235.0, 25.0, 55.0
#: the e-puck's body radius (m)
ROBOT_RADIUS = 0.035
#: the white paper around a marker, as a multiple of the marker's side (a quiet zone of 0.2 side each way)
PAPER_MARGIN = 1.4


@dataclass(frozen=True)
class ImageEffects:
    """What degrades a frame: ``blur`` (Gaussian sigma, px), ``noise`` (grey levels, std),
    ``vignette`` (fractional light loss at the image corners) and ``gradient`` (fractional light
    change from the left edge to the right)."""

    blur: float = 0.8
    noise: float = 2.0
    vignette: float = 0.25
    gradient: float = 0.15

    def __post_init__(self) -> None:
        for name in ("blur", "noise", "vignette", "gradient"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise CoreValueError(f"{name}: expected a finite value >= 0, got {v!r}")
        if self.vignette >= 1.0 or self.gradient >= 1.0:
            raise CoreValueError("vignette, gradient: expected fractions below 1")


def _marker_cells(arena: MarkerArena, marker_id: int) -> F32:
    """The marker's cells (border included) as grey levels, row 0 at its top edge."""
    bits = math.isqrt(int(arena.aruco_dictionary().bytesList.shape[1]) * 8)  # e.g. 4 for 4x4
    cells = bits + 2
    img = cv2.aruco.generateImageMarker(arena.aruco_dictionary(), marker_id, cells, borderBits=1)
    return np.where(img > 127, PAPER, INK).astype(np.float32)


def _square_lookup(cells: F32, right: FloatArray, up: FloatArray, size: float) -> tuple[npt.NDArray[np.bool_], F32]:
    """Where ``(right, up)`` (m, from the marker's centre) falls on the marker, and its grey there."""
    n = cells.shape[0]
    inside = (np.abs(right) < 0.5 * size) & (np.abs(up) < 0.5 * size)
    col = np.clip(((right / size + 0.5) * n).astype(np.int64), 0, n - 1)
    row = np.clip(((0.5 - up / size) * n).astype(np.int64), 0, n - 1)
    return inside, cells[row, col]


class OverheadRenderer:
    """Frames of the arena seen by ``camera`` (module docstring)."""

    def __init__(self, camera: PinholeCamera, arena: MarkerArena, effects: ImageEffects | None = None,
                 supersample: int = 2) -> None:
        if supersample < 1:
            raise CoreValueError(f"supersample: expected an integer >= 1, got {supersample!r}")
        self.camera = camera
        self.arena = arena
        self.effects = effects or ImageEffects()
        self.ss = int(supersample)
        self._cells = {mid: _marker_cells(arena, mid) for mid in [*arena.floor, *arena.robots]}
        h, w = camera.height, camera.width
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
        dx = (xx - 0.5 * w) / (0.5 * w)
        dy = (yy - 0.5 * h) / (0.5 * h)
        e = self.effects
        self.light = ((1.0 - e.vignette * 0.5 * (dx * dx + dy * dy)) * (1.0 + 0.5 * e.gradient * dx)).astype(np.float32)
        self._background: F32 | None = None

    # -- rays ------------------------------------------------------------------------------
    def _samples(self, u0: int, u1: int, v0: int, v1: int) -> tuple[FloatArray, FloatArray]:
        """Sub-pixel sample positions of the pixels ``[u0, u1) x [v0, v1)``: ``(rows, cols, ss^2)`` each."""
        s = self.ss
        off = (np.arange(s) + 0.5) / s - 0.5
        uu = np.arange(u0, u1, dtype=np.float64)[None, :, None, None] + off[None, None, None, :]
        vv = np.arange(v0, v1, dtype=np.float64)[:, None, None, None] + off[None, None, :, None]
        uu, vv = np.broadcast_arrays(uu, vv)
        shape = (v1 - v0, u1 - u0, s * s)
        return uu.reshape(shape), vv.reshape(shape)

    def _floor(self, hit: FloatArray) -> F32:
        """Grey of the floor at world points ``(..., 2)``."""
        out = np.full(hit.shape[:-1], FLOOR, dtype=np.float32)
        for mid, m in self.arena.floor.items():
            right, up = hit[..., 0] - m.x, hit[..., 1] - m.y
            paper = (np.abs(right) < 0.5 * PAPER_MARGIN * m.size) & (np.abs(up) < 0.5 * PAPER_MARGIN * m.size)
            out[paper] = PAPER
            inside, grey = _square_lookup(self._cells[mid], right, up, m.size)
            out[inside] = grey[inside]
        return out

    def background(self) -> F32:
        """The floor and its markers, as the camera sees them without robots (before light, blur and
        noise); cast once."""
        if self._background is None:
            cam = self.camera
            rows = []
            step = max(1, 200_000 // (cam.width * self.ss * self.ss))  # image rows per batch (bounded memory)
            for v0 in range(0, cam.height, step):
                v1 = min(cam.height, v0 + step)
                uu, vv = self._samples(0, cam.width, v0, v1)
                d = cam.rays(uu, vv)
                t = -cam.centre[2] / d[..., 2]
                hit = cam.centre[:2] + t[..., None] * d[..., :2]
                grey = self._floor(hit)
                grey[~(t > 0)] = 0.0  # rays that never reach the floor (a camera looking above the horizon)
                rows.append(grey.mean(axis=-1))
            self._background = np.concatenate(rows, axis=0).astype(np.float32)
        return self._background

    def _robot_box(self, x: float, y: float, height: float, paper: float) -> tuple[int, int, int, int] | None:
        """The pixel box that holds the robot (its base, its top and its paper), or None if off-image."""
        reach = max(ROBOT_RADIUS, 0.5 * math.sqrt(2.0) * paper) + 0.005
        ang = np.linspace(0.0, 2.0 * math.pi, 16, endpoint=False)
        ring = np.column_stack([x + reach * np.cos(ang), y + reach * np.sin(ang)])
        pts = np.concatenate([np.column_stack([ring, np.zeros(16)]), np.column_stack([ring, np.full(16, height)])])
        px = self.camera.project(pts)
        if not np.all(np.isfinite(px)):
            return None
        cam = self.camera
        u0, v0 = np.floor(px.min(axis=0)).astype(int) - 2
        u1, v1 = np.ceil(px.max(axis=0)).astype(int) + 3
        u0, v0, u1, v1 = max(0, u0), max(0, v0), min(cam.width, u1), min(cam.height, v1)
        return None if u0 >= u1 or v0 >= v1 else (int(u0), int(v0), int(u1), int(v1))

    def _robot(self, img: F32, marker_id: int, x: float, y: float, yaw: float) -> None:
        m = self.arena.robots[marker_id]
        paper = PAPER_MARGIN * m.size
        box = self._robot_box(x, y, m.height, paper)
        if box is None:
            return
        u0, v0, u1, v1 = box
        cam = self.camera
        uu, vv = self._samples(u0, u1, v0, v1)
        d = cam.rays(uu, vv)
        c = cam.centre
        region = img[v0:v1, u0:u1]
        # the floor under these samples (the background is per pixel: recast at the samples)
        t_floor = -c[2] / d[..., 2]
        grey = self._floor(c[:2] + t_floor[..., None] * d[..., :2])
        best = np.where(t_floor > 0, t_floor, np.inf)
        # the cylinder's side: |c_xy + t d_xy - p|^2 = r^2, nearest root with 0 <= z <= height
        ox, oy = c[0] - x, c[1] - y
        a = d[..., 0] ** 2 + d[..., 1] ** 2
        b = 2.0 * (ox * d[..., 0] + oy * d[..., 1])
        q = ox * ox + oy * oy - ROBOT_RADIUS ** 2
        disc = b * b - 4.0 * a * q
        with np.errstate(invalid="ignore", divide="ignore"):
            t_side = (-b - np.sqrt(disc)) / (2.0 * a)
        z_side = c[2] + t_side * d[..., 2]
        side = (disc > 0) & (t_side > 0) & (z_side >= 0.0) & (z_side <= m.height) & (t_side < best)
        grey[side] = BODY
        best = np.where(side, t_side, best)
        # the top: the body's disc and the paper with the marker, in the plane z = height
        t_top = (m.height - c[2]) / d[..., 2]
        hx, hy = c[0] + t_top * d[..., 0] - x, c[1] + t_top * d[..., 1] - y
        cy_, sy_ = math.cos(yaw), math.sin(yaw)
        fwd, left = cy_ * hx + sy_ * hy, -sy_ * hx + cy_ * hy  # robot frame: x forward, y left
        near = (t_top > 0) & (t_top <= best)
        disc_top = near & (hx * hx + hy * hy <= ROBOT_RADIUS ** 2)
        grey[disc_top] = BODY
        on_paper = near & (np.abs(fwd) < 0.5 * paper) & (np.abs(left) < 0.5 * paper)
        grey[on_paper] = PAPER
        inside, mg = _square_lookup(self._cells[marker_id], -left, fwd, m.size)  # marker right = -y, up = +x
        mark = on_paper & inside
        grey[mark] = mg[mark]
        region[:] = grey.mean(axis=-1)

    # -- frames ----------------------------------------------------------------------------
    def render(self, robots: Iterable[tuple[int, float, float, float]],
               rng: np.random.Generator) -> npt.NDArray[np.uint8]:
        """A mono8 frame with the robots ``(robot_id, x, y, yaw)`` (m, rad; robots without a marker in
        the arena file are not drawn)."""
        img = self.background().copy()
        by_robot = {m.robot_id: mid for mid, m in self.arena.robots.items()}
        # farthest first, so a nearer robot's body covers a farther one's where they overlap in the image
        order = sorted(((rid, x, y, yaw) for rid, x, y, yaw in robots if rid in by_robot),
                       key=lambda r: -float(np.hypot(r[1] - self.camera.centre[0], r[2] - self.camera.centre[1])))
        for rid, x, y, yaw in order:
            self._robot(img, by_robot[rid], float(x), float(y), float(yaw))
        return self._finish(img, rng)

    def _finish(self, img: F32, rng: np.random.Generator) -> npt.NDArray[np.uint8]:
        e = self.effects
        out = img * self.light
        if e.blur > 0:
            out = cv2.GaussianBlur(out, (0, 0), e.blur)
        if e.noise > 0:
            out = out + rng.standard_normal(out.shape, dtype=np.float32) * np.float32(e.noise)
        return np.clip(np.rint(out), 0, 255).astype(np.uint8)

    def chessboard(self, board: tuple[int, int], square: float, r_wb: FloatArray, origin: FloatArray,
                   rng: np.random.Generator) -> npt.NDArray[np.uint8]:
        """A frame of a chessboard of ``board = (cols, rows)`` inner corners and ``square`` (m), its
        top-left square's outer corner at world ``origin`` and its (along-cols, along-rows, normal)
        axes the columns of ``r_wb``; nothing else in view (a white wall behind)."""
        cam = self.camera
        uu, vv = self._samples(0, cam.width, 0, cam.height)
        d = cam.rays(uu, vv)
        nrm = r_wb[:, 2]
        t = ((origin - cam.centre) @ nrm) / (d @ nrm)
        hit = cam.centre + t[..., None] * d - origin
        a, b = hit @ r_wb[:, 0], hit @ r_wb[:, 1]
        grey = board_image(a, b, board, square)
        grey[~(t > 0)] = PAPER
        return self._finish(grey.mean(axis=-1).astype(np.float32), rng)


def board_image(a: FloatArray, b: FloatArray, board: tuple[int, int], square: float) -> F32:
    """Grey of a chessboard with ``board`` inner corners at board coordinates ``(a, b)`` (m): squares
    ``(cols + 1) x (rows + 1)``, the first black, a white margin of one square around."""
    cols, rows = board
    i, j = np.floor(a / square), np.floor(b / square)
    on = (i >= 0) & (i <= cols) & (j >= 0) & (j <= rows)
    black = on & (((i + j) % 2) == 0)
    out = np.full(a.shape, PAPER, dtype=np.float32)
    out[black] = INK
    return out
