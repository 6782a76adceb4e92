"""core.connectivity (thesis Ch. 4) against independent computations.

The references never call the module: numpy eigenvalues / eigenvectors of the Laplacian built
here from the weights, a scipy ``solve_ivp`` integration of the continuous system (4.3) with the
PI consensus (4.9-4.10) written out below, that system's Jacobian at Theorem 4's fixed point
(closed-form blocks), finite differences of numpy's lambda_2, and closed forms from the
thesis's appendix (A.8-A.12). The module's own functions are only compared with these.

Gains. The thesis's Example 1 gains are used on its Fig 4.1 graph. Their slowest mode (the PI
integral state of the ``x^2`` consensus, in the Fiedler pattern) decays at only 0.125 /s, so the
estimate needs about 45 s to come within 1 %: too slow for many random graphs. Those use gains
of the thesis's shape scaled to the graph and the step (:func:`scaled_gains`), with a duration
set from the independent linearisation (:func:`slowest_rate`).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import asdict, replace
from itertools import pairwise
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from scipy.linalg import null_space

from swarm_agent_pkg.core.connectivity import (
    GAIN_SETS,
    ConnectivityGains,
    ConnectivityRun,
    GainError,
    PowerIteration,
    check_theorem4,
    consensus_radius,
    control,
    fast_gains,
    fixed_point,
    laplacian_step_ok,
    network_map,
    rayleigh_readout,
    readout,
    readout_ratio,
    simulate_connectivity,
    spectral_radius,
)
from swarm_agent_pkg.core.graph import gaussian_sigma, gaussian_weights
from swarm_common.validate import CoreValueError

FloatArray = npt.NDArray[np.float64]

THESIS = GAIN_SETS["thesis"]  # Example 1: gamma 25, K_P 50, K_I 10, k1 6, k2 1, k3 20
#: Fig 4.1 (nodes renumbered from 0); the thesis gives its spectrum as {0, 0.83, 2.69, 4.00, 4.48}
FIG41_EDGES = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 4)]
GAIN_FIELDS = ["gamma", "kp", "ki", "k1", "k2", "k3"]


# ------------------------------------------------------------------ references (no module code)
def adjacency(n: int, edges: list[tuple[int, int]], weights: list[float] | None = None) -> FloatArray:
    a = np.zeros((n, n))
    for e, (i, j) in enumerate(edges):
        a[i, j] = a[j, i] = 1.0 if weights is None else weights[e]
    return a


def fig41() -> FloatArray:
    return adjacency(5, FIG41_EDGES)


def lap(a: FloatArray) -> FloatArray:
    """Weighted Laplacian D - A, written out here (the reference must not share code with the module)."""
    return np.diag(a.sum(axis=1)) - a


def unweighted_lap(a: FloatArray) -> FloatArray:
    """The Laplacian of the edge set: (4.9-4.10) sum over neighbours without weights."""
    return lap((a > 0.0).astype(np.float64))


def fiedler(a: FloatArray) -> tuple[float, FloatArray]:
    ev, vec = np.linalg.eigh(lap(a))
    return float(ev[1]), vec[:, 1]


def lambda2_of(a: FloatArray) -> float:
    return float(np.linalg.eigvalsh(lap(a))[1])


def theorem4_norm(g: ConnectivityGains, lam2: float, n: int) -> float:
    """Theorem 4: |v~_2| = sqrt(n (k3 - k2 lambda_2) / k3)."""
    return math.sqrt(n * (g.k3 - g.k2 * lam2) / g.k3)


def continuous_rhs(g: ConnectivityGains, a: FloatArray) -> Callable[[float, FloatArray], FloatArray]:
    """(4.3) with agent i's Ave replaced by its PI estimates (4.9-4.10): state [x, z1, z2, w1, w2]."""
    n = a.shape[0]
    lw, lu = lap(a), unweighted_lap(a)

    def rhs(_t: float, s: FloatArray) -> FloatArray:
        x, z1, z2, w1, w2 = s.reshape(5, n)
        dx = -g.k1 * z1 - g.k2 * (lw @ x) - g.k3 * (z2 - 1.0) * ((x - z1) if g.deflate else x)
        dz1 = g.gamma * (x - z1) - g.kp * (lu @ z1) + g.ki * (lu @ w1)
        dz2 = g.gamma * (x * x - z2) - g.kp * (lu @ z2) + g.ki * (lu @ w2)
        out: FloatArray = np.concatenate([dx, dz1, dz2, -g.ki * (lu @ z1), -g.ki * (lu @ z2)])
        return out

    return rhs


def continuous_fixed_point(g: ConnectivityGains, a: FloatArray) -> FloatArray:
    """Theorem 4's point of the continuous network: x = scaled Fiedler vector, z = [Ave x, Ave x^2],
    and the integral states from gamma (alpha - z) + K_I L_u w = 0 with sum(w) = 0."""
    n = a.shape[0]
    lam2, v2 = fiedler(a)
    x = v2 * theorem4_norm(g, lam2, n)
    q = float(np.mean(x**2))
    pinv = np.linalg.pinv(g.ki * unweighted_lap(a))
    w1 = -pinv @ (g.gamma * x)
    w2 = -pinv @ (g.gamma * (x**2 - q))
    return np.concatenate([x, np.zeros(n), np.full(n, q), w1, w2])


def continuous_jacobian(g: ConnectivityGains, a: FloatArray, x: FloatArray, z1: FloatArray,
                        z2: FloatArray) -> FloatArray:
    """Jacobian of :func:`continuous_rhs` at (x, z1, z2) (it does not depend on w), by hand."""
    n = a.shape[0]
    lw, lu = lap(a), unweighted_lap(a)
    eye, zero = np.eye(n), np.zeros((n, n))
    return np.block([
        [-g.k2 * lw - g.k3 * np.diag(z2 - 1.0), -g.k1 * eye, -g.k3 * np.diag(x), zero, zero],
        [g.gamma * eye, -g.gamma * eye - g.kp * lu, zero, g.ki * lu, zero],
        [2.0 * g.gamma * np.diag(x), zero, -g.gamma * eye - g.kp * lu, zero, g.ki * lu],
        [zero, -g.ki * lu, zero, zero, zero],
        [zero, zero, -g.ki * lu, zero, zero],
    ])


def restricted_eigenvalues(jac: FloatArray, n: int, *, discrete: bool = False) -> npt.NDArray[np.complex128]:
    """Eigenvalues on sum(w1) = sum(w2) = 0, a subspace the dynamics keep: both sums are conserved,
    so their indicator rows are left eigenvectors of jac (eigenvalue 0, or 1 for a discrete map)."""
    e = np.zeros((2, 5 * n))
    e[0, 3 * n : 4 * n] = e[1, 4 * n :] = 1.0
    assert np.allclose(e @ jac, e if discrete else 0.0, atol=1e-6)
    q = null_space(e)
    ev: npt.NDArray[np.complex128] = np.linalg.eigvals(q.T @ jac @ q)
    return ev


def slowest_rate(g: ConnectivityGains, a: FloatArray) -> float:
    """Decay rate (1/s) of the slowest mode of the continuous network at Theorem 4's point."""
    n = a.shape[0]
    s = continuous_fixed_point(g, a)
    jac = continuous_jacobian(g, a, s[:n], s[n : 2 * n], s[2 * n : 3 * n])
    return float(-np.max(restricted_eigenvalues(jac, n).real))


def discrete_fixed_point(g: ConnectivityGains, a: FloatArray, dt: float) -> FloatArray:
    """The fixed point of the documented discrete update, in closed form.

    x and z are Theorem 4's. The consensus step (estimators module docstring, 1-3) keeps
    v = z iff (1 - e^(-gamma dt)) (alpha - z) + L_b w = 0, with L_b the Laplacian of the
    integral edge gains min(h K_I, cap_ij / 2), h = (1 - e^(-gamma dt)) / gamma,
    cap_ij = (1 + e^(-gamma dt)) / (2 (1 + max(d_i, d_j))) (neighbour counts).
    """
    n = a.shape[0]
    lam2, v2 = fiedler(a)
    x = v2 * theorem4_norm(g, lam2, n)
    q = float(np.mean(x**2))
    link = (a > 0.0).astype(np.float64)
    deg = link.sum(axis=1)
    decay = math.exp(-g.gamma * dt)
    h = (1.0 - decay) / g.gamma
    cap = (1.0 + decay) / (2.0 * (1.0 + np.maximum(deg[:, None], deg[None, :]))) if g.cap else np.inf
    pinv = np.linalg.pinv(lap(link * np.minimum(h * g.ki, 0.5 * cap)))
    w1 = -pinv @ ((1.0 - decay) * x)
    w2 = -pinv @ ((1.0 - decay) * (x**2 - q))
    return np.concatenate([x, np.zeros(n), np.full(n, q), w1, w2])


def cap_inactive(g: ConnectivityGains, a: FloatArray, dt: float) -> bool:
    """The consensus's edge-gain cap (estimators module docstring, 3) changes no edge."""
    link = a > 0.0
    deg = link.sum(axis=1).astype(np.float64)
    decay = math.exp(-g.gamma * dt)
    h = (1.0 - decay) / g.gamma
    cap = ((1.0 + decay) / (2.0 * (1.0 + np.maximum(deg[:, None], deg[None, :]))))[link]
    return bool(h * g.kp <= cap.min() and max(h, dt) * g.ki <= 0.5 * cap.min())


def scaled_gains(a: FloatArray, dt: float) -> ConnectivityGains:
    """Gains of the thesis's shape for this graph and step (the tests' design, in per-step units).

    ``k2 dt lambda_max = 0.2`` (the fastest Laplacian mode moves by a fifth per step);
    ``k1 = k3 = 1.2 k2 lambda_max`` (Theorem 4 with 20 % margin for any lambda_2 <= lambda_max);
    consensus ``K_P dt = 0.8 / (1 + d_max)``, ``K_I = K_P / 2``, ``gamma dt = 0.3``: below the
    cap (checked), the PI skew rule ``K_I / K_P <= 0.7``, and stable in continuous time on every
    graph tried while designing (a gamma below ~0.2 per step lets the loop oscillate).
    """
    lmax = float(np.linalg.eigvalsh(lap(a))[-1])
    dmax = float((a > 0.0).sum(axis=1).max())
    k2 = 0.2 / (lmax * dt)
    kp = 0.8 / ((1.0 + dmax) * dt)
    return ConnectivityGains(gamma=0.3 / dt, kp=kp, ki=0.5 * kp, k1=1.2 * k2 * lmax, k2=k2, k3=1.2 * k2 * lmax)


def with_fiedler_component(a: FloatArray, seed: int) -> FloatArray:
    """A random x0 whose Fiedler component is half its other part's norm.

    Theorem 4 needs y^2(t0) != 0; a start nearly orthogonal to v_2 first settles on the
    lambda_3 saddle and leaves it at rate k2 (lambda_3 - lambda_2), a transient the duration
    budget does not model.
    """
    _, v2 = fiedler(a)
    u: FloatArray = np.random.default_rng(seed).uniform(-1.0, 1.0, size=int(a.shape[0]))
    u = u - v2 * float(v2 @ u)
    return u + v2 * (0.5 * float(np.linalg.norm(u)))


@st.composite
def connected_graphs(draw: st.DrawFn) -> FloatArray:
    """n in 3..8: a random spanning tree plus each other pair with probability p; weights in (0.1, 1]."""
    n = draw(st.integers(3, 8))
    p = draw(st.floats(0.0, 1.0))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    link = np.zeros((n, n))
    order = rng.permutation(n)
    for k in range(1, n):
        i, j = order[k], order[rng.integers(k)]
        link[i, j] = link[j, i] = 1.0
    extra = np.triu(rng.random((n, n)) < p, 1)
    link = np.maximum(link, (extra | extra.T).astype(np.float64))
    w = np.triu(1.0 - 0.9 * rng.random((n, n)), 1)
    a: FloatArray = link * (w + w.T)
    return a


def duration_budget(g: ConnectivityGains, a: FloatArray) -> float:
    """Seconds for every agent to settle within 1 %, from the independent linearisation.

    The initial read-outs (k3 / k2)(1 - x_i^2) are off by up to k3 / k2; the error must fall by
    100 k3 / (k2 lambda_2) to reach 1 %, plus three e-folds of margin, at the slowest rate.
    """
    return (math.log(100.0 * g.k3 / (g.k2 * lambda2_of(a))) + 3.0) / slowest_rate(g, a)


def check_converged(run: ConnectivityRun, g: ConnectivityGains, a: FloatArray, tol: float) -> None:
    """Every agent's (4.12) and (4.11) estimate within tol of numpy's lambda_2; Theorem 4's fixed point."""
    n = a.shape[0]
    lam2, v2 = fiedler(a)
    assert run.diverged is None
    assert np.all(np.abs(run.estimates[-1] - lam2) <= tol * lam2), (run.estimates[-1], lam2)
    x = run.x[-1]
    big = np.abs(x) >= 0.2 * np.abs(x).max()  # (4.11) divides by x_i
    assert np.all(np.abs(run.ratio[-1][big] - lam2) <= tol * lam2), (run.ratio[-1], lam2)
    # Theorem 4: x parallel to v_2 with |x| = sqrt(n (k3 - k2 lambda_2) / k3); z1 -> 0, z2 -> |x|^2 / n
    assert abs(x @ v2) / np.linalg.norm(x) > 0.999
    assert np.linalg.norm(x) == pytest.approx(theorem4_norm(g, lam2, n), rel=tol)
    q = (g.k3 - g.k2 * lam2) / g.k3
    assert np.all(np.abs(run.z[-1, :, 0]) <= tol * math.sqrt(q))
    assert np.all(np.abs(run.z[-1, :, 1] - q) <= tol * g.k2 * lam2 / g.k3)


# ------------------------------------------------------------------ 1-2. the thesis's Example 1
@pytest.fixture(scope="module")
def example1() -> ConnectivityRun:
    """Thesis gains on Fig 4.1 at 100 Hz for 60 s, random start (the file's one long run, ~6 s)."""
    return simulate_connectivity(fig41(), THESIS, dt=0.01, t_end=60.0, seed=0)


def test_fig41_spectrum_is_the_thesis_one() -> None:
    ev = np.linalg.eigvalsh(lap(fig41()))
    assert np.round(ev, 2).tolist() == [0.0, 0.83, 2.69, 4.0, 4.48]


def test_example1_gains_are_stable_at_100hz_and_satisfy_theorem4() -> None:
    a = fig41()
    check_theorem4(THESIS, lambda2_of(a))  # 6 > 0.83 and 20 > 0.83
    assert spectral_radius(THESIS, a, 0.01) < 1.0


def test_example1_every_agent_reaches_numpys_lambda2(example1: ConnectivityRun) -> None:
    a = fig41()
    check_converged(example1, THESIS, a, tol=0.01)
    # the run's own truth trace is numpy's lambda_2 of the static graph
    assert np.allclose(example1.lambda2, lambda2_of(a), rtol=1e-12)
    t1 = example1.time_within(0.01)
    assert t1 is not None and 20.0 < t1 < 60.0


def test_example1_settles_at_the_rate_of_the_slowest_mode(example1: ConnectivityRun) -> None:
    """Late in the run the error decays like the slowest mode: -ln(spectral radius) / dt of the
    discrete map, and the slowest decay rate of the continuous system linearised here (0.125 /s,
    the K_I state of the x^2 consensus; the cap, active on K_P at 100 Hz, moves it by ~4 %)."""
    a = fig41()
    lam2 = lambda2_of(a)
    err = np.abs(example1.estimates - lam2).max(axis=1)
    i40, i60 = np.searchsorted(example1.t, [40.0, 60.0])
    observed = -math.log(err[i60] / err[i40]) / (example1.t[i60] - example1.t[i40])
    discrete = -math.log(spectral_radius(THESIS, a, 0.01)) / 0.01
    assert observed == pytest.approx(discrete, rel=0.02)
    assert observed == pytest.approx(slowest_rate(THESIS, a), rel=0.06)
    assert slowest_rate(THESIS, a) == pytest.approx(0.1246, abs=5e-4)


# ------------------------------------------------------------------ 1. random graphs
MAX_STEPS = 1200  # runtime bound per example; slower graphs (near-degenerate lambda_2, weak cuts) are skipped


def random_case(a: FloatArray, dt: float) -> tuple[ConnectivityGains, float, float]:
    """Gains scaled to the graph, the slowest continuous rate and a duration budget; examples that
    would need more than MAX_STEPS steps are skipped."""
    g = scaled_gains(a, dt)
    rate = slowest_rate(g, a)
    assume(rate > 0.0)
    t_end = duration_budget(g, a)
    assume(t_end / dt <= MAX_STEPS)
    return g, rate, t_end


@pytest.mark.slow
@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
@given(a=connected_graphs(), seed=st.integers(0, 2**16))
def test_every_agent_finds_numpys_lambda2_on_random_graphs(a: FloatArray, seed: int) -> None:
    dt = 0.01
    g, rate, t_end = random_case(a, dt)
    assert cap_inactive(g, a, dt)
    check_theorem4(g, lambda2_of(a))
    # the discrete map contracts as the continuous linearisation predicts (rates O(dt) apart)
    rho = spectral_radius(g, a, dt)
    assert -math.log(rho) / dt == pytest.approx(rate, rel=0.25)
    run = simulate_connectivity(a, g, dt=dt, t_end=t_end, x0=with_fiedler_component(a, seed))
    check_converged(run, g, a, tol=0.01)
    assert run.delivered == 1.0


@pytest.mark.slow
@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
@given(a=connected_graphs(), seed=st.integers(0, 2**16), loss=st.floats(0.1, 0.3))
def test_packet_loss_keeps_the_estimate(a: FloatArray, seed: int, loss: float) -> None:
    """Loss 0.1-0.3 with the edge ledger (on by default with loss), same duration as without loss.

    The fixed point does not move: there every message is constant, so a held (stale) copy equals
    the current one, and the ledger restores the pairwise flux symmetry the consensus's exact
    average relies on. Loss only makes the contraction random and slower (a lost copy delays that
    edge's update by one or more rounds), which the duration budget, made for the lossless map,
    does not model: hence 2 % instead of 1 %. (Measured while writing this: final errors of
    about 1e-4 of lambda_2 at loss 0.3, as without loss; the budget's margin covers the slowdown.)
    """
    dt = 0.01
    g, _, t_end = random_case(a, dt)
    run = simulate_connectivity(a, g, dt=dt, t_end=t_end, loss=loss, seed=seed, x0=with_fiedler_component(a, seed))
    check_converged(run, g, a, tol=0.02)
    sent = round(t_end / dt) * int(np.count_nonzero(a))  # every directed copy of every round
    assert abs(run.delivered - (1.0 - loss)) <= 5.0 * math.sqrt(loss * (1.0 - loss) / sent)


# ------------------------------------------------------------------ 2. Theorem 4's conditions
@pytest.mark.parametrize(
    ("k1", "k3", "match"),
    [
        (0.5, 20.0, r"k1 > k2 lambda_2 \(4\.7\)"),
        (6.0, 0.5, r"k3 > k2 lambda_2 \(4\.8\)"),
        (0.5, 0.5, r"\(4\.7\).*; k3 > k2 lambda_2 \(4\.8\)"),
    ],
)
def test_check_theorem4_names_the_violated_condition(k1: float, k3: float, match: str) -> None:
    g = ConnectivityGains(gamma=25.0, kp=50.0, ki=10.0, k1=k1, k2=1.0, k3=k3)
    with pytest.raises(GainError, match=match):
        check_theorem4(g, lambda2_of(fig41()))


def test_check_theorem4_conditions_are_strict_and_scale_with_k2() -> None:
    lam2 = lambda2_of(fig41())
    check_theorem4(THESIS, lam2)
    check_theorem4(ConnectivityGains(gamma=1, kp=1, ki=1, k1=2 * lam2 + 1e-9, k2=2, k3=2 * lam2 + 1e-9), lam2)
    with pytest.raises(GainError, match=r"\(4\.7\)"):  # equality: necessity in the proof (y1 / y2 constant)
        check_theorem4(ConnectivityGains(gamma=1, kp=1, ki=1, k1=2 * lam2, k2=2, k3=100), lam2)
    with pytest.raises(GainError, match=r"\(4\.8\)"):
        check_theorem4(ConnectivityGains(gamma=1, kp=1, ki=1, k1=100, k2=2, k3=2 * lam2), lam2)
    assert issubclass(GainError, CoreValueError)


def fig41_scaled(dt: float, *, k1_over: float | None = None, k3_over: float | None = None) -> ConnectivityGains:
    """:func:`scaled_gains` on Fig 4.1 with k1 or k3 replaced by a multiple of k2 lambda_2."""
    a = fig41()
    g = scaled_gains(a, dt)
    k2l2 = g.k2 * lambda2_of(a)
    k1 = g.k1 if k1_over is None else k1_over * k2l2
    k3 = g.k3 if k3_over is None else k3_over * k2l2
    return ConnectivityGains(gamma=g.gamma, kp=g.kp, ki=g.ki, k1=k1, k2=g.k2, k3=k3)


def test_violating_48_collapses_x_to_zero_and_reads_k3_over_k2() -> None:
    """k3 = k2 lambda_2 / 2 < k1. By (A.8-A.10) every mode then grows at most at
    k3 - min(k1, k2 lambda_2) - k3 |y|^2 / n < 0: x -> 0, so z2 -> 0 and (4.12) reads
    k3 / k2 (half of lambda_2) instead of lambda_2. Near x = 0 the network is linear; |x|
    decays at the slowest rate of its linearisation there (computed here, PI consensus included:
    the integral state makes it 0.147 /s, far below the exact-average bound k2 lambda_2 - k3)."""
    a = fig41()
    n = a.shape[0]
    dt = 0.01
    g = fig41_scaled(dt, k3_over=0.5)
    lam2 = lambda2_of(a)
    with pytest.raises(GainError, match=r"\(4\.8\)"):
        check_theorem4(g, lam2)
    run = simulate_connectivity(a, g, dt=dt, t_end=5.0, seed=3)
    norm = np.linalg.norm(run.x, axis=1)
    assert norm[-1] < 0.02 * norm[0]
    assert np.all(np.abs(run.estimates[-1] - g.k3 / g.k2) <= 1e-3 * g.k3 / g.k2)
    assert np.all(run.estimates[-1] < 0.6 * lam2)
    zero = np.zeros(n)
    ev = restricted_eigenvalues(continuous_jacobian(g, a, zero, zero, zero), n)
    rate = float(-np.max(ev.real))
    assert 0.0 < rate < g.k2 * lam2 - g.k3
    i3, i5 = np.searchsorted(run.t, [3.0, 5.0])
    observed = -math.log(norm[i5] / norm[i3]) / (run.t[i5] - run.t[i3])
    assert observed == pytest.approx(rate, rel=0.05)


def test_violating_47_converges_to_the_mean_mode_and_reads_k1_over_k2() -> None:
    """k1 = k2 lambda_2 / 2 < k3. By (A.11) y^1 / y^2 grows at k2 lambda_2 - k1 > 0, so the
    deflation loses: x goes to the equilibrium y_1 of (A.4), a constant vector with
    |x|^2 / n = (k3 - k1) / k3, where z1 = x_i, z2 = (k3 - k1) / k3 and (4.12) reads k1 / k2.
    Theorem 4's point is unstable there (A.7: mu = k2 lambda_2 - k1 > 0), spectral radius > 1."""
    a = fig41()
    n = a.shape[0]
    dt = 0.01
    g = fig41_scaled(dt, k1_over=0.5)
    lam2, v2 = fiedler(a)
    with pytest.raises(GainError, match=r"\(4\.7\)"):
        check_theorem4(g, lam2)
    assert spectral_radius(g, a, dt) > 1.0
    run = simulate_connectivity(a, g, dt=dt, t_end=8.0, seed=3)
    x = run.x[-1]
    c = math.sqrt((g.k3 - g.k1) / g.k3)
    assert abs(x.sum()) / (math.sqrt(n) * np.linalg.norm(x)) > 0.999  # parallel to 1
    assert abs(x @ v2) / np.linalg.norm(x) < 0.03
    assert np.linalg.norm(x) == pytest.approx(c * math.sqrt(n), rel=0.01)
    assert np.all(np.abs(np.abs(run.z[-1, :, 0]) - c) <= 0.01 * c)
    assert np.all(np.abs(run.estimates[-1] - g.k1 / g.k2) <= 0.02 * g.k1 / g.k2)
    assert np.all(run.estimates[-1] < 0.6 * lam2)
    # the y_1 equilibrium is stable in the linearised network (PI consensus included)
    ev = restricted_eigenvalues(continuous_jacobian(g, a, np.full(n, c), np.full(n, c), np.full(n, c * c)), n)
    assert np.max(ev.real) < 0.0


# ------------------------------------------------------------------ 3. the discretisation
def weighted_fig41() -> FloatArray:
    """Fig 4.1 with unequal weights: the Laplacian term is weighted, the consensus sums are not."""
    return adjacency(5, FIG41_EDGES, [0.9, 0.35, 0.6, 1.0, 0.2, 0.75])


@pytest.mark.parametrize("deflate", [False, True])
def test_discrete_trajectory_converges_to_the_continuous_one_linearly_in_dt(deflate: bool) -> None:
    """Thesis gains without the cap (the continuous K_P, K_I on every edge) on a weighted Fig 4.1
    for 0.3 s from one start, against solve_ivp of (4.3) + (4.9-4.10) written out here (with
    ``deflate`` the radial term on ``x - z1``). The error (largest in the first milliseconds, the
    consensus's fast modes) halves with dt."""
    a = weighted_fig41()
    n = a.shape[0]
    g = replace(THESIS, cap=False, deflate=deflate)
    x0 = np.array([0.8, -0.3, 0.5, -0.9, 0.1])
    s0 = np.concatenate([x0, x0, x0**2, np.zeros(n), np.zeros(n)])  # PowerIteration.init: v = [x, x^2], w = 0
    t_end = 0.3
    sol = solve_ivp(continuous_rhs(g, a), (0.0, t_end), s0, method="LSODA", rtol=1e-10, atol=1e-12,
                    dense_output=True)
    assert sol.success
    errors = []
    for dt in [0.002, 0.001, 0.0005]:
        run = simulate_connectivity(a, g, dt=dt, t_end=t_end, x0=x0)
        ref = sol.sol(run.t)
        ex = np.abs(run.x - ref[:n].T).max()
        ez = max(np.abs(run.z[:, :, 0] - ref[n : 2 * n].T).max(), np.abs(run.z[:, :, 1] - ref[2 * n : 3 * n].T).max())
        errors.append(max(ex, ez))
    assert errors[-1] < 0.02
    for coarse, fine in pairwise(errors):
        assert 1.6 < coarse / fine < 2.5  # first order


def test_discrete_map_has_theorem4_point_as_exact_fixed_point_at_coarse_dt() -> None:
    """At 10 Hz (unstable for these gains, but the point exists) the discrete map's fixed point,
    worked out here from the documented update, has Theorem 4's x and z: the read-out (4.12) is
    exactly lambda_2 and (4.3) holds exactly (no discretisation bias); without the cap the
    integral states are the continuous ones too, with the cap they differ (capped edges)."""
    a = weighted_fig41()
    n = a.shape[0]
    lam2, v2 = fiedler(a)
    dt = 0.1
    for cap, deflate in itertools.product((False, True), (False, True)):
        g = replace(THESIS, cap=cap, deflate=deflate)
        s = discrete_fixed_point(g, a, dt)
        f = network_map(g, a, dt)
        assert np.abs(f(s) - s).max() <= 1e-12
        assert float(readout(g, s[2 * n : 3 * n]).max()) == pytest.approx(lam2, rel=1e-12)
        assert float(readout(g, s[2 * n : 3 * n]).min()) == pytest.approx(lam2, rel=1e-12)
        assert abs(s[:n] @ v2) == pytest.approx(np.linalg.norm(s[:n]), rel=1e-12)
        res = continuous_rhs(g, a)(0.0, s)
        assert np.abs(res[:n]).max() <= 1e-12  # (4.3) holds: mu x = u
        assert np.abs(res[3 * n :]).max() <= 1e-12  # (4.10): the z's agree
        if not cap:  # (4.9) too: the integral states are the continuous ones
            assert np.abs(res[n : 3 * n]).max() <= 1e-12
            assert np.allclose(s, continuous_fixed_point(g, a), atol=1e-12)
        else:
            assert not cap_inactive(g, a, dt)


@pytest.mark.parametrize("dt", [0.01, 0.1])
def test_module_fixed_point_is_a_fixed_point_of_network_map(dt: float) -> None:
    a = fig41()
    s = fixed_point(THESIS, a, dt)
    f = network_map(THESIS, a, dt)
    # measured: max |f(s) - s| = 2.1e-3 at 100 Hz, 0.25 at 10 Hz; |s - exact| = 0.025, 3.4 (in w)
    assert np.abs(f(s) - s).max() <= 1e-9
    assert np.allclose(s, discrete_fixed_point(THESIS, a, dt), atol=1e-9)


# ------------------------------------------------------------------ 4. stability of the rate
def perturbation_growth(g: ConnectivityGains, a: FloatArray, dt: float, steps: int) -> FloatArray:
    """|s_k - s*| / |s_0 - s*| iterating network_map from the exact fixed point plus a small kick
    (in sum(w) = 0, the subspace the conserved sums leave)."""
    n = a.shape[0]
    s_star = discrete_fixed_point(g, a, dt)
    f = network_map(g, a, dt)
    kick = np.random.default_rng(0).normal(size=5 * n)
    kick[3 * n : 4 * n] -= kick[3 * n : 4 * n].mean()
    kick[4 * n :] -= kick[4 * n :].mean()
    kick *= 1e-7 / np.linalg.norm(kick)
    s = s_star + kick
    dev = [float(np.linalg.norm(kick))]
    for _ in range(steps):
        s = f(s)
        dev.append(float(np.linalg.norm(s - s_star)))
    out: FloatArray = np.array(dev) / dev[0]
    return out


def test_spectral_radius_below_one_iff_perturbations_decay_fig41() -> None:
    a = fig41()
    # 100 Hz: stable; the late per-step factor of the perturbation is the spectral radius
    rho = spectral_radius(THESIS, a, 0.01)
    assert rho < 1.0
    dev = perturbation_growth(THESIS, a, 0.01, 600)
    assert dev[-1] < 0.1
    assert (dev[-1] / dev[300]) ** (1 / 300) == pytest.approx(rho, abs=2e-5)
    # 10 Hz, 20 Hz, and 100 Hz without the cap: unstable, and the kick grows
    nocap = replace(THESIS, cap=False)
    for g, dt, steps in [(THESIS, 0.1, 6), (THESIS, 0.05, 10), (nocap, 0.01, 60)]:
        rho = spectral_radius(g, a, dt)
        assert rho > 1.1
        dev = perturbation_growth(g, a, dt, steps)
        assert dev[-1] > 100.0
        assert (dev[-1] / dev[steps // 2]) ** (1 / (steps - steps // 2)) > 1.1


def test_unstable_rate_diverges_and_stable_rate_converges_from_a_random_start(example1: ConnectivityRun) -> None:
    a = fig41()
    assert example1.diverged is None and example1.time_within(0.01) is not None  # 100 Hz, rho < 1
    run = simulate_connectivity(a, THESIS, dt=0.1, t_end=20.0, seed=0)  # 10 Hz, rho > 1
    assert run.diverged is not None and run.diverged < 5.0
    assert np.isnan(run.x[-1]).all() and run.time_within(0.01) is None


def test_spectral_radius_matches_the_continuous_linearisation_at_small_dt() -> None:
    """Cap off at 500 Hz: rho = exp(-r dt) to O(dt), r = the continuous slowest rate."""
    a = weighted_fig41()
    g = replace(THESIS, cap=False)
    dt = 0.002
    assert -math.log(spectral_radius(g, a, dt)) / dt == pytest.approx(slowest_rate(g, a), rel=0.02)


def map_radius_at(g: ConnectivityGains, a: FloatArray, dt: float, s: FloatArray) -> float:
    """Spectral radius on sum(w) = 0 of network_map's Jacobian at s (central differences, here)."""
    f = network_map(g, a, dt)
    m = s.size
    jac = np.zeros((m, m))
    for c in range(m):
        e = np.zeros(m)
        e[c] = 1e-6
        jac[:, c] = (f(s + e) - f(s - e)) / 2e-6
    return float(np.max(np.abs(restricted_eigenvalues(jac, m // 5, discrete=True))))


def test_spectral_radius_is_taken_at_the_exact_fixed_point() -> None:
    a = fig41()
    dt = 0.1
    exact = map_radius_at(THESIS, a, dt, discrete_fixed_point(THESIS, a, dt))
    dev = perturbation_growth(THESIS, a, dt, 6)
    assert exact == pytest.approx((dev[-1] / dev[3]) ** (1 / 3), rel=0.01)  # the growth a kick shows
    assert spectral_radius(THESIS, a, dt) == pytest.approx(exact, rel=1e-5)


@settings(max_examples=60, deadline=None)
@given(a=connected_graphs(), k2dt=st.floats(0.01, 0.5))
def test_laplacian_step_ok_is_the_anderson_morley_bound(a: FloatArray, k2dt: float) -> None:
    g = ConnectivityGains(gamma=1.0, kp=1.0, ki=1.0, k1=1.0, k2=k2dt / 0.1, k3=1.0)
    dt = 0.1
    d = a.sum(axis=1)
    oks = [laplacian_step_ok(g, dt, float(d[i]), d[a[i] > 0.0]) for i in range(a.shape[0])]
    for i, ok in enumerate(oks):
        assert ok == (k2dt * (d[i] + d[a[i] > 0.0].max()) < 1.0)
    edge_bound = max(d[i] + d[j] for i, j in zip(*np.nonzero(a), strict=True))
    lmax = float(np.linalg.eigvalsh(lap(a))[-1])
    assert lmax <= edge_bound * (1 + 1e-12)  # Anderson-Morley
    if all(oks):  # every agent's local check passed: the whole Laplacian step is safe
        assert k2dt * lmax < 1.0
        assert np.max(np.abs(np.linalg.eigvals(np.eye(a.shape[0]) - k2dt * lap(a)))) <= 1.0 + 1e-12


def test_laplacian_step_ok_on_fig41() -> None:
    a = fig41()
    d = a.sum(axis=1)  # 3 3 3 2 1: agents 0-2 see d_i + d_j = 6, agent 3 sees 5, agent 4 sees 4
    g = ConnectivityGains(gamma=1.0, kp=1.0, ki=1.0, k1=1.0, k2=1.0, k3=1.0)
    for dt, want in [(1 / 6.5, [True] * 5), (1 / 5.5, [False, False, False, True, True])]:
        got = [laplacian_step_ok(g, dt, float(d[i]), d[a[i] > 0.0]) for i in range(5)]
        assert got == want
    assert laplacian_step_ok(g, 0.9, 0.0, [])  # an isolated agent


# ------------------------------------------------------------------ 5. the control law (4.23)
def gaussian_lambda2(p: FloatArray, sigma: float) -> float:
    d2 = ((p[:, None, :] - p[None, :, :]) ** 2).sum(axis=-1)
    a = np.exp(-d2 / (2.0 * sigma**2))
    np.fill_diagonal(a, 0.0)
    return lambda2_of(a)


@settings(max_examples=25, deadline=None)
@given(n=st.integers(3, 8), seed=st.integers(0, 2**32 - 1))
def test_control_is_the_scaled_gradient_of_lambda2(n: int, seed: int) -> None:
    radius, eps = 20.0, 0.01  # Example 2
    sigma = radius / math.sqrt(2.0 * math.log(1.0 / eps))  # exp(-r^2 / (2 sigma^2)) = eps
    assert math.exp(-(radius**2) / (2 * sigma**2)) == pytest.approx(eps)
    assert gaussian_sigma(radius, eps) == pytest.approx(sigma, rel=1e-12)
    rng = np.random.default_rng(seed)
    ang, rad = rng.uniform(0, 2 * np.pi, n), 0.45 * radius * np.sqrt(rng.uniform(0, 1, n))
    p = np.stack([rad * np.cos(ang), rad * np.sin(ang)], axis=1)  # all pairs closer than 0.9 r: smooth
    d2 = ((p[:, None, :] - p[None, :, :]) ** 2).sum(axis=-1)
    a = np.exp(-d2 / (2.0 * sigma**2))
    np.fill_diagonal(a, 0.0)
    assert np.allclose(gaussian_weights(p, radius, eps), a, rtol=1e-12, atol=0.0)
    ev, vec = np.linalg.eigh(lap(a))
    assume(ev[2] - ev[1] > 1e-3 * ev[1])  # lambda_2 simple: differentiable
    x = vec[:, 1] * theorem4_norm(THESIS, float(ev[1]), n)
    u = np.zeros((n, 2))
    for k in range(n):
        others = [j for j in range(n) if j != k]
        u[k] = control(p[k], float(x[k]), p[others], x[others], a[k, others], sigma)
    h = 1e-5 * radius
    grad = np.zeros((n, 2))
    for k in range(n):
        for c in range(2):
            dp = np.zeros((n, 2))
            dp[k, c] = h
            grad[k, c] = (gaussian_lambda2(p + dp, sigma) - gaussian_lambda2(p - dp, sigma)) / (2 * h)
    scale = np.abs(grad).max() * (x @ x)
    assert np.allclose(u, (x @ x) * grad, atol=1e-6 * scale, rtol=1e-5)
    # every agent moving a small step along its u raises lambda_2, by the first-order amount
    eta = 1e-4 * radius / np.abs(u).max()
    gain = gaussian_lambda2(p + eta * u, sigma) - float(ev[1])
    assert gain > 0.0
    assert gain == pytest.approx(eta * float((u * grad).sum()), rel=0.05)


def test_control_two_agents_by_hand() -> None:
    # u_k = -a (x_k - x_j)^2 (p_k - p_j) / sigma^2 = -0.5 * 4 * (3, -4) / 4
    u = control([1.0, -1.0], 1.0, [[-2.0, 3.0]], [-1.0], [0.5], 2.0)
    assert u == pytest.approx([-1.5, 2.0])
    with pytest.raises(CoreValueError, match="p_j/x_j/a_kj"):
        control([0.0, 0.0], 1.0, [[1.0, 0.0], [0.0, 1.0]], [0.0], [1.0, 1.0], 1.0)
    with pytest.raises(CoreValueError, match="sigma"):
        control([0.0, 0.0], 1.0, [[1.0, 0.0]], [0.0], [1.0], 0.0)


# ------------------------------------------------------------------ 6. read-outs
def test_readout_412_by_hand() -> None:
    # k3 / k2 = 20: z2 = 0.9585 reads 0.83
    assert float(readout(THESIS, 0.9585)) == pytest.approx(0.83)
    assert readout(THESIS, [1.0, 0.5, 0.0]) == pytest.approx([0.0, 10.0, 20.0])
    g = ConnectivityGains(gamma=1, kp=1, ki=1, k1=9, k2=3, k3=60)
    assert float(readout(g, 0.9)) == pytest.approx(2.0)
    # at Theorem 4's z2 = (k3 - k2 lambda_2) / k3 it is lambda_2 for any gains
    lam2 = lambda2_of(fig41())
    for gg in (THESIS, g):
        assert float(readout(gg, (gg.k3 - gg.k2 * lam2) / gg.k3)) == pytest.approx(lam2, rel=1e-12)


def test_readout_ratio_411_by_hand() -> None:
    # sum_j a_ij (x_i - x_j) / x_i = (2 (1 - 0.5) + 0.5 (1 + 1)) / 1
    assert readout_ratio(1.0, [0.5, -1.0], [2.0, 0.5]) == pytest.approx(2.0)
    assert readout_ratio(-2.0, [1.0], [0.25]) == pytest.approx(0.25 * (-3.0) / -2.0)
    assert math.isnan(readout_ratio(0.0, [0.5, -1.0], [2.0, 0.5]))
    assert readout_ratio(0.5, [], []) == 0.0  # no neighbours
    # on numpy's Fiedler vector every agent reads lambda_2 (L v2 = lambda_2 v2: the thesis's sign is a misprint)
    a = weighted_fig41()
    lam2, v2 = fiedler(a)
    for i in range(5):
        nb = np.flatnonzero(a[i])
        assert readout_ratio(float(v2[i]), v2[nb], a[i, nb]) == pytest.approx(lam2, rel=1e-9)


def test_rayleigh_readout_is_the_quotient_of_the_mean_free_x() -> None:
    # of the exact averages of any x: x^T L x / |x - mean|^2 (numpy); of the Fiedler vector plus
    # any multiple of 1: lambda_2; of an eigenvector of lambda_k: lambda_k
    a = weighted_fig41()
    lap = np.diag(a.sum(1)) - a
    rng = np.random.default_rng(4)
    for _ in range(20):
        x = rng.normal(size=5)
        z = [x.mean(), (x * x).mean(), (x * (lap @ x)).mean()]
        assert rayleigh_readout(z) == pytest.approx(x @ lap @ x / np.sum((x - x.mean()) ** 2), rel=1e-12)
    ev, vec = np.linalg.eigh(lap)
    for k in range(1, 5):
        x = vec[:, k] * 0.7 + 0.3
        assert rayleigh_readout([x.mean(), (x * x).mean(), (x * (lap @ x)).mean()]) == pytest.approx(ev[k], rel=1e-9)
    assert math.isnan(rayleigh_readout([1.0, 1.0, 0.5]))  # z2 - z1^2 = 0: no spread to read


def test_the_rayleigh_readout_reaches_numpys_lambda2_before_412_and_changes_nothing_else() -> None:
    """Fig 4.1 at 10 Hz with the fast set (designed on it): the three-channel consensus leaves x and the
    (4.12) channels as they were (the third channel feeds nothing back); every agent's Rayleigh
    estimate ends at numpy's lambda_2 and comes within 1 % sooner than (4.12)."""
    a = fig41()
    lam2 = lambda2_of(a)
    fast = GAIN_SETS["fast"]
    pis = {r: PowerIteration(fast, r) for r in ("4.12", "rayleigh")}
    assert pis["rayleigh"].layout == [("x", 1), ("v", 3), ("w", 3)] and pis["rayleigh"].message_size == 7
    x0 = np.random.default_rng(2).uniform(-1, 1, 5)
    states = {r: [pi.init(float(v)) for v in x0] for r, pi in pis.items()}
    first: dict[str, float | None] = {"4.12": None, "rayleigh": None}
    for step in range(600):
        for r, pi in pis.items():
            msgs = np.array([pi.message(s) for s in states[r]])
            states[r] = [pi.step(states[r][i], msgs[np.flatnonzero(a[i])], a[i, a[i] > 0], 0.1)
                         for i in range(5)]
            err = max(abs(pi.lambda2(s) - lam2) / lam2 for s in states[r])
            if err > 0.01:
                first[r] = None
            elif first[r] is None:
                first[r] = 0.1 * (step + 1)
        for s_old, s_new in zip(states["4.12"], states["rayleigh"], strict=True):
            assert s_new.x == pytest.approx(s_old.x, rel=1e-9, abs=1e-12)
            assert s_new.est.v[:2] == pytest.approx(s_old.est.v, rel=1e-9, abs=1e-12)
    assert all(pis["rayleigh"].lambda2(s) == pytest.approx(lam2, rel=1e-6) for s in states["rayleigh"])
    assert first["rayleigh"] is not None and first["4.12"] is not None and first["rayleigh"] < first["4.12"]
    with pytest.raises(CoreValueError, match=r"readout: expected one of 4\.12, rayleigh"):
        PowerIteration(fast, "rq")


# ------------------------------------------------------------------ 7. bad input
@pytest.mark.parametrize("field", GAIN_FIELDS)
@pytest.mark.parametrize("value", [0.0, -1.0, math.nan, math.inf])
def test_gains_must_be_finite_and_positive(field: str, value: float) -> None:
    kwargs: dict[str, Any] = {**asdict(THESIS), field: value}
    with pytest.raises(CoreValueError, match=rf"^{field}: expected a finite gain > 0"):
        ConnectivityGains(**kwargs)


def test_power_iteration_step_rejects_bad_arguments() -> None:
    pi = PowerIteration(THESIS)
    s = pi.init(0.3)
    msgs = np.zeros((2, 5))
    with pytest.raises(CoreValueError, match=r"weights: expected 2 edge weights, got 3"):
        pi.step(s, msgs, [1.0, 1.0, 1.0], 0.01)
    with pytest.raises(CoreValueError, match=r"weights: expected 2 edge weights, got 1"):
        pi.step(s, msgs, [1.0], 0.01)
    with pytest.raises(CoreValueError, match="weights: expected finite values"):
        pi.step(s, msgs, [1.0, math.nan], 0.01)
    with pytest.raises(CoreValueError, match="dt: expected a finite value > 0"):
        pi.step(s, msgs, [1.0, 1.0], 0.0)
    with pytest.raises(CoreValueError, match="x0"):
        pi.init(math.nan)


@pytest.mark.parametrize(("shape", "k"), [((5, 4), 4), ((2, 4), 2)])
def test_power_iteration_step_rejects_messages_of_the_wrong_width(shape: tuple[int, int], k: int) -> None:
    pi = PowerIteration(THESIS)
    with pytest.raises(CoreValueError, match="messages"):
        pi.step(pi.init(0.3), np.zeros(shape), np.ones(k), 0.01)


@pytest.mark.parametrize("loss", [-0.1, 1.0, 1.5, math.nan])
def test_simulate_rejects_loss_outside_0_1(loss: float) -> None:
    with pytest.raises(CoreValueError, match=r"loss: expected a probability in \[0, 1\)"):
        simulate_connectivity(fig41(), THESIS, dt=0.01, t_end=0.1, loss=loss)


def test_simulate_rejects_bad_graph_and_start() -> None:
    a = fig41()
    a[0, 1] = 2.0
    with pytest.raises(CoreValueError, match="weights: expected a symmetric matrix"):
        simulate_connectivity(a, THESIS, dt=0.01, t_end=0.1)
    with pytest.raises(CoreValueError, match=r"x0: expected shape \(5\)"):
        simulate_connectivity(fig41(), THESIS, dt=0.01, t_end=0.1, x0=np.zeros(4))
    with pytest.raises(CoreValueError, match="dt"):
        simulate_connectivity(fig41(), THESIS, dt=0.0, t_end=0.1)


def test_spectral_radius_names_the_violated_condition() -> None:
    g = ConnectivityGains(gamma=25.0, kp=50.0, ki=10.0, k1=6.0, k2=1.0, k3=0.5)
    with pytest.raises(GainError, match=r"\(4\.8\)"):
        spectral_radius(g, fig41(), 0.01)


# -- the fast design (fast_gains) ----------------------------------------------------------------
def test_consensus_radius_is_the_spectral_radius_of_the_sampled_pi_consensus() -> None:
    """Against the whole 2n x 2n linear consensus map built here from the unweighted Laplacian."""
    lu = unweighted_lap(fig41())
    n, dt = 5, 0.1
    for gamma, kp, ki in ((1.888, 4.916, 3.193), (25.0, 5.0, 1.0), (0.5, 2.0, 0.5)):
        d = math.exp(-gamma * dt)
        h = (1 - d) / gamma
        big = np.block([[d * np.eye(n) - h * kp * lu, h * ki * lu], [-dt * ki * lu, np.eye(n)]])
        ev = np.linalg.eigvals(big)
        # the conserved sum of w (eigenvalue 1) is not a mode of the estimate: drop one eigenvalue 1
        k = int(np.argmin(np.abs(ev - 1.0)))
        want = float(np.max(np.abs(np.delete(ev, k))))
        got = consensus_radius(gamma, kp, ki, dt, np.linalg.eigvalsh(lu)[1:])
        assert got == pytest.approx(want, rel=1e-9)


def test_fast_set_is_the_design_on_fig41_and_stable_at_10_hz() -> None:
    ev = np.linalg.eigvalsh(lap(fig41()))
    g = fast_gains(10.0, ev[1:], float(ev[1]))
    want = GAIN_SETS["fast"]
    for k in ("gamma", "kp", "ki", "k1", "k2", "k3"):
        assert getattr(want, k) == pytest.approx(getattr(g, k), rel=2e-3), k
    check_theorem4(want, float(ev[1]))
    assert want.k3 < want.gamma and want.k3 < want.k1  # the mean loop's condition (fast_gains, 2)
    assert spectral_radius(want, fig41(), 0.1) < 1.0
    # bounded by the Laplacian step's condition on a denser graph than the design's
    g6 = fast_gains(10.0, ev[1:], float(ev[1]), lambda_max=6.0)
    assert g6.k2 * 0.1 * 6.0 <= 0.5 + 1e-12


@pytest.mark.parametrize("loss", [0.0, 0.2])
def test_fast_set_reaches_1_percent_on_fig41_at_10_hz(loss: float) -> None:
    """Every agent within 1 % of numpy's lambda_2 from random starts (measured: 9-22 s)."""
    truth = lambda2_of(fig41())
    for seed in range(4):
        run = simulate_connectivity(fig41(), GAIN_SETS["fast"], dt=0.1, t_end=30.0, seed=seed, loss=loss)
        t = run.time_within(0.01)
        assert t is not None and t <= 25.0, (seed, t)
        assert np.all(np.abs(run.estimates[-1] / truth - 1.0) < 0.01)
