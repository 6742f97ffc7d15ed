# Plant calibration of buap_3dof, written by `rig calibrate` (rig/studies/calibrate.py); do not edit by hand.
# friction: the robot file's friction section to use; gravity_nm: the plant's TRUE gravity
# coefficients [a, b] of g2 = a sin q2 + b sin(q2+q3), g3 = b sin(q2+q3) (robot_sim_node's
# gravity_nm parameter; null = the printed one). The controller keeps compensating the
# printed [1.02, 0.20]. The robot file's friction and the experiment files' gravity_nm hold these
# values (the calibrated rig is the default); uncalibrated: the MODEL plant (docs/model.md §1.8)
# that --calibration none runs (gravity_nm null: the printed one).
robot: buap_3dof
reading: gravity
friction:
  viscous_nms_per_rad: [6.84, 15.53, 0.81]
  coulomb_nm: [0.25241, 0.0, 0.0]
  static_nm: [0.25241, 0.0, 0.0]
  stribeck_velocity_rad_per_s: [0.01, 0.01, 0.01]
gravity_nm: [19.592, 1.4974]
fit:
  method: scipy.optimize.least_squares (trf, bounded), relative residuals of PD steady errors
  free_parameters: {gravity_a_nm: 19.592, gravity_b_nm: 1.4974, coulomb_base_nm: 0.25241}
  bounds:
    coulomb_nm_max: [3.0, 15.0, 2.56]
    gravity_a_nm: [1.02, 24.3]
    gravity_b_nm: [0.2, 4.66]
  target2_weight: 0.25
  pd_45_45_90:
    emulated_steady_error_deg: [0.8364950674508833, 12.519931621423925, 28.770617317706108]
    paper_steady_error_deg: [0.8108, 11.9658, 27.1879]
    residual_pct: [3.169100573616594, 4.630961752861702, 5.8214033364331526]
  pd_135_70_110_static:
    rest_error_deg: [2.804555555555556, 29.085947023608927, 40.54155216896705]
    paper_steady_error_deg: [18.0, 39.0, 54.0]
    residual_pct: [-84.41913580246914, -25.420648657413007, -24.923051538949906]
  validation_45_45_90:
    he1:
      l2_0_5_deg: 25.910445652190823
      paper_l2_0_5_deg: 25.67
      l2_0_5_rel_pct: 0.9366795956011753
      steady_error_deg: [-0.03191071616488017, 0.8419014211198714, 0.5950406533933681]
      paper_steady_error_deg: [0.001, 0.399, 0.113]
    he2:
      l2_0_5_deg: 26.500123308994326
      paper_l2_0_5_deg: 25.64
      l2_0_5_rel_pct: 3.3546150896814453
      steady_error_deg: [-0.007777875539801471, 0.42319934471807164, 0.2942640227545684]
      paper_steady_error_deg: [0.001, 0.385, 0.096]
    he3:
      l2_0_5_deg: 28.102586577379405
      paper_l2_0_5_deg: 27.79
      l2_0_5_rel_pct: 1.1248167591918268
      steady_error_deg: [-0.006934998470860876, 0.28265269027033335, 0.19540531359632923]
      paper_steady_error_deg: [0.009, 0.298, 0.076]
    pd:
      l2_0_5_deg: 38.474387032790666
      paper_l2_0_5_deg: 37.7
      l2_0_5_rel_pct: 2.0540770100548
      steady_error_deg: [0.8364950674508833, 12.519931621423925, 28.770617317706108]
      paper_steady_error_deg: [0.8108, 11.9658, 27.1879]
    score_rms_pct: 2.0985266361026076
  stored_prediction:
    config: buap_45_45_90
    law: pd
    substeps: 5
    steady_error_deg: [0.8364950766974175, 12.519931620094123, 28.770617711972523]
    l2_0_5_deg: 38.47438822101685
    l2_4_5_deg: 31.38786265818272
uncalibrated:
  friction:
    viscous_nms_per_rad: [6.84, 15.53, 0.81]
    coulomb_nm: [0.244, 11.54, 1.369]
    static_nm: [0.244, 11.54, 1.369]
    stribeck_velocity_rad_per_s: [0.01, 0.01, 0.01]
  gravity_nm: null
alternatives:
  friction:
    parameters: {coulomb_base_nm: 0.25132, coulomb_shoulder_nm: 12.03, coulomb_elbow_nm: 1.3985}
    pd_45_45_90_residual_pct: [3.170517756061443, 4.677880770234628, 2.5573446663023214]
    pd_135_70_110_static_residual_pct: [-84.48641975308642, -32.94314381270904, -13.672839506172837]
    validation_score_rms_pct: 13.282365694216425
