"""e-puck model and point model against closed forms and independent computations."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarm_common.validate import CoreValueError
from swarm_sim_pkg.core.epuck import (
    EpuckModel,
    PointModel,
    arc_step,
    quantize_step_rate,
    unwrap_counter,
    wrap_counter,
)

R = 0.0205
B = 0.053
L = 2 * math.pi * R / 1000  # nominal travel per step
EXACT = EpuckModel(wheel_radius_std=0.0, axle_std=0.0, slip_std=0.0)


def circle_pose(p0, d_left, d_right, axle):
    """Closed-form end pose of a constant-curvature arc from the centre of its circle."""
    x0, y0, th0 = p0
    dth = (d_right - d_left) / axle
    if abs(dth) < 1e-15:
        ds = 0.5 * (d_left + d_right)
        return np.array([x0 + ds * math.cos(th0), y0 + ds * math.sin(th0), th0])
    radius = 0.5 * axle * (d_left + d_right) / (d_right - d_left)
    cx, cy = x0 - radius * math.sin(th0), y0 + radius * math.cos(th0)
    th = th0 + dth
    return np.array([cx + radius * math.sin(th), cy - radius * math.cos(th), th])


def run(model, state, cmd, dt, steps, rng=None):
    for _ in range(steps):
        state = model.step(state, cmd, dt, rng)
    return state


# -- quantization ----------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("cmd", "want", "table"),
    [
        (800, 10000 / 12, 833),
        (700, 10000 / 14, 714),
        (600, 10000 / 16, 625),
        (1000, 1000.0, 1000),
        (-800, -10000 / 12, -833),
        (1, 1.0, 1),
        (0.5, 0.0, 0),
        (0, 0.0, 0),
    ],
)
def test_quantization_table_from_epuck_md(cmd, want, table):
    got = float(quantize_step_rate(cmd))
    assert got == pytest.approx(want, rel=1e-12)
    assert int(got) == table


@given(st.floats(min_value=1.0, max_value=1000.0), st.sampled_from([-1.0, 1.0]))
def test_quantized_rate_is_a_whole_tick_period_never_slower(rate, sign):
    q = float(quantize_step_rate(sign * rate))
    assert math.copysign(1.0, q) == sign
    period = 10000 / abs(q)
    assert period == pytest.approx(round(period), abs=1e-9)
    # one tick coarser at most: rate <= |q| <= rate / (1 - rate / 10000)
    assert rate <= abs(q) * (1 + 1e-12)
    assert abs(q) <= rate / (1 - rate / 10000) * (1 + 1e-12)


def test_executed_rates_round_then_quantize_and_zero_below_threshold():
    # 0.1 m/s -> 776.36 steps/s -> 776 -> floor(12.89) = 12 ticks -> 833.3 steps/s
    rates = EXACT.executed_step_rates([[0.1, 0.0], [0.3 * L, 0.0], [0.0, 0.0]])
    assert rates[0] == pytest.approx([10000 / 12, 10000 / 12])
    assert np.all(rates[1:] == 0.0)


@settings(max_examples=200)
@given(st.floats(-1.0, 1.0), st.floats(-20.0, 20.0))
def test_saturation_keeps_the_wheel_ratio(v, omega):
    raw = np.array([v - omega * B / 2, v + omega * B / 2]) / L
    sat = EXACT.twist_to_step_rates([[v, omega]])[0]
    assert np.max(np.abs(sat)) <= 1000.0 * (1 + 1e-12)
    if np.max(np.abs(raw)) <= 1000.0:
        assert sat == pytest.approx(raw, rel=1e-12, abs=1e-9)
    else:
        assert np.max(np.abs(sat)) == pytest.approx(1000.0)
        assert sat[0] * raw[1] == pytest.approx(sat[1] * raw[0], rel=1e-9, abs=1e-6)
        assert np.all(np.sign(sat) == np.sign(raw))


def test_twist_round_trip_below_saturation():
    cmd = np.array([[0.05, 0.3], [-0.02, -1.0], [0.0, 2.0]])
    back = EXACT.step_rates_to_twist(EXACT.twist_to_step_rates(cmd))
    assert back == pytest.approx(cmd, abs=1e-12)
    assert EXACT.max_speed == pytest.approx(1000 * L)


# -- kinematics ------------------------------------------------------------------------------------
def test_straight_line_closed_form():
    p0 = np.array([[0.1, -0.2, 0.3]])
    s = EXACT.init_state(p0)
    s = run(EXACT, s, [[0.1, 0.0]], 0.01, 300)  # 833.33 steps/s for 3 s = 2500 steps
    d = 2500 * L
    want = [0.1 + d * math.cos(0.3), -0.2 + d * math.sin(0.3), 0.3]
    assert s.pose[0] == pytest.approx(want, abs=1e-12)
    assert s.counters[0].tolist() == [2500, 2500]


def test_pure_rotation_closed_form():
    s = EXACT.init_state([[0.5, 0.5, -1.0]])
    # omega = 1 rad/s -> 205.7 -> 206 steps/s -> 48 ticks -> 208.33 steps/s; 2.4 s -> 500 steps
    s = run(EXACT, s, [[0.0, 1.0]], 0.01, 240)
    assert s.counters[0].tolist() == [-500, 500]
    assert s.pose[0, :2].tolist() == [0.5, 0.5]
    assert s.pose[0, 2] == pytest.approx(-1.0 + 2 * 500 * L / B, abs=1e-12)


def test_circle_arc_closed_form():
    # wheel rates 500 and 1000 steps/s are exact tick periods (20 and 10 ticks)
    cmd = [[750 * L, 500 * L / B]]
    assert EXACT.executed_step_rates(cmd)[0].tolist() == [500.0, 1000.0]
    p0 = np.array([0.2, 0.1, 0.7])
    s = run(EXACT, EXACT.init_state([p0]), cmd, 0.01, 2000)
    want = circle_pose(p0, 10000 * L, 20000 * L, B)
    assert s.pose[0] == pytest.approx(want, abs=1e-9)
    radius = 1.5 * B
    centre = p0[:2] + radius * np.array([-math.sin(0.7), math.cos(0.7)])
    assert np.hypot(*(s.pose[0, :2] - centre)) == pytest.approx(radius, abs=1e-9)


@settings(max_examples=200)
@given(
    st.floats(-0.05, 0.05), st.floats(-0.05, 0.05), st.floats(-math.pi, math.pi), st.floats(0.04, 0.07)
)
def test_arc_steps_compose_exactly(dl, dr, th, axle):
    p0 = np.array([[0.3, -0.1, th]])
    half = arc_step(arc_step(p0, [dl / 2], [dr / 2], axle), [dl / 2], [dr / 2], axle)
    once = arc_step(p0, [dl], [dr], axle)
    assert half == pytest.approx(once, abs=1e-12)
    assert once[0] == pytest.approx(circle_pose(p0[0], dl, dr, axle), abs=1e-12)


# -- counters --------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("prev", "now", "want"),
    [(32767, -32768, 32768), (-32768, 32767, -32769), (100, 200, 200), (30000, -30000, 35536),
     (70000, wrap_counter(70010).item(), 70010), (-70000, wrap_counter(-70123).item(), -70123)],
)
def test_unwrap_counter_cases(prev, now, want):
    assert unwrap_counter(prev, now) == want


def test_wrap_counter_edges():
    assert wrap_counter([32767, 32768, -32768, -32769, 65536, 200000]).tolist() == [
        32767, -32768, -32768, 32767, 0, 200000 - 3 * 65536
    ]


@given(st.integers(-(10**9), 10**9), st.integers(-30000, 30000))
def test_unwrap_recovers_any_jump_up_to_the_threshold(prev, jump):
    assert unwrap_counter(prev, int(wrap_counter(prev + jump))) == prev + jump


def test_unwrap_counter_rejects_non_int16_readings():
    with pytest.raises(CoreValueError, match="now"):
        unwrap_counter(0, 40000)
    with pytest.raises(CoreValueError, match="prev"):
        unwrap_counter(0.5, 1)


def test_counters_wrap_and_unwrap_over_a_long_run():
    # left wheel backwards, right forwards at the full 1000 steps/s for 200 s: 200000 steps
    s = EXACT.init_state([[0.0, 0.0, 0.0]], counters=[[-5, 7]])
    cmd = [[0.0, 2 * 1000 * L / B]]
    total = np.array([-5, 7], dtype=np.int64)
    wraps = 0
    for _ in range(2000):
        before = s.counters[0].astype(np.int64)
        s = EXACT.step(s, cmd, 0.1)
        wraps += int(np.any(np.abs(s.counters[0].astype(np.int64) - before) > 30000))
        total = unwrap_counter(total, s.counters[0])
    assert total.tolist() == [-5 - 200000, 7 + 200000]
    assert s.counters.dtype == np.int16
    raw = [(c + 32768) % 65536 - 32768 for c in (-5 - 200000, 7 + 200000)]
    assert s.counters[0].tolist() == raw
    assert wraps >= 3
    assert s.pose[0, 2] == pytest.approx(2 * 200000 * L / B, rel=1e-12)


def test_step_rejects_a_dt_whose_steps_cannot_be_unwrapped():
    s = EXACT.init_state([[0.0, 0.0, 0.0]])
    with pytest.raises(CoreValueError, match="dt"):
        EXACT.step(s, [[1.0, 0.0]], 31.0)


# -- odometry --------------------------------------------------------------------------------------
def test_zero_errors_odometry_equals_true_pose_exactly():
    rng = np.random.default_rng(3)
    s = EXACT.init_state(rng.uniform(-1, 1, (6, 3)))
    for _ in range(300):
        cmd = np.column_stack([rng.uniform(-0.15, 0.15, 6), rng.uniform(-4, 4, 6)])
        s = EXACT.step(s, cmd, float(rng.uniform(0.005, 0.2)))
    assert np.array_equal(s.odom, s.pose)
    assert np.any(s.pose != 0.0)


@pytest.mark.parametrize("e", [0.01, -0.02, 0.05])
def test_radius_error_scales_straight_line_distance(e):
    m = EXACT
    s = m.init_state([[0.0, 0.0, 0.0]], wheel_radius_error=[[e, e]], axle_error=[0.03])
    s = run(m, s, [[0.1, 0.0]], 0.01, 300)
    assert s.odom[0] == pytest.approx([2500 * L, 0.0, 0.0], abs=1e-12)
    assert s.pose[0] == pytest.approx([2500 * L * (1 + e), 0.0, 0.0], abs=1e-12)


@pytest.mark.parametrize(
    ("el", "er", "eb"), [(0.0, 0.0, 0.02), (0.0, 0.0, -0.04), (0.01, -0.01, 0.02), (0.02, 0.01, 0.0)]
)
def test_rotation_heading_error_ratio(el, er, eb):
    s = EXACT.init_state([[0.0, 0.0, 0.0]], wheel_radius_error=[[el, er]], axle_error=[eb])
    s = run(EXACT, s, [[0.0, 1.0]], 0.01, 240)  # 500 steps per wheel
    assert s.odom[0, 2] == pytest.approx(2 * 500 * L / B, rel=1e-12)
    ratio = s.pose[0, 2] / s.odom[0, 2]
    assert ratio == pytest.approx((1 + 0.5 * (el + er)) / (1 + eb), rel=1e-12)
    # the true path is an arc when the wheels differ; its closed form
    want = circle_pose([0.0, 0.0, 0.0], -500 * L * (1 + el), 500 * L * (1 + er), B * (1 + eb))
    assert s.pose[0] == pytest.approx(want, abs=1e-12)


def test_unequal_wheels_make_straight_line_drift_grow():
    el, er, eb = -0.01, 0.01, 0.02
    s = EXACT.init_state([[0.0, 0.0, 0.0]], wheel_radius_error=[[el, er]], axle_error=[eb])
    errs = []
    for k in (1, 2, 3):
        s = run(EXACT, s, [[0.1, 0.0]], 0.01, 300)
        n = 2500 * k
        want = circle_pose([0.0, 0.0, 0.0], n * L * (1 + el), n * L * (1 + er), B * (1 + eb))
        assert s.pose[0] == pytest.approx(want, abs=1e-11)
        assert s.odom[0] == pytest.approx([n * L, 0.0, 0.0], abs=1e-11)
        errs.append(float(np.hypot(*(s.pose[0, :2] - s.odom[0, :2]))))
        # heading error is linear in distance: n L (er - el) / b_true
        assert s.pose[0, 2] - s.odom[0, 2] == pytest.approx(n * L * (er - el) / (B * (1 + eb)), rel=1e-9)
    assert errs[0] < errs[1] < errs[2]
    assert errs[2] > 3.5 * errs[0]  # position error grows faster than linearly


def test_drawn_calibration_errors_have_the_configured_spread():
    m = EpuckModel(wheel_radius_std=0.01, axle_std=0.02)
    s = m.init_state(np.zeros((4000, 3)), rng=np.random.default_rng(11))
    assert np.std(s.wheel_radius / R - 1) == pytest.approx(0.01, rel=0.05)
    assert np.std(s.axle / B - 1) == pytest.approx(0.02, rel=0.05)
    again = m.init_state(np.zeros((4000, 3)), rng=np.random.default_rng(11))
    assert np.array_equal(s.wheel_radius, again.wheel_radius) and np.array_equal(s.axle, again.axle)
    with pytest.raises(CoreValueError, match="rng"):
        m.init_state(np.zeros((2, 3)))


@pytest.mark.parametrize("dt", [0.01, 0.1])
def test_slip_heading_spread_matches_random_walk_and_never_shows_in_counters(dt):
    sigma = 0.004
    m = EpuckModel(wheel_radius_std=0.0, axle_std=0.0, slip_std=sigma)
    n = 3000
    s0 = m.init_state(np.zeros((n, 3)))
    s = run(m, s0, np.tile([0.1, 0.0], (n, 1)), dt, round(3.0 / dt), np.random.default_rng(5))
    ref = run(EXACT, EXACT.init_state(np.zeros((n, 3))), np.tile([0.1, 0.0], (n, 1)), dt, round(3.0 / dt))
    assert np.array_equal(s.counters, ref.counters)
    assert np.array_equal(s.odom, ref.odom)
    dist = 2500 * L  # per wheel; slip variance sigma^2 * dist per wheel
    want = math.sqrt(2 * sigma**2 * dist) / B
    assert np.std(s.pose[:, 2]) == pytest.approx(want, rel=0.06)
    assert abs(np.mean(s.pose[:, 2])) < 4 * want / math.sqrt(n)


def test_odom_twist_reports_counted_steps():
    s = run(EXACT, EXACT.init_state([[0.0, 0.0, 0.0]]), [[0.0, 1.0]], 0.01, 1)
    # 208.33 steps/s from phase 0.5: 2 steps in the first 10 ms
    assert s.odom_twist[0] == pytest.approx([0.0, 2 * 2 * L / B / 0.01])


def test_with_positions_moves_truth_only():
    s = EXACT.init_state([[0.0, 0.0, 0.5], [1.0, 1.0, 0.0]])
    t = s.with_positions([[0.2, 0.3], [1.0, 1.1]])
    assert t.pose.tolist() == [[0.2, 0.3, 0.5], [1.0, 1.1, 0.0]]
    assert np.array_equal(t.odom, s.odom) and np.array_equal(s.pose[:, :2], [[0.0, 0.0], [1.0, 1.0]])


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: EpuckModel(wheel_radius=-1.0), "wheel_radius"),
        (lambda: EpuckModel(slip_std=-0.1), "slip_std"),
        (lambda: EpuckModel(steps_per_rev=0), "steps_per_rev"),
        (lambda: EXACT.step(EXACT.init_state([[0, 0, 0]]), [[0.1, 0.0, 0.0]], 0.1), "cmd"),
        (lambda: EXACT.step(EXACT.init_state([[0, 0, 0]]), [[0.1, 0.0]], 0.0), "dt"),
        (lambda: EXACT.init_state([[0, 0]]), "poses"),
        (lambda: EXACT.init_state([[0, 0, 0]], wheel_radius_error=[[-1.5, 0.0]]), "wheel_radius_error"),
        (lambda: EpuckModel().step(EpuckModel().init_state([[0, 0, 0]], rng=np.random.default_rng(0)),
                                   [[0.1, 0.0]], 0.1), "rng"),
        (lambda: PointModel(order=3), "order"),
    ],
)
def test_invalid_arguments_raise_core_value_error(call, match):
    with pytest.raises(CoreValueError, match=match):
        call()


# -- point model -----------------------------------------------------------------------------------
def test_first_order_point_integrates_and_saturates():
    m = PointModel(order=1, max_speed=0.2)
    s = m.init_state([[0.0, 0.0], [1.0, -1.0]])
    for _ in range(50):
        s = m.step(s, [[0.1, 0.05], [3.0, 4.0]], 0.02)
    assert s.position[0] == pytest.approx([0.1, 0.05], abs=1e-12)
    assert s.position[1] == pytest.approx([1.0 + 0.12, -1.0 + 0.16], abs=1e-12)
    assert np.linalg.norm(s.velocity[1]) == pytest.approx(0.2)


def test_second_order_point_matches_constant_acceleration_closed_form():
    m = PointModel(order=2, dim=3)
    p0, v0, a = np.array([[1.0, 2.0, 3.0]]), np.array([[0.1, -0.2, 0.0]]), np.array([[0.05, 0.02, -0.1]])
    s = m.init_state(p0, velocities=v0)
    for _ in range(400):
        s = m.step(s, a, 0.0125)
    t = 5.0
    assert s.position == pytest.approx(p0 + v0 * t + 0.5 * a * t**2, abs=1e-12)
    assert s.velocity == pytest.approx(v0 + a * t, abs=1e-12)


def test_second_order_point_speed_limit():
    m = PointModel(order=2, max_speed=0.1, max_accel=1.0)
    s = m.init_state([[0.0, 0.0]])
    for _ in range(100):
        s = m.step(s, [[10.0, 0.0]], 0.01)
    assert s.velocity[0] == pytest.approx([0.1, 0.0])
    # 0.1 s of acceleration at 1 m/s^2 (0.005 m), then 0.9 s at 0.1 m/s
    assert s.position[0] == pytest.approx([0.005 + 0.09, 0.0], abs=1e-12)
