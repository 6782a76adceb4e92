"""Random and regular graph models used to study consensus weights (thesis Ch. 3).

Every generator returns a symmetric 0/1 ``n x n`` adjacency (float64, zero diagonal), the
convention of :mod:`swarm_agent_pkg.core.graph`. Randomness always comes in as a
``numpy.random.Generator``; nothing here keeps global state.

Models:

* :func:`ring_lattice`: the k-regular ring (each node linked to its ``k/2`` nearest
  neighbours on either side), Fig 3.1(a).
* :func:`watts_strogatz`: random rewiring of the ring lattice exactly as the thesis describes
  it (Sec. 3.3), Fig 3.1(b) and 3.8.
* :func:`random_ring_radius_graph`: nodes uniform on the circle, linked within an angular
  radius, Fig 3.3.
* :func:`triangular_degree_histogram` + :func:`degree_sequence_graph`: random simple graphs
  with a prescribed degree histogram, Fig 3.5. The thesis's generator ([80]) is not given; see
  :func:`degree_sequence_graph` for what is used instead.
* :func:`line_graph`, :func:`star_graph`, :func:`complete_graph`, :func:`ring_with_chords`,
  :func:`random_geometric_graph` and the seeded collection :func:`lambda2_graphs` on which the
  lambda_2 estimator's default design is checked (Ch. 4, ``connectivity_auto``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from swarm_common.validate import CoreValueError, as_array

__all__ = [
    "DegreeHistogram",
    "RingGraph",
    "angular_distance",
    "complete_graph",
    "degree_sequence_graph",
    "havel_hakimi",
    "is_graphical",
    "lambda2_graphs",
    "line_graph",
    "random_geometric_graph",
    "random_ring_radius_graph",
    "ring_distances",
    "ring_lattice",
    "ring_with_chords",
    "star_graph",
    "triangular_degree_graph",
    "triangular_degree_histogram",
    "watts_strogatz",
]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


def _check_int(name: str, value: object, *, minimum: int) -> int:
    """An ``int`` (bools and non-integral floats rejected) that is ``>= minimum``."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise CoreValueError(f"{name}: expected an integer >= {minimum}, got {value!r}")
    v = int(value)
    if v < minimum:
        raise CoreValueError(f"{name}: expected an integer >= {minimum}, got {v}")
    return v


def _check_rng(rng: object) -> np.random.Generator:
    if not isinstance(rng, np.random.Generator):
        raise CoreValueError(f"rng: expected a numpy.random.Generator, got {type(rng).__name__}")
    return rng


def _check_ring_k(n: int, k: int) -> None:
    if k % 2 != 0 or not 2 <= k <= n - 1:
        raise CoreValueError(
            f"k: expected an even number of neighbours with 2 <= k <= n - 1 = {n - 1}, got {k}"
        )


# --------------------------------------------------------------------------- ring geometry


def angular_distance(theta_i: float, theta_j: float) -> float:
    """Arc distance between two points of the unit circle.

    Args:
        theta_i: angle of the first point, radians (any real number).
        theta_j: angle of the second point, radians.

    Returns:
        The shorter angle between them, radians in ``[0, pi]`` (arc length on the unit
        circle). Symmetric: both ends of a link compute the same number.
    """
    d = math.fmod(abs(float(theta_i) - float(theta_j)), 2.0 * math.pi)
    if not math.isfinite(d):
        raise CoreValueError(f"theta: expected finite angles, got {theta_i!r} and {theta_j!r}")
    return min(d, 2.0 * math.pi - d)


def ring_distances(angles: object) -> FloatArray:
    """Pairwise arc distances of points on the unit circle.

    Args:
        angles: ``n`` angles, radians, shape ``(n,)``.

    Returns:
        ``n x n`` symmetric matrix of arc distances in ``[0, pi]`` (radians), zero diagonal.
    """
    th = as_array("angles", angles, ndim=1)
    d = np.abs(th[:, None] - th[None, :])
    if th.size and (th.min() < 0.0 or th.max() >= 2.0 * np.pi):
        d = np.mod(d, 2.0 * np.pi)
    out: FloatArray = np.minimum(d, 2.0 * np.pi - d)
    np.fill_diagonal(out, 0.0)
    return out


# --------------------------------------------------------------------------- ring lattice


def ring_lattice(n: int, k: int) -> FloatArray:
    """The k-regular ring: node ``i`` linked to ``i +- 1, ..., i +- k/2`` (mod ``n``).

    Args:
        n: number of nodes, ``n >= 3``.
        k: number of neighbours per node, even, ``2 <= k <= n - 1``.

    Returns:
        ``n x n`` 0/1 circulant adjacency with ``n k / 2`` edges.
    """
    n = _check_int("n", n, minimum=3)
    k = _check_int("k", k, minimum=2)
    _check_ring_k(n, k)
    idx = np.arange(n)
    off = np.abs(idx[:, None] - idx[None, :])
    off = np.minimum(off, n - off)
    out: FloatArray = ((off >= 1) & (off <= k // 2)).astype(np.float64)
    return out


def watts_strogatz(n: int, k: int, p: float, rng: np.random.Generator) -> FloatArray:
    """Random rewiring of the k-regular ring (thesis Sec. 3.3, after Watts and Strogatz).

    Every lattice edge ``e_ij`` (``j = i + s mod n``, visited for ``s = 1..k/2`` and, inside,
    ``i = 0..n-1``, the order of Watts and Strogatz) is, with probability ``p``, replaced by
    ``e_ij'`` with ``j'`` drawn uniformly from the nodes not connected to ``i`` at that moment
    (and not ``i`` itself). A node already linked to every other node keeps its edge. The
    number of edges, ``n k / 2``, is preserved and the graph stays simple; ``p = 0`` gives
    :func:`ring_lattice`. Connectivity is not guaranteed.

    Args:
        n: number of nodes, ``n >= 3``.
        k: lattice neighbours per node, even, ``2 <= k <= n - 1``.
        p: rewiring probability in ``[0, 1]``.
        rng: source of randomness.

    Returns:
        ``n x n`` 0/1 adjacency.
    """
    n = _check_int("n", n, minimum=3)
    k = _check_int("k", k, minimum=2)
    _check_ring_k(n, k)
    pf = float(p)
    if not 0.0 <= pf <= 1.0:
        raise CoreValueError(f"p: expected a probability in [0, 1], got {p!r}")
    gen = _check_rng(rng)
    nbrs: list[set[int]] = [set() for _ in range(n)]
    for i in range(n):
        for s in range(1, k // 2 + 1):
            nbrs[i].add((i + s) % n)
            nbrs[i].add((i - s) % n)
    coins = gen.random((k // 2, n))
    for s in range(1, k // 2 + 1):
        for i in range(n):
            if coins[s - 1, i] >= pf:
                continue
            j = (i + s) % n
            ni = nbrs[i]
            if len(ni) >= n - 1:
                continue
            while True:  # rejection sampling = uniform over the allowed nodes
                jn = int(gen.integers(n))
                if jn != i and jn not in ni:
                    break
            ni.discard(j)
            nbrs[j].discard(i)
            ni.add(jn)
            nbrs[jn].add(i)
    a = np.zeros((n, n))
    for i, ni in enumerate(nbrs):
        if ni:
            a[i, list(ni)] = 1.0
    return a


class RingGraph(NamedTuple):
    """A radius-limited graph of points on the unit circle.

    Attributes:
        adjacency: ``n x n`` 0/1 adjacency.
        angles: ``(n,)`` node angles, radians in ``[0, 2 pi)``, sorted ascending.
        distances: ``n x n`` arc distances between the nodes, radians (:func:`ring_distances`).
    """

    adjacency: FloatArray
    angles: FloatArray
    distances: FloatArray


def random_ring_radius_graph(n: int, radius_deg: float, rng: np.random.Generator) -> RingGraph:
    """``n`` nodes uniform on the circle, linked when their arc distance is ``<= radius_deg``.

    Fig 3.3 uses ``n = 500``. Nodes are numbered in angular order. Connectivity is not
    guaranteed (check with :func:`swarm_agent_pkg.core.graph.is_connected`).

    Args:
        n: number of nodes, ``n >= 2``.
        radius_deg: communication radius, degrees of arc, ``0 < radius_deg <= 180``.
        rng: source of randomness.

    Returns:
        The adjacency, the node angles and their arc distances (radians).
    """
    n = _check_int("n", n, minimum=2)
    r = float(radius_deg)
    if not 0.0 < r <= 180.0:
        raise CoreValueError(f"radius_deg: expected 0 < radius_deg <= 180 degrees, got {radius_deg!r}")
    gen = _check_rng(rng)
    angles = np.sort(gen.uniform(0.0, 2.0 * np.pi, n))
    d = ring_distances(angles)
    a = (d <= np.deg2rad(r)).astype(np.float64)
    np.fill_diagonal(a, 0.0)
    return RingGraph(a, angles, d)


# --------------------------------------------------------------------------- degree sequences


class DegreeHistogram(NamedTuple):
    """A degree histogram: ``counts[i]`` nodes have degree ``degree[i]``.

    Attributes:
        degree: ``(m,)`` distinct degrees, ascending, all ``>= 1``.
        counts: ``(m,)`` number of nodes of each degree, all ``>= 1``.
    """

    degree: IntArray
    counts: IntArray

    def sequence(self) -> IntArray:
        """The degree sequence, one entry per node, ascending, shape ``(sum(counts),)``."""
        return np.repeat(self.degree, self.counts)


def _round_to_total(targets: FloatArray, total: int) -> IntArray:
    """Largest-remainder rounding of nonnegative ``targets`` to integers summing to ``total``."""
    scaled = targets * (total / float(targets.sum()))
    base = np.floor(scaled).astype(np.int64)
    short = total - int(base.sum())
    if short > 0:
        order = np.argsort(-(scaled - base), kind="stable")
        base[order[:short]] += 1
    return base


def triangular_degree_histogram(n: int, mean: int, peak: float) -> DegreeHistogram:
    """A symmetric triangular degree histogram with ``n`` nodes peaked at degree ``mean``.

    The thesis (Fig 3.5) uses triangles "with a peak at degree 50", 500 nodes and peak heights
    5..40 but does not say how a triangle of area 500 and height below ``n / mean = 10`` fits
    above degree 0. This is the family used here (a continuous one-parameter family):

    * ``peak >= n / mean``: the triangle ``c(d) = peak (1 - |d - mean| / w)`` with half-width
      ``w = n / peak`` (area ``n``), degrees ``mean - w < d < mean + w``;
    * ``peak < n / mean``: the support is clipped to ``1 .. 2 mean - 1`` and a uniform pedestal
      ``b`` is added, ``c(d) = b + (peak - b)(1 - |d - mean| / mean)``, with ``b`` chosen so
      the area stays ``n``; ``peak`` near ``n / (2 mean - 1)`` (5.05 for the thesis) is almost
      uniform.

    Integer counts: the peak gets ``peak`` nodes rounded to the parity of ``n`` (symmetry forces
    it, so it may differ from ``peak`` by one); the flanks share the remaining nodes in proportion
    to the shape (largest-remainder rounding), exactly symmetric, so the mean degree is exactly
    ``mean``.

    Args:
        n: number of nodes, ``n >= 2``.
        mean: the peak and mean degree, ``1 <= mean``, ``2 mean - 1 <= n - 1``.
        peak: requested number of nodes at degree ``mean``, ``> 0``.

    Returns:
        The histogram; ``n * mean`` must be even (a degree sum is twice the edge count).
    """
    n = _check_int("n", n, minimum=2)
    mean = _check_int("mean", mean, minimum=1)
    h = float(peak)
    if not math.isfinite(h) or h <= 0.0:
        raise CoreValueError(f"peak: expected a finite number of nodes > 0, got {peak!r}")
    if 2 * mean - 1 > n - 1:
        raise CoreValueError(f"mean: expected 2 * mean - 1 <= n - 1 = {n - 1}, got mean = {mean}")
    if (n * mean) % 2:
        raise CoreValueError(f"n * mean: expected an even degree sum, got {n} * {mean} = {n * mean}")
    if h > n:
        raise CoreValueError(f"peak: expected at most n = {n} nodes at the peak, got {peak!r}")
    w = n / h
    if w <= mean:
        half = math.ceil(w) - 1
        t = np.arange(half + 1, dtype=np.float64)
        shape = h * (1.0 - t / w)
    else:
        half = mean - 1
        t = np.arange(half + 1, dtype=np.float64)
        tri = 1.0 - t / mean
        # area: shape[0] + 2 * sum(shape[1:]) = n, with shape = b + (h - b) * tri
        ones_area = 1.0 + 2.0 * half
        tri_area = tri[0] + 2.0 * tri[1:].sum()
        b = (n - h * tri_area) / (ones_area - tri_area)
        shape = b + (h - b) * tri
    shape = np.maximum(shape, 0.0)
    # counts: c_0 at the peak (the requested height, rounded to the parity of n) and
    # c_t = c_{-t} on the flanks, proportional to the shape, with c_0 + 2 sum c_t = n
    odd = n % 2
    c0 = n if half == 0 else min(n, 2 * math.floor((h - odd) / 2.0 + 0.5) + odd)
    side = _round_to_total(shape[1:], (n - c0) // 2) if half > 0 else np.zeros(0, dtype=np.int64)
    deg = np.concatenate([mean - np.arange(half, 0, -1), [mean], mean + np.arange(1, half + 1)])
    cnt = np.concatenate([side[::-1], [c0], side]).astype(np.int64)
    keep = cnt > 0
    return DegreeHistogram(deg[keep].astype(np.int64), cnt[keep])


def is_graphical(degrees: object) -> bool:
    """Erdos-Gallai test: is there a simple graph with this degree sequence?

    Args:
        degrees: ``(n,)`` nonnegative integer degrees, any order.
    """
    d = np.sort(_as_degrees(degrees))[::-1]
    n = d.size
    if int(d.sum()) % 2:
        return False
    # sum_{i<r} d_i <= r (r - 1) + sum_{i>=r} min(d_i, r) for r = 1..n (d descending), in O(n):
    # the first k(r) = #{d_i >= r} entries are >= r, the rest contribute d_i themselves
    r = np.arange(1, n + 1, dtype=np.int64)
    k = np.searchsorted(-d, -r, side="right")
    suffix = np.concatenate([np.cumsum(d[::-1])[::-1], [0]])
    rhs = r * (r - 1) + r * np.maximum(k - r, 0) + suffix[np.maximum(r, k)]
    return bool(np.all(np.cumsum(d) <= rhs))


def _as_degrees(degrees: object) -> IntArray:
    arr = as_array("degrees", degrees, ndim=1)
    if arr.size < 1 or np.any(arr < 0) or np.any(arr != np.round(arr)):
        raise CoreValueError(f"degrees: expected nonnegative integers, got {degrees!r}")
    if np.any(arr > arr.size - 1):
        raise CoreValueError(
            f"degrees: expected every degree <= n - 1 = {arr.size - 1}, got max {arr.max():g}"
        )
    return arr.astype(np.int64)


def havel_hakimi(degrees: object) -> FloatArray:
    """A deterministic simple graph with the given degrees (Havel-Hakimi construction).

    Args:
        degrees: ``(n,)`` nonnegative integer degrees, node ``i`` gets ``degrees[i]``.

    Returns:
        ``n x n`` 0/1 adjacency.

    Raises:
        CoreValueError: if the sequence is not graphical.
    """
    d = _as_degrees(degrees)
    if not is_graphical(d):
        raise CoreValueError(f"degrees: expected a graphical degree sequence, got {d.tolist()!r}")
    n = d.size
    a = np.zeros((n, n))
    res = d.copy()
    for _ in range(n):
        order = np.lexsort((np.arange(n), -res))
        v = int(order[0])
        dv = int(res[v])
        if dv == 0:
            break
        targets = order[1 : dv + 1]
        a[v, targets] = a[targets, v] = 1.0
        res[targets] -= 1
        res[v] = 0
    return a


def _edges_to_adjacency(n: int, u: IntArray, v: IntArray) -> FloatArray:
    a = np.zeros((n, n))
    a[u, v] = 1.0
    a[v, u] = 1.0
    return a


def _double_edge_swaps(a: FloatArray, swaps: int, gen: np.random.Generator) -> FloatArray:
    """Degree-preserving random double-edge swaps (ab, cd) -> (ac, bd) that keep the graph simple."""
    n = a.shape[0]
    iu, ju = np.nonzero(np.triu(a, k=1))
    eu, ev = iu.tolist(), ju.tolist()
    m = len(eu)
    if m < 2:
        return a
    present = {min(x, y) * n + max(x, y) for x, y in zip(eu, ev, strict=True)}
    picks = gen.integers(m, size=(swaps, 2))
    flips = gen.random(swaps) < 0.5
    for (e, f), flip in zip(picks.tolist(), flips.tolist(), strict=True):
        if e == f:
            continue
        x, y = eu[e], ev[e]
        c, dd = (eu[f], ev[f]) if flip else (ev[f], eu[f])
        if x == c or y == dd:
            continue
        k1, k2 = min(x, c) * n + max(x, c), min(y, dd) * n + max(y, dd)
        if k1 in present or k2 in present or k1 == k2:
            continue
        present.discard(min(x, y) * n + max(x, y))
        present.discard(min(c, dd) * n + max(c, dd))
        present.add(k1)
        present.add(k2)
        eu[e], ev[e] = x, c
        eu[f], ev[f] = y, dd
    return _edges_to_adjacency(n, np.asarray(eu, dtype=np.int64), np.asarray(ev, dtype=np.int64))


def degree_sequence_graph(
    degrees: object, rng: np.random.Generator, *, max_attempts_per_defect: int = 10_000
) -> FloatArray:
    """A random simple graph with exactly the given degrees.

    Method (the thesis's [80] is not given): the configuration model (stubs paired by a uniform
    random matching) followed by repair. Every self-loop or repeated edge is removed by a
    degree-preserving switch with a uniformly chosen other edge, ``(a, b), (c, d) -> (a, c),
    (b, d)``, accepted only if it creates neither a self-loop nor a repeated edge. For sparse
    sequences (Fig 3.5: 500 nodes, 12 500 edges, some hundreds of defects) this is fast and
    close to uniform over simple graphs with the sequence. If repair gets stuck (very dense
    sequences), it falls back to Havel-Hakimi followed by ``10 m`` random double-edge swaps.
    Connectivity is not guaranteed.

    Args:
        degrees: ``(n,)`` nonnegative integer degrees, node ``i`` gets ``degrees[i]``.
        rng: source of randomness.
        max_attempts_per_defect: switch attempts allowed per defect before the fallback.

    Returns:
        ``n x n`` 0/1 adjacency whose row sums equal ``degrees``.

    Raises:
        CoreValueError: if the sequence is not graphical.
    """
    d = _as_degrees(degrees)
    gen = _check_rng(rng)
    if not is_graphical(d):
        raise CoreValueError(f"degrees: expected a graphical degree sequence, got {d.tolist()!r}")
    n = d.size
    m = int(d.sum()) // 2
    if m == 0:
        return np.zeros((n, n))
    stubs = gen.permutation(np.repeat(np.arange(n, dtype=np.int64), d))
    su, sv = stubs[0::2], stubs[1::2]
    keys = np.minimum(su, sv) * n + np.maximum(su, sv)
    uniq, inv, cnt = np.unique(keys, return_inverse=True, return_counts=True)
    count: dict[int, int] = dict(zip(uniq.tolist(), cnt.tolist(), strict=True))
    queue: list[int] = np.nonzero((su == sv) | (cnt[inv] > 1))[0].tolist()
    eu: list[int] = su.tolist()
    ev: list[int] = sv.tolist()
    budget = max_attempts_per_defect * max(1, len(queue))
    attempts = 0
    stuck = False
    for e in queue:
        while True:
            x, y = eu[e], ev[e]
            key = min(x, y) * n + max(x, y)
            if x != y and count[key] == 1:
                break
            attempts += 1
            if attempts > budget:
                stuck = True
                break
            f = int(gen.integers(m))
            if f == e:
                continue
            c, dd = (eu[f], ev[f]) if gen.random() < 0.5 else (ev[f], eu[f])
            if x == c or y == dd:
                continue
            k1, k2 = min(x, c) * n + max(x, c), min(y, dd) * n + max(y, dd)
            if count.get(k1, 0) or count.get(k2, 0) or k1 == k2:
                continue
            kf = min(c, dd) * n + max(c, dd)
            for old in (key, kf):
                count[old] -= 1
                if count[old] == 0:
                    del count[old]
            count[k1] = 1
            count[k2] = 1
            eu[e], ev[e] = x, c
            eu[f], ev[f] = y, dd
        if stuck:
            break
    if stuck:
        return _double_edge_swaps(havel_hakimi(d), 10 * m, gen)
    return _edges_to_adjacency(n, np.asarray(eu, dtype=np.int64), np.asarray(ev, dtype=np.int64))


def triangular_degree_graph(n: int, mean: int, peak: float, rng: np.random.Generator) -> FloatArray:
    """A random simple graph whose degree histogram is :func:`triangular_degree_histogram`.

    Degrees are assigned to nodes in a random order, then :func:`degree_sequence_graph`.

    Args:
        n: number of nodes (Fig 3.5: 500).
        mean: peak and mean degree (Fig 3.5: 50).
        peak: requested number of nodes at the peak (Fig 3.5: 5..40).
        rng: source of randomness.

    Returns:
        ``n x n`` 0/1 adjacency.
    """
    gen = _check_rng(rng)
    seq = triangular_degree_histogram(n, mean, peak).sequence()
    return degree_sequence_graph(gen.permutation(seq), gen)


# ------------------------------------------------------------------ lambda_2 check graphs
def line_graph(n: int) -> FloatArray:
    """The path ``0 - 1 - ... - n-1``."""
    n = _check_int("n", n, minimum=2)
    i = np.arange(n - 1)
    return _edges_to_adjacency(n, i, i + 1)


def star_graph(n: int) -> FloatArray:
    """Node 0 linked to each of the ``n - 1`` others."""
    n = _check_int("n", n, minimum=2)
    return _edges_to_adjacency(n, np.zeros(n - 1, dtype=np.int64), np.arange(1, n))


def complete_graph(n: int) -> FloatArray:
    """Every pair linked."""
    n = _check_int("n", n, minimum=2)
    return np.ones((n, n)) - np.eye(n)


def ring_with_chords(n: int, chords: int, rng: np.random.Generator) -> FloatArray:
    """The ring of ``n`` plus ``chords`` distinct random chords (pairs not already linked)."""
    n = _check_int("n", n, minimum=4)
    gen = _check_rng(rng)
    a = ring_lattice(n, 2)
    free = [(i, j) for i in range(n) for j in range(i + 2, n) if a[i, j] == 0.0]
    chords = _check_int("chords", chords, minimum=0)
    if chords > len(free):
        raise CoreValueError(f"chords: at most {len(free)} for n = {n}, got {chords}")
    for k in gen.choice(len(free), size=chords, replace=False).tolist():
        i, j = free[k]
        a[i, j] = a[j, i] = 1.0
    return a


def random_geometric_graph(n: int, rng: np.random.Generator, radius: float | None = None,
                           tries: int = 1000) -> FloatArray:
    """``n`` points uniform in the unit square, linked within ``radius`` (default
    ``1.4 sqrt(ln(n) / n)``, a little above the connectivity threshold), redrawn until connected."""
    from swarm_agent_pkg.core.graph import is_connected, radius_graph

    n = _check_int("n", n, minimum=2)
    gen = _check_rng(rng)
    r = 1.4 * math.sqrt(math.log(max(n, 3)) / n) if radius is None else float(radius)
    for _ in range(tries):
        a = radius_graph(gen.uniform(0.0, 1.0, (n, 2)), r)
        if is_connected(a):
            return a
    raise CoreValueError(f"radius {r:g}: no connected graph of {n} nodes in {tries} draws")


def lambda2_graphs(random_count: int = 100, seed: int = 0, n_max: int = 32) -> dict[str, FloatArray]:
    """The graphs the lambda_2 default design is checked on: lines, rings, stars and complete
    graphs of 3, 8 and ``n_max`` nodes (rings from 4), rings with ``n / 4`` chords, the thesis's
    Fig 4.1 graph, and ``random_count`` random geometric graphs of 3 to ``n_max`` nodes from ``seed``."""
    gen = np.random.default_rng(seed)
    out: dict[str, FloatArray] = {}
    fig41 = np.zeros((5, 5))
    for i, j in ((0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 4)):
        fig41[i, j] = fig41[j, i] = 1.0
    out["fig4_1"] = fig41
    for n in (3, 8, n_max):
        out[f"line_{n}"] = line_graph(n)
        out[f"star_{n}"] = star_graph(n)
        out[f"complete_{n}"] = complete_graph(n)
        if n >= 4:
            out[f"ring_{n}"] = ring_lattice(n, 2)
            out[f"ring_chords_{n}"] = ring_with_chords(n, max(1, n // 4), gen)
    for k in range(random_count):
        n = int(gen.integers(3, n_max + 1))
        out[f"rgg_{k}_n{n}"] = random_geometric_graph(n, gen)
    return out
