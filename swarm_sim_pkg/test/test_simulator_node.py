"""The simulator node spun in-process with real rclpy: commands in, sim time, odometry and truth out."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
import yaml

rclpy = pytest.importorskip("rclpy")

from geometry_msgs.msg import Twist  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.exceptions import InvalidParameterValueException  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import QoSHistoryPolicy, QoSProfile, QoSReliabilityPolicy  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from std_msgs.msg import Float64, UInt32  # noqa: E402

from swarm_common import qos  # noqa: E402
from swarm_msgs.msg import SimCommand, SwarmState  # noqa: E402
from swarm_sim_pkg.core.epuck import EpuckModel  # noqa: E402
from swarm_sim_pkg.simulator_node import SimulatorNode  # noqa: E402

SPEED = 20.0
#: best effort like the simulator's sensor topics, but a deep reader queue: the simulator and
#: the io node share one executor, and a burst of steps must not overflow the io node's queue
DEEP = QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=1000, reliability=QoSReliabilityPolicy.BEST_EFFORT)
STEP = 0.02

EPUCK_YAML = """
name: node_test
duration: 100.0
seed: 4
robot_model: {model}
robots: {{placement: list, poses: [[0.0, 0.0, 0.5], [1.0, 0.0, 0.0], [-1.0, -1.0, 1.5]]}}
arena: {{width: 6.0, height: 6.0}}
sim: {{step: {step}, odom_rate: 10.0, ground_truth_rate: 20.0}}
drift: {{wheel_radius_std: 0.0, axle_std: 0.0, slip_std: 0.0}}
goal: {{f_star: [0, 0, 0, 0, 0], gamma_diag: [0, 0, 0, 0, 0]}}
"""


def scenario(tmp_path, model="epuck"):
    path = tmp_path / f"{model}.yaml"
    path.write_text(EPUCK_YAML.format(model=model, step=STEP))
    return str(path)


def stamp(msg) -> float:
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


class Rig:
    """The simulator, an I/O node and an executor; records every message by topic."""

    def __init__(self, path, n=3, speed=SPEED):
        self.sim = SimulatorNode(parameter_overrides=[
            Parameter("scenario", value=path), Parameter("speed", value=speed)])
        self.io = rclpy.create_node("io")
        self.got: dict[str, list] = {"gt": [], "gt_all": [], "clock": [], "contacts": [], "rtf": []}
        self.io.create_subscription(SwarmState, "/sim/ground_truth", self.got["gt"].append, qos.SENSOR)
        self.io.create_subscription(SwarmState, "/sim/ground_truth", self.got["gt_all"].append, DEEP)
        self.io.create_subscription(Clock, "/clock", self.got["clock"].append, qos.COMMAND)
        self.io.create_subscription(UInt32, "/sim/contacts", self.got["contacts"].append, qos.COMMAND)
        self.io.create_subscription(Float64, "/sim/rtf", self.got["rtf"].append, qos.COMMAND)
        self.cmd = {}
        self.pub_cmd = {}
        for k in range(n):
            self.add_robot_io(k)
        self.pub_sim = self.io.create_publisher(SimCommand, "/sim/command", qos.COMMAND)
        self.ex = SingleThreadedExecutor()
        self.ex.add_node(self.sim)
        self.ex.add_node(self.io)

    def add_robot_io(self, k):
        self.got[f"odom{k}"] = []
        self.io.create_subscription(Odometry, f"/epuck_{k}/odom", self.got[f"odom{k}"].append, DEEP)
        self.pub_cmd[k] = self.io.create_publisher(Twist, f"/epuck_{k}/cmd_vel", qos.COMMAND)

    def spin_until(self, cond, timeout=15.0):
        """Spin; every 10 ms wall re-send the held commands (well inside the 1 s sim watchdog)."""
        end = time.monotonic() + timeout
        last = 0.0
        while not cond() and time.monotonic() < end:
            if time.monotonic() - last > 0.01:
                last = time.monotonic()
                for k, tw in self.cmd.items():
                    self.pub_cmd[k].publish(tw)
            self.ex.spin_once(timeout_sec=0.002)
        return cond()

    def sim_time(self) -> float:
        return stamp(self.got["gt"][-1]) if self.got["gt"] else -1.0

    def wait_sim(self, dt, timeout=15.0):
        t0 = max(self.sim_time(), 0.0)
        assert self.spin_until(lambda: self.sim_time() >= t0 + dt, timeout), f"sim time stuck at {self.sim_time()}"

    def truth(self, k, msg=None):
        m = msg or self.got["gt"][-1]
        i = list(m.ids).index(k)
        return np.array([m.x[i], m.y[i], m.theta[i]]), bool(m.active[i])

    def close(self):
        self.ex.shutdown()
        self.sim.destroy_node()
        self.io.destroy_node()


def twist(v=0.0, w=0.0, vy=0.0):
    t = Twist()
    t.linear.x, t.linear.y, t.angular.z = v, vy, w
    return t


def test_forward_motion_clock_odometry_off_and_watchdog(ros_ctx, tmp_path):
    rig = Rig(scenario(tmp_path))
    try:
        assert rig.spin_until(lambda: rig.pub_cmd[0].get_subscription_count() > 0 and len(rig.got["gt"]) > 0)
        first = rig.got["gt"][0]
        assert list(first.ids) == [0, 1, 2] and list(first.active) == [True] * 3
        assert first.header.frame_id == "world"
        assert np.allclose(rig.truth(0, first)[0], [0.0, 0.0, 0.5])
        v = 0.05
        rig.cmd = {0: twist(v), 1: twist(v)}
        # wait until robot 0 moves, then measure its speed over 3 s of sim time
        assert rig.spin_until(lambda: np.hypot(*rig.truth(0)[0][:2]) > 1e-3)
        rig.wait_sim(0.2)
        m1 = rig.got["gt"][-1]
        rig.wait_sim(3.0)
        m2 = rig.got["gt"][-1]
        p1, p2 = rig.truth(0, m1)[0], rig.truth(0, m2)[0]
        dt = stamp(m2) - stamp(m1)
        heading = np.array([math.cos(0.5), math.sin(0.5)])
        d = p2[:2] - p1[:2]
        along = float(d @ heading) / dt
        across = float(d @ [-heading[1], heading[0]])
        model = EpuckModel()
        v_exec = model.step_rates_to_twist(model.executed_step_rates([[v, 0.0]]))[0, 0]
        assert along == pytest.approx(v, rel=0.05)  # within the step-rate quantization
        assert along == pytest.approx(v_exec, rel=0.005)  # and equal to the quantized speed
        assert abs(across) < 1e-9 and p2[2] == pytest.approx(0.5, abs=1e-12)  # zero drift: straight

        # /clock: whole steps, increasing, in step with the ground truth
        clocks = np.array([c.clock.sec + 1e-9 * c.clock.nanosec for c in rig.got["clock"]])
        assert len(clocks) > 20 and np.all(np.diff(clocks) > 0)
        assert np.allclose(np.round(clocks / STEP) * STEP, clocks, atol=1e-9)
        assert clocks[-1] > stamp(m1)  # (the io node may still have /clock messages queued)

        # odometry: frames, rate and (zero drift) exactly the true pose at the same stamp
        odom = rig.got["odom0"]
        assert odom and odom[-1].header.frame_id == "epuck_0/odom"
        assert odom[-1].child_frame_id == "epuck_0/base_link"
        ts = np.array([stamp(o) for o in odom])
        assert np.allclose(np.diff(ts), 0.1, atol=1e-6)
        truth_at = {round(stamp(g), 6): g for g in rig.got["gt_all"]}
        both = [o for o in odom if round(stamp(o), 6) in truth_at and stamp(o) > stamp(m1)]
        assert both  # ground truth is best-effort: compare at stamps that came on both topics
        o = both[-1]
        g = truth_at[round(stamp(o), 6)]
        assert o.pose.pose.position.x == pytest.approx(rig.truth(0, g)[0][0], abs=1e-12)
        assert o.pose.pose.position.y == pytest.approx(rig.truth(0, g)[0][1], abs=1e-12)
        q = o.pose.pose.orientation
        assert 2 * math.atan2(q.z, q.w) == pytest.approx(0.5, abs=1e-12)
        assert o.twist.twist.linear.x == pytest.approx(v_exec, rel=0.02)

        # "off": robot 1 stops, is inactive, publishes no odometry
        rig.pub_sim.publish(SimCommand(action="off", robot_id=1))
        assert rig.spin_until(lambda: not rig.truth(1)[1])
        t_off = rig.sim_time()
        p_off = rig.truth(1)[0]
        n_odom1 = len(rig.got["odom1"])
        rig.wait_sim(2.0)
        assert not rig.truth(1)[1] and np.array_equal(rig.truth(1)[0], p_off)
        late = [o for o in rig.got["odom1"][n_odom1:] if stamp(o) > t_off + 0.05]
        assert late == []
        assert rig.truth(0)[1] and rig.truth(2)[1]
        # "on" again: resumes under commands
        rig.pub_sim.publish(SimCommand(action="on", robot_id=1))
        assert rig.spin_until(lambda: rig.truth(1)[1] and rig.truth(1)[0][0] > p_off[0] + 1e-3)

        # stale-command watchdog: with no new command robot 0 stops (1 s of sim time after the
        # last command that reached the simulator; commands still queued on a slow machine
        # arrive late, so the test waits for the stop rather than timing it) and stays still
        rig.cmd = {1: twist(v)}

        def still_for(span):
            t0, a0 = rig.sim_time(), rig.truth(0)[0]
            rig.wait_sim(span)
            return np.array_equal(rig.truth(0)[0], a0) and rig.sim_time() >= t0 + span

        end = time.monotonic() + 30.0
        while not still_for(0.5) and time.monotonic() < end:
            pass
        a = rig.truth(0)[0]
        rig.wait_sim(1.0)
        assert np.array_equal(rig.truth(0)[0], a)
        assert rig.truth(1)[0][0] > p_off[0] + 0.03  # robot 1 still driving

        # the sim's own counters: contacts none, a real-time factor that never exceeds the speed asked
        assert rig.got["contacts"] and rig.got["contacts"][-1].data == 0
        assert rig.spin_until(lambda: len(rig.got["rtf"]) >= 2)
        # only the pacing limit: how far below the requested speed the sim falls depends on the
        # machine's load (a test run next to an 8-robot experiment reached 1.7 of the 20 asked)
        assert 0.0 < rig.got["rtf"][-1].data < 1.1 * SPEED
    finally:
        rig.close()


def test_added_robot_moves_and_collides(ros_ctx, tmp_path):
    rig = Rig(scenario(tmp_path))
    try:
        rig.add_robot_io(7)
        assert rig.spin_until(lambda: rig.pub_sim.get_subscription_count() > 0 and len(rig.got["gt"]) > 0)
        # robot 7 lands 5 cm from robot 2's centre (discs of 35 mm radius overlap): pushed apart
        rig.pub_sim.publish(SimCommand(action="add", robot_id=7, x=-1.0, y=-0.95, theta=0.0))
        assert rig.spin_until(lambda: 7 in rig.got["gt"][-1].ids)
        rig.pub_sim.publish(SimCommand(action="add", robot_id=7, x=2.0, y=2.0, theta=0.0))  # ignored
        assert rig.spin_until(lambda: rig.pub_cmd[7].get_subscription_count() > 0)
        rig.wait_sim(0.5)
        p2, p7 = rig.truth(2)[0], rig.truth(7)[0]
        assert np.hypot(*(p7[:2] - p2[:2])) >= 0.07 - 1e-6
        assert rig.spin_until(lambda: rig.got["contacts"] and rig.got["contacts"][-1].data >= 1)
        rig.cmd = {7: twist(0.05)}
        x0 = p7[0]
        rig.wait_sim(2.0)
        assert rig.truth(7)[0][0] > x0 + 0.08
        assert rig.got["odom7"] and rig.got["odom7"][-1].header.frame_id == "epuck_7/odom"
        assert list(rig.got["gt"][-1].ids) == [0, 1, 2, 7]
    finally:
        rig.close()


def test_point_model_follows_world_velocity(ros_ctx, tmp_path):
    rig = Rig(scenario(tmp_path, model="point"))
    try:
        assert rig.spin_until(lambda: rig.pub_cmd[0].get_subscription_count() > 0 and len(rig.got["gt"]) > 0)
        rig.cmd = {0: twist(0.1, w=3.0, vy=-0.05)}  # angular.z is ignored by a point
        assert rig.spin_until(lambda: rig.truth(0)[0][0] > 1e-3)
        m1 = rig.got["gt"][-1]
        rig.wait_sim(2.0)
        m2 = rig.got["gt"][-1]
        d = rig.truth(0, m2)[0] - rig.truth(0, m1)[0]
        dt = stamp(m2) - stamp(m1)
        assert d[0] / dt == pytest.approx(0.1, rel=1e-6) and d[1] / dt == pytest.approx(-0.05, rel=1e-6)
        assert d[2] == 0.0 and rig.truth(0, m2)[0][2] == pytest.approx(0.5)
        o = rig.got["odom0"][-1]  # ideal odometry; twist in the body frame (heading 0.5 rad)
        c, s = math.cos(0.5), math.sin(0.5)
        assert o.twist.twist.linear.x == pytest.approx(c * 0.1 - s * 0.05)
        assert o.twist.twist.linear.y == pytest.approx(-s * 0.1 - c * 0.05)
    finally:
        rig.close()


def test_parameters_are_checked(ros_ctx, tmp_path):
    with pytest.raises(ValueError, match="scenario"):
        SimulatorNode()
    with pytest.raises(InvalidParameterValueException):
        SimulatorNode(parameter_overrides=[Parameter("scenario", value=scenario(tmp_path)),
                                           Parameter("speed", value=2000.0)])
    node = SimulatorNode(parameter_overrides=[Parameter("scenario", value=scenario(tmp_path))])
    try:
        assert node.seed == 4 and node.dt == STEP and node.speed == 1.0  # the scenario's defaults
        res = node.set_parameters([Parameter("speed", value=5.0)])
        assert not res[0].successful  # read-only
        assert node.arena.robot_radius == 0.035
    finally:
        node.destroy_node()
    small = SimulatorNode(parameter_overrides=[Parameter("scenario", value=scenario(tmp_path, model="point")),
                                               Parameter("body_radius", value=0.001)])
    try:
        assert small.arena.robot_radius == 0.001 and small.point
    finally:
        small.destroy_node()


TARGETS_YAML = """
name: targets_test
duration: 100.0
seed: 9
robot_model: point
robots: {placement: list, poses: [[0.0, 0.0, 0.0]]}
sim: {step: 0.02, odom_rate: 10.0, ground_truth_rate: 50.0}
goal: {f_star: [0, 0, 0, 0, 0], gamma_diag: [0, 0, 0, 0, 0]}
localization: {sensors: {a0: 0.01, a1: 0.3, a2: 0.05}}
"""


def test_targets_move_by_their_velocity_and_noise_and_are_published_with_the_truth(ros_ctx, tmp_path):
    from swarm_sim_pkg.core.targets import TargetMotion
    from swarm_sim_pkg.simulator_node import _TARGET_STREAM

    q = [[0.04, 0.01], [0.01, 0.02]]
    data = yaml.safe_load(TARGETS_YAML)
    data["targets"] = [{"id": 5, "start": [0.2, -0.3], "velocity": [0.1, -0.05]},
                       *({"id": 10 + j, "start": [0.0, 0.1 * j], "velocity": [0.0, 0.02], "q": q} for j in range(10))]
    path = tmp_path / "targets.yaml"
    path.write_text(yaml.safe_dump(data))
    rig = Rig(str(path), n=1, speed=50.0)
    got: list[SwarmState] = []
    rig.io.create_subscription(SwarmState, "/sim/targets", got.append, DEEP)
    try:
        assert rig.spin_until(lambda: len(got) > 0 and stamp(got[-1]) >= 4.0, timeout=30.0)
        first = got[0]
        assert list(first.ids) == [5, *range(10, 20)] and all(first.active) and list(first.theta) == [0.0] * 11
        assert first.header.frame_id == "world"
        # the truth of the same instants carries the same stamps
        assert {round(stamp(m), 6) for m in got} & {round(stamp(g), 6) for g in rig.got["gt_all"]}
        by_step = {round(stamp(m) / STEP): m for m in got}
        # noise-free: exactly start + v t
        for k, m in by_step.items():
            t = k * STEP
            assert (m.x[0], m.y[0]) == (pytest.approx(0.2 + 0.1 * t, abs=1e-12), pytest.approx(-0.3 - 0.05 * t,
                                                                                                abs=1e-12))
        # noisy: the increments between consecutive steps have mean u dt and covariance q dt
        ks = sorted(k for k in by_step if k + 1 in by_step and k >= 1)
        inc = np.array([[(by_step[k + 1].x[j] - by_step[k].x[j], by_step[k + 1].y[j] - by_step[k].y[j])
                         for j in range(1, 11)] for k in ks]).reshape(-1, 2)
        assert len(inc) > 1000
        assert abs(inc[:, 0].mean()) < 4 * math.sqrt(q[0][0] * STEP / len(inc))
        assert abs(inc[:, 1].mean() - 0.02 * STEP) < 4 * math.sqrt(q[1][1] * STEP / len(inc))
        np.testing.assert_allclose(np.cov(inc.T) / STEP, q, rtol=0.15, atol=0.003)
        # reproducible: a replay of the seeded motion gives the published positions exactly
        motion = TargetMotion(rig.sim.sc.targets)
        rng = np.random.default_rng([9, _TARGET_STREAM])
        x = motion.initial()
        last = max(by_step)
        for k in range(last + 1):
            if k in by_step:
                np.testing.assert_array_equal(np.column_stack([by_step[k].x, by_step[k].y]), x)
            x = motion.step(x, STEP, rng)
    finally:
        rig.close()


def test_no_targets_no_topic(ros_ctx, tmp_path):
    rig = Rig(scenario(tmp_path), n=3)
    try:
        assert rig.sim.pub_targets is None
        assert rig.spin_until(lambda: len(rig.got["gt"]) > 0)
        assert rig.io.count_publishers("/sim/targets") == 0
    finally:
        rig.close()


def test_lockstep_steps_on_from_a_sensor_instant_once_its_sensor_reports_then_gives_up_on_a_silent_one(
        ros_ctx, tmp_path):
    """With sensor_lockstep_period (target sensor, reads from t = 0) and camera_lockstep_period
    (camera, first frame one period in), the simulator does not step on from an instant at which
    a sensor samples until that sensor has reported the instant (the stand-ins here report every
    ground truth they get, as the real nodes do at their instants): no /clock past a sensor
    instant comes before its report. A sensor silent for lockstep_timeout wall seconds is no
    longer waited for, until it reports a current instant again."""
    from builtin_interfaces.msg import Time
    from std_msgs.msg import Header

    data = yaml.safe_load(TARGETS_YAML)
    data["targets"] = [{"start": [0.5, 0.0]}]
    path = tmp_path / "lock.yaml"
    path.write_text(yaml.safe_dump(data))
    sim = SimulatorNode(parameter_overrides=[
        Parameter("scenario", value=str(path)), Parameter("speed", value=50.0), Parameter("lockstep", value=True),
        Parameter("lockstep_period", value=0.02), Parameter("sensor_lockstep_period", value=0.1),
        Parameter("camera_lockstep_period", value=0.5), Parameter("lockstep_timeout", value=1.5)])
    io = rclpy.create_node("io")
    clock: list[int] = []
    reported: dict[str, set[int]] = {"sensor": set(), "camera": set()}  # instants (ns) the stand-ins reported
    on = {"sensor": True, "camera": True}
    first = {"sensor": 0, "camera": 500_000_000}
    period = {"sensor": 100_000_000, "camera": 500_000_000}
    passed_unreported: set[tuple[str, float]] = set()  # a sensor instant the clock went past before its report
    ticks = {"sensor": io.create_publisher(Header, "/target_sensor/tick", qos.LOCKSTEP),
             "camera": io.create_publisher(Header, "/localizer/tick", qos.LOCKSTEP)}

    def on_clock(m: Clock) -> None:
        t = m.clock.sec * 10**9 + m.clock.nanosec
        for name in ("sensor", "camera"):
            for s in range(first[name], t, period[name]):  # the instants before this clock
                if s not in reported[name]:
                    passed_unreported.add((name, round(s / 1e9, 6)))
        clock.append(t)

    def on_truth(m: SwarmState) -> None:
        t = m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
        for name, pub in ticks.items():
            if on[name]:
                reported[name].add(t)
                pub.publish(Header(stamp=m.header.stamp))

    io.create_subscription(Clock, "/clock", on_clock, qos.COMMAND)
    io.create_subscription(SwarmState, "/sim/ground_truth", on_truth, DEEP)
    agent_tick = io.create_publisher(Header, "/epuck_0/tick", qos.LOCKSTEP)
    ex = SingleThreadedExecutor()
    ex.add_node(sim)
    ex.add_node(io)

    def now() -> float:
        return clock[-1] / 1e9 if clock else 0.0

    reported_at = [-1]  # the clock the agent stand-in last reported a cycle at

    def spin(seconds: float, until=None) -> bool:  # type: ignore[no-untyped-def]
        """Spin for ``seconds`` wall, or until ``until()`` holds (then at most ``seconds``)."""
        end = time.monotonic() + seconds
        while time.monotonic() < end and not (until is not None and until()):
            if clock and clock[-1] != reported_at[0]:  # the agent: one finished cycle per clock
                t = reported_at[0] = clock[-1]
                agent_tick.publish(Header(stamp=Time(sec=t // 10**9, nanosec=t % 10**9)))
            ex.spin_once(timeout_sec=0.002)
        return until is None or bool(until())

    try:
        assert spin(30.0, until=lambda: now() >= 1.2)
        assert passed_unreported == set()
        on["camera"] = False
        assert spin(30.0, until=lambda: now() >= 1.5 - 1e-9)
        spin(0.5)
        assert now() == pytest.approx(1.5)  # the camera's frame at 1.5 not reported: no step on from it
        # after the 1.5 s (wall) timeout it stops waiting for the camera; the target sensor still counts
        assert spin(30.0, until=lambda: now() > 2.2)
        on["camera"] = True  # reporting again: waited for from its next frame on
        assert spin(30.0, until=lambda: now() > 3.2)
        assert passed_unreported == {("camera", 1.5), ("camera", 2.0)}
        on["sensor"] = False
        held = now()
        spin(0.5)
        assert now() <= math.ceil(held * 10 - 1e-6) / 10 + 1e-9  # held at the sensor's next instant
    finally:
        ex.shutdown()
        sim.destroy_node()
        io.destroy_node()


def _lockstep_rig(tmp_path, **params):  # type: ignore[no-untyped-def]
    """One point robot's simulator in lock step (speed 50) with ``params``, an io node that
    records each /clock (ns), and their executor: ``(sim, io, clock, executor)``."""
    path = tmp_path / "lockstep.yaml"
    path.write_text(TARGETS_YAML.replace("localization: {sensors: {a0: 0.01, a1: 0.3, a2: 0.05}}\n", ""))
    sim = SimulatorNode(parameter_overrides=[
        Parameter("scenario", value=str(path)), Parameter("speed", value=50.0), Parameter("lockstep", value=True),
        *(Parameter(k, value=v) for k, v in params.items())])
    io = rclpy.create_node("io")
    clock: list[int] = []
    io.create_subscription(Clock, "/clock", lambda m: clock.append(m.clock.sec * 10**9 + m.clock.nanosec),
                           qos.COMMAND)
    ex = SingleThreadedExecutor()
    ex.add_node(sim)
    ex.add_node(io)
    return sim, io, clock, ex


def test_lockstep_waits_for_the_radio_to_relay_the_packets_a_cycle_sent(ros_ctx, tmp_path):
    """With radio_lockstep an agent's tick that says ``tx`` counts only once /radio/tick has
    reported that robot's packet of the same stamp; a silent radio is given up after
    lockstep_timeout, and waited for again once it reports."""
    from builtin_interfaces.msg import Time
    from std_msgs.msg import Header

    sim, io, clock, ex = _lockstep_rig(tmp_path, lockstep_period=0.02, radio_lockstep=True, lockstep_timeout=1.5)
    agent_tick = io.create_publisher(Header, "/epuck_0/tick", qos.LOCKSTEP)
    radio_tick = io.create_publisher(Header, "/radio/tick", qos.LOCKSTEP)
    radio = {"on": True}
    reported_at: list[tuple[int, bool] | None] = [None]  # (clock, radio on) the stand-ins last reported at

    def now() -> float:
        return clock[-1] / 1e9 if clock else 0.0

    def spin(seconds: float, until=None) -> bool:  # type: ignore[no-untyped-def]
        end = time.monotonic() + seconds
        while time.monotonic() < end and not (until is not None and until()):
            if clock and (clock[-1], radio["on"]) != reported_at[0]:  # one packet per cycle; the radio relays it
                t = clock[-1]
                reported_at[0] = (t, radio["on"])
                stamp = Time(sec=t // 10**9, nanosec=t % 10**9)
                agent_tick.publish(Header(stamp=stamp, frame_id="tx"))
                if radio["on"]:
                    radio_tick.publish(Header(stamp=stamp, frame_id="0"))
            ex.spin_once(timeout_sec=0.002)
        return until is None or bool(until())

    try:
        assert spin(30.0, until=lambda: now() >= 0.5)
        radio["on"] = False
        held = now()
        spin(0.5)
        assert now() <= held + 0.02 + 1e-9  # the agent reported, the radio did not: held
        assert spin(30.0, until=lambda: now() > held + 0.5)  # given up after the timeout
        radio["on"] = True
        assert spin(30.0, until=lambda: now() > held + 1.0)
        radio["on"] = False
        held = now()
        spin(0.5)
        assert now() <= held + 0.02 + 1e-9  # waited for again
    finally:
        ex.shutdown()
        sim.destroy_node()
        io.destroy_node()


def test_lockstep_asks_a_sim_time_radio_for_its_copies_before_stepping_past_them(ros_ctx, tmp_path):
    """A radio that reports a copy due at t is asked nothing until the step to the first /clock
    instant at or past t; then the simulator asks for the copies due by that instant and holds until
    the radio answers."""
    from builtin_interfaces.msg import Time
    from std_msgs.msg import Header

    sim, io, clock, ex = _lockstep_rig(tmp_path, lockstep_period=0.02, radio_lockstep=True, lockstep_timeout=30.0)
    flushes: list[int] = []
    io.create_subscription(Header, "/sim/lockstep/radio_flush",
                           lambda m: flushes.append(m.stamp.sec * 10**9 + m.stamp.nanosec), qos.LOCKSTEP)
    agent_tick = io.create_publisher(Header, "/epuck_0/tick", qos.LOCKSTEP)
    radio_tick = io.create_publisher(Header, "/radio/tick", qos.LOCKSTEP)
    reported: list[int] = [-1]

    def spin(seconds: float, until) -> bool:  # type: ignore[no-untyped-def]
        end = time.monotonic() + seconds
        while time.monotonic() < end and not until():
            if clock and clock[-1] != reported[0]:  # the agent's cycle at every /clock
                reported[0] = clock[-1]
                agent_tick.publish(Header(stamp=Time(sec=clock[-1] // 10**9, nanosec=clock[-1] % 10**9)))
            ex.spin_once(timeout_sec=0.002)
        return bool(until())

    def ns(t: int) -> Time:
        return Time(sec=t // 10**9, nanosec=t % 10**9)

    try:
        assert spin(30.0, lambda: clock and clock[-1] >= 200_000_000)
        due = clock[-1] + 104_000_000  # between two steps
        radio_tick.publish(Header(stamp=ns(due), frame_id="due"))
        step = round(sim.dt * 1e9)
        period = step * sim.clock_every  # copies go out before the /clock of the period they fall due in
        first_after = -(-(due - period) // period) * period + period  # that period's end: the horizon
        assert spin(30.0, lambda: flushes)
        assert flushes == [first_after]
        spin(0.5, lambda: False)
        assert sim.k * step == first_after - period - step  # held before the step to the period's /clock
        radio_tick.publish(Header(stamp=ns(first_after), frame_id="flush"))
        radio_tick.publish(Header(frame_id="idle"))
        assert spin(30.0, lambda: clock[-1] >= first_after + 200_000_000)
        assert flushes == [first_after]  # idle: not asked again
    finally:
        ex.shutdown()
        sim.destroy_node()
        io.destroy_node()


def test_lockstep_waits_for_the_commands_a_tick_counts_and_with_odom_ack_for_the_odometry(ros_ctx, tmp_path):
    """A tick ``@N`` says its agent has sent N cmd_vel messages so far: the simulator steps on only
    once all N are in. With ``odom_ack`` each /clock after the first waits until the agent has
    acknowledged (tick ``odom``) the odometry published before it."""
    from builtin_interfaces.msg import Time
    from std_msgs.msg import Header

    sim, io, clock, ex = _lockstep_rig(tmp_path, lockstep_period=0.1, odom_ack=True, lockstep_timeout=30.0)
    odom: list[int] = []
    io.create_subscription(Odometry, "/epuck_0/odom",
                           lambda m: odom.append(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec),
                           qos.SENSOR_RELIABLE)
    tick = io.create_publisher(Header, "/epuck_0/tick", qos.LOCKSTEP)
    cmd = io.create_publisher(Twist, "/epuck_0/cmd_vel", qos.COMMAND)
    agent = {"sent": 0, "counted": 0, "ack_odom": True, "cycle": -1, "acked": -1}

    def ns(t: int) -> Time:
        return Time(sec=t // 10**9, nanosec=t % 10**9)

    def spin(seconds: float, until=None) -> bool:  # type: ignore[no-untyped-def]
        end = time.monotonic() + seconds
        while time.monotonic() < end and not (until is not None and until()):
            if agent["ack_odom"] and odom and odom[-1] != agent["acked"]:
                agent["acked"] = odom[-1]
                tick.publish(Header(stamp=ns(odom[-1]), frame_id="odom"))
            if clock and clock[-1] != agent["cycle"]:  # the agent's cycle at every /clock
                agent["cycle"] = clock[-1]
                tick.publish(Header(stamp=ns(clock[-1]), frame_id=f"@{agent['counted']}"))
            ex.spin_once(timeout_sec=0.002)
        return until is None or bool(until())

    try:
        assert spin(30.0, lambda: clock and clock[-1] >= 300_000_000)
        agent["counted"] = 2  # the next tick counts two commands, of which the simulator has none
        held_at = clock[-1]
        assert spin(30.0, lambda: clock[-1] > held_at)  # that cycle's own tick was still "@0"
        held = clock[-1]
        spin(0.5)
        assert clock[-1] <= held + 100_000_000  # held: the tick counts commands that did not come
        cmd.publish(twist(0.05))
        spin(0.3)
        assert clock[-1] <= held + 100_000_000  # one of two
        cmd.publish(twist(0.05))
        assert spin(30.0, lambda: clock[-1] >= held + 300_000_000)  # both in: on it goes
        agent["ack_odom"] = False
        spin(0.5)
        held = clock[-1]
        spin(0.5)
        assert clock[-1] == held and odom[-1] > held  # the odometry after it not acknowledged: held
        agent["ack_odom"] = True
        assert spin(30.0, lambda: clock[-1] >= held + 300_000_000)
    finally:
        ex.shutdown()
        sim.destroy_node()
        io.destroy_node()
