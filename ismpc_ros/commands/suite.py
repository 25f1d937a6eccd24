"""`ismpc suite`: the suite's nodes composed in one rclpy process, on one executor."""

import argparse

NAME = 'suite'
HELP = ("run the suite's nodes (pybullet plant: state_estimator, gait_planner, whole_body; lip "
        'plant: gait_planner; with --scenario also scenario_player) in one rclpy process on '
        'one executor, as a component container would (needs rclpy: see `ismpc ros-build`)')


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
    """The node specs of a suite and the parameter files (in order) it reads."""
    from ismpc_ros.nodes.gait_planner import GaitPlannerNode
    from ismpc_ros.nodes.scenario_player import ScenarioPlayerNode
    from ismpc_ros.ros.adapter import NodeSpec
    from ismpc_ros.suite import config
    common = {'use_sim_time': bool(use_sim_time)}
    nodes, files = [], []
    if plant == 'pybullet':
        from ismpc_ros.nodes.state_estimator import StateEstimatorNode
        from ismpc_ros.nodes.whole_body import WholeBodyNode
        nodes.append(NodeSpec(StateEstimatorNode, 'state_estimator', common))
        files.append(config.config_file('state_estimator.yaml'))
    nodes.append(NodeSpec(GaitPlannerNode, 'gait_planner', common))
    files.append(config.planner_file(plant))
    if plant == 'pybullet':
        nodes.append(NodeSpec(WholeBodyNode, 'whole_body', common, lifecycle=True))
        files.append(config.config_file('whole_body.yaml'))
    if scenario:
        nodes.append(NodeSpec(ScenarioPlayerNode, 'scenario_player',
                              {**common, 'scenario': str(scenario)}))
        files.append(config.config_file('scenario_player.yaml'))
    return nodes, [str(f) for f in files]


def run(args) -> int:
    """Spin the composed suite until SIGINT/SIGTERM."""
    from ismpc_ros.ros.adapter import run_nodes
    nodes, files = specs(args.plant, args.scenario, args.use_sim_time)
    ros_args = [item for f in files for item in ('--params-file', f)] + list(args.ros_args)
    return run_nodes(nodes, ['ismpc-suite', '--ros-args', *ros_args])
