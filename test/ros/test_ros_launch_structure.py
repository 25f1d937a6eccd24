"""The launch files' structure, evaluated here without ROS.

`launch` and `launch_ros` are replaced by stand-ins that only record what the launch files build
(actions, their arguments, substitutions), and a tiny evaluator resolves LaunchConfiguration,
PythonExpression, PathJoinSubstitution and FindPackageShare, so the argument wiring, the
conditions and the node set are checked on the dev machine; the launch_testing test
(test_ros_launch.py) runs them for real where ROS is installed.
"""

import importlib.util
from pathlib import Path
import sys
import types

import pytest

REPO = Path(__file__).resolve().parents[2]
LAUNCH_MODULES = {
    'launch': [],
    'launch.actions': ['DeclareLaunchArgument', 'ExecuteProcess', 'IncludeLaunchDescription',
                       'GroupAction'],
    'launch.conditions': ['IfCondition', 'UnlessCondition'],
    'launch.launch_description': ['LaunchDescription'],
    'launch.launch_description_sources': ['PythonLaunchDescriptionSource'],
    'launch.substitutions': ['LaunchConfiguration', 'PathJoinSubstitution', 'PythonExpression',
                             'EnvironmentVariable', 'TextSubstitution'],
    'launch_ros': [],
    'launch_ros.actions': ['Node'],
    'launch_ros.parameter_descriptions': ['ParameterValue'],
    'launch_ros.substitutions': ['FindPackageShare'],
}


class Recorded:
    """What a stand-in class was constructed with."""

    def __init__(self, *args, **kwargs):
        self.args = args
        self.kwargs = kwargs

    def __repr__(self):
        return f'{type(self).__name__}{self.args}{self.kwargs}'


@pytest.fixture
def load_launch(monkeypatch):
    """Import a launch file against the stand-ins; returns its LaunchDescription stand-in."""
    for name, classes in LAUNCH_MODULES.items():
        module = types.ModuleType(name)
        for cls in classes:
            setattr(module, cls, type(cls, (Recorded,), {}))
        monkeypatch.setitem(sys.modules, name, module)

    def load(file_name: str):
        path = REPO / 'launch' / file_name
        spec = importlib.util.spec_from_file_location(file_name.replace('.', '_'), path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module.generate_launch_description()
    return load


def resolve(value, context: dict):
    """A substitution's value under launch configurations `context`."""
    kind = type(value).__name__
    if isinstance(value, str):
        return value
    if isinstance(value, (list, tuple)):
        return ''.join(resolve(v, context) for v in value)
    if kind == 'LaunchConfiguration':
        return context[value.args[0]]
    if kind == 'PythonExpression':
        return str(eval(resolve(value.args[0], context)))  # noqa: S307 (launch does the same)
    if kind == 'PathJoinSubstitution':
        return '/'.join(resolve(v, context) for v in value.args[0])
    if kind == 'FindPackageShare':
        return f'<share:{value.args[0]}>'
    if kind == 'ParameterValue':
        return resolve(value.args[0], context)
    raise AssertionError(f'unexpected substitution {value!r}')


def condition_holds(action, context: dict) -> bool:
    condition = action.kwargs.get('condition')
    if condition is None:
        return True
    truth = resolve(condition.args[0], context).lower() in ('true', '1')
    return truth if type(condition).__name__ == 'IfCondition' else not truth


def entities(description):
    return list(description.args[0])


def declared(description) -> dict:
    return {a.args[0]: a.kwargs.get('default_value', '') for a in entities(description)
            if type(a).__name__ == 'DeclareLaunchArgument'}


def of_kind(description, kind: str) -> list:
    return [a for a in entities(description) if type(a).__name__ == kind]


def test_suite_records_with_sim_time_only_in_simulation(load_launch):
    suite = load_launch('suite.launch.py')
    defaults = declared(suite)
    assert set(defaults) == {'use_sim_time', 'namespace', 'record', 'bag'}
    recorders = of_kind(suite, 'ExecuteProcess')
    for record, sim_time, expected in (('false', 'true', None), ('false', 'false', None),
                                       ('true', 'true', True), ('true', 'false', False),
                                       ('True', 'True', True)):
        context = {**defaults, 'record': record, 'use_sim_time': sim_time, 'bag': 'out_bag'}
        running = [r for r in recorders if condition_holds(r, context)]
        if expected is None:
            assert running == []
            continue
        (recorder,) = running
        cmd = [resolve(part, context) for part in recorder.kwargs['cmd']]
        assert cmd[:3] == ['ros2', 'bag', 'record']
        assert cmd[cmd.index('--output') + 1] == 'out_bag'
        assert cmd[cmd.index('--storage') + 1] == 'mcap'
        assert cmd[cmd.index('--exclude-regex') + 1] == '^/clock$'
        assert ('--use-sim-time' in cmd) is expected


def test_suite_runs_the_planner_with_its_parameter_file(load_launch):
    suite = load_launch('suite.launch.py')
    (planner,) = [n for n in of_kind(suite, 'Node') if n.kwargs['executable'] == 'gait_planner']
    context = {**declared(suite), 'use_sim_time': 'true', 'namespace': 'robot'}
    assert (planner.kwargs['package'], planner.kwargs['executable']) == ('ismpc', 'gait_planner')
    assert resolve(planner.kwargs['namespace'], context) == 'robot'
    files, overrides = planner.kwargs['parameters']
    assert resolve(files, context) == '<share:ismpc>/config/gait_planner.yaml'
    assert resolve(overrides['use_sim_time'], context) == 'true'
    assert (REPO / 'config' / 'gait_planner.yaml').is_file()


@pytest.mark.parametrize('file_name, sim_time, driver', [
    ('sim.launch.py', 'true', ('ismpc', 'lip_plant')),
    ('robot.launch.py', 'false', ('nao_lola_client', 'nao_lola_client')),
])
def test_sim_and_robot_differ_by_the_driver_and_share_the_suite(load_launch, file_name,
                                                                  sim_time, driver):
    description = load_launch(file_name)
    defaults = declared(description)
    assert {'namespace', 'record', 'bag'} <= set(defaults)
    assert defaults['record'] == 'false'
    (include,) = of_kind(description, 'IncludeLaunchDescription')
    source = include.args[0]
    context = {**defaults, 'namespace': 'robot', 'record': 'true', 'bag': 'b'}
    assert resolve(source.args[0], context) == '<share:ismpc>/launch/suite.launch.py'
    passed = {key: resolve(value, context) for key, value in include.kwargs['launch_arguments']}
    assert passed == {'use_sim_time': sim_time, 'namespace': 'robot', 'record': 'true',
                      'bag': 'b'}
    suite_arguments = set(declared(load_launch('suite.launch.py')))
    assert set(passed) <= suite_arguments
    nodes = {(n.kwargs['package'], n.kwargs['executable']): n
             for n in of_kind(description, 'Node')}
    assert driver in nodes
    assert resolve(nodes[driver].kwargs['namespace'], context) == 'robot'


def test_sim_plays_a_scenario_only_when_given_and_the_plant_is_the_clock(load_launch):
    sim = load_launch('sim.launch.py')
    defaults = declared(sim)
    nodes = {n.kwargs['executable']: n for n in of_kind(sim, 'Node')}
    player = nodes['scenario_player']
    assert not condition_holds(player, defaults)
    context = {**defaults, 'scenario': '/tmp/walk.yaml'}
    assert condition_holds(player, context)
    files, overrides = player.kwargs['parameters']
    assert resolve(overrides['scenario'], context) == '/tmp/walk.yaml'
    assert overrides['use_sim_time'] is True
    plant_files, plant_overrides = nodes['lip_plant'].kwargs['parameters']
    assert resolve(plant_files, context) == '<share:ismpc>/config/lip_plant.yaml'
    assert plant_overrides == {'use_sim_time': False, 'publish_clock': True}


def test_sim_runs_the_pybullet_robot_by_default_and_the_lip_on_request(load_launch):
    sim = load_launch('sim.launch.py')
    defaults = declared(sim)
    assert defaults['plant'] == 'pybullet'
    nodes = {n.kwargs['executable']: n for n in of_kind(sim, 'Node')}
    assert condition_holds(nodes['nao_sim_bridge'], defaults)
    assert not condition_holds(nodes['lip_plant'], defaults)
    lip = {**defaults, 'plant': 'lip'}
    assert condition_holds(nodes['lip_plant'], lip)
    assert not condition_holds(nodes['nao_sim_bridge'], lip)
    files, overrides = nodes['nao_sim_bridge'].kwargs['parameters']
    assert resolve(files, defaults) == '<share:ismpc>/config/nao_sim_bridge.yaml'
    assert overrides == {'use_sim_time': False, 'publish_clock': True}


def test_the_suite_holds_estimator_planner_and_whole_body(load_launch):
    suite = load_launch('suite.launch.py')
    executables = [n.kwargs['executable'] for n in of_kind(suite, 'Node')]
    assert executables == ['state_estimator', 'gait_planner', 'whole_body']
    for name in executables:
        assert (REPO / 'config' / f'{name}.yaml').is_file()
