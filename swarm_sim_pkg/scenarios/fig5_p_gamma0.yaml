# Thesis Ch. 5.5 simulation: Fig 5.2: P estimator, gamma = 0 (no forgetting).
# n = 7 ideal second-order points, f* = [0 0 50 0 50], Gamma = diag(80, 80, 8, 8, 8),
# B = 40.0 I, equal weights within radius 15, a0 = 20, b0 = 0.2, one agent fails at t = 25.
#
# Units. Length: 1 thesis unit = 0.05 m (units.length_scale; the loader converts f* and
# Gamma, Lambda): f* -> [0, 0, 0.125, 0, 0.125] m^2, radius 15 -> 0.75 m.
# Time: 1 thesis time unit = 10 s here. The thesis integrates in continuous time with
# a0 = 20 (consensus time constant ~10 ms), which agents exchanging packets at a finite rate
# cannot follow (see the estimators' stability cap); stretching time by T = 10 keeps every
# trajectory the same shape while the agents run at 20 Hz. Rates scale by 1/T, the
# second-order gain Gamma by 1/T^2:
#   a0 = 20 -> 2, b0 = 0.2 -> 0.02, gamma = 0.0 -> 0.0, B = 40.0 -> 4.0 (1/s),
#   Gamma = diag(80, 80, 8, 8, 8) -> diag(0.8, 0.8, 0.08, 0.08, 0.08) (thesis lengths),
#   failure at t = 25 -> 250 s, duration 50 -> 500 s.
name: fig5_p_gamma0
description: "Fig 5.2: P estimator, gamma = 0 (no forgetting)"
duration: 500.0
seed: 3
robot_model: point
units: {length_scale: 0.05}
robots:
  count: 7
  placement: random
  area: [-0.5, 0.5, -0.5, 0.5]
  min_separation: 0.1
arena: {width: 6.0, height: 6.0}
sim: {step: 0.05, odom_rate: 10.0, ground_truth_rate: 10.0, point_order: 1}
drift: {wheel_radius_std: 0.0, axle_std: 0.0, slip_std: 0.0}
agent:
  rate_hz: 20.0
  estimator: P
  gamma: 0.0
  a0: 2.0
  b0: 0.02
  weight_scheme: equal
  neighbor_timeout: 0.5
  edge_hold: 0.075  # 1.5 packet periods: no one-sided flux after a link breaks (lossless radio)
  controller: second_order_p
  damping: 4.0
  avoidance: false
goal:
  f_star: [0, 0, 50, 0, 50]
  gamma_diag: [0.8, 0.8, 0.08, 0.08, 0.08]
  lambda_diag: [0, 0, 0, 0, 0]
radio: {range: 0.75, loss: 0.0, latency: 0.0, jitter: 0.0}
camera: {rate: 2.0, noise: 0.0, heading_noise: 0.0, dropout: 0.0}
events:
  - {t: 250.0, label: "one agent fails", robots_off: [6]}
metrics: {settle_threshold: 0.02, pass_threshold: 0.005}
