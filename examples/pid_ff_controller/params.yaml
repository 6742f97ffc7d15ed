# ROS 2 parameter file of examples/pid_ff_controller/pid_ff_controller.py.
# Gains tuned on the emulated BUAP arm (config/robots/buap_3dof.yaml): within 0.25 deg of the
# target 1 s after a switch from HE1 at [45, 45, 90] deg (test/system/test_external_controller.py).
pid_ff_controller:
  ros__parameters:
    robot_file: config/robots/buap_3dof.yaml
    target_deg: [30.0, 60.0, 60.0]
    kp_nm_per_rad: [100.0, 400.0, 40.0]
    ki_nm_per_rad_s: [50.0, 400.0, 60.0]
    kd_nms_per_rad: [5.0, 40.0, 2.0]
