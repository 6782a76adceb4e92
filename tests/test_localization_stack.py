"""The localization task in the running stack (thesis Ch. 6), checked from the bag alone.

One run of ``tests/data/e2e_localization.yaml``: three e-pucks (one agent process each) with the
sensor stand-in localize a moving target by the one-time fusion and move by the D-optimal law.
The centralized P is recomputed here from the bag's ground truth and ``/sim/targets`` with the
measurement covariances, independently of the metrics module.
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

from swarm_agent_pkg.core import localization as lc
from swarm_sim_pkg import bagio

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "tests" / "data" / "e2e_localization.yaml"
MODEL = lc.SensorModel().scaled(0.02)
H = 0.035  # the e-pucks' reference point: the sensor


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory, ros_domains) -> Path:
    out = tmp_path_factory.mktemp("localization")
    env = dict(os.environ, SWARM_DOMAIN_ID=str(ros_domains.take()))
    res = subprocess.run([sys.executable, "-m", "swarm_sim_pkg.tools.runner", str(SCENARIO), "--out", str(out),
                          "--quiet", "--agents-per-process", "1", "--no-plots",
                          "--no-scene"], capture_output=True, text=True,
                         timeout=900, env=env)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    return out


def blocks(bag: Path) -> dict[int, dict[str, list[tuple[float, list[float]]]]]:
    """Every agent's estimate blocks over time, read from its estimate topic."""
    out: dict[int, dict[str, list[tuple[float, list[float]]]]] = {}
    for topic, _, msg in bagio.read_bag(bag, topics=[f"/epuck_{k}/estimate" for k in range(3)]):
        k = int(topic.split("_")[1].split("/")[0])
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        at = 0
        for name, size in zip(msg.layout_names, msg.layout_sizes, strict=True):
            out.setdefault(k, {}).setdefault(name, []).append((t, list(msg.data[at:at + size])))
            at += size
    return out


def truth(bag: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Times, the sensors' reference points (K x 3 x 2) and the target (K x 2) from the bag."""
    gt: dict[float, np.ndarray] = {}
    tg: dict[float, np.ndarray] = {}
    for topic, _, msg in bagio.read_bag(bag, topics=["/sim/ground_truth", "/sim/targets"]):
        t = round(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9, 6)
        if topic == "/sim/targets":
            tg[t] = np.array([msg.x[0], msg.y[0]])
        else:
            order = np.argsort(msg.ids)
            x, y, th = (np.asarray(v)[order] for v in (msg.x, msg.y, msg.theta))
            gt[t] = np.stack([x + H * np.cos(th), y + H * np.sin(th)], axis=1)
    ts = np.array(sorted(set(gt) & set(tg)))
    return ts, np.array([gt[t] for t in ts]), np.array([tg[t] for t in ts])


def test_agents_localize_the_target_and_match_the_centralized_p(run: Path) -> None:
    bag = run / "bag"
    ts, refs, target = truth(bag)
    assert ts.size > 350
    est = blocks(bag)
    assert sorted(est) == [0, 1, 2]
    for k in range(3):
        xs = est[k]["target_0"]
        ps = est[k]["target_0_P"]
        late = [(t, x, p) for (t, x), (_, p) in zip(xs, ps, strict=True) if t > 10.0]
        assert len(late) > 250
        errs, rels = [], []
        for t, x, p in late:
            i = int(np.searchsorted(ts, t + 1e-9)) - 1
            errs.append(float(np.linalg.norm(np.array(x) - target[i])))
            central = np.linalg.inv(sum(np.linalg.inv(lc.measurement_covariance(MODEL, q, target[i]))
                                        for q in refs[i]))
            pm = np.array([[p[0], p[1]], [p[1], p[2]]])
            rels.append(float(np.linalg.norm(pm - central) / np.linalg.norm(central)))
        # the one-time estimate's spread is sqrt(tr P) (about 1.3 cm here); its error stays within a few of it
        assert np.mean(errs) < 0.03 and max(errs) < 0.1, (k, np.mean(errs), max(errs))
        assert np.mean(np.array(rels) < 0.05) > 0.95, (k, np.mean(rels), max(rels))
        t_last, (readings, *_) = est[k]["loc_readings"][-1]
        published = sum(1 for _, _, m in bagio.read_bag(bag, topics=[f"/epuck_{k}/target_measurements"])
                        if m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec < t_last)
        # each reading the sensor published is used at most once; most are used in the cycle after
        # their instant (the lock step waits for the sensor to publish, not for the agent to have
        # received: a loaded machine delivers some after the next /clock, 320 of ~390 seen)
        assert published > 0.95 * 10 * 40 - 20 and 0.5 * published <= readings <= published, (readings, published)
    # the sensors spread about the target towards the sweet spot
    d0, d1 = refs[0] - target[0], refs[-1] - target[-1]
    spread = [abs(np.exp(2j * np.arctan2(d[:, 1], d[:, 0])).sum()) / 3 for d in (d0, d1)]
    assert spread[1] < 0.5 * spread[0]
    assert np.max(np.abs(np.linalg.norm(d1, axis=1) - MODEL.a1)) < np.max(np.abs(np.linalg.norm(d0, axis=1) - MODEL.a1))
    m = json.loads((run / "metrics.json").read_text())["localization"]["targets"][0]
    finals = {a["id"]: a["final_error_m"] for a in m["agents"]}
    for k in range(3):
        t, x = est[k]["target_0"][-1]
        i = int(np.searchsorted(ts, t + 1e-9)) - 1
        assert finals[k] == pytest.approx(float(np.linalg.norm(np.array(x) - target[i])), abs=1e-9)
    assert m["group"] == [0, 1, 2] and math.isfinite(m["spread"])
