# A short end-to-end scenario for the test suite: 4 simulated e-pucks, lossy radio, 1 Hz
# noisy camera, a goal change, and one robot switched off. Gains are SI and chosen for a
# well-conditioned, fast loop (not the thesis's), so 120 s of sim time show every behaviour.
name: e2e_epuck
description: end-to-end test scenario (4 e-pucks, goal change, one robot off)
duration: 120.0
seed: 4
robot_model: epuck
units: {length_scale: 1.0}
robots:
  count: 4
  placement: list
  poses: [[-0.4, -0.3, 0.0], [0.35, -0.35, 1.6], [0.3, 0.4, 3.1], [-0.35, 0.3, -1.6]]
arena: {width: 3.0, height: 3.0}
sim: {step: 0.05, odom_rate: 10.0, ground_truth_rate: 10.0}
agent:
  rate_hz: 10.0
  broadcast_hz: 5.0
  estimator: PI
  gamma: 1.0
  a0: 2.0
  b0: 0.5
  controller: first_order
  avoidance: true
goal:
  f_star: [0.0, 0.0, 0.12, 0.0, 0.12]
  gamma_diag: [2.0, 2.0, 4.0, 4.0, 4.0]
  lambda_diag: [0.0, 0.0, 0.0, 0.0, 0.0]
radio: {range: .inf, loss: 0.2, latency: 0.005, jitter: 0.002}
camera: {rate: 1.0, noise: 0.02}
events:
  - {t: 50.0, label: "goal 2", goal: {f_star: [0.1, 0.0, 0.1, 0.0, 0.09]}}
  - {t: 90.0, label: "robot 3 off", robots_off: [3]}
metrics: {settle_threshold: 0.02, pass_threshold: 0.05}
