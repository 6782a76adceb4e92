"""The lambda_2 estimator's default design (core/connectivity_auto.py), checked against numpy's
eigenvalues, the closed-form consensus modes and the full nonlinear network."""

from __future__ import annotations

import math

import numpy as np
import pytest

from swarm_agent_pkg.core.connectivity import check_theorem4, simulate_connectivity, spectral_radius
from swarm_agent_pkg.core.connectivity_auto import (
    FLOOD_SIZE,
    KI_HAT,
    KP_HAT,
    AutoDesign,
    AutoPowerIteration,
    Bounds,
    Flood,
    gamma_hat,
    graph_bounds,
)
from swarm_agent_pkg.core.estimators import consensus_radius
from swarm_agent_pkg.core.graph_models import lambda2_graphs
from swarm_common.validate import CoreValueError

GRAPHS = lambda2_graphs(40)


def eig(a: np.ndarray) -> np.ndarray:
    return np.linalg.eigvalsh(np.diag(a.sum(axis=1)) - a)


@pytest.mark.parametrize("weighted", [False, True])
def test_the_local_bounds_bound_numpys_eigenvalues(weighted: bool) -> None:
    rng = np.random.default_rng(3)
    for name, adj in GRAPHS.items():
        w = adj
        if weighted:  # weights above 1 too: Anderson-Morley and Fiedler hold for any positive weights
            w = np.triu(adj * rng.uniform(0.05, 2.0, adj.shape), 1)
            w = w + w.T
        b = graph_bounds(w)
        unweighted, weighted_ev = eig(adj), eig(w)
        assert unweighted[-1] <= b.lambda_hi * (1 + 1e-12), name
        assert weighted_ev[-1] <= b.lambda_w * (1 + 1e-12), name
        assert weighted_ev[1] <= b.lambda2_up * (1 + 1e-12), name
    # tight where they should be: the complete graph's lambda_2 = lambda_max = n
    b = graph_bounds(GRAPHS["complete_8"])
    assert b.lambda2_up == pytest.approx(8.0) and b.lambda_hi == pytest.approx(14.0)


def flood_rounds(w: np.ndarray, floods: list[Flood], rounds: int) -> None:
    """Synchronous exchanges of the flood blocks over the graph ``w``."""
    n = w.shape[0]
    for _ in range(rounds):
        blocks = [f.block.copy() for f in floods]
        for i in range(n):
            ids = np.flatnonzero(w[i] > 0)
            floods[i].update(ids.size, w[i, ids], np.array([blocks[j] for j in ids]).reshape(-1, FLOOD_SIZE))


def diameter(adj: np.ndarray) -> int:
    n = adj.shape[0]
    d = np.where(adj > 0, 1.0, np.inf)
    np.fill_diagonal(d, 0.0)
    for k in range(n):  # Floyd-Warshall
        d = np.minimum(d, d[:, [k]] + d[[k], :])
    return int(d.max())


def test_the_flood_settles_on_the_graphs_bounds_in_diameter_exchanges_and_forgets() -> None:
    for name in ("fig4_1", "line_8", "star_8", "ring_chords_8", "rgg_3_n8" if "rgg_3_n8" in GRAPHS else "ring_8"):
        w = GRAPHS[name]
        n = w.shape[0]
        floods = [Flood(n - 1) for _ in range(n)]
        # one exchange makes the local terms (they need the neighbours' degrees), then diameter more
        flood_rounds(w, floods, 1 + diameter(w))
        want = graph_bounds(w)
        for f in floods:
            assert f.bounds() == pytest.approx(want), name
    # the hub of a star loses all but one spoke: the old maximum dies out within n - 1 exchanges
    star = GRAPHS["star_8"]
    n = star.shape[0]
    floods = [Flood(n - 1) for _ in range(n)]
    flood_rounds(star, floods, n)
    line = np.zeros_like(star)
    for i in range(n - 1):  # the path 0-1-...-7
        line[i, i + 1] = line[i + 1, i] = 1.0
    flood_rounds(line, floods, 2 * n)
    for f in floods:
        assert f.bounds() == pytest.approx(graph_bounds(line))


def mode_radius(g: np.ndarray, kp: np.ndarray, ki: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """The sampled PI consensus's contraction (dt = 1) from the trace and determinant of each
    mode's 2 x 2 step ``[[d - h kp l, h ki l], [-ki l, 1]]``, vectorised over gain triples
    (``g``, ``kp``, ``ki`` of one shape) and the modes ``lam`` (last axis)."""
    g, kp, ki = (np.asarray(v, dtype=np.float64)[..., None] for v in (g, kp, ki))
    d = np.exp(-g)
    h = -np.expm1(-g) / g
    a11 = d - h * kp * lam
    tr = a11 + 1.0
    det = a11 + h * ki**2 * lam**2
    disc = np.sqrt((tr**2 / 4 - det).astype(np.complex128))
    ev = np.maximum(np.abs(tr / 2 + disc), np.abs(tr / 2 - disc))
    return np.maximum(ev.max(axis=-1), d[..., 0])


def test_the_flood_holds_still_while_noise_moves_the_weights_a_little() -> None:
    """Camera noise changes every weight a hair each exchange; the flooded bounds stay put (an
    old copy of the minimum, a hair smaller, used to circulate until it expired: the bound jumped
    and the gains switched twice a second in the stack)."""
    rng = np.random.default_rng(4)
    w0 = GRAPHS["fig4_1"] * 0.9999
    n = w0.shape[0]
    floods = [Flood(n - 1) for _ in range(n)]
    seen = set()
    for r in range(60):
        jitter = np.triu(w0 * (1.0 + 1e-4 * rng.standard_normal(w0.shape)), 1)
        flood_rounds(jitter + jitter.T, floods, 1)
        if r >= n + 1:
            seen.add(floods[0].bounds().rounded())
    assert seen == {graph_bounds(w0).rounded()}


@pytest.mark.parametrize("ratio", [1.5, 3.0, 5.4, 15.0, 40.0, 200.0])
def test_the_consensus_design_is_stable_on_every_mode_and_near_the_three_gain_optimum(ratio: float) -> None:
    g = gamma_hat(ratio)
    all_modes = np.concatenate([np.geomspace(1e-6, 1.0, 300), [1.0]])
    speed = np.geomspace(1.0 / ratio, 1.0, 120)
    # the core's closed form and this one agree, and the design is stable on every mode
    assert mode_radius(np.array(g), np.array(KP_HAT), np.array(KI_HAT), speed) == pytest.approx(
        consensus_radius(g, KP_HAT, KI_HAT, 1.0, speed), rel=1e-9)
    assert consensus_radius(g, KP_HAT, KI_HAT, 1.0, all_modes) < 1.0
    mine = consensus_radius(g, KP_HAT, KI_HAT, 1.0, speed)
    # a grid over all three normalised gains finds nothing markedly better among the stable ones
    axis = np.geomspace(1e-3, 6.0, 28)
    gg, kp, ki = np.meshgrid(axis, axis, axis, indexing="ij")
    stable = mode_radius(gg, kp, ki, all_modes) < 1.0
    best = float(mode_radius(gg, kp, ki, speed)[stable].min())
    assert mine <= best + 0.01
    # about 1 / ratio for wide spectra: the network mean relaxes as exp(-gamma dt)
    if ratio >= 15:
        assert g * ratio == pytest.approx(1.0, rel=0.1)


def test_the_gains_keep_theorem4_and_the_laplacian_step_for_every_graph_within_the_bounds() -> None:
    d = AutoDesign(10.0, 32)
    for name, w in GRAPHS.items():
        b = graph_bounds(w)
        g = d.gains(b.rounded())
        lam = eig(w)
        check_theorem4(g, lam[1])  # raises on a violation
        assert g.k1 > g.k3 > 1.7 * g.k2 * b.lambda2_up * (1 - 1e-12), name
        assert g.k2 * d.dt * lam[-1] <= 0.5 + 1e-12, name
        assert g.k3 <= g.gamma * (1 + 1e-12) and g.deflate and not g.cap


def test_the_settled_map_is_stable_on_small_graphs_of_every_kind() -> None:
    """Spectral radius of the linearised network map (central differences of the map itself)."""
    names = [k for k, w in GRAPHS.items() if w.shape[0] <= 12]
    assert len(names) >= 16
    for name in names:
        w = GRAPHS[name]
        lam = eig(w)
        if lam[2] - lam[1] < 1e-9:  # a repeated lambda_2: the Fiedler direction is free (radius 1 exactly)
            continue
        rho = spectral_radius(AutoDesign(10.0, w.shape[0]).gains(graph_bounds(w).rounded()), w, 0.1)
        assert rho < 1.0, name


@pytest.mark.parametrize("loss", [0.0, 0.2])
def test_every_agent_finds_numpys_lambda2_on_graphs_nobody_tuned_for(loss: float) -> None:
    # one of each kind (the whole collection, 114 graphs: ./scripts/swarm bench-lambda2)
    names = ["fig4_1", "star_8", "complete_8", "ring_chords_8", "line_3"]
    names += [k for k in GRAPHS if k.startswith("rgg_") and int(k.split("_n")[1]) <= 10][:2]
    if loss > 0:  # the lossy runs on the kinds whose consensus the loss hits hardest (suite budget)
        names = ["fig4_1", "complete_8", "ring_chords_8", names[-1]]
    for k, name in enumerate(names):
        w = GRAPHS[name]
        lam = eig(w)
        run = simulate_connectivity(w, AutoDesign(10.0, w.shape[0]), dt=0.1, t_end=60.0, loss=loss, seed=k)
        assert run.diverged is None, name
        if lam[-1] / lam[1] <= 15:
            assert run.time_within(0.01) is not None, (name, run.estimates[-1], lam[1])
            assert np.all(np.abs(run.estimates[-1] - lam[1]) <= 0.01 * lam[1]), name
    if loss > 0:
        return
    # and on a graph beyond the design's ratio (the 32-ring, lambda_max / lambda_2 = 104) nothing diverges
    w = GRAPHS["ring_32"]
    run = simulate_connectivity(w, AutoDesign(10.0, 32), dt=0.1, t_end=15.0, seed=1)
    assert run.diverged is None and np.all(np.abs(run.x[-1]) < 10.0)


def test_the_estimator_holds_until_the_flood_settles_and_counts_its_switches() -> None:
    w = GRAPHS["fig4_1"]
    d = AutoDesign(10.0, 8)
    run = simulate_connectivity(w, d, dt=0.1, t_end=2.0, seed=0)
    k = d.settle_rounds
    held = run.x[:k]  # no estimator step before the flood has settled
    assert np.all(held == run.x[0]) and np.all(np.isnan(run.estimates[:k]))
    assert not np.all(run.x[k + 1] == run.x[0])
    assert np.all(np.isfinite(run.estimates[k:]))
    # a graph that grows: the agents remake their gains (more conservative) and count it
    star = GRAPHS["star_8"]
    grown = np.ones((8, 8)) - np.eye(8)
    agents = [AutoPowerIteration(d, x0) for x0 in np.linspace(-1, 1, 8)]

    def exchange(g: np.ndarray) -> None:
        msgs = [a.message() for a in agents]
        for i, a in enumerate(agents):
            ids = np.flatnonzero(g[i] > 0)
            a.step(np.array([msgs[j] for j in ids]), g[i, ids], 0.1)

    for _ in range(10):
        exchange(star)
    before = [a.gains for a in agents]
    assert all(g == before[0] for g in before) and all(a.switches == 0 for a in agents)
    for _ in range(10):
        exchange(grown)
    assert all(a.switches >= 1 for a in agents)
    after = agents[0].gains
    assert after is not None and before[0] is not None and after.kp < before[0].kp


def test_bad_designs_and_graphs_are_refused_by_name() -> None:
    with pytest.raises(CoreValueError, match="n_max"):
        AutoDesign(10.0, 1)
    with pytest.raises(CoreValueError, match="ratio"):
        AutoDesign(10.0, 8, ratio=1.0)
    with pytest.raises(CoreValueError, match="rate_hz"):
        AutoDesign(0.0, 8)
    isolated = np.zeros((3, 3))
    isolated[0, 1] = isolated[1, 0] = 1.0
    with pytest.raises(CoreValueError, match="without neighbours"):
        graph_bounds(isolated)
    with pytest.raises(CoreValueError, match="bounds"):
        AutoDesign(10.0, 8).gains(Bounds(0.0, 0.0, 0.0))
    assert math.isnan(AutoPowerIteration(AutoDesign(10.0, 4), 0.3).lambda2())
