# Experiment of paper 003, target 2, under the CORRECTED reading of its printed gains:
# q_d = [135, 70, 110] deg from home, 5 s. The printed reading is config/buap_135_70_110.yaml;
# this file differs from it only in the values marked CORRECTED, each found by the misprint
# search (python -m rig.studies.misprints; docs/reproduction.md, "Which reading of the gains").
# Gains: Table II (HE Kp), Table IV (HE Kv, alpha), Table V (PD). ROS 2 parameter file.
/**:
  ros__parameters:
    robot: buap_3dof
controller_node:
  ros__parameters:
    law: he1
    target_deg: [135.0, 70.0, 110.0]
    pd:
      kp_nm_per_deg: [0.09, 0.46, 0.03]
      # CORRECTED: Table V prints kv = [4.0, 10, 0.2]; read as that column x 10^-3 (one
      # misprint of the column's unit or exponent). Evidence: the printed kv hold the base
      # to kp1 q1/kv1 <= 3 deg/s (L2 168 vs 85.7) and break the paper's rule kv_i << kp_i
      # (kv/kp = 44, 22, 6.7); read x 10^-3 they give kv/kp = 0.044, 0.022, 0.0067, no
      # raw torque above a drive's limit, L2 0-5 s 78.5 (-8 %), and kv2 = 0.01, the value
      # Table V prints for [45, 45, 90].
      kv_nms_per_deg: [0.004, 0.01, 0.0002]
    he1:
      kp_nm: [12.0, 32.0, 3.2]
      kv_nm: [9.0, 0.1, 0.1]
      alpha_s_per_deg: [0.01, 0.01, 0.0002]
    he2:
      kp_nm: [12.0, 32.0, 3.2]
      # CORRECTED: Table IV prints kv1 = 50; read as 5.0 (a lost decimal point, or x 10^-1,
      # or the digits swapped). Evidence: 50 N m exceeds the base drive's 15 N m and caps the
      # base near 25 deg/s, so HE2 ends 38 deg short (L2 97 vs 57.7, no rest at 2.5 s); 5.0
      # meets Table VI (62.8, +9 %), the text's rest at 2.5 s and its steady errors, with no
      # raw torque above a drive's limit.
      kv_nm: [5.0, 0.001, 0.15]
      alpha_s_per_deg: [0.02, 0.04, 0.002]
    he3:
      kp_nm: [12.0, 32.0, 3.2]
      kv_nm: [22.0, 0.05, 1.0]
      alpha_s_per_deg: [0.013, 0.01, 0.04]
    psi:
      kp_nm: [0.0, 0.0, 0.0]
      kv_nm: [0.0, 0.0, 0.0]
robot_sim_node:
  ros__parameters:
    substeps: 5
    # The calibrated plant's true gravity [a, b] (config/calibration/buap_3dof.yaml, `rig calibrate`);
    # the controller keeps compensating the printed [1.02, 0.20]. --calibration none: the printed one.
    gravity_nm: [19.592, 1.4974]
