"""The real NAO: nao_lola_client (the LoLA bridge) + the suite, use_sim_time false.

    ros2 launch ismpc robot.launch.py [record:=true bag:=DIR] [namespace:=NS]

Run on the robot (nao_lola_client talks to LoLA's socket). The suite include is the one of
sim.launch.py: state_estimator (needs nao_lola_client's joint_states, imu and sensors/fsr),
gait_planner and whole_body (a managed node that activates itself, ramping the stiffness up
before it commands). Without imu the estimator holds and the planner reports NO_STATE.
"""

from launch.actions import DeclareLaunchArgument, IncludeLaunchDescription
from launch.launch_description import LaunchDescription
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare


def generate_launch_description():
    share = FindPackageShare('ismpc')
    namespace = LaunchConfiguration('namespace')
    return LaunchDescription([
        DeclareLaunchArgument('namespace', default_value='',
                              description='namespace of every node and topic'),
        DeclareLaunchArgument('record', default_value='false',
                              description='record every topic but /clock with ros2 bag'),
        DeclareLaunchArgument('bag', default_value='ismpc_bag',
                              description='output directory of the bag (must not exist)'),
        Node(package='nao_lola_client', executable='nao_lola_client', name='nao_lola_client',
             namespace=namespace, output='screen'),
        IncludeLaunchDescription(
            PythonLaunchDescriptionSource(PathJoinSubstitution([share, 'launch',
                                                                'suite.launch.py'])),
            launch_arguments={'use_sim_time': 'false', 'namespace': namespace,
                              'record': LaunchConfiguration('record'),
                              'bag': LaunchConfiguration('bag')}.items(),
        ),
    ])
