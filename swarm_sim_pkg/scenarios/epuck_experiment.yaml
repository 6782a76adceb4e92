# The thesis's e-puck formation experiment (Ch. 5.7) on simulated e-pucks: the default demo.
# The thesis's set-up (8 e-pucks from random starts, goal 1, goal 2, then two robots switched
# off; 10 Hz control, 2.5 Hz broadcasts, 20 % packet loss, 1 Hz camera with 2 cm noise,
# all-to-all PI consensus, lock step) with our law and gains; epuck_experiment_thesis.yaml
# keeps the thesis's. The study is docs/formation-gains.md; scripts/epuck_offline.py reproduces it.
# Goals and gains are in the thesis's millimetre units (`units.length_scale: 0.001`):
#   f* (100, 300, 130000, 60000, 120000) mm -> (0.1, 0.3, 0.13, 0.06, 0.12) m, m^2: centroid
#      (100, 300) mm, covariance [[120000, 30000], [30000, 30000]] mm^2 (sigma 359 / 145 mm)
#   then (100, -200, 130000, 20000, 80000): (100, -200) mm, [[120000, 40000], [40000, 40000]]
#
# Law: first_order_central (core/formation.py, first_order_central_velocity), (5.32) written
# on the central moments g = (mu_x, mu_y, Sxx, Sxy, Syy) = g(f):
#   p_i' = [I + Jc^T Lambda Jc]^-1 Jc^T W (g(f*) - g(y_i)),  Jc = Jphi(p_i - mu_i), mu_i = y_i[:2]
# the gradient flow of J_c = (g - g*)^T W (g - g*) with each agent's own estimate y_i, the same
# information as (5.32). gamma_diag below is diag(W), lambda_diag diag(Lambda), in the units of
# (5.32)'s Gamma and Lambda (the goal message carries them the same way):
#   W = diag(0.15, 0.15, 1.5e-6, 3e-6, 1.5e-6) mm -> diag(0.15, 0.15, 1.5, 3, 1.5) SI (x 1e6 on
#       the second moments); Lambda = 0. W_xy = 2 W_s weights |C - C*|_F^2 (rotation invariant).
# With a common estimate and Lambda = 0 the velocity is W_t (mu* - mu) + 2 W_s (C* - C)(p_i - mu):
# one translation for all plus a linear field about the centroid that sums to zero, so the
# centroid converges at W_t on its own (the thesis's Gamma with Lambda = 0.1 I left it ~450x
# slower than the spread, 0.1-0.3 m off at the demo's phase ends). Lambda is not needed for stability
# here (below) and only slows the robots far from the centroid (Lambda_s = 2e-6 mm: within the
# acceptance after up to 34 s instead of 20 s).
#
# Estimator: gamma = 0.6, a0 = 1.0, b0 = 0.5 (1/s; thesis 0.02, 0.23, 0.03). The PI network
# mean tracks f with time constant 1/gamma (1.7 s instead of 50 s; it set the thesis's pace);
# the disagreement modes s^2 + (gamma + 8 a0) s + (8 b0)^2 = 0 decay in 0.17 / 0.37 s (thesis:
# 0.55 / 31.7 s). Discrete step at 10 Hz: h a0 = 0.097 and dt b0 = 0.05 stay under the edge-gain
# cap 0.121 and its half 0.061 (estimators.py: 7 neighbours), and the PI step's condition
# (dt b0 8)^2 = 0.16 < h a0 8 + 1 - exp(-gamma dt) = 0.83 holds. The loop of the mean estimate
# and a mode of rate K of the law is s^2 + gamma s + gamma K = 0: damping ratio
# 0.5 sqrt(gamma / K), decay gamma / 2 once K >= gamma / 4. W_t = 0.15 = gamma / 4 (critically
# damped); the covariance modes have K = 2 W_s (c_i + c_j) = 0.13 / 0.45 / 0.77 1/s for goal 1
# (c = eigenvalues of C*), damping ratios 1.09 / 0.58 / 0.44.
# neighbor_timeout = 5 s (thesis set-up: 2 s): at rest the PI edges carry steady fluxes of
# ~gamma |phi_i - f| / 7, and an agent that times a neighbour out (5 lost packets in a row, one
# directed link in ~30 s at 20 % loss) integrates its edges one-sidedly until the next packet:
# offline spikes of the estimate spread up to 0.019 m^2 and e up to 1.5 %. 5 s needs 12 losses in
# a row (4e-9); switched-off robots' last packets are then held 5 s instead of 2.
#
# Phases 90 / 75 / 75 s (duration 240 s; the thesis ran ~500 / 70 / ... s). Offline (the same
# start poses as the demo per seed; kinematic e-pucks; --sensing camera: each agent's pose
# from its PoseFilter fed by the 1 Hz, 2 cm camera; broadcasts in the agents' slots) at the
# end of phase 1 / 2 / 3, centroid mm / covariance % (relative Frobenius) / e % (mm units):
#   seed 1: 1.2 / 0.18 / 0.17 | 0.8 / 0.56 / 0.57 | 0.9 / 0.66 / 0.75
#   seed 2: 0.9 / 0.24 / 0.31 | 2.5 / 0.49 / 0.29 | 0.9 / 0.96 / 0.68
#   seed 3: 1.3 / 0.40 / 0.24 | 2.1 / 0.12 / 0.37 | 1.3 / 0.74 / 0.50
#   seed 4: 0.6 / 0.78 / 0.51 | 1.2 / 0.23 / 0.25 | 1.2 / 0.75 / 0.78
#   seed 5: 0.7 / 0.70 / 0.62 | 0.7 / 0.82 / 0.54 | 0.8 / 0.34 / 0.36
# (e in SI 0.29-0.92 %); within 30 mm / 5 % / 3 % after at most 24 / 17 / 23 s of each phase,
# within 15 mm / 2.5 % / 1.5 % after at most 36 / 45 / 27 s (camera noise floor); no contacts,
# closest centres 97 mm. With exact poses every phase ends at 0.0 mm / 0.00 % / 0.00 %.
name: epuck_experiment
description: 8 e-pucks, goal 1, goal 2, then two robots switched off (thesis Fig 5.12-5.13)
duration: 240.0
seed: 1
robot_model: epuck
units: {length_scale: 0.001}
robots:
  count: 8
  placement: random
  area: [-0.8, 0.8, -0.8, 0.8]
  min_separation: 0.25
arena: {width: 3.0, height: 3.0}
sim: {step: 0.05, odom_rate: 10.0, ground_truth_rate: 10.0, lockstep: true}
drift: {wheel_radius_std: 0.01, axle_std: 0.02, slip_std: 0.02}
agent:
  rate_hz: 10.0
  broadcast_hz: 2.5
  estimator: PI
  gamma: 0.6
  a0: 1.0
  b0: 0.5
  weight_scheme: equal
  neighbor_timeout: 5.0
  controller: first_order_central
  avoidance: true
  safe_dist: 0.2
  alpha_wt: 0.5
  # the disc a neighbour's body may be in around its reference point: the thesis's 0.07 (Fig. 5.11)
  # lets two passing e-pucks graze (70.0 mm between centres and 4-7 contacts in seeds 1 and 3);
  # 0.105 leaves about 35 mm: seeds 1-5 closest 86.7, 141.8, 97.4, 99.0, 101.2 mm, no contact
  # (docs/experiments.md, "Contacts")
  avoid_radius: 0.105
goal:
  f_star: [100, 300, 130000, 60000, 120000]
  gamma_diag: [0.15, 0.15, 1.5e-6, 3.0e-6, 1.5e-6]
  lambda_diag: [0, 0, 0, 0, 0]
radio: {range: .inf, loss: 0.2, latency: 0.005, jitter: 0.002}
camera: {rate: 1.0, noise: 0.02, heading_noise: 0.05, dropout: 0.0}
events:
  - {t: 90.0, label: "goal 2", goal: {f_star: [100, -200, 130000, 20000, 80000]}}
  - {t: 165.0, label: "two robots off", robots_off: [2, 5]}
metrics: {settle_threshold: 0.02, pass_threshold: 0.03}
