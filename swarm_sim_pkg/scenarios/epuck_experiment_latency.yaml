# epuck_experiment.yaml under the radio a lab has (issue 20, part 2): 300 ms latency with 50 ms
# jitter on every copy (Bluetooth and 802.15.4 links see hundreds of milliseconds). a0 = 1 with
# eight agents all-to-all is outside the delayed consensus's region (tau < pi / (2 a0 lambda_max)
# = 0.2 s); the agents measure their packets' age and scale the edge gains down
# (agent.delay_aware, core/estimators.py delay_scale).
base: epuck_experiment.yaml
name: epuck_experiment_latency
description: "the demo's experiment with 300 ms radio latency and 50 ms jitter"
radio: {latency: 0.3, jitter: 0.05}
