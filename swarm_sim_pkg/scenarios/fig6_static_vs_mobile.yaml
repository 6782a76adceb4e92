# Thesis Ch. 6, Sec. 6.4, Fig 6.4: static against mobile sensors, with a2 = 0.5 (the noise grows
# fast away from the sweet spot, so where the sensors stand matters). Three teams of three
# range-bearing sensors, each with its own target, in one run: team 0 static (Gamma = 0),
# team 1 Gamma = 3 I, team 2 Gamma = 5 I (thesis units). Every team starts as in Fig 6.2 about
# its target; the Kalman-Bucy fusion (6.33-6.44), det P.
#
# Units as in fig6_onetime.yaml: 1 thesis unit = 2 cm (units.length_scale 0.02). The targets
# start 2 m apart at x = -2, 0, 2 m and move at [0.1, 0.1] units/s (0.002 m/s) with
# Q = diag(0.05, 0.05) units^2/s (2e-5 m^2/s). The teams neither hear each other (radio
# range 1 m) nor see each other's targets (sensor range 40 units = 0.8 m; a reading at that
# range has f_r = 0.5 x 24.4^2 = 297 units^2 against 0.35 at the sweet spot).
#
# What to look at: `localization.targets[*].det_P_central_geomean_after_transient` and
# `det_P_central_at` in metrics.json (the centralized det P of each team along its recorded
# geometry), and localization_uncertainty.png. The run is 40 s: later the target's drift
# changes the static team's geometry, and the mobile teams, whose gradient fades near the
# optimum, trail the moving target.
name: fig6_static_vs_mobile
description: "Fig 6.4: static (Gamma 0) against mobile (Gamma 3, 5) sensors, a2 = 0.5"
duration: 40.0
seed: 1
robot_model: point
tasks: [localization]
units: {length_scale: 0.02}
robots:
  placement: list
  poses:
    - [-2.2254, 0.1352, 0.0]
    - [-2.219, -0.4804, 0.0]
    - [-2.0012, -0.4414, 0.0]
    - [-0.2254, 0.1352, 0.0]
    - [-0.219, -0.4804, 0.0]
    - [-0.0012, -0.4414, 0.0]
    - [1.7746, 0.1352, 0.0]
    - [1.781, -0.4804, 0.0]
    - [1.9988, -0.4414, 0.0]
arena: {width: 6.0, height: 3.0}
sim: {step: 0.05, odom_rate: 10.0, ground_truth_rate: 10.0, point_order: 1}
drift: {wheel_radius_std: 0.0, axle_std: 0.0, slip_std: 0.0}
agent:
  rate_hz: 10.0
  neighbor_timeout: 1.0
  avoidance: false
targets:
  - {id: 0, start: [-2.0, 0.0], velocity: [0.002, 0.002], q: [2.0e-5, 2.0e-5]}
  - {id: 1, start: [0.0, 0.0], velocity: [0.002, 0.002], q: [2.0e-5, 2.0e-5]}
  - {id: 2, start: [2.0, 0.0], velocity: [0.002, 0.002], q: [2.0e-5, 2.0e-5]}
localization:
  units: thesis
  sensors: {kind: range_bearing, a0: 0.3528, a1: 15.625, a2: 0.5, alpha: 5.0, range_max: 40.0}
  rate_hz: 10.0
  scheme: kalman
  cost: det
  consensus: [2.0, 2.0, 2.0]
  max_speed: 1.0                  # thesis units/s = 0.02 m/s
  teams:
    - {robots: [0, 1, 2], targets: [0], gain: 0.0}
    - {robots: [3, 4, 5], targets: [1], gain: 3.0}
    - {robots: [6, 7, 8], targets: [2], gain: 5.0}
  transient: 5.0
  tolerance: 0.05
radio: {range: 1.0, loss: 0.0, latency: 0.0, jitter: 0.0}
camera: {rate: 1.0, noise: 0.0005, heading_noise: 0.002, dropout: 0.0}
