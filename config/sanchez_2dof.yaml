# The 2-DOF robot of paper 000 under PD and psi. The paper gives no gains, target or
# duration: these are ASSUMED (chosen so both laws settle within 5 s without saturating).
/**:
  ros__parameters:
    robot: sanchez_2dof
controller_node:
  ros__parameters:
    law: psi
    target_deg: [45.0, 45.0]
    pd:
      kp_nm_per_deg: [0.5, 0.5]        # 28.6 N m/rad
      kv_nms_per_deg: [0.1, 0.1]       # 5.7 N m s/rad
    he1: {kp_nm: [0.0, 0.0], kv_nm: [0.0, 0.0], alpha_s_per_deg: [0.0, 0.0]}
    he2: {kp_nm: [0.0, 0.0], kv_nm: [0.0, 0.0], alpha_s_per_deg: [0.0, 0.0]}
    he3: {kp_nm: [0.0, 0.0], kv_nm: [0.0, 0.0], alpha_s_per_deg: [0.0, 0.0]}
    psi:
      kp_nm: [28.6, 28.6]
      kv_nm: [5.7, 5.7]
robot_sim_node:
  ros__parameters:
    substeps: 5
