"""The allowed ranges of the node parameters a scenario sets, by scenario key. ROS-free.

One table for both sides: each node declares its parameter with this range (a ROS parameter
outside its descriptor's range makes the node refuse to start), and the scenario loader checks
the scenario's value against the same range, so a value a node would refuse is named at load,
before any process starts. Both ends are allowed.
"""

from __future__ import annotations

import math

__all__ = ["RADIO_BARRIER", "RANGES"]

#: the ``sender`` of the radio's barrier on a receiver's ``radio/rx`` in lock step: every copy of the
#: flush it ends is before it (one writer, in order); the agent acknowledges it and uses nothing of it
RADIO_BARRIER = 2**32 - 1

RANGES: dict[str, tuple[float, float]] = {
    # simulator_node (the scenario's sim.step is its default step)
    "sim.step": (1e-4, 1.0),
    # agent_node: agent.<name> is the parameter <name>
    "agent.rate_hz": (0.1, 200.0),
    "agent.broadcast_hz": (0.0, 200.0),
    "agent.gamma": (0.0, 1000.0),
    "agent.a0": (0.0, 1000.0),
    "agent.b0": (0.0, 1000.0),
    "agent.neighbor_timeout": (0.01, 3600.0),
    "agent.edge_hold": (0.0, 3600.0),
    "agent.damping": (0.0, 1e4),
    "agent.zeta_gain": (0.0, 1e4),
    "agent.ref_offset": (0.001, 1.0),
    "agent.safe_dist": (0.121, 5.0),
    "agent.alpha_wt": (0.01, 1.0),
    "agent.avoid_radius": (0.01, 1.0),
    "agent.avoid_hold": (0.0, 1.0),
    # agent_node: connectivity.<name> is the parameter conn_<name>
    "connectivity.radius": (0.0, 1e6),
    "connectivity.epsilon": (1e-12, 0.999999),
    "connectivity.control_gain": (0.0, 1e9),
    "connectivity.lambda_target": (0.0, 1e9),
    "connectivity.ratio": (1.5, 1000.0),  # swarm_agent_pkg/core/connectivity_auto.py: the consensus design's
    # radio_node
    "radio.range": (0.0, math.inf),
    "radio.loss": (0.0, 1.0),
    "radio.latency": (0.0, 60.0),
    "radio.jitter": (0.0, 60.0),
    # localizer_node (the camera stand-in)
    "camera.rate": (1e-3, 1000.0),
    "camera.noise": (0.0, 10.0),
    "camera.heading_noise": (0.0, math.pi),
    "camera.dropout": (0.0, 1.0),
    # the rendered overhead camera (camera.pipeline: rendered; vision_localizer_pkg camera_render_node)
    "camera.height": (0.3, 20.0),
    "camera.tilt": (0.0, 45.0),
    "camera.blur": (0.0, 10.0),
    "camera.image_noise": (0.0, 100.0),
    # target_sensor_node
    "localization.rate_hz": (1e-3, 1000.0),
}
