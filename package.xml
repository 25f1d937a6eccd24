<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ismpc</name>
  <version>0.1.0</version>
  <description>
    Intrinsically Stable MPC gait generation (Scianca et al. 2016) for the NAO humanoid: the
    suite's messages, the gait planner and LIP plant nodes, launch files and parameters.
  </description>
  <maintainer email="ismpc@example.com">ismpc developers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>ament_cmake_python</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <!-- Message dependencies of msg_defs/*.msg. -->
  <depend>builtin_interfaces</depend>
  <depend>geometry_msgs</depend>
  <depend>std_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>
  <!-- Nodes, launch and recording. -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ros2bag</exec_depend>
  <exec_depend>rosbag2_storage_mcap</exec_depend>
  <!-- The real robot's driver (robot.launch.py) and its message types. -->
  <exec_depend>nao_lola_client</exec_depend>
  <exec_depend>nao_lola_sensor_msgs</exec_depend>
  <exec_depend>nao_lola_command_msgs</exec_depend>
  <!-- Python libraries that have rosdep keys. -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- Rigid-body model of the whole-body controller (ismpc_core.wholebody); pip name `pin`. -->
  <exec_depend>pinocchio</exec_depend>
  <!--
    pip-only Python dependencies (no rosdep key; install with
    `pip install osqp rosbags pybullet`, see setup.py):
      osqp      the QP solver of ismpc_core
      rosbags   the standalone runtime's message types and bag writer, and the bag reader of
                `ismpc bag-info` / `ismpc plot` (MCAP included)
      pybullet  the simulator bridge (ismpc_sim_bridge)
    Tests only: `pip install mcap catkin-pkg colcon-core colcon-ros` (the test extra of setup.py).
  -->

  <test_depend>ament_cmake_pytest</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>launch_testing</test_depend>
  <test_depend>launch_testing_ros</test_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
