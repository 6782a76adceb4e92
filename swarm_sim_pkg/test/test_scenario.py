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
    installed_dirs,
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
        (minimal(radio={"loss": 1.5}), r"'radio.loss' must be a number in \[0, 1\], got 1.5"),
        (minimal(robot_model="tank"), r"'robot_model' must be one of epuck, point"),
        (minimal(events=[{"t": 1.0, "robot_off": [1]}]), r"unknown key 'events\[0\].robot_off'"),
        (minimal(events=[{"t": -1.0, "robots_off": [1]}]), r"'events\[0\].t' must be a number in \[0, inf\]"),
        (minimal(goal={"f_star": [1, 2], "gamma_diag": [1] * 5}), r"'goal.f_star' must be a list of 5"),
        ({"name": "x", "robots": {"count": 2}}, r"missing key 'duration'"),
        (minimal(sim={"lockstep": "yes"}), r"'sim.lockstep' must be true or false"),
        (minimal(agent={"broadcast_stagger": 1}), r"'agent.broadcast_stagger' must be true or false"),
        (minimal(sim={"clock_every": -1}), r"'sim.clock_every' must be an integer in \[0, 1000\]"),
        (minimal(sim={"clock_every": 1.5}), r"'sim.clock_every' must be an integer"),
        (minimal(events=[{"t": 1.0, "fault": {"robot": 0, "kind": "unplug"}}]),
         r"'events\[0\].fault.kind' must be one of drop, delay, corrupt"),
        (minimal(events=[{"t": 1.0, "fault": {"robot": 0, "kind": "drop"}}]),
         r"missing key 'events\[0\].fault.duration' \(needed by kind drop\)"),
        (minimal(events=[{"t": 1.0, "fault": {"robot": -1, "kind": "drop", "duration": 1}}]),
         r"'events\[0\].fault.robot' must be an integer in \[0, 9999\], got -1"),
        (minimal(events=[{"t": 1.0, "fault": {"robot": 0, "kind": "delay", "delay": -0.1}}]),
         r"'events\[0\].fault.delay' must be a number in"),
        (minimal(events=[{"t": 1.0, "fault": {"robot": 0, "kind": "corrupt", "byts": 3}}]),
         r"unknown key 'events\[0\].fault.byts'"),
        (minimal(tasks=["formation", "flocking"]), r"'tasks\[1\]' must be one of formation, connectivity"),
        (minimal(tasks=[]), r"'tasks' must be a non-empty list"),
        (minimal(tasks=["connectivity"], radio={"range": 1.0}), r"'goal.f_star' is given but 'tasks' has no formation"),
        (minimal(tasks=["formation", "connectivity"]), r"'connectivity.radius' is needed when the radio range"),
        (minimal(tasks=["formation", "connectivity"], radio={"range": 1.0}, connectivity={"gains": "slow"}),
         r"'connectivity.gains' must be auto, one of thesis, thesis_leaders, fast"),
        (minimal(tasks=["formation", "connectivity"], radio={"range": 1.0}, connectivity={"n_max": 1}),
         r"'connectivity.n_max' must be a whole number of robots >= 2, got 1"),
        (minimal(tasks=["formation", "connectivity"], radio={"range": 1.0}, connectivity={"n_max": 2.5}),
         r"'connectivity.n_max' must be a whole number of robots >= 2, got 2.5"),
        (minimal(tasks=["formation", "connectivity"], radio={"range": 1.0}, connectivity={"n_max": 2}),
         r"'connectivity.n_max' is 2, below the scenario's 3 robots"),
        (minimal(tasks=["formation", "connectivity"], radio={"range": 1.0}, connectivity={"ratio": 1.0}),
         r"'connectivity.ratio' must be a number in \[1.5, 1000\], got 1.0"),
        (minimal(connectivity={"gains": {"gamma": 1, "kp": 1, "ki": 1, "k1": 1, "k2": 1}}),
         r"missing key 'connectivity.gains.k3'"),
        (minimal(connectivity={"gains": {"gamma": 1, "kp": 1, "ki": 1, "k1": 1, "k2": 1, "k3": 0}}),
         r"'connectivity.gains.k3' must be a number in \(0, inf\), got 0"),
        (minimal(connectivity={"epsilon": 1.0}), r"'connectivity.epsilon' must be a number in \(0, 1\), got 1.0"),
        (minimal(connectivity={"leaders": [3]}), r"'connectivity.leaders\[0\]' must be a robot id in 0..2"),
        (minimal(connectivity={"leader_velocity": [1, 2]}), r"'connectivity.leader_velocity' must be \[vx, ay, kx\]"),
        # values the consumers refuse, named at load (issue 19): enumerations of the agent core,
        # the nodes' declared ranges (swarm_common.limits), ids against the robots
        (minimal(agent={"estimator": "pi"}), r"'agent.estimator' must be one of PI, P, central, got 'pi'"),
        (minimal(agent={"controller": "first_order_centrl"}),
         r"'agent.controller' must be one of first_order, first_order_central, second_order_p, second_order_pi"),
        (minimal(agent={"weight_scheme": "metropolis_hastings"}), r"'agent.weight_scheme' must be one of equal"),
        (minimal(agent={"exchange": "ledgers"}), r"'agent.exchange' must be one of ledger, plain"),
        (minimal(agent={"safe_dist": 0.1}), r"'agent.safe_dist' must be a number in \[0.121, 5\], got 0.1"),
        (minimal(agent={"rate_hz": 500}), r"'agent.rate_hz' must be a number in \[0.1, 200\], got 500"),
        (minimal(agent={"avoidance": 1}), r"'agent.avoidance' must be true or false, got 1"),
        (minimal(events=[{"t": 1.0, "robots_off": [12]}]),
         r"'events\[0\].robots_off' names robot 12, which does not exist at t = 1 s \(robots 0-2\)"),
        (minimal(events=[{"t": 1.0, "robots_on": []}]), r"'events\[0\].robots_on' must be a non-empty list"),
        (minimal(events=[{"t": 1.0, "add_robot": {"id": 2, "pose": [0, 0, 0]}}]),
         r"'events\[0\].add_robot.id' 2 is already a robot at t = 1 s \(robots 0-2\)"),
        (minimal(events=[{"t": 2.0, "robots_off": [5]}, {"t": 1.0, "add_robot": {"id": 4, "pose": [0, 0, 0]}}]),
         r"'events\[0\].robots_off' names robot 5, which does not exist at t = 2 s \(robots 0-2, 4\)"),
        (minimal(events=[{"t": 1.0, "add_robot": {"id": 4, "pose": [0, ".", 0]}}]),
         r"'events\[0\].add_robot.pose\[1\]' must be a number, got '.'"),
        (minimal(events=[{"t": 1.0, "fault": {"robot": 7, "kind": "drop", "duration": 1}}]),
         r"'events\[0\].fault.robot' names robot 7, which does not exist"),
        (minimal(events=[{"t": 1.0, "radio": {"latency": 100}}]),
         r"'events\[0\].radio.latency' must be a number in \[0, 60\], got 100"),
        (minimal(events=[{"t": 1.0, "radio": {}}]), r"'events\[0\].radio' must set at least one of"),
        (minimal(events=[{"t": 1.0, "goal": {"f_star": [0] * 5, "gamma_diag": [-1] * 5}}]),
         r"'events\[0\].goal.gamma_diag' must be >= 0"),
        (minimal(seed=-1), r"'seed' must be an integer in \[0, 2147483644\]"),
        (minimal(seed=1.5), r"'seed' must be an integer"),
        (minimal(duration=-5), r"'duration' must be a number in \(0, inf\), got -5"),
        (minimal(duration=0), r"'duration' must be a number in \(0, inf\), got 0"),
        (minimal(robots={"count": 3.5}), r"'robots.count' must be an integer in \[1, 1000\], got 3.5"),
        (minimal(robots={"count": 3, "area": [1, -1, -1, 1]}), r"'robots.area' must be .* with xmin < xmax"),
        (minimal(sim={"step": 0}), r"'sim.step' must be a number in \[0.0001, 1\], got 0"),
        (minimal(sim={"point_order": 3}), r"'sim.point_order' must be an integer in \[1, 2\], got 3"),
        (minimal(camera={"noise": -0.1}), r"'camera.noise' must be a number in \[0, 10\], got -0.1"),
        (minimal(radio={"range": -1}), r"'radio.range' must be a number in \[0, inf\], got -1"),
        (minimal(radio={"jitter": 61}), r"'radio.jitter' must be a number in \[0, 60\], got 61"),
        (minimal(drift={"slip_std": 0.5}), r"'drift.slip_std' must be a number in \[0, 0.1\], got 0.5"),
        (minimal(metrics={"settle_threshold": -0.1}), r"'metrics.settle_threshold' must be a number in \(0, inf\)"),
        (minimal(arena={"width": 0}), r"'arena.width' must be a number in \[0.07, 10000\], got 0"),
        (minimal(agent={"rate_hz": 0.1}, sim={"step": 0.0001}), r"make a control period of 100000 steps"),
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


SOURCE_SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


def test_base_may_name_an_installed_scenario_and_a_copy_keeps_its_base(tmp_path):
    """``base: epuck_experiment`` (no path, no .yaml) and a shipped scenario copied elsewhere, whose
    relative ``base: epuck_experiment.yaml`` is not next to it: both found among ``search``."""
    (tmp_path / "short.yaml").write_text("base: epuck_experiment\nname: short\nduration: 20\n")
    sc = load_scenario(tmp_path / "short.yaml", search=[SOURCE_SCENARIOS])
    full = load_scenario(SOURCE_SCENARIOS / "epuck_experiment.yaml")
    assert sc.n_robots == full.n_robots and np.array_equal(sc.f_star, full.f_star) and sc.duration == 20.0
    copy_ = tmp_path / "balanced.yaml"
    copy_.write_text((SOURCE_SCENARIOS / "epuck_experiment_balanced.yaml").read_text())
    assert load_scenario(copy_, search=[SOURCE_SCENARIOS]).raw == load_scenario(
        SOURCE_SCENARIOS / "epuck_experiment_balanced.yaml").raw
    with pytest.raises(ScenarioError, match=r"'base: nonesuch': no such scenario file next to it .* nor an "
                                            r"installed scenario"):
        (tmp_path / "bad.yaml").write_text("base: nonesuch\nname: bad\n")
        load_scenario(tmp_path / "bad.yaml", search=[SOURCE_SCENARIOS])


def test_the_installed_scenarios_are_found_by_default(tmp_path):
    pytest.importorskip("ament_index_python")
    dirs = installed_dirs()
    assert dirs and (dirs[0] / "epuck_experiment.yaml").is_file(), dirs
    (tmp_path / "short.yaml").write_text("base: epuck_experiment\nname: short\nduration: 20\n")
    assert load_scenario(tmp_path / "short.yaml").n_robots == 8


def test_events_after_a_shortened_duration_are_dropped_with_a_note():
    sc = parse_scenario(minimal(duration=20.0, events=[{"t": 10.0, "robots_off": [1]}, {"t": 30.0, "robots_on": [1]},
                                                       {"t": 20.0, "robots_on": [1]}]), path="my.yaml")
    assert [(e.t, e.kind) for e in sc.events] == [(10.0, "robots_off"), (20.0, "robots_on")]
    assert sc.notes == ("events[1] (t = 30 s) is after the end of the run (20 s): dropped",)


def test_a_key_given_twice_is_named_with_its_lines(tmp_path):
    p = tmp_path / "twice.yaml"
    p.write_text("name: twice\nduration: 10\nrobots: {count: 3}\ngoal: {f_star: [0, 0, 1, 0, 1], gamma_diag: "
                 "[1, 1, 1, 1, 1]}\nagent:\n  gamma: 0.1\n  a0: 0.2\n  gamma: 0.3\n")
    with pytest.raises(ScenarioError, match=r"twice\.yaml: not valid YAML: line 8: key 'gamma' is given twice "
                                            r"\(first on line 6\)"):
        load_scenario(p)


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
