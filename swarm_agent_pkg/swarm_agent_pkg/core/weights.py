"""Consensus edge weights and their convergence speed (thesis Ch. 3).

A weighting scheme turns a graph (a symmetric 0/1 ``n x n`` adjacency; any nonzero
off-diagonal entry marks an edge, the diagonal is ignored) into a symmetric ``n x n`` weight
matrix ``W`` with ``W[i, j] = W[j, i]`` on edges and 0 elsewhere (zero diagonal). Its quality
is the normalised time constant ``tau = lambda_max(L) / lambda_2(L)`` of the Laplacian
``L = D - W`` (dimensionless, ``>= 1``; 1 only for the complete graph with equal weights):
invariant to scaling ``W``, smaller is faster (:func:`tau_of`).

Schemes (name in :data:`SCHEMES` and :func:`edge_weight`):

* ``equal``: ``a_ij = 1``;
* ``distance``: ``a_ij = |p_i - p_j|`` (distance-proportional);
* ``inverse_degree``: ``a_ij = 1 / (d_i + d_j)``;
* ``metropolis``: ``a_ij = 1 / (1 + max(d_i, d_j))``;
* ``inverse_distance``: ``a_ij = 1 / |p_i - p_j|`` (a bad scheme, Fig 3.7);
* ``degree_sum``: ``a_ij = d_i + d_j`` (a bad scheme, Fig 3.7);
* ``optimal`` / ``optimal_nonnegative``: the centralized LMI optimum (:func:`optimal_lmi`).

The first six are decentralized: :func:`edge_weight` gives the weight of one link from what
its two ends know (both degrees, their distance), and both ends compute the same float.

Distances: Euclidean between rows of ``positions`` (``n x d``, any length unit), or any
symmetric distance matrix passed as ``distances`` (e.g. the arc distances of points on a ring
from :func:`ring_distances`; radians).

For the k-regular ring the optimum is circulant and is found by the linear program (3.5)
(:func:`circulant_lp`), much faster than the LMI.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np
import numpy.typing as npt

from swarm_agent_pkg.core.graph import is_connected, laplacian, spectrum
from swarm_agent_pkg.core.graph_models import (
    DegreeHistogram,
    RingGraph,
    angular_distance,
    degree_sequence_graph,
    havel_hakimi,
    is_graphical,
    random_ring_radius_graph,
    ring_distances,
    ring_lattice,
    triangular_degree_graph,
    triangular_degree_histogram,
    watts_strogatz,
)
from swarm_common.validate import CoreValueError, as_array, as_symmetric

__all__ = [
    "EDGE_SCHEMES",
    "SCHEMES",
    "CirculantOptimum",
    "DegreeHistogram",
    "OptimalWeights",
    "RingGraph",
    "Scheme",
    "WeightOptimizationError",
    "angular_distance",
    "circulant_eigenvalues",
    "circulant_lp",
    "circulant_weights",
    "degree_sequence_graph",
    "degree_sum",
    "distance_proportional",
    "edge_weight",
    "edge_weights",
    "equal",
    "haar_basis",
    "havel_hakimi",
    "inverse_degree",
    "inverse_distance",
    "is_graphical",
    "metropolis",
    "optimal_lmi",
    "pairwise_distances",
    "random_ring_radius_graph",
    "ring_distances",
    "ring_lattice",
    "tau_of",
    "triangular_degree_graph",
    "triangular_degree_histogram",
    "watts_strogatz",
]

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


class WeightOptimizationError(RuntimeError):
    """The LMI or LP solver did not return an optimal solution."""


# --------------------------------------------------------------------------- helpers


def _edge_mask(adjacency: object) -> BoolArray:
    """Boolean ``n x n`` edge mask (nonzero off-diagonal entries) of a symmetric adjacency."""
    a = as_symmetric("adjacency", adjacency)
    if a.shape[0] < 1:
        raise CoreValueError(f"adjacency: expected at least one node, got shape {a.shape}")
    mask: BoolArray = a != 0.0
    np.fill_diagonal(mask, False)
    return mask


def _degrees(mask: BoolArray) -> FloatArray:
    out: FloatArray = mask.sum(axis=1).astype(np.float64)
    return out


def pairwise_distances(positions: object) -> FloatArray:
    """Euclidean distances between the rows of ``positions``.

    Args:
        positions: ``n x d`` positions (one row per agent), any length unit; a 1-D array is
            read as ``n`` points on a line.

    Returns:
        ``n x n`` symmetric distance matrix, same unit, zero diagonal.
    """
    p = as_array("positions", positions)
    if p.ndim == 1:
        p = p[:, None]
    if p.ndim != 2:
        raise CoreValueError(f"positions: expected an n x d array, got shape {p.shape}")
    diff = p[:, None, :] - p[None, :, :]
    out: FloatArray = np.sqrt(np.einsum("ijk,ijk->ij", diff, diff))
    return out


def _distances(n: int, positions: object | None, distances: object | None) -> FloatArray:
    if (positions is None) == (distances is None):
        raise CoreValueError(
            "positions/distances: expected exactly one of them, got "
            f"{'both' if positions is not None else 'neither'}"
        )
    if positions is not None:
        p = as_array("positions", positions)
        if p.shape[0] != n:
            raise CoreValueError(f"positions: expected {n} rows (one per node), got shape {p.shape}")
        return pairwise_distances(p)
    d = as_symmetric("distances", distances, n)
    if np.any(d < 0.0):
        raise CoreValueError(f"distances: expected nonnegative distances, got min {d.min():.6g}")
    return d


def _pairwise(mask: BoolArray, values: FloatArray) -> FloatArray:
    out: FloatArray = np.where(mask, values, 0.0)
    return out


# --------------------------------------------------------------------------- heuristic schemes


def equal(adjacency: object) -> FloatArray:
    """Equal weights: ``a_ij = 1`` on every edge.

    Args:
        adjacency: ``n x n`` symmetric adjacency (nonzero off-diagonal = edge).

    Returns:
        ``n x n`` symmetric 0/1 weights.
    """
    return _edge_mask(adjacency).astype(np.float64)


def distance_proportional(
    adjacency: object, positions: object | None = None, *, distances: object | None = None
) -> FloatArray:
    """Distance-proportional weights ``a_ij = |p_i - p_j|`` (thesis Sec. 3.2).

    Give either ``positions`` (Euclidean distance) or ``distances`` (any metric; for points
    on a ring pass ``ring_distances(angles)`` for arc distance, or positions on the unit circle
    for chord distance).

    Args:
        adjacency: ``n x n`` symmetric adjacency.
        positions: ``n x d`` positions, any length unit.
        distances: ``n x n`` symmetric nonnegative distances, same role.

    Returns:
        ``n x n`` symmetric weights in the unit of the distances.
    """
    mask = _edge_mask(adjacency)
    return _pairwise(mask, _distances(mask.shape[0], positions, distances))


def inverse_distance(
    adjacency: object, positions: object | None = None, *, distances: object | None = None
) -> FloatArray:
    """Inverse-distance weights ``a_ij = 1 / |p_i - p_j|`` (a bad scheme, Fig 3.7).

    Args:
        adjacency: ``n x n`` symmetric adjacency.
        positions: ``n x d`` positions, any length unit.
        distances: ``n x n`` symmetric nonnegative distances, instead of ``positions``.

    Returns:
        ``n x n`` symmetric weights, 1 / (unit of the distances).

    Raises:
        CoreValueError: if two linked nodes are at distance 0.
    """
    mask = _edge_mask(adjacency)
    d = _distances(mask.shape[0], positions, distances)
    if np.any(mask & (d <= 0.0)):
        i, j = np.argwhere(mask & (d <= 0.0))[0]
        raise CoreValueError(f"distances: expected linked nodes at distance > 0, got 0 for edge ({i}, {j})")
    with np.errstate(divide="ignore"):
        inv = np.where(mask, 1.0 / np.where(mask, d, 1.0), 0.0)
    return inv


def inverse_degree(adjacency: object) -> FloatArray:
    """Inverse-degree weights ``a_ij = 1 / (d_i + d_j)`` (thesis Sec. 3.2).

    ``d_i`` is the number of neighbours of node ``i`` ("the reciprocal of the total number of
    agents the two agents are in communication with").

    Args:
        adjacency: ``n x n`` symmetric adjacency.

    Returns:
        ``n x n`` symmetric weights.
    """
    mask = _edge_mask(adjacency)
    deg = _degrees(mask)
    s = deg[:, None] + deg[None, :]
    return _pairwise(mask, 1.0 / np.where(mask, s, 1.0))


def metropolis(adjacency: object) -> FloatArray:
    """Metropolis weights ``a_ij = 1 / (1 + max(d_i, d_j))``.

    Args:
        adjacency: ``n x n`` symmetric adjacency.

    Returns:
        ``n x n`` symmetric weights.
    """
    mask = _edge_mask(adjacency)
    deg = _degrees(mask)
    return _pairwise(mask, 1.0 / (1.0 + np.maximum(deg[:, None], deg[None, :])))


def degree_sum(adjacency: object) -> FloatArray:
    """Degree-sum weights ``a_ij = d_i + d_j`` (a bad scheme, Fig 3.7).

    Args:
        adjacency: ``n x n`` symmetric adjacency.

    Returns:
        ``n x n`` symmetric weights.
    """
    mask = _edge_mask(adjacency)
    deg = _degrees(mask)
    return _pairwise(mask, deg[:, None] + deg[None, :])


#: the schemes :func:`edge_weight` knows (decentralized: computed by the two ends of a link)
EDGE_SCHEMES: tuple[str, ...] = (
    "equal",
    "distance",
    "inverse_degree",
    "metropolis",
    "inverse_distance",
    "degree_sum",
)


def _check_degree(name: str, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or int(value) < 1:
        raise CoreValueError(f"{name}: expected a neighbour count (integer >= 1), got {value!r}")
    return int(value)


def edge_weight(scheme: str, d_i: int, d_j: int, distance: float | None = None) -> float:
    """The weight of one link from what its two ends know.

    Both ends call this with their own and the other's degree (in either order) and their
    common distance; the result is symmetric bit for bit, so the weight matrix is symmetric.

    Args:
        scheme: one of :data:`EDGE_SCHEMES`.
        d_i: number of neighbours of one end (``>= 1``).
        d_j: number of neighbours of the other end (``>= 1``).
        distance: distance between the ends (``>= 0``; ``> 0`` for ``inverse_distance``);
            required by ``distance`` and ``inverse_distance``, ignored otherwise.

    Returns:
        The weight ``a_ij = a_ji``.
    """
    if scheme not in EDGE_SCHEMES:
        raise CoreValueError(f"scheme: expected one of {', '.join(EDGE_SCHEMES)}, got {scheme!r}")
    di = _check_degree("d_i", d_i)
    dj = _check_degree("d_j", d_j)
    if scheme == "equal":
        return 1.0
    if scheme == "inverse_degree":
        return 1.0 / float(di + dj)
    if scheme == "metropolis":
        return 1.0 / float(1 + max(di, dj))
    if scheme == "degree_sum":
        return float(di + dj)
    if distance is None:
        raise CoreValueError(f"distance: expected the link length for scheme {scheme!r}, got None")
    dist = float(distance)
    if not math.isfinite(dist) or dist < 0.0 or (scheme == "inverse_distance" and dist == 0.0):
        want = "> 0" if scheme == "inverse_distance" else ">= 0"
        raise CoreValueError(f"distance: expected a finite distance {want}, got {distance!r}")
    return dist if scheme == "distance" else 1.0 / dist


def edge_weights(scheme: str, d_i: int, d_j: npt.ArrayLike, distance: npt.ArrayLike | None = None) -> FloatArray:
    """:func:`edge_weight` of one agent's ``k`` links at once: ``d_j`` and ``distance`` have shape ``(k,)``.

    The same values as ``k`` calls of :func:`edge_weight` (bit for bit, so both ends of a link
    still agree), without a Python call per link for the degree-based schemes.
    """
    if scheme not in EDGE_SCHEMES:
        raise CoreValueError(f"scheme: expected one of {', '.join(EDGE_SCHEMES)}, got {scheme!r}")
    dj = np.asarray(d_j, dtype=np.float64).reshape(-1)
    di = float(_check_degree("d_i", d_i))
    if dj.size and (not np.all(np.isfinite(dj)) or np.any(dj < 1) or np.any(dj != np.round(dj))):
        raise CoreValueError(f"d_j: expected integer degrees >= 1, got {dj.tolist()}")
    if scheme == "equal":
        return np.ones(dj.size)
    if scheme == "inverse_degree":
        out: FloatArray = 1.0 / (di + dj)
        return out
    if scheme == "metropolis":
        out = 1.0 / (1.0 + np.maximum(di, dj))
        return out
    if scheme == "degree_sum":
        out = di + dj
        return out
    if distance is None:
        raise CoreValueError(f"distance: expected the link lengths for scheme {scheme!r}, got None")
    dist = np.asarray(distance, dtype=np.float64).reshape(-1)
    if dist.shape != dj.shape:
        raise CoreValueError(f"distance: expected shape {dj.shape} like d_j, got {dist.shape}")
    return np.array([edge_weight(scheme, int(di), int(a), float(b)) for a, b in zip(dj, dist, strict=True)])


# --------------------------------------------------------------------------- convergence speed


def tau_of(weights: object) -> float | None:
    """Normalised time constant ``lambda_max / lambda_2`` of the Laplacian of ``weights``.

    Args:
        weights: ``n x n`` symmetric weights (any scale; signed weights allowed).

    Returns:
        tau (dimensionless), or ``None`` if ``lambda_2 <= 0`` (disconnected graph, or
        signed weights that are not stabilising).
    """
    return spectrum(laplacian(weights)).tau


# --------------------------------------------------------------------------- the LMI optimum


@dataclass(frozen=True)
class OptimalWeights:
    """Result of :func:`optimal_lmi`.

    Attributes:
        weights: ``n x n`` symmetric optimal weights, scaled so that ``lambda_max ~= 1``.
        tau: ``lambda_max / lambda_2`` of their Laplacian (recomputed from its eigenvalues).
        lambda2: second-smallest Laplacian eigenvalue.
        lambda_max: largest Laplacian eigenvalue.
        solver_lambda: the solver's optimal ``lambda`` (``1 / tau`` up to solver tolerance).
    """

    weights: FloatArray
    tau: float
    lambda2: float
    lambda_max: float
    solver_lambda: float


def haar_basis(n: int) -> FloatArray:
    """An orthonormal basis of the complement of ``1`` (the thesis's matrix ``A``).

    Built by recursive bisection of ``0..n-1`` (a Haar basis): each column is
    ``(+1/|S1| on S1, -1/|S2| on S2)`` normalised, so ``A^T A = I``, ``A^T 1 = 0`` and every
    node appears in only ``O(log n)`` columns, which keeps the LMI sparse.

    Args:
        n: number of nodes, ``n >= 2``.

    Returns:
        ``n x (n - 1)`` matrix ``A``.
    """
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or int(n) < 2:
        raise CoreValueError(f"n: expected an integer >= 2, got {n!r}")
    n = int(n)
    cols: list[FloatArray] = []
    stack = [(0, n)]
    while stack:
        lo, hi = stack.pop()
        if hi - lo < 2:
            continue
        mid = (lo + hi) // 2
        v = np.zeros(n)
        n1, n2 = mid - lo, hi - mid
        v[lo:mid] = 1.0 / n1
        v[mid:hi] = -1.0 / n2
        cols.append(v / np.linalg.norm(v))
        stack.append((lo, mid))
        stack.append((mid, hi))
    return np.stack(cols, axis=1)


def optimal_lmi(
    adjacency: object, *, nonnegative: bool = False, solver: str | None = None
) -> OptimalWeights:
    """The optimal edge weights of thesis Sec. 3.1, by semidefinite programming (cvxpy).

    With ``A`` an orthonormal basis of ``1``-perp (:func:`haar_basis`) and ``L(u)`` the
    Laplacian with weight ``u_e`` on edge ``e``::

        maximise lambda  s.t.  A^T L(u) A - lambda I >= 0,  I - A^T L(u) A >= 0  [, u >= 0]

    so ``lambda_max <= 1`` and ``lambda_2 = lambda`` is maximal: ``tau = 1 / lambda``. Without
    ``nonnegative`` weights may be negative. The cost grows quickly with ``n`` (an
    ``(n-1) x (n-1)`` LMI); a few dozen nodes take well under a second.

    Args:
        adjacency: ``n x n`` symmetric adjacency of a connected graph, ``n >= 2``.
        nonnegative: add the constraint ``u >= 0``.
        solver: cvxpy solver name (default Clarabel, falling back to SCS).

    Returns:
        The weights (on the edges of ``adjacency`` only), their tau and spectrum.

    Raises:
        CoreValueError: for a graph that is not connected or has fewer than 2 nodes.
        WeightOptimizationError: if the solver fails.
    """
    import cvxpy as cp
    import scipy.sparse as sps

    mask = _edge_mask(adjacency)
    n = mask.shape[0]
    if n < 2 or not is_connected(mask.astype(np.float64)):
        raise CoreValueError(f"adjacency: expected a connected graph with at least 2 nodes, got n = {n}")
    iu, ju = np.nonzero(np.triu(mask, k=1))
    r = iu.size
    basis = haar_basis(n)
    c = basis[iu] - basis[ju]  # row e = A^T b_e, b_e = e_i - e_j
    # column e of F = vec(c_e c_e^T): A^T L(u) A = reshape(F u)
    rows_l: list[npt.NDArray[np.int64]] = []
    vals_l: list[FloatArray] = []
    cols_l: list[npt.NDArray[np.int64]] = []
    m = n - 1
    for e in range(r):
        nz = np.nonzero(np.abs(c[e]) > 1e-15)[0]
        ce = c[e, nz]
        rows_l.append((nz[:, None] * m + nz[None, :]).ravel())
        vals_l.append(np.outer(ce, ce).ravel())
        cols_l.append(np.full(nz.size * nz.size, e, dtype=np.int64))
    f_mat = sps.csc_matrix(
        (np.concatenate(vals_l), (np.concatenate(rows_l), np.concatenate(cols_l))), shape=(m * m, r)
    )
    u = cp.Variable(r)
    lam = cp.Variable()
    mvec = f_mat @ u
    mmat = cp.reshape(mvec, (m, m), order="C")  # type: ignore[attr-defined]
    sym = (mmat + mmat.T) / 2.0
    eye = np.eye(m)
    cons = [sym - lam * eye >> 0, eye - sym >> 0]
    if nonnegative:
        cons.append(u >= 0)
    prob = cp.Problem(cp.Maximize(lam), cons)
    tried: list[str] = []
    for name in [solver] if solver is not None else ["CLARABEL", "SCS"]:
        tried.append(name)
        try:
            prob.solve(solver=name)  # type: ignore[no-untyped-call]
        except cp.error.SolverError:
            continue
        if prob.status in ("optimal", "optimal_inaccurate") and u.value is not None:
            break
    else:
        raise WeightOptimizationError(f"LMI not solved (solvers tried: {tried}, status {prob.status})")
    uval = np.asarray(u.value, dtype=np.float64)
    if nonnegative:
        uval = np.maximum(uval, 0.0)
    w = np.zeros((n, n))
    w[iu, ju] = uval
    w[ju, iu] = uval
    sp = spectrum(laplacian(w))
    if sp.tau is None:
        raise WeightOptimizationError(f"LMI solution has lambda_2 <= 0 (status {prob.status})")
    return OptimalWeights(w, sp.tau, sp.lambda2, sp.lambda_max, float(np.asarray(lam.value)))


# --------------------------------------------------------------------------- circulant (ring) case


@dataclass(frozen=True)
class CirculantOptimum:
    """Result of :func:`circulant_lp` for the k-regular ring.

    Attributes:
        n: number of nodes.
        k: neighbours per node.
        u: ``(k/2,)`` optimal weights ``u_1..u_{k/2}`` (``u_p`` on links of ring offset ``p``),
            scaled so that ``lambda_max = 1``.
        lambda2: second-smallest Laplacian eigenvalue (closed form (3.5)).
        lambda_max: largest Laplacian eigenvalue.
        tau: ``lambda_max / lambda2``.
    """

    n: int
    k: int
    u: FloatArray
    lambda2: float
    lambda_max: float
    tau: float


def _check_ring(n: object, k: object) -> tuple[int, int]:
    if isinstance(n, bool) or not isinstance(n, int | np.integer):
        raise CoreValueError(f"n: expected an integer, got {n!r}")
    if isinstance(k, bool) or not isinstance(k, int | np.integer):
        raise CoreValueError(f"k: expected an integer, got {k!r}")
    ni, ki = int(n), int(k)
    if ni < 3:
        raise CoreValueError(f"n: expected at least 3 nodes, got {ni}")
    if ki % 2 or not 2 <= ki <= ni - 1:
        raise CoreValueError(
            f"k: expected an even number of neighbours with 2 <= k <= n - 1 = {ni - 1}, got {ki}"
        )
    return ni, ki


def _cos_matrix(n: int, half: int) -> FloatArray:
    """``C[m, p-1] = 2 (1 - cos(2 pi m p / n))`` for ``m = 0..n-1``, ``p = 1..half``."""
    m = np.arange(n)[:, None]
    p = np.arange(1, half + 1)[None, :]
    out: FloatArray = 2.0 * (1.0 - np.cos(2.0 * np.pi * ((m * p) % n) / n))
    return out


def circulant_eigenvalues(n: int, u: object) -> FloatArray:
    """Laplacian eigenvalues of the ring with weight ``u_p`` on offset-``p`` links, eq. (3.5).

    ``lambda_m = 2 sum_p u_p (1 - cos(2 pi m p / n))``, ``m = 0..n-1`` (``lambda_0 = 0``).

    Args:
        n: number of nodes.
        u: ``(k/2,)`` weights for offsets ``1..k/2`` (``k/2 < n/2``).

    Returns:
        ``(n,)`` eigenvalues in the order of ``m`` (not sorted).
    """
    uu = as_array("u", u, ndim=1)
    _check_ring(n, 2 * uu.size)
    out: FloatArray = _cos_matrix(int(n), uu.size) @ uu
    return out


def circulant_weights(n: int, u: object) -> FloatArray:
    """The ``n x n`` circulant weight matrix with ``a_ij = u_p`` for ring offset ``p``.

    Args:
        n: number of nodes.
        u: ``(k/2,)`` weights for offsets ``1..k/2`` (``k/2 < n/2``).

    Returns:
        ``n x n`` symmetric weights (0 beyond offset ``k/2``).
    """
    uu = as_array("u", u, ndim=1)
    ni, _ = _check_ring(n, 2 * uu.size)
    idx = np.arange(ni)
    off = np.abs(idx[:, None] - idx[None, :])
    off = np.minimum(off, ni - off)
    table = np.concatenate([[0.0], uu, np.zeros(ni)])
    out: FloatArray = table[off]
    return out


def circulant_lp(n: int, k: int, *, nonnegative: bool = False) -> CirculantOptimum:
    """The optimal weights of the k-regular ring by the linear program (3.5) (scipy linprog).

    Variables ``u_1..u_{k/2}``, ``lambda``; maximise ``lambda`` subject to
    ``lambda <= lambda_m(u) <= 1`` for ``m = 1..n-1`` (by ``lambda_m = lambda_{n-m}`` only
    ``m <= n/2`` are needed) and, if ``nonnegative``, ``u >= 0``.

    Args:
        n: number of nodes, ``n >= 3``.
        k: neighbours per node, even, ``2 <= k <= n - 1``.
        nonnegative: restrict to ``u >= 0``.

    Returns:
        The optimal ``u``, ``lambda_2``, ``lambda_max`` and ``tau`` (from (3.5) at ``u``).

    Raises:
        WeightOptimizationError: if linprog fails.
    """
    from scipy.optimize import linprog

    ni, ki = _check_ring(n, k)
    half = ki // 2
    cmat = _cos_matrix(ni, half)[1 : ni // 2 + 1]
    rows = cmat.shape[0]
    # x = [u_1..u_half, lambda]; minimise -lambda
    a_ub = np.block([[-cmat, np.ones((rows, 1))], [cmat, np.zeros((rows, 1))]])
    b_ub = np.concatenate([np.zeros(rows), np.ones(rows)])
    cost = np.zeros(half + 1)
    cost[-1] = -1.0
    ubound: tuple[float | None, float | None] = (0.0, None) if nonnegative else (None, None)
    bounds = [ubound] * half + [(None, None)]
    res = linprog(cost, A_ub=a_ub, b_ub=b_ub, bounds=bounds, method="highs")
    if res.status != 0:
        raise WeightOptimizationError(f"circulant LP (n={ni}, k={ki}) failed: {res.message}")
    u = np.asarray(res.x[:half], dtype=np.float64)
    lam = cmat @ u
    l2, lmax = float(lam.min()), float(lam.max())
    return CirculantOptimum(ni, ki, u, l2, lmax, lmax / l2)


# --------------------------------------------------------------------------- registry


@dataclass(frozen=True)
class Scheme:
    """A named weighting scheme, callable as ``scheme(adjacency, positions=None, *, distances=None)``.

    Attributes:
        name: registry name.
        needs_distances: requires ``positions`` or ``distances``.
        decentralized: computable per link by :func:`edge_weight`.
        description: one line for help texts.
        compute: ``(adjacency, positions, distances) -> n x n weights``.
    """

    name: str
    needs_distances: bool
    decentralized: bool
    description: str
    compute: Callable[[object, object | None, object | None], FloatArray]

    def __call__(
        self, adjacency: object, positions: object | None = None, *, distances: object | None = None
    ) -> FloatArray:
        """The ``n x n`` weights of this scheme for ``adjacency``."""
        if self.needs_distances and positions is None and distances is None:
            raise CoreValueError(f"positions: scheme {self.name!r} needs positions or distances, got neither")
        return self.compute(adjacency, positions, distances)


_Compute = Callable[[object, object | None, object | None], FloatArray]


def _topological(fn: Callable[[object], FloatArray]) -> _Compute:
    return lambda adjacency, positions, distances: fn(adjacency)


def _metric(fn: Callable[..., FloatArray]) -> _Compute:
    return lambda adjacency, positions, distances: fn(adjacency, positions, distances=distances)


def _optimal(nonneg: bool) -> _Compute:
    return lambda adjacency, positions, distances: optimal_lmi(adjacency, nonnegative=nonneg).weights


#: every scheme by name (read-only mapping)
SCHEMES: Mapping[str, Scheme] = MappingProxyType(
    {
        "equal": Scheme("equal", False, True, "a_ij = 1", _topological(equal)),
        "distance": Scheme("distance", True, True, "a_ij = |p_i - p_j|", _metric(distance_proportional)),
        "inverse_degree": Scheme(
            "inverse_degree", False, True, "a_ij = 1 / (d_i + d_j)", _topological(inverse_degree)
        ),
        "metropolis": Scheme(
            "metropolis", False, True, "a_ij = 1 / (1 + max(d_i, d_j))", _topological(metropolis)
        ),
        "inverse_distance": Scheme(
            "inverse_distance", True, True, "a_ij = 1 / |p_i - p_j| (bad)", _metric(inverse_distance)
        ),
        "degree_sum": Scheme("degree_sum", False, True, "a_ij = d_i + d_j (bad)", _topological(degree_sum)),
        "optimal": Scheme("optimal", False, False, "LMI optimum (centralized)", _optimal(False)),
        "optimal_nonnegative": Scheme(
            "optimal_nonnegative", False, False, "LMI optimum with a_ij >= 0 (centralized)", _optimal(True)
        ),
    }
)
