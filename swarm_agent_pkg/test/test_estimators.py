"""P and PI consensus estimators against independent computations.

References used here never call the estimator code: scipy ``solve_ivp`` on the thesis's
matrix form (2.10, 2.21), closed-form steady states, and the Theorem 1 bound.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from swarm_agent_pkg.core.estimators import ConsensusEstimator, delay_scale, exact_factors, simulate_network
from swarm_common.validate import CoreValueError

# the thesis's two PI gain sets: simulation (Ch. 5.5, six neighbours) and e-puck (Ch. 5.7, seven)
STIFF = {"a0": 20.0, "b0": 0.2, "gamma": 6.0, "n": 7}
EPUCK = {"a0": 0.23, "b0": 0.03, "gamma": 0.02, "n": 8}
RATES = [2.5, 5.0, 10.0, 20.0, 50.0]


def complete(n: int) -> np.ndarray:
    return np.ones((n, n)) - np.eye(n)


def ring(n: int, hops: int = 1) -> np.ndarray:
    a = np.zeros((n, n))
    for i in range(n):
        for k in range(1, hops + 1):
            a[i, (i + k) % n] = a[(i + k) % n, i] = 1.0
    return a


def lap(a: np.ndarray) -> np.ndarray:
    # written out again on purpose: the reference must not share code with the module
    return np.diag(a.sum(axis=1)) - a


def pi_reference(a: np.ndarray, a0: float, b0: float, g: float, r, t_end: float, v0, w0):
    """Continuous-time PI estimator (2.21) integrated by scipy; r is a function of t."""
    n, d = v0.shape
    lp, li = lap(a0 * a), lap(b0 * a)

    def rhs(t, z):
        v, w = z[: n * d].reshape(n, d), z[n * d :].reshape(n, d)
        return np.concatenate([(-g * v - lp @ v + li @ w + g * r(t)).ravel(), (-li @ v).ravel()])

    z0 = np.concatenate([v0.ravel(), w0.ravel()])
    sol = solve_ivp(rhs, (0.0, t_end), z0, method="LSODA", rtol=1e-10, atol=1e-12, dense_output=True)
    assert sol.success
    return lambda t: sol.sol(t)[: n * d].T.reshape(-1, n, d)


def pi_slowest_rate(a: np.ndarray, a0: float, b0: float, g: float) -> float:
    n = a.shape[0]
    lp, li = lap(a0 * a), lap(b0 * a)
    m = np.block([[-g * np.eye(n) - lp, li], [-li, np.zeros((n, n))]])
    ev = np.linalg.eigvals(m)
    ev = ev[np.abs(ev) > 1e-9]  # the conserved mean(w) mode
    assert np.all(ev.real < 0), "the continuous PI system itself must be stable"
    return float(np.min(-ev.real))


@pytest.mark.slow
@pytest.mark.parametrize("rate", RATES)
@pytest.mark.parametrize("gains", [STIFF, EPUCK], ids=["stiff", "epuck"])
@pytest.mark.parametrize("graph", ["complete", "ring2"])
def test_pi_matches_continuous_time_after_transient(rate, gains, graph):
    n = gains["n"]
    a = complete(n) if graph == "complete" else ring(n, hops=2)
    rng = np.random.default_rng(7)
    r_const = rng.normal(scale=2.0, size=(n, 3))
    v0, w0 = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    slow = pi_slowest_rate(a, gains["a0"], gains["b0"], gains["gamma"])
    t_end = 8.0 / slow
    ref = pi_reference(a, gains["a0"], gains["b0"], gains["gamma"], lambda t: r_const, t_end, v0, w0)
    est = ConsensusEstimator("PI", gains["gamma"], 3)
    run = simulate_network(
        est, n=n, inputs=lambda t: r_const, a_weights=lambda t: gains["a0"] * a,
        b_weights=lambda t: gains["b0"] * a, dt=1.0 / rate, t_end=t_end, v0=v0, w0=w0,
    )
    yc = ref(run.t)
    scale = np.abs(r_const).max()
    err = np.abs(run.y - yc).max(axis=(1, 2)) / scale
    after = run.t >= 5.0 / slow  # the slowest continuous mode has decayed below 1 %
    assert err[after].max() <= 0.01
    # stable: bounded throughout and settled at the end
    assert np.abs(run.y).max() <= 10.0 * max(scale, np.abs(v0).max())
    assert np.abs(run.y[-1] - r_const.mean(axis=0)).max() / scale <= 1e-3


@pytest.mark.slow
@pytest.mark.parametrize("rate", [2.5, 10.0, 50.0])
def test_pi_tracks_slow_input_like_continuous_time(rate):
    g = EPUCK
    n, a = g["n"], complete(g["n"])
    rng = np.random.default_rng(3)
    base, amp = rng.normal(size=(n, 2)), rng.normal(size=(n, 2))
    omega = 2 * np.pi / 600.0

    def r(t):
        return base + amp * np.sin(omega * t)

    t_end = 1500.0
    ref = pi_reference(a, g["a0"], g["b0"], g["gamma"], r, t_end, r(0.0), np.zeros((n, 2)))
    run = simulate_network(
        ConsensusEstimator("PI", g["gamma"], 2), n=n, inputs=r, a_weights=lambda t: g["a0"] * a,
        b_weights=lambda t: g["b0"] * a, dt=1.0 / rate, t_end=t_end,
    )
    err = np.abs(run.y - ref(run.t)).max(axis=(1, 2)) / (np.abs(base).max() + np.abs(amp).max())
    assert err[run.t > 300.0].max() <= 0.01


@pytest.mark.parametrize("gains", [STIFF, EPUCK], ids=["stiff", "epuck"])
def test_pi_zero_steady_state_error_from_arbitrary_initial_state(gains):
    n = gains["n"]
    a = complete(n)
    rng = np.random.default_rng(11)
    r = rng.uniform(-5, 5, size=(n, 5))
    run = simulate_network(
        ConsensusEstimator("PI", gains["gamma"], 5), n=n, inputs=lambda t: r,
        a_weights=lambda t: gains["a0"] * a, b_weights=lambda t: gains["b0"] * a, dt=0.4,
        t_end=30.0 / pi_slowest_rate(a, gains["a0"], gains["b0"], gains["gamma"]),
        v0=rng.uniform(-50, 50, size=(n, 5)), w0=rng.uniform(-50, 50, size=(n, 5)),
    )
    true = r.mean(axis=0)
    rel = np.abs(run.y[-1] - true).max() / np.abs(true).max()
    assert rel <= 1e-6


def leave_at(n: int, who: int, t_leave: float):
    return lambda t: np.array([not (i == who and t >= t_leave) for i in range(n)])


def test_pi_recovers_exactly_after_an_agent_leaves():
    g = STIFF
    n, a = g["n"], complete(g["n"])
    rng = np.random.default_rng(5)
    r = rng.uniform(-3, 3, size=(n, 2))
    run = simulate_network(
        ConsensusEstimator("PI", g["gamma"], 2), n=n, inputs=lambda t: r,
        a_weights=lambda t: g["a0"] * a, b_weights=lambda t: g["b0"] * a, dt=0.05, t_end=600.0,
        active=leave_at(n, 0, 200.0),
    )
    new_avg = r[1:].mean(axis=0)
    err_before = np.abs(run.y[np.searchsorted(run.t, 199.9), 1:] - r.mean(axis=0)).max()
    assert err_before <= 1e-3  # converged to the old average
    final = run.y[-1, 1:]
    assert np.isnan(run.y[-1, 0]).all()
    assert np.abs(final - new_avg).max() / np.abs(new_avg).max() <= 1e-6


def test_p_gamma0_keeps_offset_after_an_agent_leaves():
    """Fig 5.2: sum(w) is conserved, so the leaver's w becomes a permanent offset."""
    n, a0 = 7, 20.0
    a = complete(n)
    rng = np.random.default_rng(2)
    r = rng.uniform(-3, 3, size=(n, 2))
    est = ConsensusEstimator("P", 0.0, 2)
    dt, t_leave = 0.02, 25.0
    run = simulate_network(est, n=n, inputs=lambda t: r, a_weights=lambda t: a0 * a, dt=dt,
                           t_end=60.0, active=leave_at(n, 0, t_leave))
    before = run.y[np.searchsorted(run.t, t_leave - dt)]
    assert np.abs(before - r.mean(axis=0)).max() <= 1e-9  # zero error while w(0) = 0 holds
    # closed form: w_0 at the time it left = x_0 - r_0 = mean(r) - r_0 (consensus reached)
    w_left = r.mean(axis=0) - r[0]
    expected = r[1:].mean(axis=0) - w_left / (n - 1)
    final = run.y[-1, 1:]
    assert np.abs(final - expected).max() <= 1e-8
    offset = np.abs(final - r[1:].mean(axis=0)).max()
    assert offset >= 0.05 * np.abs(r).max()  # a clear, persistent error


def p_steady_state(a: np.ndarray, a0: float, g: float, r: np.ndarray) -> np.ndarray:
    """Continuous P estimator fixed point: x = g (g I + L)^-1 r."""
    n = a.shape[0]
    return g * np.linalg.solve(g * np.eye(n) + lap(a0 * a), r)


def test_p_forgetting_recovers_with_predicted_small_error():
    """Fig 5.3: gamma > 0 forgets the leaver; steady error = closed form, <= gamma/(gamma+eps)."""
    n, a0, g = 7, 2.0, 0.3
    a = ring(n) + np.roll(ring(n), 1, axis=0) * 0  # ring of 7
    rng = np.random.default_rng(9)
    r = rng.uniform(-3, 3, size=(n, 2))
    est = ConsensusEstimator("P", g, 2)
    run = simulate_network(est, n=n, inputs=lambda t: r, a_weights=lambda t: a0 * a, dt=0.02,
                           t_end=120.0, active=leave_at(n, 0, 25.0))
    # the cap must be inactive here so the closed form applies exactly
    assert run.limited_edges.max() == 0
    sub = a[1:, 1:]
    expected = p_steady_state(sub, a0, g, r[1:])
    final = run.y[-1, 1:]
    assert np.abs(final - expected).max() <= 1e-6
    # Theorem 1 / thesis bound on the steady error: |e| <= gamma / (gamma + eps) |Pi r|
    eps = np.sort(np.linalg.eigvalsh(lap(a0 * sub)))[1]
    e = final - r[1:].mean(axis=0)
    pr = r[1:] - r[1:].mean(axis=0)
    for c in range(2):
        assert np.linalg.norm(e[:, c]) <= g / (g + eps) * np.linalg.norm(pr[:, c]) + 1e-12
    # small, but not zero (that is the price of forgetting)
    assert 1e-3 < np.abs(e).max() < 0.5 * np.abs(pr).max()


def test_p_tracks_slowly_varying_input_within_theorem1_bound():
    n, a0, g = 6, 5.0, 0.5
    a = complete(n)
    rng = np.random.default_rng(4)
    base, amp = rng.normal(size=(n, 1)), rng.normal(size=(n, 1))
    om = 0.2

    def r(t):
        return base + amp * np.sin(om * t)

    run = simulate_network(ConsensusEstimator("P", g, 1), n=n, inputs=r, a_weights=lambda t: a0 * a,
                           dt=0.005, t_end=60.0)
    eps = np.sort(np.linalg.eigvalsh(lap(a0 * a)))[1]
    ts = np.linspace(0, 60, 6001)
    mu = max(np.linalg.norm(g * r(t)[:, 0] + amp[:, 0] * om * np.cos(om * t)) for t in ts)
    bound = mu / (g + eps)
    late = run.t > 30.0
    e = run.y[late, :, 0] - run.r[late, :, 0].mean(axis=1, keepdims=True)
    worst = np.linalg.norm(e, axis=1).max()
    assert worst <= bound
    assert worst >= 1e-3 * bound  # the bound is not vacuous for this test


def test_pi_converges_after_switching_topology():
    """Neighbours appear and disappear (two graphs alternate every 3 s), then the graph settles.

    With a switching L_I the integral states cannot settle (each graph needs its own w), so
    the claim is: bounded while switching, exact average once the graph is fixed again.
    """
    g = {"a0": 1.0, "b0": 0.5, "gamma": 0.2}
    n = 6
    g1, g2 = ring(n), complete(n)
    rng = np.random.default_rng(1)
    r = rng.uniform(-1, 1, size=(n, 2))

    def graph(t):
        return g1 if (t < 300.0 and int(t / 3.0) % 2 == 0) else g2

    a1, a2, b1, b2 = g["a0"] * g1, g["a0"] * g2, g["b0"] * g1, g["b0"] * g2
    run = simulate_network(ConsensusEstimator("PI", g["gamma"], 2), n=n, inputs=lambda t: r,
                           a_weights=lambda t: a1 if graph(t) is g1 else a2,
                           b_weights=lambda t: b1 if graph(t) is g1 else b2, dt=0.1, t_end=600.0)
    assert np.abs(run.y).max() <= 2.0 * np.abs(r).max()
    assert np.abs(run.y[-1] - r.mean(axis=0)).max() <= 1e-6


@st.composite
def balanced_graph(draw):
    n = draw(st.integers(2, 9))
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    mask = np.triu(rng.random((n, n)) < draw(st.floats(0.2, 1.0)), 1)
    w = np.triu(rng.uniform(0.0, draw(st.floats(0.01, 100.0)), (n, n)), 1) * mask
    w = w + w.T
    return n, w, rng


@settings(max_examples=60, deadline=None)
@given(balanced_graph(), st.sampled_from(["P", "PI"]), st.floats(0.0, 5.0), st.floats(0.01, 1.0))
def test_network_averages_evolve_exactly_on_balanced_graphs(graph, kind, gamma, dt):
    n, w, rng = graph
    if kind == "PI":
        gamma = max(gamma, 1e-3)
    d = 2
    r = rng.normal(size=(n, d))
    w0, v0 = rng.normal(size=(n, d)), rng.normal(size=(n, d))
    steps = 5
    run = simulate_network(ConsensusEstimator(kind, gamma, d), n=n, inputs=lambda t: r,
                           a_weights=lambda t: w, b_weights=lambda t: 0.3 * w, dt=dt,
                           t_end=steps * dt, w0=w0, v0=v0)
    decay = np.exp(-gamma * dt * np.arange(steps + 1))[:, None]
    mean_r = r.mean(axis=0)[None, :]
    if kind == "P":
        # mean(x) - mean(r) = mean(w) = mean(w0) exp(-gamma t)
        expected = mean_r + decay * w0.mean(axis=0)[None, :]
    else:
        # mean(v) relaxes to mean(r) exactly like the continuous mean dynamics
        expected = mean_r + decay * (v0.mean(axis=0) - r.mean(axis=0))[None, :]
    assert np.allclose(run.y.mean(axis=1), expected, atol=1e-9 * (1 + np.abs(w).max()))


def test_exact_factors():
    decay, h = exact_factors(0.5, 0.4)
    assert decay == pytest.approx(np.exp(-0.2))
    assert h == pytest.approx((1 - np.exp(-0.2)) / 0.5)
    assert exact_factors(0.0, 0.4) == (1.0, 0.4)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"kind": "PI", "gamma": 0.0, "dim": 2}, "gamma: expected a finite value > 0"),
        ({"kind": "P", "gamma": -1.0, "dim": 2}, "gamma: expected a finite value >= 0"),
        ({"kind": "PID", "gamma": 1.0, "dim": 2}, "kind"),
        ({"kind": "P", "gamma": 1.0, "dim": 0}, "dim"),
    ],
)
def test_bad_configuration_is_rejected(kwargs, match):
    with pytest.raises(CoreValueError, match=match):
        ConsensusEstimator(**kwargs)


def test_bad_step_arguments_name_the_argument():
    est = ConsensusEstimator("PI", 1.0, 2)
    s = est.init(np.zeros(2))
    msgs = np.zeros((2, 4))
    with pytest.raises(CoreValueError, match=r"r: expected shape \(2\), got \(3,\)"):
        est.step(s, np.zeros(3), msgs, [1, 1], 0.1, b=[1, 1])
    with pytest.raises(CoreValueError, match=r"neighbor_messages: expected shape \(2, 4\), got \(2, 3\)"):
        est.step(s, np.zeros(2), np.zeros((2, 3)), [1, 1], 0.1, b=[1, 1])
    with pytest.raises(CoreValueError, match="a: expected weights >= 0"):
        est.step(s, np.zeros(2), msgs, [1, -1], 0.1, b=[1, 1])
    with pytest.raises(CoreValueError, match="b: the PI estimator needs"):
        est.step(s, np.zeros(2), msgs, [1, 1], 0.1)
    with pytest.raises(CoreValueError, match="dt: expected a finite value > 0"):
        est.step(s, np.zeros(2), msgs, [1, 1], 0.0, b=[1, 1])
    with pytest.raises(CoreValueError, match="r: expected finite values"):
        est.step(s, np.array([np.nan, 0.0]), msgs, [1, 1], 0.1, b=[1, 1])


def test_asymmetric_weights_are_rejected():
    a = complete(3)
    a[0, 1] = 2.0
    with pytest.raises(CoreValueError, match=r"a_weights\(t\): expected a symmetric matrix"):
        simulate_network(ConsensusEstimator("P", 0.1, 1), n=3, inputs=lambda t: np.zeros((3, 1)),
                         a_weights=lambda t: a, dt=0.1, t_end=1.0)


def test_isolated_agent_keeps_its_own_input_estimate():
    est = ConsensusEstimator("PI", 0.5, 2)
    s = est.init(np.zeros(2))
    r = np.array([1.0, -2.0])
    for _ in range(200):
        s = est.step(s, r, np.zeros((0, 4)), [], 0.1, b=[])
    assert np.allclose(est.output(s, r), r, atol=1e-4)


def step_matrix(kind: str, gamma: float, a: np.ndarray, b: np.ndarray, dt: float) -> np.ndarray:
    """The linear map of one synchronous network step (zero input), built column by column."""
    n = a.shape[0]
    est = ConsensusEstimator(kind, gamma, 1)
    size = n if kind == "P" else 2 * n
    cols = []
    for k in range(size):
        e = np.zeros(size)
        e[k] = 1.0
        w0 = e[:n, None] if kind == "P" else e[n:, None]
        v0 = None if kind == "P" else e[:n, None]
        run = simulate_network(est, n=n, inputs=lambda t: np.zeros((n, 1)), a_weights=lambda t: a,
                               b_weights=lambda t: b, dt=dt, t_end=dt, w0=w0, v0=v0)
        if kind == "P":
            cols.append(run.y[1, :, 0])  # x = w with zero input
        else:
            new = agents_step(est, w0, v0, np.zeros((n, 1)), a, b, dt)
            cols.append(np.concatenate([[s.v[0] for s in new], [s.w[0] for s in new]]))
    return np.array(cols).T


def agents_step(est, w0, v0, r, a, b, dt):
    """One synchronous round done agent by agent with ConsensusEstimator.step (packet view)."""
    n = a.shape[0]
    states = [est.init(r[i], w0=w0[i], v0=None if v0 is None else v0[i]) for i in range(n)]
    msgs = np.array([est.message(s, r[i]) for i, s in enumerate(states)])
    link = (a != 0) | (b != 0)
    deg = link.sum(axis=1)
    new = []
    for i in range(n):
        nb = np.nonzero(link[i])[0]
        new.append(est.step(states[i], r[i], msgs[nb], a[i, nb], dt, b=b[i, nb] if est.kind == "PI" else None,
                            degree=int(deg[i]), neighbor_degrees=deg[nb].astype(float)))
    return new


@settings(max_examples=60, deadline=None)
@given(balanced_graph(), st.sampled_from(["P", "PI"]), st.floats(0.0, 10.0), st.floats(0.01, 1.0))
def test_per_agent_step_equals_network_step(graph, kind, gamma, dt):
    n, w, rng = graph
    gamma = max(gamma, 1e-3) if kind == "PI" else gamma
    est = ConsensusEstimator(kind, gamma, 3)
    r = rng.normal(size=(n, 3))
    w0, v0 = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    b = 0.4 * w
    new = agents_step(est, w0, v0 if kind == "PI" else None, r, w, b, dt)
    run = simulate_network(est, n=n, inputs=lambda t: r, a_weights=lambda t: w, b_weights=lambda t: b,
                           dt=dt, t_end=dt, w0=w0, v0=v0)
    per_agent = np.array([est.output(s, r[i]) for i, s in enumerate(new)])
    assert np.allclose(per_agent, run.y[1], atol=1e-12, rtol=1e-12)


@pytest.mark.parametrize("kind", ["P", "PI"])
def test_network_run_follows_weights_that_change_every_step(kind):
    """A new weight array every step, its entries switching among three graphs (one with a
    missing edge): each step of the network run uses that step's weights, as the agent-by-agent
    rounds do (the network run rebuilds its edge gains by value, not by the array's identity)."""
    rng = np.random.default_rng(21)
    n, dt, steps = 5, 0.1, 15
    graphs = []
    for k in range(3):
        w = np.triu(rng.uniform(0.2, 2.0, (n, n)), 1)
        if k == 1:
            w[0, 1] = w[2, 4] = 0.0
        graphs.append(w + w.T)
    seq = [graphs[k] for k in rng.integers(0, 3, steps)]
    est = ConsensusEstimator(kind, 0.5, 2)
    r = rng.normal(size=(n, 2))
    w, v = rng.normal(size=(n, 2)), rng.normal(size=(n, 2))
    run = simulate_network(est, n=n, inputs=lambda t: r, a_weights=lambda t: seq[round(t / dt)].copy(),
                           b_weights=lambda t: 0.4 * seq[round(t / dt)], dt=dt, t_end=steps * dt, w0=w, v0=v)
    for k in range(steps):
        new = agents_step(est, w, v if kind == "PI" else None, r, seq[k], 0.4 * seq[k], dt)
        w = np.array([s.w for s in new])
        if kind == "PI":
            v = np.array([s.v for s in new])
        y = np.array([est.output(s, r[i]) for i, s in enumerate(new)])
        np.testing.assert_allclose(run.y[k + 1], y, rtol=1e-12, atol=1e-12, err_msg=f"step {k}")


@settings(max_examples=80, deadline=None)
@given(balanced_graph(), st.sampled_from(["P", "PI"]), st.floats(0.0, 10.0), st.sampled_from(RATES),
       st.floats(0.0, 0.7))
def test_discrete_update_is_stable_for_any_gains_and_rate(graph, kind, gamma, rate, b_ratio):
    """Any weights, gamma and rate; PI with b = rho a, rho <= 0.7 (the documented condition)."""
    _, w, _ = graph
    gamma = max(gamma, 1e-3) if kind == "PI" else gamma
    m = step_matrix(kind, gamma, w, b_ratio * w, 1.0 / rate)
    ev = np.abs(np.linalg.eigvals(m))
    # the conserved modes (mean of w, consensus of P with gamma = 0) sit at exactly 1
    assert ev.max() <= 1.0 + 1e-9


# ------------------------------------------------------------------ delay
def delayed_consensus_growth(a: float, lap: np.ndarray, tau: float, t_end: float = 40.0) -> float:
    """|disagreement| at t_end over at t = tau for x' = -a L x(t - tau), integrated here with
    Euler steps of tau / 200 and a history buffer (an independent check of Theorem 10)."""
    h = tau / 200.0
    lag = 200
    n = lap.shape[0]
    x0 = np.linspace(-1.0, 1.0, n)
    hist = [x0.copy() for _ in range(lag + 1)]
    for _ in range(round(t_end / h)):
        x = hist[-1] - h * a * (lap @ hist[-1 - lag])
        hist.append(x)
        del hist[0]
    dis = hist[-1] - hist[-1].mean()
    return float(np.linalg.norm(dis) / np.linalg.norm(x0 - x0.mean()))


def test_delay_scale_keeps_delayed_consensus_inside_its_stability_region() -> None:
    k8 = np.ones((8, 8)) - np.eye(8)
    lap = np.diag(k8.sum(1)) - k8  # lambda_max = 8
    tau = 0.3
    # Theorem 10's boundary, seen in the integration: a lambda_max tau just below pi / 2 decays,
    # just above grows
    assert delayed_consensus_growth(0.9 * math.pi / (2 * 8 * tau), lap, tau) < 0.5
    assert delayed_consensus_growth(1.1 * math.pi / (2 * 8 * tau), lap, tau) > 2.0
    # the demo's a0 = 1 at 300 ms is outside; the scale brings it in, with the pair bound 14 and
    # with the exact 8 (Das's bound on a complete graph); at no margin up to the boundary, at the
    # default 45 degrees to half of it (the disagreement then decays faster still)
    assert delayed_consensus_growth(1.0, lap, tau) > 2.0
    for bound in (14.0, 8.0):
        s = delay_scale(1.0, bound, tau, phase_margin=0.0)
        assert s * bound * tau <= math.pi / 2 and s > (math.pi / (2 * bound * tau)) / 1.25
        assert delayed_consensus_growth(s, lap, tau) < 0.5
        half = delay_scale(1.0, bound, tau)
        assert half * bound * tau <= math.pi / 4 and half > (math.pi / (4 * bound * tau)) / 1.25
        assert delayed_consensus_growth(half, lap, tau) < delayed_consensus_growth(s, lap, tau)
    with pytest.raises(CoreValueError, match="phase_margin"):
        delay_scale(1.0, 8.0, tau, phase_margin=math.pi / 2)
    # no delay, or a short one, leaves the gains alone; the factor is a power of 1 / 1.25
    assert delay_scale(1.0, 14.0, 0.0) == 1.0 and delay_scale(1.0, 14.0, 0.005) == 1.0
    assert math.log(delay_scale(1.0, 14.0, 0.7)) / math.log(1.25) == pytest.approx(
        round(math.log(delay_scale(1.0, 14.0, 0.7)) / math.log(1.25)))
