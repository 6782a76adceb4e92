# Thesis Ch. 5.5 simulation: Fig 5.2: P estimator, gamma = 0 (no forgetting).
# n = 7 ideal second-order points, f* = [0 0 50 0 50], Gamma = diag(80, 80, 8, 8, 8),
# equal weights within radius 15, a0 = 20, b0 = 0.2, one robot fails at t = 25.
# The thesis's length unit is scaled to metres by length_scale = 0.05 m/unit:
#   f* -> [0, 0, 0.125, 0, 0.125] m^2, Gamma -> diag(80, 80, 3200, 3200, 3200), radius 0.75 m;
#   damping B = 40.0 I (1/s) and the estimator gains are unit-free.
# Agents run at 20 Hz (sampled-data); see the estimators' docstring for the gain cap that
# a0 = 20 triggers at this rate.
name: fig5_p_gamma0
description: "Fig 5.2: P estimator, gamma = 0 (no forgetting)"
duration: 50.0
seed: 3
robot_model: point
units: {length_scale: 0.05}
robots:
  count: 7
  placement: random
  area: [-0.6, 0.6, -0.6, 0.6]
  min_separation: 0.1
arena: {width: 6.0, height: 6.0}
sim: {step: 0.01, odom_rate: 20.0, ground_truth_rate: 20.0, point_order: 1}
drift: {wheel_radius_std: 0.0, axle_std: 0.0, slip_std: 0.0}
agent:
  rate_hz: 20.0
  estimator: P
  gamma: 0.0
  a0: 20.0
  b0: 0.2
  weight_scheme: equal
  neighbor_timeout: 0.5
  controller: second_order_p
  damping: 40.0
  avoidance: false
goal:
  f_star: [0, 0, 50, 0, 50]
  gamma_diag: [80, 80, 8, 8, 8]
  lambda_diag: [0, 0, 0, 0, 0]
radio: {range: 0.75, loss: 0.0, latency: 0.0, jitter: 0.0}
camera: {rate: 20.0, noise: 0.0, heading_noise: 0.0, dropout: 0.0}
events:
  - {t: 25.0, label: "one agent fails", robots_off: [6]}
metrics: {settle_threshold: 0.02, pass_threshold: 0.005}
