"""Tests for swarm_agent_pkg.core.graph_models: ring lattice, rewiring, radius and degree graphs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from swarm_agent_pkg.core.graph_models import (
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
from swarm_common.validate import CoreValueError


def assert_simple(a: np.ndarray) -> None:
    """0/1, symmetric, zero diagonal (so no self-loops and no multi-edges)."""
    assert set(np.unique(a)) <= {0.0, 1.0}
    np.testing.assert_array_equal(a, a.T)
    assert np.all(np.diag(a) == 0.0)


# --------------------------------------------------------------------------- ring lattice


@pytest.mark.parametrize(("n", "k"), [(16, 4), (100, 20), (7, 6), (150, 80)])
def test_ring_lattice_structure(n: int, k: int) -> None:
    a = ring_lattice(n, k)
    assert_simple(a)
    assert np.all(a.sum(axis=1) == k)
    for i in range(n):
        for j in range(n):
            off = min(abs(i - j), n - abs(i - j))
            assert a[i, j] == (1.0 if 1 <= off <= k // 2 else 0.0)


@pytest.mark.parametrize(
    ("n", "k", "match"),
    [
        (10, 5, "k: expected an even"),
        (10, 0, "k: expected an integer >= 2"),
        (4, 4, "k: expected an even"),
        (2, 2, "n: expected an integer >= 3"),
    ],
)
def test_ring_lattice_rejects_bad_sizes(n: int, k: int, match: str) -> None:
    with pytest.raises(CoreValueError, match=match):
        ring_lattice(n, k)


# --------------------------------------------------------------------------- Watts-Strogatz


@pytest.mark.parametrize("p", [0.0, 0.01, 0.2, 0.7, 1.0])
def test_watts_strogatz_keeps_edges_and_stays_simple(p: float) -> None:
    n, k = 100, 20
    for seed in range(3):
        a = watts_strogatz(n, k, p, np.random.default_rng(seed))
        assert_simple(a)
        assert a.sum() / 2 == n * k // 2


def test_watts_strogatz_p0_is_the_lattice_and_p1_is_not() -> None:
    np.testing.assert_array_equal(watts_strogatz(30, 6, 0.0, np.random.default_rng(0)), ring_lattice(30, 6))
    a = watts_strogatz(30, 6, 1.0, np.random.default_rng(0))
    assert np.sum(a * ring_lattice(30, 6)) / 2 < 45  # most lattice edges are gone


def test_watts_strogatz_rewires_about_a_fraction_p() -> None:
    n, k, p = 400, 10, 0.3
    lat = ring_lattice(n, k)
    kept = []
    for seed in range(5):
        a = watts_strogatz(n, k, p, np.random.default_rng(seed))
        kept.append(np.sum(a * lat) / 2 / (n * k / 2))
    # 2000 edges per graph, binomial sd ~ 0.01; a few rewired edges may land on lattice pairs
    assert np.mean(kept) == pytest.approx(1 - p, abs=0.02)


def test_watts_strogatz_keeps_the_fixed_end() -> None:
    """Only the far end j of e_ij moves: every node keeps at least its k/2 'own' edges."""
    n, k = 60, 8
    for seed in range(5):
        a = watts_strogatz(n, k, 0.5, np.random.default_rng(seed))
        assert a.sum(axis=1).min() >= k // 2 - 1  # (an own edge can be re-taken only in rare chains)


def test_watts_strogatz_is_reproducible_and_validates() -> None:
    a = watts_strogatz(50, 6, 0.3, np.random.default_rng(7))
    b = watts_strogatz(50, 6, 0.3, np.random.default_rng(7))
    np.testing.assert_array_equal(a, b)
    with pytest.raises(CoreValueError, match=r"p: expected a probability in \[0, 1\], got 1.5"):
        watts_strogatz(50, 6, 1.5, np.random.default_rng(0))
    with pytest.raises(CoreValueError, match=r"rng: expected a numpy\.random\.Generator, got int"):
        watts_strogatz(50, 6, 0.1, 3)  # type: ignore[arg-type]


# --------------------------------------------------------------------------- ring radius graphs


def test_angular_distance_wraps_and_is_symmetric() -> None:
    assert angular_distance(math.radians(350), math.radians(10)) == pytest.approx(math.radians(20))
    assert angular_distance(0.3, 0.3 + 4 * math.pi) == pytest.approx(0.0, abs=1e-12)
    assert angular_distance(0.0, math.pi) == pytest.approx(math.pi)
    assert angular_distance(1.0, 5.0) == angular_distance(5.0, 1.0)


def test_random_ring_radius_graph_against_brute_force() -> None:
    g = random_ring_radius_graph(200, 20.0, np.random.default_rng(4))
    assert_simple(g.adjacency)
    assert np.all(np.diff(g.angles) >= 0) and g.angles.min() >= 0 and g.angles.max() < 2 * np.pi
    deg = np.degrees(g.angles)
    for i in range(200):
        for j in range(200):
            if i != j:
                d = abs(deg[i] - deg[j])
                d = min(d, 360 - d)
                assert g.adjacency[i, j] == (1.0 if d <= 20.0 else 0.0)
    np.testing.assert_allclose(ring_distances(g.angles)[0, 1], g.angles[1] - g.angles[0])
    # mean degree ~ 2 r / 360 (n - 1)
    assert g.adjacency.sum() / 200 == pytest.approx(2 * 20 / 360 * 199, rel=0.15)


def test_random_ring_radius_graph_rejects_bad_radius() -> None:
    with pytest.raises(CoreValueError, match=r"radius_deg: expected 0 < radius_deg <= 180 degrees, got 200"):
        random_ring_radius_graph(10, 200, np.random.default_rng(0))


# --------------------------------------------------------------------------- degree sequences


@pytest.mark.parametrize(
    ("seq", "ok"),
    [
        ([2, 2, 2], True),
        ([3, 3, 3, 3], True),
        ([3, 3, 3, 1], False),
        ([1, 1, 1], False),
        ([4, 1, 1, 1, 1], True),
        ([3, 3, 1, 1], False),
        ([0, 0], True),
    ],
)
def test_is_graphical(seq: list[int], ok: bool) -> None:
    assert is_graphical(seq) is ok


def test_havel_hakimi_hits_the_degrees() -> None:
    rng = np.random.default_rng(0)
    for _ in range(20):
        a = (rng.random((15, 15)) < 0.4).astype(float)
        a = np.triu(a, 1)
        a = a + a.T
        d = a.sum(axis=1).astype(int)
        h = havel_hakimi(d)
        assert_simple(h)
        np.testing.assert_array_equal(h.sum(axis=1), d)
    with pytest.raises(CoreValueError, match="degrees: expected a graphical degree sequence"):
        havel_hakimi([3, 3, 3, 1])


@pytest.mark.parametrize("peak", [5, 8, 10, 11, 20, 33, 40])
def test_triangular_histogram_shape(peak: float) -> None:
    h = triangular_degree_histogram(500, 50, peak)
    assert h.counts.sum() == 500
    assert np.all(h.degree >= 1) and np.all(h.counts >= 1)
    # symmetric about 50, hence mean exactly 50
    np.testing.assert_array_equal(h.degree[::-1], 100 - h.degree)
    np.testing.assert_array_equal(h.counts[::-1], h.counts)
    assert (h.degree * h.counts).sum() == 500 * 50
    at_peak = int(h.counts[h.degree == 50][0])
    assert abs(at_peak - peak) <= 1
    assert at_peak % 2 == 0  # n = 500 even and symmetric flanks
    if peak >= 10:  # a true triangle of half-width n / peak
        w = 500 / peak
        # the support ends where the triangle's height drops below ~1/2 node
        assert w * (1 - 1 / peak) - 1 <= h.degree.max() - 50 < w
        # linear flanks: counts fall by ~peak / w per degree
        side = h.counts[h.degree >= 50]
        slope = np.polyfit(np.arange(side.size), side, 1)[0]
        assert slope == pytest.approx(-peak / w, rel=0.1)
    else:  # clipped to degrees 1..99 with a pedestal
        assert h.degree.min() == 1 and h.degree.max() == 99


def test_triangular_histogram_rejects_bad_input() -> None:
    with pytest.raises(CoreValueError, match="n \\* mean: expected an even degree sum"):
        triangular_degree_histogram(101, 5, 10)
    with pytest.raises(CoreValueError, match="peak: expected a finite number of nodes > 0"):
        triangular_degree_histogram(100, 10, 0)
    with pytest.raises(CoreValueError, match="mean: expected 2 \\* mean - 1 <= n - 1"):
        triangular_degree_histogram(100, 60, 10)


@pytest.mark.parametrize("peak", [5, 10, 25, 40])
def test_triangular_graph_hits_the_histogram(peak: float) -> None:
    h = triangular_degree_histogram(500, 50, peak)
    a = triangular_degree_graph(500, 50, peak, np.random.default_rng(int(peak)))
    assert_simple(a)
    deg, cnt = np.unique(a.sum(axis=1).astype(int), return_counts=True)
    np.testing.assert_array_equal(deg, h.degree)
    np.testing.assert_array_equal(cnt, h.counts)


def test_degree_sequence_graph_is_random_and_exact() -> None:
    seq = np.repeat([2, 3, 4, 6], [25, 26, 25, 24])
    a = degree_sequence_graph(seq, np.random.default_rng(0))
    b = degree_sequence_graph(seq, np.random.default_rng(1))
    for g in (a, b):
        assert_simple(g)
        np.testing.assert_array_equal(g.sum(axis=1), seq)
    assert np.any(a != b)


def test_degree_sequence_graph_fallback_for_dense_sequences() -> None:
    # 9-regular on 10 nodes is only K10; 8-regular on 10 is K10 minus a perfect matching
    for d in (9, 8, 7):
        seq = np.full(10, d)
        g = degree_sequence_graph(seq, np.random.default_rng(d), max_attempts_per_defect=1)
        assert_simple(g)
        np.testing.assert_array_equal(g.sum(axis=1), seq)


def test_degree_sequence_graph_rejects_non_graphical() -> None:
    with pytest.raises(CoreValueError, match="degrees: expected a graphical degree sequence"):
        degree_sequence_graph([3, 3, 1, 1], np.random.default_rng(0))
    with pytest.raises(CoreValueError, match="degrees: expected nonnegative integers"):
        degree_sequence_graph([1.5, 1.5], np.random.default_rng(0))


def test_is_graphical_matches_the_textbook_loop_exhaustively() -> None:
    import itertools

    def slow(seq: tuple[int, ...]) -> bool:
        d = np.sort(np.asarray(seq))[::-1]
        if d.sum() % 2:
            return False
        cs = np.cumsum(d)
        return all(cs[r - 1] <= r * (r - 1) + np.minimum(d[r:], r).sum() for r in range(1, d.size + 1))

    for n in range(1, 6):
        for seq in itertools.product(range(n), repeat=n):
            assert is_graphical(seq) is slow(seq), seq


def test_ring_distances_any_angles() -> None:
    rng = np.random.default_rng(1)
    th = rng.uniform(-10.0, 10.0, size=30)
    d = ring_distances(th)
    for i in range(30):
        for j in range(30):
            assert d[i, j] == pytest.approx(angular_distance(th[i], th[j]), abs=1e-12)
    g = random_ring_radius_graph(50, 30.0, rng)
    np.testing.assert_array_equal(g.distances, ring_distances(g.angles))
