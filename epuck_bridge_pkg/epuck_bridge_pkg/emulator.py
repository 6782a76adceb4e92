"""An e-puck1 on a pseudo-terminal: the advanced-sercom server side, ROS-free.

- ``SercomDevice`` turns request bytes into reply bytes for one robot (the subset of
  ``shared/EPUCK.md``: ASCII ``D E Q P N S V L``, binary set/get speed, set/get counters,
  get proximity), calling a ``Robot`` for the physics. Requests may arrive in any pieces; a
  binary request is executed once its 0x00 terminator is in, its replies go out together.
  ASCII arguments that do not parse get ``z,Command not found`` (what the firmware does with
  them is not specified; do not rely on it).
- ``PtyPort`` serves one device on a pseudo-terminal whose slave is reachable under a stable
  symbolic link (``<dir>/epuck_<k>``). It notices a client opening the port and sends the
  welcome banner ``banner_delay`` later (the real robot's banner can arrive shortly after any
  open). Faults: ``drop()`` / ``restore()`` (the device disappears; the restored link is a new
  pseudo-terminal, as a Bluetooth device can come back as a new one), ``delay`` (seconds added
  before every reply), ``corrupt`` (that many random bytes glued in front of every reply).
- ``PtyServer`` runs the ports in one thread (``select`` on the pseudo-terminal masters); other
  threads change ports only through ``call`` (queued, executed in the server thread).
- ``proximity_readings`` is the coarse IR model the emulator answers ``N`` with.
- ``WallClockRobot`` moves one e-puck model (``swarm_sim_pkg.core.epuck``) on the wall clock,
  for a server without a simulator (tests, benchmarks).
"""

from __future__ import annotations

import contextlib
import errno
import os
import queue
import select
import struct
import threading
import time
import tty
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Protocol

import numpy as np

from epuck_bridge_pkg import sercom
from epuck_bridge_pkg.sercom import (
    BINARY_ARGS,
    GET_COUNTERS,
    GET_PROXIMITY,
    GET_SPEEDS,
    SET_COUNTERS,
    SET_SPEED,
)
from swarm_sim_pkg.core.epuck import EpuckModel, EpuckState

__all__ = ["IR_ANGLES", "PtyPort", "PtyServer", "Robot", "SercomDevice", "WallClockRobot", "proximity_readings"]

IR_ANGLES = np.radians([-17.0, -49.0, -90.0, -150.0, 150.0, 90.0, 49.0, 17.0])
"""e-puck proximity sensor directions (rad, robot frame; IR0 front right ... IR7 front left)."""
IR_RANGE = 0.06  # m beyond the body: the sensors see nothing further away
IR_AMBIENT = 40
IR_PEAK = 3700
IR_LENGTH = 0.008  # m: the reflected light falls off about this fast with the gap
IR_CONE = np.radians(25.0)  # half-angle of a sensor's field of view


def proximity_readings(pose: object, others: object, radius: float,
                       arena: tuple[float, float, float, float]) -> tuple[int, ...]:
    """Eight IR readings of a robot at ``pose`` (x, y, theta): ambient (40) plus a reflection of
    3700 exp(-gap / 8 mm) from the nearest wall along each sensor's axis or robot disc within
    its 25-degree cone, up to 6 cm away (a coarse model of the e-puck's sensors, no noise:
    about 300 at 2 cm).

    Args:
        pose: the robot's pose (m, m, rad).
        others: ``(M, 2)`` centres of the other robots (m).
        radius: body radius of every robot (m); the sensors sit on the body's edge.
        arena: ``(centre x, centre y, width, height)`` of the walled arena (m).
    """
    p = np.asarray(pose, dtype=float).reshape(3)
    q_all = np.asarray(others, dtype=float).reshape(-1, 2)
    ang = p[2] + IR_ANGLES
    d = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    start = p[:2] + radius * d
    gap = np.full(8, np.inf)
    cx, cy, width, height = arena
    for axis, centre, half in ((0, cx, width / 2), (1, cy, height / 2)):
        for sign in (1.0, -1.0):
            comp = d[:, axis] * sign  # > 0: the axis heads for this wall
            with np.errstate(divide="ignore", invalid="ignore"):
                t = np.where(comp > 1e-9, sign * (centre + sign * half - start[:, axis]) / comp, np.inf)
            gap = np.minimum(gap, np.maximum(t, 0.0))
    for q in q_all:  # another robot is seen when its disc overlaps a sensor's cone
        rel = q - start  # (8, 2): from each sensor to the other robot's centre
        dist = np.hypot(rel[:, 0], rel[:, 1])
        cos = np.sum(rel * d, axis=1) / np.maximum(dist, 1e-12)
        off_axis = np.arccos(np.clip(cos, -1.0, 1.0))
        reach = IR_CONE + np.arcsin(np.clip(radius / np.maximum(dist, 1e-12), 0.0, 1.0))
        gap = np.where(off_axis <= reach, np.minimum(gap, np.maximum(dist - radius, 0.0)), gap)
    val = np.where(gap < IR_RANGE, IR_PEAK * np.exp(-gap / IR_LENGTH), 0.0) + IR_AMBIENT
    return tuple(int(v) for v in np.round(val))


class Robot(Protocol):
    """What the protocol needs from one robot's physics."""

    def set_speeds(self, left: int, right: int) -> None: ...
    def speeds(self) -> tuple[int, int]: ...
    def counters(self) -> tuple[int, int]: ...
    def set_counters(self, left: int, right: int) -> None: ...
    def proximity(self) -> tuple[int, ...]: ...
    def polled(self) -> None:
        """Called when the counters were read (the emulator's lock step counts exchanges)."""


class SercomDevice:
    """One robot's protocol state: ``feed(bytes)`` -> reply bytes."""

    def __init__(self, robot: Robot, *, hw_version: str = "HW version: e-puck (emulated)") -> None:
        self.robot = robot
        self.hw_version = hw_version
        self.buf = bytearray()
        self.leds = [0] * 8

    def feed(self, data: bytes) -> bytes:
        """Take request bytes; return the replies of every request they complete."""
        self.buf += data
        out = bytearray()
        while self.buf:
            b = self.buf[0]
            if b in (0x00, 0x0A, 0x0D):  # stray terminators / ASCII line ends are skipped
                del self.buf[0]
                continue
            if b >= 0x80:
                end = self._binary_end()
                if end is None:
                    break
                out += self._binary(bytes(self.buf[:end]))
                del self.buf[: end + 1]
            else:
                cut = [i for i in (self.buf.find(b"\r"), self.buf.find(b"\n")) if i >= 0]
                if not cut:
                    if len(self.buf) > 256:  # a line that never ends: dropped
                        self.buf.clear()
                    break
                i = min(cut)
                line = bytes(self.buf[:i])
                del self.buf[: i + 1]
                out += self._ascii(line)
        return bytes(out)

    # -- binary -------------------------------------------------------------------------------
    def _binary_end(self) -> int | None:
        """Index of the 0x00 that ends the binary request at the buffer's start (None: incomplete)."""
        pos = 0
        while pos < len(self.buf):
            c = self.buf[pos]
            if c == 0:
                return pos
            pos += 1 + 2 * BINARY_ARGS.get(c, 0)  # unknown bytes carry no arguments and are ignored
        return None

    def _binary(self, req: bytes) -> bytes:
        out = bytearray()
        pos = 0
        polled = False
        while pos < len(req):
            c = req[pos]
            n = BINARY_ARGS.get(c)
            if n is None:  # unknown commands are ignored, as the firmware does
                pos += 1
                continue
            args = struct.unpack_from(f"<{n}h", req, pos + 1) if n else ()
            pos += 1 + 2 * n
            if c == SET_SPEED:
                self.robot.set_speeds(sercom.clamp_speed(args[0]), sercom.clamp_speed(args[1]))
            elif c == SET_COUNTERS:
                self.robot.set_counters(args[0], args[1])
            elif c == GET_COUNTERS:
                out += struct.pack("<hh", *self.robot.counters())
                polled = True
            elif c == GET_SPEEDS:
                out += struct.pack("<hh", *self.robot.speeds())
            elif c == GET_PROXIMITY:
                out += struct.pack("<8h", *self.robot.proximity())
        if polled:
            self.robot.polled()
        return bytes(out)

    # -- ASCII --------------------------------------------------------------------------------
    def _ascii(self, line: bytes) -> bytes:
        text = line.decode("ascii", "replace")
        letter, fields = text[0].upper(), text.split(",")[1:]

        def ints(n: int) -> tuple[int, ...] | None:
            try:
                vals = tuple(int(f) for f in fields)
            except ValueError:
                return None
            return vals if len(vals) == n and all(-32768 <= v <= 32767 for v in vals) else None

        reply: str
        if letter == "D" and (a := ints(2)) is not None:
            self.robot.set_speeds(sercom.clamp_speed(a[0]), sercom.clamp_speed(a[1]))
            reply = "d"
        elif letter == "E" and not fields:
            reply = "e,{},{}".format(*self.robot.speeds())
        elif letter == "Q" and not fields:
            reply = "q,{},{}".format(*self.robot.counters())
            self.robot.polled()
        elif letter == "P" and (a := ints(2)) is not None:
            self.robot.set_counters(a[0], a[1])
            reply = "p"
        elif letter == "N" and not fields:
            reply = "n," + ",".join(str(v) for v in self.robot.proximity())
        elif letter == "S" and not fields:
            self.robot.set_speeds(0, 0)
            self.leds = [0] * 8
            reply = "s"
        elif letter == "V":
            reply = f"{sercom.VERSION_REPLY}\r\n{self.hw_version}"
        elif letter == "L" and (a := ints(2)) is not None:
            idx = range(8) if not 0 <= a[0] <= 7 else [a[0]]
            for i in idx:
                self.leds[i] = (1 - self.leds[i]) if a[1] == 2 else int(a[1] == 1)
            reply = "l"
        else:
            reply = "z,Command not found"
        return (reply + "\r\n").encode("ascii")


class PtyPort:
    """One device on a pseudo-terminal, reachable as ``link`` (a symbolic link to the slave)."""

    def __init__(self, link: Path, device: SercomDevice, *, banner_delay: float = 0.05,
                 rng: np.random.Generator | None = None) -> None:
        self.link = Path(link)
        self.device = device
        self.banner_delay = banner_delay
        self.rng = rng or np.random.default_rng()
        self.master: int | None = None
        self.client = False  # a client has the slave open
        self.pending: list[tuple[float, bytes]] = []  # (wall time due, bytes) replies to write
        self.delay = 0.0
        self.corrupt = 0
        self.corrupted_bytes = 0
        self.opens = 0
        self.up = False
        self.muted = False  # a switched-off robot: requests are read and never answered

    def open(self) -> None:
        """Create a new pseudo-terminal and point the link at it."""
        master, slave = os.openpty()
        tty.setraw(slave)
        path = os.ttyname(slave)
        os.close(slave)  # the client opens its own; with no client, reads on the master fail (EIO)
        os.set_blocking(master, False)
        self.master, self.client, self.pending, self.up = master, False, [], True
        self.device.buf.clear()
        tmp = self.link.with_name(self.link.name + ".tmp")
        tmp.unlink(missing_ok=True)
        tmp.symlink_to(path)
        os.replace(tmp, self.link)

    def drop(self) -> None:
        """The device disappears: the pseudo-terminal is closed, the link removed."""
        if self.master is not None:
            os.close(self.master)
        self.master, self.client, self.pending, self.up = None, False, [], False
        self.link.unlink(missing_ok=True)

    restore = open

    def poll(self, now: float) -> None:
        """Read what the client sent (answering it), notice a client opening or closing."""
        if self.master is None:
            return
        try:
            data = os.read(self.master, 4096)
        except BlockingIOError:
            data = b""
        except OSError as exc:
            if exc.errno != errno.EIO:
                raise
            self.client = False  # no client has the slave open
            self.device.buf.clear()
            return
        if not self.client:
            self.client = True
            self.opens += 1
            self.pending.append((now + self.banner_delay, sercom.BANNER))
        if data and not self.muted:
            reply = self.device.feed(data)
            if reply:
                if self.corrupt:
                    junk = self.rng.integers(0, 256, self.corrupt, dtype=np.uint8).tobytes()
                    reply = junk + reply
                    self.corrupted_bytes += len(junk)
                self.pending.append((now + self.delay, reply))

    def flush(self, now: float) -> None:
        """Write the replies that are due."""
        if self.master is None or not self.pending:
            return
        due = [p for p in self.pending if p[0] <= now]
        self.pending = [p for p in self.pending if p[0] > now]
        for _, data in due:
            try:
                os.write(self.master, data)
            except OSError:  # the client went away in the meantime
                return

    def next_due(self) -> float | None:
        return min((p[0] for p in self.pending), default=None)


class PtyServer:
    """Serves ports in a background thread (started by ``start``, stopped by ``stop``)."""

    def __init__(self) -> None:
        self.ports: dict[int, PtyPort] = {}
        self.calls: queue.Queue[Callable[[], None]] = queue.Queue()
        self._wake_r, self._wake_w = os.pipe()
        os.set_blocking(self._wake_r, False)
        self._stop = False
        self.thread = threading.Thread(target=self._run, name="sercom-pty", daemon=True)
        self.error: BaseException | None = None

    def add(self, key: int, port: PtyPort) -> None:
        """Open and serve a port (from any thread)."""
        def do() -> None:
            port.open()
            self.ports[key] = port
        self.call(do)

    def call(self, fn: Callable[[], None]) -> None:
        """Run ``fn`` in the server thread (port changes: drop, restore, faults)."""
        self.calls.put(fn)
        os.write(self._wake_w, b"x")

    def start(self) -> PtyServer:
        self.thread.start()
        return self

    def stop(self) -> None:
        self._stop = True
        os.write(self._wake_w, b"x")
        self.thread.join(timeout=2.0)
        for p in self.ports.values():
            p.drop()
        os.close(self._wake_r)
        os.close(self._wake_w)

    def _run(self) -> None:
        try:
            while not self._stop:
                while True:
                    try:
                        self.calls.get_nowait()()
                    except queue.Empty:
                        break
                ports = list(self.ports.values())
                now = time.monotonic()
                timeout = 0.1
                if any(p.up and not p.client for p in ports):
                    timeout = 0.02  # ports without a client are polled (their masters read EIO)
                due = [d for p in ports if (d := p.next_due()) is not None]
                if due:
                    timeout = max(0.0, min(timeout, min(due) - now))
                fds = [p.master for p in ports if p.client and p.master is not None]
                readable, _, _ = select.select([self._wake_r, *fds], [], [], timeout)
                if self._wake_r in readable:
                    with contextlib.suppress(BlockingIOError):
                        os.read(self._wake_r, 4096)
                now = time.monotonic()
                for p in ports:
                    if not p.client or p.master in readable:
                        p.poll(now)
                    p.flush(now)
        except BaseException as exc:  # reported by the owner; a dead server must not pass silently
            self.error = exc
            raise


class WallClockRobot:
    """One e-puck model moved on the wall clock (substeps of at most ``max_dt``)."""

    def __init__(self, model: EpuckModel | None = None, pose: tuple[float, float, float] = (0.0, 0.0, 0.0),
                 *, seed: int = 0, max_dt: float = 0.01) -> None:
        self.model = model or EpuckModel(wheel_radius_std=0.0, axle_std=0.0, slip_std=0.0)
        self.rng = np.random.default_rng(seed)
        self.state: EpuckState = self.model.init_state(np.array([pose]), rng=self.rng)
        self.wheels = (0, 0)
        self.max_dt = max_dt
        self.t = time.monotonic()
        self.lock = threading.Lock()
        self.log: list[tuple[float, int, int]] = []  # (wall time, left, right) of every speed change
        self.reads: list[tuple[int, int]] = []  # every counter reading served, in order

    def advance(self) -> None:
        with self.lock:
            now = time.monotonic()
            dt = now - self.t
            self.t = now
            rates = np.array([self.wheels], dtype=float)
            twist = self.model.step_rates_to_twist(rates)
            while dt > 1e-9:
                h = min(dt, self.max_dt)
                self.state = self.model.step(self.state, twist, h, rng=self.rng)
                dt -= h

    def set_speeds(self, left: int, right: int) -> None:
        self.advance()
        if (left, right) != self.wheels:
            self.log.append((time.monotonic(), left, right))
        self.wheels = (left, right)

    def speeds(self) -> tuple[int, int]:
        return self.wheels

    def counters(self) -> tuple[int, int]:
        self.advance()
        c = self.state.counters[0]
        self.reads.append((int(c[0]), int(c[1])))
        return int(c[0]), int(c[1])

    def set_counters(self, left: int, right: int) -> None:
        self.advance()
        self.state = replace(self.state, counters=np.array([[left, right]], dtype=np.int16))

    def proximity(self) -> tuple[int, ...]:
        return (0,) * 8

    def polled(self) -> None:
        """Nothing to do here: ``reads`` records every reading."""
