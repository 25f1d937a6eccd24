"""The suite's nodes, shared by sim.launch.py and robot.launch.py (they differ by one include).

state_estimator, gait_planner and whole_body: everything between the robot's nao_lola topics
(joint_states, imu, sensors/*, effectors/*) and cmd_vel.

Arguments: use_sim_time, namespace, record (true: `ros2 bag record` every topic but /clock to
`bag`, MCAP), bag.
"""

from launch.actions import DeclareLaunchArgument, ExecuteProcess
from launch.conditions import IfCondition
from launch.launch_description import LaunchDescription
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution, PythonExpression
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare

# Every topic but /clock (topics only: Jazzy's --all adds service events), MCAP storage.
RECORD_COMMAND = ['ros2', 'bag', 'record', '--all-topics', '--exclude-regex', '^/clock$',
                  '--storage', 'mcap', '--output']


def _record_condition(record, use_sim_time, sim: bool) -> IfCondition:
    """record is true and use_sim_time is `sim` (launch booleans: true/false, 1/0, ...)."""
    def truth(value):
        return ["('", value, "'.lower() in ('true', '1', 'yes', 'on'))"]
    return IfCondition(PythonExpression(
        [*truth(record), ' and ', '' if sim else 'not ', *truth(use_sim_time)]))


def generate_launch_description():
    config = PathJoinSubstitution([FindPackageShare('ismpc'), 'config'])
    use_sim_time = LaunchConfiguration('use_sim_time')
    namespace = LaunchConfiguration('namespace')
    record = LaunchConfiguration('record')
    bag = LaunchConfiguration('bag')
    return LaunchDescription([
        DeclareLaunchArgument('use_sim_time', default_value='false',
                              description='run on /clock (true in simulation)'),
        DeclareLaunchArgument('namespace', default_value='',
                              description='namespace of every suite node and topic'),
        DeclareLaunchArgument('record', default_value='false',
                              description='record every topic but /clock with ros2 bag'),
        DeclareLaunchArgument('bag', default_value='ismpc_bag',
                              description='output directory of the recorded bag (must not exist)'),
        # joint_states + imu + sensors/fsr -> walk/com_state, odom, /tf
        Node(
            package='ismpc', executable='state_estimator', name='state_estimator',
            namespace=namespace, output='screen', emulate_tty=True,
            parameters=[PathJoinSubstitution([config, 'state_estimator.yaml']),
                        {'use_sim_time': ParameterValue(use_sim_time, value_type=bool)}],
        ),
        Node(
            package='ismpc', executable='gait_planner', name='gait_planner',
            namespace=namespace, output='screen', emulate_tty=True,
            parameters=[PathJoinSubstitution([config, 'gait_planner.yaml']),
                        {'use_sim_time': ParameterValue(use_sim_time, value_type=bool)}],
        ),
        # walk/com_ref + walk/footsteps + joint_states -> effectors/joint_{positions,stiffnesses}
        Node(
            package='ismpc', executable='whole_body', name='whole_body',
            namespace=namespace, output='screen', emulate_tty=True,
            parameters=[PathJoinSubstitution([config, 'whole_body.yaml']),
                        {'use_sim_time': ParameterValue(use_sim_time, value_type=bool)}],
        ),
        # Simulation: stamp with /clock. On the robot there is no /clock, and --use-sim-time
        # would record nothing, so the wall-clock recorder runs instead.
        ExecuteProcess(
            condition=_record_condition(record, use_sim_time, sim=True),
            cmd=[*RECORD_COMMAND, bag, '--use-sim-time'], output='screen',
        ),
        ExecuteProcess(
            condition=_record_condition(record, use_sim_time, sim=False),
            cmd=[*RECORD_COMMAND, bag], output='screen',
        ),
    ])
