"""Obstacle avoidance (5.42-5.43) against hand-computed headings and a two-robot encounter."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarm_agent_pkg.core.avoidance import (
    AvoidanceConfig,
    avoid,
    avoidance_weight,
    safe_heading,
    wrap_angle,
)
from swarm_common.validate import CoreValueError


def heading(v) -> float:
    return math.atan2(v[1], v[0])


# -- weight (5.42) --------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("dist", "want"),
    [(0.0, 1.0), (0.05, 1.0), (0.12, 1.0), (0.14, 0.75), (0.16, 0.5), (0.18, 0.25), (0.2, 0.0), (0.5, 0.0),
     (math.inf, 0.0)],
)
def test_weight_default_config(dist, want):
    assert avoidance_weight(dist) == pytest.approx(want, abs=1e-12)


@pytest.mark.parametrize(("safe", "coll"), [(0.3, 0.12), (0.25, 0.1)])
def test_weight_other_config(safe, coll):
    cfg = AvoidanceConfig(safe_dist=safe, collision_dist=coll)
    assert avoidance_weight(coll, config=cfg) == 1.0
    assert avoidance_weight(safe, config=cfg) == 0.0
    assert avoidance_weight(0.5 * (safe + coll), config=cfg) == pytest.approx(0.5, rel=1e-12)
    assert avoidance_weight(coll + 0.1 * (safe - coll), config=cfg) == pytest.approx(0.9, rel=1e-12)


# -- heading (5.43) -------------------------------------------------------------------------


@pytest.mark.parametrize("alpha", [1.0, 0.5, 0.2])
@pytest.mark.parametrize("dist", [0.13, 0.15, 0.19])
def test_neighbour_straight_ahead_turns_right(alpha, dist):
    cfg = AvoidanceConfig(alpha_wt=alpha)
    vel = np.array([0.08, 0.0])
    out, wt = avoid([0.0, 0.0], vel, [[dist, 0.0]], config=cfg)
    assert wt == pytest.approx((0.2 - dist) / 0.08, rel=1e-12)
    delta = math.asin(0.07 / dist)  # half-angle of the 70 mm disc seen from dist
    assert heading(out) == pytest.approx(-delta * wt**alpha, rel=1e-12)
    assert heading(out) < 0.0  # clockwise = to the right
    assert np.linalg.norm(out) == pytest.approx(0.08, rel=1e-14)


@pytest.mark.parametrize("th", [0.0, 1.0, -2.0, 3.0])
def test_rotation_invariant(th):
    # the same situation rotated by th gives the same result rotated by th
    c, s = math.cos(th), math.sin(th)
    rot = np.array([[c, -s], [s, c]])
    base, _ = avoid([0.0, 0.0], [0.1, 0.02], [[0.15, 0.01], [0.0, 0.5]])
    out, _ = avoid(rot @ [1.0, 2.0], rot @ [0.1, 0.02], [rot @ [1.15, 2.01], rot @ [1.0, 2.5]])
    np.testing.assert_allclose(out, rot @ base, rtol=0, atol=1e-14)


def test_full_weight_sets_the_right_tangent():
    out, wt = avoid([0.0, 0.0], [0.0, 0.1], [[0.0, 0.1]])  # neighbour 0.1 m ahead, heading north
    assert wt == 1.0
    assert heading(out) == pytest.approx(math.pi / 2 - math.asin(0.7), rel=1e-12)


def test_inside_disc_turns_perpendicular():
    out, wt = avoid([0.0, 0.0], [0.1, 0.0], [[0.05, 0.0]])  # closer than 70 mm: delta = 90 deg
    assert wt == 1.0
    np.testing.assert_allclose(out, [0.0, -0.1], atol=1e-15)


def test_heading_left_of_bearing_still_turns_right():
    # neighbour slightly right of the heading: the robot still passes it on its right-hand side
    dist, beta = 0.1, -0.2  # bearing -0.2 rad; heading 0 is inside the cone (delta = 0.775 rad)
    nb = [[dist * math.cos(beta), dist * math.sin(beta)]]
    out, _ = avoid([0.0, 0.0], [0.1, 0.0], nb)
    assert heading(out) == pytest.approx(beta - math.asin(0.7), rel=1e-12)


@pytest.mark.parametrize("vel", [(-0.1, 0.0), (0.0, 0.1), (0.0, -0.1), (0.05, 0.09)])
def test_heading_clear_of_the_disc_is_unchanged(vel):
    # neighbour close (wt = 1) straight east; these headings miss its 70 mm disc (delta = 44.4 deg)
    out, wt = avoid([0.0, 0.0], vel, [[0.1, 0.0]])
    assert wt == 1.0
    np.testing.assert_allclose(out, vel, rtol=0, atol=0)


@pytest.mark.parametrize("dist", [0.2, 0.21, 1.0])
def test_far_neighbour_leaves_velocity_unchanged(dist):
    vel = np.array([0.1, -0.03])
    out, wt = avoid([0.0, 0.0], vel, [[0.0, -dist]])
    assert wt == 0.0
    np.testing.assert_array_equal(out, vel)


def test_only_the_nearest_neighbour_counts():
    vel = [0.1, 0.0]
    nbs = [[0.0, 0.5], [0.15, 0.0], [-0.13, 0.0]]  # nearest is behind: heading already clear
    out, wt = avoid([0.0, 0.0], vel, nbs)
    assert wt == pytest.approx(0.875, rel=1e-12)
    np.testing.assert_array_equal(out, vel)


def test_no_neighbours_and_zero_velocity():
    out, wt = avoid([0.0, 0.0], [0.1, 0.2], np.zeros((0, 2)))
    assert wt == 0.0
    np.testing.assert_array_equal(out, [0.1, 0.2])
    out, wt = avoid([0.0, 0.0], [0.1, 0.2], [])
    assert wt == 0.0
    out, wt = avoid([0.0, 0.0], [0.0, 0.0], [[0.1, 0.0]])
    assert wt == 1.0
    np.testing.assert_array_equal(out, [0.0, 0.0])


def test_coincident_neighbour_counts_as_straight_ahead():
    out, wt = avoid([0.3, 0.3], [0.1, 0.0], [[0.3, 0.3]])
    assert wt == 1.0
    np.testing.assert_allclose(out, [0.0, -0.1], atol=1e-15)


def test_large_radius_gives_bearing_minus_90_degrees():
    cfg = AvoidanceConfig(neighbour_radius=0.2)
    assert safe_heading(0.3, 0.1, 0.15, config=cfg) == pytest.approx(0.1 - math.pi / 2, rel=1e-12)
    assert safe_heading(2.0, 0.1, 0.15, config=cfg) == pytest.approx(2.0, rel=1e-12)  # pointing away


@settings(max_examples=300, deadline=None)
@given(
    st.floats(-math.pi, math.pi),
    st.floats(1e-6, 0.25),
    st.floats(-math.pi, math.pi),
    st.floats(0.01, 1.0),
    st.floats(0.05, 1.0),
)
def test_turn_properties(th, dist, beta, speed, alpha):
    cfg = AvoidanceConfig(alpha_wt=alpha)
    vel = speed * np.array([math.cos(th), math.sin(th)])
    nb = [[dist * math.cos(beta), dist * math.sin(beta)]]
    out, wt = avoid([0.0, 0.0], vel, nb, config=cfg)
    dist, beta = math.hypot(*nb[0]), math.atan2(nb[0][1], nb[0][0])  # as rounded in the array
    assert np.linalg.norm(out) == pytest.approx(speed, rel=1e-12)
    turn = wrap_angle(heading(out) - th)
    delta = math.pi / 2 if dist <= 0.07 else math.asin(0.07 / dist)
    assert turn <= 1e-12  # never to the left
    assert -turn <= 2 * delta + 1e-12  # never past the right-hand tangent
    if dist > 0.0 and wt == 1.0:
        # at full weight the new heading clears the disc (on or outside the cone)
        assert abs(wrap_angle(heading(out) - beta)) >= delta - 1e-9


@pytest.mark.parametrize("radius", [0.07, 0.105])
@pytest.mark.parametrize("offset", [0.0, 0.03, -0.03])
def test_head_on_encounter_both_pass_on_the_right(radius, offset):
    # two reference points driven straight at each other (point kinematics, 20 Hz): both turn
    # right, pass, and never come closer than the disc radius (up to the step length)
    cfg = AvoidanceConfig(neighbour_radius=radius)
    a, b = np.array([-0.5, 0.0]), np.array([0.5, offset])
    va, vb = np.array([0.1, 0.0]), np.array([-0.1, 0.0])
    dt, closest = 0.05, math.inf
    for _ in range(250):
        na, _ = avoid(a, va, [b], config=cfg)
        nb, _ = avoid(b, vb, [a], config=cfg)
        a, b = a + dt * na, b + dt * nb
        closest = min(closest, float(np.linalg.norm(a - b)))
    assert a[0] > 0.5 and b[0] < -0.5  # they swapped sides: no deadlock
    assert a[1] < b[1]  # A (eastbound) went south of B, i.e. both kept the other on their left
    assert closest >= radius - 0.1 * dt * 0.1


@pytest.mark.parametrize("dist", [0.13, 0.1, 0.05])
@pytest.mark.parametrize("vel", [(0.1, 0.0), (0.08, 0.06), (0.03, -0.1), (-0.1, 0.02)])
def test_hold_dist_removes_every_approach_and_nothing_else(dist, vel):
    # a neighbour straight ahead within hold_dist: after the turn nothing of the velocity points
    # at it, and what the turn left across the bearing is kept; beyond hold_dist, the thesis's turn
    nb = [[dist, 0.0]]
    held, _ = avoid([0.0, 0.0], vel, nb, config=AvoidanceConfig(hold_dist=0.15))
    turned, _ = avoid([0.0, 0.0], vel, nb, config=AvoidanceConfig())
    assert held[0] <= 1e-12
    assert held[1] == pytest.approx(turned[1], abs=1e-12)
    assert held[0] == pytest.approx(min(turned[0], 0.0), abs=1e-12)
    far, _ = avoid([0.0, 0.0], vel, [[0.16, 0.0]], config=AvoidanceConfig(hold_dist=0.15))
    np.testing.assert_array_equal(far, avoid([0.0, 0.0], vel, [[0.16, 0.0]])[0])


def test_hold_dist_keeps_two_robots_pushed_together_apart():
    # a goal on the other's point (a formation law that wants them in one place): without the hold
    # the thesis's turn closes in along the cone's edge; with it the points never come nearer
    # than hold_dist (up to one step), and they still move (around each other)
    def closest(cfg):
        a, b = np.array([-0.3, 0.0]), np.array([0.3, 0.01])
        dt, near = 0.05, math.inf
        for _ in range(400):
            va, _ = avoid(a, 0.1 * (b - a) / np.linalg.norm(b - a), [b], config=cfg)
            vb, _ = avoid(b, 0.1 * (a - b) / np.linalg.norm(a - b), [a], config=cfg)
            a, b = a + dt * va, b + dt * vb
            near = min(near, float(np.linalg.norm(a - b)))
        return near
    assert closest(AvoidanceConfig(neighbour_radius=0.105)) < 0.12
    assert closest(AvoidanceConfig(neighbour_radius=0.105, hold_dist=0.15)) >= 0.15 - 2 * 0.05 * 0.1


def test_wrap_angle():
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap_angle(-3 * math.pi / 2) == pytest.approx(math.pi / 2)
    assert wrap_angle(math.pi) == pytest.approx(-math.pi)
    assert wrap_angle(0.5) == 0.5


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: AvoidanceConfig(alpha_wt=0.0), r"alpha_wt: expected 0 < alpha_wt <= 1, got 0.0"),
        (lambda: AvoidanceConfig(alpha_wt=1.5), "alpha_wt"),
        (lambda: AvoidanceConfig(safe_dist=0.1), "safe_dist: expected a finite value > collision_dist"),
        (lambda: AvoidanceConfig(collision_dist=-0.1), "collision_dist: expected a finite value > 0"),
        (lambda: AvoidanceConfig(neighbour_radius=0.0), "neighbour_radius"),
        (lambda: AvoidanceConfig(hold_dist=-0.1), "hold_dist"),
        (lambda: avoidance_weight(-0.1), "dist: expected a distance >= 0"),
        (lambda: avoid([0.0, 0.0], [0.1, 0.0], [[0.1, 0.0, 0.0]]), r"neighbours: expected shape \(k, 2\)"),
        (lambda: avoid([0.0, 0.0, 0.0], [0.1, 0.0], [[0.1, 0.0]]), "ref: expected shape"),
        (lambda: avoid([0.0, 0.0], [math.nan, 0.0], [[0.1, 0.0]]), "velocity: expected finite"),
    ],
)
def test_validation_errors_name_the_argument(call, match):
    with pytest.raises(CoreValueError, match=match):
        call()
