"""Disc collision resolution and contact counting."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarm_common.validate import CoreValueError
from swarm_sim_pkg.core.arena import Arena
from swarm_sim_pkg.core.epuck import EpuckModel

RAD = 0.035
EXACT = EpuckModel(wheel_radius_std=0.0, axle_std=0.0, slip_std=0.0)


def pair_gaps(p, r=RAD):
    """Brute-force ``d_ij - (r_i + r_j)`` over all pairs ``i < j``."""
    n = len(p)
    r = np.broadcast_to(r, (n,))
    return np.array([math.dist(p[i], p[j]) - r[i] - r[j] for i in range(n) for j in range(i + 1, n)])


def assert_inside(arena, p, r=RAD):
    x0, x1, y0, y1 = arena.bounds
    assert np.all(p[:, 0] >= x0 + r - 1e-12) and np.all(p[:, 0] <= x1 - r + 1e-12)
    assert np.all(p[:, 1] >= y0 + r - 1e-12) and np.all(p[:, 1] <= y1 - r + 1e-12)


@pytest.mark.parametrize(
    ("seed", "n", "side", "coincident"),
    [(0, 50, 3.0, False), (1, 50, 0.8, False), (2, 50, 0.6, False), (3, 50, 0.55, False),
     (4, 40, 0.5, False), (5, 50, 0.6, True), (6, 50, 0.8, True)],
)
def test_dense_random_configurations_end_without_overlaps_inside_the_walls(seed, n, side, coincident):
    rng = np.random.default_rng(seed)
    arena = Arena(width=side, height=side, center=(0.3, -0.2))
    p = rng.uniform(-0.5 * side - 0.05, 0.5 * side + 0.05, (n, 2)) + np.array([0.3, -0.2])
    if coincident:
        p[:12] = p[0]
    res = arena.resolve(p, arena.init_contacts(n))
    assert res.max_overlap == 0.0
    assert res.iterations < arena.max_iterations
    assert pair_gaps(res.positions).min() >= -1e-12
    assert_inside(arena, res.positions)
    # every pair that overlapped at the start is now counted as a contact
    assert res.contacts.total_pair_contacts >= int(np.sum(pair_gaps(p) < 0))
    assert len(res.new_pairs) == res.contacts.total_pair_contacts


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.tuples(st.floats(-0.3, 0.3), st.floats(-0.3, 0.3)), min_size=1, max_size=15),
    st.floats(0.02, 0.05),
)
def test_any_small_configuration_resolves(points, radius):
    arena = Arena(width=0.5, height=0.5, robot_radius=radius)
    p = np.array(points)
    res = arena.resolve(p, arena.init_contacts(len(p)))
    assert pair_gaps(res.positions, radius).min(initial=0.0) >= -1e-12
    assert_inside(arena, res.positions, radius)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_switched_off_robots_are_static_obstacles(seed):
    rng = np.random.default_rng(seed)
    n = 50
    arena = Arena(width=0.8, height=0.8)
    p = rng.uniform(-0.4, 0.4, (n, 2))
    active = rng.random(n) > 0.2
    res = arena.resolve(p, arena.init_contacts(n), active=active)
    q = res.positions
    assert np.array_equal(q[~active], p[~active])
    d = np.linalg.norm(q[:, None] - q[None], axis=-1)
    off = ~active[:, None] & ~active[None, :]
    np.fill_diagonal(off, True)
    assert np.all(d[~off] >= 2 * RAD - 1e-12)
    assert_inside(arena, q[active])


def test_overlapping_pair_is_pushed_apart_symmetrically():
    arena = Arena()
    res = arena.resolve([[0.0, 0.0], [0.05, 0.0]], arena.init_contacts(2))
    a, b = res.positions
    assert (a[0] + b[0]) / 2 == pytest.approx(0.025, abs=1e-15)
    assert b[0] - a[0] == pytest.approx(0.07, abs=1e-5)
    assert b[0] - a[0] >= 0.07
    assert a[1] == b[1] == 0.0
    assert res.new_pairs.tolist() == [[0, 1]]


def test_mobile_robot_takes_the_whole_push_from_a_static_one():
    arena = Arena()
    res = arena.resolve([[0.0, 0.0], [0.0, 0.05]], arena.init_contacts(2), active=[False, True])
    assert res.positions[0].tolist() == [0.0, 0.0]
    assert res.positions[1] == pytest.approx([0.0, 0.07], abs=1e-5)


def test_previous_positions_keep_a_fast_robot_on_its_side():
    arena = Arena()
    prev = np.array([[0.0, 0.0], [-0.08, 0.0]])
    now = np.array([[0.0, 0.0], [0.01, 0.0]])  # robot 1 jumped past robot 0's centre
    naive = arena.resolve(now, arena.init_contacts(2)).positions
    kept = arena.resolve(now, arena.init_contacts(2), previous=prev).positions
    assert naive[1, 0] > naive[0, 0]  # pushed through
    assert kept[1, 0] < kept[0, 0]  # pushed back the way it came
    assert kept[0, 0] - kept[1, 0] >= 0.07
    assert (kept[0, 0] + kept[1, 0]) / 2 == pytest.approx(0.005, abs=1e-15)


def test_coincident_discs_in_a_corner_separate():
    arena = Arena(width=1.0, height=1.0)
    res = arena.resolve([[5.0, 5.0], [5.0, 5.0], [5.0, 5.0]], arena.init_contacts(3))
    assert pair_gaps(res.positions).min() >= -1e-12
    assert_inside(arena, res.positions)


def test_head_on_contact_counts_once_and_again_after_backing_off():
    arena = Arena()
    s = EXACT.init_state([[-0.2, 0.0, 0.0], [0.2, 0.0, math.pi]])
    contacts = arena.init_contacts(2)
    began = []

    def drive(state, contacts, v, seconds):
        for _ in range(round(seconds / 0.05)):
            prev = state.pose[:, :2]
            state = EXACT.step(state, [[v, 0.0], [v, 0.0]], 0.05)
            res = arena.resolve(state.pose[:, :2], contacts, previous=prev)
            state, contacts = state.with_positions(res.positions), res.contacts
            began.append(len(res.new_pairs))
            assert pair_gaps(state.pose[:, :2]).min() >= -1e-12
        return state, contacts

    s, contacts = drive(s, contacts, 0.1, 5.0)
    assert contacts.total_pair_contacts == 1 and sum(began) == 1
    assert contacts.pairs[0, 1] and contacts.pairs[1, 0]
    assert s.pose[1, 0] - s.pose[0, 0] == pytest.approx(0.07, abs=1e-5)
    assert s.odom[0, 0] > 0.25  # the blocked robot kept counting steps
    s, contacts = drive(s, contacts, -0.1, 1.0)
    assert not contacts.pairs[0, 1]
    s, contacts = drive(s, contacts, 0.1, 2.0)
    assert contacts.pair_count[0, 1] == contacts.pair_count[1, 0] == 2
    assert contacts.total_wall_contacts == 0


def test_wall_contact_counts_once_and_holds_the_robot_inside():
    arena = Arena()  # 3 m x 3 m around the origin
    s = EXACT.init_state([[1.3, 0.0, 0.0], [0.0, 0.0, 0.0]])
    contacts = arena.init_contacts(2)
    for _ in range(100):
        s = EXACT.step(s, [[0.1, 0.0], [0.0, 0.0]], 0.05)
        res = arena.resolve(s.pose[:, :2], contacts)
        s, contacts = s.with_positions(res.positions), res.contacts
    assert s.pose[0, 0] == pytest.approx(1.5 - RAD, abs=1e-12)
    assert contacts.walls.tolist() == [[False, True, False, False], [False, False, False, False]]
    assert contacts.wall_count.tolist() == [1, 0]


def test_resting_contact_is_not_recounted_and_separation_ends_it():
    arena = Arena()
    c = arena.init_contacts(2)
    r1 = arena.resolve([[0.0, 0.0], [0.07, 0.0]], c)
    r2 = arena.resolve(r1.positions, r1.contacts)
    r3 = arena.resolve([[0.0, 0.0], [0.072, 0.0]], r2.contacts)
    r4 = arena.resolve([[0.0, 0.0], [0.0699, 0.0]], r3.contacts)
    assert [len(r.new_pairs) for r in (r1, r2, r3, r4)] == [1, 0, 0, 1]
    assert [bool(r.contacts.pairs[0, 1]) for r in (r1, r2, r3, r4)] == [True, True, False, True]
    assert r4.contacts.pair_count[0, 1] == 2


def test_static_pair_overlap_is_left_alone():
    arena = Arena()
    p = [[0.0, 0.0], [0.03, 0.0]]
    res = arena.resolve(p, arena.init_contacts(2), active=[False, False])
    assert res.positions.tolist() == p
    assert res.max_overlap == 0.0


def test_per_robot_radii():
    arena = Arena()
    res = arena.resolve([[0.0, 0.0], [0.05, 0.0]], arena.init_contacts(2), radii=[0.02, 0.05])
    assert res.positions[1, 0] - res.positions[0, 0] >= 0.07


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda a: a.resolve([[0.0, 0.0]], a.init_contacts(2)), "contacts"),
        (lambda a: a.resolve([[0.0, 0.0, 0.0]], a.init_contacts(1)), "positions"),
        (lambda a: a.resolve([[0.0, 0.0]], a.init_contacts(1), active=[True, False]), "active"),
        (lambda a: a.resolve([[0.0, 0.0]], a.init_contacts(1), radii=[-1.0]), "radii"),
        (lambda a: Arena(width=0.05), "robot_radius"),
        (lambda a: Arena(height=-1.0), "height"),
        (lambda a: a.init_contacts(-1), "n"),
    ],
)
def test_invalid_arguments_raise_core_value_error(call, match):
    with pytest.raises(CoreValueError, match=match):
        call(Arena())
