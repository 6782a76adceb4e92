"""Scenario keys of target localization: ``targets`` and ``localization`` (good inputs, conversions, errors)."""

from __future__ import annotations

import math

import pytest
import yaml

from swarm_sim_pkg.core.scenario import ScenarioError, load_scenario, parse_scenario

SENSOR = {"kind": "range_bearing", "a0": 0.01, "a1": 0.3, "a2": 0.05, "alpha": 5.0, "range_max": 1.5}


def loc_scenario(**over):
    d = {"name": "t", "duration": 10.0, "robots": {"count": 3}, "tasks": ["localization"],
         "targets": [{"start": [0.5, 0.5], "velocity": [0.01, 0.0], "q": [0.001, 0.002]}],
         "localization": {"sensors": dict(SENSOR), "gain": 2.0}}
    for k, v in over.items():
        if k == "loc":
            d["localization"].update(v)
        else:
            d[k] = v
    return d


def test_targets_and_localization_parse_in_si():
    sc = parse_scenario(loc_scenario(targets=[
        {"start": [0.5, 0.5], "velocity": [0.01, 0.0], "q": [0.001, 0.002]},
        {"id": 7, "start": [-1, 2], "q": [[0.01, 0.002], [0.002, 0.02]]},
        {"start": [0.0, 0.0]}]))
    assert [t.id for t in sc.targets] == [0, 7, 2]
    t0, t7, t2 = sc.targets
    assert t0.start == (0.5, 0.5) and t0.velocity == (0.01, 0.0) and t0.q == ((0.001, 0.0), (0.0, 0.002))
    assert t7.q_upper == (0.01, 0.002, 0.02) and t7.velocity == (0.0, 0.0)
    assert t2.q == ((0.0, 0.0), (0.0, 0.0))
    loc = sc.localization
    assert loc is not None and loc.uniform and loc.scheme == "onetime" and loc.cost == "det"
    assert loc.gain == 2.0 and loc.consensus == (10.0, 10.0, 10.0) and loc.rate_hz == 10.0
    assert loc.sample_dt == pytest.approx(0.1) and loc.linearize is None and loc.blend is None
    m = loc.sensor(2)
    assert (m.kind, m.a0, m.a1, m.a2, m.alpha, m.range_max) == ("range_bearing", 0.01, 0.3, 0.05, 5.0, 1.5)
    assert loc.sensor(99) is m  # one model for every robot, added ones too
    assert "formation" not in sc.tasks and not sc.has_formation


def test_heterogeneous_sensors_defaults_and_options():
    sensors = [dict(SENSOR), {"kind": "range_only", "a0": 0.02, "a1": 0.4, "a2": 0.1},
               {"a0": 0.01, "a1": 0.3, "a2": 0.0, "range_max": None}]
    sc = parse_scenario(loc_scenario(
        targets=[{"start": [0, 0]}, {"start": [1, 1]}], sim={"ground_truth_rate": 20.0},
        loc={"sensors": sensors, "rate_hz": 5.0, "scheme": "kalman", "cost": "trace", "consensus": [1, 2, 3],
             "linearize": [1.0, 1.0], "blend": [0.25, 0.75]}))
    loc = sc.localization
    assert not loc.uniform and [m.kind for m in loc.sensors] == ["range_bearing", "range_only", "range_bearing"]
    assert loc.sensor(1).alpha == 5.0 and loc.sensor(1).range_max == math.inf  # the defaults
    assert loc.sensor(2).range_max == math.inf
    assert (loc.scheme, loc.cost, loc.consensus, loc.linearize, loc.blend) == (
        "kalman", "trace", (1.0, 2.0, 3.0), (1.0, 1.0), (0.25, 0.75))
    with pytest.raises(ScenarioError, match="no sensor for robot 3"):
        loc.sensor(3)


def test_thesis_units_scale_the_sensors_and_the_det_gain():
    thesis = {"a0": 0.3528, "a1": 15.625, "a2": 0.0008, "alpha": 5.0, "range_max": 50.0}
    s = 0.01
    for cost, factor in (("det", 1 / s**2), ("trace", 1.0)):
        sc = parse_scenario(loc_scenario(units={"length_scale": s},
                                         loc={"units": "thesis", "sensors": thesis, "gain": 20.0, "cost": cost}))
        m = sc.localization.sensor(0)
        assert m.a0 == pytest.approx(0.3528 * s * s) and m.a1 == pytest.approx(0.15625)
        assert m.a2 == 0.0008 and m.range_max == pytest.approx(0.5)
        assert sc.localization.gain == pytest.approx(20.0 * factor)
        assert sc.targets[0].start == (0.5, 0.5)  # positions stay in metres


def test_targets_without_the_task_need_sensors_but_no_gain():
    sc = parse_scenario(loc_scenario(tasks=["formation"], goal={"f_star": [0, 0, 1, 0, 1], "gamma_diag": [1] * 5},
                                     loc={"gain": None}))
    assert sc.localization is not None and sc.localization.gain == 0.0
    # no targets: no localization at all
    d = loc_scenario(tasks=["formation"], goal={"f_star": [0, 0, 1, 0, 1], "gamma_diag": [1] * 5})
    del d["targets"], d["localization"]
    sc = parse_scenario(d)
    assert sc.targets == () and sc.localization is None


@pytest.mark.parametrize("over, key", [
    ({"targets": {"start": [0, 0]}}, "'targets' must be a list"),
    ({"targets": [{"velocity": [0, 0]}]}, "missing key 'targets[0].start'"),
    ({"targets": [{"start": [0, 0], "speed": 1}]}, "unknown key 'targets[0].speed'"),
    ({"targets": [{"start": [0]}]}, "'targets[0].start' must be [x, y]"),
    ({"targets": [{"start": [0, "a"]}]}, "'targets[0].start[1]' must be a number"),
    ({"targets": [{"start": [0, math.inf]}]}, "'targets[0].start[1]' must be a finite"),
    ({"targets": [{"start": [0, 0], "velocity": [1]}]}, "'targets[0].velocity' must be [vx, vy]"),
    ({"targets": [{"start": [0, 0], "q": [-0.1, 0]}]}, "'targets[0].q[0]' must be"),
    ({"targets": [{"start": [0, 0], "q": [[1, 0.5], [0.4, 1]]}]}, "'targets[0].q' must be symmetric"),
    ({"targets": [{"start": [0, 0], "q": [[1, 2], [2, 1]]}]}, "'targets[0].q' must be positive semi-definite"),
    ({"targets": [{"start": [0, 0], "q": 0.1}]}, "'targets[0].q' must be [qxx, qyy]"),
    ({"targets": [{"start": [0, 0], "id": -1}]}, "'targets[0].id' must be an integer"),
    ({"targets": [{"start": [0, 0], "id": 1}, {"start": [0, 0]}]}, "'targets[1].id' 1 is already the id of targets[0]"),
    ({"targets": []}, "'tasks' has localization but 'targets' lists none"),
    ({"loc": {"sensors": None}}, "missing key 'localization.sensors'"),
    ({"loc": {"sensors": 3}}, "'localization.sensors' must be a mapping"),
    ({"loc": {"sensors": [SENSOR, SENSOR]}}, "'localization.sensors' lists 2 sensors for 3 robots"),
    ({"loc": {"sensors": {**SENSOR, "kind": "sonar"}}}, "'localization.sensors.kind' must be one of"),
    ({"loc": {"sensors": {**SENSOR, "beta": 1}}}, "unknown key 'localization.sensors.beta'"),
    ({"loc": {"sensors": {"a0": 0.1, "a1": 0.2}}}, "missing key 'localization.sensors.a2'"),
    ({"loc": {"sensors": [SENSOR, SENSOR, {**SENSOR, "a0": 0}]}}, "'localization.sensors[2].a0' must be"),
    ({"loc": {"sensors": {**SENSOR, "a1": -1}}}, "'localization.sensors.a1' must be"),
    ({"loc": {"sensors": {**SENSOR, "alpha": 0}}}, "'localization.sensors.alpha' must be"),
    ({"loc": {"sensors": {**SENSOR, "range_max": 0}}}, "'localization.sensors.range_max' must be > 0"),
    ({"loc": {"units": "mm"}}, "'localization.units' must be one of si, thesis"),
    ({"loc": {"rate_hz": 0}}, "'localization.rate_hz' must be"),
    ({"loc": {"rate_hz": 20.0}}, "'localization.rate_hz' (20) must divide 'sim.ground_truth_rate' (10)"),
    ({"loc": {"rate_hz": 3.0}}, "'localization.rate_hz' (3) must divide"),
    ({"loc": {"scheme": "ekf"}}, "'localization.scheme' must be one of onetime, kalman"),
    ({"loc": {"cost": "max"}}, "'localization.cost' must be one of det, trace"),
    ({"loc": {"gain": None}}, "missing key 'localization.gain'"),
    ({"loc": {"gain": -1}}, "'localization.gain' must be"),
    ({"loc": {"consensus": [1, 2]}}, "'localization.consensus' must be [gamma, kp, ki]"),
    ({"loc": {"consensus": [1, 0, 1]}}, "'localization.consensus[1]' must be a finite number > 0"),
    ({"loc": {"linearize": [1]}}, "'localization.linearize' must be [x, y]"),
    ({"loc": {"blend": [1, 1]}}, "'localization.blend' must list one weight per target (1)"),
    ({"loc": {"blend": [0.5]}}, "'localization.blend' must sum to 1"),
    ({"loc": {"blend": [0]}}, "'localization.blend[0]' must be a finite number > 0"),
    ({"loc": {"speed": 1}}, "unknown key 'localization.speed'"),
    ({"tasks": ["localization", "tracking"]}, "'tasks[1]' must be one of"),
])
def test_bad_inputs_name_the_key(over, key):
    with pytest.raises(ScenarioError) as exc:
        parse_scenario(loc_scenario(**over), path="f.yaml")
    assert key in str(exc.value) and str(exc.value).startswith("f.yaml: ")


def test_sensors_without_targets_and_lists_with_added_robots_are_refused():
    d = loc_scenario(tasks=["formation"], goal={"f_star": [0, 0, 1, 0, 1], "gamma_diag": [1] * 5})
    del d["targets"]
    with pytest.raises(ScenarioError, match=r"'localization\.sensors' is given but 'targets' lists none"):
        parse_scenario(d)
    d = loc_scenario(loc={"sensors": [SENSOR] * 3},
                     events=[{"t": 1.0, "add_robot": {"id": 3, "pose": [0, 0, 0]}}])
    with pytest.raises(ScenarioError, match="the events add robot 3: give one mapping"):
        parse_scenario(d)
    d["localization"]["sensors"] = SENSOR  # one mapping for all: fine
    assert parse_scenario(d).localization.sensor(3).a0 == SENSOR["a0"]


def test_base_variants_replace_target_lists_whole(tmp_path):
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(loc_scenario(targets=[{"start": [0, 0]}, {"start": [1, 1]}])))
    (tmp_path / "v.yaml").write_text(yaml.safe_dump({"base": "base.yaml", "name": "v", "targets": [{"start": [2, 2]}],
                                                     "localization": {"scheme": "kalman"}}))
    sc = load_scenario(tmp_path / "v.yaml")
    assert [t.start for t in sc.targets] == [(2.0, 2.0)]
    assert sc.localization.scheme == "kalman" and sc.localization.gain == 2.0  # mappings merge key by key


def test_teams_and_max_speed():
    teams = [{"robots": [0, 1], "targets": [0], "gain": 3.0}, {"robots": [2], "targets": [0], "gain": 0.0}]
    sc = parse_scenario(loc_scenario(loc={"teams": teams, "max_speed": 0.1}))
    assert sc.localization.teams[0].robots == (0, 1) and sc.localization.teams[1].gain == 0.0
    assert sc.localization.team_of(2, 3, [0]).robots == (2,) and sc.localization.max_speed == 0.1
    assert parse_scenario(loc_scenario()).localization.max_speed == math.inf
    # thesis units: team gains scale like the gain (det: s^-2), the speed limit by s
    th = parse_scenario(loc_scenario(units={"length_scale": 0.02}, loc={"units": "thesis", "teams": teams,
                                                                        "max_speed": 1.0,
                                                                        "sensors": {**SENSOR, "range_max": 40.0}}))
    assert th.localization.teams[0].gain == pytest.approx(3.0 / 0.02**2) and th.localization.max_speed == 0.02
    # without a global gain the teams carry it
    d = loc_scenario(loc={"teams": teams})
    del d["localization"]["gain"]
    assert parse_scenario(d).localization.teams[0].gain == 3.0


@pytest.mark.parametrize(("teams", "key"), [
    ([{"robots": [0, 1], "targets": [0], "gain": 1.0}], "robot 2 is in no team"),
    ([{"robots": [0, 1, 2], "targets": [5], "gain": 1.0}], r"teams\[0\].targets"),
    ([{"robots": [0, 1], "targets": [0], "gain": 1.0}, {"robots": [1, 2], "targets": [0], "gain": 1.0}],
     r"robot 1 is already in teams\[0\]"),
    ([{"robots": [0, 1, 2], "targets": [0]}], r"teams\[0\]' must be a mapping with exactly robots, targets, gain"),
    ([{"robots": [0, 1, 2], "targets": [0], "gain": -1.0}], r"teams\[0\].gain"),
    ("all", "must be a list"),
])
def test_bad_teams_name_the_problem(teams, key):
    with pytest.raises(ScenarioError, match=key):
        parse_scenario(loc_scenario(loc={"teams": teams}))
    with pytest.raises(ScenarioError, match="max_speed"):
        parse_scenario(loc_scenario(loc={"max_speed": 0.0}))
