"""The localization task inside the ROS-free agent (core/agent.py).

A network of ``Agent`` objects (point robots, exact poses) exchanges its real packets in one
process, gets range-bearing readings drawn here from the truth, and is checked against the
centralized one-time fusion computed here ((sum_i Y_i)^-1 at the true target) and against the
D-optimal spread of the bearings.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from swarm_agent_pkg.core import localization as lc
from swarm_agent_pkg.core.agent import Agent, AgentConfig, InPacket
from swarm_common.validate import CoreValueError

S = 0.01  # 1 thesis unit = 1 cm
MODEL = lc.SensorModel().scaled(S)
MODEL_PARAMS = (MODEL.a0, MODEL.a1, MODEL.a2, MODEL.alpha, 1e9)
TARGET = np.array([1.0, 1.0])
START = np.array([(88.73, 106.76), (89.05, 75.98), (99.94, 77.93)]) * S  # thesis Fig 6.2


def network(n: int, **kw: object) -> list[Agent]:
    base = {"rate_hz": 10.0, "robot_model": "point", "tasks": ("localization",), "loc_n": n, "loc_targets": (7,),
            "loc_model": MODEL_PARAMS, "loc_consensus": (2.0, 2.0, 2.0), "neighbor_timeout": 1.0}
    base.update(kw)
    agents = [Agent(AgentConfig(robot_id=i, **base)) for i in range(n)]  # type: ignore[arg-type]
    for a in agents:
        a.tuning.avoidance = False
    return agents


def step_all(agents: list[Agent], p: np.ndarray, t: float, rng: np.random.Generator) -> list:
    for i, a in enumerate(agents):
        a.locate([p[i, 0], p[i, 1], 0.3 * i])  # headings differ: bearings are body-frame
        z = lc.sample_measurement(MODEL, p[i], TARGET, rng)
        assert z is not None
        d = z - p[i]
        a.measure("range_bearing", [7], [float(np.hypot(*d))], [math.atan2(d[1], d[0]) - 0.3 * i], t)
    res = [a.step(t) for a in agents]
    for i, r in enumerate(res):
        pk = r.packet
        for j, b in enumerate(agents):
            if j != i:
                b.receive(InPacket(sender=i, ref=tuple(pk.ref), degree=pk.degree, names=pk.names, sizes=pk.sizes,
                                   data=pk.data), t)
    return res


def test_static_agents_recover_the_centralized_covariance() -> None:
    agents = network(3)
    rng = np.random.default_rng(4)
    for s in range(150):
        res = step_all(agents, START, 0.1 * s, rng)
    truth = np.linalg.inv(sum(np.linalg.inv(lc.measurement_covariance(MODEL, p, TARGET)) for p in START))
    for r in res:
        b = dict(r.blocks)
        pxx, pxy, pyy = b["target_7_P"]
        p_i = np.array([[pxx, pxy], [pxy, pyy]])
        assert np.linalg.norm(p_i - truth) / np.linalg.norm(truth) < 0.05
        assert np.linalg.norm(np.array(b["target_7"]) - TARGET) < 4 * math.sqrt(np.trace(truth))
        assert b["loc_readings"] == [150.0] and b["loc_resets"] == [0.0]
    assert res[0].packet.names == ["agent", "loc.v", "loc.w", "loc.peers", "loc.ledger"]
    assert res[0].packet.sizes[:3] == [3, 5, 5]


@pytest.mark.slow
def test_mobile_agents_spread_their_bearings() -> None:
    """Gradient control (6.10) of det P: the bearings about the target spread towards
    |sum exp(2j theta)| / n = 0 and the ranges approach the sweet spot a1."""
    agents = network(3, loc_gain=1000.0 / S**2)
    rng = np.random.default_rng(1)
    p = START.copy()
    d0 = p - TARGET
    spread0 = abs(np.exp(2j * np.arctan2(d0[:, 1], d0[:, 0])).sum()) / 3
    for s in range(1500):
        res = step_all(agents, p, 0.1 * s, rng)
        p = p + 0.1 * np.array([r.command for r in res])
    d = p - TARGET
    spread = abs(np.exp(2j * np.arctan2(d[:, 1], d[:, 0])).sum()) / 3
    assert spread0 > 0.3 and spread < 0.1
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), MODEL.a1, rtol=0.15)


def test_bad_settings_and_readings_name_the_problem() -> None:
    with pytest.raises(CoreValueError, match="loc_model"):
        network(2, loc_model=(1.0, 2.0))
    with pytest.raises(CoreValueError, match="loc_targets"):
        network(2, loc_targets=())
    with pytest.raises(CoreValueError, match="loc_q"):
        network(2, loc_scheme="kalman", loc_q=(1.0,))
    a = network(2)[0]
    a.locate([0.0, 0.0, 0.0])
    with pytest.raises(CoreValueError, match="kind"):
        a.measure("range_only", [7], [1.0], [math.nan], 0.0)
    with pytest.raises(CoreValueError, match="ranges"):
        a.measure("range_bearing", [7], [math.inf], [0.0], 0.0)
    assert a.measure("range_bearing", [8, 7], [1.0, 1.0], [0.0, 0.1], 0.0) == 1  # 8 is not tracked: ignored


def test_speed_limit_of_the_task() -> None:
    agents = network(3, loc_gain=1000.0 / S**2, loc_max_speed=1e-3)
    rng = np.random.default_rng(2)
    speeds = []
    for s in range(30):
        res = step_all(agents, START, 0.1 * s, rng)
        speeds += [float(np.hypot(*r.command)) for r in res]
    assert max(speeds) == pytest.approx(1e-3, rel=1e-9)  # the limit binds while P_i is large
    with pytest.raises(CoreValueError, match="loc_max_speed"):
        network(1, loc_max_speed=0.0)


def test_a_reading_and_a_fix_of_the_same_instant_give_the_same_cycle_in_either_order() -> None:
    """Readings are placed at the cycle with the pose estimate at their time, so a camera fix
    that comes after the reading (same instant, before the cycle) counts as if it came first;
    and readings that come before the first fix are dropped by the first cycle, not kept."""
    def agent() -> Agent:
        a = network(1, robot_model="epuck")[0]
        for k in range(5):
            a.odometry([0.01 * k, 0.0, 0.0], 0.1 * k)
        return a

    fix = ([0.1, 0.9, 0.2], np.diag([1e-4, 1e-4, 1e-3]), 0.4)
    reading = ("range_bearing", [7], [0.5], [0.3], 0.4)
    first, second = agent(), agent()
    first.fix(*fix)
    first.measure(*reading)
    second.measure(*reading)
    second.fix(*fix)
    r1, r2 = first.step(0.4), second.step(0.4)
    assert dict(r1.blocks) == dict(r2.blocks) and dict(r1.blocks)["loc_readings"] == [1.0]
    early = agent()
    early.measure(*reading)
    assert early.step(0.4) is None  # no fix yet: the reading cannot be placed
    early.fix(*fix)
    assert dict(early.step(0.5).blocks)["loc_readings"] == [0.0]


def test_in_rounds_a_fix_and_a_reading_count_from_the_first_cycle_after_their_stamp() -> None:
    """With ``rounds`` what is stamped t (a fix, a reading) is taken by the first cycle after t,
    whether it came before the cycle at t or after it: four arrival schedules, one result."""
    fix = ([0.1, 0.9, 0.2], np.diag([1e-4, 1e-4, 1e-3]), 0.4)
    reading = ("range_bearing", [7], [0.5], [0.3], 0.4)
    results = []
    for fix_first in (True, False):
        for before_cycle in (True, False):
            a = network(1, robot_model="epuck", rounds=True)[0]
            for k in range(6):
                a.odometry([0.01 * k, 0.0, 0.0], 0.1 * k)
            inputs = [lambda a=a: a.fix(*fix), lambda a=a: a.measure(*reading)]
            if not fix_first:
                inputs.reverse()
            if before_cycle:
                for f in inputs:
                    f()
            assert a.step(0.4) is None  # nothing stamped before 0.4: no fix yet
            if not before_cycle:
                for f in inputs:
                    f()
            res = a.step(0.5)
            assert res is not None and dict(res.blocks)["loc_readings"] == [1.0]
            results.append((dict(res.blocks), tuple(res.pose)))
    assert all(r == results[0] for r in results)
