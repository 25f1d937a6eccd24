"""Simulation: a simulator (it publishes /clock) + the suite, use_sim_time true.

    ros2 launch ismpc sim.launch.py [plant:=pybullet|lip] [record:=true bag:=DIR]
        [scenario:=FILE] [namespace:=NS]

plant:=pybullet (default): nao_sim_bridge, the PyBullet NAO behind nao_lola_client's topics
(robot.launch.py starts nao_lola_client instead; the suite include is the same). plant:=lip:
the LIP plant publishes walk/com_state itself (the estimator and whole-body nodes then idle).
With `scenario:=FILE` the scenario_player plays its cmd_vel and pushes; otherwise send Twist on
cmd_vel (e.g. teleop_twist_keyboard).
"""

from launch.actions import DeclareLaunchArgument, IncludeLaunchDescription
from launch.conditions import IfCondition
from launch.launch_description import LaunchDescription
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution, PythonExpression
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare


def generate_launch_description():
    share = FindPackageShare('ismpc')
    config = PathJoinSubstitution([share, 'config'])
    namespace = LaunchConfiguration('namespace')
    scenario = LaunchConfiguration('scenario')
    plant = LaunchConfiguration('plant')
    return LaunchDescription([
        DeclareLaunchArgument('namespace', default_value='',
                              description='namespace of every node and topic'),
        DeclareLaunchArgument('record', default_value='false',
                              description='record every topic but /clock with ros2 bag'),
        DeclareLaunchArgument('bag', default_value='ismpc_bag',
                              description='output directory of the bag (must not exist)'),
        DeclareLaunchArgument('scenario', default_value='',
                              description='scenario file to play (empty: none)'),
        DeclareLaunchArgument('plant', default_value='pybullet',
                              description='simulator: pybullet (the NAO) or lip'),
        # The simulator owns simulated time: it steps on the wall clock and publishes /clock.
        Node(
            package='ismpc', executable='nao_sim_bridge', name='nao_sim_bridge',
            namespace=namespace, output='screen', emulate_tty=True,
            condition=IfCondition(PythonExpression(["'", plant, "' == 'pybullet'"])),
            parameters=[PathJoinSubstitution([config, 'nao_sim_bridge.yaml']),
                        {'use_sim_time': False, 'publish_clock': True}],
        ),
        Node(
            package='ismpc', executable='lip_plant', name='lip_plant', namespace=namespace,
            output='screen', emulate_tty=True,
            condition=IfCondition(PythonExpression(["'", plant, "' == 'lip'"])),
            parameters=[PathJoinSubstitution([config, 'lip_plant.yaml']),
                        {'use_sim_time': False, 'publish_clock': True}],
        ),
        Node(
            package='ismpc', executable='scenario_player', name='scenario_player',
            namespace=namespace, output='screen', emulate_tty=True,
            condition=IfCondition(PythonExpression(["'", scenario, "' != ''"])),
            parameters=[PathJoinSubstitution([config, 'scenario_player.yaml']),
                        {'use_sim_time': True, 'scenario': scenario}],
        ),
        IncludeLaunchDescription(
            PythonLaunchDescriptionSource(PathJoinSubstitution([share, 'launch',
                                                                'suite.launch.py'])),
            launch_arguments={'use_sim_time': 'true', 'namespace': namespace,
                              'record': LaunchConfiguration('record'),
                              'bag': LaunchConfiguration('bag')}.items(),
        ),
    ])
