# The thesis's e-puck formation experiment (Ch. 5.7) on simulated e-pucks.
# Goals and gains are written in the thesis's millimetre units; `units.length_scale: 0.001`
# converts them to SI so that the closed loop is the thesis's trajectory / 1000:
#   f* (100, 300, 130000, 60000, 120000) mm  -> (0.1, 0.3, 0.13, 0.06, 0.12) m, m^2
#   Gamma diag(8, 8, 0.01, 0.01, 0.01) mm    -> diag(8, 8, 1e4, 1e4, 1e4)   (x s^(2-2q))
#   Lambda 1e-3 I (mm, THESIS-NOTES)          -> diag(1e-3, 1e-3, 1e3, 1e3, 1e3)
# Estimator gains a0 = 0.23, b0 = 0.03, gamma = 0.02 (1/s) are unit-free.
# Phases are 300 s instead of the thesis's ~500 s: the PI estimator's 50 s time constant
# (1/gamma) sets the pace and each phase settles well within 300 s.
name: epuck_experiment
description: 8 e-pucks, goal 1, goal 2, then two robots switched off (thesis Fig 5.12-5.13)
duration: 900.0
seed: 1
robot_model: epuck
units: {length_scale: 0.001}
robots:
  count: 8
  placement: random
  area: [-1.2, 1.2, -1.2, 1.2]
  min_separation: 0.25
arena: {width: 3.0, height: 3.0}
sim: {step: 0.02, odom_rate: 10.0, ground_truth_rate: 10.0}
drift: {wheel_radius_std: 0.01, axle_std: 0.02, slip_std: 0.02}
agent:
  rate_hz: 2.5
  estimator: PI
  gamma: 0.02
  a0: 0.23
  b0: 0.03
  weight_scheme: equal
  neighbor_timeout: 2.0
  controller: first_order
  avoidance: true
  safe_dist: 0.2
  alpha_wt: 0.5
goal:
  f_star: [100, 300, 130000, 60000, 120000]
  gamma_diag: [8, 8, 0.01, 0.01, 0.01]
  lambda_diag: [0.001, 0.001, 0.001, 0.001, 0.001]
radio: {range: .inf, loss: 0.2, latency: 0.005, jitter: 0.002}
camera: {rate: 1.0, noise: 0.02, heading_noise: 0.05, dropout: 0.0}
events:
  - {t: 300.0, label: "goal 2", goal: {f_star: [100, -200, 130000, 20000, 80000]}}
  - {t: 600.0, label: "two robots off", robots_off: [2, 5]}
metrics: {settle_threshold: 0.02, pass_threshold: 0.03}
