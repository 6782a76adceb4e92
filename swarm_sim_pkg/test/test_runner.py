"""The runner's pure parts: agent grouping into processes and the multi-seed summary."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from swarm_sim_pkg.tools import launch, runner


def test_seeds_summary_takes_the_worst_case_per_phase_and_keeps_every_seed():
    m1 = {"phases": [{"final_error": 0.01, "final_centroid_error": 0.004, "final_covariance_error": 0.02},
                     {"final_error": 0.02, "final_centroid_error": 0.010, "final_covariance_error": 0.01}]}
    m2 = {"phases": [{"final_error": 0.03, "final_centroid_error": 0.001, "final_covariance_error": 0.04},
                     {"final_error": 0.01, "final_centroid_error": 0.020, "final_covariance_error": None}]}
    s = runner.seeds_summary({1: m1, 2: m2})
    assert s["seeds"] == [1, 2]
    p1, p2 = s["phases"]
    assert (p1["worst_final_error"], p1["worst_final_centroid_error"], p1["worst_final_covariance_error"]) == (
        0.03, 0.004, 0.04)
    assert p2["worst_final_centroid_error"] == 0.020
    assert p2["worst_final_covariance_error"] is None  # a missing value is the worst case
    assert p1["per_seed"]["2"]["final_error"] == 0.03


def test_seeds_summary_counts_a_run_that_stopped_early_as_missing():
    s = runner.seeds_summary({1: {"phases": [{"final_error": 0.01}] * 2}, 2: {"phases": [{"final_error": 0.02}]}})
    assert [p["worst_final_error"] for p in s["phases"]] == [0.02, None]


class _FakeRun(runner.Run):
    def start(self, name, cmd, *, essential, robots=None):  # record instead of starting processes
        self.started = [*getattr(self, "started", []), (name, cmd, list(robots or []))]


@pytest.mark.parametrize(("per", "names"), [
    (1, ["agent_0", "agent_1", "agent_2", "agent_3", "agent_4"]),
    (2, ["agents_0-1", "agents_2-3", "agents_4"]),
    (0, ["agents_0-4"]),
])
def test_agents_are_grouped_into_processes(monkeypatch, per, names):
    from swarm_sim_pkg.core.scenario import parse_scenario

    monkeypatch.setattr(launch, "executable", lambda pkg, exe: f"/bin/{exe}")  # where Run looks it up
    sc = parse_scenario({"name": "t", "duration": 10.0, "robots": {"count": 5},
                         "goal": {"f_star": [0, 0, 1, 0, 1], "gamma_diag": [1, 1, 1, 1, 1]}})
    run = _FakeRun(sc=sc, out=Path("/nonexistent"), speed=1.0, seed=1, estimator="central", domain=1,
                   agents_per_process=per)
    run.start_agents(list(range(5)))
    assert [n for n, _, _ in run.started] == names
    assert sorted(k for _, _, robots in run.started for k in robots) == [0, 1, 2, 3, 4]
    for _, cmd, robots in run.started:
        assert "-p" in cmd and "estimator:=central" in cmd and "use_sim_time:=true" in cmd
        if per == 1:
            assert cmd[0] == "/bin/agent_node" and f"__ns:=/epuck_{robots[0]}" in cmd
            assert f"robot_id:={robots[0]}" in cmd
        else:
            assert cmd[:2] == ["/bin/agent_group", "--ids"] and cmd[2:2 + len(robots)] == [str(k) for k in robots]
            assert not any(a.startswith("robot_id:=") or a.startswith("__ns:=") for a in cmd)


LOC = {"name": "t", "duration": 10.0, "robots": {"count": 3}, "tasks": ["localization"], "robot_model": "epuck",
       "targets": [{"start": [0.5, 0.5], "velocity": [0.01, -0.02], "q": [[0.001, 0.0005], [0.0005, 0.002]]},
                   {"id": 4, "start": [-0.5, 0.0]}],
       "localization": {"sensors": {"a0": 0.01, "a1": 0.3, "a2": 0.05}, "gain": 2.0, "rate_hz": 5.0,
                        "consensus": [1.0, 2.0, 3.0]}}


def _loc(**over):
    from swarm_sim_pkg.core.scenario import parse_scenario

    d = {**LOC, **over}
    if "loc" in d:
        d["localization"] = {**LOC["localization"], **d.pop("loc")}
    return parse_scenario(d)


def test_localization_params_of_an_agent():
    p = runner.localization_params(_loc(), 1)
    assert p == {
        "loc_scheme": "onetime", "loc_cost": "det", "loc_gain": 2.0, "loc_consensus": [1.0, 2.0, 3.0], "loc_n": 3,
        "loc_targets": [0, 4], "loc_model_kind": "range_bearing", "loc_model": [0.01, 0.3, 0.05, 5.0, float("inf")],
        "loc_q": [0.001, 0.0005, 0.002, 0.0, 0.0, 0.0], "loc_target_velocity": [0.01, -0.02, 0.0, 0.0],
        "loc_linearize": [], "loc_sample_dt": 0.2, "loc_max_speed": float("inf"), "loc_blend": []}
    p = runner.localization_params(_loc(loc={"linearize": [1, 2], "blend": [0.5, 0.5], "scheme": "kalman"}), 0)
    assert (p["loc_linearize"], p["loc_blend"], p["loc_scheme"]) == ([1.0, 2.0], [0.5, 0.5], "kalman")
    # not a task of the agents: no loc_* parameters, though the sensors still run
    sc = _loc(tasks=["formation"], goal={"f_star": [0, 0, 1, 0, 1], "gamma_diag": [1] * 5})
    assert runner.localization_params(sc, 0) == {}
    assert runner.target_sensor_params(sc, 9)["seed"] == 9
    # as text on the command line: inf and [] (an unset ROS parameter) pass
    args = runner.ros_args(runner.localization_params(_loc(), 0))
    assert "loc_model:=[0.01,0.3,0.05,5.0,.inf]" in args and "loc_blend:=[]" in args and "loc_targets:=[0,4]" in args


def test_teams_split_targets_gains_and_n_and_feed_the_metrics():
    teams = [{"robots": [0, 2], "targets": [4], "gain": 0.0}, {"robots": [1], "targets": [0, 4], "gain": 5.0}]
    sc = _loc(loc={"teams": teams, "max_speed": 0.05})
    p0, p1 = runner.localization_params(sc, 0), runner.localization_params(sc, 1)
    assert (p0["loc_targets"], p0["loc_gain"], p0["loc_n"], p0["loc_q"], p0["loc_target_velocity"]) == \
        ([4], 0.0, 2, [0.0, 0.0, 0.0], [0.0, 0.0])
    assert (p1["loc_targets"], p1["loc_gain"], p1["loc_n"], p1["loc_max_speed"]) == ([0, 4], 5.0, 1, 0.05)
    assert runner.localization_params(sc, 2)["loc_targets"] == [4]
    cfg = runner.localization_config(sc)
    assert dict(cfg.trackers) == {0: [1], 4: [0, 2, 1]} and cfg.sensors == 3 and cfg.scheme == "onetime"
    assert runner.localization_config(_loc(tasks=["formation"], goal={"f_star": [0, 0, 1, 0, 1],
                                                                     "gamma_diag": [1] * 5})) is None


def test_target_sensor_params_per_robot_and_the_sensor_offset():
    sensors = [{"a0": 0.01, "a1": 0.3, "a2": 0.05}, {"kind": "range_only", "a0": 0.02, "a1": 0.4, "a2": 0.1,
                                                      "range_max": 2.0}, {"a0": 0.03, "a1": 0.5, "a2": 0.0}]
    sc = _loc(loc={"sensors": sensors}, agent={"ref_offset": 0.04})
    p = runner.target_sensor_params(sc, 5)
    assert p == {"use_sim_time": True, "rate_hz": 5.0, "robot_ids": [0, 1, 2],
                 "kinds": ["range_bearing", "range_only", "range_bearing"], "a0": [0.01, 0.02, 0.03],
                 "a1": [0.3, 0.4, 0.5], "a2": [0.05, 0.1, 0.0], "alpha": [5.0, 5.0, 5.0],
                 "range_max": [float("inf"), 2.0, float("inf")], "sensor_offset": 0.04, "seed": 5}
    assert runner.target_sensor_params(_loc(robot_model="point"), 5)["sensor_offset"] == 0.0
    # one model for all: the robots the events add carry one too
    sc = _loc(events=[{"t": 2.0, "add_robot": {"id": 7, "pose": [0, 0, 0]}}])
    assert runner.target_sensor_params(sc, 1)["robot_ids"] == [0, 1, 2, 7]
    assert runner.localization_params(sc, 7)["loc_model"][:3] == [0.01, 0.3, 0.05]
    no_targets = {k: v for k, v in LOC.items() if k not in ("targets", "localization")}
    assert runner.target_sensor_params(_loc(**{**no_targets, "tasks": ["connectivity"], "targets": [],
                                               "localization": {}, "connectivity": {"radius": 1.0}}), 1) is None


def test_agents_with_different_sensors_never_share_a_process(monkeypatch):
    monkeypatch.setattr(launch, "executable", lambda pkg, exe: f"/bin/{exe}")  # where Run looks it up
    a, b = {"a0": 0.01, "a1": 0.3, "a2": 0.05}, {"kind": "range_only", "a0": 0.02, "a1": 0.4, "a2": 0.1}
    sc = _loc(robots={"count": 5}, loc={"sensors": [a, b, a, a, b]})
    run = _FakeRun(sc=sc, out=Path("/nonexistent"), speed=1.0, seed=1, estimator=None, domain=1, agents_per_process=0)
    run.start_agents(list(range(5)))
    assert [(n, robots) for n, _, robots in run.started] == [("agents_0-3", [0, 2, 3]), ("agents_1-4", [1, 4])]
    for _, cmd, robots in run.started:
        kind = "range_only" if robots[0] in (1, 4) else "range_bearing"
        assert f"loc_model_kind:={kind}" in cmd and "loc_n:=3" not in cmd and "loc_n:=5" in cmd
        assert not any(x.startswith("robot_id:=") for x in cmd)
    run = _FakeRun(sc=_loc(robots={"count": 4}), out=Path("/nonexistent"), speed=1.0, seed=1, estimator=None,
                   domain=1, agents_per_process=0)
    run.start_agents(list(range(4)))
    assert [n for n, _, _ in run.started] == ["agents_0-3"]  # alike sensors: one process


def test_launch_starts_one_target_sensor_when_the_scenario_has_targets(monkeypatch, tmp_path):
    monkeypatch.setattr(launch, "executable", lambda pkg, exe: f"/bin/{exe}")  # where Run looks it up
    for sc, want in ((_loc(), 1), (_loc(tasks=["connectivity"], connectivity={"radius": 1.0}, targets=[],
                                        localization={}), 0)):
        run = _FakeRun(sc=sc, out=tmp_path, speed=1.0, seed=3, estimator=None, domain=1)
        runner.launch(run, tmp_path / "s.yaml")
        sensors = [cmd for n, cmd, _ in run.started if n == "target_sensor"]
        assert len(sensors) == want
        if want:
            assert sensors[0][0] == "/bin/target_sensor_node" and "seed:=6" in sensors[0]
            assert "robot_ids:=[0,1,2]" in sensors[0] and "sensor_offset:=0.035" in sensors[0]


# ---------------------------------------------------------------- issue 19: outcomes a script can trust
def _scenario(tmp_path: Path, **over) -> Path:
    import yaml

    d = {"name": "t", "duration": 10.0, "robots": {"count": 3},
         "goal": {"f_star": [0, 0, 1, 0, 1], "gamma_diag": [1, 1, 1, 1, 1]}}
    d.update(over)
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(d))
    return p


@pytest.mark.parametrize(("over", "args", "match"), [
    ({"agent": {"estimator": "pi"}}, [], r"'agent.estimator' must be one of PI, P, central, got 'pi'"),
    ({"agent": {"controller": "first_order_centrl"}}, [], r"'agent.controller' must be one of first_order,"),
    ({"agent": {"gamma": 0.0}}, [], r"'agent.gamma': robot 0's agent would refuse it: gamma: expected a finite "
                                    r"value > 0, got 0.0"),
    ({"events": [{"t": 1.0, "robots_off": [12]}]}, [], r"names robot 12, which does not exist"),
    ({}, ["--seed", "-1"], r"'--seed' must be an integer in \[0, 2147483644\]"),
    ({}, ["--seed", "2147483644", "--seeds", "2"], r"'--seed \+ --seeds - 1' must be an integer"),
    ({"robots": {"count": 3, "area": [0, 0.1, 0, 0.1], "min_separation": 0.2}}, [],
     r"cannot place 3 robots 0.2 m apart"),
    ({}, ["--speed", "0.0001"], r"--speed: expected a number in \[0.001, 1000\]"),
])
def test_a_value_a_process_would_refuse_is_refused_before_anything_starts(tmp_path, capsys, over, args, match):
    out = tmp_path / "out"
    rc = runner.main([str(_scenario(tmp_path, **over)), "--out", str(out), *args])
    err = capsys.readouterr().err
    assert rc == 2, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert re.search(match, lines[-1]) and lines[-1].startswith("swarm run: error: "), err
    assert all(ln.startswith(("usage: ", "  ")) for ln in lines[:-1]), err  # argparse's usage, then the one line
    assert "Traceback" not in err
    assert not out.exists()  # nothing was created either


def test_an_existing_out_is_refused_and_force_replaces_only_a_run(tmp_path, capsys):
    sc = _scenario(tmp_path)
    prev = tmp_path / "prev"
    (prev / "bag").mkdir(parents=True)
    (prev / "run.json").write_text("{}")
    assert runner.main([str(sc), "--out", str(prev)]) == 2
    assert "--out " + str(prev) + ": already exists and holds bag, run.json; choose another directory, or add " \
        "--force to replace it" in capsys.readouterr().err
    a_file = tmp_path / "file"
    a_file.write_text("x")
    assert runner.main([str(sc), "--out", str(a_file), "--force"]) == 2
    assert "exists and is not a directory" in capsys.readouterr().err
    other = tmp_path / "thesis"
    other.mkdir()
    (other / "chapter1.tex").write_text("precious")
    assert runner.main([str(sc), "--out", str(other), "--force"]) == 2
    assert "holds none; not removing it" in capsys.readouterr().err and (other / "chapter1.tex").exists()
    runner.check_out(prev, force=True)  # a previous run's output goes, whole
    assert not prev.exists()
    empty = tmp_path / "empty"
    empty.mkdir()
    runner.check_out(empty, force=False)  # an empty directory (mktemp -d) is fine


class _Log:
    name = "/run/logs/x.log"


@pytest.mark.parametrize(("essential", "code", "fails"), [
    (False, -9, False), (False, -15, False), (False, -2, False),  # a robot lost: killed from outside
    (False, 1, True), (False, 2, True), (False, -11, True), (False, -6, True),  # it ended by itself or crashed
    (True, -9, True), (True, 0, True), (True, 1, True),  # the recorder, simulator ... however they end
])
def test_which_ends_of_a_process_fail_the_run(essential, code, fails):
    c = runner.Child("agent_1", [], None, _Log(), essential)  # type: ignore[arg-type]
    why = runner.death(c, code)
    assert (why is not None) == fails
    if fails:
        assert why.startswith("agent_1 ") and "/run/logs/x.log" in why
        assert ("SIGSEGV" in why) == (code == -11)


def test_failures_name_each_missed_threshold():
    from swarm_sim_pkg.core.scenario import parse_scenario

    sc = parse_scenario({"name": "t", "duration": 10.0, "robots": {"count": 3}, "metrics": {"pass_threshold": 0.03},
                         "goal": {"f_star": [0, 0, 1, 0, 1], "gamma_diag": [1, 1, 1, 1, 1]}})
    m = {"phases": [{"index": 0, "final_error": 0.01}, {"index": 1, "final_error": 0.031},
                    {"index": 2, "final_error": None}],
         "connectivity": {"lambda2_min": 0.5, "floor": 0.6, "ever_disconnected": False}}
    assert runner.failures(m, sc) == ["phase 1: final e 3.10 % > 3 %", "phase 2: final e not measured > 3 %",
                                      "connectivity: true lambda_2 fell to 0.5 < floor 0.6"]
    m["phases"] = m["phases"][:1]
    m["connectivity"]["lambda2_min"] = 0.7
    assert runner.failures(m, sc) == []
