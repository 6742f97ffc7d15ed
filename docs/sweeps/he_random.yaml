# docs/sweeps.md, step 1: a random search for HE gains on both targets of paper 003.
# 2 experiments x 3 laws x (the paper's gains + 60 random points) = 366 runs of 5 s.
name: he_random
experiments: [buap_45_45_90, buap_135_70_110]   # each brings its target and the paper's gains (baseline)
laws: [he1, he2, he3]
duration_s: 5.0
calibration: auto                                # config/calibration/buap_3dof.yaml, as rig reproduce
sample: random
count: 60
seed: 1
parameters:                                      # the same 60 points on both targets and every law
  kp_nm[0]: {uniform: [10.0, 15.0]}              # up to the drives' peak torques (Table I)
  kp_nm[1]: {uniform: [25.0, 50.0]}
  kp_nm[2]: {uniform: [2.5, 4.0]}
  kv_nm[0]: {loguniform: [0.1, 30.0]}
  kv_nm[1]: {loguniform: [0.01, 10.0]}
  kv_nm[2]: {loguniform: [0.01, 3.0]}
  alpha_s_per_deg[0]: {loguniform: [0.001, 0.05]}
  alpha_s_per_deg[1]: {loguniform: [0.0005, 0.05]}
  alpha_s_per_deg[2]: {loguniform: [0.0001, 0.05]}
objective: l2_0_5_deg
best: 5
plots: {heatmap: ["kv_nm[0]", "alpha_s_per_deg[0]"]}
