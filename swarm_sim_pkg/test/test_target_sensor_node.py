"""The target-sensor node spun in-process with real rclpy, fed a hand-made ground truth and targets:
reading statistics against the sensor model, range limits, switched-off and unknown robots, timing
at ground-truth instants, and parameter errors."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import QoSHistoryPolicy, QoSProfile, QoSReliabilityPolicy  # noqa: E402

from swarm_agent_pkg.core.localization import SensorModel, measurement_covariance  # noqa: E402
from swarm_common import qos  # noqa: E402
from swarm_msgs.msg import SwarmState, TargetMeasurements  # noqa: E402
from swarm_sim_pkg.core.targets import implied_position, sensor_position  # noqa: E402
from swarm_sim_pkg.target_sensor_node import TargetSensorNode  # noqa: E402

DEEP = QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=1000, reliability=QoSReliabilityPolicy.BEST_EFFORT)
OFFSET = 0.035
RB = {"kind": "range_bearing", "a0": 0.002, "a1": 0.3, "a2": 0.05, "alpha": 4.0, "range_max": 1.0}
RO = {"kind": "range_only", "a0": 0.001, "a1": 0.5, "a2": 0.1, "alpha": 1.0, "range_max": math.inf}


def params(models: dict[int, dict], **extra):
    ids = sorted(models)
    out = [Parameter("robot_ids", value=ids), Parameter("kinds", value=[models[k]["kind"] for k in ids]),
           Parameter("sensor_offset", value=OFFSET), Parameter("seed", value=3)]
    for p in ("a0", "a1", "a2", "alpha", "range_max"):
        out.append(Parameter(p, value=[float(models[k][p]) for k in ids]))
    out += [Parameter(k, value=v) for k, v in extra.items()]
    return out


def state(ids, poses, active=None, t=0.0):
    m = SwarmState()
    sec = math.floor(t + 1e-12)
    m.header.stamp.sec, m.header.stamp.nanosec = sec, round((t - sec) * 1e9)
    m.header.frame_id = "world"
    m.ids = [int(i) for i in ids]
    m.active = [True] * len(ids) if active is None else [bool(a) for a in active]
    m.x = [float(p[0]) for p in poses]
    m.y = [float(p[1]) for p in poses]
    m.theta = [float(p[2]) if len(p) > 2 else 0.0 for p in poses]
    return m


def stamp(msg) -> float:
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


class Rig:
    """The sensor node, a world publisher and every robot's readings, on one executor."""

    def __init__(self, models, robots, **extra):
        self.node = TargetSensorNode(parameter_overrides=params(models, **extra))
        self.io = rclpy.create_node("io")
        self.pub_gt = self.io.create_publisher(SwarmState, "/sim/ground_truth", qos.SENSOR)
        self.pub_tg = self.io.create_publisher(SwarmState, "/sim/targets", qos.SENSOR)
        self.got: dict[int, list[TargetMeasurements]] = {}
        for k in robots:
            self.got[k] = []
            self.io.create_subscription(TargetMeasurements, f"/epuck_{k}/target_measurements",
                                        self.got[k].append, DEEP)
        self.ex = SingleThreadedExecutor()
        self.ex.add_node(self.node)
        self.ex.add_node(self.io)

    def spin_until(self, cond, timeout=10.0):
        end = time.monotonic() + timeout
        while not cond() and time.monotonic() < end:
            self.ex.spin_once(timeout_sec=0.002)
        return cond()

    def count(self):
        return sum(len(v) for v in self.got.values())

    def connect(self, truth, targets, robots):
        """Publish the world at t = 0 until the node has its publishers and every reader is matched."""
        def ready():
            return (all(k in self.node.pub and self.node.pub[k].get_subscription_count() > 0 for k in robots)
                    and self.pub_tg.get_subscription_count() > 0)
        end = time.monotonic() + 10.0
        while not ready() and time.monotonic() < end:
            self.pub_gt.publish(truth)
            self.pub_tg.publish(targets)
            self.spin_until(lambda: False, timeout=0.05)
        assert ready()

    def instant(self, truth, targets, expect, timeout=5.0):
        """One instant of the world; spin until ``expect`` more messages came (or the timeout)."""
        n = self.count()
        self.pub_gt.publish(truth)
        self.pub_tg.publish(targets)
        return self.spin_until(lambda: self.count() >= n + expect, timeout)

    def close(self):
        self.ex.shutdown()
        self.node.destroy_node()
        self.io.destroy_node()


def centre_for(sensor_xy, heading):
    """The robot centre whose sensor (OFFSET ahead) sits at ``sensor_xy``."""
    return [sensor_xy[0] - OFFSET * math.cos(heading), sensor_xy[1] - OFFSET * math.sin(heading), heading]


def test_readings_follow_the_model_in_every_heading_out_of_range_absent(ros_ctx):
    p = np.array([0.2, -0.1])
    headings = [0.0, 1.2, -2.5, 3.0]
    models = {k: dict(RB) for k in range(4)} | {4: dict(RO)}
    poses = [centre_for(p, h) for h in headings] + [centre_for(p, 0.7)]
    xt, far = np.array([0.7, 0.4]), np.array([0.2, 1.5])  # 0.71 m and 1.6 m away (range_max 1 m but RO's)
    rig = Rig(models, range(5))
    try:
        truth0, tg0 = state(range(5), poses), state([3, 8], [xt, far])
        rig.connect(truth0, tg0, range(5))
        for k in rig.got:
            rig.got[k].clear()
        readings0, out0 = rig.node.readings, rig.node.out_of_range
        n_inst = 500
        for i in range(1, n_inst + 1):
            t = 0.1 * i
            assert rig.instant(state(range(5), poses, t=t), state([3, 8], [xt, far], t=t), 5)
        z = {k: [] for k in range(5)}
        for k in range(4):
            msgs = rig.got[k]
            assert len(msgs) == n_inst
            for m in msgs:
                assert m.robot_id == k and m.kind == "range_bearing" and m.header.frame_id == f"epuck_{k}/base_link"
                assert list(m.target_ids) == [3]  # the far target is out of range
                z[k].append(implied_position(sensor_position(poses[k], OFFSET), headings[k], m.ranges[0],
                                             m.bearings[0]))
        model = SensorModel(**RB)
        cov = measurement_covariance(model, p, xt)
        se = np.sqrt(np.diag(cov) / n_inst)
        for k in range(4):  # every heading: the same world-frame distribution
            zk = np.array(z[k])
            assert np.all(np.abs(zk.mean(axis=0) - xt) < 4.5 * se), k
        zall = np.concatenate([np.array(z[k]) for k in range(4)])
        assert np.all(np.abs(zall.mean(axis=0) - xt) < 4 * se / 2)
        np.testing.assert_allclose(np.cov(zall.T), cov, rtol=0.1, atol=0.05 * float(np.abs(cov).max()))
        # range-only: both targets (unlimited range), ranges about the true ones with variance f_r, NaN bearings
        ro = rig.got[4]
        assert len(ro) == n_inst and all(list(m.target_ids) == [3, 8] and m.kind == "range_only" for m in ro)
        assert all(math.isnan(b) for m in ro for b in m.bearings)
        mro = SensorModel(**RO)
        for j, target in enumerate((xt, far)):
            r = np.array([m.ranges[j] for m in ro])
            r_true = float(np.linalg.norm(target - p))
            assert abs(r.mean() - r_true) < 4 * math.sqrt(mro.f_r(r_true) / n_inst)
            assert r.var() == pytest.approx(mro.f_r(r_true), rel=0.2)
        assert rig.node.readings - readings0 == 6 * n_inst  # counted: 4 range-bearing + 2 range-only each
        assert rig.node.out_of_range - out0 == 4 * n_inst
    finally:
        rig.close()


def test_switched_off_unknown_and_empty_robots(ros_ctx):
    models = {0: dict(RB), 1: dict(RB), 2: dict(RB)}
    poses = [[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [5.0, 5.0, 0.0], [0.1, 0.1, 0.0]]
    rig = Rig(models, range(4))
    try:
        targets = state([1], [[0.3, 0.0]])
        rig.connect(state([0, 1, 2, 3], poses), targets, [0, 1, 2])
        assert 3 not in rig.node.pub and 3 in rig.node.unknown  # no model: no topic, warned once
        for k in rig.got:
            rig.got[k].clear()
        for i in range(1, 21):
            t = 0.1 * i
            assert rig.instant(state([0, 1, 2, 3], poses, active=[True, False, True, True], t=t),
                               state([1], [[0.3, 0.0]], t=t), 2)
        rig.spin_until(lambda: False, timeout=0.2)
        assert len(rig.got[0]) == 20 and all(list(m.target_ids) == [1] for m in rig.got[0])
        assert rig.got[1] == []  # switched off: silent
        assert len(rig.got[2]) == 20 and all(len(m.target_ids) == 0 and len(m.ranges) == 0 for m in rig.got[2])
        assert rig.got[3] == []
        # switched on again: speaks again
        assert rig.instant(state([0, 1, 2, 3], poses, t=2.1), state([1], [[0.3, 0.0]], t=2.1), 3)
        assert len(rig.got[1]) == 1 and stamp(rig.got[1][0]) == pytest.approx(2.1)
    finally:
        rig.close()


def test_readings_at_the_rate_on_ground_truth_instants_and_nothing_without_truth(ros_ctx):
    rig = Rig({0: dict(RB)}, [0], rate_hz=10.0)
    try:
        # targets but no ground truth yet: nothing, not even a publisher
        for _ in range(20):
            rig.pub_tg.publish(state([0], [[0.3, 0.0]]))
            rig.spin_until(lambda: False, timeout=0.01)
        assert rig.node.pub == {} and rig.node.samples == 0
        truth = state([0], [[0.0, 0.0, 0.0]])
        rig.connect(truth, state([0], [[0.3, 0.0]]), [0])
        rig.got[0].clear()
        for i in range(1, 51):  # ground truth at 50 Hz
            t = 0.02 * i
            rig.pub_gt.publish(state([0], [[0.0, 0.0, 0.0]], t=t))
            rig.pub_tg.publish(state([0], [[0.3, 0.0]], t=t))
            rig.spin_until(lambda: False, timeout=0.01)
        rig.spin_until(lambda: len(rig.got[0]) >= 10, timeout=2.0)
        got = [round(stamp(m), 6) for m in rig.got[0]]
        assert got == [round(0.1 * i, 6) for i in range(1, 11)]  # 10 Hz, at the instants of the truth
        # targets of another instant: the next ground truth takes the newest targets (stale)
        stale = rig.node.stale
        rig.pub_gt.publish(state([0], [[0.0, 0.0, 0.0]], t=1.1))
        rig.spin_until(lambda: False, timeout=0.1)
        rig.pub_gt.publish(state([0], [[0.0, 0.0, 0.0]], t=1.12))
        assert rig.spin_until(lambda: len(rig.got[0]) >= 11, timeout=2.0)
        assert rig.node.stale == stale + 1 and stamp(rig.got[0][-1]) == pytest.approx(1.1)
    finally:
        rig.close()


@pytest.mark.parametrize("models, extra, match", [
    ({}, {}, "parameter robot_ids"),
    ({0: RB, 1: RB}, {"a0": [0.1]}, r"parameter a0: expected one entry per robot of robot_ids \(2\), got 1"),
    ({0: RB}, {"kinds": ["sonar"]}, "parameter kinds: expected range_bearing | range_only for robot 0"),
    ({0: {**RB, "a0": -1.0}}, {}, r"parameter a0: .* \(robot 0\)"),
    ({0: {**RB, "range_max": 0.0}}, {}, r"parameter range_max: .* \(robot 0\)"),
])
def test_bad_parameters_name_the_parameter(ros_ctx, models, extra, match):
    if not models:
        with pytest.raises(ValueError, match=match):
            TargetSensorNode()
        return
    p = {x.name: x for x in params(models)}
    p.update({k: Parameter(k, value=v) for k, v in extra.items()})
    with pytest.raises(ValueError, match=match):
        TargetSensorNode(parameter_overrides=list(p.values()))
