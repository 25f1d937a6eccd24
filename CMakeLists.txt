# ROS 2 (Jazzy) build of the ismpc package: the suite's messages (msg_defs/), the Python packages,
# the node executables, launch files and parameters. The pip build (setup.py) is separate.
cmake_minimum_required(VERSION 3.8)
project(ismpc)

find_package(ament_cmake REQUIRED)
find_package(ament_cmake_python REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(std_msgs REQUIRED)

# rosidl takes the interface kind from the parent folder name (msg/X.msg), so the files of
# msg_defs/ are copied to <build>/msg/ and passed as "<absolute base>:<relative path>" tuples.
set(ismpc_MESSAGES CoMState Footstep FootstepPlan MpcStatus Push)
set(ismpc_INTERFACE_TUPLES "")
foreach(_msg IN LISTS ismpc_MESSAGES)
  configure_file(
    "${CMAKE_CURRENT_SOURCE_DIR}/msg_defs/${_msg}.msg"
    "${CMAKE_CURRENT_BINARY_DIR}/msg/${_msg}.msg"
    COPYONLY)
  list(APPEND ismpc_INTERFACE_TUPLES "${CMAKE_CURRENT_BINARY_DIR}:msg/${_msg}.msg")
endforeach()

rosidl_generate_interfaces(${PROJECT_NAME}
  ${ismpc_INTERFACE_TUPLES}
  DEPENDENCIES builtin_interfaces geometry_msgs std_msgs
)

# Python packages (rosidl generates the `ismpc` Python module; none of ours carries that name).
# `ismpc ros-build` (the pip route) turns this off: there pip has installed them already, and a
# second copy on the path would shadow an editable install.
option(ISMPC_INSTALL_PYTHON "install ismpc_core, ismpc_ros and ismpc_sim_bridge" ON)
if(ISMPC_INSTALL_PYTHON)
  ament_python_install_package(ismpc_core)
  ament_python_install_package(ismpc_ros)
  ament_python_install_package(ismpc_sim_bridge)
endif()

# Node executables, so that `ros2 run ismpc <node>` finds them.
install(PROGRAMS
  scripts/gait_planner
  scripts/lip_plant
  scripts/nao_sim_bridge
  scripts/robot_state
  scripts/scenario_player
  scripts/state_estimator
  scripts/walk_visualizer
  scripts/whole_body
  DESTINATION lib/${PROJECT_NAME}
)

install(DIRECTORY launch config DESTINATION share/${PROJECT_NAME})

if(BUILD_TESTING)
  find_package(ament_cmake_pytest REQUIRED)
  ament_add_pytest_test(test_ros test/ros
    WORKING_DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}"
    TIMEOUT 600
  )
endif()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
