"""Moment statistics and formation laws against independent computations.

References written out here, never taken from the module: the moments and the cost ``J``
(``phi_ref``, ``cost_ref``), finite-difference Jacobians and gradients, scipy ``solve_ivp``
closed loops, hand-computed small-gain thresholds.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from swarm_agent_pkg.core.formation import (
    EPUCK_GAMMA_MM,
    central_cost,
    central_moment_jacobian,
    central_moments,
    centroid_and_covariance,
    first_order_central_velocity,
    first_order_velocity,
    formation_cost,
    gains_m_to_mm,
    gains_mm_to_m,
    moment_jacobian,
    moments,
    moments_from_central,
    moments_m_to_mm,
    moments_mm_to_m,
    p_acceleration,
    pi_acceleration,
    relative_error,
    small_gain_margin,
    small_gain_ok,
    statistics,
    theorem7_gamma,
    zeta,
    zeta_class_k,
)
from swarm_common.validate import CoreValueError

GOAL_MM = np.array([100.0, 300.0, 130000.0, 60000.0, 120000.0])  # thesis Ch. 5.7.5, phase 1
GOAL_M = np.array([0.1, 0.3, 0.13, 0.06, 0.12])
GAMMA_M = np.array([8.0, 8.0, 1e4, 1e4, 1e4])  # hand conversion: degree-2 entries x 1e6


def phi_ref(p: np.ndarray) -> np.ndarray:
    x, y = p[..., 0], p[..., 1]
    return np.stack([x, y, x**2, x * y, y**2], axis=-1)


def cost_ref(pts: np.ndarray, f_star: np.ndarray, gamma: np.ndarray) -> float:
    d = phi_ref(pts).mean(axis=0) - f_star
    return float(d @ np.diag(gamma) @ d)


def rel_err_ref(pts: np.ndarray, f_star: np.ndarray) -> float:
    return float(np.linalg.norm(phi_ref(pts).mean(axis=0) - f_star) / np.linalg.norm(f_star))


# -- moments, Jacobian, statistics --------------------------------------------------------------


@pytest.mark.parametrize(
    ("p", "want"),
    [
        ((0.0, 0.0), (0.0, 0.0, 0.0, 0.0, 0.0)),
        ((2.0, -3.0), (2.0, -3.0, 4.0, -6.0, 9.0)),
        ((-0.5, 0.25), (-0.5, 0.25, 0.25, -0.125, 0.0625)),
    ],
)
def test_moments_of_one_point(p, want):
    np.testing.assert_allclose(moments(p), want, rtol=0, atol=1e-15)
    assert moments(p).shape == (5,)


def test_moments_rows_and_shapes():
    pts = np.array([[1.0, 2.0], [3.0, -1.0], [0.5, 0.5]])
    got = moments(pts)
    assert got.shape == (3, 5)
    np.testing.assert_allclose(got[1], [3.0, -1.0, 9.0, -3.0, 1.0])
    assert moment_jacobian(pts).shape == (3, 5, 2)
    assert moment_jacobian(pts[0]).shape == (5, 2)


@pytest.mark.parametrize("seed", range(4))
def test_jacobian_matches_central_differences(seed):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-2.0, 2.0, size=(6, 2))
    h = 1e-6
    fd = np.empty((6, 5, 2))
    for d in range(2):
        e = np.zeros(2)
        e[d] = h
        fd[:, :, d] = (phi_ref(pts + e) - phi_ref(pts - e)) / (2 * h)
    np.testing.assert_allclose(moment_jacobian(pts), fd, rtol=0, atol=1e-8)
    np.testing.assert_allclose(moment_jacobian(pts[2]), fd[2], rtol=0, atol=1e-8)


@pytest.mark.parametrize(("cx", "cy", "a"), [(0.0, 0.0, 1.0), (0.1, 0.3, 0.25), (-2.0, 1.5, 0.7)])
def test_statistics_of_square_in_closed_form(cx, cy, a):
    pts = np.array([[cx + a, cy + a], [cx - a, cy + a], [cx - a, cy - a], [cx + a, cy - a]])
    want = [cx, cy, cx**2 + a**2, cx * cy, cy**2 + a**2]
    np.testing.assert_allclose(statistics(pts), want, rtol=1e-14, atol=1e-14)


@pytest.mark.parametrize("n", [3, 5, 8])
def test_statistics_of_rotated_regular_polygon(n):
    # n >= 3 points evenly on a circle of radius R: E[x^2] = cx^2 + R^2/2, E[xy] = cx cy
    cx, cy, r, rot = 0.4, -0.2, 0.6, 0.37
    ang = rot + 2 * np.pi * np.arange(n) / n
    pts = np.column_stack([cx + r * np.cos(ang), cy + r * np.sin(ang)])
    want = [cx, cy, cx**2 + r**2 / 2, cx * cy, cy**2 + r**2 / 2]
    np.testing.assert_allclose(statistics(pts), want, rtol=0, atol=1e-14)


def test_relative_error_and_cost_closed_form():
    f_star = np.array([3.0, 0.0, 4.0, 0.0, 0.0])  # |f*| = 5
    f = f_star + np.array([0.0, 1.0, 0.0, 0.0, 0.0])
    assert relative_error(f, f_star) == pytest.approx(0.2, rel=1e-15)
    gamma = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    d = np.array([1.0, -1.0, 2.0, 0.5, 0.0])
    assert formation_cost(f_star + d, f_star, gamma) == pytest.approx(1 + 2 + 12 + 1.0, rel=1e-15)
    full = np.diag(gamma) + 0.1 * (np.ones((5, 5)) - np.eye(5))
    assert formation_cost(f_star + d, f_star, full) == pytest.approx(float(d @ full @ d), rel=1e-14)


# -- first-order law (5.32) ---------------------------------------------------------------------


def fd_gradient(pts: np.ndarray, f_star: np.ndarray, gamma: np.ndarray, h: float = 1e-6) -> np.ndarray:
    grad = np.empty_like(pts)
    for i in range(pts.shape[0]):
        for d in range(2):
            up, dn = pts.copy(), pts.copy()
            up[i, d] += h
            dn[i, d] -= h
            grad[i, d] = (cost_ref(up, f_star, gamma) - cost_ref(dn, f_star, gamma)) / (2 * h)
    return grad


LAMBDAS = {
    "none": None,
    "diag": np.array([0.5, 0.5, 40.0, 40.0, 40.0]),
    # not symmetric; Lambda + Lambda^T = diag(2, 2, 2, 2, 2) > 0
    "skew": np.eye(5) + 3.0 * (np.triu(np.ones((5, 5)), 1) - np.tril(np.ones((5, 5)), -1)),
}


@pytest.mark.parametrize("lam", list(LAMBDAS), ids=list(LAMBDAS))
@pytest.mark.parametrize("seed", range(3))
def test_first_order_law_is_descent_direction_of_j(lam, seed):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-1.5, 1.5, size=(8, 2))
    y = phi_ref(pts).mean(axis=0)  # exact global knowledge
    vel = first_order_velocity(pts, y, GOAL_M, GAMMA_M, LAMBDAS[lam])
    grad = fd_gradient(pts, GOAL_M, GAMMA_M)
    rates = np.einsum("nd,nd->n", vel, grad)  # dJ/dt contributed by each agent moving alone
    assert np.all(rates < 0.0)
    if lam == "none":
        # the pure law is -(n / 2) times the gradient of J
        np.testing.assert_allclose(vel, -0.5 * pts.shape[0] * grad, rtol=1e-6, atol=1e-9)


def test_first_order_law_solves_the_damped_system():
    rng = np.random.default_rng(4)
    p = rng.uniform(-1.0, 1.0, size=2)
    y = rng.uniform(-1.0, 1.0, size=5)
    lam = LAMBDAS["skew"]
    h = 1e-6
    jac = np.column_stack([(phi_ref(p + e) - phi_ref(p - e)) / (2 * h) for e in np.eye(2) * h])
    want = np.linalg.solve(np.eye(2) + jac.T @ lam @ jac, jac.T @ np.diag(GAMMA_M) @ (GOAL_M - y))
    np.testing.assert_allclose(first_order_velocity(p, y, GOAL_M, GAMMA_M, lam), want, rtol=1e-7)
    # one row per agent gives the same as one call per agent; y may be per agent
    pts = rng.uniform(-1.0, 1.0, size=(3, 2))
    ys = rng.uniform(-1.0, 1.0, size=(3, 5))
    rows = first_order_velocity(pts, ys, GOAL_M, GAMMA_M, lam)
    for i in range(3):
        np.testing.assert_allclose(rows[i], first_order_velocity(pts[i], ys[i], GOAL_M, GAMMA_M, lam))


def closed_loop(gamma, lam, f_star, p0, t_end, t_eval=None, rtol=1e-9, atol=1e-12, stop_below=None):
    n = p0.shape[0]

    def rhs(t, z):
        pts = z.reshape(n, 2)
        return first_order_velocity(pts, phi_ref(pts).mean(axis=0), f_star, gamma, lam).ravel()

    events = None
    if stop_below is not None:

        def reached(t, z):
            return rel_err_ref(z.reshape(n, 2), f_star) - stop_below

        reached.terminal = True
        events = [reached]
    sol = solve_ivp(rhs, (0.0, t_end), p0.ravel(), method="LSODA", rtol=rtol, atol=atol, t_eval=t_eval,
                    events=events)
    assert sol.success, sol.message
    return sol


@pytest.mark.slow
@pytest.mark.parametrize(
    ("lam_mm", "t_end"), [(None, 10.0), (np.full(5, 1e-3), 3000.0)], ids=["lambda0", "lambda1e-3"]
)
@pytest.mark.parametrize("seed", range(3))
def test_first_order_closed_loop_reaches_thesis_goal_in_metres(lam_mm, t_end, seed):
    rng = np.random.default_rng(100 + seed)
    p0 = rng.uniform(-1.5, 1.5, size=(8, 2))  # 3 m x 3 m arena
    lam = None if lam_mm is None else gains_mm_to_m(lam_mm)
    assert rel_err_ref(p0, GOAL_M) > 0.3
    # Lambda = 1e-3 I (mm units) damps the second-moment directions ~1e3-fold: minutes, not seconds
    sol = closed_loop(gains_mm_to_m(EPUCK_GAMMA_MM), lam, moments_mm_to_m(GOAL_MM), p0, t_end,
                      rtol=1e-8, atol=1e-10, stop_below=0.5e-3)
    assert sol.status == 1, "goal not reached before t_end"
    final = sol.y[:, -1].reshape(8, 2)
    assert rel_err_ref(final, GOAL_M) < 1e-3
    # and J never increased along the way (descent flow)
    costs = [cost_ref(z.reshape(8, 2), GOAL_M, GAMMA_M) for z in sol.y.T]
    assert np.all(np.diff(costs) <= 1e-9 * costs[0])


# -- units ----------------------------------------------------------------------------------


def test_thesis_goal_and_gains_converted():
    np.testing.assert_allclose(moments_mm_to_m(GOAL_MM), GOAL_M, rtol=1e-15)
    np.testing.assert_allclose(gains_mm_to_m(EPUCK_GAMMA_MM), GAMMA_M, rtol=1e-15)
    np.testing.assert_allclose(moments_m_to_mm(GOAL_M), GOAL_MM, rtol=1e-15)
    np.testing.assert_allclose(gains_m_to_mm(GAMMA_M), EPUCK_GAMMA_MM, rtol=1e-15)
    rows = np.vstack([GOAL_MM, 2 * GOAL_MM])
    np.testing.assert_allclose(moments_mm_to_m(rows), np.vstack([GOAL_M, 2 * GOAL_M]), rtol=1e-15)
    # full matrices: entry (k, l) scales by 1e3^(q_k + q_l - 2)
    q = np.array([1, 1, 2, 2, 2])
    full = np.arange(25.0).reshape(5, 5) + 1.0
    np.testing.assert_allclose(gains_mm_to_m(full), full * 1e3 ** (q[:, None] + q[None, :] - 2), rtol=1e-15)
    np.testing.assert_allclose(gains_m_to_mm(gains_mm_to_m(full)), full, rtol=1e-15)


def test_moments_scale_with_degree():
    rng = np.random.default_rng(8)
    pts_m = rng.uniform(-1, 1, size=(5, 2))
    np.testing.assert_allclose(moments_mm_to_m(statistics(1000.0 * pts_m)), statistics(pts_m), rtol=1e-13)


def test_velocity_conversion_preserves_trajectory_scaling_not_cost():
    rng = np.random.default_rng(9)
    p_m = rng.uniform(-1.5, 1.5, size=(8, 2))
    p_mm = 1000.0 * p_m
    y_m, y_mm = phi_ref(p_m).mean(axis=0), phi_ref(p_mm).mean(axis=0)
    lam_mm = np.full(5, 1e-3)
    v_mm = first_order_velocity(p_mm, y_mm, GOAL_MM, EPUCK_GAMMA_MM, lam_mm)
    v_m = first_order_velocity(p_m, y_m, GOAL_M, gains_mm_to_m(EPUCK_GAMMA_MM), gains_mm_to_m(lam_mm))
    np.testing.assert_allclose(v_m, v_mm / 1000.0, rtol=1e-10)
    # J in metres is J in millimetres / 1e6 (its unit is L^2 / s)
    j_mm = cost_ref(p_mm, GOAL_MM, np.asarray(EPUCK_GAMMA_MM))
    assert cost_ref(p_m, GOAL_M, GAMMA_M) == pytest.approx(j_mm / 1e6, rel=1e-12)
    # the cost-preserving alternative Gamma_kk * 1e6^q would command 1e3 x the mm/s number in m/s
    gamma_j = np.asarray(EPUCK_GAMMA_MM) * 1e6 ** np.array([1, 1, 2, 2, 2])
    assert cost_ref(p_m, GOAL_M, gamma_j) == pytest.approx(j_mm, rel=1e-12)
    v_j = first_order_velocity(p_m, y_m, GOAL_M, gamma_j)
    np.testing.assert_allclose(v_j, 1000.0 * first_order_velocity(p_mm, y_mm, GOAL_MM, EPUCK_GAMMA_MM),
                               rtol=1e-10)


@pytest.mark.parametrize(
    "lam_mm", [None, np.array([1e-3, 1e-3, 5e-7, 5e-7, 5e-7])], ids=["lambda0", "lambda"]
)
def test_metre_closed_loop_reproduces_millimetre_trajectory(lam_mm):
    rng = np.random.default_rng(21)
    p0_m = rng.uniform(-1.5, 1.5, size=(8, 2))
    t_eval = np.linspace(0.0, 2.0, 21)
    lam_m = None if lam_mm is None else gains_mm_to_m(lam_mm)
    sol_mm = closed_loop(EPUCK_GAMMA_MM, lam_mm, GOAL_MM, 1000.0 * p0_m, 2.0, t_eval, rtol=1e-10, atol=1e-8)
    sol_m = closed_loop(gains_mm_to_m(EPUCK_GAMMA_MM), lam_m, moments_mm_to_m(GOAL_MM), p0_m, 2.0, t_eval,
                        rtol=1e-10, atol=1e-11)
    moved = np.abs(sol_m.y[:, -1] - sol_m.y[:, 0]).max()
    assert moved > 0.1  # the comparison is over a real motion
    np.testing.assert_allclose(sol_m.y, sol_mm.y / 1000.0, rtol=0, atol=1e-6)


# -- second-order laws (5.15), (5.28) -------------------------------------------------------------


def energy(pts, vel, f_star, gamma):
    # V = (n / 2) J + sum |p_i'|^2 / 2, non-increasing when y = f(p)
    return 0.5 * pts.shape[0] * cost_ref(pts, f_star, gamma) + 0.5 * float(np.sum(vel * vel))


@pytest.mark.parametrize("c", [0.0, 0.7])
@pytest.mark.parametrize("damping", [2.0, np.array([[3.0, 1.0], [-1.0, 0.5]])], ids=["scalar", "matrix"])
def test_second_order_energy_rate_equals_dissipation(c, damping):
    rng = np.random.default_rng(31)
    n = 6
    pts = rng.uniform(-1.0, 1.0, size=(n, 2))
    vel = rng.normal(scale=0.3, size=(n, 2))
    gamma = np.array([2.0, 2.0, 1.0, 1.0, 1.0])
    lam = np.array([0.2, 0.2, 0.5, 0.5, 0.5])
    f_star = np.array([0.1, -0.2, 0.5, 0.05, 0.4])

    def accel(p, v):
        y = phi_ref(p).mean(axis=0)
        if c == 0.0:
            return p_acceleration(p, v, y, f_star, damping=damping, gamma_diag=gamma, lambda_diag=lam)
        return pi_acceleration(p, v, y, f_star, damping=damping, gamma_diag=gamma, lambda_diag=lam, c=c)

    # dV/dt along the flow, by a central difference in time
    h = 1e-6
    u = accel(pts, vel)
    rate = (energy(pts + h * vel, vel + h * u, f_star, gamma)
            - energy(pts - h * vel, vel - h * u, f_star, gamma)) / (2 * h)
    b = damping * np.eye(2) if np.ndim(damping) == 0 else damping
    diss = 0.0
    for i in range(n):
        jp = np.column_stack([(phi_ref(pts[i] + e) - phi_ref(pts[i] - e)) / 2e-6 for e in np.eye(2) * 1e-6])
        zeta_i = 1.0 + pts[i] @ pts[i]
        diss += vel[i] @ (b + jp.T @ np.diag(lam) @ jp + c * zeta_i * np.eye(2)) @ vel[i]
    assert rate == pytest.approx(-diss, rel=1e-6)
    assert rate < 0.0


def test_second_order_at_rest_is_the_gradient_force():
    rng = np.random.default_rng(5)
    pts = rng.uniform(-1.0, 1.0, size=(4, 2))
    y = rng.uniform(-1.0, 1.0, size=5)
    f_star = np.array([0.1, 0.2, 0.3, 0.0, 0.3])
    gamma = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    rest = np.zeros((4, 2))
    want = first_order_velocity(pts, y, f_star, gamma)  # Jphi^T Gamma (f* - y)
    got_p = p_acceleration(pts, rest, y, f_star, damping=5.0, gamma_diag=gamma, lambda_diag=np.ones(5))
    got_pi = pi_acceleration(pts, rest, y, f_star, damping=5.0, gamma_diag=gamma, c=3.0)
    np.testing.assert_allclose(got_p, want, rtol=1e-14)
    np.testing.assert_allclose(got_pi, want, rtol=1e-14)
    # the extra PI term alone: -c zeta(p) p'
    v = np.array([0.3, -0.1])
    diff = pi_acceleration(pts[0], v, y, f_star, damping=1.0, gamma_diag=gamma, c=2.0) - p_acceleration(
        pts[0], v, y, f_star, damping=1.0, gamma_diag=gamma
    )
    np.testing.assert_allclose(diff, -2.0 * (1.0 + pts[0] @ pts[0]) * v, rtol=1e-13)


def test_second_order_p_closed_loop_settles():
    # (5.9) + (5.15) with y = f(p), the thesis's simulation gains (Ch. 5.5: B = 40 I, Lambda = 0)
    rng = np.random.default_rng(2)
    n = 7
    f_star = np.array([0.0, 0.0, 50.0, 0.0, 50.0])
    gamma = np.array([80.0, 80.0, 8.0, 8.0, 8.0])
    p0 = rng.uniform(-10.0, 10.0, size=(n, 2))

    def rhs(t, z):
        p, v = z[: 2 * n].reshape(n, 2), z[2 * n :].reshape(n, 2)
        u = p_acceleration(p, v, phi_ref(p).mean(axis=0), f_star, damping=40.0, gamma_diag=gamma)
        return np.concatenate([v.ravel(), u.ravel()])

    sol = solve_ivp(rhs, (0.0, 25.0), np.concatenate([p0.ravel(), np.zeros(2 * n)]), method="LSODA",
                    rtol=1e-8, atol=1e-10)
    assert sol.success
    final = sol.y[: 2 * n, -1].reshape(n, 2)
    assert rel_err_ref(final, f_star) < 1e-4


@settings(max_examples=200, deadline=None)
@given(
    st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3)),
    st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3)),
)
def test_zeta_satisfies_5_23(pi_, pj):
    a, b = np.array(pi_), np.array(pj)
    lhs = float(np.sum((phi_ref(a) - phi_ref(b)) ** 2))
    rhs = zeta_class_k(float(np.linalg.norm(a - b))) * zeta(a)
    assert lhs <= rhs * (1 + 1e-12) + 1e-300


def test_zeta_values():
    assert zeta([3.0, 4.0]) == pytest.approx(26.0)
    np.testing.assert_allclose(zeta(np.array([[0.0, 0.0], [1.0, 1.0]])), [1.0, 3.0])
    assert zeta_class_k(0.0) == 0.0
    assert zeta_class_k(1.0) == pytest.approx(8.0)
    assert zeta_class_k(3.0) == pytest.approx(9.0 + 162.0)


# -- small gain (5.21) ------------------------------------------------------------------------


# hand computation: 1 - cos(pi/8) = 1 - sqrt(2 + sqrt 2) / 2 = 0.07612046748871324
ONE_MINUS_COS_PI_8 = 0.07612046748871324


def test_small_gain_threshold_for_epuck_gains():
    # lambda_max(Gamma) = 8; Lambda = l I: holds iff 8 < 0.23 * 0.0761204675 * 2 l, i.e. l > 228.4708
    assert pytest.approx(8.0, rel=1e-6) == 0.23 * ONE_MINUS_COS_PI_8 * 2 * 228.4708
    assert small_gain_ok(EPUCK_GAMMA_MM, np.full(5, 228.48), 0.23, 8)
    assert not small_gain_ok(EPUCK_GAMMA_MM, np.full(5, 228.46), 0.23, 8)
    assert small_gain_margin(EPUCK_GAMMA_MM, np.full(5, 300.0), 0.23, 8) == pytest.approx(
        0.23 * ONE_MINUS_COS_PI_8 * 600.0 - 8.0, rel=1e-12
    )
    assert small_gain_margin(EPUCK_GAMMA_MM, np.full(5, 300.0), 0.23, 8) == pytest.approx(2.504624, abs=1e-6)


@pytest.mark.parametrize(
    ("gamma", "lam", "a0", "n_max", "margin"),
    [
        # n_max = 2: 1 - cos(pi/2) = 1; lambda_min(2 Lambda) = 2
        (np.ones(5), np.ones(5), 1.0, 2, 1.0),
        # thesis simulation (Ch. 5.5) ran with Lambda = 0: (5.21) fails by lambda_max(Gamma)
        (np.array([80.0, 80.0, 8.0, 8.0, 8.0]), np.zeros(5), 20.0, 7, -80.0),
        # n_max = 3: 1 - cos(pi/3) = 1/2; lambda_min(Lambda + Lambda^T) = 2 * 1 = 2 -> 3 * 0.5 * 2 - 2.5
        (np.array([2.5, 1.0, 1.0, 1.0, 1.0]), np.array([1.0, 4.0, 4.0, 4.0, 4.0]), 3.0, 3, 0.5),
        # skew part of Lambda does not count: Lambda + Lambda^T = 2 I -> 2 * (1/2) * 2 - 1.5
        (np.full(5, 1.5), LAMBDAS["skew"], 2.0, 3, 0.5),
    ],
)
def test_small_gain_margin_hand_computed(gamma, lam, a0, n_max, margin):
    assert small_gain_margin(gamma, lam, a0, n_max) == pytest.approx(margin, rel=1e-12, abs=1e-12)
    assert small_gain_ok(gamma, lam, a0, n_max) is (margin > 0)


def test_small_gain_uses_largest_eigenvalue_of_full_gamma():
    g = np.array([[2.0, 1.0], [1.0, 2.0]])  # eigenvalues 1, 3
    gamma = np.eye(5)
    gamma[:2, :2] = g
    assert small_gain_margin(gamma, np.full(5, 2.0), 1.0, 2) == pytest.approx(4.0 - 3.0, rel=1e-12)


# -- Theorem 7 (Appendix B) ----------------------------------------------------------------


def principal_frame(f_star):
    mu = f_star[:2]
    cov = np.array([[f_star[2] - mu[0] ** 2, f_star[3] - mu[0] * mu[1]],
                    [f_star[3] - mu[0] * mu[1], f_star[4] - mu[1] ** 2]])
    c, u = np.linalg.eigh(cov)
    return mu, u, c


def fd_hessian(fun, x, h=1e-4):
    n = x.size
    hess = np.empty((n, n))
    for a in range(n):
        for b in range(n):
            ea, eb = np.zeros(n), np.zeros(n)
            ea[a], eb[b] = h, h
            quad = fun(x + ea + eb) - fun(x + ea - eb) - fun(x - ea + eb) + fun(x - ea - eb)
            hess[a, b] = quad / (4 * h * h)
    return 0.5 * (hess + hess.T)


GAMMA0S = [np.ones(5), np.array([1.0, 2.0, 3.0, 4.0, 5.0]), GAMMA_M]


@pytest.mark.parametrize("g0", GAMMA0S, ids=["ones", "ramp", "epuck"])
def test_theorem7_cost_is_the_principal_frame_cost(g0):
    gamma = theorem7_gamma(GOAL_M, gamma0_diag=g0)
    assert np.allclose(gamma, gamma.T, rtol=0, atol=1e-12 * np.abs(gamma).max())
    assert np.linalg.eigvalsh(gamma)[0] > 0.0
    mu, u, c = principal_frame(GOAL_M)
    special = np.array([0.0, 0.0, c[0], 0.0, c[1]])
    rng = np.random.default_rng(12)
    for n in (3, 5, 8):
        pts = rng.uniform(-1.5, 1.5, size=(n, 2))
        q = (pts - mu) @ u  # rows U^T (p_i - mu)
        d0 = phi_ref(q).mean(axis=0) - special
        d = statistics(pts) - GOAL_M
        assert float(d @ gamma @ d) == pytest.approx(float(d0 @ np.diag(g0) @ d0), rel=1e-10)


def test_theorem7_special_form_goal_keeps_diagonal_gain():
    g0 = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    np.testing.assert_allclose(theorem7_gamma([0.0, 0.0, 0.2, 0.0, 0.5], gamma0_diag=g0), np.diag(g0),
                               rtol=0, atol=1e-14)


@pytest.mark.parametrize("g0", GAMMA0S, ids=["ones", "ramp", "epuck"])
@pytest.mark.parametrize("config", ["line", "clump"])
def test_theorem7_bad_critical_points_are_saddles(g0, config):
    # bad critical points built in the principal frame: all agents on the minor axis with the
    # right spread (y'^2 moment 0 instead of c_2), or all agents at the goal centroid
    mu, u, c = principal_frame(GOAL_M)
    n = 5
    if config == "line":
        q = np.column_stack([math.sqrt(c[0] / 2.0) * np.arange(-2.0, 3.0), np.zeros(n)])
    else:
        q = np.zeros((n, 2))
    pts = mu + q @ u.T
    gamma = theorem7_gamma(GOAL_M, gamma0_diag=g0)

    def j(z):
        d = phi_ref(z.reshape(n, 2)).mean(axis=0) - GOAL_M
        return float(d @ gamma @ d)

    assert rel_err_ref(pts, GOAL_M) > 0.1  # bad
    grad = np.array([(j(pts.ravel() + e) - j(pts.ravel() - e)) / 2e-6 for e in np.eye(2 * n) * 1e-6])
    assert np.abs(grad).max() < 1e-7 * max(1.0, np.abs(gamma).max())  # critical
    low = np.linalg.eigvalsh(fd_hessian(j, pts.ravel()))[0]
    # (B.10): v^T H v = (4 / n^2) gamma0_k |u|^2 (q_k^T q_k - n c_k) < 0 along u _|_ [1 Q]
    deficit = n * c[1] if config == "line" else n * c[0]
    assert low <= -0.9 * 4.0 / n**2 * min(g0[2], g0[4]) * deficit


# -- validation -----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: moments(np.zeros(3)), r"p: expected shape \(2,\) or \(N, 2\), got \(3,\)"),
        (lambda: moments([np.nan, 0.0]), "p: expected finite"),
        (lambda: statistics(np.zeros((0, 2))), "at least one agent"),
        (lambda: first_order_velocity([0, 0], np.zeros(4), GOAL_M, GAMMA_M), r"y: expected shape \(5,\)"),
        (lambda: first_order_velocity([0, 0], GOAL_M, GOAL_M, -GAMMA_M), "gamma_diag: expected a nonneg"),
        (lambda: first_order_velocity([0, 0], GOAL_M, GOAL_M, np.ones(4)), r"gamma_diag: expected shape \(5"),
        (lambda: first_order_velocity([0, 0], GOAL_M, GOAL_M, np.triu(np.ones((5, 5)))), "symmetric"),
        (lambda: first_order_velocity([0, 0], GOAL_M, GOAL_M, -np.eye(5)), "positive semidefinite"),
        (lambda: first_order_velocity([0, 0], GOAL_M, GOAL_M, GAMMA_M, -np.eye(5)), "lambda_diag"),
        (lambda: relative_error(GOAL_M, np.zeros(5)), "f_star: expected a nonzero goal"),
        (lambda: small_gain_ok(GAMMA_M, GAMMA_M, 0.23, 1), "n_max: expected an integer >= 2, got 1"),
        (lambda: small_gain_ok(GAMMA_M, GAMMA_M, 0.0, 8), "a0: expected a finite value > 0"),
        (lambda: p_acceleration([0, 0], [0, 0, 0], GOAL_M, GOAL_M, damping=1.0, gamma_diag=GAMMA_M), "pdot"),
        (lambda: p_acceleration([0, 0], [0, 0], GOAL_M, GOAL_M, damping=-np.eye(2), gamma_diag=GAMMA_M),
         "damping: expected B"),
        (lambda: pi_acceleration([0, 0], [0, 0], GOAL_M, GOAL_M, damping=1.0, gamma_diag=GAMMA_M, c=-1.0),
         "c: expected a finite value >= 0"),
        (lambda: gains_mm_to_m(np.ones(3)), "gain_mm: expected shape"),
        (lambda: moments_mm_to_m(np.ones(4)), "f_mm: expected shape"),
        (lambda: theorem7_gamma([0.0, 0.0, 1.0, 2.0, 1.0]), "f_star: expected realisable moments"),
        (lambda: theorem7_gamma(GOAL_M, gamma0_diag=np.zeros(5)), "gamma0_diag: expected entries > 0"),
        (lambda: first_order_central_velocity([0, 0], GOAL_M, GOAL_M, -GAMMA_M), "w_diag: expected a nonneg"),
        (lambda: first_order_central_velocity([0, 0], GOAL_M, GOAL_M, GAMMA_M, -np.eye(5)), "lambda_diag"),
        (lambda: first_order_central_velocity(np.zeros((3, 2)), np.zeros((2, 5)), GOAL_M, GAMMA_M),
         r"y: expected shape \(5,\) or \(3, 5\)"),
        (lambda: central_moment_jacobian(np.zeros((3, 2)), np.zeros((2, 2))), r"mu: expected shape"),
        (lambda: central_moments(np.ones(4)), r"f: expected shape \(5,\) or \(N, 5\)"),
        (lambda: central_cost(GOAL_M, GOAL_M, np.ones(3)), "w_diag: expected shape"),
    ],
)
def test_validation_errors_name_the_argument(call, match):
    with pytest.raises(CoreValueError, match=match):
        call()


def test_centroid_and_covariance_are_the_points_mean_and_covariance():
    pts = np.random.default_rng(7).normal(size=(50, 2)) @ np.array([[0.3, 0.1], [0.0, 0.2]]) + [0.1, -0.4]
    mu, cov = centroid_and_covariance(statistics(pts))
    assert np.allclose(mu, pts.mean(0))
    assert np.allclose(cov, np.cov(pts.T, bias=True))  # numpy's covariance of the points themselves


# -- first-order law on the central moments (ours) -------------------------------------------


def central_cost_ref(pts: np.ndarray, f_star: np.ndarray, w: np.ndarray) -> float:
    """J_c from the points' own mean and (population) covariance, by numpy."""
    cov = np.cov(pts.T, bias=True)
    g = np.array([*pts.mean(axis=0), cov[0, 0], cov[0, 1], cov[1, 1]])
    mx, my = f_star[0], f_star[1]
    g_star = np.array([mx, my, f_star[2] - mx * mx, f_star[3] - mx * my, f_star[4] - my * my])
    return float((g - g_star) @ np.diag(w) @ (g - g_star))


# W_t on the centroid, W_s on the covariance, W_xy = 2 W_s (the Frobenius norm of C - C*)
W_M = np.array([0.1, 0.1, 2.0, 4.0, 2.0])


def test_central_moments_are_the_points_mean_and_covariance_and_invert():
    pts = np.random.default_rng(8).normal(size=(30, 2)) @ np.array([[0.4, 0.0], [0.2, 0.1]]) + [0.3, -0.2]
    cov = np.cov(pts.T, bias=True)
    np.testing.assert_allclose(central_moments(statistics(pts)), [*pts.mean(0), cov[0, 0], cov[0, 1], cov[1, 1]],
                               rtol=1e-12, atol=1e-14)
    rows = np.random.default_rng(9).normal(size=(4, 5))
    np.testing.assert_allclose(moments_from_central(central_moments(rows)), rows, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(central_moments(rows)[2], central_moments(rows[2]))
    # the goal of the thesis's phase 1: C* = [[0.12, 0.03], [0.03, 0.03]] m^2
    np.testing.assert_allclose(central_moments(GOAL_M), [0.1, 0.3, 0.12, 0.03, 0.03], atol=1e-15)


@pytest.mark.parametrize("seed", range(3))
def test_central_jacobian_is_the_chain_rule(seed):
    """(dg/df) Jphi(p) from finite differences of g(f) against Jphi(p - mu)."""
    rng = np.random.default_rng(20 + seed)
    f, p = rng.normal(size=5), rng.normal(size=2)
    h = 1e-6
    dg_df = np.column_stack([(central_moments(f + e) - central_moments(f - e)) / (2 * h) for e in np.eye(5) * h])
    np.testing.assert_allclose(central_moment_jacobian(p, f[:2]), dg_df @ moment_jacobian(p), rtol=1e-6, atol=1e-8)
    pts = rng.normal(size=(4, 2))
    mus = rng.normal(size=(4, 2))
    rows = central_moment_jacobian(pts, mus)
    assert rows.shape == (4, 5, 2)
    np.testing.assert_allclose(rows[1], central_moment_jacobian(pts[1], mus[1]))


@pytest.mark.parametrize("seed", range(3))
def test_central_law_is_the_gradient_flow_of_the_central_cost(seed):
    """y = true f, Lambda = 0: p_i' = -(n / 2) dJ_c/dp_i, J_c from numpy's covariance of the points."""
    rng = np.random.default_rng(30 + seed)
    pts = rng.uniform(-1.5, 1.5, size=(8, 2))
    vel = first_order_central_velocity(pts, phi_ref(pts).mean(axis=0), GOAL_M, W_M)
    h = 1e-6
    grad = np.empty_like(pts)
    for i in range(8):
        for d in range(2):
            up, dn = pts.copy(), pts.copy()
            up[i, d] += h
            dn[i, d] -= h
            grad[i, d] = (central_cost_ref(up, GOAL_M, W_M) - central_cost_ref(dn, GOAL_M, W_M)) / (2 * h)
    np.testing.assert_allclose(vel, -4.0 * grad, rtol=1e-6, atol=1e-8)
    assert central_cost(statistics(pts), GOAL_M, W_M) == pytest.approx(central_cost_ref(pts, GOAL_M, W_M),
                                                                         rel=1e-12)


@pytest.mark.parametrize("lam", list(LAMBDAS), ids=list(LAMBDAS))
@pytest.mark.parametrize("seed", range(3))
def test_central_law_descends_the_central_cost(lam, seed):
    rng = np.random.default_rng(40 + seed)
    pts = rng.uniform(-1.5, 1.5, size=(8, 2))
    y = phi_ref(pts).mean(axis=0)
    vel = first_order_central_velocity(pts, y, GOAL_M, W_M, LAMBDAS[lam])
    jc = central_moment_jacobian(pts, y[:2])
    grad = (2.0 / 8.0) * np.einsum("nkd,k->nd", jc, np.diag(W_M) @ (central_moments(y) - central_moments(GOAL_M)))
    assert np.all(np.einsum("nd,nd->n", vel, grad) < 0.0)  # each agent moving alone lowers J_c
    if LAMBDAS[lam] is not None:  # the damped system, solved by hand
        full = np.diag(LAMBDAS[lam]) if LAMBDAS[lam].ndim == 1 else LAMBDAS[lam]
        for i in range(8):
            want = np.linalg.solve(np.eye(2) + jc[i].T @ full @ jc[i], -4.0 * grad[i])
            np.testing.assert_allclose(vel[i], want, rtol=1e-10, atol=1e-14)


def test_central_law_is_the_thesis_law_when_both_centroids_are_at_the_origin():
    """mu(y) = mu* = 0: g(y) = y, g* = f*, Jc = Jphi(p): (5.32) with Gamma = W, Lambda and all."""
    rng = np.random.default_rng(50)
    pts = rng.uniform(-1.0, 1.0, size=(6, 2))
    ys = rng.uniform(0.05, 0.3, size=(6, 5))
    ys[:, :2] = 0.0
    f_star = np.array([0.0, 0.0, 0.2, -0.05, 0.1])
    for lam in LAMBDAS.values():
        np.testing.assert_allclose(first_order_central_velocity(pts, ys, f_star, W_M, lam),
                                   first_order_velocity(pts, ys, f_star, W_M, lam), rtol=1e-12, atol=1e-15)
    # elsewhere they differ: (5.32) is not translation invariant, the central law is
    shift = np.array([0.5, -0.3])
    moved = ys.copy()
    moved[:, 0], moved[:, 1] = shift
    moved[:, 2:] = central_moments(moments_from_central(ys))[:, 2:]
    moved = moments_from_central(moved)
    goal = moments_from_central(np.array([*shift, *f_star[2:]]))
    lam = LAMBDAS["diag"]
    np.testing.assert_allclose(first_order_central_velocity(pts + shift, moved, goal, W_M, lam),
                               first_order_central_velocity(pts, ys, f_star, W_M, lam), rtol=1e-10, atol=1e-13)
    assert not np.allclose(first_order_velocity(pts + shift, moved, goal, W_M, lam),
                           first_order_velocity(pts, ys, f_star, W_M, lam), rtol=1e-3)


def test_central_cost_agrees_with_theorem7_cost_to_second_order():
    """Near f*, J_c(f) = (f - f*)^T Gamma7 (f - f*) + O(|f - f*|^3), Gamma7 = theorem7_gamma(f*, W)."""
    gamma7 = theorem7_gamma(GOAL_M, gamma0_diag=W_M)
    mx, my = GOAL_M[:2]
    dg_df = np.eye(5)
    dg_df[2, 0], dg_df[3, 0], dg_df[3, 1], dg_df[4, 1] = -2 * mx, -my, -mx, -2 * my
    np.testing.assert_allclose(gamma7, dg_df.T @ np.diag(W_M) @ dg_df, rtol=1e-12, atol=1e-14)
    d = np.random.default_rng(51).normal(size=5)
    for eps in (1e-3, 1e-4):
        assert central_cost(GOAL_M + eps * d, GOAL_M, W_M) / eps**2 == pytest.approx(float(d @ gamma7 @ d),
                                                                                       rel=20 * eps)
    # the same f gives zero in both spaces, and only the same f: g is a bijection
    assert central_cost(GOAL_M, GOAL_M, W_M) == 0.0
    assert central_cost(GOAL_M + 1e-3 * d, GOAL_M, W_M) > 0.0


def central_closed_loop(w, lam, f_star, p0, t_end, t_eval):
    n = p0.shape[0]

    def rhs(t, z):
        pts = z.reshape(n, 2)
        return first_order_central_velocity(pts, phi_ref(pts).mean(axis=0), f_star, w, lam).ravel()

    sol = solve_ivp(rhs, (0.0, t_end), p0.ravel(), method="LSODA", rtol=1e-10, atol=1e-12, t_eval=t_eval)
    assert sol.success, sol.message
    return sol


@pytest.mark.parametrize("seed", range(3))
def test_central_closed_loop_decouples_centroid_and_covariance(seed):
    """True f, Lambda = 0: mu(t) = mu* + exp(-W_t t) (mu0 - mu*) exactly, and C follows
    C' = 2 W_s ((C* - C) C + C (C* - C)) (integrated here on its own, 3 states)."""
    rng = np.random.default_rng(60 + seed)
    p0 = rng.uniform(-0.8, 0.8, size=(8, 2))
    ts = np.linspace(0.0, 60.0, 61)
    sol = central_closed_loop(W_M, None, GOAL_M, p0, 60.0, ts)
    _, c_star = centroid_and_covariance(GOAL_M)
    mu0, c0 = p0.mean(axis=0), np.cov(p0.T, bias=True)

    def cov_rhs(t, z):
        c = np.array([[z[0], z[1]], [z[1], z[2]]])
        dc = 2.0 * W_M[2] * ((c_star - c) @ c + c @ (c_star - c))
        return [dc[0, 0], dc[0, 1], dc[1, 1]]

    cov_sol = solve_ivp(cov_rhs, (0.0, 60.0), [c0[0, 0], c0[0, 1], c0[1, 1]], t_eval=ts, rtol=1e-10, atol=1e-13)
    for k, t in enumerate(ts):
        pts = sol.y[:, k].reshape(8, 2)
        np.testing.assert_allclose(pts.mean(axis=0), GOAL_M[:2] + math.exp(-W_M[0] * t) * (mu0 - GOAL_M[:2]),
                                   rtol=1e-6, atol=1e-8)
        cov = np.cov(pts.T, bias=True)
        np.testing.assert_allclose([cov[0, 0], cov[0, 1], cov[1, 1]], cov_sol.y[:, k], rtol=1e-5, atol=1e-8)
    final = sol.y[:, -1].reshape(8, 2)
    assert np.linalg.norm(final.mean(axis=0) - GOAL_M[:2]) < 0.01 * np.linalg.norm(mu0 - GOAL_M[:2])
    assert np.linalg.norm(np.cov(final.T, bias=True) - c_star) < 1e-4 * np.linalg.norm(c_star)


@pytest.mark.parametrize("seed", range(3))
def test_central_closed_loop_with_damping_reaches_the_goal_in_mm_gains(seed):
    """Gains in mm converted like (5.32)'s; with Lambda the decoupling is only approximate, the
    fixed point is still the goal's centroid and covariance (and f*)."""
    rng = np.random.default_rng(70 + seed)
    p0 = rng.uniform(-0.8, 0.8, size=(8, 2))
    w = gains_mm_to_m([0.1, 0.1, 2e-6, 4e-6, 2e-6])
    lam = gains_mm_to_m([0.5, 0.5, 1e-5, 1e-5, 1e-5])
    np.testing.assert_allclose(w, [0.1, 0.1, 2.0, 4.0, 2.0])
    sol = central_closed_loop(w, lam, GOAL_M, p0, 800.0, [0.0, 800.0])
    final = sol.y[:, -1].reshape(8, 2)
    _, c_star = centroid_and_covariance(GOAL_M)
    assert np.linalg.norm(final.mean(axis=0) - GOAL_M[:2]) < 1e-5
    assert np.linalg.norm(np.cov(final.T, bias=True) - c_star) < 1e-5 * np.linalg.norm(c_star)
    assert rel_err_ref(final, GOAL_M) < 1e-5
