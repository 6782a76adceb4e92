"""Named QoS profiles shared by every node of the stack (one place, STYLE.md rule 7)."""

from __future__ import annotations

from rclpy.qos import (
    QoSDurabilityPolicy,
    QoSHistoryPolicy,
    QoSProfile,
    QoSReliabilityPolicy,
    qos_profile_sensor_data,
)

__all__ = ["COMMAND", "IMAGE", "LATCHED", "LOCKSTEP", "RADIO", "SENSOR", "SENSOR_RELIABLE"]

#: pose and odometry streams: newest value wins
SENSOR: QoSProfile = qos_profile_sensor_data

#: the simulation stack's odometry and camera fixes: published reliably (a best-effort subscriber,
#: rviz or the recorder, still matches), so that an agent in a lock-step run over several hosts
#: can take them reliably (its ``reliable_sensors``): a lost sample is sent again, not missed
SENSOR_RELIABLE = QoSProfile(
    history=QoSHistoryPolicy.KEEP_LAST, depth=5, reliability=QoSReliabilityPolicy.RELIABLE
)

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
#: DDS transport itself must not drop them, also not when a reader falls behind: a keep-last
#: queue overwrites its oldest unread sample, and 50 deep it could be filled by a stranger's
#: flood of keyless packets (dropped by the agent, but only once read) while the agent's process
#: stalled, pushing out a real copy the lock step had counted on (a multi-host test run parted
#: from its single-host twin that way, once in some ten runs on a loaded machine)
RADIO = QoSProfile(
    history=QoSHistoryPolicy.KEEP_LAST, depth=1000, reliability=QoSReliabilityPolicy.RELIABLE
)

#: lock-step reports (``tick`` topics: one per agent cycle, per sensor frame, per radio packet
#: taken): the simulator waits for each, so none may be dropped, also not in a burst of one per
#: robot (the radio's, when every agent broadcasts in the same cycle)
LOCKSTEP = QoSProfile(
    history=QoSHistoryPolicy.KEEP_LAST, depth=1000, reliability=QoSReliabilityPolicy.RELIABLE
)

#: camera frames (``camera/image_raw``, ``camera/camera_info``, ``localizer/annotated``): reliable,
#: since the simulated camera's frames are in lock step (the localizer's tick follows each one),
#: with a short queue (a frame is 1.2 MB)
IMAGE = QoSProfile(
    history=QoSHistoryPolicy.KEEP_LAST, depth=5, reliability=QoSReliabilityPolicy.RELIABLE
)
