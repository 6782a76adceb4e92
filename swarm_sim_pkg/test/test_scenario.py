"""Scenario loading: shipped files validate, unit conversion, clear errors for bad keys."""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from swarm_agent_pkg.core import formation
from swarm_sim_pkg.core.scenario import (
    ScenarioError,
    initial_poses,
    load_scenario,
    parse_scenario,
    scale_gains,
    scale_moments,
)

SHIPPED = sorted((Path(__file__).resolve().parents[1] / "scenarios").glob("*.yaml"))


def minimal(**over):
    d = {"name": "t", "duration": 10.0, "robots": {"count": 3},
         "goal": {"f_star": [0, 0, 1, 0, 1], "gamma_diag": [1, 1, 1, 1, 1]}}
    d.update(over)
    return d


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_shipped_scenarios_validate(path):
    sc = load_scenario(path)
    assert sc.name == path.stem
    assert sc.n_robots >= 2 and sc.duration > 0
    poses = initial_poses(sc, np.random.default_rng(sc.seed))
    assert poses.shape == (sc.n_robots, 3)


def test_epuck_goal_and_gains_are_converted_from_mm():
    sc = load_scenario(next(p for p in SHIPPED if p.stem == "epuck_experiment_thesis"))
    assert np.allclose(sc.f_star, [0.1, 0.3, 0.13, 0.06, 0.12])
    assert np.allclose(sc.gamma_diag, [8, 8, 1e4, 1e4, 1e4])
    # the same conversion as the formation module's mm -> m helper
    assert np.allclose(sc.gamma_diag, formation.gains_mm_to_m([8, 8, 0.01, 0.01, 0.01]))
    assert np.allclose(sc.events[0].value["f_star"], [0.1, -0.2, 0.13, 0.02, 0.08])
    assert [e.kind for e in sc.events] == ["goal", "robots_off"]


def test_balanced_differs_from_epuck_experiment_thesis_only_in_the_centroid_gain():
    thesis = load_scenario(next(p for p in SHIPPED if p.stem == "epuck_experiment_thesis"))
    balanced = load_scenario(next(p for p in SHIPPED if p.stem == "epuck_experiment_balanced"))
    assert np.allclose(balanced.gamma_diag, [500, 500, 1e4, 1e4, 1e4])
    a, b = copy.deepcopy(thesis.raw), copy.deepcopy(balanced.raw)
    for raw in (a, b):
        del raw["name"], raw["description"], raw["goal"]["gamma_diag"]
    assert a == b


def test_scaling_preserves_the_first_order_trajectory():
    """p_m(t) = s p_u(t) for the first-order law with scaled f*, Gamma, Lambda (Euler, same steps)."""
    s = 0.05
    rng = np.random.default_rng(0)
    p_u = rng.uniform(-10, 10, (6, 2))
    f_u, g_u, l_u = np.array([0, 0, 50, 0, 50.0]), np.array([80, 80, 8, 8, 8.0]), np.full(5, 0.01)
    f_m, g_m, l_m = scale_moments(f_u, s), scale_gains(g_u, s), scale_gains(l_u, s)
    p_m = s * p_u
    for _ in range(200):
        y_u, y_m = formation.statistics(p_u), formation.statistics(p_m)
        p_u = p_u + 1e-4 * np.array([formation.first_order_velocity(p, y_u, f_u, g_u, l_u) for p in p_u])
        p_m = p_m + 1e-4 * np.array([formation.first_order_velocity(p, y_m, f_m, g_m, l_m) for p in p_m])
    assert np.allclose(p_m, s * p_u, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize(
    ("data", "match"),
    [
        (minimal(duraton=5), r"unknown key 'duraton'"),
        (minimal(agent={"gama": 1.0}), r"unknown key 'agent.gama'"),
        (minimal(radio={"loss": 1.5}), r"'radio.loss' must be in \[0.0, 1.0\]"),
        (minimal(robot_model="tank"), r"'robot_model' must be one of epuck, point"),
        (minimal(events=[{"t": 1.0, "robot_off": [1]}]), r"unknown key 'events\[0\].robot_off'"),
        (minimal(events=[{"t": 99.0, "robots_off": [1]}]), r"'events\[0\].t' must be in"),
        (minimal(goal={"f_star": [1, 2], "gamma_diag": [1] * 5}), r"'goal.f_star' must be a list of 5"),
        ({"name": "x", "robots": {"count": 2}}, r"missing required key 'duration'"),
        (minimal(sim={"lockstep": "yes"}), r"'sim.lockstep' must be true or false"),
        (minimal(agent={"broadcast_stagger": 1}), r"'agent.broadcast_stagger' must be true or false"),
        (minimal(sim={"clock_every": -1}), r"'sim.clock_every' must be an integer in \[0, 1000\]"),
        (minimal(sim={"clock_every": 1.5}), r"'sim.clock_every' must be an integer"),
        (minimal(events=[{"t": 1.0, "fault": {"robot": 0, "kind": "unplug"}}]),
         r"'events\[0\].fault.kind' must be one of drop, delay, corrupt"),
        (minimal(events=[{"t": 1.0, "fault": {"robot": 0, "kind": "drop"}}]),
         r"missing key 'events\[0\].fault.duration' \(needed by kind drop\)"),
        (minimal(events=[{"t": 1.0, "fault": {"robot": -1, "kind": "drop", "duration": 1}}]),
         r"'events\[0\].fault.robot' must be a robot id"),
        (minimal(events=[{"t": 1.0, "fault": {"robot": 0, "kind": "delay", "delay": -0.1}}]),
         r"'events\[0\].fault.delay' must be in"),
        (minimal(events=[{"t": 1.0, "fault": {"robot": 0, "kind": "corrupt", "byts": 3}}]),
         r"unknown key 'events\[0\].fault.byts'"),
        (minimal(tasks=["formation", "flocking"]), r"'tasks\[1\]' must be one of formation, connectivity"),
        (minimal(tasks=[]), r"'tasks' must be a non-empty list"),
        (minimal(tasks=["connectivity"], radio={"range": 1.0}), r"'goal.f_star' is given but 'tasks' has no formation"),
        (minimal(tasks=["formation", "connectivity"]), r"'connectivity.radius' is needed when the radio range"),
        (minimal(tasks=["formation", "connectivity"], radio={"range": 1.0}, connectivity={"gains": "slow"}),
         r"'connectivity.gains' must be one of thesis, thesis_leaders, fast"),
        (minimal(connectivity={"gains": {"gamma": 1, "kp": 1, "ki": 1, "k1": 1, "k2": 1}}),
         r"missing key 'connectivity.gains.k3'"),
        (minimal(connectivity={"gains": {"gamma": 1, "kp": 1, "ki": 1, "k1": 1, "k2": 1, "k3": 0}}),
         r"'connectivity.gains.k3' must be in"),
        (minimal(connectivity={"epsilon": 1.0}), r"'connectivity.epsilon' must be in"),
        (minimal(connectivity={"leaders": [3]}), r"'connectivity.leaders\[0\]' must be a robot id in 0..2"),
        (minimal(connectivity={"leader_velocity": [1, 2]}), r"'connectivity.leader_velocity' must be \[vx, ay, kx\]"),
    ],
)
def test_bad_scenarios_name_the_key_and_the_file(data, match):
    with pytest.raises(ScenarioError, match=match) as info:
        parse_scenario(data, path="my.yaml")
    assert str(info.value).startswith("my.yaml: ")


def test_load_reports_the_file(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump(minimal(sim={"stepp": 1})))
    with pytest.raises(ScenarioError, match=rf"{p}: unknown key 'sim.stepp'"):
        load_scenario(p)
    with pytest.raises(ScenarioError, match="cannot read scenario file"):
        load_scenario(tmp_path / "missing.yaml")


def test_random_placement_respects_separation_and_area():
    sc = parse_scenario(minimal(robots={"count": 20, "area": [-1, 1, -1, 1], "min_separation": 0.2}))
    p = initial_poses(sc, np.random.default_rng(5))
    d = np.linalg.norm(p[:, None, :2] - p[None, :, :2], axis=-1) + np.eye(20) * 9
    assert d.min() >= 0.2
    assert np.all(np.abs(p[:, :2]) <= 1) and np.all(np.abs(p[:, 2]) <= math.pi)
    with pytest.raises(ScenarioError, match="cannot place"):
        initial_poses(parse_scenario(minimal(robots={"count": 50, "area": [0, 0.1, 0, 0.1]})),
                      np.random.default_rng(0))


def test_base_lays_the_file_over_its_base(tmp_path):
    base = minimal(agent={"gamma": 0.5, "a0": 2.0}, events=[{"t": 1.0, "robots_off": [1]}])
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(base))
    (tmp_path / "mid.yaml").write_text(yaml.safe_dump({"base": "base.yaml", "name": "mid", "agent": {"a0": 3.0}}))
    sub = tmp_path / "sub"
    sub.mkdir()
    (sub / "top.yaml").write_text(yaml.safe_dump({"base": "../mid.yaml", "name": "top", "events": [],
                                                   "goal": {"gamma_diag": [2, 2, 2, 2, 2]}}))
    sc = load_scenario(sub / "top.yaml")
    agent = sc.section("agent")
    assert sc.name == "top"
    assert (agent["gamma"], agent["a0"]) == (0.5, 3.0)  # a nested key overrides, its siblings stay
    assert sc.events == []  # a list replaces the base's whole
    assert np.allclose(sc.gamma_diag, 2.0) and np.allclose(sc.f_star, [0, 0, 1, 0, 1])


@pytest.mark.parametrize(
    ("files", "match"),
    [
        ({"a.yaml": {"base": "b.yaml", "name": "a"}}, r"a\.yaml: 'base: b\.yaml': no such scenario file"),
        ({"a.yaml": {"base": "b.yaml", "name": "a"}, "b.yaml": {"base": "a.yaml", "name": "b"}},
         r"b\.yaml: 'base: a\.yaml' makes a cycle \(a\.yaml -> b\.yaml -> a\.yaml\)"),
        ({"a.yaml": {"base": "b.yaml"}, "b.yaml": minimal()}, r"a\.yaml: a scenario with a 'base' must set"),
        ({"a.yaml": {"base": 3, "name": "a"}}, r"a\.yaml: 'base' must be the file name"),
        ({"a.yaml": {"base": "b.yaml", "name": "a", "agent": {"gama": 1}}, "b.yaml": minimal()},
         r"a\.yaml: unknown key 'agent\.gama'"),
        ({"a.yaml": {"base": "b.yaml", "name": "a"}, "b.yaml": minimal(radoi={})}, r"b\.yaml: unknown key 'radoi'"),
    ],
)
def test_base_errors_name_the_file(tmp_path, files, match):
    for name, data in files.items():
        (tmp_path / name).write_text(yaml.safe_dump(data))
    with pytest.raises(ScenarioError, match=match):
        load_scenario(tmp_path / "a.yaml")


def test_base_is_refused_outside_a_file():
    with pytest.raises(ScenarioError, match="'base' is only understood in a scenario file"):
        parse_scenario(minimal(base="x.yaml"), path="my.yaml")


@pytest.mark.parametrize(("sim", "rate", "every"), [
    ({"step": 0.05}, 10.0, 2),  # 10 Hz agents, 20 Hz steps: /clock at 10 Hz
    ({"step": 0.02}, 2.5, 20),
    ({"step": 0.03}, 10.0, 1),  # the period is no whole number of steps: every step
    ({"step": 0.05, "clock_every": 3}, 10.0, 3),  # given explicitly
])
def test_clock_every_defaults_to_the_agents_control_period(sim, rate, every):
    sc = parse_scenario(minimal(sim=sim, agent={"rate_hz": rate}))
    assert sc.clock_every == every


def test_fault_events_parse() -> None:
    sc = parse_scenario(minimal(events=[
        {"t": 2.0, "fault": {"robot": 1, "kind": "corrupt", "bytes": 3, "duration": 1.5}, "label": "noise"},
        {"t": 1.0, "fault": {"robot": 0, "kind": "drop", "duration": 2.0}}]))
    assert [e.kind for e in sc.events] == ["fault", "fault"]
    assert sc.events[0].value == {"robot": 0, "kind": "drop", "duration": 2.0, "delay": None, "bytes": None}
    assert sc.events[1].value["bytes"] == 3 and sc.events[1].label == "noise"


def test_connectivity_without_formation_needs_no_goal():
    sc = parse_scenario({"name": "c", "duration": 5.0, "robots": {"count": 3}, "tasks": ["connectivity"],
                         "radio": {"range": 0.8}, "connectivity": {"epsilon": 0.1}}, path="c.yaml")
    assert sc.tasks == ("connectivity",) and not sc.has_formation
    assert sc.connectivity_radius == 0.8  # defaults to the radio range
    assert not np.any(sc.f_star)
