# The thesis's e-puck formation experiment (Ch. 5.7) on simulated e-pucks.
# Goals and gains are written in the thesis's millimetre units; `units.length_scale: 0.001`
# converts them to SI so that the closed loop is the thesis's trajectory / 1000:
#   f* (100, 300, 130000, 60000, 120000) mm  -> (0.1, 0.3, 0.13, 0.06, 0.12) m, m^2
#   Gamma diag(8, 8, 0.01, 0.01, 0.01) mm    -> diag(8, 8, 1e4, 1e4, 1e4)   (x s^(2-2q))
#   Lambda 5e-4 I (mm; not given by the thesis)  -> diag(5e-4, 5e-4, 500, 500, 500)
# Estimator gains a0 = 0.23, b0 = 0.03, gamma = 0.02 (1/s) are unit-free.
# Control and estimation run at 10 Hz, broadcasts at the e-pucks' 2.5 Hz: at 2.5 Hz the
# sampled loop needs Lambda >= ~2e-3 (mm) for its fast (second-moment) modes to be stable,
# which makes the centroid modes ~1000x slower still (Gamma's conditioning), see README
# "Known limitations". Phases are 500 s like the thesis's first phase.
name: epuck_experiment
description: 8 e-pucks, goal 1, goal 2, then two robots switched off (thesis Fig 5.12-5.13)
duration: 1500.0
seed: 1
robot_model: epuck
units: {length_scale: 0.001}
robots:
  count: 8
  placement: random
  area: [-1.2, 1.2, -1.2, 1.2]
  min_separation: 0.25
arena: {width: 3.0, height: 3.0}
sim: {step: 0.05, odom_rate: 10.0, ground_truth_rate: 10.0, lockstep: true, clock_every: 2}
drift: {wheel_radius_std: 0.01, axle_std: 0.02, slip_std: 0.02}
agent:
  rate_hz: 10.0
  broadcast_hz: 2.5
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
  lambda_diag: [0.0005, 0.0005, 0.0005, 0.0005, 0.0005]
radio: {range: .inf, loss: 0.2, latency: 0.005, jitter: 0.002}
camera: {rate: 1.0, noise: 0.02, heading_noise: 0.05, dropout: 0.0}
events:
  - {t: 500.0, label: "goal 2", goal: {f_star: [100, -200, 130000, 20000, 80000]}}
  - {t: 1000.0, label: "two robots off", robots_off: [2, 5]}
metrics: {settle_threshold: 0.02, pass_threshold: 0.03}
