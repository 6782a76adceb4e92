"""epuck_emulator spun in-process: the simulator's e-pucks answering the serial protocol on ptys.

The test talks to the robots with the bridge's own SerialLink over the real pseudo-terminals
and checks the physics behind the protocol: counters grow at the quantized step rate in sim
time, ground truth moves accordingly, faults and switched-off robots behave as documented.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from epuck_bridge_pkg.emulator_node import EmulatorNode  # noqa: E402
from epuck_bridge_pkg.link import LinkError, LinkTimeoutError, SerialLink  # noqa: E402
from swarm_common import qos  # noqa: E402
from swarm_msgs.msg import SimCommand, SwarmState  # noqa: E402

YAML = """
name: emulator_test
duration: 100.0
seed: 3
robot_model: epuck
robots: {placement: list, poses: [[0.0, 0.0, 0.0], [0.09, 0.0, 3.14159], [1.0, 1.0, 0.0]]}
arena: {width: 4.0, height: 4.0}
sim: {step: 0.01, odom_rate: 10.0, ground_truth_rate: 20.0, lockstep: false}
drift: {wheel_radius_std: 0.0, axle_std: 0.0, slip_std: 0.0}
goal: {f_star: [0, 0, 0, 0, 0], gamma_diag: [0, 0, 0, 0, 0]}
"""


class Rig:
    def __init__(self, tmp: Path) -> None:
        path = tmp / "emu.yaml"
        path.write_text(YAML)
        self.pty = tmp / "ptys"
        self.emu = EmulatorNode(parameter_overrides=[
            Parameter("scenario", value=str(path)), Parameter("speed", value=5.0),
            Parameter("pty_dir", value=str(self.pty)), Parameter("banner_delay", value=0.0)])
        self.io = rclpy.create_node("io")
        self.gt: list[SwarmState] = []
        self.io.create_subscription(SwarmState, "/sim/ground_truth", self.gt.append, qos.SENSOR)
        self.pub = self.io.create_publisher(SimCommand, "/sim/command", qos.COMMAND)
        self.ex = SingleThreadedExecutor()
        self.ex.add_node(self.emu)
        self.ex.add_node(self.io)

    def spin(self, cond, timeout: float = 15.0) -> bool:  # type: ignore[no-untyped-def]
        end = time.monotonic() + timeout
        while not cond() and time.monotonic() < end:
            self.ex.spin_once(timeout_sec=0.005)
        return bool(cond())

    def sim_time(self) -> float:
        return self.emu.k * self.emu.dt

    def link(self, k: int) -> SerialLink:
        link = SerialLink(str(self.pty / f"epuck_{k}"), timeout=0.5)
        link.open()
        time.sleep(0.05)
        link.version()
        return link

    def command(self, action: str, k: int, x: float = 0.0, y: float = 0.0) -> None:
        m = SimCommand()
        m.action, m.robot_id, m.x, m.y = action, k, float(x), float(y)
        self.pub.publish(m)

    def close(self) -> None:
        self.ex.shutdown()
        self.emu.destroy_node()
        self.io.destroy_node()


@pytest.fixture
def rig(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):  # type: ignore[no-untyped-def]
    rclpy.init()  # the test's own ROS_DOMAIN_ID (conftest.py)
    r = Rig(tmp_path)
    yield r
    r.close()
    rclpy.try_shutdown()


def test_counters_run_at_the_quantized_rate_in_sim_time(rig: Rig) -> None:
    assert all((rig.pty / f"epuck_{k}").is_symlink() for k in range(3))
    link = rig.link(2)
    c0, _ = link.exchange(300, 700)  # e-puck1 quantization: 303.03 and 714.29 steps/s really
    t0 = rig.sim_time()
    assert rig.spin(lambda: rig.sim_time() >= t0 + 4.0)
    c1, _ = link.exchange(300, 700)
    t1 = rig.sim_time()
    rates = (np.array(c1) - np.array(c0)) / (t1 - t0)
    np.testing.assert_allclose(rates, [10000 / 33, 10000 / 14], rtol=0.02)
    # ground truth moved on the arc the counted steps make (no calibration error nor slip in
    # this scenario): from (1, 1, 0), with the counters read once the robot stands still. Whole
    # steps come unevenly per 10 ms step, so the true path is a chain of slightly different
    # arcs: a wheel's count is never more than one step s off the even share, so the heading
    # never more than s / axle off the one arc's, and the end point at most ds * s / axle away
    # (the path length ds grows with the sim time a loaded machine lets pass before the stop;
    # measured 5e-6 m after 4 s idle, 1.1e-4 m on a loaded machine)
    link.exchange(0, 0)
    n0 = len(rig.gt)
    assert rig.spin(lambda: len(rig.gt) > n0 + 2)
    c2, _ = link.exchange(0, 0)
    s = 2 * math.pi * 0.0205 / 1000
    dl, dr = c2[0] * s, c2[1] * s  # the counters started at 0
    ds, dth = (dl + dr) / 2, (dr - dl) / 0.053
    x, y = 1.0 + ds / dth * math.sin(dth), 1.0 - ds / dth * (math.cos(dth) - 1.0)
    gt = rig.gt[-1]
    i = list(gt.ids).index(2)
    bound = abs(ds) * s / 0.053 + 1e-6
    assert math.hypot(gt.x[i] - x, gt.y[i] - y) <= bound, (gt.x[i], gt.y[i], x, y, bound)
    assert math.remainder(gt.theta[i] - dth, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)
    link.close()


def test_speeds_are_held_without_a_command_timeout(rig: Rig) -> None:
    link = rig.link(2)
    c0, _ = link.exchange(500, 500)
    t0 = rig.sim_time()
    assert rig.spin(lambda: rig.sim_time() >= t0 + 3.0)  # the simulator would zero a 1 s old cmd_vel
    c1, _ = link.exchange(500, 500)
    assert c1[0] - c0[0] >= 500 * 2.5
    link.close()


def test_proximity_sees_the_robot_in_front(rig: Rig) -> None:
    prox = rig.emu.proximity(0)  # robot 1 is 9 cm ahead of robot 0 (2 cm gap between the bodies)
    assert len(prox) == 8
    assert prox[0] > 200 and prox[7] > 200  # the two front sensors: about 300 at 2 cm
    assert prox[3] == prox[4] == 40  # the rear ones see only ambient light
    far = rig.emu.proximity(2)
    assert max(far) == 40


def test_link_drop_fault_and_switched_off_robot(rig: Rig) -> None:
    link = rig.link(0)
    old = (rig.pty / "epuck_0").resolve()
    rig.command("link_drop", 0, x=1.0)
    assert rig.spin(lambda: not (rig.pty / "epuck_0").exists())
    with pytest.raises(LinkError):
        link.exchange(0, 0)
    t0 = rig.sim_time()
    assert rig.spin(lambda: (rig.pty / "epuck_0").exists())
    assert rig.sim_time() >= t0 + 0.9  # back after 1 s of sim time
    link = rig.link(0)  # by the same path, a new pseudo-terminal behind it
    assert link.exchange(0, 0)
    del old
    rig.command("off", 1)
    assert rig.spin(lambda: not bool(rig.emu.active[1]) and rig.emu.ports[1].muted)
    off = SerialLink(str(rig.pty / "epuck_1"), timeout=0.3)
    off.open()
    with pytest.raises(LinkTimeoutError):
        off.version(timeout=0.5)
    off.close()
    link.close()


def test_garbage_and_delay_faults_from_sim_commands(rig: Rig) -> None:
    link = rig.link(2)
    rig.command("link_corrupt", 2, x=4, y=0.5)
    assert rig.spin(lambda: rig.emu.ports[2].corrupt == 4)
    from epuck_bridge_pkg.link import BadReplyError

    with pytest.raises(BadReplyError):
        link.exchange(0, 0)
    assert rig.spin(lambda: rig.emu.ports[2].corrupt == 0)  # over after 0.5 s of sim time
    link.exchange(0, 0)
    rig.command("link_delay", 2, x=0.8)
    assert rig.spin(lambda: rig.emu.ports[2].delay == 0.8)
    with pytest.raises(LinkTimeoutError):
        link.exchange(0, 0)
    link.close()
