"""Tests for the ``swarm lambda2`` command line (swarm_agent_pkg.tools.lambda2_cli), run as a real process."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from cli_run import Result, run_tool, write

from swarm_agent_pkg.core.connectivity import GAIN_SETS, spectral_radius
from swarm_agent_pkg.tools.weights_cli import InputError, read_edges, read_weighted_edges

FIG4_1 = Path(__file__).resolve().parents[1] / "graphs" / "fig4_1.edges"


def lambda2(*args: str | Path) -> Result:
    return run_tool("lambda2_cli", *args)


def numpy_laplacian(path: Path) -> np.ndarray:
    """The weighted Laplacian of an edge file, read here with numpy (not with the command's parser)."""
    rows = np.atleast_2d(np.loadtxt(path, comments="#"))
    n = int(rows[:, :2].max()) + 1
    a = np.zeros((n, n))
    for r in rows:
        i, j = int(r[0]), int(r[1])
        a[i, j] = a[j, i] = r[2] if r.size > 2 else 1.0
    return np.diag(a.sum(axis=1)) - a


@pytest.fixture(scope="module")
def thesis200(tmp_path_factory: pytest.TempPathFactory) -> tuple[Result, Path]:
    """The thesis's gains at 200 Hz for 60 s on Fig 4.1, with --out (the file's one long run, ~10 s idle).

    The estimates come within 1 % at about 45 s (time constant 8 s): 60 s leaves them within 0.2 %."""
    out = tmp_path_factory.mktemp("thesis200")
    return lambda2(FIG4_1, "--gains", "thesis", "--rate", "200", "--duration", "60", "--out", out), out


def test_lambda2_is_numpys_and_the_fig41_spectrum(thesis200: tuple[Result, Path]) -> None:
    res, _ = thesis200
    assert res.code == 0, res.err
    assert res.out is not None
    ev = np.linalg.eigvalsh(numpy_laplacian(FIG4_1))
    assert res.out["n"] == 5 and res.out["edges"] == 6
    assert res.out["lambda2"] == pytest.approx(ev[1], rel=1e-12)
    assert res.out["spectrum"] == pytest.approx(ev.tolist(), abs=1e-12)
    assert np.round(ev, 2).tolist() == [0.0, 0.83, 2.69, 4.0, 4.48]  # the thesis's Fig 4.1 graph


def test_thesis_gains_converge_at_200hz(thesis200: tuple[Result, Path]) -> None:
    res, _ = thesis200
    d = res.out
    assert d is not None
    lam = d["lambda2"]
    assert d["rate_hz"] == 200.0 and d["duration_s"] == 60.0 and d["gains_name"] == "thesis"
    assert d["gains"] == {"gamma": 25.0, "kp": 50.0, "ki": 10.0, "k1": 6.0, "k2": 1.0, "k3": 20.0, "cap": True,
                         "deflate": False}
    assert len(d["estimates"]) == 5
    for est in d["estimates"] + d["estimates_ratio"]:
        assert est == pytest.approx(lam, rel=0.01)
    assert d["time_to_1pct"] is not None and 0.0 < d["time_to_1pct"] < 60.0
    assert d["time_to_5pct"] <= d["time_to_1pct"]
    assert d["theorem4"] == {"ok": True, "message": None}
    assert d["stable"] is True and 0.99 < d["spectral_radius"] < 1.0 and d["stable_rate_hz"] is None
    assert d["diverged"] is False and d["diverged_at_s"] is None and d["delivered"] == 1.0
    assert "warning" not in res.err


def test_out_writes_png_csv_json(thesis200: tuple[Result, Path]) -> None:
    res, out = thesis200
    d = res.out
    assert d is not None
    png, csv, js = out / "lambda2.png", out / "lambda2.csv", out / "lambda2.json"
    assert d["files"] == {"png": str(png), "csv": str(csv), "json": str(js)}
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    assert json.loads(js.read_text()) == d
    header = csv.read_text().splitlines()[0].split(",")
    n = 5
    assert header == (["t_s", "lambda2_true"] + [f"est_{i}" for i in range(n)] + [f"x_{i}" for i in range(n)]
                      + [f"ratio_{i}" for i in range(n)])
    rows = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert rows.shape == (60 * 200 + 1, 2 + 3 * n)
    assert np.allclose(rows[:, 0], np.arange(rows.shape[0]) / 200.0, atol=1e-9)
    assert np.allclose(rows[:, 1], d["lambda2"], rtol=1e-9)
    est, x, ratio = rows[:, 2 : 2 + n], rows[:, 2 + n : 2 + 2 * n], rows[:, 2 + 2 * n :]
    assert est[-1] == pytest.approx(d["estimates"], rel=1e-8)
    assert ratio[-1] == pytest.approx(d["estimates_ratio"], rel=1e-8)
    # (4.11) recomputed from the x columns, and time_to_1pct recomputed from the est columns
    lap = numpy_laplacian(FIG4_1)
    assert (x[-1] @ lap) / x[-1] == pytest.approx(ratio[-1], rel=1e-6)
    outside = np.flatnonzero(np.any(np.abs(est - d["lambda2"]) > 0.01 * d["lambda2"], axis=1))
    assert d["time_to_1pct"] == pytest.approx(rows[outside[-1] + 1, 0], abs=1e-9)
    # Theorem 4's fixed point: |x|^2 / n = (k3 - k2 lambda_2) / k3
    assert np.mean(x[-1] ** 2) == pytest.approx((20.0 - d["lambda2"]) / 20.0, rel=2e-3)


def test_thesis_gains_at_10hz_warn_unstable_and_diverge() -> None:
    res = lambda2(FIG4_1, "--gains", "thesis", "--rate", "10", "--duration", "10")
    assert res.code == 0, res.err
    d = res.out
    assert d is not None
    assert "unstable at 10 Hz" in res.err and "spectral radius" in res.err
    assert d["stable"] is False and d["spectral_radius"] > 1.0
    # the suggested rate is the smallest stable one of the list, checked here with the core
    a = -numpy_laplacian(FIG4_1)
    np.fill_diagonal(a, 0.0)
    g = GAIN_SETS["thesis"]
    assert spectral_radius(g, a, 1 / 20) >= 1.0 and spectral_radius(g, a, 1 / 50) < 1.0
    assert d["stable_rate_hz"] == 50.0 and "is 50 Hz" in res.err
    assert d["diverged"] is True and 0.0 < d["diverged_at_s"] < 10.0 and "diverged" in res.err
    assert d["estimates"] == [None] * 5 and d["estimates_ratio"] == [None] * 5
    assert d["time_to_1pct"] is None and d["max_rel_error"] is None
    assert "Traceback" not in res.err


def test_loss_runs_and_drops_about_that_share(tmp_path: Path) -> None:
    res = lambda2(FIG4_1, "--gains", "thesis", "--rate", "200", "--duration", "5", "--loss", "0.2",
                  "--seed", "3", "--out", tmp_path)
    assert res.code == 0, res.err
    d = res.out
    assert d is not None
    assert d["loss"] == 0.2 and d["seed"] == 3 and d["diverged"] is False
    assert d["delivered"] == pytest.approx(0.8, abs=0.02)  # 12 directed copies x 1000 rounds
    assert all(e is not None and np.isfinite(e) for e in d["estimates"])
    assert (tmp_path / "lambda2.png").exists()


def test_edge_weights_and_the_weights_file_and_theorem4_warning(tmp_path: Path) -> None:
    # EDGES with a third column on some edges; --weights overrides two of them
    edges = write(tmp_path, "g.edges", "# weighted\n0 1 10\n0 2\n0 3 6.5\n1 2 10\n1 3\n2 4 10\n")
    weights = write(tmp_path, "w.txt", "3 0 10  # reversed order is the same edge\n2 0 12\n3 1 10.0\n")
    res = lambda2(edges, "--weights", weights, "--gains", "thesis", "--rate", "500", "--duration", "0.2")
    assert res.code == 0, res.err
    d = res.out
    assert d is not None
    merged = write(tmp_path, "m.edges", "0 1 10\n0 2 12\n0 3 10\n1 2 10\n1 3 10\n2 4 10\n")
    ev = np.linalg.eigvalsh(numpy_laplacian(merged))
    assert d["lambda2"] == pytest.approx(ev[1], rel=1e-12)
    assert d["spectrum"] == pytest.approx(ev.tolist(), rel=1e-12, abs=1e-12)
    assert d["lambda2"] > 6.0  # > k1 = 6 of the thesis's gains, < k3 = 20
    assert d["theorem4"]["ok"] is False
    assert "(4.7)" in res.err and "(4.8)" not in res.err and f"{d['lambda2']:g}" in res.err
    assert "(4.7)" in d["theorem4"]["message"]


@pytest.mark.parametrize(
    ("text", "args", "message"),
    [
        ("0 1\n1 2\n3 4\n", [], r"disconnected \(2 components: \{0, 1, 2\}; \{3, 4\}\)"),
        ("0 1\n1 4\n4 6\n", [], r"gaps: 2, 3, 5 on no edge"),
        ("0 1\n1 2\n", ["--gains", "nope"], r"argument --gains: invalid choice: 'nope'"),
        ("0 1\n1 2\n", ["--n-max", "2"], r"--n-max: the graph has 3 nodes, more than the 2 the agents assume"),
        ("0 1\n", ["--n-max", "1"], r"--n-max: the graph has 2 nodes, more than the 1"),
        ("0 1\n1 2\n", ["--n-max", "x"], r"argument --n-max"),
        ("0 1\n1 2\n", ["--ratio", "1"], r"argument --ratio: expected a ratio in \[1.5, 1000\], got '1'"),
        ("0 1\n1 2\n", ["--rate", "0"], r"argument --rate: expected a rate in \(0, 10000\] Hz, got '0'"),
        ("0 1\n1 2\n", ["--duration", "-1"], r"argument --duration: expected a duration in \(0, 3600\] s"),
        ("0 1\n1 2\n", ["--loss", "1"], r"argument --loss: expected a probability in \[0, 1\), got '1'"),
        ("0 1\n1 2\n", ["--rate", "10", "--duration", "0.01"], r"--duration: expected at least one update"),
        ("0 1\n1 2 -3\n", [], r"g.edges: line 2: expected a weight that is a finite number > 0, got '-3'"),
        ("0 1\n1 2 x y\n", [], r"g.edges: line 2: expected 'i j' or 'i j w'"),
        ("0 1 2\n1 0 3\n", [], r"g.edges: line 2: edge 0 1 repeated with weight 3 \(line 1 gave 2\)"),
    ],
)
def test_bad_input_exits_2_with_the_reason(tmp_path: Path, text: str, args: list[str], message: str) -> None:
    res = lambda2(write(tmp_path, "g.edges", text), *args)
    assert res.code == 2 and res.out is None
    assert "error" in res.err and "Traceback" not in res.err
    assert re.search(message, res.err), res.err


def test_weights_file_edge_not_in_edges(tmp_path: Path) -> None:
    w = write(tmp_path, "w.txt", "0 4 2\n")
    res = lambda2(FIG4_1, "--weights", w)
    assert res.code == 2 and f"{w}: edge 0 4 is not an edge of {FIG4_1}" in res.err


def test_weighted_parser_and_the_weights_commands_parser_agree(tmp_path: Path) -> None:
    # the refactor of weights_cli kept read_edges as it was: no third column there
    plain = write(tmp_path, "p.edges", "0 1\n# c\n\n1 2  # x\n2 1\n")
    assert read_edges(plain) == [(0, 1), (1, 2)]
    assert read_weighted_edges(plain) == [(0, 1, 1.0), (1, 2, 1.0)]
    weighted = write(tmp_path, "w.edges", "0 1 2.5\n")
    assert read_weighted_edges(weighted) == [(0, 1, 2.5)]
    with pytest.raises(InputError, match=r"line 1: expected two node numbers 'i j', got '0 1 2.5'"):
        read_edges(weighted)
