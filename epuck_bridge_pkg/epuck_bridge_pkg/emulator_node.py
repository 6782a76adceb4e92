"""``epuck_emulator``: the simulator's e-pucks behind the real robots' serial protocol.

The simulator node (``swarm_sim_pkg.simulator_node``: scenario, seeded initial poses and
calibration errors, step quantization, 16-bit counters, slip, arena, contacts, ``/clock``,
``/sim/ground_truth``, lock step) with one change: a robot is not driven by ``cmd_vel`` and
does not publish ``odom``. Each robot ``k`` is an e-puck1 speaking the advanced sercom on its
own pseudo-terminal, reachable as ``<pty_dir>/epuck_<k>`` (a symbolic link to the slave
device); a ``bridge_node`` per robot talks to it exactly as it would to ``/dev/rfcommN``. The
wheel speeds set over the link are the motors' commands (held, like the firmware, until the
next one: there is no command timeout), and the step counters read over the link are the
model's. So the odometry the bridge computes drifts as a real robot's does.

Lock step (``lockstep: true``): besides every agent's control cycle, the emulator waits for
every connected bridge to have read its robot's counters within the last control period of
sim time, so a bridge's command takes effect at the same sim time however fast the machine
is. A bridge that has not read for ``lockstep_timeout`` wall seconds (killed, link down) is
not waited for until it reads again.

Faults (on ``/sim/command``, swarm_msgs/SimCommand, and from a scenario's ``fault`` events):

- ``link_drop``, ``x`` = T (sim s): robot ``robot_id``'s device disappears for T seconds; it
  comes back as a new pseudo-terminal under the same link. The robot keeps its last speed
  meanwhile (the firmware has no watchdog).
- ``link_delay``, ``x`` = d (wall s), ``y`` = T (sim s, 0: until changed): every reply is held d.
- ``link_corrupt``, ``x`` = n bytes, ``y`` = T (sim s, 0: until changed): n random bytes are
  glued in front of every reply.

``off`` also silences the robot's link (a switched-off robot does not answer); ``on`` and
``add`` work as in the simulator (``add`` opens a new port).
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from rcl_interfaces.msg import ParameterDescriptor

from epuck_bridge_pkg.emulator import PtyPort, PtyServer, SercomDevice, proximity_readings
from swarm_common.node_util import float_param, spin_node
from swarm_msgs.msg import SimCommand
from swarm_sim_pkg.core.epuck import EpuckModel, EpuckState
from swarm_sim_pkg.simulator_node import SimulatorNode

__all__ = ["FAULTS", "EmulatorNode", "main"]

FAULTS = ("link_drop", "link_delay", "link_corrupt")
_NS = 1_000_000_000

class _Robot:
    """The ``emulator.Robot`` of robot ``k``: the node's arrays, under the node's lock."""

    def __init__(self, node: EmulatorNode, k: int) -> None:
        self.node, self.k = node, k

    def set_speeds(self, left: int, right: int) -> None:
        n = self.node
        with n.lock:
            i = n.index[self.k]
            if n.active[i]:
                n.wheels[i] = (left, right)

    def speeds(self) -> tuple[int, int]:
        w = self.node.wheels[self.node.index[self.k]]
        return int(w[0]), int(w[1])

    def counters(self) -> tuple[int, int]:
        st = self.node.state
        assert isinstance(st, EpuckState)
        c = st.counters[self.node.index[self.k]]
        return int(c[0]), int(c[1])

    def set_counters(self, left: int, right: int) -> None:
        n = self.node
        with n.lock:
            st = n.state
            assert isinstance(st, EpuckState)
            c = st.counters.copy()
            c[n.index[self.k]] = (left, right)
            n.state = replace(st, counters=c)

    def proximity(self) -> tuple[int, ...]:
        return self.node.proximity(self.k)

    def polled(self) -> None:
        n = self.node
        n.serial_ns[self.k] = n.clock_ns
        n.serial_wall[self.k] = time.monotonic()


class EmulatorNode(SimulatorNode):
    """The simulator with one sercom pseudo-terminal per robot instead of cmd_vel / odom."""

    counts_cmd_vel = False  # the bridges take the agents' cmd_vel; the serial reads are waited for instead

    def __init__(self, **kwargs: Any) -> None:
        self.server: PtyServer | None = None
        self.ports: dict[int, PtyPort] = {}
        self.lock = threading.Lock()
        self.serial_ns: dict[int, int] = {}
        self.serial_wall: dict[int, float] = {}
        self.fault_ends: list[tuple[int, int, str]] = []  # (sim ns, robot, fault) to undo then
        super().__init__(**kwargs)
        if self.sc.robot_model != "epuck":
            raise ValueError(f"{self.sc.path}: robot_model: the emulator emulates e-pucks, got "
                             f"{self.sc.robot_model!r}")
        self.get_logger().info(f"serving {len(self.ports)} e-pucks on pseudo-terminals in {self.pty_dir}")

    def _start_server(self) -> None:
        d = self.declare_parameter
        d("pty_dir", "", ParameterDescriptor(
            description="directory for the links <pty_dir>/epuck_<k> to the robots' pseudo-terminals (required)",
            read_only=True))
        d("banner_delay", 0.05, float_param("the welcome banner follows an open of the port after this (wall s)",
                                            0.0, 10.0, True))
        path = str(self.get_parameter("pty_dir").value)
        if not path:
            raise ValueError("parameter pty_dir: expected a directory for the robots' serial links, got ''")
        self.pty_dir = Path(path)
        self.pty_dir.mkdir(parents=True, exist_ok=True)
        self.banner_delay = float(self.get_parameter("banner_delay").value)
        self.wheels = np.zeros((0, 2), dtype=np.int64)
        self.server = PtyServer().start()

    # -- robots (called by SimulatorNode for every robot, also added ones) -----------------------
    def _make_robot_io(self, k: int) -> None:
        if self.server is None:
            self._start_server()
        assert self.server is not None
        if self.wheels.shape[0] <= self.index[k]:
            self.wheels = np.vstack([self.wheels, np.zeros((self.index[k] + 1 - self.wheels.shape[0], 2),
                                                           dtype=np.int64)])
        port = PtyPort(self.pty_dir / f"epuck_{k}", SercomDevice(
            _Robot(self, k), hw_version=f"HW version: e-puck emulated by swarm_stack, robot {k}"),
            banner_delay=self.banner_delay, rng=np.random.default_rng(self.seed * 1000 + k))
        self.ports[k] = port
        done = threading.Event()
        self.server.add(k, port)
        self.server.call(done.set)
        done.wait(5.0)

    def _commands(self, t_ns: int) -> np.ndarray:
        """The wheel speeds set over each link, as twists for the model (held: no timeout)."""
        assert isinstance(self.model, EpuckModel)
        cmd = self.model.step_rates_to_twist(self.wheels.astype(float))
        cmd[~self.active] = 0.0
        return cmd

    def _step(self) -> None:
        if self.server is not None and self.server.error is not None:
            raise RuntimeError(f"the serial server thread failed: {self.server.error!r}")
        with self.lock:
            super()._step()
        now = self.k * self.step_ns
        while self.fault_ends and self.fault_ends[0][0] <= now:
            _, k, fault = self.fault_ends.pop(0)
            self._undo(k, fault)

    def _publish_odom(self, stamp: Any) -> None:
        """No odometry here: the bridges compute it from the counters they read."""

    def _lagging(self) -> list[int]:
        late = super()._lagging()
        if self.clock_ns < self.lock_ns:
            return late
        due = self.clock_ns - self.lock_ns
        wall = time.monotonic()
        give_up = self.lock_timeout_ns / _NS
        for i, k in enumerate(self.ids):
            port = self.ports.get(k)
            if k in late or not self.active[i] or port is None or not port.up or not port.client:
                continue
            if wall - self.serial_wall.get(k, -math.inf) > give_up:
                continue  # its bridge stopped reading (killed, reconnecting): not waited for
            if self.serial_ns.get(k, -1) <= due:
                late.append(k)
        return late

    # -- commands and faults -------------------------------------------------------------------
    def _on_command(self, msg: SimCommand) -> None:
        k, action = int(msg.robot_id), str(msg.action)
        if action not in FAULTS:
            super()._on_command(msg)
            if action in ("off", "on") and k in self.ports and self.server is not None:
                port = self.ports[k]
                muted = action == "off"
                self.server.call(lambda: setattr(port, "muted", muted))
                with self.lock:
                    self.wheels[self.index[k]] = 0
            return
        if k not in self.ports or self.server is None:
            self.get_logger().error(f"sim/command {action} ignored: no robot {k}")
            return
        port = self.ports[k]
        x, y = float(msg.x), float(msg.y)
        if not (math.isfinite(x) and math.isfinite(y)) or x < 0 or y < 0:
            self.get_logger().error(f"sim/command {action} ignored: x and y must be finite and >= 0, got {x}, {y}")
            return
        now = self.k * self.step_ns
        if action == "link_drop":
            self.server.call(port.drop)
            self._schedule(now + round(x * _NS), k, action)
            self.get_logger().warning(f"fault: epuck_{k} link dropped for {x:g} s")
        elif action == "link_delay":
            self.server.call(lambda: setattr(port, "delay", x))
            if y > 0:
                self._schedule(now + round(y * _NS), k, action)
            self.get_logger().warning(f"fault: epuck_{k} replies delayed by {x * 1e3:g} ms"
                                      + (f" for {y:g} s" if y > 0 else ""))
        else:
            nbytes = round(x)
            self.server.call(lambda: setattr(port, "corrupt", nbytes))
            if y > 0:
                self._schedule(now + round(y * _NS), k, action)
            self.get_logger().warning(f"fault: epuck_{k} replies get {nbytes} garbage bytes in front"
                                      + (f" for {y:g} s" if y > 0 else ""))

    def _schedule(self, t_ns: int, k: int, fault: str) -> None:
        self.fault_ends = sorted([*self.fault_ends, (t_ns, k, fault)])

    def _undo(self, k: int, fault: str) -> None:
        assert self.server is not None
        port = self.ports[k]
        if fault == "link_drop":
            self.server.call(port.restore)
            self.get_logger().info(f"fault over: epuck_{k} link back (a new pseudo-terminal)")
        elif fault == "link_delay":
            self.server.call(lambda: setattr(port, "delay", 0.0))
            self.get_logger().info(f"fault over: epuck_{k} replies no longer delayed")
        else:
            self.server.call(lambda: setattr(port, "corrupt", 0))
            self.get_logger().info(f"fault over: epuck_{k} replies clean again")

    # -- proximity sensors ---------------------------------------------------------------------
    def proximity(self, k: int) -> tuple[int, ...]:
        """Robot ``k``'s eight IR readings (``emulator.proximity_readings``)."""
        st = self.state
        assert isinstance(st, EpuckState)
        i = self.index[k]
        a = self.arena
        return proximity_readings(st.pose[i], np.delete(st.pose[:, :2], i, axis=0), a.robot_radius,
                                  (a.center[0], a.center[1], a.width, a.height))

    def destroy_node(self) -> None:
        if self.server is not None:
            self.server.stop()
            self.server = None
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    spin_node(EmulatorNode, args)


if __name__ == "__main__":
    main()
