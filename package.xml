<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>dd_rig</name>
  <version>0.1.0</version>
  <description>Emulator of the BUAP 3-DOF direct-drive arm rig: plant, encoder estimator and
    regulator nodes on the rig's 400 Hz beat, with recording and analysis tools.</description>
  <maintainer email="dev@dd-rig.local">dd_rig developers</maintainer>
  <license>Apache-2.0</license>

  <!-- Every run and test dependency, by its rosdep key (ros/rosdistro rosdep/python.yaml,
       jazzy/distribution.yaml). requirements.txt installs the same from PyPI for `make`.
       dask[distributed] and pyarrow (rig sweep's cluster and Parquet tables) have no rosdep
       key; they come from requirements.txt only. -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>mcap-ros2-support</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pytest-timeout</test_depend>
  <test_depend>python3-psutil</test_depend>
  <test_depend>python3-rosbags-pip</test_depend>
  <test_depend>pinocchio</test_depend>
  <test_depend>python3-colcon-common-extensions</test_depend>
  <test_depend>python3-ruff-pip</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
