"""Localization metrics (core/localization_metrics.py) on constructed recordings, against values
computed here: the one-time P from the measurement covariances, the Kalman steady state from
scipy's Riccati solver, and bearings placed by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import solve_continuous_are

from swarm_agent_pkg.core import localization as lc
from swarm_sim_pkg.core.connectivity_metrics import BlockSeries
from swarm_sim_pkg.core.localization_metrics import (
    LocalizationConfig,
    TargetTruth,
    bearing_geometry,
    central_covariance,
    localization_summary,
)
from swarm_sim_pkg.core.metrics import GroundTruth, MetricsError

MODEL = lc.SensorModel().scaled(0.01)
TARGET = np.array([1.0, 1.0])
ANGLES = np.radians([10.0, 70.0, 130.0])  # 60 degrees apart: spread 0
POS = TARGET + MODEL.a1 * np.stack([np.cos(ANGLES), np.sin(ANGLES)], axis=1)


def recording(k: int = 50, dt: float = 0.1) -> tuple[GroundTruth, TargetTruth]:
    t = np.arange(k) * dt
    truth = GroundTruth(t=t, ids=np.array([0, 1, 2]), x=np.tile(POS[:, 0], (k, 1)), y=np.tile(POS[:, 1], (k, 1)),
                        theta=np.zeros((k, 3)), active=np.ones((k, 3), dtype=bool))
    return truth, TargetTruth(t=t, ids=(5,), xy=np.tile(TARGET, (k, 1, 1)))


def blocks(t: np.ndarray, values: dict[int, np.ndarray]) -> BlockSeries:
    rows = [(tt, a, v) for a, vv in values.items() for tt, v in zip(t, vv, strict=True)]
    rows.sort(key=lambda r: r[0])
    return BlockSeries(t=np.array([r[0] for r in rows]), ids=np.array([r[1] for r in rows]),
                       values=np.array([r[2] for r in rows]))


def test_one_time_summary_against_hand_computed_values() -> None:
    truth, targets = recording()
    cfg = LocalizationConfig(models={i: MODEL for i in range(3)}, transient=1.0)
    p_true = np.linalg.inv(sum(np.linalg.inv(lc.measurement_covariance(MODEL, p, TARGET)) for p in POS))
    np.testing.assert_allclose(central_covariance(truth, targets, 5, cfg)[-1], p_true, rtol=1e-12, atol=1e-18)
    k = truth.t.size
    pv = np.array([p_true[0, 0], p_true[0, 1], p_true[1, 1]])
    est = blocks(truth.t, {0: np.tile(TARGET + np.array([0.003, 0.004]), (k, 1)), 1: np.tile(TARGET, (k, 1)),
                           2: np.tile(TARGET, (k, 1))})
    cov = blocks(truth.t, {0: np.tile(pv, (k, 1)), 1: np.tile(pv * 1.02, (k, 1)), 2: np.tile(pv * 1.1, (k, 1))})
    out = localization_summary(truth, targets, {5: est}, {5: cov}, cfg)
    tgt = out["targets"][0]
    a = {r["id"]: r for r in tgt["agents"]}
    assert a[0]["final_error_m"] == pytest.approx(0.005) and a[1]["final_error_m"] == 0.0
    assert a[0]["P_rel_error_final"] == pytest.approx(0.0, abs=1e-12)
    assert a[1]["P_rel_error_final"] == pytest.approx(0.02, rel=1e-9) and a[1]["P_within_tolerance_fraction"] == 1.0
    assert a[2]["P_within_tolerance_fraction"] == 0.0 and a[2]["P_within_tolerance_from_s"] is None
    assert a[1]["P_within_tolerance_from_s"] == pytest.approx(1.0)
    assert tgt["det_P_central_final"] == pytest.approx(np.linalg.det(p_true))
    assert tgt["spread"] == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(tgt["gaps_deg"], [60.0, 60.0, 240.0])
    np.testing.assert_allclose(tgt["range_rel_error"], 0.0, atol=1e-12)
    assert tgt["error_bound_m"] == pytest.approx(0.005)


def test_kalman_central_reaches_the_riccati_steady_state() -> None:
    truth, targets = recording(k=400, dt=0.05)
    q = np.diag([5e-6, 5e-6])
    cfg = LocalizationConfig(models={i: MODEL for i in range(3)}, scheme="kalman", q={5: [5e-6, 0.0, 5e-6]},
                             sample_dt=0.05)
    pc = central_covariance(truth, targets, 5, cfg)
    info = sum(lc.information(MODEL, p, TARGET).Y for p in POS) / 0.05  # density
    steady = solve_continuous_are(np.zeros((2, 2)), np.eye(2), q, np.linalg.inv(info))
    np.testing.assert_allclose(pc[-1], steady, rtol=1e-3, atol=1e-12)
    assert np.linalg.det(pc[0]) > np.linalg.det(pc[-1])  # from the one-time start down to the filter's


def test_geometry_and_groups_of_two_targets() -> None:
    g = bearing_geometry(np.array([[1.0, 0.0], [0.0, 2.0]]), np.zeros(2), [1.0, 1.0])
    np.testing.assert_allclose(g["bearings_deg"], [0.0, 90.0])
    assert g["spread"] == pytest.approx(0.0, abs=1e-12) and g["range_rel_error"] == pytest.approx([0.0, 1.0])
    k = 20
    t = np.arange(k) * 0.1
    pos = np.array([[0.0, 0.1], [0.1, 0.0], [3.0, 0.1]])
    truth = GroundTruth(t=t, ids=np.array([0, 1, 2]), x=np.tile(pos[:, 0], (k, 1)), y=np.tile(pos[:, 1], (k, 1)),
                        theta=np.zeros((k, 3)), active=np.ones((k, 3), dtype=bool))
    targets = TargetTruth(t=t, ids=(1, 2), xy=np.tile(np.array([[0.0, 0.0], [3.0, 0.0]]), (k, 1, 1)))
    est = {j: blocks(t, {0: np.tile(targets.xy[0, c], (k, 1))}) for c, j in enumerate((1, 2))}
    out = localization_summary(truth, targets, est, {}, LocalizationConfig(models={i: MODEL for i in range(3)}))
    assert [x["group"] for x in out["targets"]] == [[0, 1], [2]]
    with pytest.raises(MetricsError, match="scheme"):
        LocalizationConfig(models={0: MODEL}, scheme="batch")
    with pytest.raises(MetricsError, match="target 9"):
        central_covariance(truth, targets, 9, LocalizationConfig(models={0: MODEL}))
    assert math.isfinite(out["targets"][0]["spread"])


def test_plots_are_written(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from swarm_sim_pkg import plots

    truth, targets = recording()
    k = truth.t.size
    cfg = LocalizationConfig(models={i: MODEL for i in range(3)})
    est = blocks(truth.t, {i: np.tile(TARGET, (k, 1)) for i in range(3)})
    cov = blocks(truth.t, {i: np.tile([2e-6, 0.0, 2e-6], (k, 1)) for i in range(3)})
    a = plots.plot_localization(truth, targets, {5: est}, tmp_path / "loc.png")
    b = plots.plot_localization_uncertainty(truth, targets, {5: est}, {5: cov}, cfg, tmp_path / "unc.png")
    assert a.stat().st_size > 10000 and b.stat().st_size > 10000
