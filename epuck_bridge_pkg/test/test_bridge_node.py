"""bridge_node as a real process over a real pseudo-terminal, served by the project's emulated robot.

The robot (``emulator.WallClockRobot``: the simulator's e-puck model moved on the wall clock)
runs in this test process, so every wheel speed the bridge sets and every counter it reads
can be compared with what the bridge publishes.
"""

from __future__ import annotations

import itertools
import math
import os
import subprocess
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import Twist  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402

from epuck_bridge_pkg.emulator import PtyPort, PtyServer, SercomDevice, WallClockRobot  # noqa: E402
from swarm_common import qos  # noqa: E402
from swarm_common.node_util import yaw_of  # noqa: E402
from swarm_sim_pkg.core.epuck import EpuckModel  # noqa: E402

R, B, STEPS = 0.0205, 0.053, 1000


def bridge_exe() -> str:
    from ament_index_python.packages import get_package_prefix

    return str(Path(get_package_prefix("epuck_bridge_pkg")) / "lib" / "epuck_bridge_pkg" / "bridge_node")


def expected_wheels(v: float, w: float) -> tuple[int, int]:
    """The formula, written out independently of the code under test."""
    s = 2 * math.pi * R / STEPS
    left, right = (v - w * B / 2) / s, (v + w * B / 2) / s
    peak = max(abs(left), abs(right))
    if peak > 1000:
        left, right = left * 1000 / peak, right * 1000 / peak
    return round(left), round(right)


class Rig:
    def __init__(self, tmp: Path) -> None:
        self.tmp = tmp
        self.robot = WallClockRobot(EpuckModel(wheel_radius_std=0.0, axle_std=0.0, slip_std=0.0))
        self.server = PtyServer().start()
        self.port = PtyPort(tmp / "epuck_4", SercomDevice(self.robot), banner_delay=0.05)
        self.procs: list[subprocess.Popen[bytes]] = []
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)  # the test's ROS_DOMAIN_ID (conftest.py)
        self.node = rclpy.create_node("bridge_test", context=self.ctx)
        self.ex = rclpy.executors.SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.pub = self.node.create_publisher(Twist, "/epuck_4/cmd_vel", qos.COMMAND)
        self.odom: list[tuple[float, float, float, float]] = []  # (wall, x, y, yaw)
        self.diag: dict[str, str] = {}
        self.node.create_subscription(Odometry, "/epuck_4/odom", self._on_odom, qos.SENSOR)
        self.node.create_subscription(DiagnosticArray, "/epuck_4/diagnostics", self._on_diag, qos.COMMAND)
        self.frames: set[tuple[str, str]] = set()

    def _on_odom(self, m: Any) -> None:
        p = m.pose.pose
        self.odom.append((time.monotonic(), p.position.x, p.position.y, yaw_of(p.orientation)))
        self.frames.add((m.header.frame_id, m.child_frame_id))

    def _on_diag(self, m: Any) -> None:
        self.diag = {kv.key: kv.value for kv in m.status[0].values}

    def serve(self) -> None:
        self.server.add(4, self.port)
        self.call(lambda: None)

    def call(self, fn: Callable[[], None]) -> None:
        done = threading.Event()
        self.server.call(fn)
        self.server.call(done.set)
        assert done.wait(5)

    def start_bridge(self, *params: str) -> subprocess.Popen[bytes]:
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self.log = self.tmp / "bridge.log"
        args = [bridge_exe(), "--ros-args", "-r", "__ns:=/epuck_4", "-p", f"port:={self.port.link}",
                "-p", "robot_id:=4"]
        for p in params:
            args += ["-p", p]
        proc = subprocess.Popen(args, env=env, stdout=open(self.log, "wb"), stderr=subprocess.STDOUT)  # noqa: SIM115
        self.procs.append(proc)
        return proc

    def spin_until(self, cond: Callable[[], bool], timeout: float = 20.0, drive: tuple[float, float] | None = None,
                   what: str = "condition") -> None:
        deadline = time.monotonic() + timeout
        last_pub = 0.0
        while not cond():
            if time.monotonic() > deadline:
                raise AssertionError(f"timed out waiting for {what}; diagnostics {self.diag}; log:\n"
                                     + (self.log.read_text()[-3000:] if self.log.exists() else ""))
            if drive is not None and time.monotonic() - last_pub >= 0.1:
                self.send(*drive)
                last_pub = time.monotonic()
            self.ex.spin_once(timeout_sec=0.02)

    def drive_for(self, seconds: float, v: float, w: float) -> None:
        end = time.monotonic() + seconds
        self.spin_until(lambda: time.monotonic() >= end, timeout=seconds + 5, drive=(v, w), what="driving")

    def send(self, v: float, w: float) -> None:
        m = Twist()
        m.linear.x, m.angular.z = v, w
        self.pub.publish(m)
        self.t_sent = time.monotonic()

    def connected(self) -> bool:
        return self.diag.get("connected") == "true"

    def close(self) -> None:
        for p in self.procs:
            if p.poll() is None:
                p.send_signal(2)
        for p in self.procs:
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)
        self.server.stop()


@pytest.fixture
def rig(tmp_path: Path) -> Iterator[Rig]:
    r = Rig(tmp_path)
    yield r
    r.close()


def integrate_readings(reads: list[tuple[int, int]]) -> np.ndarray:
    """Dead reckoning of a sequence of counter readings, written out independently of the
    bridge's code: each interval an arc of radius ds / dth (a straight line for dth = 0)."""
    s = 2 * math.pi * R / STEPS
    x = y = th = 0.0
    for (l0, r0), (l1, r1) in itertools.pairwise(reads):
        dl, dr = (l1 - l0) * s, (r1 - r0) * s
        ds, dth = (dl + dr) / 2, (dr - dl) / B
        if abs(dth) < 1e-12:
            x, y = x + ds * math.cos(th), y + ds * math.sin(th)
        else:
            rad = ds / dth
            x, y = x + rad * (math.sin(th + dth) - math.sin(th)), y - rad * (math.cos(th + dth) - math.cos(th))
        th += dth
    return np.array([x, y, th])


def settle_odom(rig: Rig) -> tuple[float, float, float]:
    """Stop, wait until the robot stands and two more odometry messages came, return the last."""
    rig.send(0.0, 0.0)
    rig.spin_until(lambda: rig.robot.wheels == (0, 0), what="the stop")
    n = len(rig.odom)
    rig.spin_until(lambda: len(rig.odom) >= n + 3, what="odometry after the stop")
    return rig.odom[-1][1:]


def test_commands_become_wheel_speeds_and_odometry_follows_the_counters(rig: Rig) -> None:
    rig.serve()
    rig.start_bridge("timeout:=1.0")  # not a test of timeouts: a loaded machine's late reply is no fault here
    rig.spin_until(rig.connected, what="connected")
    n0 = len(rig.odom)
    rig.spin_until(lambda: len(rig.odom) >= n0 + 5, what="odometry while standing still")  # published at rest too
    assert rig.frames == {("epuck_4/odom", "epuck_4/base_link")}
    # the welcome banner follows the open by banner_delay; on a loaded machine it can come after the
    # connect and spoil one reply, which the bridge rightly rejects: what counts here is the drive
    rig.spin_until(lambda: not rig.port.pending, what="the banner sent")
    n1 = len(rig.odom)
    rig.spin_until(lambda: len(rig.odom) >= n1 + 2, what="odometry after the banner")
    bad_before = rig.diag["bad_replies"]
    for v, w in ((0.05, 0.0), (0.0, 1.0), (0.05, -0.5), (0.2, 0.0), (0.1, 3.0), (-0.03, 0.2)):
        want = expected_wheels(v, w)
        rig.drive_for(0.3, v, w)
        rig.spin_until(lambda want=want: rig.robot.wheels == want, drive=(v, w), what=f"wheels {want} for ({v}, {w})")
    assert (1000, 1000) in [(lr[1], lr[2]) for lr in rig.robot.log]  # 0.2 m/s saturates at the firmware limit
    x, y, yaw = settle_odom(rig)
    # exactly the dead reckoning of the counter readings the robot served, one arc per reading
    mine = integrate_readings(rig.robot.reads)
    np.testing.assert_allclose([x, y], mine[:2], atol=1e-9)
    assert abs(math.remainder(yaw - mine[2], 2 * math.pi)) < 1e-9
    # and close to the emulator's own integration of every step (10 ms substeps): the two differ
    # only in the path between the 10 Hz readings (measured 2e-5 to 5e-4 m after these 2 s)
    truth = rig.robot.state.odom[0]
    np.testing.assert_allclose([x, y], truth[:2], atol=3e-3)
    assert abs(math.remainder(yaw - truth[2], 2 * math.pi)) < 0.02
    assert rig.diag["timeouts"] == "0" and rig.diag["bad_replies"] == bad_before


def test_watchdog_stops_after_the_last_command_also_after_a_reconnect(rig: Rig) -> None:
    """The bridge stops the robot ``watchdog`` (0.5 s) after the last cmd_vel it received, never
    before ``watchdog - 2/rate`` (0.3 s): the robot's own log of the speeds it was given shows
    that. The command's delivery across processes can only make the stop later, never earlier,
    so the lower bound is exact; the upper one has 1.5 s of room for a loaded machine."""
    rig.serve()
    rig.start_bridge()
    rig.spin_until(rig.connected, what="connected")
    for attempt in range(2):
        rig.drive_for(1.0, 0.04, 0.0)
        t_last = rig.t_sent
        rig.spin_until(lambda: rig.robot.wheels == (0, 0), timeout=5, what="the watchdog stop")
        t_stop = min(t for t, left, right in rig.robot.log if t > t_last and (left, right) == (0, 0))
        assert 0.3 <= t_stop - t_last <= 0.5 + 1.5, f"stop {t_stop - t_last:.3f} s after the last command"
        if attempt == 0:
            rig.call(rig.port.drop)
            time.sleep(0.5)
            rig.call(rig.port.restore)
            rig.spin_until(lambda: rig.diag.get("reconnects") == "1" and rig.connected(), what="the reconnect")
    rig.spin_until(lambda: int(rig.diag.get("watchdog_stops", 0)) >= 2, what="two watchdog stops in diagnostics")


def test_link_dropped_for_two_seconds_reconnects_without_an_odometry_jump(rig: Rig) -> None:
    rig.serve()
    rig.start_bridge()
    rig.spin_until(rig.connected, what="connected")
    rig.drive_for(1.0, 0.05, 0.0)
    rig.call(rig.port.drop)
    rig.drive_for(2.0, 0.05, 0.0)  # commands go on; the robot keeps its last speed meanwhile
    rig.call(rig.port.restore)
    rig.spin_until(lambda: rig.diag.get("reconnects") == "1", drive=(0.05, 0.0), what="the reconnect")
    n = len(rig.odom)
    rig.drive_for(1.0, 0.05, 0.0)
    assert len(rig.odom) >= n + 5 and rig.robot.wheels == expected_wheels(0.05, 0.0)  # the run goes on
    xs = np.array([o[1] for o in rig.odom])
    ts = np.array([o[0] for o in rig.odom])
    steps = np.diff(xs)
    # no jump: between two messages the odometry moved at most what 0.05 m/s gives (plus one cycle)
    assert np.all(steps >= -1e-12)
    assert np.all(steps <= 0.05 * (np.diff(ts) + 0.15) + 1e-4), steps.max()
    rig.spin_until(lambda: int(rig.diag.get("link_losses", 0)) >= 1, what="the loss in diagnostics")
    # odometry misses the motion made while the link was down, exactly that
    x, _, _ = settle_odom(rig)
    assert x < rig.robot.state.odom[0, 0] - 0.05


def test_corrupted_bytes_are_counted_and_the_node_lives(rig: Rig) -> None:
    rig.serve()
    proc = rig.start_bridge()
    rig.spin_until(rig.connected, what="connected")
    rig.call(lambda: setattr(rig.port, "corrupt", 5))
    rig.drive_for(1.0, 0.03, 0.5)
    rig.call(lambda: setattr(rig.port, "corrupt", 0))
    rig.drive_for(0.5, 0.03, 0.5)
    # every garbage byte the emulator glued in front of a reply was rejected (the bridge also
    # counts the replies it threw away with them, and the banner)
    assert rig.port.corrupted_bytes >= 25
    rig.spin_until(lambda: int(rig.diag.get("bad_replies", 0)) >= 5
                   and int(rig.diag.get("bytes_rejected", 0)) >= rig.port.corrupted_bytes,
                   what="the rejections in diagnostics")
    assert proc.poll() is None
    x, y, _ = settle_odom(rig)
    # rejected readings lost no steps (the next good reading counts them): the odometry stays
    # close to the emulator's own integration of every step
    truth = rig.robot.state.odom[0]
    np.testing.assert_allclose([x, y], truth[:2], atol=3e-3)


def test_port_missing_at_start_is_named_then_connects_when_it_appears(rig: Rig) -> None:
    proc = rig.start_bridge()
    rig.spin_until(lambda: rig.log.exists() and "no such device" in rig.log.read_text(), what="the error")
    assert str(rig.port.link) in rig.log.read_text()
    assert proc.poll() is None
    rig.spin_until(lambda: rig.diag.get("connected") == "false", what="diagnostics while disconnected")
    rig.serve()
    rig.spin_until(rig.connected, what="connected once the port appeared")


def test_nonfinite_commands_are_ignored_and_counted(rig: Rig) -> None:
    rig.serve()
    rig.start_bridge()
    rig.spin_until(rig.connected, what="connected")
    rig.drive_for(0.5, 0.02, 0.0)
    for _ in range(3):
        rig.send(math.nan, 0.0)
        rig.send(0.01, math.inf)
    rig.spin_until(lambda: rig.diag.get("nonfinite_cmds") == "6", drive=(0.02, 0.0), what="the count")
    assert rig.robot.wheels == expected_wheels(0.02, 0.0)


def test_ascii_mode(rig: Rig) -> None:
    rig.serve()
    rig.start_bridge("mode:=ascii")
    rig.spin_until(rig.connected, what="connected")
    rig.drive_for(1.0, 0.04, -0.8)
    x, y, _ = settle_odom(rig)
    np.testing.assert_allclose([x, y], integrate_readings(rig.robot.reads)[:2], atol=1e-9)
    assert rig.diag["mode"] == "ascii"
