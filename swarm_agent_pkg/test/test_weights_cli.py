"""Tests for the ``swarm weights`` command line (swarm_agent_pkg.tools.weights_cli)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from swarm_agent_pkg.tools.weights_cli import main

DATA = Path(__file__).parent / "data"


def lap(w: np.ndarray) -> np.ndarray:
    return np.diag(w.sum(axis=1)) - w


def np_tau(w: np.ndarray) -> float:
    ev = np.linalg.eigvalsh(lap(w))
    return float(ev[-1] / ev[1])


def run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, dict[str, object] | None, str]:
    code = main(argv)
    out, err = capsys.readouterr()
    return code, (json.loads(out) if out.strip() else None), err


def write(tmp_path: Path, name: str, text: str) -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_fig34_graph_json(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run([str(DATA / "fig3_4.edges")], capsys)
    assert code == 0 and out is not None
    assert out["n"] == 6 and out["edges"] == 8 and out["connected"] is True
    tau = out["tau"]
    assert isinstance(tau, dict)
    assert set(tau) == {"equal", "inverse_degree", "metropolis", "optimal", "optimal_nonnegative"}
    assert tau["equal"] == pytest.approx(2 + np.sqrt(3), rel=1e-9)
    assert round(tau["inverse_degree"], 2) == 3.43
    assert tau["optimal"] == pytest.approx(3.0, abs=1e-5)
    assert tau["optimal_nonnegative"] == pytest.approx(3.0, abs=1e-5)


def test_json_matches_numpy_on_a_random_graph(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rng = np.random.default_rng(11)
    n = 9
    while True:
        a = np.triu((rng.random((n, n)) < 0.4).astype(float), 1)
        a = a + a.T
        if np.linalg.eigvalsh(lap(a))[1] > 1e-9:
            break
    iu, ju = np.nonzero(np.triu(a, 1))
    lines = ["# random graph", ""] + [
        f"{j} {i}" if k % 2 else f"{i} {j}  # edge {k}" for k, (i, j) in enumerate(zip(iu, ju, strict=True))
    ]
    lines.append(f"{iu[0]} {ju[0]}")  # a repeated edge counts once
    edges = write(tmp_path, "g.txt", "\n".join(lines) + "\n")
    pos = rng.normal(size=(n, 2))
    posf = write(
        tmp_path, "p.txt", "# x y\n" + "\n".join(f"{float(x)!r} {float(y)!r}" for x, y in pos) + "\n"
    )
    code, out, _ = run([str(edges), "--positions", str(posf)], capsys)
    assert code == 0 and out is not None
    ev = np.linalg.eigvalsh(lap(a))
    assert out["n"] == n and out["edges"] == iu.size
    assert out["lambda2"] == pytest.approx(ev[1], rel=1e-10)
    assert out["lambda_max"] == pytest.approx(ev[-1], rel=1e-10)
    deg = a.sum(axis=1)
    dist = np.sqrt(((pos[:, None] - pos[None]) ** 2).sum(-1))
    tau = out["tau"]
    assert isinstance(tau, dict)
    assert tau["equal"] == pytest.approx(ev[-1] / ev[1], rel=1e-10)
    assert tau["inverse_degree"] == pytest.approx(np_tau(a / (deg[:, None] + deg[None, :])), rel=1e-10)
    assert tau["metropolis"] == pytest.approx(
        np_tau(a / (1 + np.maximum(deg[:, None], deg[None, :]))), rel=1e-10
    )
    assert tau["distance"] == pytest.approx(np_tau(a * dist), rel=1e-10)
    assert (
        tau["optimal"] <= min(tau["equal"], tau["inverse_degree"], tau["metropolis"], tau["distance"]) + 1e-6
    )
    assert tau["optimal"] - 1e-6 <= tau["optimal_nonnegative"] <= tau["equal"] + 1e-6


def test_n_option_adds_isolated_nodes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    edges = write(tmp_path, "tri.txt", "0 1\n1 2\n2 0\n")
    code, out, _ = run([str(edges), "--no-optimal"], capsys)
    assert code == 0 and out is not None and out["connected"] is True
    assert out["tau"]["equal"] == pytest.approx(1.0)  # type: ignore[index]
    assert out["tau"]["optimal"] is None  # type: ignore[index]
    code, out, _ = run([str(edges), "--n", "5"], capsys)
    assert code == 0 and out is not None
    assert out["n"] == 5 and out["connected"] is False


def test_disconnected_graph(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    edges = write(tmp_path, "two.txt", "0 1\n1 2\n3 4\n")
    code, out, err = run([str(edges)], capsys)
    assert code == 0 and out is not None and err == ""
    assert out["connected"] is False
    assert out["lambda2"] == 0.0
    assert out["lambda_max"] == pytest.approx(3.0)
    assert out["tau"] == dict.fromkeys(
        ("equal", "inverse_degree", "metropolis", "optimal", "optimal_nonnegative")
    )


@pytest.mark.parametrize(
    ("text", "line", "what"),
    [
        ("0 1\n1 2\n2 x\n", 3, "expected two node numbers"),
        ("0 1\n\n# c\n1 2 3\n", 4, "expected two node numbers"),
        ("0 1\n1 1\n", 2, "self-loop"),
        ("0 1\n-1 2\n", 2, "expected node numbers >= 0"),
        ("0 1\n1.5 2\n", 2, "expected two node numbers"),
        ("", 1, "expected at least one edge"),
        ("# only a comment\n\n", 1, "expected at least one edge"),
    ],
)
def test_malformed_edge_file_exits_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, line: int, what: str
) -> None:
    edges = write(tmp_path, "bad.txt", text)
    code, out, err = run([str(edges)], capsys)
    assert code == 2 and out is None
    assert str(edges) in err
    assert f"line {line}:" in err
    assert what in err


def test_malformed_positions_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    edges = write(tmp_path, "g.txt", "0 1\n1 2\n")
    pos = write(tmp_path, "p.txt", "0 0\n1 nan\n2 0\n")
    code, _, err = run([str(edges), "--positions", str(pos)], capsys)
    assert code == 2 and f"{pos}: line 2:" in err
    pos = write(tmp_path, "p.txt", "0 0\n1 0\n")
    code, _, err = run([str(edges), "--positions", str(pos)], capsys)
    assert code == 2 and "expected 3 positions (one per node), got 2" in err


def test_missing_file_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run([str(tmp_path / "nope.txt")], capsys)
    assert code == 2 and "nope.txt: cannot read" in err


@pytest.mark.parametrize(
    "argv",
    [
        [],
        ["--ring", "10"],
        ["--ring", "10", "3"],
        ["--ring", "10", "4", "--n", "3"],
        ["g.txt", "--ring", "10", "4"],
        ["--bogus"],
    ],
)
def test_argument_errors_exit_2(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    assert main(argv) == 2  # argparse's usage error, as an exit code (swarm_common.cli)
    assert "usage:" in capsys.readouterr().err


def test_n_smaller_than_max_node_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    edges = write(tmp_path, "g.txt", "0 1\n1 4\n")
    assert main([str(edges), "--n", "3"]) == 2  # argparse's usage error, as an exit code (swarm_common.cli)
    assert "--n: expected at least max node + 1 = 5" in capsys.readouterr().err


def test_ring_mode_matches_numpy(capsys: pytest.CaptureFixture[str]) -> None:
    n, k = 40, 12
    code, out, _ = run(["--ring", str(n), str(k)], capsys)
    assert code == 0 and out is not None
    idx = np.arange(n)
    off = np.abs(idx[:, None] - idx[None, :])
    off = np.minimum(off, n - off)
    a = ((off >= 1) & (off <= k // 2)).astype(float)
    ev = np.linalg.eigvalsh(lap(a))
    assert out["n"] == n and out["k"] == k and out["edges"] == n * k // 2
    assert out["lambda2"] == pytest.approx(ev[1], rel=1e-9)
    assert out["lambda_max"] == pytest.approx(ev[-1], rel=1e-9)
    tau = out["tau"]
    assert isinstance(tau, dict)
    assert tau["equal"] == pytest.approx(ev[-1] / ev[1], rel=1e-9)
    assert tau["distance"] == pytest.approx(np_tau(a * off), rel=1e-9)
    u = out["u"]["optimal"]  # type: ignore[index]
    w = np.zeros((n, n))
    for p in range(1, k // 2 + 1):
        w[off == p] = u[p - 1]
    assert tau["optimal"] == pytest.approx(np_tau(w), rel=1e-7)
    assert tau["optimal"] <= tau["optimal_nonnegative"] + 1e-9 <= tau["equal"] + 2e-9


def test_runs_as_a_module(tmp_path: Path) -> None:
    edges = write(tmp_path, "g.txt", "0 1\n1 2\n2 3\n3 0\n")
    ok = subprocess.run(
        [sys.executable, "-m", "swarm_agent_pkg.tools.weights_cli", str(edges), "--no-optimal"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert ok.returncode == 0, ok.stderr
    assert json.loads(ok.stdout)["tau"]["equal"] == pytest.approx(2.0)  # C4: lambda 2 and 4
    bad = write(tmp_path, "bad.txt", "0 1\n2 two\n")
    fail = subprocess.run(
        [sys.executable, "-m", "swarm_agent_pkg.tools.weights_cli", str(bad)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert fail.returncode == 2 and "line 2:" in fail.stderr and fail.stdout == ""
