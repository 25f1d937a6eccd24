"""`ismpc suite`: the suite's nodes composed in one rclpy process, on one executor."""

import argparse

NAME = 'suite'
HELP = ("run the suite's nodes (pybullet plant: state_estimator, gait_planner, whole_body; lip "
        'plant: gait_planner; with --scenario also scenario_player) in one rclpy process on '
        'one executor, as a component container would (needs rclpy: see `ismpc ros-build`)')


# a node process (`ros2 launch`, the rclpy walk's composed layout, stop it with a signal)
EXIT_STOPPED = ('  0    also when stopped by SIGINT, SIGTERM or SIGHUP (a node process: what\n'
                '       ros2 launch expects of one)')


def add_arguments(parser) -> None:
    """Arguments of `ismpc suite`."""
    parser.add_argument('--plant', choices=['pybullet', 'lip'], default='pybullet',
                        help='which suite: pybullet = the robot, lip = the LIP plant')
    parser.add_argument('--scenario', default=None,
                        help='also play this scenario file (scenario_player)')
    parser.add_argument('--use-sim-time', action='store_true',
                        help='every node on /clock (simulation)')
    parser.add_argument('--ros-args', dest='ros_args', nargs=argparse.REMAINDER, default=[],
                        help='further ROS arguments (--params-file, -p name:=value, ...), '
                             'applied after the shipped parameter files')


def specs(plant: str, scenario: str | None, use_sim_time: bool) -> tuple[list, list[str]]:
    """The node specs of a suite (`ismpc_ros.suite.description.suite`, without its plant and
    viewers) and the parameter files (in order) it reads."""
    from ismpc_ros.ros.adapter import NodeSpec
    from ismpc_ros.suite import description
    from ismpc_ros.suite.graph import node_class
    common = {'use_sim_time': bool(use_sim_time)}
    nodes, files = [], []
    suite = description.suite(plant, scenario=bool(scenario), viewers=False)
    # the player last, as it starts publishing once created
    for n in sorted(suite, key=lambda n: n.role == description.PLAYER):
        if n.role == description.PLANT:
            continue
        parameters = {**common, 'scenario': str(scenario)} \
            if n.role == description.PLAYER else common
        nodes.append(NodeSpec(node_class(n.executable), n.name, {**n.parameters, **parameters},
                              lifecycle=n.lifecycle))
        files += [str(f) for f in n.files]
    return nodes, files


def run(args) -> int:
    """Spin the composed suite until SIGINT/SIGTERM/SIGHUP (then 0). A node that refuses to
    start (a parameter out of range, a malformed scenario: logged as FATAL) is bad input, 2
    (`run_nodes`' 1, the code of a node executable)."""
    from ismpc_ros.ros.adapter import run_nodes
    nodes, files = specs(args.plant, args.scenario, args.use_sim_time)
    ros_args = [item for f in files for item in ('--params-file', f)] + list(args.ros_args)
    code = run_nodes(nodes, ['ismpc-suite', '--ros-args', *ros_args])
    return 2 if code == 1 else code
