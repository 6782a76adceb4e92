"""Tests for the Ch. 3 study: core numerics (core.weights_study) and the weights-study tool."""

from __future__ import annotations

import csv
import json
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from swarm_agent_pkg.core.graph import laplacian, spectrum
from swarm_agent_pkg.core.graph_models import random_ring_radius_graph, ring_distances, ring_lattice
from swarm_agent_pkg.core.weights import inverse_degree
from swarm_agent_pkg.core.weights_study import fast_spectrum, fig3_2c, fig3_3, fig3_5, fig3_8
from swarm_agent_pkg.tools.weights_study import main

FIGS = ("fig3_2c", "fig3_3", "fig3_5", "fig3_8")


def np_tau(w: np.ndarray) -> float:
    ev = np.linalg.eigvalsh(np.diag(w.sum(axis=1)) - w)
    return float(ev[-1] / ev[1])


def read_csv(path: Path) -> dict[str, np.ndarray]:
    with path.open() as fh:
        rows = list(csv.reader(fh))
    data = np.array([[float(v) for v in r] for r in rows[1:]])
    return {c: data[:, i] for i, c in enumerate(rows[0])}


def test_fast_spectrum_matches_graph_spectrum() -> None:
    rng = np.random.default_rng(0)
    g = random_ring_radius_graph(120, 25.0, rng)
    for w in (g.adjacency, g.adjacency * ring_distances(g.angles), inverse_degree(g.adjacency)):
        sp = spectrum(laplacian(w))
        l2, lmax = fast_spectrum(w.copy())
        assert l2 == pytest.approx(sp.lambda2, rel=1e-10)
        assert lmax == pytest.approx(sp.lambda_max, rel=1e-10)
    two = np.zeros((4, 4))
    two[0, 1] = two[1, 0] = two[2, 3] = two[3, 2] = 1.0
    assert fast_spectrum(two)[0] == 0.0


def test_fig3_2c_against_numpy() -> None:
    n = 24
    t = fig3_2c(n=n, k_halves=[1, 3, 6, 11])
    for h, te, td, to, ton in zip(
        t.column("k_half"),
        t.column("tau_equal"),
        t.column("tau_distance"),
        t.column("tau_optimal"),
        t.column("tau_optimal_nonnegative"),
        strict=True,
    ):
        a = ring_lattice(n, 2 * int(h))
        idx = np.arange(n)
        off = np.abs(idx[:, None] - idx[None, :])
        off = np.minimum(off, n - off)
        assert te == pytest.approx(np_tau(a), rel=1e-9)
        assert td == pytest.approx(np_tau(a * off), rel=1e-9)
        assert to <= ton + 1e-9 <= te + 2e-9
    np.testing.assert_allclose(t.column("speedup_optimal"), t.column("tau_equal") / t.column("tau_optimal"))


def test_monte_carlo_points_are_reproducible_and_executor_independent() -> None:
    kw = {"n": 60, "radii_deg": [30.0, 60.0], "samples": 3, "seed": 5}
    a = fig3_3(**kw)  # type: ignore[arg-type]
    with ThreadPoolExecutor(2) as ex:
        b = fig3_3(**kw, executor=ex)  # type: ignore[arg-type]
    np.testing.assert_array_equal(a.data, b.data)
    c = fig3_3(**{**kw, "seed": 6})  # type: ignore[arg-type]
    assert np.any(a.data != c.data)


def test_fig3_3_rows_are_consistent() -> None:
    t = fig3_3(n=80, radii_deg=[20.0, 45.0, 90.0], samples=5, seed=1)
    for stem in ("equal", "distance", "inverse_degree"):
        assert np.all(t.column(f"tau_{stem}_mean") >= 1.0)
        assert np.all(t.column(f"tau_{stem}_std") >= 0.0)
    # denser graphs converge faster
    assert np.all(np.diff(t.column("tau_equal_mean")) < 0)
    # mean degree ~ 2 r / 360 (n - 1)
    np.testing.assert_allclose(t.column("mean_degree"), 2 * t.column("radius_deg") / 360 * 79, rtol=0.2)


def test_fig3_5_and_fig3_8_rows_are_consistent() -> None:
    t5 = fig3_5(n=100, mean_degree=10, peaks=[5.0, 20.0, 40.0], trials=3, seed=2)
    assert np.all(np.abs(t5.column("peak_nodes") - t5.column("peak")) <= 1)
    assert np.all(t5.column("min_degree") <= 10) and np.all(t5.column("max_degree") >= 10)
    # inverse degree helps most on the broadest histogram
    assert t5.column("ratio_mean")[0] > t5.column("ratio_mean")[-1] > 0.9
    t8 = fig3_8(n=40, k=6, ps=[0.0, 0.05, 1.0], samples=3, seed=3)
    lat = np_tau(ring_lattice(40, 6))
    # p = 0: the lattice, where inverse degree is equal weighting
    assert t8.column("tau_equal_mean")[0] == pytest.approx(lat, rel=1e-9)
    assert t8.column("tau_inverse_degree_mean")[0] == pytest.approx(lat, rel=1e-9)
    assert t8.column("tau_equal_std")[0] == pytest.approx(0.0, abs=1e-9)
    assert t8.column("tau_equal_mean")[-1] < lat  # rewiring speeds consensus up


def test_quick_study_writes_consistent_files(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "study"
    assert main(["--out", str(out), "--quick", "--seed", "4"]) == 0
    err = capsys.readouterr().err
    assert "fig3_3: point 1/3" in err and "all done" in err
    for name in FIGS:
        png = (out / f"{name}.png").read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    c = read_csv(out / "fig3_2c.csv")
    assert np.all(c["tau_optimal"] <= c["tau_optimal_nonnegative"] + 1e-9)
    assert np.all(c["tau_optimal_nonnegative"] <= c["tau_equal"] + 1e-9)
    assert np.all(c["tau_optimal"] >= 1.0 - 1e-9)
    np.testing.assert_allclose(c["speedup_distance"], c["tau_equal"] / c["tau_distance"], rtol=1e-8)
    c3 = read_csv(out / "fig3_3.csv")
    assert set(c3["radius_deg"]) == {15.0, 30.0, 60.0}
    assert np.all(c3["tau_equal_mean"] >= 1.0)
    c5 = read_csv(out / "fig3_5.csv")
    assert np.all(c5["tau_inverse_degree_mean"] >= 1.0)
    c8 = read_csv(out / "fig3_8.csv")
    assert np.all(np.diff(c8["p"]) > 0)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["seed"] == 4 and summary["quick"] is True
    assert set(summary["figures"]) == set(FIGS)
    rows = summary["figures"]["fig3_2c"]["rows"]
    assert [r["tau_equal"] for r in rows] == pytest.approx(list(c["tau_equal"]), rel=1e-9)


def test_only_and_seed_reproducibility(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for d in ("a", "b"):
        assert main(["--out", str(tmp_path / d), "--quick", "--only", "fig3_8", "--seed", "9"]) == 0
    capsys.readouterr()
    assert not (tmp_path / "a" / "fig3_3.csv").exists()
    assert (tmp_path / "a" / "fig3_8.csv").read_text() == (tmp_path / "b" / "fig3_8.csv").read_text()


def test_bad_arguments_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--quick"]) == 2  # argparse's usage errors, as exit codes (swarm_common.cli)
    assert main(["--out", str(tmp_path), "--only", "fig9"]) == 2
    assert main(["--out", str(tmp_path), "--jobs", "0"]) == 2
    capsys.readouterr()


@pytest.mark.parametrize("n", [2, 3, 5, 64])
def test_fast_spectrum_small_and_weighted(n: int) -> None:
    rng = np.random.default_rng(n)
    w = np.triu(rng.uniform(0.1, 2.0, size=(n, n)), 1)
    w = w + w.T
    ev = np.linalg.eigvalsh(np.diag(w.sum(axis=1)) - w)
    l2, lmax = fast_spectrum(w)
    assert l2 == pytest.approx(ev[1], rel=1e-11)
    assert lmax == pytest.approx(ev[-1], rel=1e-11)
    assert np.all(np.diag(w) == 0.0)  # input not modified
