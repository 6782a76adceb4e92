"""EKF pose fusion against an independently simulated unicycle with drifting odometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from swarm_agent_pkg.core.pose_filter import PoseFilter, wrap_angle


def simulate(seed: int, t_end: float = 120.0, dt: float = 0.1, axle_err: float = 0.03):
    """True unicycle path; odometry integrates with a wrong axle (heading drift) and slip."""
    rng = np.random.default_rng(seed)
    n = int(t_end / dt)
    true = np.zeros((n + 1, 3))
    odom = np.zeros((n + 1, 3))
    true[0] = odom[0] = [0.2, -0.3, 0.4]
    for k in range(n):
        v = 0.08
        w = 0.3 * math.sin(0.05 * k * dt)
        th = true[k, 2]
        true[k + 1] = [true[k, 0] + v * dt * math.cos(th), true[k, 1] + v * dt * math.sin(th), th + w * dt]
        w_odom = w * (1 + axle_err) + rng.normal(0, 0.01)
        v_odom = v * (1 + rng.normal(0, 0.02))
        tho = odom[k, 2]
        odom[k + 1] = [odom[k, 0] + v_odom * dt * math.cos(tho), odom[k, 1] + v_odom * dt * math.sin(tho),
                       tho + w_odom * dt]
    return true, odom, dt


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_fusion_beats_dead_reckoning_and_snapping_to_the_last_fix(seed):
    true, odom, _ = simulate(seed)
    rng = np.random.default_rng(100 + seed)
    sigma = 0.02
    cov = np.diag([sigma**2, sigma**2, 0.05**2])
    f = PoseFilter()
    last_fix = None
    err_ekf, err_snap, err_dr = [], [], []
    for k in range(len(true)):
        f.predict_odom(odom[k])
        if k % 10 == 0:  # 1 Hz camera at 10 Hz odometry
            z = true[k] + rng.normal(0, [sigma, sigma, 0.05])
            f.update_fix(z, cov)
            last_fix = z
        if k > 100:
            err_ekf.append(np.hypot(*(f.pose()[:2] - true[k, :2])))
            err_snap.append(np.hypot(*(last_fix[:2] - true[k, :2])))
            err_dr.append(np.hypot(*(odom[k, :2] - true[k, :2])))
    rms = {k: float(np.sqrt(np.mean(np.square(v)))) for k, v in
           {"ekf": err_ekf, "snap": err_snap, "dr": err_dr}.items()}
    assert rms["ekf"] < rms["snap"]
    assert rms["ekf"] < 0.5 * rms["dr"]
    assert rms["ekf"] < 1.5 * sigma


def test_first_fix_initialises_and_heading_wraps():
    f = PoseFilter()
    f.update_fix([1.0, 2.0, 3.1], np.diag([1e-4, 1e-4, 1e-3]))
    assert np.allclose(f.pose(), [1.0, 2.0, 3.1])
    f.update_fix([1.0, 2.0, -3.1], np.diag([1e-4, 1e-4, 1e-3]))
    # the mean of 3.1 and -3.1 across the wrap is pi, not 0
    assert abs(wrap_angle(f.pose()[2] - math.pi)) < 0.05


def test_bad_covariance_is_rejected():
    with pytest.raises(ValueError, match="cov: expected positive variances"):
        PoseFilter().update_fix([0, 0, 0], np.zeros((3, 3)))


def test_late_fixes_are_moved_by_the_odometry_since_they_were_taken():
    """A robot driving straight at 0.1 m/s; fixes arrive 0.3 s late, stamped when taken."""
    def run(compensate: bool) -> float:
        f = PoseFilter()
        errs = []
        for k in range(400):
            t = 0.05 * k
            true = np.array([0.1 * t, 0.0, 0.0])
            f.predict_odom(true, t)  # perfect odometry
            if k % 20 == 6 and k > 6:  # 1 Hz, the fix taken 0.3 s ago
                t_fix = t - 0.3
                f.update_fix([0.1 * t_fix, 0.0, 0.0], np.diag([1e-4, 1e-4, 1e-3]), t_fix if compensate else None)
            if k > 100:
                errs.append(abs(f.pose()[0] - true[0]))
        return float(np.mean(errs))

    lag = run(False)
    fixed = run(True)
    assert lag > 0.01  # uncompensated: pulled back by a good part of the 3 cm travelled
    assert fixed < 1e-6  # compensated: exact with exact odometry


def test_pose_at_an_earlier_time_is_the_estimate_moved_back_by_the_odometry_since():
    """On a circle driven with exact odometry, ``pose_at(t)`` is the true pose at ``t``, a
    closed form, not the current one; unknown or current times give the current estimate."""
    f = PoseFilter()
    w = 0.5  # 0.1 m/s on a circle of radius 0.2 m about (0, 0.2), from the origin heading +x

    def true(t: float) -> np.ndarray:
        return np.array([0.2 * math.sin(w * t), 0.2 - 0.2 * math.cos(w * t), wrap_angle(w * t)])

    f.update_fix(true(0.0), np.diag([1e-8, 1e-8, 1e-8]))
    for k in range(31):
        f.predict_odom(true(0.1 * k), 0.1 * k)
    np.testing.assert_allclose(f.pose(), true(3.0), atol=1e-6)
    for t in (2.95, 2.0, 1.3, 0.1):  # 2.95: the latest odometry not after it, at 2.9
        np.testing.assert_allclose(f.pose_at(t), true(math.floor(t * 10 + 1e-9) / 10), atol=1e-6)
    np.testing.assert_allclose(f.pose_at(3.0), f.pose())
    np.testing.assert_allclose(f.pose_at(-1.0), f.pose())  # before the remembered odometry: the current pose
