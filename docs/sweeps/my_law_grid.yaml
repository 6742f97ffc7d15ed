# docs/your_controller.md, step 7: the tutorial's law (examples/my_law.py) over its own parameters:
# the shoulder's Kp and Kv on the 45/45/90 target, 2 x 2 points + the law's defaults = 5 runs of 5 s.
name: my_law_grid
experiments: [buap_45_45_90]
laws: [examples/my_law.py:FilteredPd]
duration_s: 5.0
parameters:
  kp_nm_per_rad[1]: {values: [1500.0, 3000.0]}
  kv_nms_per_rad[1]: {values: [100.0, 200.0]}
objective: l2_0_5_deg
best: 2
