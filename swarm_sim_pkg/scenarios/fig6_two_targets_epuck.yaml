# fig6_two_targets.yaml on e-pucks (as fig6_onetime_epuck.yaml: drift, the sensor at the reference point,
# odometry and a 1 Hz camera, avoidance on).
base: fig6_two_targets.yaml
name: fig6_two_targets_epuck
description: "Fig 6.6: three heterogeneous sensors track two moving targets (e-pucks)"
robot_model: epuck
drift: {wheel_radius_std: 0.005, axle_std: 0.005, slip_std: 0.01}
agent: {rate_hz: 10.0, neighbor_timeout: 1.0, avoidance: true}
camera: {rate: 1.0, noise: 0.005, heading_noise: 0.01, dropout: 0.0}
