"""The scene of a run, ROS-free: what ``/swarm/markers`` draws at one instant (numpy only).

``build_scene`` turns one instant of a run (the true poses, the goal, each agent's estimate of
the formation statistics, the radio links heard lately, the targets and the swarm's estimates
of them) into a list of ``Shape``: plain descriptions that ``scene_node`` converts to
``visualization_msgs/Marker`` one for one (the namespaces below are the markers' ``ns``, so a
viewer can switch each layer on and off):

- ``robots``: each robot's body, a disc of the robot's radius at its centre (grey when switched off);
- ``heading``: each robot's heading, an arrow from its centre past its reference point;
- ``ids``: each robot's id above it (text);
- ``goal``: the goal's 2-sigma ellipse (``formation.centroid_and_covariance`` of ``f*``) and centroid;
- ``formation``: the current ellipse and centroid, of the active robots' true reference points;
- ``agent_view``: each agent's estimated ellipse (of its ``f_hat``), thin, in its robot's colour;
- ``links``: one segment per pair of robots of which one heard the other lately;
- ``targets``: each target's true position;
- ``target_estimate``: per target, the mean of the agents' estimates and the 2-sigma ellipse of
  their mean covariance.

Coordinates are the arena's (m, REP 103); ``z`` is up. Ellipses: the points ``mu + k R sqrt(W) u``
on the unit circle ``u``, with ``C = R W R^T`` (``numpy.linalg.eigh``), so each point ``p``
satisfies ``(p - mu)^T C^-1 (p - mu) = k^2``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from swarm_agent_pkg.core import formation, motion

FloatArray = npt.NDArray[np.float64]
RGBA = tuple[float, float, float, float]

#: the robots' colours (matplotlib's tab10), by position in the id order
PALETTE: tuple[RGBA, ...] = tuple((r / 255.0, g / 255.0, b / 255.0, 1.0) for r, g, b in (
    (31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
    (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207)))
OFF: RGBA = (0.55, 0.55, 0.55, 0.6)
GOAL: RGBA = (0.10, 0.62, 0.47, 1.0)
NOW: RGBA = (0.85, 0.37, 0.01, 1.0)
LINK: RGBA = (0.30, 0.30, 0.30, 0.5)
TARGET: RGBA = (0.0, 0.0, 0.0, 1.0)
ESTIMATE: RGBA = (0.83, 0.15, 0.50, 1.0)
SIGMA = 2.0  # the ellipses' size in standard deviations
ELLIPSE_POINTS = 25  # closed: the last point is the first (24 segments: within 0.9 % of the radius)
VIEW_POINTS = 17  # the agents' views, one per agent: thinner lines, fewer points (16 segments: 2 %)


@dataclass(frozen=True)
class Shape:
    """One drawable thing.

    Attributes:
        ns, id: its layer and its number in the layer (unique together).
        kind: ``disc`` (a flat cylinder: ``scale`` = diameter, diameter, height), ``arrow``
            (``scale`` = length, shaft width, head width, pointing along ``pose``'s yaw),
            ``sphere`` (``scale`` = diameters), ``text`` (``scale[2]`` = height),
            ``line_strip`` / ``line_list`` (``points``; ``scale[0]`` = line width).
        color: RGBA in [0, 1].
        pose: ``(x, y, yaw)`` (m, rad) of its origin; ``z`` below.
        z: height of its origin (m).
        points: ``(k, 2)`` for the line kinds, in the arena frame (``pose`` is then the origin).
        text: for ``text``.
    """

    ns: str
    id: int
    kind: str
    color: RGBA
    pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    z: float = 0.0
    points: FloatArray | None = None
    text: str = ""


@dataclass
class SceneInput:
    """One instant of a run (everything in SI).

    Attributes:
        ids, active: robot ids ``(R,)`` and whether each is switched on.
        poses: ``(R, 3)`` true ``(x, y, theta)`` of the centres.
        h: reference-point offset (m) ahead of the axle (0: point robots).
        radius: the robots' radius (m).
        goal: ``f*`` (5,) or None.
        views: each agent's estimated statistics ``f_hat`` (5,), by robot id.
        links: pairs ``(sender, receiver)`` heard lately (either order; drawn once).
        targets: ``{target id: (x, y)}`` true positions.
        target_estimates: ``{target id: [(mean (2,), covariance (2, 2)), ...]}``, one per agent.
    """

    ids: Sequence[int]
    active: Sequence[bool]
    poses: npt.ArrayLike
    h: float = motion.DEFAULT_OFFSET
    radius: float = 0.035
    goal: npt.ArrayLike | None = None
    views: Mapping[int, npt.ArrayLike] = field(default_factory=dict)
    links: Iterable[tuple[int, int]] = ()
    targets: Mapping[int, tuple[float, float]] = field(default_factory=dict)
    target_estimates: Mapping[int, Sequence[tuple[npt.ArrayLike, npt.ArrayLike]]] = field(default_factory=dict)


def ellipse(mu: npt.ArrayLike, cov: npt.ArrayLike, *, k: float = SIGMA,
            points: int = ELLIPSE_POINTS) -> FloatArray | None:
    """The ``k``-sigma ellipse of a 2-D Gaussian, ``(points, 2)``, closed; None if ``cov`` is not
    finite and positive semi-definite (within rounding)."""
    m = np.asarray(mu, dtype=float).reshape(2)
    c = np.asarray(cov, dtype=float).reshape(2, 2)
    if not (math.isfinite(m.sum()) and math.isfinite(c.sum())):
        return None
    w, v = np.linalg.eigh(0.5 * (c + c.T))
    if w[0] < -1e-12 * max(1.0, abs(float(w[1]))):
        return None
    out: FloatArray = m + k * (_circle(points) * np.sqrt(np.clip(w, 0.0, None))) @ v.T
    return out


_CIRCLES: dict[int, FloatArray] = {}


def _circle(points: int) -> FloatArray:
    """``points`` points of the unit circle, closed (cached: the scene needs a dozen a frame)."""
    if points not in _CIRCLES:
        a = np.linspace(0.0, 2.0 * math.pi, points)
        _CIRCLES[points] = np.column_stack([np.cos(a), np.sin(a)])
    return _CIRCLES[points]


def moment_ellipse(f: npt.ArrayLike, *, k: float = SIGMA, points: int = ELLIPSE_POINTS) -> FloatArray | None:
    """The ``k``-sigma ellipse of the moments ``f = [x, y, x^2, xy, y^2]``
    (``formation.centroid_and_covariance``); None for moments no formation has."""
    f = np.asarray(f, dtype=float).reshape(5)
    if not math.isfinite(f.sum()):
        return None
    mu, cov = formation.centroid_and_covariance(f)
    return ellipse(mu, cov, k=k, points=points)


def moment_ellipses(fs: npt.ArrayLike, *, k: float = SIGMA, points: int = ELLIPSE_POINTS) -> list[FloatArray | None]:
    """``moment_ellipse`` of each row of ``fs`` (``(n, 5)``) with one batched eigendecomposition
    (a scene has a dozen: one ``eigh`` call each cost more than the rest of the scene)."""
    f = np.asarray(fs, dtype=float).reshape(-1, 5)
    if f.shape[0] == 0:
        return []
    mu = f[:, :2]
    cov = np.empty((f.shape[0], 2, 2))
    cov[:, 0, 0] = f[:, 2] - mu[:, 0] ** 2
    cov[:, 0, 1] = cov[:, 1, 0] = f[:, 3] - mu[:, 0] * mu[:, 1]
    cov[:, 1, 1] = f[:, 4] - mu[:, 1] ** 2
    finite = np.isfinite(f).all(axis=1)
    cov[~finite] = 0.0
    w, v = np.linalg.eigh(cov)
    ok = finite & (w[:, 0] >= -1e-12 * np.maximum(1.0, np.abs(w[:, 1])))
    pts = mu[:, None, :] + k * np.einsum("pj,nj,nij->npi", _circle(points), np.sqrt(np.clip(w, 0.0, None)), v)
    return [pts[i] if ok[i] else None for i in range(f.shape[0])]


def current_statistics(poses: npt.ArrayLike, active: npt.ArrayLike, h: float) -> FloatArray | None:
    """``f`` of the active robots' true reference points (``h`` ahead of the centres; 0: the
    centres), or None when no active robot has a finite pose."""
    p = np.asarray(poses, dtype=float).reshape(-1, 3)
    on = np.asarray(active, dtype=bool).reshape(-1) & np.all(np.isfinite(p), axis=1)
    if not np.any(on):
        return None
    ref = motion.reference_point(p[on], offset=h) if h > 0.0 else p[on][:, :2]
    return formation.statistics(ref)


def colour(index: int) -> RGBA:
    return PALETTE[index % len(PALETTE)]


def _ellipse_shapes(ns: str, ident: int, pts: FloatArray | None, centre: FloatArray | None, color: RGBA,
                    width: float) -> list[Shape]:
    out = []
    if pts is not None:
        out.append(Shape(ns, ident, "line_strip", color, scale=(width, 0.0, 0.0), z=0.002, points=pts))
    if centre is not None:
        out.append(Shape(ns, ident + 1, "sphere", color, pose=(float(centre[0]), float(centre[1]), 0.0),
                         scale=(0.02, 0.02, 0.02), z=0.01))
    return out


def build_scene(s: SceneInput) -> list[Shape]:
    """Every shape of the instant ``s`` (module docstring)."""
    ids = [int(i) for i in s.ids]
    poses = np.asarray(s.poses, dtype=float).reshape(len(ids), 3)
    active = np.asarray(s.active, dtype=bool).reshape(len(ids))
    index = {k: i for i, k in enumerate(ids)}
    out: list[Shape] = []
    d = 2.0 * s.radius
    for i, k in enumerate(ids):
        x, y, th = (float(v) for v in poses[i])
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(th)):
            continue
        c = colour(i) if active[i] else OFF
        out.append(Shape("robots", k, "disc", c, pose=(x, y, th), scale=(d, d, 0.03), z=0.015))
        out.append(Shape("heading", k, "arrow", (0.1, 0.1, 0.1, 1.0) if active[i] else OFF, pose=(x, y, th),
                         scale=(max(s.radius, s.h) + 0.02, 0.008, 0.016), z=0.035))
        out.append(Shape("ids", k, "text", (0.1, 0.1, 0.1, 1.0), pose=(x, y, 0.0), scale=(0.0, 0.0, 0.04),
                         z=0.08, text=str(k)))
    big: list[tuple[str, FloatArray, RGBA]] = []  # the goal's and the current ellipse
    if s.goal is not None:
        big.append(("goal", np.asarray(s.goal, dtype=float).reshape(5), GOAL))
    f_now = current_statistics(poses, active, s.h)
    if f_now is not None:
        big.append(("formation", f_now, NOW))
    for (ns, f, c), pts in zip(big, moment_ellipses([f for _, f, _ in big]), strict=True):
        out += _ellipse_shapes(ns, 0, pts, f[:2] if np.all(np.isfinite(f[:2])) else None, c, 0.008)
    views = [k for k in sorted(s.views) if k in index]
    fv = np.array([np.asarray(s.views[k], dtype=float).reshape(5) for k in views]).reshape(len(views), 5)
    for k, pts in zip(views, moment_ellipses(fv, points=VIEW_POINTS), strict=True):
        out += _ellipse_shapes("agent_view", k * 2, pts, None, colour(index[k]), 0.003)
    pairs = sorted({(min(a, b), max(a, b)) for a, b in s.links if a != b and a in index and b in index})
    seg = [poses[index[p], :2] for pair in pairs for p in pair]
    if seg and np.all(np.isfinite(seg)):
        out.append(Shape("links", 0, "line_list", LINK, scale=(0.004, 0.0, 0.0), z=0.001, points=np.array(seg)))
    for t in sorted(s.targets):
        x, y = s.targets[t]
        out.append(Shape("targets", t, "sphere", TARGET, pose=(float(x), float(y), 0.0), scale=(0.04, 0.04, 0.04),
                         z=0.02))
    for t in sorted(s.target_estimates):
        est = [(np.asarray(m, dtype=float).reshape(2), np.asarray(c, dtype=float).reshape(2, 2))
               for m, c in s.target_estimates[t]]
        est = [(m, c) for m, c in est if np.all(np.isfinite(m)) and np.all(np.isfinite(c))]
        if est:
            mu = np.mean([m for m, _ in est], axis=0)
            cov = np.mean([c for _, c in est], axis=0)
            out += _ellipse_shapes("target_estimate", 2 * t, ellipse(mu, cov), mu, ESTIMATE, 0.004)
    return out
