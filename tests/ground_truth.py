"""What the stack tests read from a run's bag, computed here with numpy alone (not with the
core or the analysis they check): the formation's centroid, covariance and goal error from the
ground truth, and the packets on the radio topics."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from swarm_common.limits import RADIO_BARRIER
from swarm_sim_pkg import bagio

H = 0.035  # the e-puck's reference-point offset (m) in the test scenarios


def truth_arrays(bag: Path):
    """Ground truth as recorded: header stamps (s), poses ``(K, n, 3)``, active flags ``(K, n)``."""
    xs, ts, act = [], [], []
    for topic, _, msg in bagio.read_bag(bag, topics=["/sim/ground_truth"]):
        assert topic == "/sim/ground_truth"
        ts.append(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)
        xs.append(np.column_stack([msg.x, msg.y, msg.theta]))
        act.append(np.array(msg.active, dtype=bool))
    return np.array(ts), np.array(xs), np.array(act)


def shape_errors(poses: np.ndarray, f_star: np.ndarray, h: float = H) -> tuple[float, float, float]:
    """Centroid error (m), relative covariance error and goal error e of robots at ``poses``
    (``(n, 3)``), computed with numpy alone: the reference points, their mean and population
    covariance against the goal's, and e from the moments rebuilt from mean and covariance."""
    th = poses[:, 2]
    r = poses[:, :2] + h * np.column_stack([np.cos(th), np.sin(th)])
    mu, cov = r.mean(axis=0), np.cov(r.T, bias=True)
    mu_s = f_star[:2]
    cov_s = np.array([[f_star[2], f_star[3]], [f_star[3], f_star[4]]]) - np.outer(mu_s, mu_s)
    second = cov + np.outer(mu, mu)
    f = np.array([mu[0], mu[1], second[0, 0], second[0, 1], second[1, 1]])
    return (float(np.linalg.norm(mu - mu_s)), float(np.linalg.norm(cov - cov_s) / np.linalg.norm(cov_s)),
            float(np.linalg.norm(f - f_star) / np.linalg.norm(f_star)))


def packets(bag: Path, n: int = 4) -> tuple[dict[int, list[tuple[float, int]]], dict[int, list[tuple[int, int]]]]:
    """As recorded: per agent its broadcasts ``(stamp s, seq)`` on ``radio/tx``, and the copies
    the radio delivered to it on ``radio/rx`` as ``(sender, seq)``."""
    tx: dict[int, list[tuple[float, int]]] = {k: [] for k in range(n)}
    rx: dict[int, list[tuple[int, int]]] = {k: [] for k in range(n)}
    topics = [f"/epuck_{k}/radio/{d}" for k in range(n) for d in ("tx", "rx")]
    for topic, _, msg in bagio.read_bag(bag, topics=topics):
        k = int(topic.split("/")[1].removeprefix("epuck_"))
        if topic.endswith("/tx"):
            tx[k].append((msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9, int(msg.seq)))
        elif int(msg.sender) != RADIO_BARRIER:  # not a copy: the end of a sim-time flush
            rx[k].append((int(msg.sender), int(msg.seq)))
    return tx, rx
