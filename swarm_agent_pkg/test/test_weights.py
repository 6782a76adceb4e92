"""Tests for swarm_agent_pkg.core.weights: schemes, per-edge weights, LMI and LP optima."""

from __future__ import annotations

import itertools
import math
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarm_agent_pkg.core.weights import (
    EDGE_SCHEMES,
    SCHEMES,
    circulant_eigenvalues,
    circulant_lp,
    circulant_weights,
    degree_sequence_graph,
    degree_sum,
    distance_proportional,
    edge_weight,
    edge_weights,
    equal,
    haar_basis,
    inverse_degree,
    inverse_distance,
    metropolis,
    optimal_lmi,
    pairwise_distances,
    ring_distances,
    ring_lattice,
    tau_of,
    watts_strogatz,
)
from swarm_common.validate import CoreValueError

DATA = Path(__file__).parent / "data"


# --------------------------------------------------------------------------- independent helpers


def np_laplacian(w: np.ndarray) -> np.ndarray:
    """Laplacian by explicit loops (independent of graph.laplacian)."""
    n = w.shape[0]
    lap = np.zeros((n, n))
    for i in range(n):
        for j in range(n):
            if i != j:
                lap[i, j] = -w[i, j]
                lap[i, i] += w[i, j]
    return lap


def np_tau(w: np.ndarray) -> float:
    ev = np.linalg.eigvalsh(np_laplacian(w))
    return float(ev[-1] / ev[1])


def random_connected(n: int, p: float, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    while True:
        a = np.triu((rng.random((n, n)) < p).astype(float), 1)
        a = a + a.T
        if np.linalg.eigvalsh(np_laplacian(a))[1] > 1e-9:
            return a


def load_edges(path: Path) -> np.ndarray:
    pairs = [tuple(map(int, ln.split())) for ln in path.read_text().splitlines() if ln and ln[0] != "#"]
    n = max(max(p) for p in pairs) + 1
    a = np.zeros((n, n))
    for i, j in pairs:
        a[i, j] = a[j, i] = 1.0
    return a


@pytest.fixture
def fig34_graph() -> np.ndarray:
    """The 6-node graph of thesis Fig 3.4 (see data/fig3_4.edges)."""
    return load_edges(DATA / "fig3_4.edges")


@cache
def lmi_cached(seed: int, nonnegative: bool) -> tuple[np.ndarray, float]:
    a = random_connected(9, 0.45, seed)
    res = optimal_lmi(a, nonnegative=nonnegative)
    return a, res.tau


# --------------------------------------------------------------------------- heuristic schemes


def test_schemes_match_their_formulas_on_every_edge() -> None:
    rng = np.random.default_rng(3)
    a = random_connected(12, 0.35, 3)
    pos = rng.normal(size=(12, 2))
    deg = a.sum(axis=1)
    dist = np.sqrt(((pos[:, None, :] - pos[None, :, :]) ** 2).sum(-1))
    expect = {
        "equal": lambda i, j: 1.0,
        "distance": lambda i, j: dist[i, j],
        "inverse_degree": lambda i, j: 1.0 / (deg[i] + deg[j]),
        "metropolis": lambda i, j: 1.0 / (1.0 + max(deg[i], deg[j])),
        "inverse_distance": lambda i, j: 1.0 / dist[i, j],
        "degree_sum": lambda i, j: deg[i] + deg[j],
    }
    for name, f in expect.items():
        w = SCHEMES[name](a, pos)
        for i, j in itertools.product(range(12), repeat=2):
            want = f(i, j) if a[i, j] else 0.0
            assert w[i, j] == pytest.approx(want, rel=1e-12), (name, i, j)


def test_direct_functions_equal_registry() -> None:
    a = random_connected(10, 0.4, 5)
    pos = np.random.default_rng(5).uniform(size=(10, 3))
    np.testing.assert_array_equal(SCHEMES["equal"](a), equal(a))
    np.testing.assert_array_equal(SCHEMES["inverse_degree"](a), inverse_degree(a))
    np.testing.assert_array_equal(SCHEMES["metropolis"](a), metropolis(a))
    np.testing.assert_array_equal(SCHEMES["degree_sum"](a), degree_sum(a))
    np.testing.assert_array_equal(SCHEMES["distance"](a, pos), distance_proportional(a, pos))
    np.testing.assert_array_equal(SCHEMES["inverse_distance"](a, pos), inverse_distance(a, pos))
    d = pairwise_distances(pos)
    np.testing.assert_allclose(distance_proportional(a, distances=d), distance_proportional(a, pos))


@pytest.mark.parametrize("name", EDGE_SCHEMES)
def test_edge_weight_is_symmetric_and_matches_matrix(name: str) -> None:
    a = random_connected(11, 0.4, 8)
    pos = np.random.default_rng(8).normal(size=(11, 2))
    deg = a.sum(axis=1).astype(int)
    w = SCHEMES[name](a, pos)
    d = pairwise_distances(pos)
    for i, j in zip(*np.nonzero(np.triu(a, 1)), strict=True):
        wij = edge_weight(name, int(deg[i]), int(deg[j]), float(d[i, j]))
        wji = edge_weight(name, int(deg[j]), int(deg[i]), float(d[j, i]))
        assert wij == wji  # bit for bit: both ends compute the same number
        assert wij == pytest.approx(w[i, j], rel=1e-12)


@pytest.mark.parametrize("name", EDGE_SCHEMES)
def test_edge_weights_equal_edge_weight_bit_for_bit(name: str) -> None:
    rng = np.random.default_rng(3)
    dj = rng.integers(1, 40, size=25)
    dist = rng.uniform(0.01, 3.0, size=25)
    got = edge_weights(name, 7, dj, dist)
    want = [edge_weight(name, 7, int(a), float(b)) for a, b in zip(dj, dist, strict=True)]
    assert got.tolist() == want
    assert edge_weights(name, 3, np.zeros(0), np.zeros(0)).shape == (0,)
    with pytest.raises(CoreValueError, match="d_j: expected integer degrees >= 1"):
        edge_weights(name, 3, [2, 0], [1.0, 1.0])


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (("median", 2, 3, 1.0), "scheme: expected one of"),
        (("inverse_degree", 0, 3, None), "d_i: expected a neighbour count"),
        (("metropolis", 2, 2.5, None), "d_j: expected a neighbour count"),
        (("distance", 2, 3, None), "distance: expected the link length"),
        (("inverse_distance", 2, 3, 0.0), r"distance: expected a finite distance > 0, got 0.0"),
        (("distance", 2, 3, -1.0), r"distance: expected a finite distance >= 0"),
    ],
)
def test_edge_weight_rejects_bad_input(args: tuple[object, ...], match: str) -> None:
    with pytest.raises(CoreValueError, match=match):
        edge_weight(*args)  # type: ignore[arg-type]


def test_scheme_needing_positions_says_so() -> None:
    with pytest.raises(CoreValueError, match="scheme 'distance' needs positions"):
        SCHEMES["distance"](ring_lattice(6, 2))
    with pytest.raises(CoreValueError, match="positions/distances: expected exactly one of them, got both"):
        distance_proportional(ring_lattice(6, 2), np.zeros((6, 2)), distances=np.zeros((6, 6)))


def test_validation_errors_name_the_argument() -> None:
    with pytest.raises(CoreValueError, match="adjacency: expected a symmetric matrix"):
        equal(np.array([[0.0, 1.0], [0.0, 0.0]]))
    want = r"positions: expected 4 rows \(one per node\), got shape \(3, 2\)"
    with pytest.raises(CoreValueError, match=want):
        distance_proportional(ring_lattice(4, 2), np.zeros((3, 2)))
    a = ring_lattice(4, 2)
    pos = np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    want = r"distances: expected linked nodes at distance > 0, got 0 for edge \(0, 1\)"
    with pytest.raises(CoreValueError, match=want):
        inverse_distance(a, pos)


def test_tau_complete_graph_equal_weights_is_one() -> None:
    for n in range(2, 9):
        k = np.ones((n, n)) - np.eye(n)
        assert tau_of(equal(k)) == pytest.approx(1.0, abs=1e-12)
        # any other weighting of the complete graph is slower
        assert tau_of(inverse_distance(k, np.arange(n, dtype=float))) > 1.0 + 1e-6 or n == 2


def test_tau_of_matches_numpy_and_is_none_when_disconnected() -> None:
    a = random_connected(10, 0.3, 1)
    w = inverse_degree(a)
    assert tau_of(w) == pytest.approx(np_tau(w), rel=1e-10)
    two = np.zeros((4, 4))
    two[0, 1] = two[1, 0] = two[2, 3] = two[3, 2] = 1.0
    assert tau_of(two) is None


@pytest.mark.parametrize(
    "adj",
    [
        ring_lattice(20, 4),
        ring_lattice(31, 10),
        np.ones((7, 7)) - np.eye(7),
        # the 4-cube: 3-regular
        np.array([[1.0 if bin(i ^ j).count("1") == 1 else 0.0 for j in range(16)] for i in range(16)]),
        degree_sequence_graph(np.full(40, 5), np.random.default_rng(2)),
    ],
    ids=["ring20k4", "ring31k10", "K7", "Q4", "random5reg"],
)
def test_inverse_degree_is_equal_weighting_on_regular_graphs(adj: np.ndarray) -> None:
    deg = adj.sum(axis=1)
    assert np.all(deg == deg[0])
    np.testing.assert_allclose(inverse_degree(adj), equal(adj) / (2 * deg[0]), rtol=1e-14)
    np.testing.assert_allclose(metropolis(adj), equal(adj) / (1 + deg[0]), rtol=1e-14)
    t_eq = tau_of(equal(adj))
    assert t_eq is not None
    assert tau_of(inverse_degree(adj)) == pytest.approx(t_eq, rel=1e-10)
    assert tau_of(metropolis(adj)) == pytest.approx(t_eq, rel=1e-10)


def test_bad_schemes_are_worse_than_equal_on_irregular_graphs() -> None:
    """Fig 3.7: degree-sum is consistently worse than equal weighting."""
    for seed in range(5):
        a = watts_strogatz(60, 6, 0.5, np.random.default_rng(seed))
        if tau_of(a) is None:
            continue
        assert tau_of(degree_sum(a)) > tau_of(equal(a))  # type: ignore[operator]


# --------------------------------------------------------------------------- circulant case


@pytest.mark.parametrize(("n", "k"), [(12, 4), (16, 6), (30, 10), (150, 80), (9, 8), (151, 150)])
def test_ring_closed_form_eigenvalues_match_numpy(n: int, k: int) -> None:
    """(3.5) for equal weights and for random (signed) weights."""
    rng = np.random.default_rng(n + k)
    for u in (np.ones(k // 2), rng.normal(size=k // 2)):
        w = np.zeros((n, n))
        for i in range(n):
            for p in range(1, k // 2 + 1):
                w[i, (i + p) % n] = w[(i + p) % n, i] = u[p - 1]
        np.testing.assert_allclose(circulant_weights(n, u), w)
        closed = np.sort(circulant_eigenvalues(n, u))
        np.testing.assert_allclose(closed, np.linalg.eigvalsh(np_laplacian(w)), atol=1e-9 * n)
    np.testing.assert_array_equal(ring_lattice(n, k), circulant_weights(n, np.ones(k // 2)))


@pytest.mark.parametrize(("n", "k"), [(12, 4), (16, 6), (40, 12), (150, 80), (150, 20)])
@pytest.mark.parametrize("nonnegative", [False, True])
def test_circulant_lp_spectrum_matches_numpy(n: int, k: int, nonnegative: bool) -> None:
    res = circulant_lp(n, k, nonnegative=nonnegative)
    w = np.zeros((n, n))
    for i in range(n):
        for p in range(1, k // 2 + 1):
            w[i, (i + p) % n] = w[(i + p) % n, i] = res.u[p - 1]
    ev = np.linalg.eigvalsh(np_laplacian(w))
    assert ev[0] == pytest.approx(0.0, abs=1e-9)
    assert res.lambda2 == pytest.approx(ev[1], rel=1e-9)
    assert res.lambda_max == pytest.approx(ev[-1], rel=1e-9)
    assert res.lambda_max == pytest.approx(1.0, abs=1e-7)  # the normalisation constraint is active
    assert res.tau == pytest.approx(ev[-1] / ev[1], rel=1e-9)
    if nonnegative:
        assert np.all(res.u >= -1e-12)
    t_eq = np_tau(ring_lattice(n, k))
    t_dist = np_tau(circulant_weights(n, np.arange(1.0, k // 2 + 1)))
    assert res.tau <= min(t_eq, t_dist) + 1e-9


def test_circulant_lp_nonnegative_is_no_better_than_unconstrained() -> None:
    for n, k in [(20, 6), (50, 20), (150, 80)]:
        free, nonneg = circulant_lp(n, k), circulant_lp(n, k, nonnegative=True)
        assert free.tau <= nonneg.tau + 1e-9
    # thesis: "optimal weights for nearby agents are very small (even negative), the most
    # distant agent's weight is large" (n = 150, k = 80)
    u = circulant_lp(150, 80).u
    assert u.min() < 0.0
    assert np.argmax(u) == 39
    assert u[-1] > 10 * np.median(np.abs(u))


def test_circulant_k2_is_the_cycle() -> None:
    # cycle C_n: only one weight, tau = lambda_max / lambda_2 of the cycle
    res = circulant_lp(10, 2)
    want = (1 - math.cos(2 * math.pi * 5 / 10)) / (1 - math.cos(2 * math.pi / 10))
    assert res.tau == pytest.approx(want, rel=1e-12)


@pytest.mark.parametrize(
    ("n", "k", "match"),
    [
        (10, 3, "k: expected an even"),
        (10, 10, "k: expected an even"),
        (2, 2, "n: expected at least 3"),
        (10.0, 2, "n: expected an integer"),
    ],
)
def test_circulant_lp_rejects_bad_sizes(n: int, k: int, match: str) -> None:
    with pytest.raises(CoreValueError, match=match):
        circulant_lp(n, k)


# --------------------------------------------------------------------------- LMI optimum


def test_haar_basis_is_orthonormal_complement_of_ones() -> None:
    for n in (2, 3, 7, 16, 33):
        a = haar_basis(n)
        assert a.shape == (n, n - 1)
        np.testing.assert_allclose(a.T @ a, np.eye(n - 1), atol=1e-12)
        np.testing.assert_allclose(a.T @ np.ones(n), 0.0, atol=1e-12)


@pytest.mark.parametrize(("n", "k"), [(12, 4), (14, 6), (16, 4)])
def test_lmi_equals_lp_on_rings(n: int, k: int) -> None:
    lmi = optimal_lmi(ring_lattice(n, k))
    lp = circulant_lp(n, k)
    assert lmi.tau == pytest.approx(lp.tau, rel=1e-5)
    assert lmi.lambda_max == pytest.approx(1.0, abs=1e-5)
    assert 1.0 / lmi.solver_lambda == pytest.approx(lp.tau, rel=1e-5)
    assert np_tau(lmi.weights) == pytest.approx(lmi.tau, rel=1e-9)


@pytest.mark.parametrize("seed", range(4))
def test_lmi_beats_heuristics_on_random_graphs(seed: int) -> None:
    a = random_connected(10, 0.35, 100 + seed)
    opt = optimal_lmi(a)
    nonneg = optimal_lmi(a, nonnegative=True)
    taus = [np_tau(equal(a)), np_tau(inverse_degree(a)), np_tau(metropolis(a))]
    assert opt.tau <= min(taus) + 1e-6
    # nonnegative: weights >= 0, only on edges, tau between the free optimum and equal
    assert np.all(nonneg.weights >= 0.0)
    assert np.all(nonneg.weights[a == 0] == 0.0) and np.all(opt.weights[a == 0] == 0.0)
    assert opt.tau - 1e-6 <= nonneg.tau <= taus[0] + 1e-6
    assert nonneg.tau <= min(taus) + 1e-6
    # the tau reported is that of the returned weights
    assert np_tau(opt.weights) == pytest.approx(opt.tau, rel=1e-9)
    assert np_tau(nonneg.weights) == pytest.approx(nonneg.tau, rel=1e-9)


@settings(max_examples=60, deadline=None)
@given(seed=st.sampled_from([0, 1]), raw=st.lists(st.floats(0.01, 10.0), min_size=40, max_size=40))
def test_no_positive_weighting_beats_the_nonnegative_optimum(seed: int, raw: list[float]) -> None:
    a, t_opt = lmi_cached(seed, True)
    iu, ju = np.nonzero(np.triu(a, 1))
    w = np.zeros_like(a)
    vals = np.resize(np.asarray(raw), iu.size)
    w[iu, ju] = vals
    w[ju, iu] = vals
    assert np_tau(w) >= t_opt * (1 - 1e-6)


@settings(max_examples=60, deadline=None)
@given(seed=st.sampled_from([0, 1]), raw=st.lists(st.floats(-1.0, 10.0), min_size=40, max_size=40))
def test_no_signed_weighting_beats_the_free_optimum(seed: int, raw: list[float]) -> None:
    a, t_opt = lmi_cached(seed, False)
    iu, ju = np.nonzero(np.triu(a, 1))
    w = np.zeros_like(a)
    vals = np.resize(np.asarray(raw), iu.size)
    w[iu, ju] = vals
    w[ju, iu] = vals
    ev = np.linalg.eigvalsh(np_laplacian(w))
    if ev[1] > 1e-9:
        assert ev[-1] / ev[1] >= t_opt * (1 - 1e-6)


def test_lmi_rejects_disconnected() -> None:
    two = np.zeros((4, 4))
    two[0, 1] = two[1, 0] = two[2, 3] = two[3, 2] = 1.0
    with pytest.raises(CoreValueError, match="adjacency: expected a connected graph"):
        optimal_lmi(two)


def test_lmi_single_edge() -> None:
    res = optimal_lmi(np.array([[0.0, 1.0], [1.0, 0.0]]))
    assert res.tau == pytest.approx(1.0, abs=1e-7)


# --------------------------------------------------------------------------- Fig 3.4


def test_fig34_graph_reproduces_the_thesis_taus(fig34_graph: np.ndarray) -> None:
    """Thesis Fig 3.4: tau = 3.73 (equal), 3.43 (inverse degree), 3.00 (LMI)."""
    a = fig34_graph
    assert a.shape == (6, 6) and a.sum() / 2 == 8
    t_eq = np_tau(equal(a))
    assert t_eq == pytest.approx(2.0 + math.sqrt(3.0), rel=1e-12)
    assert round(t_eq, 2) == 3.73
    assert round(np_tau(inverse_degree(a)), 2) == 3.43
    opt = optimal_lmi(a)
    assert opt.tau == pytest.approx(3.0, abs=1e-5)
    # the optimum needs no negative weights on this graph
    assert optimal_lmi(a, nonnegative=True).tau == pytest.approx(3.0, abs=1e-5)


def test_ring_distances_helper_on_evenly_spaced_points() -> None:
    n = 12
    th = 2 * np.pi * np.arange(n) / n
    d = ring_distances(th)
    for i, j in itertools.product(range(n), repeat=2):
        off = min(abs(i - j), n - abs(i - j))
        assert d[i, j] == pytest.approx(2 * np.pi * off / n, abs=1e-12)
    # distance weights on the evenly spaced ring = u_p proportional to p
    w = distance_proportional(ring_lattice(n, 6), distances=d)
    np.testing.assert_allclose(w, circulant_weights(n, 2 * np.pi * np.arange(1, 4) / n), atol=1e-12)
