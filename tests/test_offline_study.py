"""scripts/epuck_offline.py, the synchronous study of networks of the agents' own core objects:
it runs, its variants run, and its phase metrics agree with an independent recomputation."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def study(*args: str) -> list[dict]:
    res = subprocess.run([sys.executable, str(ROOT / "scripts" / "epuck_offline.py"), *args],
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-3000:]
    return [json.loads(line) for line in res.stdout.splitlines() if line.strip()]


def recompute(poses: np.ndarray, f_star: np.ndarray, h: float, scale: float) -> tuple[float, float, float]:
    """e in the scenario's unit, centroid error (m), relative covariance error of the robots that
    are on, from their poses with numpy alone (reference points, mean, population covariance)."""
    on = poses[:, 3] > 0.5
    th = poses[on, 2]
    r = poses[on, :2] + h * np.column_stack([np.cos(th), np.sin(th)])
    mu, cov = r.mean(axis=0), np.cov(r.T, bias=True)
    second = cov + np.outer(mu, mu)
    f = np.array([mu[0], mu[1], second[0, 0], second[0, 1], second[1, 1]])
    unit = 1.0 / np.array([scale, scale, scale**2, scale**2, scale**2])  # scale: metres per unit
    e = np.linalg.norm((f - f_star) * unit) / np.linalg.norm(f_star * unit)
    mu_s = f_star[:2]
    cov_s = np.array([[f_star[2], f_star[3]], [f_star[3], f_star[4]]]) - np.outer(mu_s, mu_s)
    return float(e), float(np.linalg.norm(mu - mu_s)), float(np.linalg.norm(cov - cov_s) / np.linalg.norm(cov_s))


@pytest.mark.slow
def test_the_demo_loop_converges_and_its_summary_is_that_of_its_poses(tmp_path: Path) -> None:
    """The summary's and the trace's errors against a recomputation from the true poses the
    script wrote (``--poses``), not against its own arrays."""
    trace, poses_csv = tmp_path / "trace-{seed}.csv", tmp_path / "poses-{seed}.csv"
    out = study("--seeds", "1", "--phases", "40", "20", "20", "--trace", str(trace), "--poses", str(poses_csv))
    d = out[0]
    assert d["seed"] == 1 and d["controller"] == "first_order_central"
    rows = np.loadtxt(tmp_path / "trace-1.csv", delimiter=",")
    poses = np.loadtxt(tmp_path / "poses-1.csv", delimiter=",")
    assert rows.shape == (800, 7) and poses.shape[0] == 800  # 80 s at 10 Hz
    n = (poses.shape[1] - 2) // 4
    assert n >= 4 and poses.shape[1] == 2 + 4 * n
    np.testing.assert_allclose(poses[:, 0], rows[:, 0], atol=1e-9)  # the same steps
    np.testing.assert_array_equal(poses[:, 1], rows[:, 1])  # in the same phases
    h, scale = d["ref_offset"], d["length_scale"]
    f_stars = [np.asarray(f) for f in d["f_star"]]
    per_step = np.array([recompute(poses[k, 2:].reshape(n, 4), f_stars[int(poses[k, 1])], h, scale)
                         for k in range(len(poses))])
    # every trace row: e, the centroid and the covariance errors (written with 6 significant digits)
    np.testing.assert_allclose(rows[:, 2], per_step[:, 0], rtol=6e-6, atol=1e-9)
    np.testing.assert_allclose(rows[:, 3], per_step[:, 1], rtol=6e-6, atol=1e-9)
    np.testing.assert_allclose(rows[:, 4], per_step[:, 2], rtol=6e-6, atol=1e-9)
    assert per_step[0, 0] > 0.3  # the start is far from goal 1
    for p, end in enumerate((400, 600, 800)):
        ph = d[f"phase{p}"]
        e, cen, cov = per_step[end - 1]
        assert ph["final_error_pct"] == pytest.approx(100 * e, abs=0.006)  # rounded to 0.01 %
        assert ph["centroid_mm"] == pytest.approx(1000 * cen, abs=0.06)  # to 0.1 mm
        assert ph["covariance_pct"] == pytest.approx(100 * cov, abs=0.006)
        # settled at 2 %: the first step of the phase after which e stays at or below 2 %
        e_ph = per_step[end - (400 if p == 0 else 200):end, 0]
        if ph["settle_s"] is None:
            assert e_ph[-1] > 0.02
        else:
            bad = np.flatnonzero(e_ph > 0.02)
            assert ph["settle_s"] == pytest.approx(0.1 * (bad[-1] + 1) if bad.size else 0.0, abs=0.051)
    assert d["phase0"]["final_error_pct"] < 1.0 and d["phase0"]["accept_s"] is not None


@pytest.mark.slow
@pytest.mark.parametrize("variant", [["--sensing", "camera"], ["--estimate", "lagged"], ["--estimate", "central"],
                                     ["--output", "neighbourhood", "--diff-noise", "1e-4"],
                                     ["--deadband", "0.01", "--warmup", "3"], ["--exchange", "plain"]])
def test_variants_run(variant: list[str]) -> None:
    d = study("--seeds", "2", "--phases", "4", "2", "2", *variant)[0]
    assert all(np.isfinite(d[f"phase{p}"]["final_error_pct"]) for p in range(3))
