"""Small ROS-side helpers shared by every node of the stack (message plumbing only)."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import rclpy
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.executors import ExternalShutdownException

__all__ = ["float_param", "spin_node", "yaw_of"]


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


def spin_node(factory: Callable[[], Any], args: list[str] | None = None) -> None:
    """The ``main()`` of a node: init, spin until Ctrl-C / shutdown, destroy, shut down.

    An rclpy call that races with Ctrl-C shutting the context down counts as a clean stop,
    whichever comes first: a take that fails while the signal handler is still shutting the
    context down (seen at the end of a run: "Unable to convert call argument '0'") as well.
    """
    rclpy.init(args=args)
    node = None
    try:
        node = factory()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if _context_stays_up():
            raise
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
