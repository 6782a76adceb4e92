# fig4_estimation.yaml (thesis Ch. 4, Example 1, Fig 4.1) with the fast gain set at 10 Hz in real
# time (core/connectivity.py, fast_gains): the same graph and robots, 60 s.
base: fig4_estimation.yaml
name: fig4_estimation_fast
description: "Fig 4.1: lambda_2 of the five-node graph, static robots, fast gains at 10 Hz"
duration: 60.0
connectivity:
  gains: fast
