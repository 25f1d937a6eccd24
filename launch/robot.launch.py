"""The real NAO: nao_lola_client (the LoLA bridge) and the walking nodes, on wall time.

    ros2 launch ismpc robot.launch.py [record:=true [bag:=DIR]] [namespace:=NS]

Run on the robot (nao_lola_client talks to LoLA's socket). The nodes are those of
sim.launch.py plant:=pybullet with nao_lola_client in place of nao_sim_bridge: state_estimator
(needs nao_lola_client's joint_states, imu and sensors/fsr), gait_planner (gait_planner.yaml)
and whole_body, which measures the robot before it commands (it ramps the stiffness from the
reported sensors/joint_stiffnesses once joint states arrive). Without imu the estimator holds
and the planner reports NO_STATE. Without the nao_lola_client package the launch stops with an
error before any node starts.
"""

from launch.actions import OpaqueFunction
from launch.launch_description import LaunchDescription

from ismpc_ros.suite import launch as suite_launch


def generate_launch_description():
    return LaunchDescription([*suite_launch.robot_arguments(),
                              OpaqueFunction(function=suite_launch.robot_actions)])
