# The thesis's e-puck formation experiment (Ch. 5.7) on simulated e-pucks, with the thesis's
# own law (5.32), Gamma and estimator gains: the reference the default demo
# (epuck_experiment.yaml) departs from, kept to show why it does (docs/formation-gains.md).
# Goals and gains are written in the thesis's millimetre units; `units.length_scale: 0.001`
# converts them to SI so that the closed loop is the thesis's trajectory / 1000:
#   f* (100, 300, 130000, 60000, 120000) mm  -> (0.1, 0.3, 0.13, 0.06, 0.12) m, m^2
#   Gamma diag(8, 8, 0.01, 0.01, 0.01) mm    -> diag(8, 8, 1e4, 1e4, 1e4)   (x s^(2-2q))
#   Lambda 0.1 I (mm; not given by the thesis) -> diag(0.1, 0.1, 1e5, 1e5, 1e5)
# Estimator gains a0 = 0.23, b0 = 0.03, gamma = 0.02 (1/s) are unit-free.
# Control and estimation run at 10 Hz, broadcasts at the e-pucks' 2.5 Hz.
#
# Lambda and the start area are ours (scripts/epuck_offline.py reproduces the study). The PI
# estimate lags the true mean by 1/gamma = 50 s and the agents' estimates disagree by ~1 % of
# their own moments' spread; with little damping (Lambda = 5e-4 mm) the robots contract to one
# point before the estimate catches up and jam (offline: 82 / 54 / 47 %). Lambda = 0.1 I damps
# the second-moment motion so that the robots do not outrun their estimate, and the robots
# start at random in the central 1.6 m x 1.6 m of the arena.
#
# Known limitation: the centroid lags. Where Lambda dominates (5.32), an agent at distance r
# from the origin is damped by ~4 r^2 Lambda_s on every motion of its own, translation
# included: the spread converges at ~0.4 Gamma_s / Lambda_s, the centroid at
# ~Gamma_t / (4 r^2 Lambda_s), ~450x slower with the thesis's Gamma (r ~ 0.3 m), whatever
# Lambda is. The multi-process demo ended its phases at e = 0.34 / 0.51 / 0.43 % (mm units)
# with the centroid 192 / 252 / 156 mm off (and, issue 9, the covariance ~40 % off): in mm the raw
# second moments (~1e5 mm^2) match because they contain the misplaced centroid, so e does not
# see it. Offline (scripts/epuck_offline.py --scenario this file --seeds 1 2 3 4 5: the demo's
# start poses, exact poses, ledger exchange) at the end of phase 1 / 2 / 3, centroid mm /
# covariance % (relative Frobenius) / e % (mm units):
#   seed 1: 140 / 48 / 1.06 | 263 / 37 / 0.34 | 274 / 39 / 0.18
#   seed 2: 291 / 76 / 0.31 | 282 / 34 / 0.45 | 235 / 36 / 0.26
#   seed 3: 510 / 56 / 0.55 | 244 / 41 / 0.28 | 246 / 44 / 0.31
#   seed 4:  34 / 13 / 0.36 | 366 / 25 / 0.43 | 392 / 26 / 0.46
#   seed 5: 292 / 76 / 0.70 | 238 / 36 / 0.19 | 177 / 35 / 0.20
# epuck_experiment_balanced raises the centroid gain; epuck_experiment (the demo)
# replaces the law by one on the central moments (first_order_central) and the estimator
# gains, and converges in every phase within a minute.
# Phases are 500 s like the thesis's first phase.
name: epuck_experiment_thesis
description: the e-puck experiment with the thesis's gains and law (5.32); the centroid lags (see the header)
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
