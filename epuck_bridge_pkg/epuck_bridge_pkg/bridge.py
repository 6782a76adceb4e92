"""The per-robot bridge logic, ROS-free: command -> wheel speeds, watchdog, link state, odometry.

``Bridge.cycle(now, wall)`` is called at the bridge's rate (``now``: the node clock, sim or
wall time, in s; ``wall``: a steady wall clock in s). Each call:

1. **Not connected:** once the back-off has passed (wall time), open the port. On success the
   robot is **stopped first**, then its counters are read and taken as the new odometry
   reference, so the pose goes on from where it was: odometry never jumps or resets at a
   reconnect (the motion made while the link was down is not in it; the camera corrects it).
   On failure the error names the port and the next try waits twice as long (``backoff_min``
   .. ``backoff_max``).
2. **Connected:** the wheel speeds are those of the latest command, or 0 once the **watchdog**
   has run out: no ``cmd_vel`` for ``watchdog - 2/rate`` on either clock, so the stop leaves
   within ``watchdog`` of the last command even from a cycle that runs a period late. One
   exchange sets them and reads the counters.
   ``max_timeouts`` read timeouts in a row, or a vanished device, close the link (reported,
   then retried as in 1). A rejected reply (garbage, misaligned) is counted; the last good
   counters stay the reference.

Wheel speeds from ``(v, omega)`` use the simulator's own conversion
(``swarm_sim_pkg.core.epuck.EpuckModel.twist_to_step_rates``: nominal geometry, the pair
scaled down together to ``max_step_rate``), rounded to whole steps/s. Odometry integrates the
counted steps (16-bit wrap undone) on the same exact arc as the simulator's odometry.

The real e-puck1 firmware has **no watchdog of its own**: while the link is down the robot
keeps its last speed. Only this bridge stops it, and only while it can reach it.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from epuck_bridge_pkg.link import MODES, BadReplyError, LinkError, LinkLostError, LinkTimeoutError, SerialLink
from swarm_sim_pkg.core.epuck import EpuckModel, arc_step, unwrap_counter

__all__ = ["Bridge", "BridgeConfig", "BridgeStats", "Odometry"]


_NOMINAL = EpuckModel()  # the mechanics defaults of shared/EPUCK.md, as the simulator has them


@dataclass(frozen=True)
class BridgeConfig:
    """Bridge settings (the node's parameters; SI units)."""

    port: str
    robot_id: int = 0
    mode: str = "binary"
    rate_hz: float = 10.0
    timeout: float = 0.1
    watchdog: float = 0.5
    max_timeouts: int = 3
    backoff_min: float = 0.25
    backoff_max: float = 4.0
    verify_echo: bool = True
    wheel_radius: float = _NOMINAL.wheel_radius
    axle_length: float = _NOMINAL.axle_length
    steps_per_rev: int = _NOMINAL.steps_per_rev
    max_step_rate: float = _NOMINAL.max_step_rate

    def __post_init__(self) -> None:
        if not self.port:
            raise ValueError("port: expected a serial device path (e.g. /dev/rfcomm0), got ''")
        if self.mode not in MODES:
            raise ValueError(f"mode: expected one of {', '.join(MODES)}, got {self.mode!r}")
        for name in ("rate_hz", "timeout", "watchdog", "backoff_min", "backoff_max", "wheel_radius",
                     "axle_length", "max_step_rate"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name}: expected a finite number > 0, got {v!r}")
        if self.watchdog <= 2.0 / self.rate_hz:
            raise ValueError(f"watchdog: expected more than two cycles (2/rate_hz = {2.0 / self.rate_hz:g} s), "
                             f"got {self.watchdog!r}")
        if self.max_step_rate > 1000:
            raise ValueError(f"max_step_rate: the e-puck1 firmware clamps at 1000 steps/s, got {self.max_step_rate!r}")
        if self.max_timeouts < 1:
            raise ValueError(f"max_timeouts: expected >= 1, got {self.max_timeouts!r}")

    @property
    def model(self) -> EpuckModel:
        """The nominal geometry as the simulator's model (no error model)."""
        return EpuckModel(wheel_radius=self.wheel_radius, axle_length=self.axle_length,
                          steps_per_rev=self.steps_per_rev, max_step_rate=self.max_step_rate,
                          wheel_radius_std=0.0, axle_std=0.0, slip_std=0.0)


@dataclass
class BridgeStats:
    """Counters reported on ``diagnostics`` (cumulative since start)."""

    connected: bool = False
    cycles: int = 0
    exchanges: int = 0
    timeouts: int = 0
    bad_replies: int = 0
    bytes_rejected: int = 0
    implausible: int = 0
    reconnects: int = 0
    link_losses: int = 0
    open_failures: int = 0
    nonfinite_cmds: int = 0
    watchdog_stops: int = 0
    pushes: int = 0  # commands sent at once, between two exchanges
    rtt_last: float = math.nan
    rtt_max: float = 0.0
    rtt_sum: float = 0.0
    last_error: str = ""
    version: str = ""

    @property
    def rtt_mean(self) -> float:
        return self.rtt_sum / self.exchanges if self.exchanges else math.nan


class Odometry:
    """Dead reckoning from raw 16-bit step counters, nominal geometry."""

    def __init__(self, model: EpuckModel, pose: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        self.model = model
        self.pose = np.array([pose], dtype=float)
        self.twist = np.zeros(2)  # (v, omega) of the last interval
        self.ref: np.ndarray | None = None  # unwrapped counters of the last accepted reading
        self.t_ref = 0.0
        self.wall_ref = 0.0

    def resync(self, raw: tuple[int, int], t: float, wall: float) -> None:
        """Take ``raw`` as the reference without moving (after a (re)connect)."""
        self.ref = np.array(raw, dtype=np.int64)
        self.t_ref, self.wall_ref = t, wall
        self.twist = np.zeros(2)

    def update(self, raw: tuple[int, int], t: float, wall: float, slack: float) -> bool:
        """Integrate the steps since the reference; False (and nothing changes) if implausible.

        A reading is implausible when a wheel moved more than ``max_step_rate`` allows over
        the time since the reference (the larger of the two clocks) plus ``slack`` seconds.
        """
        if self.ref is None:
            self.resync(raw, t, wall)
            return True
        now = unwrap_counter(self.ref, np.array(raw, dtype=np.int64))
        steps = now - self.ref
        allowed = self.model.max_step_rate * (max(t - self.t_ref, wall - self.wall_ref) + slack) + 10
        if np.any(np.abs(steps) > allowed):
            return False
        d = steps.astype(float) * self.model.step_length
        self.pose = arc_step(self.pose, d[:1], d[1:], self.model.axle_length)
        dt = t - self.t_ref
        if dt > 0:
            self.twist = self.model.step_rates_to_twist((steps / dt)[None, :])[0]
        self.ref, self.t_ref, self.wall_ref = now, t, wall
        return True


class Bridge:
    """One robot: the state machine of the module docstring. ``log(level, text)`` reports."""

    def __init__(self, cfg: BridgeConfig, *, log: Callable[[str, str], None] | None = None,
                 link: SerialLink | None = None) -> None:
        self.cfg = cfg
        self.model = cfg.model
        self.link = link or SerialLink(cfg.port, mode=cfg.mode, timeout=cfg.timeout, verify_echo=cfg.verify_echo)
        self.log = log or (lambda level, text: None)
        self.stats = BridgeStats()
        self.odom = Odometry(self.model)
        self.period = 1.0 / cfg.rate_hz
        self.cmd = (0.0, 0.0)
        self.cmd_t = -math.inf  # node-clock time of the last command
        self.cmd_wall = -math.inf
        self.stopped_by_watchdog = True  # no command yet: the robot is held at 0
        self.next_try = -math.inf  # wall time of the next open attempt
        self.backoff = cfg.backoff_min
        self.consecutive_timeouts = 0
        self.ever_connected = False
        self.wheels = (0, 0)  # the speeds last sent

    # -- commands -----------------------------------------------------------------------------
    def wheel_speeds(self, v: float, omega: float) -> tuple[int, int]:
        """Whole steps/s ``(left, right)`` for a twist, saturated as the simulator saturates."""
        rates = np.round(self.model.twist_to_step_rates(np.array([[v, omega]])))[0]
        return int(rates[0]), int(rates[1])

    def command(self, v: float, omega: float, now: float, wall: float) -> bool:
        """A ``cmd_vel``; non-finite ones are ignored and counted (False)."""
        if not (math.isfinite(v) and math.isfinite(omega)):
            self.stats.nonfinite_cmds += 1
            return False
        self.cmd, self.cmd_t, self.cmd_wall = (float(v), float(omega)), now, wall
        return True

    def _watchdog_expired(self, now: float, wall: float) -> bool:
        limit = self.cfg.watchdog - 2.0 * self.period  # a cycle up to one period late still stops in time
        return (now - self.cmd_t) > limit or (wall - self.cmd_wall) > limit

    # -- cycle --------------------------------------------------------------------------------
    def cycle(self, now: float, wall: float) -> bool:
        """One cycle; True when a new odometry reading was taken."""
        self.stats.cycles += 1
        if not self.link.is_open:
            if wall >= self.next_try:
                self._connect(now, wall)
            return False
        if self._watchdog_expired(now, wall):
            wheels = (0, 0)
            if not self.stopped_by_watchdog:
                self.stopped_by_watchdog = True
                self.stats.watchdog_stops += 1
                self.log("warn", f"watchdog: no cmd_vel for {self.cfg.watchdog:g} s, stopping the robot")
        else:
            self.stopped_by_watchdog = False
            wheels = self.wheel_speeds(*self.cmd)
        try:
            raw, rtt = self.link.exchange(*wheels)
        except LinkTimeoutError as exc:
            self._count(exc)
            self.stats.timeouts += 1
            self.consecutive_timeouts += 1
            if self.consecutive_timeouts >= self.cfg.max_timeouts:
                self._lost(f"{self.consecutive_timeouts} timeouts in a row ({exc})", wall)
            return False
        except BadReplyError as exc:
            self._count(exc)
            self.stats.bad_replies += 1
            self.log("warn", str(exc))
            return False
        except LinkLostError as exc:
            self._count(exc)
            self._lost(str(exc), wall)
            return False
        self._count(None)
        self.wheels = wheels
        self.consecutive_timeouts = 0
        s = self.stats
        s.exchanges += 1
        s.rtt_last, s.rtt_max, s.rtt_sum = rtt, max(s.rtt_max, rtt), s.rtt_sum + rtt
        if not self.odom.update(raw, now, wall, slack=2.0 * self.period):
            s.implausible += 1
            self.log("warn", f"counters {raw} implausible after {self.odom.ref}; reading rejected")
            return False
        return True

    def push(self, now: float, wall: float) -> bool:
        """Send the latest command's wheel speeds at once (no reply read), if connected and they
        changed; the next ``cycle`` reads the counters. True when something was sent."""
        if not self.link.is_open or self._watchdog_expired(now, wall):
            return False
        wheels = self.wheel_speeds(*self.cmd)
        if wheels == self.wheels:
            return False
        try:
            self.link.set_speeds(*wheels)
        except LinkLostError as exc:
            self._count(exc)
            self._lost(str(exc), wall)
            return False
        except LinkError as exc:
            self._count(exc)
            return False
        self.wheels = wheels
        self.stopped_by_watchdog = False
        self.stats.pushes += 1
        return True

    def _count(self, exc: Exception | None) -> None:
        self.stats.bytes_rejected = self.link.bytes_rejected
        if exc is not None:
            self.stats.last_error = str(exc)

    def _connect(self, now: float, wall: float) -> None:
        try:
            self.link.open()
            self.link.set_speeds(0, 0)  # stop first
            self.stats.version = self.link.version(timeout=max(1.0, 4 * self.cfg.timeout))
            raw, _ = self.link.exchange(0, 0)  # re-synchronise the counters
        except LinkError as exc:
            self.link.close()
            self.stats.open_failures += 1
            self.stats.last_error = str(exc)
            first = self.stats.open_failures == 1 or self.backoff < self.cfg.backoff_max
            self.log("error" if first else "debug", f"{exc}; retrying in {self.backoff:.2g} s")
            self.next_try = wall + self.backoff
            self.backoff = min(2.0 * self.backoff, self.cfg.backoff_max)
            return
        self.odom.resync(raw, now, wall)
        self.wheels = (0, 0)
        self.stopped_by_watchdog = True
        self.consecutive_timeouts = 0
        self.backoff = self.cfg.backoff_min
        if self.ever_connected:
            self.stats.reconnects += 1
        self.ever_connected = True
        self.stats.connected = True
        self._count(None)
        self.log("info", f"{self.cfg.port}: connected ({self.cfg.mode}, firmware '{self.stats.version}'), robot "
                         f"stopped, counters {raw} taken as the odometry reference")

    def _lost(self, why: str, wall: float) -> None:
        self.link.close()
        self.stats.connected = False
        self.stats.link_losses += 1
        self.next_try = wall + self.cfg.backoff_min
        self.backoff = self.cfg.backoff_min
        self.log("error", f"link lost: {why}; the robot keeps its last speed until the link is back; reconnecting")

    def close(self) -> None:
        """Stop the robot if it can be reached, then close the port."""
        if self.link.is_open:
            with contextlib.suppress(LinkError):
                self.link.set_speeds(0, 0)
        self.link.close()
        self.stats.connected = False
