# fig6_kalman.yaml on e-pucks: differential drive with odometry drift, the sensor at the
# reference point 3.5 cm ahead of the axle, poses from odometry and a 1 Hz overhead camera
# (5 mm, 0.01 rad), avoidance on (0.2 m between reference points; the sensors end 0.31 m apart).
base: fig6_kalman.yaml
name: fig6_kalman_epuck
description: "Fig 6.2 on e-pucks (Kalman-Bucy fusion, det P)"
robot_model: epuck
drift: {wheel_radius_std: 0.005, axle_std: 0.005, slip_std: 0.01}
agent: {rate_hz: 10.0, neighbor_timeout: 1.0, avoidance: true}
camera: {rate: 1.0, noise: 0.005, heading_noise: 0.01, dropout: 0.0}
