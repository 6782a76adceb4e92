"""Named QoS profiles shared by every node of the stack (one place, STYLE.md rule 7)."""

from __future__ import annotations

from rclpy.qos import (
    QoSDurabilityPolicy,
    QoSHistoryPolicy,
    QoSProfile,
    QoSReliabilityPolicy,
    qos_profile_sensor_data,
)

__all__ = ["COMMAND", "LATCHED", "RADIO", "SENSOR"]

#: pose and odometry streams: newest value wins
SENSOR: QoSProfile = qos_profile_sensor_data

#: commands (cmd_vel) and estimates: reliable, short queue
COMMAND = QoSProfile(
    history=QoSHistoryPolicy.KEEP_LAST, depth=10, reliability=QoSReliabilityPolicy.RELIABLE
)

#: goals and configuration: the last value is delivered to late joiners
LATCHED = QoSProfile(
    history=QoSHistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=QoSReliabilityPolicy.RELIABLE,
    durability=QoSDurabilityPolicy.TRANSIENT_LOCAL,
)

#: radio packets between agents and the radio node: loss is the radio model's job, so the
#: DDS transport itself must not drop them
RADIO = QoSProfile(
    history=QoSHistoryPolicy.KEEP_LAST, depth=50, reliability=QoSReliabilityPolicy.RELIABLE
)
