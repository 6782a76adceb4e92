"""core/targets.py: target motion (Euler-Maruyama) and the sensor readings against the localization core."""

from __future__ import annotations

import math

import numpy as np
import pytest

from swarm_agent_pkg.core.localization import SensorModel, measurement_covariance, sample_measurement
from swarm_common.validate import CoreValueError
from swarm_sim_pkg.core.targets import (
    Target,
    TargetMotion,
    implied_position,
    noise_factor,
    reading,
    sensor_position,
)


@pytest.mark.parametrize("q", [[[0.05, 0.0], [0.0, 0.05]], [[2.0, 0.5], [0.5, 1.0]], [[1.0, 1.0], [1.0, 1.0]],
                               [[0.0, 0.0], [0.0, 0.0]], [[0.0, 0.0], [0.0, 3.0]]])
def test_noise_factor_reproduces_q_also_when_singular(q):
    f = noise_factor(q)
    np.testing.assert_allclose(f @ f.T, q, atol=1e-12)


@pytest.mark.parametrize("q, what", [([[1.0, 0.2], [0.0, 1.0]], "symmetric"), ([[1.0, 2.0], [2.0, 1.0]],
                                                                                  "semi-definite"),
                                     ([[-1.0, 0.0], [0.0, 1.0]], "semi-definite"), ([1.0, 2.0], "shape")])
def test_noise_factor_rejects_bad_q(q, what):
    with pytest.raises(CoreValueError, match=what):
        noise_factor(q)


def test_target_validation():
    with pytest.raises(CoreValueError, match="id"):
        Target(id=-1, start=(0.0, 0.0))
    with pytest.raises(CoreValueError, match="start"):
        Target(id=0, start=(math.nan, 0.0))
    with pytest.raises(CoreValueError, match="distinct"):
        TargetMotion([Target(id=3, start=(0.0, 0.0)), Target(id=3, start=(1.0, 0.0))])
    assert Target(id=1, start=(0.0, 0.0), q=((1.0, 0.25), (0.25, 2.0))).q_upper == (1.0, 0.25, 2.0)


def test_motion_is_exact_without_noise_and_draws_nothing():
    m = TargetMotion([Target(id=7, start=(1.0, 2.0), velocity=(0.1, -0.05))])
    rng = np.random.default_rng(0)
    x = m.initial()
    for _ in range(500):
        x = m.step(x, 0.02, rng)
    np.testing.assert_allclose(x, [[2.0, 1.5]], atol=1e-12)
    assert rng.standard_normal() == np.random.default_rng(0).standard_normal()  # the generator was not used


def test_motion_increments_have_mean_u_dt_and_covariance_q_dt():
    q = ((0.05, 0.02), (0.02, 0.03))
    m = TargetMotion([Target(id=0, start=(0.0, 0.0), velocity=(0.1, 0.2), q=q),
                      Target(id=1, start=(5.0, 5.0))])
    rng = np.random.default_rng(3)
    dt, steps = 0.05, 20000
    xs = np.empty((steps + 1, 2, 2))
    xs[0] = m.initial()
    for k in range(steps):
        xs[k + 1] = m.step(xs[k], dt, rng)
    d = np.diff(xs[:, 0], axis=0)
    se = np.sqrt(np.diag(q) * dt / steps)
    assert np.all(np.abs(d.mean(axis=0) - np.array([0.1, 0.2]) * dt) < 4 * se)
    np.testing.assert_allclose(np.cov(d.T) / dt, q, rtol=0.06, atol=0.002)
    np.testing.assert_allclose(xs[-1, 1], [5.0, 5.0])  # the noise-free target stays put
    # reproducible from the seed
    rng2 = np.random.default_rng(3)
    x2 = m.initial()
    for _ in range(steps):
        x2 = m.step(x2, dt, rng2)
    np.testing.assert_array_equal(x2, xs[-1])


def test_sensor_position_is_offset_along_the_heading():
    np.testing.assert_allclose(sensor_position([1.0, 2.0, math.pi / 2], 0.035), [1.0, 2.035], atol=1e-15)
    np.testing.assert_allclose(sensor_position([1.0, 2.0, 0.3], 0.0), [1.0, 2.0])


@pytest.mark.parametrize("heading", [0.0, 2.5, -2.0])
def test_range_bearing_readings_imply_the_models_distribution(heading):
    model = SensorModel("range_bearing", a0=0.002, a1=0.3, a2=0.05, alpha=4.0)
    p, xt = np.array([0.2, -0.1]), np.array([0.7, 0.4])
    rng = np.random.default_rng(11)
    n = 20000
    z = np.empty((n, 2))
    for k in range(n):
        r, b = reading(model, p, heading, xt, rng)
        assert r >= 0 and -math.pi <= b < math.pi
        z[k] = implied_position(p, heading, r, b)
    cov = measurement_covariance(model, p, xt)
    se = np.sqrt(np.diag(cov) / n)
    assert np.all(np.abs(z.mean(axis=0) - xt) < 4 * se)
    np.testing.assert_allclose(np.cov(z.T), cov, rtol=0.05, atol=0.03 * float(np.abs(cov).max()))


def test_range_only_readings_and_range_max():
    model = SensorModel("range_only", a0=0.001, a1=0.5, a2=0.1, range_max=1.0)
    rng = np.random.default_rng(5)
    p, xt = np.zeros(2), np.array([0.6, 0.0])
    rs = []
    for _ in range(20000):
        r, b = reading(model, p, 1.0, xt, rng)
        assert math.isnan(b)
        rs.append(r)
    f = model.f_r(0.6)
    assert abs(np.mean(rs) - 0.6) < 4 * math.sqrt(f / len(rs))
    assert np.var(rs) == pytest.approx(f, rel=0.05)
    assert reading(model, p, 0.0, [1.2, 0.0], rng) is None
    assert reading(model, p, 0.0, [1.0, 0.0], rng) is not None  # range_max itself is seen


def test_a_range_only_reading_never_goes_below_zero():
    """Next to the target (true range 5 mm, std about 32 mm) a good part of the Gaussian samples
    fall below 0: they are reported as 0, the others as drawn (the same stream without clipping)."""
    model = SensorModel("range_only", a0=0.001, a1=0.5, a2=0.0)
    xt = np.array([0.005, 0.0])
    got = np.array([reading(model, np.zeros(2), 0.0, xt, np.random.default_rng(s))[0] for s in range(2000)])
    raw = np.array([sample_measurement(model, np.zeros(2), xt, np.random.default_rng(s))[0] for s in range(2000)])
    assert (raw < 0).mean() > 0.3
    np.testing.assert_array_equal(got, np.maximum(raw, 0.0))
