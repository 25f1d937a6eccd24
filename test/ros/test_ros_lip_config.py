"""The LIP plant's own planner file, and the LIP plant's pendulum taken from it everywhere."""

import dataclasses
import logging

from ismpc_core.planner import GaitPlannerConfig
from ismpc_ros.nodes.gait_planner import PLANNER_PREFIX, GaitPlannerNodeParameters
from ismpc_ros.params.files import load_ros_parameters
from ismpc_ros.runtime import Runtime
from ismpc_ros.suite import description
from ismpc_ros.suite.graph import NodeSpec, build_graph, load_graph

# the paper's loop and pendulum; the robot's file also has the measured NAO sole (its width and
# the stance of its centres), its timing, command limits and step box, and its disturbance
# feedback; the LIP the planner's defaults
LIP_KEYS = {'com_height', 'state_feedback_position', 'state_feedback_velocity',
            'foot_separation', 'sole_width', 'step_duration', 'double_support_duration',
            'horizon_duration', 'velocity_average_samples', 'max_forward_velocity',
            'max_lateral_velocity', 'step_length_forward',
            'step_length_backward', 'feedback_mode', 'feedback_delay',
            'feedback_deadband_position', 'feedback_bias_time_constant',
            'heading_feedback_gain',
            # the robot's OSQP cap (200 iterations, issue 28's worst tick); the LIP walk keeps
            # the core default, the paper's results to the last digit
            'osqp_max_iter',
            # the robot's staggered closing step of an urgent stop (a silent teleop stands a
            # step sooner); the LIP walk has no such stop in its scenarios' results
            'stop_stagger'}


def _planner_config(parameters: dict) -> GaitPlannerConfig:
    return GaitPlannerConfig.from_dict({k[len(PLANNER_PREFIX):]: v for k, v in
                                        parameters.items() if k.startswith(PLANNER_PREFIX)})


# the command shaping the LIP file switches off (the paper's steps; the robot's file has the
# node defaults): with these the node hands cmd_vel to the planner as it did before it had any
SHAPING_OFF = {'max_linear_acceleration': 0.0, 'max_linear_deceleration': 0.0,
               'max_angular_acceleration': 0.0, 'max_angular_deceleration': 0.0,
               'velocity_limit_exponent': 0.0}
# and the wait for walk/ready: the LIP plant has no whole_body node to stand a robot up
NO_WHOLE_BODY = {'wait_for_ready': False}


def _node_values(parameters: dict) -> dict:
    return {k: v for k, v in parameters.items() if not k.startswith(PLANNER_PREFIX)}


def test_the_lip_planner_file_is_the_papers_loop_and_otherwise_the_robots(repo):
    lip = load_ros_parameters(description.planner_file('lip'), 'gait_planner')
    robot = load_ros_parameters(description.planner_file('pybullet'), 'gait_planner')
    assert description.planner_file('lip') == repo / 'config' / 'gait_planner_lip.yaml'
    lip_config, robot_config = _planner_config(lip), _planner_config(robot)
    assert lip_config.state_feedback_position == lip_config.state_feedback_velocity == 1.0
    assert lip_config.com_height == 0.26 and lip_config.delay_compensation
    assert robot_config.feedback_mode == 'disturbance' and robot_config.com_height == 0.25
    differ = {f.name for f in dataclasses.fields(GaitPlannerConfig)
              if getattr(lip_config, f.name) != getattr(robot_config, f.name)}
    assert differ == LIP_KEYS
    assert _node_values(lip) == {**_node_values(robot), **SHAPING_OFF, **NO_WHOLE_BODY}
    assert robot['wait_for_ready'] is True  # the robot's (simulated or real) waits


def test_the_lip_planner_file_is_what_ismpc_walk_plant_lip_ran_with_before_it(repo):
    # `ismpc walk --plant lip` used the planner's and the nodes' defaults; with this file it
    # plans the same (every scenario of config/scenarios walks the same to the last digit)
    lip = load_ros_parameters(description.planner_file('lip'), 'gait_planner')
    assert _planner_config(lip) == GaitPlannerConfig()
    defaults = dataclasses.replace(GaitPlannerNodeParameters(), **SHAPING_OFF,
                                   **NO_WHOLE_BODY)
    assert all(getattr(defaults, k) == v for k, v in _node_values(lip).items())
    plant = load_ros_parameters(repo / 'config' / 'lip_plant.yaml', 'lip_plant')
    overrides = description.lip_plant_overrides(lip)
    assert overrides == {'com_height': 0.26, 'reference_period': 0.01,
                         'integration_period': 0.01}
    # the pendulum is not in the plant's own file: it can only come from the planner's
    assert not set(overrides) & set(plant)


def test_the_lip_graph_takes_the_plants_pendulum_from_the_planner_file(repo, tmp_path):
    spec = load_graph(repo / 'launch' / 'lip_sim.graph.yaml')
    nodes = {n.name: n.parameters for n in spec.nodes}
    assert _planner_config(nodes['gait_planner']).state_feedback_position == 1.0
    assert nodes['lip_plant']['com_height'] == 0.26
    assert nodes['lip_plant']['reference_period'] == 0.01
    # with the robot's planner file the plant follows it too (0.25): they cannot differ
    graph = tmp_path / 'graph.yaml'
    graph.write_text(
        'nodes:\n'
        f'  - {{executable: lip_plant, parameters: {{com_height: 0.3, mass: 4.0}}}}\n'
        f'  - {{executable: gait_planner, parameter_files: '
        f'[{repo / "config" / "gait_planner.yaml"}]}}\n'
        f'  - {{executable: lip_plant, name: other, namespace: elsewhere}}\n')
    nodes = {n.name: n.parameters for n in load_graph(graph).nodes}
    assert nodes['lip_plant']['com_height'] == 0.25 and nodes['lip_plant']['mass'] == 4.0
    assert 'com_height' not in nodes['other']  # no planner in its namespace


def test_the_lip_graph_walks_a_scenario_without_a_com_height_error(repo, caplog):
    spec = load_graph(repo / 'launch' / 'lip_sim.graph.yaml')
    player = NodeSpec('scenario_player', 'scenario_player', '', {
        'scenario': str(repo / 'config' / 'scenarios' / 'walk_and_stop.yaml')})
    runtime = Runtime()
    try:
        with caplog.at_level(logging.WARNING, logger='ismpc'):
            nodes = build_graph(runtime, dataclasses.replace(spec, nodes=(player,) + spec.nodes))
            runtime.run(until=4.0)
    finally:
        runtime.close()
    plant, planner = nodes['lip_plant'], nodes['gait_planner']
    assert not plant.fallen and plant.state[0, 0] > 0.15  # walking at 0.08 m/s since 1 s
    assert planner.last_output.status == 0
    assert not [r for r in caplog.records if r.levelno >= logging.WARNING], \
        [r.getMessage() for r in caplog.records]
