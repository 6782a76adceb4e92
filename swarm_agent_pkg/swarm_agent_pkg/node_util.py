"""Small ROS-side helpers shared by every node of the stack (message plumbing only)."""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Sequence
from typing import Any

import rclpy
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor

__all__ = ["EXECUTORS", "float_param", "make_executor", "spin_node", "spin_nodes", "yaw_of"]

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


def yaw_of(q: Any) -> float:
    """Yaw of a geometry_msgs/Quaternion (rad)."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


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

    init, make every node, spin until Ctrl-C / shutdown, destroy them, shut down. An rclpy
    call that races with Ctrl-C shutting the context down counts as a clean stop, whichever
    comes first: a take that fails while the signal handler is still shutting the context
    down (seen at the end of a run: "Unable to convert call argument '0'") as well.
    """
    rclpy.init(args=args)
    nodes: list[Any] = []
    try:
        executor = make_executor()
        for factory in factories:
            nodes.append(factory())
            executor.add_node(nodes[-1])
        while rclpy.ok():  # not executor.spin(): the Jazzy EventsExecutor's spin() ignores shutdown
            executor.spin_once(timeout_sec=0.5)  # and busy-waits on sim time (measured: a core)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if _context_stays_up():
            raise
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()


def spin_node(factory: Callable[[], Any], args: list[str] | None = None) -> None:
    """The ``main()`` of a node: :func:`spin_nodes` with one node."""
    spin_nodes([factory], args)
