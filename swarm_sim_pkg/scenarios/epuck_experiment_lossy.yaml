# epuck_experiment.yaml with half the radio copies lost (issue 20, part 2): a neighbour's state
# is held for a broadcast period p / (1 - p) longer on average, which the agents count as delay
# (agent.delay_aware, core/estimators.py delay_scale).
base: epuck_experiment.yaml
name: epuck_experiment_lossy
description: "the demo's experiment with 50 % packet loss"
radio: {loss: 0.5}
