# epuck_experiment_thesis with the centroid weighted up: Gamma = diag(500, 500, 0.01, 0.01, 0.01)
# in mm units instead of the thesis's diag(8, 8, ...). In SI that is diag(500, 500, 1e4, 1e4,
# 1e4): first-moment gains are unit-free under the length scaling. Everything else is the
# base's (goals, Lambda, estimator, radio, camera, time-line, seed).
#
# Why (docs/formation-gains.md and docs/formation-thesis-gains.md have the numbers; scripts/epuck_offline.py
# --scenario swarm_sim_pkg/scenarios/epuck_experiment_thesis.yaml --placement own
# --exchange plain --gam G G 0.01 0.01 0.01 is the set-up they were measured with). Where
# Lambda dominates law (5.32), an agent at distance r from the origin has the damping
# ~ 4 r^2 Lambda_s on any motion of its own, translation included. The spread then
# converges at ~0.4 Gamma_s / Lambda_s and the centroid at ~Gamma_t / (4 r^2 Lambda_s): with
# the thesis's Gamma the centroid is ~450x slower than the spread (r ~ 0.3 m), whatever
# Lambda is. The PI estimate lags the truth by 1/gamma = 50 s, so the spread loop must stay
# slow (Lambda_s = 0.1 mm: ~0.04 1/s) - which leaves the thesis's centroid at ~2e-4 1/s: in
# epuck_experiment_thesis the centroid ends 16-24 cm off the goal although e <= 0.5 % in mm
# units (there the second moments, ~1e5 mm^2, hide a centroid error of ~200 mm). Gamma_t = 500
# puts the centroid's rate at ~500 / (4 x 300^2 x 0.1) = 0.014 1/s, within 3x of the spread's.
# Offline (seed 1 / 2, e in mm units; centroid error): 1.46 / 1.04 / 0.14 % (28 / 28 / 2 mm)
# and 2.42 / 0.89 / 0.90 % (13 / 33 / 13 mm); Gamma_t = 300: 1.92 / 2.47 / 0.44 % (24 / 27 /
# 6 mm); 1000: 5.81 / 3.02 / 0.45 % (31 / 14 / 2 mm) - a faster centroid drags the raw
# second moments along and the lagging estimate with them.
base: epuck_experiment_thesis.yaml
name: epuck_experiment_balanced
description: epuck_experiment_thesis with the centroid gain raised so that the centroid converges too
goal: {gamma_diag: [500, 500, 0.01, 0.01, 0.01]}
