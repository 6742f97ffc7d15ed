# Experiment of paper 003, target 2: q_d = [135, 70, 110] deg from home, 5 s.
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
      kv_nms_per_deg: [4.0, 10.0, 0.2]
    he1:
      kp_nm: [12.0, 32.0, 3.2]
      kv_nm: [9.0, 0.1, 0.1]
      alpha_s_per_deg: [0.01, 0.01, 0.0002]
    he2:
      kp_nm: [12.0, 32.0, 3.2]
      kv_nm: [50.0, 0.001, 0.15]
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
