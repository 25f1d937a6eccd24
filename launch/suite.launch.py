"""The walking nodes alone, for a robot driver or a simulator started apart.

    ros2 launch ismpc suite.launch.py [use_sim_time:=true] [record:=true [bag:=DIR]]
        [namespace:=NS]

state_estimator, gait_planner (gait_planner.yaml, the NAO's) and whole_body: everything
between the robot's nao_lola topics (joint_states, imu, sensors/*, effectors/*) and cmd_vel.
use_sim_time:=true when the driver publishes /clock (e.g. `ros2 run ismpc nao_sim_bridge
--ros-args -p publish_clock:=true`); the bag is then stamped in sim time too.
"""

from launch.actions import OpaqueFunction
from launch.launch_description import LaunchDescription

from ismpc_ros.suite import launch as suite_launch


def generate_launch_description():
    return LaunchDescription([*suite_launch.suite_arguments(),
                              OpaqueFunction(function=suite_launch.suite_actions)])
