# Beyond the thesis: an e-puck formation whose goal, with a radius-limited radio, would pull the
# swarm apart, run with the connectivity task next to it (thesis Ch. 4 meets Ch. 5).
# formation_connected_off.yaml is the same run without the connectivity term: the graph breaks.
#
# Six e-pucks start within 0.6 m of each other; the radio reaches 0.8 m. The goal asks for the
# centroid at the origin and a round spread of std 0.6 m (second moments 0.36 m^2): robots that
# spread so would stand up to ~1.5 m apart, and a ring of six at that spread has neighbours
# ~0.85 m apart, beyond the radio. The formation law and gains are epuck_experiment's
# (first_order_central, W = diag(0.15, 0.15, 1.5, 3, 1.5) SI, PI estimator gamma 0.6, a0 1,
# b0 0.5) with broadcasts every cycle (the connectivity estimator steps on every cycle's packets).
#
# Connectivity: Gaussian weights with radius 0.8 m (the radio's) and epsilon 0.01 (sigma 0.26 m);
# gains connectivity.fast_gains(10, [1, 1, 3, 3, 4], 0.113, lambda_max=6): the design for a ring
# of six at 0.55 m from the centre, the graph the goal drives towards, with the Laplacian step
# kept stable on the complete graph of the start (lambda_max <= 6 for weights <= 1): gamma 2.587,
# K_P 5.556, K_I 3.557, k1 1.242, k2 0.8333, k3 1.035 1/s. (Designed for the ring alone, k2 was
# 2.76: k2 dt lambda_max = 1.7 on the start graph, and the estimators blew up in 4 s.) The command is the
# formation law's velocity plus control_gain x (4.23); (4.23) vanishes with the weights at the
# edge of the range (a = 0.01 at r), so its weight must beat the formation's pull there.
# floor: the true lambda_2 (same weights, from ground truth) must stay above 0.02 the whole run.
name: formation_connected
description: "e-puck formation pulled apart by its goal, kept connected by the connectivity term"
duration: 120.0
seed: 1
robot_model: epuck
tasks: [formation, connectivity]
robots:
  count: 6
  placement: random
  area: [-0.3, 0.3, -0.3, 0.3]
  min_separation: 0.2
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
  f_star: [0.0, 0.0, 0.36, 0.0, 0.36]
  gamma_diag: [0.15, 0.15, 1.5, 3.0, 1.5]
  lambda_diag: [0, 0, 0, 0, 0]
connectivity:
  gains: {gamma: 2.587, kp: 5.556, ki: 3.557, k1: 1.242, k2: 0.8333, k3: 1.035, cap: false}
  epsilon: 0.01
  control_gain: 0.5
  floor: 0.02
  tolerance: 0.05
radio: {range: 0.8, loss: 0.0, latency: 0.005, jitter: 0.002}
camera: {rate: 1.0, noise: 0.02, heading_noise: 0.05, dropout: 0.0}
metrics: {settle_threshold: 0.02, pass_threshold: 0.03}
