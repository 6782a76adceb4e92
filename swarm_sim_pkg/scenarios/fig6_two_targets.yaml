# Thesis Ch. 6, Sec. 6.5, Fig 6.6: two range-bearing sensors of different models and one
# range-only sensor track two moving targets; each sensor blends the gradient laws of both
# targets with equal weights (6.49), and the sensors divide into groups about the targets.
#
# Units as in fig6_onetime.yaml: 1 thesis unit = 2 cm. Sensors start at the thesis's (70.7,
# 100.8), (100.0, 86.0), (86.0, 85.9) with the thesis's table of models:
#   0: range-bearing a0 0.1528, a1 15.625, a2 0.0008, alpha 5
#   1: range-bearing a0 0.0166, a1 10.8, a2 0.001, alpha 3
#   2: range-only    a0 0.11,   a1 15.396, a2 0.001
# The thesis does not give the targets; here they start at (85, 105) and (108, 95) (thesis
# units, relative to (100, 100): (-0.3, 0.1) and (0.16, -0.1) m) and move at 0.1 units/s
# (0.002 m/s) along +y and +x, Q = 0 (a known straight motion).
#
# Departures from the thesis, measured with `./scripts/swarm localize` (docs/localization.md):
# - the range-only sensor is linearised at its own estimate of each target, not at the fixed
#   (100, 100): the targets pass 10-20 units from that point, where the fixed linearisation is
#   biased by about d^2 / (2 r);
# - Gamma = 3000 I (thesis units) instead of 50 I, which barely moves the sensors (as Gamma = 20
#   in Fig 6.2); speed limit 1 unit/s;
# - consensus gamma = K_P = K_I = 2 (1/s) at the agents' 10 Hz: the thesis's K_P = 50, K_I = 0.5
#   are continuous-time gains, unstable at 10 Hz (kp dt d_i = 10).
name: fig6_two_targets
description: "Fig 6.6: three heterogeneous sensors track two moving targets"
duration: 120.0
seed: 1
robot_model: point
tasks: [localization]
units: {length_scale: 0.02}
robots:
  placement: list
  poses:
    - [-0.586, 0.016, 0.0]
    - [0.0, -0.28, 0.0]
    - [-0.28, -0.282, 0.0]
arena: {width: 3.0, height: 3.0}
sim: {step: 0.05, odom_rate: 10.0, ground_truth_rate: 10.0, point_order: 1}
drift: {wheel_radius_std: 0.0, axle_std: 0.0, slip_std: 0.0}
agent:
  rate_hz: 10.0
  neighbor_timeout: 1.0
  avoidance: false
targets:
  - {id: 0, start: [-0.3, 0.1], velocity: [0.0, 0.002]}
  - {id: 1, start: [0.16, -0.1], velocity: [0.002, 0.0]}
localization:
  units: thesis
  sensors:
    - {kind: range_bearing, a0: 0.1528, a1: 15.625, a2: 0.0008, alpha: 5.0}
    - {kind: range_bearing, a0: 0.0166, a1: 10.8, a2: 0.001, alpha: 3.0}
    - {kind: range_only, a0: 0.11, a1: 15.396, a2: 0.001}
  rate_hz: 10.0
  scheme: onetime
  cost: det
  gain: 3000.0
  consensus: [2.0, 2.0, 2.0]
  max_speed: 1.0                  # thesis units/s = 0.02 m/s
  transient: 20.0
  tolerance: 0.05
radio: {range: .inf, loss: 0.0, latency: 0.0, jitter: 0.0}
camera: {rate: 1.0, noise: 0.0005, heading_noise: 0.002, dropout: 0.0}
