# The thesis's e-puck formation experiment (Ch. 5.7) on simulated e-pucks.
# Goals and gains are written in the thesis's millimetre units; `units.length_scale: 0.001`
# converts them to SI so that the closed loop is the thesis's trajectory / 1000:
#   f* (100, 300, 130000, 60000, 120000) mm  -> (0.1, 0.3, 0.13, 0.06, 0.12) m, m^2
#   Gamma diag(8, 8, 0.01, 0.01, 0.01) mm    -> diag(8, 8, 1e4, 1e4, 1e4)   (x s^(2-2q))
#   Lambda 0.1 I (mm; not given by the thesis) -> diag(0.1, 0.1, 1e5, 1e5, 1e5)
# Estimator gains a0 = 0.23, b0 = 0.03, gamma = 0.02 (1/s) are unit-free.
# Control and estimation run at 10 Hz, broadcasts at the e-pucks' 2.5 Hz.
#
# Lambda and the start area are ours (README "Known limitations" has the study,
# scripts/epuck_offline.py reproduces it). The PI estimate lags the true mean by
# 1/gamma = 50 s and the agents' estimates disagree by ~1 % of their own moments' spread;
# with little damping (Lambda = 5e-4 mm) the robots contract to one point before the
# estimate catches up and jam (offline: 82 / 54 / 47 %). Lambda = 0.1 I damps the
# second-moment motion so that the robots do not outrun their estimate (the thesis: the
# wheels were not always saturated), and the robots start at random in the central
# 1.6 m x 1.6 m of the arena: offline 1.40 / 1.89 / 0.44 %, 1 contact (from the whole
# +-1.2 m square phase 1 ends at 7.0 %, still converging). The price: with the thesis's
# Gamma the centroid then converges ~450x slower than the spread, whatever Lambda is - the
# demo ends its phases at 0.34 / 0.51 / 0.43 % (mm units) with the centroid 192 / 252 /
# 156 mm off. epuck_experiment_balanced raises the centroid gain to 500 and ends at
# 1.46 / 0.64 / 0.30 %, 18 / 1 / 2 mm (its header and the README explain).
# Phases are 500 s like the thesis's first phase.
name: epuck_experiment
description: 8 e-pucks, goal 1, goal 2, then two robots switched off (thesis Fig 5.12-5.13)
duration: 1500.0
seed: 1
robot_model: epuck
units: {length_scale: 0.001}
robots:
  count: 8
  placement: random
  area: [-0.8, 0.8, -0.8, 0.8]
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
  lambda_diag: [0.1, 0.1, 0.1, 0.1, 0.1]
radio: {range: .inf, loss: 0.2, latency: 0.005, jitter: 0.002}
camera: {rate: 1.0, noise: 0.02, heading_noise: 0.05, dropout: 0.0}
events:
  - {t: 500.0, label: "goal 2", goal: {f_star: [100, -200, 130000, 20000, 80000]}}
  - {t: 1000.0, label: "two robots off", robots_off: [2, 5]}
metrics: {settle_threshold: 0.02, pass_threshold: 0.03}
