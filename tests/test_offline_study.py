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


def test_the_demo_loop_converges_and_the_trace_matches_the_summary(tmp_path: Path) -> None:
    trace = tmp_path / "trace-{seed}.csv"
    out = study("--seeds", "1", "--phases", "40", "20", "20", "--trace", str(trace))
    d = out[0]
    assert d["seed"] == 1 and d["controller"] == "first_order_central"
    rows = np.loadtxt(tmp_path / "trace-1.csv", delimiter=",")
    assert rows.shape == (800, 7)  # 80 s at 10 Hz
    assert rows[0, 2] > 0.3  # the start is far from goal 1
    for p, end in enumerate((400, 600, 800)):
        ph = d[f"phase{p}"]
        assert ph["final_error_pct"] == pytest.approx(100 * rows[end - 1, 2], abs=0.01)
        assert ph["centroid_mm"] == pytest.approx(1000 * rows[end - 1, 3], abs=0.1)
    assert d["phase0"]["final_error_pct"] < 1.0 and d["phase0"]["accept_s"] is not None


@pytest.mark.parametrize("variant", [["--sensing", "camera"], ["--estimate", "lagged"], ["--estimate", "central"],
                                     ["--output", "neighbourhood", "--diff-noise", "1e-4"],
                                     ["--deadband", "0.01", "--warmup", "3"], ["--exchange", "plain"]])
def test_variants_run(variant: list[str]) -> None:
    d = study("--seeds", "2", "--phases", "8", "4", "4", *variant)[0]
    assert all(np.isfinite(d[f"phase{p}"]["final_error_pct"]) for p in range(3))
