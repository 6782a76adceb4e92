"""The runner's pure parts: agent grouping into processes and the multi-seed summary."""

from __future__ import annotations

from pathlib import Path

import pytest

from swarm_sim_pkg.tools import runner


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

    monkeypatch.setattr(runner, "executable", lambda pkg, exe: f"/bin/{exe}")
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
