"""The connectivity task in the running stack (thesis Ch. 4), checked from the bag alone.

One run of ``tests/data/e2e_connectivity.yaml``: five static e-pucks on the Fig 4.1 graph, one
agent process each, fast gains, 10 % loss; the radio range drops at 25 s and cuts robot 4 off.
The truth is recomputed here from the bag's ground truth and ``/radio/state``, independently of
the metrics module.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")

from swarm_sim_pkg import bagio, rundata

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "tests" / "data" / "e2e_connectivity.yaml"
EPS = 0.9999
RADIUS = 1.0


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory, ros_domains) -> Path:
    out = tmp_path_factory.mktemp("connectivity")
    env = dict(os.environ, SWARM_DOMAIN_ID=str(ros_domains.take()))
    # no scene: nothing here reads it (test_live_view.py does, on the end-to-end run); test CPU
    res = subprocess.run([sys.executable, "-m", "swarm_sim_pkg.tools.runner", str(SCENARIO), "--out", str(out),
                          "--quiet", "--no-scene"], capture_output=True, text=True, timeout=900, env=env)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    return out


def lambda2_here(p: np.ndarray, reach: float) -> float:
    d = np.linalg.norm(p[:, None] - p[None], axis=-1)
    s2 = -(RADIUS**2) / (2.0 * math.log(EPS))
    a = np.where((d <= min(reach, RADIUS)) & (d > 0), np.exp(-(d**2) / (2 * s2)), 0.0)
    return float(np.linalg.eigvalsh(np.diag(a.sum(1)) - a)[1])


def estimates(bag: Path) -> dict[int, list[tuple[float, float]]]:
    """Every agent's lambda2 estimate block over time, read from its estimate topic."""
    out: dict[int, list[tuple[float, float]]] = {}
    for topic, _, msg in bagio.read_bag(bag, topics=[f"/epuck_{k}/estimate" for k in range(5)]):
        at = 0
        for name, size in zip(msg.layout_names, msg.layout_sizes, strict=True):
            if name == "lambda2":
                t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
                out.setdefault(int(topic.split("_")[1].split("/")[0]), []).append((t, float(msg.data[at])))
            at += size
    return out


def test_radio_state_in_the_bag_says_which_graph_the_robots_had(run: Path) -> None:
    states = [(t, m) for _, t, m in bagio.read_bag(run / "bag", topics=["/radio/state"])]
    ranges = [m.range_m for _, m in states]
    assert ranges[0] == pytest.approx(1.0) and ranges[-1] == pytest.approx(0.7), ranges
    assert all(m.loss_prob == pytest.approx(0.1) for _, m in states)


def test_every_agent_estimates_lambda2_of_its_radio_graph(run: Path) -> None:
    data = rundata.load_run(run / "bag")
    truth = data.truth
    assert truth is not None
    p0 = np.array([truth.x[-1], truth.y[-1]]).T  # static robots: any sample; h ahead is a common shift
    want = lambda2_here(p0, 1.0)
    assert want == pytest.approx(0.8299, abs=1e-3)
    est = estimates(run / "bag")
    assert sorted(est) == [0, 1, 2, 3, 4]
    for k, rows in est.items():
        before_cut = [v for t, v in rows if 20.0 <= t <= 24.5]
        assert before_cut, k
        assert max(abs(v / want - 1.0) for v in before_cut) < 0.02, (k, before_cut[-1])
    assert lambda2_here(p0, 0.7) == pytest.approx(0.0, abs=1e-9)  # the cut disconnects robot 4


def test_metrics_from_the_bag_report_the_estimates_and_the_cut(run: Path) -> None:
    m = json.loads((run / "metrics.json").read_text())
    c = m["connectivity"]
    assert c["ever_disconnected"] and c["first_disconnected_t"] == pytest.approx(25.0, abs=0.6)
    assert c["lambda2_max"] == pytest.approx(0.8299, abs=1e-3)
    assert m["phases"] == [] and not m["run"]["has_goal"]
    assert (run / "connectivity.png").stat().st_size > 10_000
    # every agent's final estimate in the metrics is its last lambda2 block in the bag
    est = estimates(run / "bag")
    assert sorted(a["id"] for a in c["agents"]) == sorted(est)
    for a in c["agents"]:
        assert a["final_estimate"] == pytest.approx(est[a["id"]][-1][1], rel=1e-9)
        assert a["final_true"] == pytest.approx(0.0, abs=1e-9)  # after the cut the graph is split
