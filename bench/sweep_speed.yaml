# Speed of `rig sweep` (docs/sweeps.md, "Speed"): 1,000 runs of 5 s, HE1 to [45, 45, 90],
# the calibrated plant, one varied gain. Run with --workers 1, --workers 2 and
# --scheduler local --workers 2 into fresh --out folders and compare the runs/s printed.
name: sweep_speed
experiments: [buap_45_45_90]
laws: [he1]
duration_s: 5.0
baseline: false
parameters:
  kv_nm[0]: {linspace: [0.5, 20.0, 1000]}
