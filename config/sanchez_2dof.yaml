# The 2-DOF robot of paper 000 under PD and psi. The paper gives no gains, target or
# duration: these are ASSUMED (docs/reproduction.md, "The 2-DOF rig of paper 000"):
# - from home to q_d = [90, 60] deg in 5 s (the window of paper 003), T = 2.5 ms;
# - the same gains for both laws, Kp = 57.3 N m/rad and Kv = 28.6 N m s/rad
#   (1.0 N m/deg and 0.5 N m s/deg for the PD; psi takes rad and rad/s);
# - a heavily damped PD (Kv^2 / (Kp m22) ~ 10): psi's damping term saturates at
#   sqrt(2) Kv above ~1 rad/s, which is what lets psi beat PD (by ~19 %; paper 21.6 %).
# Both drives saturate (50 N m, ASSUMED) for the first ~0.03 s only.
/**:
  ros__parameters:
    robot: sanchez_2dof
controller_node:
  ros__parameters:
    law: psi
    target_deg: [90.0, 60.0]
    pd:
      kp_nm_per_deg: [1.0, 1.0]
      kv_nms_per_deg: [0.5, 0.5]
    he1: {kp_nm: [0.0, 0.0], kv_nm: [0.0, 0.0], alpha_s_per_deg: [0.0, 0.0]}
    he2: {kp_nm: [0.0, 0.0], kv_nm: [0.0, 0.0], alpha_s_per_deg: [0.0, 0.0]}
    he3: {kp_nm: [0.0, 0.0], kv_nm: [0.0, 0.0], alpha_s_per_deg: [0.0, 0.0]}
    psi:
      kp_nm: [57.29578, 57.29578]
      kv_nm: [28.64789, 28.64789]
robot_sim_node:
  ros__parameters:
    substeps: 5
