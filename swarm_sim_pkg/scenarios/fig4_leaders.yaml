# Thesis Ch. 4, Example 2 (Figs 4.2-4.3): connectivity maintenance. Six agents, communication
# radius r = 20, epsilon = 0.01; three leaders (robots 0-2) move as p_x' = -0.2,
# p_y' = 0.5 cos(p_x); three followers (3-5) run only the maintenance law (4.23) and keep the
# graph connected; every agent estimates lambda_2. fig4_leaders_loss.yaml: the same with 20 %
# packet loss.
#
# Units. Length: 1 thesis unit = 0.05 m (r = 20 -> 1 m; sigma = r / sqrt(2 ln(1 / epsilon))
# = 6.59 -> 0.33 m). The thesis's start configuration is not given; this one (thesis units)
# has leaders at (0, 0), (6, 10), (4, -9) and followers at (14, 4), (16, -6), (12, 13).
#
# Gains and time. The thesis's Example 2 gains (gamma = 100, K_P = 50, K_I = 200, k1 = 18,
# k2 = 3, k3 = 60) are continuous-time; sampled they need several hundred Hz (the linearised
# map's spectral radius on this graph is 2.1 at 100 Hz, 0.9997 at 200 Hz, where the capped
# consensus is slow). Instead the agents run at 10 Hz and design their own gains (gains: auto,
# swarm_agent_pkg/core/connectivity_auto.py: from their flooded degree bounds, for at most the
# six robots; until issue 20 it was connectivity.fast_gains on this graph's start spectrum,
# gamma 8.68, K_P 3.557, K_I 2.244, k1 4.166, k2 2.808, k3 3.472 1/s, which no robot knows).
# To keep the thesis's time-scale separation (estimator well ahead of
# the motion) one thesis second is 20 s here: the leaders' field and (4.23) are divided by
# T = 20 and 47 thesis seconds take 940 s:
#   p_x' = -0.2 -> vx = -0.2 x 0.05 / 20 = -5e-4 m/s; p_y' = 0.5 cos(p_x) -> ay = 1.25e-3 m/s,
#   kx = 1 / 0.05 = 20 / m;
#   (4.23) in metres is s^2 times the thesis's: control_gain = 5 x 0.05^2 / 20 = 6.25e-4 m^2/s.
# The weight 5 on (4.23) is ours: with the thesis's 1 the followers fell behind (offline, the
# core agents stepped in one process: lambda_2 from 0.375 down to 0.086 at the end), with 5
# they move along (lambda_2 >= 0.27, every estimate within 10 % after the first 47 s).
name: fig4_leaders
description: "Fig 4.2-4.3: three leaders, three followers keeping the graph connected"
duration: 940.0
seed: 1
robot_model: point
tasks: [connectivity]
robots:
  placement: list
  poses:
    - [0.0, 0.0, 0.0]
    - [0.3, 0.5, 0.0]
    - [0.2, -0.45, 0.0]
    - [0.7, 0.2, 0.0]
    - [0.8, -0.3, 0.0]
    - [0.6, 0.65, 0.0]
arena: {width: 4.0, height: 4.0}
sim: {step: 0.05, odom_rate: 10.0, ground_truth_rate: 2.0, point_order: 1}
drift: {wheel_radius_std: 0.0, axle_std: 0.0, slip_std: 0.0}
agent:
  rate_hz: 10.0
  neighbor_timeout: 1.0
  avoidance: false
connectivity:
  gains: auto
  epsilon: 0.01
  control_gain: 6.25e-4
  leaders: [0, 1, 2]
  leader_velocity: [-5.0e-4, 1.25e-3, 20.0]
  floor: 0.1
  tolerance: 0.05
radio: {range: 1.0, loss: 0.0, latency: 0.0, jitter: 0.0}
camera: {rate: 2.0, noise: 0.0, heading_noise: 0.0, dropout: 0.0}
