# Beyond the thesis: an e-puck formation whose goal, with a radius-limited radio, would pull the
# swarm apart, run with the connectivity task next to it (thesis Ch. 4 meets Ch. 5).
# formation_connected_off.yaml is the same run without the connectivity term: the graph breaks.
#
# Six e-pucks start near a hexagon of radius 0.45 m (goal 1, second moments 0.10125 m^2); the
# radio reaches 0.8 m, so each robot hears four others. At 30 s, when the lambda_2 estimates have
# converged, goal 2 asks for a round spread of std 0.6 m (second moments 0.36 m^2): a ring of
# six at that spread has neighbours 0.85 m apart, beyond the radio. Formation: epuck_experiment's
# law (first_order_central) and estimator (PI, gamma 0.6, a0 1, b0 0.5), broadcasts every cycle,
# and W = diag(0.15, 0.15, 0.025, 0.05, 0.025) SI: the centroid gain as there, the spread gains
# 1/60 of its (1.5, 3, 1.5), so the swarm spreads over about a minute and the lambda_2 estimates
# can follow the graph (with 1/10 or 1/30 it spread in seconds, the estimates lagged the graph
# by 2-5x and the graph broke or came within 0.006 of breaking).
#
# Connectivity: Gaussian weights with radius 0.8 m (the radio's) and epsilon 0.01 (sigma
# 0.26 m); the agents design their own gains (gains: auto, swarm_agent_pkg/core/
# connectivity_auto.py). Until issue 20 they were connectivity.fast_gains(10, [1, 3, 4, 6], 0.113,
# lambda_max=2, lambda2_max=0.5), designed on the hexagon's and the goal ring's spectra (gamma
# 1.905, K_P 3.991, K_I 2.518, k1 0.9145, k2 1.172, k3 0.7621 1/s), which no robot knows.
# The command is the formation law's velocity plus the connectivity term: control_gain x (4.23)
# x max(0, 1 - lambda2^i / lambda_target), a guard that leaves the formation alone while an
# agent's estimate is above 0.15 and pushes with up to 1 m^2/s as it falls.
# floor: the true lambda_2 (same weights, from ground truth) must stay above 0.02 the whole run.
name: formation_connected
description: "e-puck formation pulled apart by its goal, kept connected by the connectivity term"
duration: 240.0
seed: 1
robot_model: epuck
tasks: [formation, connectivity]
robots:
  placement: list
  poses:
    - [0.45, 0.02, 1.57]
    - [0.22, 0.40, 2.62]
    - [-0.23, 0.38, 3.67]
    - [-0.44, -0.01, 4.71]
    - [-0.21, -0.40, 5.76]
    - [0.24, -0.38, 0.52]
arena: {width: 4.0, height: 4.0}
sim: {step: 0.05, odom_rate: 10.0, ground_truth_rate: 10.0, lockstep: true}
agent:
  rate_hz: 10.0
  broadcast_hz: 0.0
  estimator: PI
  gamma: 0.6
  a0: 1.0
  b0: 0.5
  weight_scheme: equal
  neighbor_timeout: 2.0
  controller: first_order_central
  avoidance: true
  safe_dist: 0.2
  alpha_wt: 0.5
goal:
  f_star: [0.0, 0.0, 0.10125, 0.0, 0.10125]
  gamma_diag: [0.15, 0.15, 0.025, 0.05, 0.025]
  lambda_diag: [0, 0, 0, 0, 0]
connectivity:
  gains: auto
  epsilon: 0.01
  control_gain: 1.0
  lambda_target: 0.15
  floor: 0.02
  tolerance: 0.05
radio: {range: 0.8, loss: 0.0, latency: 0.005, jitter: 0.002}
camera: {rate: 1.0, noise: 0.02, heading_noise: 0.05, dropout: 0.0}
events:
  - {t: 30.0, label: "goal 2: spread std 0.6 m", goal: {f_star: [0.0, 0.0, 0.36, 0.0, 0.36]}}
metrics: {settle_threshold: 0.02, pass_threshold: 0.03}
