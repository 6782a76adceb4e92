"""Tests for the ``swarm localize`` command line (swarm_agent_pkg.tools.localize_cli), run as a real process.

The expected values are recomputed here from the JSON's own positions with numpy and the
thesis's formulas (R_i = Rot diag(f_r, alpha f_r) Rot^T, f_r(r) = a2 (r - a1)^2 + a0; range-only
Y_i = h h^T / f_r), not with the core's functions.
"""

from __future__ import annotations

import inspect
import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from cli_run import Result, run_tool, write

from swarm_agent_pkg.core.estimators import ConsensusEstimator, EstimatorState
from swarm_agent_pkg.core.localization import simulate_localization

FIG6_2 = "# thesis Fig 6.2\n88.73 106.76\n89.05 75.98   # a comment\n\n99.94 77.93 rb\n"
THESIS = {"a0": 0.3528, "a1": 15.625, "a2": 0.0008, "alpha": 5.0}


def localize(*args: str | Path) -> Result:
    return run_tool("localize_cli", *args)


def f_r(m: dict[str, Any], r: float) -> float:
    return float(m["a2"] * (r - m["a1"]) ** 2 + m["a0"])


def info(m: dict[str, Any], p: np.ndarray, x: np.ndarray, x_lin: np.ndarray | None = None) -> np.ndarray:
    """The information Y_i of a sensor at p about a target at x (thesis 6.3-6.7), from scratch."""
    d = p - x
    r, th = math.hypot(*d), math.atan2(d[1], d[0])
    if m["kind"] == "range_bearing":
        rot = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
        cov = rot @ np.diag([f_r(m, r), m["alpha"] * f_r(m, r)]) @ rot.T
        return np.asarray(np.linalg.inv(cov))
    assert x_lin is not None
    h = (x_lin - p) / np.linalg.norm(x_lin - p)
    return np.asarray(np.outer(h, h) / f_r(m, r))


def spread(sensors: np.ndarray, x: np.ndarray) -> float:
    th = np.arctan2(sensors[:, 1] - x[1], sensors[:, 0] - x[0])
    return float(abs(np.exp(2j * th).sum()) / len(th))


@pytest.fixture(scope="module")
def fig62(tmp_path_factory: pytest.TempPathFactory) -> tuple[Result, Path]:
    """Fig 6.2's three sensors and moving target, one-time fusion, 3 s with --out (two short runs)."""
    d = tmp_path_factory.mktemp("fig62")
    sensors = write(d, "fig62.txt", FIG6_2)
    out = d / "out"
    return localize("--sensors", sensors, "--target", "100,100", "--velocity", "0.1,0.1", "--q", "0.05,0.05",
                    "--duration", "3", "--dt", "0.01", "--seed", "4", "--out", out), out


def test_json_fields_and_their_consistency(fig62: tuple[Result, Path]) -> None:
    res, _ = fig62
    assert res.code == 0, res.err
    d = res.out
    assert d is not None
    assert d["n"] == 3 and d["scheme"] == "onetime" and d["cost"] == "det" and d["gain"] == 20.0
    assert d["duration_s"] == 3.0 and d["dt_s"] == 0.01 and d["seed"] == 4 and d["steps"] == 300
    assert d["radius"] is None and d["linearize"] is None
    assert d["models"] == [{"kind": "range_bearing", **THESIS, "range_max": None}] * 3
    core = inspect.signature(simulate_localization).parameters  # the command's defaults are the core's
    assert {k: d["consensus"][k] for k in ("gamma", "kp", "ki")} == {k: core[k].default for k in ("gamma", "kp", "ki")}
    assert d["consensus"]["spectral_radius"] < 1.0
    assert d["sensors_start"] == [[88.73, 106.76], [89.05, 75.98], [99.94, 77.93]]
    assert d["targets_start"] == [[100.0, 100.0]] and d["velocities"] == [[0.1, 0.1]] and d["q"] == [[0.05, 0.05]]
    sensors, xt = np.array(d["sensors_final"]), np.array(d["target_final"])
    assert d["targets_final"] == [d["target_final"]]
    assert sensors.shape == (3, 2) and not np.allclose(sensors, d["sensors_start"])  # gain 20: they moved
    # the target drifts at 0.1, 0.1 with noise 0.05 per s: 3 s take it about 0.3, 0.3 (+- 0.4 each)
    assert np.all(np.abs(xt - 100.3) < 1.5)
    # every derived number from the JSON's own positions and matrices
    p_i, pc = np.array(d["P_final"]), np.array(d["P_central_final"])
    assert p_i.shape == (3, 2, 2) and pc.shape == (2, 2)
    assert d["det_P_final"] == pytest.approx([np.linalg.det(p) for p in p_i], rel=1e-9)
    assert d["det_P_central_final"] == pytest.approx(np.linalg.det(pc), rel=1e-9)
    assert d["P_rel_error_final"] == pytest.approx(
        max(np.linalg.norm(p - pc) / np.linalg.norm(pc) for p in p_i), rel=1e-9)
    est = np.array(d["estimates_final"])
    assert d["estimate_error_final"] == pytest.approx(np.linalg.norm(est - xt, axis=1).tolist(), rel=1e-9)
    rel = sensors - xt
    assert d["bearings_deg"] == pytest.approx(np.degrees(np.arctan2(rel[:, 1], rel[:, 0])).tolist(), abs=1e-9)
    assert d["spread"] == pytest.approx(spread(sensors, xt), abs=1e-12)
    r = np.linalg.norm(rel, axis=1)
    assert d["ranges_final"] == pytest.approx(r.tolist(), rel=1e-12)
    assert d["range_error_rel"] == pytest.approx(float(np.max(np.abs(r - 15.625) / 15.625)), rel=1e-12)
    # the centralized P is (sum_i Y_i)^-1 at the final positions, recomputed from the thesis's model
    m = d["models"][0]
    total = sum(info(m, s, xt) for s in sensors)
    assert pc == pytest.approx(np.linalg.inv(total), rel=1e-9)
    # the decentralized P_i agree with it, and the estimates are within a few sigma of the truth
    assert d["P_rel_error_final"] < 0.1
    assert max(d["estimate_error_final"]) < 4.0 * math.sqrt(np.linalg.eigvalsh(pc)[1])
    assert d["per_target"] == [{k: d[k] for k in d["per_target"][0]}]
    assert set(d["per_target"][0]) >= {"target_final", "estimates_final", "P_final", "P_central_final", "spread"}


def test_out_writes_the_files_and_the_csv_matches(fig62: tuple[Result, Path]) -> None:
    res, out = fig62
    d = res.out
    assert d is not None
    names = {"json": "localize.json", "csv": "localize.csv", "trajectories": "trajectories.png",
             "uncertainty": "uncertainty.png", "static_vs_mobile": "static_vs_mobile.png"}
    assert d["files"] == {k: str(out / v) for k, v in names.items()}
    for k in ("trajectories", "uncertainty", "static_vs_mobile"):
        png = out / names[k]
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    assert json.loads((out / "localize.json").read_text()) == d
    csv = out / "localize.csv"
    header = csv.read_text().splitlines()[0].split(",")
    n = 3
    assert header == (["t_s", "target_0_x", "target_0_y"] + [f"sensor_{i}_{c}" for i in range(n) for c in "xy"]
                      + [c for i in range(n) for c in (f"est_0_{i}_x", f"est_0_{i}_y", f"detP_0_{i}")]
                      + ["detP_central_0"])
    rows = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert rows.shape == (301, 3 + 2 * n + 3 * n + 1)
    assert np.allclose(rows[:, 0], np.arange(301) * 0.01, atol=1e-9)
    last = rows[-1]
    assert last[1:3] == pytest.approx(d["target_final"], rel=1e-9)
    assert last[3:9] == pytest.approx(np.ravel(d["sensors_final"]), rel=1e-9)
    est = last[9:18].reshape(n, 3)
    assert est[:, :2] == pytest.approx(np.array(d["estimates_final"]), rel=1e-9)
    assert est[:, 2] == pytest.approx(d["det_P_final"], rel=1e-8)
    assert last[18] == pytest.approx(d["det_P_central_final"], rel=1e-8)
    assert np.all(np.isnan(rows[0, 9:18]))  # one-time: no agent has fused anything at t = 0
    assert np.allclose(rows[:, 3:9][0], np.ravel(d["sensors_start"]))


def test_static_run_keeps_the_sensors_and_its_p_is_the_information_at_the_start(fig62: tuple[Result, Path]) -> None:
    res, _ = fig62
    d = res.out
    assert d is not None
    s = d["static_run"]
    assert s["gain"] == 0.0
    # same seed, same draws: the same target path; the sensors stayed at their starts
    assert s["target_final"] == pytest.approx(d["target_final"], rel=1e-12)
    assert s["sensors_final"] == d["sensors_start"]
    xt = np.array(s["target_final"])
    total = sum(info(d["models"][0], np.array(p), xt) for p in d["sensors_start"])
    assert s["det_P_central_final"] == pytest.approx(1.0 / np.linalg.det(total), rel=1e-9)
    assert len(s["det_P_final"]) == 3 and len(s["estimate_error_final"]) == 3
    assert s["per_target"][0]["det_P_central_final"] == s["det_P_central_final"]


def test_kalman_run_agrees_with_the_central_filter(tmp_path: Path) -> None:
    res = localize("--sensors", write(tmp_path, "s.txt", FIG6_2), "--target", "100,100", "--velocity", "0.1,0.1",
                   "--q", "0.05,0.05", "--scheme", "kalman", "--cost", "trace", "--duration", "3", "--dt", "0.01")
    assert res.code == 0, res.err
    d = res.out
    assert d is not None
    assert d["scheme"] == "kalman" and d["cost"] == "trace"
    p_i, pc = np.array(d["P_final"]), np.array(d["P_central_final"])
    assert d["det_P_final"] == pytest.approx([np.linalg.det(p) for p in p_i], rel=1e-9)
    # the filter has integrated 300 samples: far below one sample's (sum Y)^-1, and the agents agree
    one_sample = np.linalg.inv(sum(info(d["models"][0], np.array(s), np.array(d["target_final"]))
                                   for s in d["sensors_final"]))
    assert np.linalg.det(pc) < 0.01 * np.linalg.det(one_sample)
    assert d["P_rel_error_final"] < 0.1
    assert max(d["estimate_error_final"]) < 0.5


HETEROGENEOUS = ("88.73 106.76 rb a2=0.5\n89.05 75.98 range_bearing alpha=3 range_max=inf\n"
                 "99.94 77.93 ro a1=10   # range-only\n")


def test_range_only_sensor_with_linearize_and_two_targets(tmp_path: Path) -> None:
    sensors = write(tmp_path, "het.txt", HETEROGENEOUS)
    res = localize("--sensors", sensors, "--target", "100,100", "--target", "95,92", "--velocity", "-0.1,0.1",
                   "--linearize", "100,100", "--gain", "0", "--duration", "1", "--dt", "0.01")
    assert res.code == 0, res.err
    d = res.out
    assert d is not None
    assert d["models"] == [{"kind": "range_bearing", **THESIS, "a2": 0.5, "range_max": None},
                           {"kind": "range_bearing", **THESIS, "alpha": 3.0, "range_max": None},
                           {"kind": "range_only", **THESIS, "a1": 10.0, "alpha": None, "range_max": None}]
    assert d["linearize"] == [100.0, 100.0] and d["velocities"] == [[-0.1, 0.1], [-0.1, 0.1]]
    assert len(d["targets_final"]) == 2 and len(d["per_target"]) == 2
    assert d["sensors_final"] == d["sensors_start"]  # gain 0
    x_lin = np.array([100.0, 100.0])
    for j, tj in enumerate(d["per_target"]):
        xt = np.array(d["targets_final"][j])
        total = sum(info(m, np.array(s), xt, x_lin) for m, s in zip(d["models"], d["sensors_final"], strict=True))
        assert tj["P_central_final"] == pytest.approx(np.linalg.inv(total), rel=1e-9)
        assert all(e is not None for e in tj["estimates_final"])
        assert tj["P_rel_error_final"] < 0.3
    # the first target, where the range-only sensor is linearised, is found within a few sigma
    assert max(d["estimate_error_final"]) < 4.0 * math.sqrt(np.linalg.eigvalsh(d["P_central_final"])[1])
    assert d["range_error_rel"] == pytest.approx(
        max(abs(r - a1) / a1 for r, a1 in zip(d["ranges_final"], (15.625, 15.625, 10.0), strict=True)), rel=1e-12)


def test_range_only_sensor_without_linearize_uses_its_estimate(tmp_path: Path) -> None:
    """Without --linearize the range-only agent waits for an estimate from the consensus, then
    linearises there; the centralized P linearises at the true target."""
    res = localize("--sensors", write(tmp_path, "het.txt", HETEROGENEOUS), "--target", "100,100", "--gain", "0",
                   "--duration", "1", "--dt", "0.01")
    assert res.code == 0, res.err
    d = res.out
    assert d is not None and d["linearize"] is None
    xt = np.array(d["target_final"])
    total = sum(info(m, np.array(s), xt, xt) for m, s in zip(d["models"], d["sensors_final"], strict=True))
    assert d["P_central_final"] == pytest.approx(np.linalg.inv(total), rel=1e-9)
    assert all(e is not None for e in d["estimates_final"]) and d["P_rel_error_final"] < 0.3
    assert max(d["estimate_error_final"]) < 4.0 * math.sqrt(np.linalg.eigvalsh(d["P_central_final"])[1])


def test_consensus_spectral_radius_is_that_of_the_core_estimator(tmp_path: Path) -> None:
    """The JSON's spectral radius against the core's PI estimator, linearised by unit inputs here."""
    res = localize("--sensors", write(tmp_path, "s.txt", FIG6_2), "--target", "100,100", "--duration", "0.05",
                   "--consensus", "8,30,2")
    assert res.code == 0, res.err
    d = res.out
    assert d is not None
    n, dt = 3, 0.01
    est = ConsensusEstimator("PI", 8.0, 1, cap=False)
    m = np.zeros((2 * n, 2 * n))
    for c in range(2 * n):
        x = np.zeros(2 * n)
        x[c] = 1.0
        for i in range(n):
            msgs = np.array([[x[k], x[n + k]] for k in range(n) if k != i])
            s = est.step(EstimatorState(w=np.array([x[n + i]]), v=np.array([x[i]])), np.zeros(1), msgs,
                         30.0 * np.ones(n - 1), dt, b=2.0 * np.ones(n - 1))
            m[i, c], m[n + i, c] = s.v[0], s.w[0]
    ev = np.linalg.eigvals(m)
    ev = ev[np.abs(ev - 1.0) > 1e-12]  # the conserved network sum of w (the forgetting of the sum of v stays)
    assert d["consensus"]["spectral_radius"] == pytest.approx(float(np.max(np.abs(ev))), rel=1e-9)
    assert d["consensus"]["min_real_eigenvalue"] == pytest.approx(float(np.min(ev.real)), rel=1e-9)


@pytest.mark.slow
def test_four_sensors_spread_to_the_optimal_geometry_at_the_sweet_spot(tmp_path: Path) -> None:
    """Issue 12's acceptance: four identical range-bearing sensors end with spread <= 0.1, ranges within 10 %.

    The issue's command as it stands, with the core's default consensus gains (10, 10, 10).
    """
    rng = np.random.default_rng(2024)
    r, th = rng.uniform(6.0, 30.0, 4), rng.uniform(-math.pi, math.pi, 4)
    start = np.column_stack([100.0 + r * np.cos(th), 100.0 + r * np.sin(th)])
    sensors = write(tmp_path, "four.txt", "".join(f"{x:.2f} {y:.2f}\n" for x, y in start))
    res = localize("--sensors", sensors, "--target", "100,100", "--gain", "1000", "--duration", "100",
                   "--dt", "0.02")
    assert res.code == 0, res.err
    d = res.out
    assert d is not None
    x0 = np.array([100.0, 100.0])
    p0 = np.array(d["sensors_start"])
    # the start is far from the optimum (so the end cannot be it by accident) ...
    assert spread(p0, x0) > 0.5
    assert np.max(np.abs(np.linalg.norm(p0 - x0, axis=1) - 15.625)) / 15.625 > 0.3
    # ... and the end is at it, recomputed from the final positions
    p1 = np.array(d["sensors_final"])
    assert d["target_final"] == [100.0, 100.0]
    assert spread(p1, x0) <= 0.1 and d["spread"] == pytest.approx(spread(p1, x0), abs=1e-12)
    assert np.all(np.abs(np.linalg.norm(p1 - x0, axis=1) - 15.625) <= 0.1 * 15.625)
    assert d["range_error_rel"] <= 0.1
    # and the agents' P_i are the centralized one
    assert d["P_rel_error_final"] < 0.05


@pytest.mark.parametrize(
    ("text", "args", "message"),
    [
        ("1 2\n3 x\n", [], r"s.txt: line 2: expected a finite number for the position, got 'x'"),
        ("1 2\n\n# c\n3\n", [], r"s.txt: line 4: expected 'x y \[model\] \[key=value \.\.\.\]', got '3'"),
        ("1 2 laser\n", [], r"s.txt: line 1: unknown sensor model 'laser'"),
        ("1 2 rb a3=1\n", [], r"s.txt: line 1: unknown parameter 'a3' in 'a3=1'"),
        ("1 2 rb a0=1 a0=2\n", [], r"s.txt: line 1: parameter 'a0' given twice \('a0=2'\)"),
        ("1 2\n1 3 ro alpha=2\n", ["--linearize", "100,100"], r"s.txt: line 2: 'alpha=2': alpha .* not range_only"),
        ("1 2 rb a0=-1\n", [], r"s.txt: line 1: 'a0=-1': a0: expected a finite number > 0, got -1"),
        ("1 2 rb a1=x\n", [], r"s.txt: line 1: expected a number in 'a1=x'"),
        ("1 2 rb 5\n", [], r"s.txt: line 1: expected key=value after the model, got '5'"),
        ("# nothing\n\n", [], r"s.txt: no sensors"),
        ("100 100\n", [], r"s.txt: line 1: the sensor at 100 100 sits on target 0's start"),
        ("1 2\n", ["--target", "1,2,3"],
         r"argument --target: expected X,Y: 2 comma-separated finite numbers, got '1,2,3'"),
        ("1 2\n", ["--target", "a,b"], r"argument --target: expected X,Y"),
        ("1 2\n", ["--target", "nan,1"], r"argument --target: expected X,Y"),
        ("1 2\n", ["--target", "5,5", "--target", "7,7", "--velocity", "1,1", "--velocity", "2,2", "--velocity", "3,3"],
         r"--velocity: expected once for all targets or once per target \(2\), got 3"),
        ("1 2\n", ["--q", "-1,0"], r"argument --q: expected QX,QY: 2 comma-separated finite numbers >= 0"),
        ("1 2\n", ["--consensus", "10,0,1"], r"argument --consensus: expected GAMMA,KP,KI"),
        ("1 2\n", ["--scheme", "ekf"], r"argument --scheme: invalid choice: 'ekf'"),
        ("1 2\n", ["--gain", "-1"], r"argument --gain: expected a gain in \[0, 1e\+09\], got '-1'"),
        ("1 2\n", ["--dt", "0"], r"argument --dt: expected a time step in \(0, 1\] s, got '0'"),
        ("1 2\n", ["--duration", "0.001"], r"--duration: expected at least one step"),
        ("1 2\n", ["--duration", "3600", "--dt", "0.001"], r"--duration / --dt: expected at most 200000 steps"),
    ],
)
def test_bad_input_exits_2_with_the_reason(tmp_path: Path, text: str, args: list[str], message: str) -> None:
    extra = [] if "--target" in args else ["--target", "100,100"]
    res = localize("--sensors", write(tmp_path, "s.txt", text), *extra, *args)
    assert res.code == 2 and res.out is None
    assert "error" in res.err and "Traceback" not in res.err
    assert re.search(message, res.err), res.err


def test_unstable_consensus_is_refused_and_ringing_warned(tmp_path: Path) -> None:
    """The thesis's consensus gains 10, 50, 0.5 on four sensors: unstable at 0.02 s, ringing at 0.01 s."""
    four = write(tmp_path, "four.txt", "108 93\n95 112\n80 96\n103 84\n")
    res = localize("--sensors", four, "--target", "100,100", "--dt", "0.02", "--consensus", "10,50,0.5")
    assert res.code == 2 and res.out is None
    # complete graph of 4: the mode lambda = 4 has exp(-0.2) - (1 - exp(-0.2)) / 10 * 50 * 4 = -2.81
    assert re.search(r"--dt 0.02 with --consensus 10,50,0.5: the PI consensus of the n = 4 sensors diverges .*"
                     r"spectral radius 2.806 >= 1.*largest stable --dt is about 0.01\d* s", res.err), res.err
    res = localize("--sensors", four, "--target", "100,100", "--dt", "0.01", "--duration", "0.05",
                   "--consensus", "10,50,0.5")
    assert res.code == 0, res.err
    assert "warning" in res.err and "rings" in res.err and "-0.998" in res.err
    assert res.out is not None and res.out["consensus"]["min_real_eigenvalue"] < -0.99


def test_a_lone_sensor_fuses_only_its_own_readings(tmp_path: Path) -> None:
    """One static range-bearing sensor: its P_i is its own measurement's covariance, computed here
    from (6.3-6.4) at its range, with the range variance along the line of sight (the agent's own
    within 3 %: it evaluates R about its noisy estimate, (6.31); the centralized one exactly)."""
    res = localize("--sensors", write(tmp_path, "one.txt", "90 100\n"), "--target", "100,100", "--gain", "0",
                   "--duration", "2", "--dt", "0.02")
    assert res.code == 0, res.err
    f = 0.0008 * (10.0 - 15.625) ** 2 + 0.3528
    np.testing.assert_allclose(res.out["P_final"][0], [[f, 0.0], [0.0, 5.0 * f]], rtol=0.03, atol=0.03 * f)
    np.testing.assert_allclose(res.out["P_central_final"], [[f, 0.0], [0.0, 5.0 * f]], rtol=1e-9, atol=1e-12)
