"""Target localization core (thesis Ch. 6) against independent computations.

Finite differences for every derivative and gradient, a whitened least-squares (GLS) solve for
the one-time fusion, scipy's ODE solver and a discrete Kalman filter for the Kalman-Bucy
equations, and the known D-optimal configuration (n identical range-bearing sensors at the
sweet spot with sum_k exp(2j theta_k) = 0).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from swarm_agent_pkg.core import localization as lc
from swarm_common.validate import CoreValueError

RB = lc.SensorModel()
RO = lc.SensorModel(kind="range_only", a0=0.11, a1=15.396, a2=0.001)
X_T = np.array([100.0, 100.0])


def _at(r: float, theta: float, x: np.ndarray = X_T) -> np.ndarray:
    return x + r * np.array([math.cos(theta), math.sin(theta)])


@pytest.mark.parametrize("model", [RB, RO, lc.SensorModel(a0=0.0166, a1=10.8, a2=0.001, alpha=3.0)])
@pytest.mark.parametrize("seed", range(4))
def test_information_derivatives_match_finite_differences(model: lc.SensorModel, seed: int) -> None:
    rng = np.random.default_rng(seed)
    x_lin = X_T + rng.normal(0.0, 2.0, 2)
    r, th = rng.uniform(3.0, 40.0), rng.uniform(-math.pi, math.pi)
    info = lc.information(model, _at(r, th), X_T, x_lin)
    eps = 1e-6

    def y(rr: float, tt: float) -> np.ndarray:
        return lc.information(model, _at(rr, tt), X_T, x_lin).Y

    np.testing.assert_allclose(info.dy_dr, (y(r + eps, th) - y(r - eps, th)) / (2 * eps), rtol=1e-6, atol=1e-12)
    np.testing.assert_allclose(info.dy_dtheta, (y(r, th + eps) - y(r, th - eps)) / (2 * eps), rtol=1e-6, atol=1e-12)
    assert info.r == pytest.approx(r) and info.seen


def test_range_bearing_covariance_is_along_the_line_of_sight() -> None:
    """Range variance f_r along p - x_t, bearing variance alpha f_r across it, and the samples agree."""
    p = _at(22.0, 0.7)
    cov = lc.measurement_covariance(RB, p, X_T)
    u = (p - X_T) / np.linalg.norm(p - X_T)
    f = RB.f_r(22.0)
    assert u @ cov @ u == pytest.approx(f)
    assert np.array([-u[1], u[0]]) @ cov @ np.array([-u[1], u[0]]) == pytest.approx(RB.alpha * f)
    np.testing.assert_allclose(np.linalg.inv(lc.information(RB, p, X_T).Y), cov, rtol=1e-12)
    rng = np.random.default_rng(3)
    zs = np.array([lc.sample_measurement(RB, p, X_T, rng) for _ in range(40000)])
    np.testing.assert_allclose(zs.mean(axis=0), X_T, atol=0.03)
    np.testing.assert_allclose(np.cov(zs.T), cov, rtol=0.03, atol=0.01)


def test_range_only_linearisation_is_exact_at_the_point() -> None:
    """Noise-free range, linearised at the true target: y = Y x_t (the linear model holds)."""
    p = _at(18.0, 2.0)
    info = lc.information(RO, p, X_T, X_T)
    y = lc.information_vector(RO, p, [18.0], info, X_T)
    np.testing.assert_allclose(y, info.Y @ X_T, rtol=1e-12)
    assert np.linalg.matrix_rank(info.Y) == 1
    assert lc.sample_measurement(lc.SensorModel(range_max=10.0), p, X_T, np.random.default_rng(0)) is None


def test_one_time_fusion_equals_whitened_least_squares() -> None:
    """(6.23-6.24) against an independent GLS solve of the stacked measurements."""
    rng = np.random.default_rng(7)
    ps = [_at(rng.uniform(8, 30), rng.uniform(-3, 3)) for _ in range(4)]
    models = [RB, RB, lc.SensorModel(a0=0.0166, a1=10.8, a2=0.001, alpha=3.0), RO]
    rows, rhs, infos, vecs = [], [], [], []
    for m, p in zip(models, ps, strict=True):
        z = lc.sample_measurement(m, p, X_T, rng)
        info = lc.information(m, p, X_T, X_T)
        infos.append(info.Y)
        vecs.append(lc.information_vector(m, p, z, info, X_T))
        if m.kind == "range_bearing":
            w = np.linalg.inv(np.linalg.cholesky(lc.measurement_covariance(m, p, X_T)))
            rows.append(w)
            rhs.append(w @ z)
        else:  # linearised at X_T: h . x = z - |x0 - p| + h . x0
            d0 = float(np.linalg.norm(X_T - p))
            h = (X_T - p) / d0
            s = 1.0 / math.sqrt(m.f_r(d0))
            rows.append(s * h[None, :])
            rhs.append(np.array([s * (z[0] - d0 + h @ X_T)]))
    a, b = np.vstack(rows), np.concatenate(rhs)
    x_gls = np.linalg.lstsq(a, b, rcond=None)[0]
    p_gls = np.linalg.inv(a.T @ a)
    p_f, x_f = lc.fuse(infos, vecs)
    assert p_f is not None and x_f is not None
    np.testing.assert_allclose(p_f, p_gls, rtol=1e-10)
    np.testing.assert_allclose(x_f, x_gls, rtol=1e-10)
    assert lc.fuse([lc.information(RO, ps[0], X_T).Y], [np.zeros(2)]) == (None, None)  # one range: singular


def _fused_cost(models: list[lc.SensorModel], ps: np.ndarray, kind: str, x_lin: np.ndarray) -> float:
    p, _ = lc.fuse([lc.information(m, p_, X_T, x_lin).Y for m, p_ in zip(models, ps, strict=True)],
                   [np.zeros(2)] * len(models))
    assert p is not None
    return lc.cost(p, kind)  # type: ignore[arg-type]


@pytest.mark.parametrize("kind", ["det", "trace"])
@pytest.mark.parametrize("seed", range(3))
def test_gradient_control_is_minus_gain_times_the_cartesian_gradient(kind: str, seed: int) -> None:
    """(6.10) with (6.17-6.20) and (6.25-6.29) equals -Gamma grad_p J by finite differences."""
    rng = np.random.default_rng(seed)
    models = [RB, RO, lc.SensorModel(a0=0.0166, a1=10.8, a2=0.001, alpha=3.0)]
    ps = np.array([_at(rng.uniform(8, 30), a) for a in rng.uniform(-3, 3, 3)])
    x_lin = X_T + rng.normal(0, 1.0, 2)
    p_g, _ = lc.fuse([lc.information(m, p, X_T, x_lin).Y for m, p in zip(models, ps, strict=True)], [np.zeros(2)] * 3)
    assert p_g is not None
    gain = np.array([[3.0, 0.5], [0.5, 2.0]])
    for i, m in enumerate(models):
        info = lc.information(m, ps[i], X_T, x_lin)
        pr, pt = lc.sensitivities(p_g, info)
        u = lc.gradient_control(gain, info.r, info.theta, *lc.cost_gradient(p_g, pr, pt, kind))  # type: ignore[arg-type]
        grad = np.zeros(2)
        for k in range(2):
            e = np.zeros_like(ps)
            e[i, k] = 1e-5
            grad[k] = (_fused_cost(models, ps + e, kind, x_lin) - _fused_cost(models, ps - e, kind, x_lin)) / 2e-5
        np.testing.assert_allclose(u, -gain @ grad, rtol=1e-5, atol=1e-12)


@pytest.mark.parametrize("n", [3, 4, 5])
@pytest.mark.parametrize("kind", ["det", "trace"])
def test_sweet_spot_with_spread_bearings_is_stationary(n: int, kind: str) -> None:
    """n identical range-bearing sensors at r = a1 with sum exp(2j theta) = 0: zero gradient,
    and P is isotropic with the closed form 2 a0 alpha / (n (1 + alpha)) I."""
    ths = 0.3 + np.pi * np.arange(n) / n
    ps = np.array([_at(RB.a1, t) for t in ths])
    assert abs(np.exp(2j * ths).sum()) < 1e-12
    p_g, _ = lc.fuse([lc.information(RB, p, X_T).Y for p in ps], [np.zeros(2)] * n)
    assert p_g is not None
    np.testing.assert_allclose(p_g, 2 * RB.a0 * RB.alpha / (n * (1 + RB.alpha)) * np.eye(2), rtol=1e-12, atol=1e-15)
    for p in ps:
        info = lc.information(RB, p, X_T)
        pr, pt = lc.sensitivities(p_g, info)
        u = lc.gradient_control(1.0, info.r, info.theta, *lc.cost_gradient(p_g, pr, pt, kind))  # type: ignore[arg-type]
        assert np.linalg.norm(u) < 1e-12 * max(1.0, float(np.linalg.norm(info.dy_dr)))


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(3))
def test_gradient_flow_reaches_the_sweet_spot_from_random_starts(seed: int) -> None:
    """Centralized D-optimal gradient flow of four identical sensors (exact P about the true
    target): bearings spread to |sum exp(2j theta)| / 4 <= 0.1, ranges within 10 % of a1."""
    rng = np.random.default_rng(seed)
    ps = np.array([_at(rng.uniform(5, 35), a) for a in rng.uniform(-math.pi, math.pi, 4)])
    for _ in range(4000):
        p_g, _ = lc.fuse([lc.information(RB, p, X_T).Y for p in ps], [np.zeros(2)] * 4)
        assert p_g is not None
        u = []
        for p in ps:
            info = lc.information(RB, p, X_T)
            pr, pt = lc.sensitivities(p_g, info)
            u.append(lc.gradient_control(2000.0, info.r, info.theta, *lc.cost_gradient(p_g, pr, pt, "det")))
        ps = ps + 0.02 * np.array(u)
    d = ps - X_T
    th = np.arctan2(d[:, 1], d[:, 0])
    assert abs(np.exp(2j * th).sum()) / 4 <= 0.1
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), RB.a1, rtol=0.1)


def _riccati_rhs(n: int, q: np.ndarray, c: np.ndarray):  # type: ignore[no-untyped-def]
    def f(_t: float, v: np.ndarray) -> np.ndarray:
        p = v.reshape(2, 2)
        return (q - n * p @ c @ p).ravel()

    return f


def test_kalman_bucy_step_matches_scipy() -> None:
    """(6.33) integrated by KalmanBucy.step against solve_ivp, with a stiff information."""
    n, q = 3, np.diag([0.05, 0.02])
    c = np.array([[30.0, 4.0], [4.0, 12.0]])  # per-sample average information, sample_dt 0.01
    kb = lc.KalmanBucy(n, Q=q, sample_dt=0.01)
    p0 = np.diag([2.0, 1.0])
    s = lc.KalmanState(p0, np.zeros(2), np.zeros((2, 2)), np.zeros((2, 2)))
    for _ in range(20):
        s = kb.step(s, c, np.zeros(2), np.zeros((2, 2)), np.zeros((2, 2)), 0.05)
    ref = solve_ivp(_riccati_rhs(n, q, c / 0.01), (0.0, 1.0), p0.ravel(), rtol=1e-10, atol=1e-13, method="Radau")
    np.testing.assert_allclose(s.P, ref.y[:, -1].reshape(2, 2), rtol=1e-6)


def test_kalman_sensitivities_are_the_derivative_of_the_riccati_flow() -> None:
    """P^r and P^theta from (6.43-6.44) equal dP/dr, dP/dtheta of the flow with the geometry held."""
    n, q, dt = 3, np.diag([0.05, 0.05]), 0.02
    ps = [_at(14.0, 2.5), _at(26.0, -2.0), _at(22.0, -1.57)]
    kb = lc.KalmanBucy(n, Q=q, sample_dt=dt)

    def run(r_shift: float, th_shift: float) -> lc.KalmanState:
        infos = [lc.information(RB, p, X_T) for p in ps]
        r0, t0 = infos[0].r, infos[0].theta
        infos[0] = lc.information(RB, _at(r0 + r_shift, t0 + th_shift), X_T)
        c = np.mean([i.Y for i in infos], axis=0)
        p0 = np.linalg.inv(np.sum([i.Y for i in infos], axis=0))
        pr0, pt0 = lc.sensitivities(p0, infos[0])
        s = lc.KalmanState(p0, np.zeros(2), pr0, pt0)
        for _ in range(50):
            s = kb.step(s, c, np.zeros(2), infos[0].dy_dr, infos[0].dy_dtheta, dt)
        return s

    base, eps = run(0.0, 0.0), 1e-5
    np.testing.assert_allclose(base.Pr, (run(eps, 0).P - run(-eps, 0).P) / (2 * eps), rtol=1e-4, atol=1e-12)
    np.testing.assert_allclose(base.Ptheta, (run(0, eps).P - run(0, -eps).P) / (2 * eps), rtol=1e-4, atol=1e-12)


def test_kalman_bucy_matches_a_discrete_kalman_filter() -> None:
    """Measurements every dt with per-sample covariance R, target x' = u + w: the discrete
    Kalman filter (predict Q dt, update sum Y) and KalmanBucy (density R dt) agree to O(dt)."""
    q, u = np.diag([0.05, 0.05]), np.array([0.1, 0.1])
    ps = [_at(14.0, 2.5), _at(26.0, -2.0), _at(22.0, -1.57)]
    ys = [lc.information(RB, p, X_T).Y for p in ps]
    total = np.sum(ys, axis=0)
    rng = np.random.default_rng(11)
    for dt in (0.02, 0.005):
        kb = lc.KalmanBucy(3, Q=q, u_t=u, sample_dt=dt)
        x_t = X_T.copy()
        p_d = np.linalg.inv(total)
        x_d = X_T.copy()
        s = lc.KalmanState(p_d.copy(), x_d.copy(), np.zeros((2, 2)), np.zeros((2, 2)))
        err = []
        for _ in range(round(4.0 / dt)):
            x_t = x_t + u * dt + math.sqrt(dt) * rng.normal(0, math.sqrt(0.05), 2)
            zs = [lc.sample_measurement(RB, p, x_t, rng) for p in ps]
            yv = np.sum([y @ z for y, z in zip(ys, zs, strict=True)], axis=0)
            # discrete filter
            x_pred, p_pred = x_d + u * dt, p_d + q * dt
            p_d = np.linalg.inv(np.linalg.inv(p_pred) + total)
            x_d = p_d @ (np.linalg.inv(p_pred) @ x_pred + yv)
            s = kb.step(s, total / 3, yv / 3, np.zeros((2, 2)), np.zeros((2, 2)), dt)
            err.append(np.linalg.norm(s.x - x_d))
        np.testing.assert_allclose(s.P, p_d, rtol=0.1)
        assert np.mean(err) < 0.25 * math.sqrt(np.trace(p_d))


@pytest.mark.slow
@pytest.mark.parametrize("scheme", ["onetime", "kalman"])
def test_decentralized_network_recovers_the_central_p(scheme: str) -> None:
    """Static sensors (gain 0) on a complete graph: after the transient every P_i is within 5 %
    of the centralized P of the same scheme, and every estimate is close to the target."""
    sensors = [(88.73, 106.76), (89.05, 75.98), (99.94, 77.93)]
    run = lc.simulate_localization(sensors, [RB] * 3, [lc.TargetSpec((100, 100), (0.1, 0.1), ((0.05, 0), (0, 0.05)))],
                                   scheme=scheme, gain=0.0, dt=0.02, t_end=20.0, seed=2)  # type: ignore[arg-type]
    late = run.t > 5.0
    rel = (np.linalg.norm(run.P[late, 0] - run.P_central[late, 0][:, None], axis=(2, 3))
           / np.linalg.norm(run.P_central[late, 0], axis=(1, 2))[:, None])
    assert np.nanmax(rel) < 0.05
    err = np.linalg.norm(run.estimates[late, 0] - run.targets[late, 0][:, None], axis=2)
    bound = 4.0 * math.sqrt(float(np.max(np.trace(run.P_central[late, 0], axis1=1, axis2=2))))
    assert np.mean(err) < bound / 2 and np.max(err) < 2 * bound
    np.testing.assert_allclose(run.sensors[-1], sensors)  # gain 0: static


def test_two_targets_each_tracked() -> None:
    targets = [lc.TargetSpec((100, 100), (0.1, 0.0)), lc.TargetSpec((130, 100), (0.0, 0.1))]
    models = [lc.SensorModel(a0=0.1528), lc.SensorModel(a0=0.0166, a1=10.8, a2=0.001, alpha=3.0), RO]
    run = lc.simulate_localization([(70.7, 100.8), (100.0, 86.0), (86.0, 85.9)], models, targets, gain=50.0,
                                   dt=0.02, t_end=10.0, x_lin=(100.0, 100.0), seed=1)
    for j in range(2):
        err = np.linalg.norm(run.estimates[-50:, j] - run.targets[-50:, j][:, None], axis=2)
        assert np.all(np.isfinite(err)) and np.max(err) < 3.0


def test_blend_weights() -> None:
    np.testing.assert_allclose(lc.blend([[1.0, 0.0], [0.0, 1.0]]), [0.5, 0.5])
    np.testing.assert_allclose(lc.blend([[1.0, 0.0], [0.0, 1.0]], [0.25, 0.75]), [0.25, 0.75])
    with pytest.raises(CoreValueError, match="weights"):
        lc.blend([[1.0, 0.0], [0.0, 1.0]], [0.5, 0.6])


def test_bad_input_names_the_problem() -> None:
    with pytest.raises(CoreValueError, match="kind"):
        lc.SensorModel(kind="sonar")  # type: ignore[arg-type]
    with pytest.raises(CoreValueError, match="a0"):
        lc.SensorModel(a0=0.0)
    with pytest.raises(CoreValueError, match="kalman"):
        lc.Tracker(RB, 3, "kalman")
    with pytest.raises(CoreValueError, match="scheme"):
        lc.Tracker(RB, 3, "batch")  # type: ignore[arg-type]
    fu = lc.Fusion((lc.Tracker(RB, 3), lc.Tracker(RB, 3)))
    st = fu.init(_at(10.0, 0.0), [X_T, None])
    assert fu.message(st).shape == (20,)
    with pytest.raises(CoreValueError, match="messages"):
        fu.step(st, _at(10.0, 0.0), [X_T, None], np.zeros((2, 10)), 0.1)
    with pytest.raises(CoreValueError, match="measurements"):
        fu.step(st, _at(10.0, 0.0), [X_T], np.zeros((0, 20)), 0.1)
    with pytest.raises(CoreValueError, match="unstable"):
        lc.simulate_localization([(0, 0), (1, 0)], [RB, RB], [lc.TargetSpec((10, 0))], dt=0.1, kp=50.0, t_end=1.0)
    with pytest.raises(CoreValueError, match="Q"):
        lc.TargetSpec((0, 0), (0, 0), ((1.0, 0.0), (0.0, -1.0)))
    with pytest.raises(CoreValueError, match="r = 0"):
        lc.information(RB, X_T, X_T)


def test_speed_limit_holds() -> None:
    sensors = [(88.73, 106.76), (89.05, 75.98), (99.94, 77.93)]
    run = lc.simulate_localization(sensors, [RB] * 3, [lc.TargetSpec((100, 100))], scheme="kalman", gain=4e5,
                                   dt=0.1, t_end=5.0, gamma=2.0, kp=2.0, ki=2.0, max_speed=1.0, seed=0)
    steps = np.linalg.norm(np.diff(run.sensors, axis=0), axis=2)
    assert steps.max() <= 0.1 + 1e-12 and steps.max() > 0.09  # at the limit while P_i is large
    with pytest.raises(CoreValueError, match="max_speed"):
        lc.simulate_localization(sensors, [RB] * 3, [lc.TargetSpec((100, 100))], max_speed=0.0, t_end=0.1)
