"""Overhead-camera model: noise statistics, covariance layout, dropouts."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from swarm_common.validate import CoreValueError
from swarm_sim_pkg.core.camera import CameraModel, wrap_angles, yaw_to_quaternion


def circular_diff(a, b):
    return np.angle(np.exp(1j * (np.asarray(a) - np.asarray(b))))


@pytest.mark.parametrize(("pos_std", "head_std"), [(0.02, 0.05), (0.005, 0.2)])
def test_sample_std_matches_configuration(pos_std, head_std):
    n = 20000
    rng = np.random.default_rng(1)
    truth = np.column_stack([rng.uniform(-1.5, 1.5, (n, 2)), rng.uniform(-4, 4, n)])
    fixes = CameraModel(position_std=pos_std, heading_std=head_std).observe(truth, rng)
    err = fixes.poses - truth
    err[:, 2] = circular_diff(fixes.poses[:, 2], truth[:, 2])
    # std of a sample std of n normals: sigma / sqrt(2 n) (0.5 %); 3 % is 6 sigma
    assert np.std(err[:, 0]) == pytest.approx(pos_std, rel=0.03)
    assert np.std(err[:, 1]) == pytest.approx(pos_std, rel=0.03)
    assert np.std(err[:, 2]) == pytest.approx(head_std, rel=0.03)
    assert np.all(np.abs(np.mean(err, axis=0)) < 5 * np.array([pos_std, pos_std, head_std]) / math.sqrt(n))
    assert abs(np.corrcoef(err[:, 0], err[:, 1])[0, 1]) < 5 / math.sqrt(n)


def test_covariance_layout_is_pose_with_covariance_row_major():
    model = CameraModel(position_std=0.02, heading_std=0.05, unobserved_variance=1e6)
    cov = model.covariance()
    assert cov.shape == (36,)
    want = np.zeros(36)
    want[0] = want[7] = 0.02**2  # (x, x), (y, y)
    want[14] = want[21] = want[28] = 1e6  # (z, z), (rot_x, rot_x), (rot_y, rot_y)
    want[35] = 0.05**2  # (rot_z, rot_z): yaw
    assert cov.tolist() == pytest.approx(want.tolist(), rel=1e-15, abs=0.0)
    assert np.array_equal(model.covariance_matrix().reshape(36), cov)
    fixes = model.observe(np.zeros((3, 3)), np.random.default_rng(0))
    assert np.array_equal(fixes.covariance, cov)


@pytest.mark.parametrize("p", [0.0, 0.1, 0.5, 1.0])
def test_dropout_rate(p):
    n = 20000
    fixes = CameraModel(dropout_prob=p).observe(np.zeros((n, 3)), np.random.default_rng(3))
    seen = int(fixes.seen.sum())
    want = (1 - p) * n
    assert abs(seen - want) <= 4.5 * math.sqrt(n * p * (1 - p))
    assert np.all(np.isnan(fixes.poses[~fixes.seen]))
    assert np.all(np.isfinite(fixes.poses[fixes.seen]))


def test_noise_of_seen_robots_does_not_depend_on_dropouts():
    truth = np.random.default_rng(0).uniform(-1, 1, (50, 3))
    full = CameraModel().observe(truth, np.random.default_rng(9))
    some = CameraModel(dropout_prob=0.4).observe(truth, np.random.default_rng(9))
    assert 0 < some.seen.sum() < 50
    assert np.array_equal(some.poses[some.seen], full.poses[some.seen])


def test_zero_noise_returns_truth_with_wrapped_heading():
    truth = np.array([[0.1, 0.2, 3 * math.pi / 2], [-0.3, 0.0, -7.0]])
    fixes = CameraModel(position_std=0.0, heading_std=0.0).observe(truth, np.random.default_rng(0))
    assert fixes.poses[:, :2].tolist() == truth[:, :2].tolist()
    assert fixes.poses[:, 2] == pytest.approx([-math.pi / 2, -7.0 + 2 * math.pi])


@given(st.floats(-50.0, 50.0))
def test_wrap_angles_range_and_equivalence(a):
    w = float(wrap_angles(a))
    assert -math.pi <= w < math.pi
    assert math.cos(w) == pytest.approx(math.cos(a), abs=1e-9)
    assert math.sin(w) == pytest.approx(math.sin(a), abs=1e-9)


@given(st.floats(-10.0, 10.0))
def test_yaw_quaternion_matches_rotation_matrix(yaw):
    x, y, z, w = yaw_to_quaternion(yaw)
    assert x == y == 0.0
    assert x * x + y * y + z * z + w * w == pytest.approx(1.0)
    # rotation matrix of a unit quaternion, first column = (cos yaw, sin yaw, 0)
    assert 1 - 2 * (y * y + z * z) == pytest.approx(math.cos(yaw), abs=1e-12)
    assert 2 * (x * y + z * w) == pytest.approx(math.sin(yaw), abs=1e-12)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: CameraModel(position_std=-0.1), "position_std"),
        (lambda: CameraModel(dropout_prob=1.2), "dropout_prob"),
        (lambda: CameraModel(unobserved_variance=0.0), "unobserved_variance"),
        (lambda: CameraModel().observe(np.zeros((2, 2)), np.random.default_rng(0)), "poses"),
        (lambda: CameraModel().observe(np.zeros((2, 3)), 42), "rng"),
    ],
)
def test_invalid_arguments_raise_core_value_error(call, match):
    with pytest.raises(CoreValueError, match=match):
        call()
