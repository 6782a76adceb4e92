# epuck_experiment.yaml with everything at once (issue 20, part 2): 300 ms latency, 50 ms jitter,
# 50 % packet loss and 30 % of the camera fixes dropped.
base: epuck_experiment.yaml
name: epuck_experiment_degraded
description: "the demo's experiment with 300 ms latency, 50 % loss and 30 % camera dropout"
radio: {latency: 0.3, jitter: 0.05, loss: 0.5}
camera: {dropout: 0.3}
