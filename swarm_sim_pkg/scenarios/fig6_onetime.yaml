# Thesis Ch. 6, Sec. 6.4, Fig 6.2 (dashed): three range-bearing sensors localize and follow a
# moving target with the one-time fusion (6.23-6.24) and the D-optimal gradient law (6.10);
# they end spaced 60 degrees apart about the target, at the sweet spot r = a1.
# fig6_kalman.yaml: the same with the Kalman-Bucy fusion (6.33-6.44).
#
# Units. 1 thesis unit = 2 cm (units.length_scale 0.02): the sweet spot a1 = 15.625 -> 0.3125 m,
# so three e-pucks at 60 degrees on it stand 0.31 m apart, clear of the 0.2 m avoidance
# distance. Positions relative to the target's start (100, 100): sensors (88.73, 106.76),
# (89.05, 75.98), (99.94, 77.93) -> (-0.2254, 0.1352), (-0.219, -0.4804), (-0.0012, -0.4414) m;
# the target moves at [0.1, 0.1] units/s -> 0.002 m/s with Q = diag(0.05, 0.05) units^2/s ->
# 2e-5 m^2/s. Time is the thesis's.
#
# Gain. The thesis's Gamma = 20 barely moves the sensors with its model (measured with
# `./scripts/swarm localize`: at most 1.5 units in 60 s while the target drifts 8, docs/
# localization.md); Gamma = 3000 (thesis units; the runner converts it, x s^-2 for det) brings
# them to the arrangement in about 40 s and keeps them there while the target moves (1000: gaps
# of 55-57 degrees, the sensors trailing the target). The sensors' speed is limited to
# 1 unit/s (0.02 m/s).
#
# Consensus (6.21-6.22) at the agents' 10 Hz: gamma = K_P = K_I = 2 (1/s), a contraction of
# 0.82 per step on three sensors that all hear each other (estimators.consensus_radius).
name: fig6_onetime
description: "Fig 6.2: three sensors localize a moving target (one-time fusion, det P)"
duration: 200.0
seed: 1
robot_model: point
tasks: [localization]
units: {length_scale: 0.02}
robots:
  placement: list
  poses:
    - [-0.2254, 0.1352, 0.0]
    - [-0.219, -0.4804, 0.0]
    - [-0.0012, -0.4414, 0.0]
arena: {width: 3.0, height: 3.0}
sim: {step: 0.05, odom_rate: 10.0, ground_truth_rate: 10.0, point_order: 1}
drift: {wheel_radius_std: 0.0, axle_std: 0.0, slip_std: 0.0}
agent:
  rate_hz: 10.0
  neighbor_timeout: 1.0
  avoidance: false
targets:
  - {id: 0, start: [0.0, 0.0], velocity: [0.002, 0.002], q: [2.0e-5, 2.0e-5]}
localization:
  units: thesis
  sensors: {kind: range_bearing, a0: 0.3528, a1: 15.625, a2: 0.0008, alpha: 5.0}
  rate_hz: 10.0
  scheme: onetime
  cost: det
  gain: 3000.0
  consensus: [2.0, 2.0, 2.0]
  max_speed: 1.0                  # thesis units/s = 0.02 m/s
  transient: 60.0
  tolerance: 0.05
radio: {range: .inf, loss: 0.0, latency: 0.0, jitter: 0.0}
camera: {rate: 1.0, noise: 0.0005, heading_noise: 0.002, dropout: 0.0}
