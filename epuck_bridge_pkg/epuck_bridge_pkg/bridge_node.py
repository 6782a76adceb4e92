"""``bridge_node``: one real (or emulated) e-puck1 behind the simulator's topics.

    ros2 run epuck_bridge_pkg bridge_node --ros-args -r __ns:=/epuck_<k> -p port:=/dev/rfcomm<k> -p robot_id:=<k>

Topics (relative to the namespace; the same contract as the simulator for that robot):

- ``cmd_vel`` (geometry_msgs/Twist, in, reliable depth 10 = ``qos.COMMAND``): ``linear.x`` (m/s)
  and ``angular.z`` (rad/s) of the axle midpoint; wheel speeds as the simulator computes them
  (nominal geometry, the pair scaled down together to ``max_step_rate``), whole steps/s.
  Non-finite commands are ignored and counted.
- ``odom`` (nav_msgs/Odometry, out, best effort = ``qos.SENSOR``, one per exchange, ``rate`` Hz
  from the first connection on, also while the robot stands still): dead reckoning from the
  step counters (16-bit wrap undone), frame ``epuck_<k>/odom``, child ``epuck_<k>/base_link``,
  twist in the child frame. It starts at (0, 0, 0) and never resets or jumps at a reconnect.
- ``diagnostics`` (diagnostic_msgs/DiagnosticArray, out, 1 Hz wall): connected, port, firmware
  version, round-trip time (last / mean / max, ms), exchange rate (over the last 5 s), timeouts, rejected replies
  and bytes, implausible readings, reconnects, link losses, failed opens, ignored commands,
  watchdog stops, the last error.

Timing. Exchanges are due on the node clock (``use_sim_time``: driven by /clock like every node
of the stack; else a wall timer). Opening the port and the back-off between attempts run on
the wall clock, so a bridge whose robot is away keeps trying even while sim time stands still.
All serial I/O happens in one worker thread, so a slow or blocking port (a Bluetooth connect
can take seconds) never holds up the executor: commands, diagnostics and shutdown go on.
With ``send_on_command`` (binary mode, default) a new ``cmd_vel`` whose wheel speeds differ
from the last sent is written to the robot at once (set speed only, no reply), instead of
waiting up to one cycle for the next exchange. The watchdog stops the robot within
``watchdog`` seconds of the last ``cmd_vel`` (either clock), also after a reconnect. The logic
is ``epuck_bridge_pkg.bridge.Bridge`` (ROS-free).

The e-puck1 firmware has no watchdog: while the link is down the robot keeps its last speed.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import IntegerRange, ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from epuck_bridge_pkg.bridge import Bridge, BridgeConfig
from epuck_bridge_pkg.link import MODES
from swarm_common import qos
from swarm_common.node_util import ClockCycle, float_param, spin_node
from swarm_sim_pkg.core.camera import yaw_to_quaternion

__all__ = ["BridgeNode", "main"]

D = BridgeConfig(port="-")  # the parameters' defaults are the bridge's own


class BridgeNode(Node):
    """ROS side of ``Bridge``: parameters in, messages in and out."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("bridge", **kwargs)
        d = self.declare_parameter
        ro = {"read_only": True}
        d("port", "", ParameterDescriptor(description="serial device of the robot, e.g. /dev/rfcomm0 (required)", **ro))
        d("robot_id", -1, ParameterDescriptor(description="the robot's id k (frames epuck_<k>/...; required)",
                                              integer_range=[IntegerRange(from_value=0, to_value=9999, step=1)], **ro))
        d("mode", D.mode, ParameterDescriptor(description=f"sercom mode: {' | '.join(MODES)}", **ro))
        d("rate", D.rate_hz, float_param("exchanges per second of the node clock", 0.1, 100.0, True))
        d("timeout", D.timeout, float_param("read timeout of one exchange (wall s)", 0.001, 10.0, True))
        d("watchdog", D.watchdog, float_param("stop the robot when no cmd_vel came for this long (s)", 0.01, 60.0,
                                              True))
        d("max_timeouts", D.max_timeouts, ParameterDescriptor(description="timeouts in a row that count as a lost link",
                                                 integer_range=[IntegerRange(from_value=1, to_value=1000, step=1)],
                                                 **ro))
        d("backoff_min", D.backoff_min, float_param("first retry after a failed open (wall s)", 0.01, 60.0, True))
        d("backoff_max", D.backoff_max, float_param("longest wait between open attempts (wall s)", 0.01, 600.0, True))
        d("verify_echo", D.verify_echo, ParameterDescriptor(
            description="binary mode: read the speeds back with the counters and reject replies that do not echo "
                        "them (shifted by garbage)", **ro))
        d("send_on_command", True, ParameterDescriptor(
            description="binary mode: write a new command's wheel speeds at once, not at the next exchange", **ro))
        d("wheel_radius", D.wheel_radius, float_param("nominal wheel radius (m)", 1e-3, 1.0, True))
        d("axle_length", D.axle_length, float_param("nominal wheel separation (m)", 1e-3, 1.0, True))
        d("steps_per_rev", D.steps_per_rev, ParameterDescriptor(description="motor steps per wheel revolution",
                                                     integer_range=[IntegerRange(from_value=1, to_value=100000,
                                                                                 step=1)], **ro))
        d("max_step_rate", D.max_step_rate, float_param("wheel speed limit (steps/s; the firmware's is 1000)", 1.0,
                                                        1000.0, True))
        g = self.get_parameter
        port, rid = str(g("port").value), int(g("robot_id").value)
        if not port:
            raise ValueError("parameter port: expected the robot's serial device (e.g. /dev/rfcomm0), got ''")
        if rid < 0:
            raise ValueError("parameter robot_id: expected the robot's id k >= 0 (frames epuck_<k>/...), got none")
        cfg = BridgeConfig(
            port=port, robot_id=rid, mode=str(g("mode").value), rate_hz=float(g("rate").value),
            timeout=float(g("timeout").value), watchdog=float(g("watchdog").value),
            max_timeouts=int(g("max_timeouts").value), backoff_min=float(g("backoff_min").value),
            backoff_max=float(g("backoff_max").value), verify_echo=bool(g("verify_echo").value),
            wheel_radius=float(g("wheel_radius").value), axle_length=float(g("axle_length").value),
            steps_per_rev=int(g("steps_per_rev").value), max_step_rate=float(g("max_step_rate").value))
        self.bridge = Bridge(cfg, log=self._log)
        self.push_commands = bool(g("send_on_command").value) and cfg.mode == "binary"
        self.wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.pub_odom = self.create_publisher(Odometry, "odom", qos.SENSOR)
        self.pub_diag = self.create_publisher(DiagnosticArray, "diagnostics", qos.COMMAND)
        self.create_subscription(Twist, "cmd_vel", self._on_cmd, qos.COMMAND)
        self.odom = Odometry()
        self.odom.header.frame_id = f"epuck_{rid}/odom"
        self.odom.child_frame_id = f"epuck_{rid}/base_link"
        # the serial worker: woken for a due cycle or a new command; the executor never blocks on I/O
        self._wake = threading.Event()
        self._cycle_due = False
        self._cmd_due = False
        self._stop = False
        self.worker = threading.Thread(target=self._work, name=f"epuck_{rid}-serial", daemon=True)
        self.worker.start()
        self.cycle = ClockCycle(self, 1.0 / cfg.rate_hz, self._on_cycle)
        self.create_timer(1.0 / cfg.rate_hz, self._on_wall_tick, clock=self.wall)
        self.create_timer(1.0, self._publish_diagnostics, clock=self.wall)
        self.diag_hist: deque[tuple[float, int]] = deque([(time.monotonic(), 0)], maxlen=6)
        self.rate_seen = 0.0
        self.get_logger().info(f"e-puck {rid} on {port} ({cfg.mode}, {cfg.rate_hz:g} Hz, watchdog {cfg.watchdog:g} s)")

    def _log(self, level: str, text: str) -> None:
        log = self.get_logger()
        {"info": log.info, "warn": lambda t: log.warning(t, throttle_duration_sec=2.0),
         "error": lambda t: log.error(t, throttle_duration_sec=2.0), "debug": log.debug}[level](text)

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_cmd(self, msg: Twist) -> None:
        if not self.bridge.command(msg.linear.x, msg.angular.z, self._now(), time.monotonic()):
            self.get_logger().warning(f"cmd_vel ignored: non-finite ({msg.linear.x}, {msg.angular.z}) "
                                      f"({self.bridge.stats.nonfinite_cmds} so far)", throttle_duration_sec=5.0)
            return
        if self.push_commands:
            self._cmd_due = True
            self._wake.set()

    def _on_cycle(self) -> None:
        if self.bridge.link.is_open:
            self._cycle_due = True
            self._wake.set()

    def _on_wall_tick(self) -> None:
        if not self.bridge.link.is_open:
            self._cycle_due = True  # connection attempts (with back-off) go on while sim time stands still
            self._wake.set()

    def _work(self) -> None:
        while not self._stop:
            self._wake.wait(0.5)
            self._wake.clear()
            if self._stop or not self.context.ok():
                break
            try:
                if self._cycle_due:
                    self._cycle_due = self._cmd_due = False
                    self._run_cycle()
                elif self._cmd_due:
                    self._cmd_due = False
                    self.bridge.push(self._now(), time.monotonic())
            except Exception as exc:  # a bug must not silently kill the robot's link: say it, go on
                if self.context.ok():
                    self.get_logger().error(f"serial worker: {type(exc).__name__}: {exc}", throttle_duration_sec=2.0)

    def _run_cycle(self) -> None:
        now = self.get_clock().now()
        if self.bridge.cycle(now.nanoseconds * 1e-9, time.monotonic()):
            o = self.bridge.odom
            m = self.odom
            m.header.stamp = now.to_msg()
            p = m.pose.pose
            p.position.x, p.position.y = float(o.pose[0, 0]), float(o.pose[0, 1])
            q = yaw_to_quaternion(o.pose[:, 2])[0]
            p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w = (float(v) for v in q)
            m.twist.twist.linear.x, m.twist.twist.angular.z = float(o.twist[0]), float(o.twist[1])
            if self.context.ok():
                self.pub_odom.publish(m)

    def _publish_diagnostics(self) -> None:
        s = self.bridge.stats
        t, n = time.monotonic(), s.exchanges
        self.diag_hist.append((t, n))  # the rate over the last 5 s: one second's count jumps 9 <-> 11
        t0, n0 = self.diag_hist[0]
        self.rate_seen = (n - n0) / (t - t0) if t > t0 else 0.0
        st = DiagnosticStatus()
        st.name = f"epuck_{self.bridge.cfg.robot_id}: serial bridge"
        st.hardware_id = self.bridge.cfg.port
        if not s.connected:
            st.level, st.message = DiagnosticStatus.ERROR, f"not connected: {s.last_error or 'connecting'}"
        elif self.bridge.stopped_by_watchdog:
            st.level, st.message = DiagnosticStatus.WARN, "connected; stopped by the watchdog (no cmd_vel)"
        else:
            st.level, st.message = DiagnosticStatus.OK, "connected"

        def ms(v: float) -> str:
            return "nan" if not math.isfinite(v) else f"{1e3 * v:.2f}"

        values = {
            "connected": str(s.connected).lower(), "port": self.bridge.cfg.port, "mode": self.bridge.cfg.mode,
            "firmware": s.version, "rtt_last_ms": ms(s.rtt_last), "rtt_mean_ms": ms(s.rtt_mean),
            "rtt_max_ms": ms(s.rtt_max), "exchange_rate_hz": f"{self.rate_seen:.2f}", "exchanges": str(s.exchanges),
            "cycles": str(s.cycles), "timeouts": str(s.timeouts), "bad_replies": str(s.bad_replies),
            "bytes_rejected": str(s.bytes_rejected), "implausible_readings": str(s.implausible),
            "reconnects": str(s.reconnects), "link_losses": str(s.link_losses),
            "open_failures": str(s.open_failures), "nonfinite_cmds": str(s.nonfinite_cmds),
            "watchdog_stops": str(s.watchdog_stops), "commands_sent_at_once": str(s.pushes),
            "wheels": f"{self.bridge.wheels[0]},{self.bridge.wheels[1]}",
            "last_error": s.last_error,
        }
        st.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [st]
        self.pub_diag.publish(msg)

    def destroy_node(self) -> None:
        self._stop = True
        self._wake.set()
        self.worker.join(timeout=5.0)
        self.bridge.close()  # stop the robot if it can be reached
        self.cycle.destroy()
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    spin_node(BridgeNode, args)


if __name__ == "__main__":
    main()
