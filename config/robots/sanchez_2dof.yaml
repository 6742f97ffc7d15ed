# The 2-DOF robot of paper 000 (docs/model.md §3), parameters of its eq. (28).
name: sanchez_2dof
model: sanchez_2dof
sample_period_s: 0.0025          # ASSUMED: the paper gives none; the 3-DOF rig's beat
joints:
  names: [base, arm]
  torque_limit_nm: [50.0, 50.0]                 # ASSUMED: the paper gives no actuator data
  counts_per_rev: [2621440, 2621440]            # ASSUMED: same encoders as the 3-DOF rig
  position_min_deg: [-180.0, -150.0]            # ASSUMED
  position_max_deg: [180.0, 150.0]
# nominal_gravity_nm is left out: the controller compensates g = [0, g0 m2 lc2 sin(beta) sin q2]
# derived from the parameters below (14.14 N m), i.e. a perfectly known gravity.
physical:
  g0_m_per_s2: 9.81
  m1_kg: 1.618
  m2_kg: 3.236
  I1_kgm2: 0.809
  I2_kgm2: 0.809
  l1_m: 1.0
  l2_m: 1.0
  lc1_m: 0.54
  lc2_m: 0.63
  alpha_deg: 60.0
  beta_deg: 45.0
friction:                        # ASSUMED: light viscous damping only
  viscous_nms_per_rad: [0.1, 0.1]
  coulomb_nm: [0.0, 0.0]
  static_nm: [0.0, 0.0]
  stribeck_velocity_rad_per_s: [0.01, 0.01]
