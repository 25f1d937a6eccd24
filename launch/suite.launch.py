"""The suite's nodes, shared by sim.launch.py and robot.launch.py (they differ by one include).

Arguments: use_sim_time, namespace, record (true: `ros2 bag record` every topic but /clock to
`bag`, MCAP), bag.
"""

from launch.actions import DeclareLaunchArgument, ExecuteProcess
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare

from launch import LaunchDescription


def generate_launch_description():
    config = PathJoinSubstitution([FindPackageShare('ismpc'), 'config'])
    use_sim_time = ParameterValue(LaunchConfiguration('use_sim_time'), value_type=bool)
    namespace = LaunchConfiguration('namespace')
    return LaunchDescription([
        DeclareLaunchArgument('use_sim_time', default_value='false',
                              description='run on /clock (true in simulation)'),
        DeclareLaunchArgument('namespace', default_value='',
                              description='namespace of every suite node and topic'),
        DeclareLaunchArgument('record', default_value='false',
                              description='record every topic but /clock with ros2 bag'),
        DeclareLaunchArgument('bag', default_value='ismpc_bag',
                              description='output directory of the recorded bag'),
        Node(
            package='ismpc', executable='gait_planner', name='gait_planner',
            namespace=namespace, output='screen', emulate_tty=True,
            parameters=[PathJoinSubstitution([config, 'gait_planner.yaml']),
                        {'use_sim_time': use_sim_time}],
        ),
        ExecuteProcess(
            condition=IfCondition(LaunchConfiguration('record')),
            cmd=['ros2', 'bag', 'record', '--all', '--exclude-regex', '^/clock$',
                 '--storage', 'mcap', '--output', LaunchConfiguration('bag'),
                 '--use-sim-time'],
            output='screen',
        ),
    ])
