"""The agent's control step against closed forms and scipy."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from swarm_agent_pkg.core import formation
from swarm_agent_pkg.core.control import CONTROLLERS, FIRST_ORDER_LAWS, commanded_velocity


def test_first_order_is_the_thesis_law():
    p, y = np.array([0.3, -0.2]), np.array([0.1, 0.0, 0.2, 0.0, 0.1])
    f, g, lam = np.array([0, 0, 0.1, 0, 0.1]), np.array([1, 1, 10, 10, 10.0]), np.full(5, 0.01)
    v = commanded_velocity("first_order", p, np.zeros(2), y, f, gamma_diag=g, lambda_diag=lam, dt=0.4)
    J = np.array([[1, 0], [0, 1], [2 * p[0], 0], [p[1], p[0]], [0, 2 * p[1]]])
    want = np.linalg.solve(np.eye(2) + J.T @ np.diag(lam) @ J, J.T @ np.diag(g) @ (f - y))
    assert np.allclose(v, want)


def test_first_order_central_is_the_central_moment_law():
    """W and Lambda come in as gamma_diag / lambda_diag; the formula written out by hand."""
    p, y = np.array([0.3, -0.2]), np.array([0.1, 0.05, 0.2, 0.01, 0.1])
    f, w, lam = np.array([0.1, 0.3, 0.13, 0.06, 0.12]), np.array([0.1, 0.1, 2.0, 4.0, 2.0]), np.full(5, 0.01)
    v = commanded_velocity("first_order_central", p, np.zeros(2), y, f, gamma_diag=w, lambda_diag=lam, dt=0.1)
    dx, dy = p - y[:2]
    J = np.array([[1, 0], [0, 1], [2 * dx, 0], [dy, dx], [0, 2 * dy]])
    g = np.array([y[0], y[1], y[2] - y[0] ** 2, y[3] - y[0] * y[1], y[4] - y[1] ** 2])
    g_star = np.array([0.1, 0.3, 0.13 - 0.01, 0.06 - 0.03, 0.12 - 0.09])
    want = np.linalg.solve(np.eye(2) + J.T @ np.diag(lam) @ J, J.T @ np.diag(w) @ (g_star - g))
    np.testing.assert_allclose(v, want, rtol=1e-12)
    # the vectorised law the offline tools call is the same function
    np.testing.assert_allclose(FIRST_ORDER_LAWS["first_order_central"](p[None], y, f, w, lam)[0], v)
    assert set(FIRST_ORDER_LAWS) < set(CONTROLLERS)


@pytest.mark.parametrize("b", [0.0, 2.0, 100.0])
def test_second_order_velocity_matches_exact_solution_for_constant_force(b):
    """With p, y held the force is constant: p' = exp(-bt) p'0 + (1 - exp(-bt))/b F exactly."""
    p, y, f = np.array([0.3, -0.2]), np.array([0.1, 0.0, 0.2, 0.0, 0.1]), np.array([0, 0, 0.1, 0, 0.1])
    g = np.array([1, 1, 10, 10, 10.0])
    v0 = np.array([0.05, -0.02])
    F = formation.p_acceleration(p, v0, y, f, damping=0.0, gamma_diag=g, lambda_diag=np.zeros(5))
    sol = solve_ivp(lambda t, v: -b * v + F, (0, 0.05), v0, rtol=1e-12, atol=1e-14)
    got = commanded_velocity("second_order_p", p, v0, y, f, gamma_diag=g, lambda_diag=np.zeros(5),
                             dt=0.05, damping=b)
    assert np.allclose(got, sol.y[:, -1], rtol=1e-8, atol=1e-12)
    assert np.all(np.isfinite(got))


def test_second_order_closed_loop_settles_with_true_f():
    """Seven points, B = 100, 20 Hz, true f: the formation reaches the goal (e < 1e-3)."""
    rng = np.random.default_rng(0)
    s = 0.05
    f = np.array([0, 0, 50, 0, 50.0]) * s ** np.array([1, 1, 2, 2, 2])
    g = np.array([80, 80, 8, 8, 8.0]) * s ** (2.0 - 2.0 * np.array([1, 1, 2, 2, 2]))
    p = rng.uniform(-0.6, 0.6, (7, 2))
    v = np.zeros((7, 2))
    for _ in range(20 * 60):
        y = formation.statistics(p)
        v = np.array([commanded_velocity("second_order_pi", p[i], v[i], y, f, gamma_diag=g,
                                         lambda_diag=np.zeros(5), dt=0.05, damping=100.0) for i in range(7)])
        p = p + 0.05 * v
    assert formation.relative_error(formation.statistics(p), f) < 1e-3


def test_unknown_controller_is_named():
    with pytest.raises(ValueError, match="controller: expected one of first_order"):
        commanded_velocity("pid", [0, 0], [0, 0], np.zeros(5), np.zeros(5), gamma_diag=np.ones(5),
                           lambda_diag=np.zeros(5), dt=0.1)
