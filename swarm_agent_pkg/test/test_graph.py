"""Graph tools against brute-force and closed-form references."""

from __future__ import annotations

import numpy as np
import pytest

from swarm_agent_pkg.core.graph import (
    adjacency_from_edges,
    degrees,
    edges_of,
    gaussian_sigma,
    gaussian_weights,
    is_connected,
    laplacian,
    local_lambda_max_bound,
    radius_graph,
    spectrum,
)
from swarm_common.validate import CoreValueError


def test_laplacian_rows_sum_to_zero_and_match_definition():
    rng = np.random.default_rng(0)
    a = np.triu(rng.uniform(0, 2, (6, 6)), 1)
    a = a + a.T
    lap = laplacian(a)
    for i in range(6):
        for j in range(6):
            want = sum(a[i, k] for k in range(6) if k != i) if i == j else -a[i, j]
            assert lap[i, j] == pytest.approx(want)
    assert np.allclose(lap @ np.ones(6), 0.0)


@pytest.mark.parametrize("n", [3, 5, 8])
def test_spectrum_of_cycle_and_path_match_closed_forms(n):
    cyc = adjacency_from_edges(n, [(i, (i + 1) % n) for i in range(n)])
    path = adjacency_from_edges(n, [(i, i + 1) for i in range(n - 1)])
    s = spectrum(laplacian(cyc))
    # cycle: 2 - 2 cos(2 pi k / n)
    ev = sorted(2 - 2 * np.cos(2 * np.pi * k / n) for k in range(n))
    assert s.lambda2 == pytest.approx(ev[1])
    assert s.lambda_max == pytest.approx(ev[-1])
    assert s.tau == pytest.approx(ev[-1] / ev[1])
    # path: 2 - 2 cos(pi k / n), lambda2 = 2 (1 - cos(pi / n)) (the worst case of 5.21)
    sp = spectrum(laplacian(path))
    assert sp.lambda2 == pytest.approx(2 * (1 - np.cos(np.pi / n)))
    assert sp.lambda_max == pytest.approx(2 - 2 * np.cos(np.pi * (n - 1) / n))


def test_complete_graph_has_tau_one():
    n = 7
    s = spectrum(laplacian(np.ones((n, n)) - np.eye(n)))
    assert s.lambda2 == pytest.approx(n)
    assert s.tau == pytest.approx(1.0)


def test_disconnected_graph_reports_zero_lambda2_and_no_tau():
    a = adjacency_from_edges(4, [(0, 1), (2, 3)])
    s = spectrum(laplacian(a))
    assert not s.connected and s.lambda2 == 0.0 and s.tau is None
    assert s.lambda_max == pytest.approx(2.0)
    assert not is_connected(a)
    assert is_connected(adjacency_from_edges(4, [(0, 1), (1, 2), (2, 3)]))


def test_connectedness_agrees_with_lambda2_on_random_graphs():
    rng = np.random.default_rng(3)
    for _ in range(50):
        n = int(rng.integers(2, 10))
        a = np.triu((rng.random((n, n)) < 0.3).astype(float), 1)
        a = a + a.T
        assert is_connected(a) == (np.sort(np.linalg.eigvalsh(np.diag(a.sum(1)) - a))[1] > 1e-9)


def test_local_lambda_max_bounds_hold_on_random_graphs_and_are_exact_on_complete_ones():
    """Das's bound from each agent's view (its degree, its neighbours' degrees and the neighbours
    it shares with each) against numpy's largest Laplacian eigenvalue."""
    rng = np.random.default_rng(11)
    slack = []
    for _ in range(300):
        n = int(rng.integers(2, 25))
        a = np.triu((rng.random((n, n)) < rng.uniform(0.1, 1.0)).astype(float), 1)
        a = a + a.T
        d = a.sum(1).astype(int)
        common = (a @ a).astype(int)
        local = [local_lambda_max_bound(int(d[i]), d[a[i] > 0], common[i][a[i] > 0]) for i in range(n)]
        lam = float(np.linalg.eigvalsh(np.diag(d) - a)[-1])
        bound = max(local)
        assert lam <= bound + 1e-9
        assert bound <= max((d[i] + d[j] for i, j in zip(*np.nonzero(a), strict=True)), default=0)
        slack.append(bound - lam)
    assert min(slack) < 1e-9  # attained (complete graphs among them)
    for n in (2, 5, 8, 16):
        assert local_lambda_max_bound(n - 1, [n - 1] * (n - 1), [n - 2] * (n - 1)) == n
    assert local_lambda_max_bound(0, [], []) == 0.0


def test_radius_graph_matches_brute_force():
    rng = np.random.default_rng(1)
    p = rng.uniform(0, 3, (20, 2))
    a = radius_graph(p, 1.0)
    for i in range(20):
        for j in range(20):
            want = 1.0 if i != j and np.hypot(*(p[i] - p[j])) <= 1.0 else 0.0
            assert a[i, j] == want
    assert np.array_equal(degrees(a), a.sum(axis=1).astype(int))
    assert len(edges_of(a)) == int(a.sum() / 2)


def test_gaussian_weights_fall_to_epsilon_at_the_radius():
    r, eps = 20.0, 0.01
    sigma = gaussian_sigma(r, eps)
    assert np.exp(-(r**2) / (2 * sigma**2)) == pytest.approx(eps)
    p = np.array([[0.0, 0.0], [r, 0.0], [r / 2, 0.0], [0.0, r + 1e-6]])
    w = gaussian_weights(p, r, eps)
    assert w[0, 1] == pytest.approx(eps)
    assert w[0, 2] == pytest.approx(np.exp(-((r / 2) ** 2) / (2 * sigma**2)))
    assert w[0, 3] == 0.0 and w[0, 0] == 0.0
    assert np.allclose(w, w.T)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: adjacency_from_edges(3, [(0, 3)]), r"edges\[0\]: node out of range"),
        (lambda: adjacency_from_edges(3, [(1, 1)]), r"edges\[0\]: self-loop"),
        (lambda: laplacian([[0, 1], [2, 0]]), "weights: expected a symmetric matrix"),
        (lambda: laplacian(np.zeros((2, 3))), r"weights: expected a square matrix, got shape \(2, 3\)"),
        (lambda: radius_graph(np.zeros((3, 2)), -1.0), "radius: expected a finite value > 0"),
        (lambda: gaussian_sigma(1.0, 1.5), "epsilon: expected 0 < epsilon < 1"),
    ],
)
def test_bad_input_names_the_argument(call, match):
    with pytest.raises(CoreValueError, match=match):
        call()
