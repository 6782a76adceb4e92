# fig4_estimation.yaml (thesis Ch. 4, Example 1, Fig 4.1) at 10 Hz in real time, the agents
# designing their own gains (gains: auto, core/connectivity_auto.py; until issue 20 the fast set,
# core/connectivity.py fast_gains, made on this graph): the same graph and robots, 60 s.
base: fig4_estimation.yaml
name: fig4_estimation_fast
description: "Fig 4.1: lambda_2 of the five-node graph, static robots, the agents' own gains at 10 Hz"
duration: 60.0
connectivity:
  gains: auto
