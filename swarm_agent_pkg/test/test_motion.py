"""Reference-point transform, thesis arc controller and wheel kinematics vs independent computations.

References here: the unicycle integrated by scipy ``solve_ivp`` or in closed form (circular
arcs), the reference point written out again, the thesis's own formulas (5.37-5.40).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from swarm_agent_pkg.core.motion import (
    EPUCK,
    DiffDrive,
    arc_to_reference_target,
    pose_from_reference_point,
    reference_point,
    reference_velocity_to_unicycle,
    saturate_unicycle,
    saturate_wheels,
    steps_to_unicycle,
    steps_to_wheel_speed,
    unicycle_to_reference_velocity,
    unicycle_to_steps,
    unicycle_to_wheels,
    wheel_speed_to_steps,
    wheels_to_unicycle,
)
from swarm_common.validate import CoreValueError

H = 0.035


def ref_of(pose, h=H):
    return np.array([pose[0] + h * math.cos(pose[2]), pose[1] + h * math.sin(pose[2])])


def unicycle_arc(pose, v, omega, t):
    """Closed-form pose after holding (v, omega) for t."""
    x, y, th = pose
    if abs(omega) < 1e-12:
        return np.array([x + v * t * math.cos(th), y + v * t * math.sin(th), th])
    r = v / omega
    th1 = th + omega * t
    return np.array([x + r * (math.sin(th1) - math.sin(th)), y - r * (math.cos(th1) - math.cos(th)), th1])


CASES = [
    (0.0, (0.1, 0.0)),
    (0.0, (0.0, 0.1)),
    (0.7, (0.05, -0.08)),
    (-2.5, (-0.03, 0.02)),
    (math.pi, (0.1, 0.1)),
    (1.2, (0.0, 0.0)),
]


# -- reference point ------------------------------------------------------------------------


@pytest.mark.parametrize(("th", "vel"), CASES)
def test_reference_point_and_back(th, vel):
    pose = np.array([0.3, -1.1, th])
    np.testing.assert_allclose(reference_point(pose), ref_of(pose), rtol=0, atol=1e-15)
    np.testing.assert_allclose(pose_from_reference_point(ref_of(pose), th), pose, rtol=0, atol=1e-15)


def test_reference_point_rows_and_offset():
    poses = np.array([[0.0, 0.0, 0.0], [1.0, 2.0, math.pi / 2], [-1.0, 0.5, -math.pi / 4]])
    got = reference_point(poses, offset=0.1)
    np.testing.assert_allclose(got, [ref_of(p, 0.1) for p in poses], rtol=0, atol=1e-15)
    back = pose_from_reference_point(got, poses[:, 2], offset=0.1)
    np.testing.assert_allclose(back, poses, rtol=0, atol=1e-15)


# -- exact off-axis transform -------------------------------------------------------------------


@pytest.mark.parametrize(("th", "vel"), CASES)
def test_reference_point_moves_with_commanded_velocity(th, vel):
    pose = np.array([0.2, 0.4, th])
    v, w = reference_velocity_to_unicycle(th, vel)
    # central difference of the reference point along the exact unicycle motion
    dt = 1e-5
    rdot = (ref_of(unicycle_arc(pose, v, w, dt)) - ref_of(unicycle_arc(pose, v, w, -dt))) / (2 * dt)
    np.testing.assert_allclose(rdot, vel, rtol=0, atol=1e-9)
    np.testing.assert_allclose(unicycle_to_reference_velocity(th, v, w), vel, rtol=0, atol=1e-15)


def test_closed_loop_reference_point_tracks_a_velocity_profile_exactly():
    # transform applied continuously (solve_ivp): the reference point integrates the command exactly,
    # whatever the heading does meanwhile
    def vel(t):
        return np.array([0.05 * math.cos(t), 0.08 * math.sin(2.0 * t) - 0.02])

    def rhs(t, z):
        v, w = reference_velocity_to_unicycle(z[2], vel(t))
        return [v * math.cos(z[2]), v * math.sin(z[2]), w]

    pose0 = np.array([0.5, -0.3, 2.0])
    t_end = 6.0
    sol = solve_ivp(rhs, (0.0, t_end), pose0, method="DOP853", rtol=1e-11, atol=1e-13)
    assert sol.success
    integral = np.array([0.05 * math.sin(t_end), 0.04 * (1 - math.cos(2.0 * t_end)) - 0.02 * t_end])
    np.testing.assert_allclose(ref_of(sol.y[:, -1]), ref_of(pose0) + integral, rtol=0, atol=1e-9)
    assert abs(sol.y[2, -1] - pose0[2]) > 0.1  # the heading did move


def test_transform_formula_with_offset():
    th, h = 0.4, 0.05
    v, w = reference_velocity_to_unicycle(th, (0.1, -0.2), offset=h)
    assert v == pytest.approx(math.cos(th) * 0.1 - math.sin(th) * 0.2, rel=1e-15)
    assert w == pytest.approx((-math.sin(th) * 0.1 - math.cos(th) * 0.2) / h, rel=1e-15)


# -- thesis arc controller (5.33-5.41) --------------------------------------------------------


ARC_CASES = [
    *CASES,
    (0.3, (0.1, 1e-13)),  # practically straight
    (0.0, (-0.1, 0.0)),  # straight backwards
    (0.0, (0.0, -0.3)),  # pure lateral, large
    (1.0, (-0.2, 0.05)),  # mostly backwards
]


@pytest.mark.parametrize("dt", [0.4, 0.1, 1.0])
@pytest.mark.parametrize(("th", "vel"), ARC_CASES)
def test_arc_ends_exactly_at_target(th, vel, dt):
    pose = np.array([0.1, 0.2, th])
    v, w = arc_to_reference_target(th, vel, dt)
    assert abs(w * dt) <= math.pi + 1e-12
    end = unicycle_arc(pose, v, w, dt)
    np.testing.assert_allclose(ref_of(end), ref_of(pose) + np.array(vel) * dt, rtol=0, atol=1e-12)


def test_arc_tends_to_instantaneous_transform():
    th, vel = 0.7, (0.05, -0.08)
    want = reference_velocity_to_unicycle(th, vel)
    np.testing.assert_allclose(arc_to_reference_target(th, vel, 1e-7), want, rtol=1e-5)
    # at the e-puck's 0.4 s period the two differ by far more: the held transform misses the target
    v, w = reference_velocity_to_unicycle(th, vel)
    pose = np.array([0.0, 0.0, th])
    miss = np.linalg.norm(ref_of(unicycle_arc(pose, v, w, 0.4)) - ref_of(pose) - 0.4 * np.array(vel))
    assert miss > 1e-3


@pytest.mark.parametrize(("vx", "vy"), [(0.02, 0.1), (0.05, 0.05), (0.08, 0.01)])
def test_arc_wheel_speeds_match_thesis_formulas(vx, vy):
    # thesis local frame: x toward the centre of rotation (to the right), y forward; w = axle/2.
    h, dt, w_half = H, 0.4, EPUCK.axle_length / 2
    v2 = vx * vx + vy * vy
    wl = (2 * h * vy + v2 * dt) / (2 * vx)  # w + L, from (5.37)
    big_l = wl - w_half
    # (5.38-5.39) as quadrant-aware angles: the printed arctan of the quotient takes the wrong
    # branch once the end point passes abeam of the centre of rotation (the (0.08, 0.01) case)
    a1 = math.atan2(2 * h * vx, 2 * h * vy + v2 * dt)  # (5.38)
    a2 = math.atan2(2 * vx * (h + vy * dt), 2 * vy * (h + vy * dt) - v2 * dt)  # (5.39)
    assert a1 == pytest.approx(math.atan2(h, wl), rel=1e-12)  # (5.34)
    assert a2 == pytest.approx(math.atan2(h + vy * dt, wl - vx * dt), rel=1e-12)  # (5.35)
    turn = a2 - a1  # (5.33), clockwise
    thesis_left = turn / dt * (2 * w_half + big_l)  # (5.40)
    thesis_right = turn / dt * big_l  # (5.41) with alpha2 - alpha1
    # our frame: heading 0 along +x world = thesis y; thesis x (right) = world -y
    v, w = arc_to_reference_target(0.0, (vy, -vx), dt)
    left, right = unicycle_to_wheels(v, w)
    assert left == pytest.approx(thesis_left, rel=1e-10)
    assert right == pytest.approx(thesis_right, rel=1e-10)


# -- wheels ---------------------------------------------------------------------------------


def test_epuck_constants():
    assert EPUCK.metres_per_step == pytest.approx(2 * math.pi * 0.0205 / 1000, rel=1e-15)
    assert EPUCK.metres_per_step == pytest.approx(1.288e-4, rel=1e-3)
    assert EPUCK.max_wheel_speed == pytest.approx(0.12881, rel=1e-4)


@pytest.mark.parametrize(("v", "w"), [(0.1, 0.0), (0.0, 1.0), (0.05, -2.0), (-0.03, 0.5)])
def test_unicycle_wheel_round_trip_and_formula(v, w):
    left, right = unicycle_to_wheels(v, w)
    assert left == pytest.approx(v - w * 0.0265, abs=1e-15)
    assert right == pytest.approx(v + w * 0.0265, abs=1e-15)
    back = wheels_to_unicycle(left, right)
    np.testing.assert_allclose(back, (v, w), rtol=1e-14, atol=1e-15)
    ls, rs = unicycle_to_steps(v, w, saturate=False)
    assert ls == pytest.approx(left / (2 * math.pi * 0.0205 / 1000), rel=1e-14)
    np.testing.assert_allclose(steps_to_unicycle(ls, rs), (v, w), rtol=1e-13, atol=1e-15)


def test_one_revolution_per_second():
    assert wheel_speed_to_steps(2 * math.pi * 0.0205) == pytest.approx(1000.0, rel=1e-14)
    assert steps_to_wheel_speed(500.0) == pytest.approx(math.pi * 0.0205, rel=1e-14)
    # spin in place at 1000 steps/s: omega = 2 v_wheel / axle
    v, w = steps_to_unicycle(-1000.0, 1000.0)
    assert v == pytest.approx(0.0, abs=1e-15)
    assert w == pytest.approx(2 * 2 * math.pi * 0.0205 / 0.053, rel=1e-14)


@settings(max_examples=300, deadline=None)
@given(st.floats(-1.0, 1.0), st.floats(-30.0, 30.0))
def test_saturation_keeps_ratio_and_limit(v, w):
    raw_l, raw_r = unicycle_to_steps(v, w, saturate=False)
    left, right = unicycle_to_steps(v, w)
    assert max(abs(left), abs(right)) <= 1000.0 * (1 + 1e-12)
    peak = max(abs(raw_l), abs(raw_r))
    if peak <= 1000.0:
        assert (left, right) == (raw_l, raw_r)
    else:
        assert max(abs(left), abs(right)) == pytest.approx(1000.0, rel=1e-12)
        # same factor on both wheels: the cross ratio vanishes, signs kept
        assert left * raw_r - right * raw_l == pytest.approx(0.0, abs=1e-9 * peak * peak)
        assert np.sign(left) == np.sign(raw_l) and np.sign(right) == np.sign(raw_r)
    # saturate_unicycle gives the same wheel speeds and keeps the turning radius
    vs, ws = saturate_unicycle(v, w)
    ls, rs = unicycle_to_steps(vs, ws, saturate=False)
    assert ls == pytest.approx(left, abs=1e-9) and rs == pytest.approx(right, abs=1e-9)
    assert vs * w == pytest.approx(v * ws, abs=1e-12)


@pytest.mark.parametrize(
    ("left", "right", "limit", "want"),
    [
        (1500.0, 750.0, 1000.0, (1000.0, 500.0)),
        (-2000.0, 1000.0, 1000.0, (-1000.0, 500.0)),
        (300.0, -400.0, 1000.0, (300.0, -400.0)),
        (0.2, 0.1, 0.1288, (0.1288, 0.0644)),
    ],
)
def test_saturate_wheels_hand_values(left, right, limit, want):
    np.testing.assert_allclose(saturate_wheels(left, right, limit=limit), want, rtol=1e-14)


def test_custom_drive():
    drive = DiffDrive(wheel_radius=0.02, axle_length=0.05, steps_per_rev=2000.0, max_steps_per_s=500.0)
    assert drive.max_wheel_speed == pytest.approx(500 * 2 * math.pi * 0.02 / 2000, rel=1e-15)
    left, right = unicycle_to_steps(1.0, 0.0, drive=drive)
    assert (left, right) == pytest.approx((500.0, 500.0), rel=1e-14)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: DiffDrive(wheel_radius=0.0), "wheel_radius: expected a finite value > 0"),
        (lambda: DiffDrive(max_steps_per_s=-1.0), "max_steps_per_s"),
        (lambda: reference_point([0.0, 0.0]), r"pose: expected shape \(3,\) or \(N, 3\), got \(2,\)"),
        (lambda: reference_point([0.0, 0.0, 0.0], offset=0.0), "offset: expected a finite value > 0"),
        (lambda: pose_from_reference_point(np.zeros((3, 2)), [0.0, 1.0]), r"theta: expected a scalar or"),
        (lambda: reference_velocity_to_unicycle(0.0, (1.0, 2.0, 3.0)), r"velocity: expected shape \(2\)"),
        (lambda: reference_velocity_to_unicycle(math.nan, (1.0, 2.0)), "theta: expected a finite"),
        (lambda: arc_to_reference_target(0.0, (0.1, 0.0), 0.0), "dt: expected a finite value > 0"),
        (lambda: saturate_wheels(1.0, 2.0, limit=0.0), "limit"),
        (lambda: unicycle_to_wheels(math.inf, 0.0), "v: expected a finite"),
    ],
)
def test_validation_errors_name_the_argument(call, match):
    with pytest.raises(CoreValueError, match=match):
        call()
