# docs/sweeps.md, step 2: HE3 around the best point of step 1 (he_random.yaml, point 34),
# a grid over the shoulder's and the elbow's Kp, each point run with 3 seeds of the
# run-to-run influences `rig reproduce` uses: 2 targets x (paper's gains + 12 points) x 3 seeds = 78 runs.
name: he3_grid
experiments: [buap_45_45_90, buap_135_70_110]
laws: [he3]
duration_s: 5.0
calibration: auto
influences: {q0_dither_counts: 1.0, friction_variation: 0.02, torque_noise_frac: 0.002}
seeds: {start: 0, count: 3}
parameters:
  kp_nm[1]: {values: [30.0, 36.0, 42.0, 48.0]}
  kp_nm[2]: {values: [3.2, 3.5, 3.8]}
  # held at step 1's best point (rounded): one value each
  kp_nm[0]: {values: [14.8]}
  kv_nm[0]: {values: [0.14]}
  kv_nm[1]: {values: [0.14]}
  kv_nm[2]: {values: [0.24]}
  alpha_s_per_deg[0]: {values: [0.011]}
  alpha_s_per_deg[1]: {values: [0.0016]}
  alpha_s_per_deg[2]: {values: [0.0012]}
objective: l2_0_5_deg
best: 3
plots: {heatmap: ["kp_nm[1]", "kp_nm[2]"], index: [l2_0_5_deg, l2_4_5_deg]}
