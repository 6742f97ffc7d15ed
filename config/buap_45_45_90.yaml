# Experiment of paper 003, target 1: q_d = [45, 45, 90] deg from home, 5 s.
# Gains: Table II (HE Kp), Table III (HE Kv, alpha), Table V (PD). ROS 2 parameter file.
# Every array is written with decimal points: ROS parameter files type arrays by their first item.
/**:
  ros__parameters:
    robot: buap_3dof
controller_node:
  ros__parameters:
    law: he1
    target_deg: [45.0, 45.0, 90.0]
    pd:
      kp_nm_per_deg: [0.3, 0.9, 0.045]
      kv_nms_per_deg: [0.0006, 0.01, 0.001]
    he1:
      kp_nm: [12.0, 32.0, 3.2]
      kv_nm: [3.0, 0.5, 0.1]
      alpha_s_per_deg: [0.015, 0.002, 0.0002]
    he2:
      kp_nm: [12.0, 32.0, 3.2]
      kv_nm: [17.0, 1.4, 0.04]
      alpha_s_per_deg: [0.01, 0.001, 0.001]
    he3:
      kp_nm: [12.0, 32.0, 3.2]
      kv_nm: [28.0, 0.32, 2.4]
      alpha_s_per_deg: [0.01, 0.006, 0.004]
    psi:
      kp_nm: [0.0, 0.0, 0.0]
      kv_nm: [0.0, 0.0, 0.0]
robot_sim_node:
  ros__parameters:
    substeps: 5
    # The calibrated plant's true gravity [a, b] (config/calibration/buap_3dof.yaml, `rig calibrate`);
    # the controller keeps compensating the printed [1.02, 0.20]. --calibration none: the printed one.
    gravity_nm: [19.592, 1.4974]
