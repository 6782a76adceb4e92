# formation_connected.yaml without the connectivity term (the agents still estimate lambda_2):
# the goal pulls the swarm apart and the radio graph breaks.
base: formation_connected.yaml
name: formation_connected_off
description: "formation_connected without the connectivity term: the graph breaks"
connectivity:
  gains: {gamma: 1.905, kp: 3.991, ki: 2.518, k1: 0.9145, k2: 1.172, k3: 0.7621, cap: false}
  epsilon: 0.01
  control_gain: 0.0
  lambda_target: 0.15
  floor: 0.02
  tolerance: 0.05
