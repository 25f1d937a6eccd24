"""Simulation: a simulated plant (it publishes /clock) and the walking nodes, on sim time.

    ros2 launch ismpc sim.launch.py [plant:=pybullet|lip] [scenario:=FILE]
        [bridge_startup:=standing|limp] [bridge_accelerometer:=sim|lola]
        [record:=true [bag:=DIR]] [namespace:=NS]

plant:=pybullet (default): nao_sim_bridge, the PyBullet NAO behind nao_lola_client's topics,
and the suite of robot.launch.py (state_estimator, gait_planner with gait_planner.yaml,
whole_body). plant:=lip: lip_plant and gait_planner (gait_planner_lip.yaml) only, as
`ismpc walk --plant lip`: the LIP plant publishes walk/com_state itself, and its com_height and
periods are read from the planner's file. With scenario:=FILE the scenario_player plays its
cmd_vel and pushes (and its `planner:` section overrides the planner's parameters); otherwise
send Twist on cmd_vel. bridge_startup:=limp bridge_accelerometer:=lola make the simulated NAO
start as the real driver does (limp, held upright until the legs are stiff) and report LoLA's
accelerometer sign (a scenario's `bridge:` section sets the same; an argument wins); the
planner walks on cmd_vel once whole_body has stood the robot up (walk/ready). An unknown
plant or bridge value, a bridge argument with plant:=lip, a scenario that does not load or
record:=true without rosbag2 stops the launch with an error before any node starts
(ismpc_ros.suite.launch).
"""

from launch.actions import OpaqueFunction
from launch.launch_description import LaunchDescription

from ismpc_ros.suite import launch as suite_launch


def generate_launch_description():
    return LaunchDescription([*suite_launch.sim_arguments(),
                              OpaqueFunction(function=suite_launch.sim_actions)])
