"""The connectivity task inside the ROS-free agent (core/agent.py), against numpy's eigenvalues.

A network of ``Agent`` objects (point robots, exact poses) exchanges its real packets over a
range-limited broadcast in one process, as the agent nodes do over the radio.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from swarm_agent_pkg.core import connectivity
from swarm_agent_pkg.core.agent import Agent, AgentConfig, Goal, InPacket
from swarm_agent_pkg.core.connectivity_auto import AutoDesign, graph_bounds
from swarm_agent_pkg.core.graph import gaussian_weights, laplacian
from swarm_agent_pkg.core.packets import PacketError

# the Fig 4.1 graph as a disk graph of radius 1 m (swarm_sim_pkg/scenarios/fig4_estimation.yaml)
FIG41 = np.array([[-0.381, -0.519], [-0.113, -0.249], [-0.825, 0.006], [0.165, -0.773], [-0.969, 0.793]])


def true_lambda2(p: np.ndarray, radius: float, eps: float) -> float:
    """lambda_2 of the Gaussian-weighted disk graph, computed here (not by the code under test)."""
    d = np.linalg.norm(p[:, None] - p[None], axis=-1)
    sigma2 = -(radius**2) / (2.0 * math.log(eps))
    a = np.where((d <= radius) & (d > 0), np.exp(-(d**2) / (2 * sigma2)), 0.0)
    return float(np.linalg.eigvalsh(np.diag(a.sum(1)) - a)[1])


def network(p: np.ndarray, **kw: object) -> list[Agent]:
    base = {"rate_hz": 10.0, "robot_model": "point", "tasks": ("connectivity",), "conn_radius": 1.0,
            "conn_epsilon": 0.9999, "neighbor_timeout": 1.0}
    base.update(kw)
    agents = [Agent(AgentConfig(robot_id=i, **base)) for i in range(len(p))]  # type: ignore[arg-type]
    for a in agents:
        a.tuning.avoidance = False
    return agents


def step_all(agents: list[Agent], p: np.ndarray, t: float, radius: float, rng: np.random.Generator | None = None,
             loss: float = 0.0) -> list:
    for i, a in enumerate(agents):
        a.locate([p[i, 0], p[i, 1], 0.0])
    res = [a.step(t) for a in agents]
    d = np.linalg.norm(p[:, None] - p[None], axis=-1)
    for i, r in enumerate(res):
        pk = r.packet
        for j, b in enumerate(agents):
            if j != i and d[i, j] <= radius and (rng is None or rng.random() >= loss):
                b.receive(InPacket(sender=i, ref=tuple(pk.ref), degree=pk.degree, names=pk.names, sizes=pk.sizes,
                                   data=pk.data), t)
    return res


@pytest.mark.parametrize(("gains", "loss"), [("fast", 0.0), ("fast", 0.2), ("auto", 0.0), ("auto", 0.2)])
def test_agents_estimate_lambda2_of_their_radio_graph(gains: str, loss: float) -> None:
    agents = network(FIG41, conn_gains=gains, conn_seed=3, conn_n_max=5)
    rng = np.random.default_rng(5)
    truth = true_lambda2(FIG41, 1.0, 0.9999)
    assert truth == pytest.approx(0.8299, abs=2e-4)  # the thesis's Fig 4.1 spectrum
    for s in range(400 if gains == "fast" else 600):
        res = step_all(agents, FIG41, 0.1 * s, 1.0, rng, loss)
    est = np.array([dict(r.blocks)["lambda2"][0] for r in res])
    assert np.all(np.abs(est / truth - 1) < 0.01), est
    ratio = np.array([dict(r.blocks)["lambda2_ratio"][0] for r in res])  # (4.11): local, no consensus
    assert np.all(np.abs(ratio / truth - 1) < 0.01), ratio
    x = np.array([dict(r.blocks)["conn_x"][0] for r in res])  # Theorem 4's fixed point, numpy's Fiedler vector
    ev, vec = np.linalg.eigh(laplacian(gaussian_weights(FIG41, 1.0, 0.9999)))
    assert abs(np.dot(x, vec[:, 1])) / np.linalg.norm(x) > 0.999
    g = connectivity.GAIN_SETS["fast"] if gains == "fast" else AutoDesign(10.0, 5).gains(
        graph_bounds(gaussian_weights(FIG41, 1.0, 0.9999)).rounded())  # the design from numpy's graph
    assert np.dot(x, x) == pytest.approx(5 * (g.k3 - g.k2 * ev[1]) / g.k3, rel=1e-3)
    # a static graph: lossless the flood settles before the first design; a start-up packet lost
    # can make a neighbour count low for a while, and the gains are remade once or twice
    switches = [dict(r.blocks)["conn_gain_switches"][0] for r in res]
    assert all(v == 0.0 for v in switches) if loss == 0.0 or gains == "fast" else max(switches) <= 3, switches


def test_packets_carry_every_task_under_its_prefix_and_bad_ones_are_counted() -> None:
    cfg = AgentConfig(robot_id=0, rate_hz=10.0, robot_model="point", tasks=("formation", "connectivity"),
                      conn_radius=1.0, conn_n_max=2)
    a, b = Agent(cfg), Agent(AgentConfig(**{**cfg.__dict__, "robot_id": 1}))
    for ag in (a, b):
        ag.locate([0.0, 0.0, 0.0])
        ag.set_goal(Goal(f_star=np.array([0, 0, 0.1, 0, 0.1]), gamma_diag=np.ones(5), lambda_diag=np.zeros(5)))
    pk = a.step(0.0).packet
    assert pk.names == ["agent", "v", "w", "peers", "ledger", "conn.x", "conn.v", "conn.w", "conn.net", "conn.peers",
                        "conn.ledger"]
    good = InPacket(sender=0, ref=(0.5, 0.0), degree=0, names=pk.names, sizes=pk.sizes, data=pk.data)
    assert b.receive(good, 0.0)
    cut = len(pk.data) - sum(pk.sizes[5:])
    with pytest.raises(PacketError, match="layout"):  # the connectivity blocks missing
        b.receive(InPacket(sender=0, ref=(0.5, 0.0), degree=0, names=pk.names[:5], sizes=pk.sizes[:5],
                           data=pk.data[:cut]), 0.1)
    assert b.rejected == 1


def test_maintenance_law_raises_lambda2_and_leaders_follow_their_field() -> None:
    p = np.array([[0.0, 0.0], [0.7, 0.1], [0.1, 0.75], [0.8, 0.8]])
    agents = network(p, conn_gains="fast", conn_epsilon=0.01, conn_control_gain=0.02)
    for s in range(300):  # converge the estimates standing still (the command is computed, not applied)
        res = step_all(agents, p, 0.1 * s, 1.0)
    before = true_lambda2(p, 1.0, 0.01)
    v = np.array([r.command for r in res])
    assert np.all(np.isfinite(v)) and np.linalg.norm(v) > 0
    after = true_lambda2(p + 0.5 * v, 1.0, 0.01)  # a small step along the commands
    assert after > before
    # (4.23) from the converged x, computed here: u_k = sum_j -a_kj (x_k - x_j)^2 (p_k - p_j) / sigma^2
    x = np.array([dict(r.blocks)["conn_x"][0] for r in res])
    sigma2 = -1.0 / (2.0 * math.log(0.01))
    d = np.linalg.norm(p[:, None] - p[None], axis=-1)
    a = np.where((d <= 1.0) & (d > 0), np.exp(-(d**2) / (2 * sigma2)), 0.0)
    u = np.array([sum(-a[k, j] * (x[k] - x[j]) ** 2 * (p[k] - p[j]) / sigma2 for j in range(4)) for k in range(4)])
    # the agents use x before this cycle's step and the neighbours' x of their last packets (one
    # step old): equal to the converged x up to the last steps' change (1e-3 here)
    assert np.allclose(v, 0.02 * u, rtol=5e-3, atol=1e-3 * np.abs(0.02 * u).max())

    lead = Agent(AgentConfig(robot_id=2, rate_hz=10.0, robot_model="point", tasks=("connectivity",),
                             conn_radius=1.0, conn_n_max=4, leader_velocity=(-0.01, 0.025, 20.0)))
    lead.tuning.avoidance = False
    lead.locate([0.3, 0.0, 0.0])
    cmd = lead.step(0.0).command
    assert cmd == pytest.approx([-0.01, 0.025 * math.cos(20.0 * 0.3)])


def test_bad_connectivity_settings_are_named() -> None:
    with pytest.raises(ValueError, match="conn_radius"):
        AgentConfig(tasks=("connectivity",))
    with pytest.raises(ValueError, match="conn_gains"):
        AgentConfig(tasks=("connectivity",), conn_radius=1.0, conn_gains="quick")
    with pytest.raises(ValueError, match="conn_n_max"):
        AgentConfig(tasks=("connectivity",), conn_radius=1.0)  # auto, without the swarm's size
    with pytest.raises(ValueError, match="conn_ratio"):
        AgentConfig(tasks=("connectivity",), conn_radius=1.0, conn_n_max=4, conn_ratio=1.0)
    with pytest.raises(ValueError, match="tasks"):
        AgentConfig(tasks=("formation", "formation"))
    with pytest.raises(ValueError, match="leader_velocity"):
        AgentConfig(leader_velocity=(1.0,))
