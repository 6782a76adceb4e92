"""Disc collisions between robots and with the walls of a rectangular arena.

Robots are discs (radius 0.035 m by default). After every motion step ``Arena.resolve``
pushes overlapping discs apart and keeps every disc inside the walls, so robots never pass
through each other or through a wall, and counts contacts.

Resolution is an iterated projection, vectorised over all pairs (``N x N``; fine for the
tens of robots of an experiment). Each sweep finds every overlapping pair and moves the two
discs apart along the pair's contact normal until they are ``r_i + r_j`` (plus a skin of
1e-6 m) apart along it: half each when both are mobile, all of it by the mobile one when
the other is switched off (a static obstacle; two static discs are never moved). The moves
of a sweep are applied together (Jacobi, vectorised), then mobile discs are clamped into the
walls. In dense jams simultaneous pushes can cycle, so after ``jacobi_sweeps`` sweeps the
remaining overlapping pairs are resolved one after the other (Gauss-Seidel), each pair
seeing the moves before it. Sweeps repeat until nothing overlaps or ``max_iterations`` is
reached. Typical simulation steps (a few light contacts) finish in one or two sweeps. Coincident centres
get a direction that turns from sweep to sweep, so two discs clamped into the same corner
still find a way apart.

Contact normal: for a pair that was not in contact before the step and whose positions
before the step are given (``previous``), the normal is the direction between the discs
*before* the step; otherwise the current direction. So a disc that moved far enough in one
step to get past the other's centre is pushed back out on the side it came from, never
through.

Contacts: a pair is in contact when it overlapped before resolution or its discs are within
``contact_tolerance`` of touching after it; a contact is *new* when the pair was not in
contact at the previous step (a head-on push lasting many steps counts once). Likewise for
each robot and each of the four walls (order ``[x_min, x_max, y_min, y_max]``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt

from swarm_common.validate import CoreValueError, as_array, check_positive

__all__ = ["Arena", "ContactState", "Resolution"]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

_SKIN = 1e-6  # m: resolved pairs end this much beyond touching
_GOLDEN = math.pi * (3.0 - math.sqrt(5.0))  # rad: fallback directions for coincident centres
_JAM_TWIST = 0.2  # rad: largest turn of a push direction in sequential sweeps


@dataclass(frozen=True)
class ContactState:
    """Who touches whom now, and how many contacts have begun so far.

    Attributes:
        pairs: ``(N, N)`` symmetric bool, robots ``i`` and ``j`` in contact (diagonal false).
        walls: ``(N, 4)`` bool, robot touching wall ``[x_min, x_max, y_min, y_max]``.
        pair_count: ``(N, N)`` symmetric int64, number of contacts begun per robot pair.
        wall_count: ``(N,)`` int64, number of wall contacts begun per robot (all four walls).
    """

    pairs: BoolArray
    walls: BoolArray
    pair_count: IntArray
    wall_count: IntArray

    @property
    def n(self) -> int:
        """Number of robots."""
        return int(self.pairs.shape[0])

    @property
    def total_pair_contacts(self) -> int:
        """Robot-robot contacts begun so far (each pair counted once per contact)."""
        return int(np.triu(self.pair_count, 1).sum())

    @property
    def total_wall_contacts(self) -> int:
        """Robot-wall contacts begun so far."""
        return int(self.wall_count.sum())


@dataclass(frozen=True)
class Resolution:
    """Outcome of one ``Arena.resolve``.

    Attributes:
        positions: ``(N, 2)`` resolved positions (m).
        contacts: the updated contact state.
        new_pairs: ``(k, 2)`` int64 pairs ``(i, j)``, ``i < j``, whose contact began now.
        new_walls: ``(N,)`` int64, number of walls each robot began touching now.
        iterations: sweeps used.
        max_overlap: largest remaining overlap between discs that could be moved (m);
            0 unless the configuration could not be resolved within ``max_iterations``.
    """

    positions: FloatArray
    contacts: ContactState
    new_pairs: IntArray
    new_walls: IntArray
    iterations: int
    max_overlap: float


@dataclass(frozen=True, kw_only=True)
class Arena:
    """A rectangular walled arena for disc robots.

    Attributes:
        width: extent along x (m).
        height: extent along y (m).
        center: ``(x, y)`` of the arena centre (m).
        robot_radius: default disc radius (m).
        contact_tolerance: gap (m) under which two discs, or a disc and a wall, are in contact.
        max_iterations: cap on resolution sweeps per call.
        jacobi_sweeps: sweeps done simultaneously (vectorised) before switching to sequential
            (Gauss-Seidel) sweeps over the remaining overlapping pairs, which do not get stuck
            in the jams of dense clusters where simultaneous pushes can cycle.
    """

    width: float = 3.0
    height: float = 3.0
    center: tuple[float, float] = (0.0, 0.0)
    robot_radius: float = 0.035
    contact_tolerance: float = 1e-4
    max_iterations: int = 1000
    jacobi_sweeps: int = 30

    def __post_init__(self) -> None:
        for name in ("width", "height", "robot_radius", "contact_tolerance"):
            check_positive(name, getattr(self, name))
        as_array("center", self.center, shape=(2,))
        if not isinstance(self.max_iterations, int) or self.max_iterations < 1:
            raise CoreValueError(f"max_iterations: expected an integer >= 1, got {self.max_iterations!r}")
        if not isinstance(self.jacobi_sweeps, int) or self.jacobi_sweeps < 0:
            raise CoreValueError(f"jacobi_sweeps: expected an integer >= 0, got {self.jacobi_sweeps!r}")
        if 2.0 * self.robot_radius > min(self.width, self.height):
            raise CoreValueError(
                f"robot_radius: expected a disc that fits the arena ({self.width} x {self.height} m), "
                f"got {self.robot_radius!r}"
            )

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """``(x_min, x_max, y_min, y_max)`` of the walls (m)."""
        cx, cy = float(self.center[0]), float(self.center[1])
        return (cx - 0.5 * self.width, cx + 0.5 * self.width, cy - 0.5 * self.height, cy + 0.5 * self.height)

    def init_contacts(self, n: int) -> ContactState:
        """No contacts yet, for ``n`` robots (``n >= 0``)."""
        if not isinstance(n, int) or n < 0:
            raise CoreValueError(f"n: expected an integer >= 0, got {n!r}")
        return ContactState(
            pairs=np.zeros((n, n), dtype=bool),
            walls=np.zeros((n, 4), dtype=bool),
            pair_count=np.zeros((n, n), dtype=np.int64),
            wall_count=np.zeros(n, dtype=np.int64),
        )

    def resolve(
        self,
        positions: npt.ArrayLike,
        contacts: ContactState,
        *,
        previous: npt.ArrayLike | None = None,
        active: npt.ArrayLike | None = None,
        radii: npt.ArrayLike | None = None,
    ) -> Resolution:
        """Push discs apart and into the walls; update the contact state.

        Args:
            positions: ``(N, 2)`` disc centres after the motion step (m).
            contacts: the contact state after the previous step (from ``init_contacts`` or the
                previous ``Resolution``), for ``N`` robots.
            previous: ``(N, 2)`` centres before the motion step (m), for the contact normals
                of new contacts (see the module docstring); default: current directions.
            active: ``(N,)`` bool, robots that may be moved; switched-off robots (False) are
                static obstacles. Default: all active.
            radii: ``(N,)`` disc radii (m), default ``robot_radius`` for all.

        Returns:
            The resolved positions, contacts and diagnostics.
        """
        p = as_array("positions", positions, ndim=2)
        if p.shape[1] != 2:
            raise CoreValueError(f"positions: expected shape (N, 2), got {p.shape}")
        n = p.shape[0]
        if contacts.n != n:
            raise CoreValueError(f"contacts: expected a contact state for {n} robots, got {contacts.n}")
        r = self._radii(radii, n)
        mobile = self._active(active, n)
        prev = None if previous is None else as_array("previous", previous, shape=(n, 2))
        p = p.copy()

        x_min, x_max, y_min, y_max = self.bounds
        lo = np.column_stack([x_min + r, y_min + r])
        hi = np.column_stack([x_max - r, y_max - r])
        sum_r = r[:, None] + r[None, :]
        upper = np.triu(np.ones((n, n), dtype=bool), 1)
        movable = upper & (mobile[:, None] | mobile[None, :])
        # share of a push taken by i (row) and j (column)
        denom = np.maximum(mobile[:, None].astype(float) + mobile[None, :].astype(float), 1.0)
        share_i = mobile[:, None] / denom
        share_j = mobile[None, :] / denom
        fixed_normal, use_fixed = self._fixed_normals(prev, contacts, n)

        pre_overlap = self._distances(p)[1] < sum_r
        wall_pre = self._wall_touch(p, lo, hi, 0.0)
        p = np.where(mobile[:, None], np.clip(p, lo, hi), p)

        iterations = 0
        for iterations in range(1, self.max_iterations + 1):
            diff, dist = self._distances(p)
            over = movable & (dist < sum_r)
            if not np.any(over):
                break
            normal = self._normals(diff, dist, n, iterations)
            normal = np.where(use_fixed[:, :, None], fixed_normal, normal)
            if iterations <= self.jacobi_sweeps:
                pen = np.where(over, sum_r + _SKIN - np.einsum("ijk,ijk->ij", diff, normal), 0.0)
                push_i = -(pen * share_i)[:, :, None] * normal  # applied to row robot i
                push_j = (pen * share_j)[:, :, None] * normal  # applied to column robot j
                p = p + push_i.sum(axis=1) + push_j.sum(axis=0)
                p = np.where(mobile[:, None], np.clip(p, lo, hi), p)
            else:
                p = self._sequential_sweep(
                    p, over, normal, use_fixed, sum_r, share_i, share_j, lo, hi, iterations
                )
        _, dist = self._distances(p)
        max_overlap = float(np.max(np.where(movable, sum_r - dist, 0.0), initial=0.0))

        # contacts
        _, dist = self._distances(p)
        touch = upper & (pre_overlap | (dist <= sum_r + self.contact_tolerance))
        touch = touch | touch.T
        new = touch & ~contacts.pairs
        walls = wall_pre | self._wall_touch(p, lo, hi, self.contact_tolerance)
        new_walls = (walls & ~contacts.walls).sum(axis=1).astype(np.int64)
        state = replace(
            contacts,
            pairs=touch,
            walls=walls,
            pair_count=contacts.pair_count + new.astype(np.int64),
            wall_count=contacts.wall_count + new_walls,
        )
        new_pairs = np.argwhere(np.triu(new, 1)).astype(np.int64).reshape(-1, 2)
        return Resolution(
            positions=p,
            contacts=state,
            new_pairs=new_pairs,
            new_walls=new_walls,
            iterations=iterations,
            max_overlap=max(max_overlap, 0.0),
        )

    # -- helpers ----------------------------------------------------------------------------------
    @staticmethod
    def _sequential_sweep(
        p: FloatArray,
        over: BoolArray,
        normal: FloatArray,
        use_fixed: BoolArray,
        sum_r: FloatArray,
        share_i: FloatArray,
        share_j: FloatArray,
        lo: FloatArray,
        hi: FloatArray,
        sweep: int,
    ) -> FloatArray:
        """One Gauss-Seidel sweep over the overlapping pairs (each sees the moves before it).

        Push directions are turned by a small pair- and sweep-dependent angle (at most
        ``_JAM_TWIST``): a push along a turned direction still separates the pair, and it breaks
        the symmetric jams that exact normals cannot leave (e.g. a column of discs clamped
        against a wall pushing each other only along it).
        """
        q = p.copy()
        n = p.shape[0]
        for i, j in np.argwhere(over):
            d = q[j] - q[i]
            length = math.hypot(float(d[0]), float(d[1]))
            if length >= sum_r[i, j]:
                continue
            u = normal[i, j] if use_fixed[i, j] or length <= 1e-12 else d / length
            twist = _JAM_TWIST * math.sin(_GOLDEN * float(sweep * n * n + i * n + j))
            c, s = math.cos(twist), math.sin(twist)
            u = np.array([c * u[0] - s * u[1], s * u[0] + c * u[1]])
            pen = sum_r[i, j] + _SKIN - float(d @ u)
            if share_i[i, j] > 0.0:
                q[i] = np.clip(q[i] - pen * share_i[i, j] * u, lo[i], hi[i])
            if share_j[i, j] > 0.0:
                q[j] = np.clip(q[j] + pen * share_j[i, j] * u, lo[j], hi[j])
        return q

    def _radii(self, radii: npt.ArrayLike | None, n: int) -> FloatArray:
        if radii is None:
            return np.full(n, float(self.robot_radius))
        r = as_array("radii", radii, shape=(n,))
        if np.any(r <= 0.0) or np.any(2.0 * r > min(self.width, self.height)):
            raise CoreValueError(f"radii: expected positive radii that fit the arena, got {r!r}")
        return r

    @staticmethod
    def _active(active: npt.ArrayLike | None, n: int) -> BoolArray:
        if active is None:
            return np.ones(n, dtype=bool)
        a = np.asarray(active)
        if a.shape != (n,) or a.dtype.kind not in "bui":
            raise CoreValueError(f"active: expected ({n},) booleans, got {active!r}")
        return a.astype(bool)

    @staticmethod
    def _distances(p: FloatArray) -> tuple[FloatArray, FloatArray]:
        diff = p[None, :, :] - p[:, None, :]  # diff[i, j] = p_j - p_i
        return diff, np.sqrt(np.einsum("ijk,ijk->ij", diff, diff))

    @staticmethod
    def _normals(diff: FloatArray, dist: FloatArray, n: int, sweep: int = 0) -> FloatArray:
        """Unit vectors from i to j; spread directions turning with ``sweep`` for coincident centres."""
        idx = np.arange(n)
        ang = _GOLDEN * (idx[:, None] * n + idx[None, :] + sweep)
        fallback = np.stack([np.cos(ang), np.sin(ang)], axis=-1)
        ok = dist > 1e-12
        safe = np.where(ok, dist, 1.0)[:, :, None]
        return np.where(ok[:, :, None], diff / safe, fallback)

    def _fixed_normals(
        self, prev: FloatArray | None, contacts: ContactState, n: int
    ) -> tuple[FloatArray, BoolArray]:
        if prev is None:
            return np.zeros((n, n, 2)), np.zeros((n, n), dtype=bool)
        diff, dist = self._distances(prev)
        use = (~contacts.pairs) & (dist > 1e-12)
        return self._normals(diff, dist, n), use

    @staticmethod
    def _wall_touch(p: FloatArray, lo: FloatArray, hi: FloatArray, tol: float) -> BoolArray:
        x, y = p[:, 0], p[:, 1]
        return np.column_stack(
            [x <= lo[:, 0] + tol, x >= hi[:, 0] - tol, y <= lo[:, 1] + tol, y >= hi[:, 1] - tol]
        )
