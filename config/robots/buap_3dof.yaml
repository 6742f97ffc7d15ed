# The 3-DOF direct-drive arm of BUAP (paper 003; docs/model.md §1).
# One place for the rig's facts: joint names, actuator limits, encoders, the
# nominal model the controller compensates, and the plant's physical parameters.
# Lines marked ASSUMED are not in the papers (docs/model.md §1.7–1.8 and §4 explain each guess).
name: buap_3dof
model: buap_3dof                 # dynamics class in robot_sim_node/dynamics.py
sample_period_s: 0.0025          # Table I / Section V: 400 Hz
joints:
  names: [base, shoulder, elbow]
  torque_limit_nm: [15.0, 50.0, 4.0]            # Table I, peak torque
  counts_per_rev: [2621440, 4096000, 2621440]   # Table I, encoder resolution
  position_min_deg: [-180.0, -150.0, -150.0]    # ASSUMED travel (targets must lie inside)
  position_max_deg: [180.0, 150.0, 150.0]
# Gravity the controller compensates (the paper's printed g(q)):
# g = [0, c[0] sin q2 + c[1] sin(q2+q3), c[1] sin(q2+q3)]  [N m]
nominal_gravity_nm: [1.02, 0.20]
physical:                        # ASSUMED nominal set (docs/model.md §1.7, "Nominal parameters")
  g0_m_per_s2: 9.81
  l2_m: 0.5
  l3_m: 0.5
  m2_kg: 8.0
  m3_kg: 0.95
  # lc2, lc3 are derived from nominal_gravity_nm so that the plant's gravity equals it exactly.
  I1_kgm2: 0.15
  I2_kgm2: [1.423274, 1.473274, 0.03]     # x, y (pitch axis), z (along the link), about the CoM
  I3_kgm2: [0.095916, 0.098916, 0.002]
# The plant's friction: the CALIBRATED rig (`rig calibrate`'s gravity reading,
# config/calibration/buap_3dof.yaml; docs/reproduction.md "Calibration"): base Coulomb only,
# the experiment files give the plant the calibrated true gravity (robot_sim_node.gravity_nm).
# The uncalibrated MODEL friction (docs/model.md §1.8) is the calibration file's
# `uncalibrated` section; `--calibration none` runs it. A test keeps these equal to the fit.
friction:                        # ASSUMED: viscous and Stribeck as docs/model.md §1.8
  viscous_nms_per_rad: [6.84, 15.53, 0.81]
  coulomb_nm: [0.25241, 0.0, 0.0]
  static_nm: [0.25241, 0.0, 0.0]
  stribeck_velocity_rad_per_s: [0.01, 0.01, 0.01]
