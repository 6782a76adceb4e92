"""Small ROS-side helpers shared by every node of the stack (message plumbing only)."""

from __future__ import annotations

import math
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


def spin_node(factory: Callable[[], Any], args: list[str] | None = None) -> None:
    """The ``main()`` of a node: init, spin until Ctrl-C / shutdown, destroy, shut down.

    An rclpy call that races with Ctrl-C shutting the context down counts as a clean stop.
    """
    rclpy.init(args=args)
    node = None
    try:
        node = factory()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if rclpy.ok():
            raise
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
