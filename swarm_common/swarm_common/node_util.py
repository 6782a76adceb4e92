"""Small ROS-side helpers shared by every node of the stack (message plumbing only)."""

from __future__ import annotations

import math
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

import rclpy
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

__all__ = ["EXECUTORS", "ClockCycle", "float_param", "make_executor", "spin_node", "spin_nodes", "stamp_ns", "yaw_of"]

EXECUTORS = ("events", "single")
"""``events``: rclpy's EventsExecutor (C++ event queue; experimental in Jazzy, handles sim-time
timers); ``single``: the SingleThreadedExecutor. The environment variable ``SWARM_EXECUTOR``
picks one for every node of the stack (default ``events``)."""


def float_param(desc: str, lo: float, hi: float, read_only: bool = False) -> ParameterDescriptor:
    """Descriptor of a float parameter with a description and an allowed range."""
    return ParameterDescriptor(
        description=desc, read_only=read_only,
        floating_point_range=[FloatingPointRange(from_value=lo, to_value=hi)],
    )


def stamp_ns(stamp: Any) -> int:
    """A ``builtin_interfaces/Time`` (a header's stamp) in integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def yaw_of(q: Any) -> float:
    """Yaw of a geometry_msgs/Quaternion (rad)."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


class ClockCycle:
    """Calls ``callback()`` every ``period`` seconds of a node's clock, from ``period`` on.

    On sim time (``use_sim_time``) it is driven by the clock itself: a post-jump callback of
    the node's clock runs the cycle that falls due when /clock advances (one cycle however far
    the clock jumped, as a late timer fires once; the simulator's lock step waits for exactly
    these cycles). Deterministic under any executor: a sim-time timer on the Jazzy
    EventsExecutor, with several nodes in one process, now and then fired with the clock still
    at the previous cycle and then missed the cycle due, which stalled the lock step. On wall
    time (real robots) it is an ordinary timer.
    """

    def __init__(self, node: Any, period: float, callback: Callable[[], None]) -> None:
        from rclpy.clock import JumpThreshold
        from rclpy.duration import Duration

        self.node, self.callback = node, callback
        self.period_ns = round(period * 1e9)
        self.next_ns = self.period_ns  # the first cycle at t = one period, like a timer made at t = 0
        self._jump_handle = None
        self._timer = None
        if bool(node.get_parameter("use_sim_time").value):
            self._jump_handle = node.get_clock().create_jump_callback(
                JumpThreshold(min_forward=Duration(nanoseconds=1), min_backward=None, on_clock_change=False),
                post_callback=self._on_clock_advance)
        else:
            self._timer = node.create_timer(period, callback)

    def _on_clock_advance(self, _jump: object) -> None:
        now = self.node.get_clock().now().nanoseconds
        if now < self.next_ns or not self.node.context.ok():  # not ok: Ctrl-C is shutting down
            return
        self.next_ns = (now // self.period_ns + 1) * self.period_ns
        self.callback()

    def destroy(self) -> None:
        """Stop calling (the jump callback is unregistered)."""
        if self._jump_handle is not None:
            self._jump_handle.unregister()
            self._jump_handle = None
        if self._timer is not None:
            self.node.destroy_timer(self._timer)
            self._timer = None


def _context_stays_up(grace: float = 1.0) -> bool:
    """True when the rclpy context is still up ``grace`` seconds (wall time) from now."""
    deadline = time.monotonic() + grace
    while rclpy.ok():
        if time.monotonic() >= deadline:
            return True
        time.sleep(0.02)
    return False


def make_executor(kind: str | None = None) -> Executor:
    """The executor ``kind`` names (default: ``$SWARM_EXECUTOR``, else ``events``).

    ``events`` falls back to the SingleThreadedExecutor where rclpy has no EventsExecutor.
    Measured here (issue 9): the SingleThreadedExecutor rebuilds its wait set on every spin,
    which cost the simulator half its CPU with 17 subscriptions; the EventsExecutor does not.
    """
    kind = kind or os.environ.get("SWARM_EXECUTOR", "events")
    if kind not in EXECUTORS:
        raise ValueError(f"SWARM_EXECUTOR: expected one of {', '.join(EXECUTORS)}, got {kind!r}")
    if kind == "events":
        try:
            from rclpy.experimental import EventsExecutor
        except ImportError:  # older rclpy
            return SingleThreadedExecutor()
        return EventsExecutor()
    return SingleThreadedExecutor()


def spin_nodes(factories: Sequence[Callable[[], Any]], args: list[str] | None = None) -> None:
    """The ``main()`` of a process hosting one or more nodes on one executor (composition).

    init, make every node, spin until SIGINT / SIGTERM or shutdown, destroy the nodes (with
    the context still up, so a node can still say goodbye: the serial bridge stops its robot),
    shut down. The signals only ask the loop to stop: rclpy's own handlers would shut the
    context down under a running callback, and Python's would raise KeyboardInterrupt inside
    one (seen: the EventsExecutor logged it and the process hung until killed). An rclpy call
    that races with an external shutdown counts as a clean stop.
    """
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    previous = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    nodes: list[Any] = []
    try:
        executor = make_executor()
        for factory in factories:
            try:
                nodes.append(factory())
            except ValueError as exc:  # a parameter or file the node refuses: one line, exit code 2
                name = getattr(factory, "__name__", "node")
                print(f"[{name}] error: {'; '.join(p.strip() for p in str(exc).splitlines() if p.strip())}",
                      file=sys.stderr, flush=True)
                raise SystemExit(2) from None
            executor.add_node(nodes[-1])
        while not stop.is_set() and rclpy.ok():  # not executor.spin(): the Jazzy EventsExecutor's
            executor.spin_once(timeout_sec=0.25)  # spin() ignores shutdown and busy-waits on sim time
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if _context_stays_up():
            raise
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
        for s, handler in previous.items():
            signal.signal(s, handler)


def spin_node(factory: Callable[[], Any], args: list[str] | None = None) -> None:
    """The ``main()`` of a node: :func:`spin_nodes` with one node."""
    spin_nodes([factory], args)
