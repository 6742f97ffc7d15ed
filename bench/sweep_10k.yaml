# 10,000 runs of 5 s (issue 7's target: under 2 minutes on this 2-core machine):
# HE1 to [45, 45, 90] deg, a 100 × 100 grid of the shoulder's Kp and Kv.
#   rig sweep bench/sweep_10k.yaml --out /tmp/sweep10k --workers 2
name: sweep_10k
experiments: [buap_45_45_90]
laws: [he1]
duration_s: 5.0
baseline: false
parameters:
  kp_nm[1]: {linspace: [20.0, 60.0, 100]}
  kv_nm[1]: {linspace: [1.0, 20.0, 100]}
