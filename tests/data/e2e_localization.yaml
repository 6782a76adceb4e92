# tests/test_localization_stack.py: fig6_onetime on e-pucks, 40 s, one agent process each.
base: ../../swarm_sim_pkg/scenarios/fig6_onetime_epuck.yaml
name: e2e_localization
description: "test: three e-pucks localize a moving target (one-time fusion)"
duration: 40.0
localization:
  units: thesis
  sensors: {kind: range_bearing, a0: 0.3528, a1: 15.625, a2: 0.0008, alpha: 5.0}
  rate_hz: 10.0
  scheme: onetime
  cost: det
  gain: 3000.0
  consensus: [2.0, 2.0, 2.0]
  max_speed: 1.0
  transient: 10.0
  tolerance: 0.05
