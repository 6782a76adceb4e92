"""The command-line tools' shared helpers (tools/cli_util.py)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import pytest

from swarm_agent_pkg.tools import cli_util


def test_ranged_and_nonnegative_int() -> None:
    r = cli_util.ranged("a radius", 0.0, math.inf, " m")
    assert r("2.5") == 2.5 and r("inf") == math.inf
    for bad in ("0", "-1", "nan", "x"):
        with pytest.raises(argparse.ArgumentTypeError, match=r"expected a radius in \(0, inf\] m"):
            r(bad)
    closed = cli_util.ranged("a gain", 0.0, 10.0, "", lo_open=False, hi_open=True)
    assert closed("0") == 0.0
    with pytest.raises(argparse.ArgumentTypeError, match=r"\[0, 10\)"):
        closed("10")
    assert cli_util.nonnegative_int("3") == 3
    with pytest.raises(argparse.ArgumentTypeError, match="integer >= 0"):
        cli_util.nonnegative_int("-2")


def test_data_lines_and_finite_or_none(tmp_path: Path) -> None:
    f = tmp_path / "a.txt"
    f.write_text("# head\n1 2  # tail\n\n  3 4\n", encoding="utf-8")
    assert cli_util.data_lines(f) == [(2, "1 2"), (4, "3 4")]
    with pytest.raises(cli_util.InputError, match="cannot read"):
        cli_util.data_lines(tmp_path / "missing.txt")
    (tmp_path / "b.txt").write_bytes(b"\xff\xfe")
    with pytest.raises(cli_util.InputError, match="not a UTF-8 text file"):
        cli_util.data_lines(tmp_path / "b.txt")
    assert [cli_util.finite_or_none(v) for v in (1, math.nan, math.inf, None)] == [1.0, None, None, None]


def test_progress_lines(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    clock = iter([0.0, 1.0, 4.0, 6.0, 12.0])
    monkeypatch.setattr(cli_util.time, "perf_counter", lambda: next(clock))
    p = cli_util.Progress("tool", 10.0, "run")
    p.at(1.0)  # 1 s: too early
    p.at(4.0)  # 4 s: past PROGRESS_AFTER_S
    p.at(6.0)  # 6 s: within PROGRESS_EVERY_S of the last line
    p.done()
    err = capsys.readouterr().err.splitlines()
    assert err == ["[tool] run: 4.0 / 10 s simulated (40 %), 4 s elapsed", "[tool] run: done in 12.0 s"]
