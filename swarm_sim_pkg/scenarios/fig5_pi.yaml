# Thesis Ch. 5.5 simulation: Fig 5.4-5.5: PI estimator, gamma = 6.
# n = 7 ideal second-order points, f* = [0 0 50 0 50], Gamma = diag(80, 80, 8, 8, 8),
# B = 100.0 I, equal weights within radius 15, a0 = 20, b0 = 2 (the thesis: 0.2, see below),
# one agent fails at t = 25.
#
# b0. With the thesis's b0 = 0.2 the PI estimator (2.21) has a mode of rate
# (b0 lambda)^2 / (gamma + a0 lambda) = 0.0134 /s (numpy eigenvalues of (2.21) on the complete
# 7-graph: time constant 74.5 thesis seconds), excited at about gamma / (gamma + a0 lambda) = 4 %
# of the inputs' disagreement: the estimates keep a few percent of error for hundreds of
# thesis seconds, far beyond the figure's 25 s after the failure. b0 = 2 (still b <= 0.7 a,
# the discrete estimator's stability condition) puts that mode at 0.74 s, which shows the
# behaviour the thesis describes - recovery with zero steady-state error - in its time frame.
#
# Units. Length: 1 thesis unit = 0.05 m (units.length_scale; the loader converts f* and
# Gamma, Lambda): f* -> [0, 0, 0.125, 0, 0.125] m^2, radius 15 -> 0.75 m.
# Time: 1 thesis time unit = 10 s here. The thesis integrates in continuous time with
# a0 = 20 (consensus time constant ~10 ms), which agents exchanging packets at a finite rate
# cannot follow (see the estimators' stability cap); stretching time by T = 10 keeps every
# trajectory the same shape while the agents run at 20 Hz. Rates scale by 1/T, the
# second-order gain Gamma by 1/T^2:
#   a0 = 20 -> 2, b0 = 2 -> 0.2, gamma = 6 -> 0.6, B = 100.0 -> 10.0 (1/s),
#   Gamma = diag(80, 80, 8, 8, 8) -> diag(0.8, 0.8, 0.08, 0.08, 0.08) (thesis lengths),
#   failure at t = 25 -> 250 s, duration 50 -> 500 s.
name: fig5_pi
description: "Fig 5.4-5.5: PI estimator, gamma = 6"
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
  estimator: PI
  gamma: 0.6
  a0: 2.0
  b0: 0.2
  weight_scheme: equal
  neighbor_timeout: 0.5
  # no edge_hold (default: the neighbour timeout): PI's fixed point does not depend on one-sided
  # flux, and 1.5-period holds make edges flicker (0.99 / 0.65 % with them, 0.30 / 0.30 % without)
  controller: second_order_pi
  damping: 10.0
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
# One process per agent: with all seven agents in one process (the runner's default) they run
# each step's cycles one after another, and the later ones already hold the earlier ones' new
# packets (20 Hz broadcasts, no radio latency); fig5_pi then ended its first phase at 0.92 %
# instead of 0.49 % (issue 9, measured; after the failure 0.30 % and 0.35 %). Seven processes
# cost nothing here: the two cores run them in parallel (real-time factor 3.9 against 3.7).
runtime: {agents_per_process: 1}
