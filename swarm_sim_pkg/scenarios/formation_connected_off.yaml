# formation_connected.yaml without the connectivity term (the agents still estimate lambda_2):
# the goal pulls the swarm apart and the radio graph breaks.
base: formation_connected.yaml
name: formation_connected_off
description: "formation_connected without the connectivity term: the graph breaks"
connectivity:
  gains: {gamma: 2.587, kp: 5.556, ki: 3.557, k1: 1.242, k2: 0.8333, k3: 1.035, cap: false}
  epsilon: 0.01
  control_gain: 0.0
  floor: 0.02
  tolerance: 0.05
