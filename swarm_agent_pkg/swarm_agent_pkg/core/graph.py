"""Graph tools: weighted Laplacians, their spectra, radius graphs, Gaussian weights.

Conventions: a graph on ``n`` nodes is given by a symmetric ``n x n`` weight (adjacency)
matrix ``A`` with zero diagonal; ``A[i, j] > 0`` (or != 0 for signed weights) marks an
edge. Positions are ``n x d`` arrays, one row per agent (metres on topics).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from swarm_common.validate import CoreValueError, as_array, as_symmetric, check_positive

__all__ = [
    "Spectrum",
    "adjacency_from_edges",
    "degrees",
    "edges_of",
    "gaussian_sigma",
    "gaussian_weight",
    "gaussian_weights",
    "is_connected",
    "laplacian",
    "local_lambda_max_bound",
    "radius_graph",
    "spectrum",
]

FloatArray = npt.NDArray[np.float64]

#: eigenvalues below this (relative to lambda_max) count as zero
ZERO_TOL = 1e-9


def laplacian(weights: object) -> FloatArray:
    """Weighted Laplacian ``L = D - A`` of a symmetric weight matrix.

    Args:
        weights: ``n x n`` symmetric edge weights; the diagonal is ignored.

    Returns:
        ``n x n`` Laplacian with ``L @ 1 == 0``.
    """
    a = as_symmetric("weights", weights).copy()
    np.fill_diagonal(a, 0.0)
    return np.diag(a.sum(axis=1)) - a


@dataclass(frozen=True)
class Spectrum:
    """The convergence-relevant part of a Laplacian's spectrum.

    Attributes:
        lambda2: algebraic connectivity (0 for a disconnected graph).
        lambda_max: largest eigenvalue.
        tau: normalised time constant ``lambda_max / lambda2``; ``None`` when disconnected.
        connected: whether ``lambda2`` is (numerically) positive.
    """

    lambda2: float
    lambda_max: float
    tau: float | None
    connected: bool


def spectrum(lap: object) -> Spectrum:
    """lambda_2, lambda_max and tau of a symmetric Laplacian.

    Graphs with one node count as connected with ``lambda2 = lambda_max = 0`` and tau None.
    """
    lmat = as_symmetric("laplacian", lap)
    n = lmat.shape[0]
    if n < 2:
        return Spectrum(0.0, 0.0, None, True)
    ev = np.linalg.eigvalsh(lmat)
    lmax = float(ev[-1])
    l2 = float(ev[1])
    tol = ZERO_TOL * max(1.0, abs(lmax))
    if l2 <= tol:
        return Spectrum(0.0, lmax, None, False)
    return Spectrum(l2, lmax, lmax / l2, True)


def adjacency_from_edges(n: int, edges: Iterable[tuple[int, int]], weight: float = 1.0) -> FloatArray:
    """Symmetric ``n x n`` adjacency with ``weight`` on every listed edge.

    Raises:
        CoreValueError: for a node outside ``0..n-1`` or a self-loop.
    """
    if n < 1:
        raise CoreValueError(f"n: expected at least 1 node, got {n}")
    a = np.zeros((n, n))
    for k, (i, j) in enumerate(edges):
        if not (0 <= i < n and 0 <= j < n):
            raise CoreValueError(f"edges[{k}]: node out of range 0..{n - 1}: ({i}, {j})")
        if i == j:
            raise CoreValueError(f"edges[{k}]: self-loop ({i}, {j})")
        a[i, j] = a[j, i] = weight
    return a


def edges_of(adjacency: object) -> list[tuple[int, int]]:
    """The edges ``(i, j)``, ``i < j``, of a symmetric adjacency (nonzero entries)."""
    a = as_symmetric("adjacency", adjacency)
    iu, ju = np.nonzero(np.triu(a != 0.0, k=1))
    return [(int(i), int(j)) for i, j in zip(iu, ju, strict=True)]


def degrees(adjacency: object) -> npt.NDArray[np.int64]:
    """Number of neighbours of every node (nonzero off-diagonal entries per row)."""
    a = as_symmetric("adjacency", adjacency).copy()
    np.fill_diagonal(a, 0.0)
    counts: npt.NDArray[np.int64] = np.count_nonzero(a, axis=1).astype(np.int64)
    return counts


def local_lambda_max_bound(degree: int, neighbor_degrees: Iterable[int], common: Iterable[int]) -> float:
    """An agent's part of Das's bound on the largest eigenvalue of the unweighted Laplacian.

    ``lambda_max(L) <= max over edges i~j of (d_i + d_j - |N_i & N_j|)`` (K. C. Das, "An improved
    upper bound for Laplacian graph eigenvalues", Linear Algebra Appl. 368, 2003): this agent's
    edges give ``max_j (degree + d_j - c_j)`` with ``c_j`` the neighbours it shares with ``j``
    (known from ``j``'s packet when it lists its peers; 0 when not, which leaves the weaker
    ``d_i + d_j``). Exact on a complete graph (``n``, where ``d_i + d_j`` gives ``2 n - 2``); the
    network maximum bounds ``lambda_max``. 0 for an agent without neighbours.
    """
    return float(max((degree + int(d) - int(c) for d, c in zip(neighbor_degrees, common, strict=True)),
                     default=0))


def is_connected(adjacency: object) -> bool:
    """Connectedness by breadth-first search over nonzero entries (no eigenvalues)."""
    a = as_symmetric("adjacency", adjacency)
    n = a.shape[0]
    if n <= 1:
        return True
    seen = np.zeros(n, dtype=bool)
    seen[0] = True
    frontier = [0]
    while frontier:
        i = frontier.pop()
        for j in np.nonzero(a[i] != 0.0)[0]:
            if not seen[j]:
                seen[j] = True
                frontier.append(int(j))
    return bool(seen.all())


def radius_graph(positions: object, radius: float) -> FloatArray:
    """0/1 adjacency of agents closer than ``radius`` (inclusive), zero diagonal.

    Args:
        positions: ``n x d`` positions.
        radius: communication radius, same unit as ``positions``.
    """
    p = as_array("positions", positions, ndim=2)
    r = check_positive("radius", radius)
    d = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=-1)
    a: FloatArray = (d <= r).astype(np.float64)
    np.fill_diagonal(a, 0.0)
    return a


def gaussian_sigma(radius: float, epsilon: float) -> float:
    """sigma with ``exp(-radius^2 / (2 sigma^2)) = epsilon`` (thesis Ch. 4)."""
    r = check_positive("radius", radius)
    if not 0.0 < epsilon < 1.0:
        raise CoreValueError(f"epsilon: expected 0 < epsilon < 1, got {epsilon!r}")
    return float(np.sqrt(-(r**2) / (2.0 * np.log(epsilon))))


def gaussian_weights(positions: object, radius: float, epsilon: float) -> FloatArray:
    """Ch. 4 weights ``a_ij = exp(-|p_i - p_j|^2 / (2 sigma^2))`` inside ``radius``, 0 outside.

    sigma is chosen so that the weight falls to ``epsilon`` at the radius, making the
    weights continuous up to a jump of size ``epsilon`` at the edge of the range.
    """
    p = as_array("positions", positions, ndim=2)
    a = gaussian_weight(np.linalg.norm(p[:, None, :] - p[None, :, :], axis=-1), radius, epsilon)
    np.fill_diagonal(a, 0.0)
    return a


def gaussian_weight(distance: object, radius: float, epsilon: float) -> FloatArray:
    """The weight of :func:`gaussian_weights` at each ``distance`` (0 beyond ``radius``), elementwise."""
    d = np.asarray(distance, dtype=np.float64)
    sigma = gaussian_sigma(radius, epsilon)
    a: FloatArray = np.where(d <= radius, np.exp(-(d**2) / (2.0 * sigma**2)), 0.0)
    return a
