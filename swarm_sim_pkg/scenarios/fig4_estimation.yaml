# Thesis Ch. 4, Example 1 (Fig 4.1): decentralized estimation of lambda_2 on the five-node graph
# with all weights 1 (spectrum {0, 0.83, 2.69, 4.00, 4.48}), static robots, the thesis's gains
# gamma = 25, K_P = 50, K_I = 10, k1 = 6, k2 = 1, k3 = 20. fig4_estimation_fast.yaml is the same
# with the fast gain set (core/connectivity.py, fast_gains).
#
# Graph. Five e-pucks standing still where the radio graph (range 1 m) is exactly Fig 4.1's
# (0-based edges 0-1 0-2 0-3 1-2 1-3 2-4; longest edge 0.80 m, shortest non-edge 1.26 m; the
# graph file is swarm_agent_pkg/graphs/fig4_1.edges). Weights a_ij = exp(-d^2 / (2 sigma^2))
# with epsilon = 0.9999 at the radius: every edge weighs 0.9999-1, so lambda_2 = 0.8299 as in
# the thesis (the metrics compute it from the bag's ground truth with the same weights).
#
# Time. The thesis integrates in continuous time; in discrete time its gains are unstable below
# about 50 Hz (the linearised network map's spectral radius is 12 at 10 Hz, 0.9994 at 200 Hz;
# `./scripts/swarm lambda2 ... --gains thesis` reports it). As fig5_*.yaml do, one thesis second
# is 10 s here: every rate divided by T = 10, the agents at 10 Hz are the thesis's gains at 100 Hz:
#   gamma 25 -> 2.5, K_P 50 -> 5, K_I 10 -> 1, k1 6 -> 0.6, k2 1 -> 0.1, k3 20 -> 2 (1/s);
#   k3 / k2 (the read-out (4.12)) and the graph are unchanged. 60 thesis s -> 600 s.
# The thesis's Fig 4.1(b) settles in about 45 thesis seconds (450 s here).
name: fig4_estimation
description: "Fig 4.1: lambda_2 of the five-node graph, static robots, thesis gains (time x 10)"
duration: 600.0
seed: 1
robot_model: epuck
tasks: [connectivity]
robots:
  placement: list
  poses:
    - [-0.381, -0.519, 0.0]
    - [-0.113, -0.249, 0.0]
    - [-0.825, 0.006, 0.0]
    - [0.165, -0.773, 0.0]
    - [-0.969, 0.793, 0.0]
arena: {width: 3.0, height: 3.0}
sim: {step: 0.05, odom_rate: 10.0, ground_truth_rate: 2.0, lockstep: true}
agent:
  rate_hz: 10.0
  neighbor_timeout: 2.0
  avoidance: false
connectivity:
  gains: {gamma: 2.5, kp: 5.0, ki: 1.0, k1: 0.6, k2: 0.1, k3: 2.0}
  epsilon: 0.9999
  tolerance: 0.05
radio: {range: 1.0, loss: 0.0, latency: 0.0, jitter: 0.0}
camera: {rate: 1.0, noise: 0.002, heading_noise: 0.01, dropout: 0.0}
