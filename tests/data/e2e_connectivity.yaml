# The connectivity task end to end (tests/test_connectivity_stack.py): fig4_estimation_fast's five
# static e-pucks on the Fig 4.1 graph (radio range 1 m), the named fast gain set at 10 Hz (the
# scenario's default, auto, is checked in test_agent_connectivity.py), 10 % packet loss,
# one agent per process (the ros2 run shape), 30 s; a radio range change at 25 s to 0.7 m cuts
# the leaf robot 4 off (its only edge, to robot 2, is 0.80 m long): the bag's /radio/state must say so.
base: ../../swarm_sim_pkg/scenarios/fig4_estimation_fast.yaml
name: e2e_connectivity
description: "connectivity task, 10 % loss, radio cut at 25 s"
duration: 30.0
radio: {range: 1.0, loss: 0.1, latency: 0.002, jitter: 0.001}
connectivity:
  gains: fast
events:
  - {t: 25.0, label: "range 0.7 m", radio: {range: 0.7}}
runtime: {agents_per_process: 1}
