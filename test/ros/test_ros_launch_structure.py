"""The launch files' structure and refusals, evaluated here without ROS.

`launch` and `launch_ros` are not installable in CI, so they are replaced by stand-ins that
only record what they are constructed with. The launch files (launch/*.launch.py) declare
their arguments and hand the rest to one OpaqueFunction of `ismpc_ros.suite.launch`;
the tests call that function with a stand-in launch context (the arguments' values), as
launch does at launch time, and check what it starts: the nodes, their parameter files and
overrides, the recorder and its exit handler, and what it refuses (it raises before returning
any node). test_ros_launch.py runs the files with the real launch where it is installed.
"""

import importlib.util
from pathlib import Path
import re
import stat
import sys
import types

import pytest
import yaml

REPO = Path(__file__).resolve().parents[2]
MODULE = 'ismpc_ros.suite.launch'
LAUNCH_MODULES = {
    'launch': [],
    'launch.actions': ['DeclareLaunchArgument', 'ExecuteProcess', 'LogInfo', 'OpaqueFunction',
                       'RegisterEventHandler'],
    'launch.event_handlers': ['OnProcessExit'],
    'launch.launch_description': ['LaunchDescription'],
    'launch_ros': [],
    'launch_ros.actions': ['Node'],
}
EXPECTED_ARGUMENTS = {
    'sim.launch.py': ['plant', 'scenario', 'bridge_startup', 'bridge_accelerometer', 'namespace',
                      'record', 'bag'],
    'robot.launch.py': ['namespace', 'record', 'bag'],
    'suite.launch.py': ['use_sim_time', 'namespace', 'record', 'bag'],
}
SUITE = ['state_estimator', 'gait_planner', 'whole_body', 'walk_visualizer', 'robot_state']


class Recorded:
    """What a stand-in class was constructed with."""

    def __init__(self, *args, **kwargs):
        self.args = args
        self.kwargs = kwargs

    def __repr__(self):
        return f'{type(self).__name__}{self.args}{self.kwargs}'


def kind(entity) -> str:
    return type(entity).__name__


class Context:
    """The part of launch's LaunchContext the action functions use; records what is read."""

    class _Configurations(dict):
        def __init__(self, values):
            super().__init__(values)
            self.read = set()

        def __getitem__(self, key):
            self.read.add(key)
            return super().__getitem__(key)

    def __init__(self, values: dict, is_shutdown: bool = False):
        self.launch_configurations = self._Configurations(values)
        self.is_shutdown = is_shutdown


@pytest.fixture
def raw_stubs(monkeypatch):
    """Install the stand-ins; yields the freshly imported ismpc_ros.suite.launch."""
    for name, classes in LAUNCH_MODULES.items():
        module = types.ModuleType(name)
        for cls in classes:
            setattr(module, cls, type(cls, (Recorded,), {}))
        monkeypatch.setitem(sys.modules, name, module)
    monkeypatch.delitem(sys.modules, MODULE, raising=False)
    module = importlib.import_module(MODULE)
    yield module
    sys.modules.pop(MODULE, None)  # built on the stand-ins: never leave it to other tests
    import ismpc_ros.suite
    if getattr(ismpc_ros.suite, 'launch', None) is module:
        del ismpc_ros.suite.launch


@pytest.fixture
def stubs(raw_stubs, monkeypatch):
    """raw_stubs, the robot's driver package taken as installed (ament_index is absent in CI;
    its check is tested apart)."""
    monkeypatch.setattr(raw_stubs, 'check_driver_package', lambda: None)
    return raw_stubs


@pytest.fixture
def fake_ros2(tmp_path, monkeypatch):
    """A `ros2` on PATH whose `bag record --help` offers MCAP (what record:=true checks up
    front)."""
    bin_dir = tmp_path / 'bin'
    bin_dir.mkdir()
    ros2 = bin_dir / 'ros2'
    ros2.write_text('#!/bin/sh\n[ "$1 $2 $3" = "bag record --help" ] && '
                    'echo "  -s {mcap,sqlite3}, --storage {mcap,sqlite3}"\nexit 0\n')
    ros2.chmod(ros2.stat().st_mode | stat.S_IXUSR)
    monkeypatch.setenv('PATH', str(bin_dir))
    return ros2


@pytest.fixture
def no_ros2(tmp_path, monkeypatch):
    empty = tmp_path / 'empty_bin'
    empty.mkdir()
    monkeypatch.setenv('PATH', str(empty))


def load(file_name: str):
    """Import a launch file (against the stand-ins); returns its LaunchDescription stand-in."""
    path = REPO / 'launch' / file_name
    spec = importlib.util.spec_from_file_location(file_name.replace('.', '_'), path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.generate_launch_description()


def declared(description) -> dict:
    """{name: DeclareLaunchArgument kwargs}, in declaration order."""
    return {a.args[0]: a.kwargs for a in description.args[0]
            if kind(a) == 'DeclareLaunchArgument'}


def defaults(description) -> dict:
    return {name: kwargs['default_value'] for name, kwargs in declared(description).items()}


def actions_of(description, **arguments) -> list:
    """What the file's OpaqueFunction returns for these arguments (over the defaults)."""
    (opaque,) = [a for a in description.args[0] if kind(a) == 'OpaqueFunction']
    unknown = set(arguments) - set(declared(description))
    assert not unknown, f'not arguments of this file: {unknown}'
    context = Context({**defaults(description), **arguments})
    return opaque.kwargs['function'](context)


def nodes_of(actions) -> dict:
    return {n.kwargs['executable']: n for n in actions if kind(n) == 'Node'}


def parameters(node) -> tuple[Path, dict]:
    """(parameter file, overrides) of a node started with one file and one dict."""
    file, overrides = node.kwargs['parameters']
    return Path(file), overrides


def planner_file_values(name: str) -> dict:
    content = yaml.safe_load((REPO / 'config' / name).read_text())
    (entry,) = content.values()
    return entry['ros__parameters']['planner']


# --- arguments -------------------------------------------------------------------------------

@pytest.mark.parametrize('file_name', sorted(EXPECTED_ARGUMENTS))
def test_each_file_declares_exactly_the_arguments_it_honours(stubs, fake_ros2, tmp_path,
                                                             file_name):
    description = load(file_name)
    assert list(declared(description)) == EXPECTED_ARGUMENTS[file_name]
    for name, kwargs in declared(description).items():
        assert kwargs.get('description'), name
    # every declared argument is read when it matters (record:=true reads bag, a scenario
    # is loaded): none is listed and then ignored or overridden
    arguments = {'record': 'true', 'bag': str(tmp_path / 'new_bag')}
    if 'scenario' in declared(description):
        arguments['scenario'] = str(REPO / 'config' / 'scenarios' / 'straight.yaml')
    (opaque,) = [a for a in description.args[0] if kind(a) == 'OpaqueFunction']
    context = Context({**defaults(description), **arguments})
    opaque.kwargs['function'](context)
    assert context.launch_configurations.read == set(declared(description))


def test_each_file_hands_its_arguments_to_its_own_action_function(stubs):
    for file_name, function in (('sim.launch.py', stubs.sim_actions),
                                ('robot.launch.py', stubs.robot_actions),
                                ('suite.launch.py', stubs.suite_actions)):
        entities = load(file_name).args[0]
        assert [kind(e) for e in entities] == \
            ['DeclareLaunchArgument'] * len(EXPECTED_ARGUMENTS[file_name]) + ['OpaqueFunction']
        assert entities[-1].kwargs['function'] is function


def test_plant_has_choices_one_per_planner_file(stubs):
    from ismpc_ros.suite.description import PLANNER_FILES
    plant = declared(load('sim.launch.py'))['plant']
    assert plant['choices'] == ['pybullet', 'lip'] == list(PLANNER_FILES)
    assert plant['default_value'] == 'pybullet'
    for name in PLANNER_FILES.values():
        assert (REPO / 'config' / name).is_file()


def test_defaults_record_nothing_and_use_no_namespace(stubs):
    for file_name in EXPECTED_ARGUMENTS:
        values = defaults(load(file_name))
        assert (values['record'], values['namespace'], values['bag']) == \
            ('false', '', 'ismpc_bag')
    assert defaults(load('suite.launch.py'))['use_sim_time'] == 'false'


# --- what each configuration starts ------------------------------------------------------

def test_sim_pybullet_runs_the_bridge_and_the_suite_on_sim_time(stubs):
    actions = actions_of(load('sim.launch.py'))
    nodes = nodes_of(actions)
    assert list(nodes) == ['nao_sim_bridge', *SUITE]
    assert all(kind(a) == 'Node' for a in actions)  # no scenario_player, no recorder
    file, overrides = parameters(nodes['nao_sim_bridge'])
    assert file == REPO / 'config' / 'nao_sim_bridge.yaml'
    # it is the clock, held at 0 until the five suite nodes subscribe /clock
    assert overrides == {'use_sim_time': False, 'publish_clock': True,
                         'wait_for_clock_subscribers': 5}
    for name in SUITE:
        file, overrides = parameters(nodes[name])
        expected = 'gait_planner.yaml' if name == 'gait_planner' else f'{name}.yaml'
        assert file == REPO / 'config' / expected, name
        assert overrides == {'use_sim_time': True}, name
    for node in nodes.values():
        assert node.kwargs['package'] == 'ismpc'
        assert node.kwargs['name'] == node.kwargs['executable']


def test_sim_lip_runs_the_lip_plant_and_the_planner_only(stubs):
    nodes = nodes_of(actions_of(load('sim.launch.py'), plant='lip'))
    # as `ismpc walk --plant lip`
    assert list(nodes) == ['lip_plant', 'gait_planner', 'walk_visualizer']
    file, overrides = parameters(nodes['gait_planner'])
    assert file == REPO / 'config' / 'gait_planner_lip.yaml'
    assert overrides == {'use_sim_time': True}
    file, overrides = parameters(nodes['lip_plant'])
    assert file == REPO / 'config' / 'lip_plant.yaml'
    planner = planner_file_values('gait_planner_lip.yaml')
    # the plant's pendulum is the planner's, read from the planner's file at launch time
    assert overrides == {'com_height': planner['com_height'],
                         'reference_period': planner['sampling_period'],
                         'integration_period': planner['sampling_period'],
                         'use_sim_time': False, 'publish_clock': True,
                         'wait_for_clock_subscribers': 2}   # planner, visualizer
    assert planner['state_feedback_position'] == 1.0  # the LIP's file, not the robot's


def test_the_plant_waits_for_every_node_on_sim_time_the_launch_starts(stubs, fake_ros2,
                                                                        tmp_path):
    scenario = REPO / 'config' / 'scenarios' / 'straight.yaml'
    for plant, expected in (('pybullet', 5 + 1 + 1), ('lip', 2 + 1 + 1)):
        nodes = nodes_of(actions_of(load('sim.launch.py'), plant=plant, scenario=str(scenario),
                                    record='true', bag=str(tmp_path / f'bag_{plant}')))
        plant_node = nodes['nao_sim_bridge' if plant == 'pybullet' else 'lip_plant']
        # the suite (or the planner), the scenario_player and the recorder
        assert parameters(plant_node)[1]['wait_for_clock_subscribers'] == expected, plant


def test_the_lip_plant_follows_whatever_the_planner_file_says(stubs, monkeypatch, tmp_path):
    from ismpc_ros.suite import config
    folder = tmp_path / 'config'
    folder.mkdir()
    for path in (REPO / 'config').glob('*.yaml'):
        text = path.read_text()
        if path.name == 'gait_planner_lip.yaml':
            values = planner_file_values(path.name)
            text = text.replace(f"com_height: {values['com_height']}", 'com_height: 0.3')
            assert 'com_height: 0.3' in text
        (folder / path.name).write_text(text)
    monkeypatch.setenv(config.CONFIG_DIR_ENV, str(folder))
    nodes = nodes_of(actions_of(load('sim.launch.py'), plant='lip', namespace='robot'))
    assert parameters(nodes['gait_planner'])[0] == folder / 'gait_planner_lip.yaml'
    assert parameters(nodes['lip_plant'])[1]['com_height'] == 0.3


@pytest.mark.parametrize('plant', ['pybullet', 'lip'])
def test_sim_plays_a_scenario_only_when_given(stubs, plant, tmp_path, monkeypatch):
    sim = load('sim.launch.py')
    assert 'scenario_player' not in nodes_of(actions_of(sim, plant=plant))
    monkeypatch.chdir(REPO / 'config')
    nodes = nodes_of(actions_of(sim, plant=plant, scenario='scenarios/straight.yaml'))
    file, overrides = parameters(nodes['scenario_player'])
    assert file == REPO / 'config' / 'scenario_player.yaml'
    # relative to where launch runs, handed to the node as an absolute path
    assert overrides == {'use_sim_time': True,
                         'scenario': str(REPO / 'config' / 'scenarios' / 'straight.yaml')}


def test_a_scenarios_planner_section_reaches_the_planner_and_the_lip(stubs, tmp_path):
    scenario = tmp_path / 'tall.yaml'
    scenario.write_text('duration: 2.0\nplanner: {com_height: 0.27}\n'
                        'commands:\n  - {t: 0.0, vx: 0.05}\n')
    nodes = nodes_of(actions_of(load('sim.launch.py'), plant='lip', scenario=str(scenario)))
    assert parameters(nodes['gait_planner'])[1] == {'planner.com_height': 0.27,
                                                    'use_sim_time': True}
    assert parameters(nodes['lip_plant'])[1]['com_height'] == 0.27
    nodes = nodes_of(actions_of(load('sim.launch.py'), scenario=str(scenario)))
    assert parameters(nodes['gait_planner'])[1]['planner.com_height'] == 0.27


def test_robot_runs_nao_lola_client_and_the_suite_on_wall_time(stubs):
    nodes = nodes_of(actions_of(load('robot.launch.py'), namespace='nao'))
    assert list(nodes) == ['nao_lola_client', *SUITE]
    driver = nodes['nao_lola_client']
    assert (driver.kwargs['package'], driver.kwargs['namespace']) == ('nao_lola_client', 'nao')
    for name in SUITE:
        file, overrides = parameters(nodes[name])
        assert file.parent == REPO / 'config'
        assert overrides == {'use_sim_time': False}
        assert nodes[name].kwargs['namespace'] == 'nao'
    assert parameters(nodes['gait_planner'])[0].name == 'gait_planner.yaml'


def test_sim_with_pybullet_and_the_robot_share_the_suite(stubs):
    sim = nodes_of(actions_of(load('sim.launch.py')))
    robot = nodes_of(actions_of(load('robot.launch.py')))
    for name in SUITE:
        assert parameters(sim[name])[0] == parameters(robot[name])[0]
        assert parameters(sim[name])[1] == {'use_sim_time': True}
        assert parameters(robot[name])[1] == {'use_sim_time': False}


def test_no_launch_overrides_the_whole_body_nodes_measure_first_rule(stubs):
    # the whole-body node ramps only after it has measured the robot; a launch that set its
    # initial stiffness or activation would bypass that on the real robot
    for file_name, arguments in (('sim.launch.py', {}), ('robot.launch.py', {}),
                                 ('suite.launch.py', {'use_sim_time': 'true'})):
        whole_body = nodes_of(actions_of(load(file_name), **arguments))['whole_body']
        assert set(parameters(whole_body)[1]) == {'use_sim_time'}, file_name


@pytest.mark.parametrize('use_sim_time, expected', [('false', False), ('true', True),
                                                    ('True', True), ('0', False)])
def test_suite_runs_the_suite_on_the_clock_it_is_told(stubs, use_sim_time, expected):
    nodes = nodes_of(actions_of(load('suite.launch.py'), use_sim_time=use_sim_time))
    assert list(nodes) == SUITE
    for node in nodes.values():
        assert parameters(node)[1] == {'use_sim_time': expected}


@pytest.mark.parametrize('file_name, arguments', [
    ('sim.launch.py', {'plant': 'pybullet'}), ('sim.launch.py', {'plant': 'lip'}),
    ('robot.launch.py', {}), ('suite.launch.py', {})])
def test_namespace_reaches_every_node(stubs, file_name, arguments):
    nodes = nodes_of(actions_of(load(file_name), namespace='robot', **arguments))
    assert nodes and {n.kwargs['namespace'] for n in nodes.values()} == {'robot'}


# --- recording --------------------------------------------------------------------------------

@pytest.mark.parametrize('file_name, arguments, sim_time', [
    ('sim.launch.py', {}, True), ('sim.launch.py', {'plant': 'lip'}, True),
    ('robot.launch.py', {}, False),
    ('suite.launch.py', {'use_sim_time': 'true'}, True), ('suite.launch.py', {}, False)])
def test_record_runs_ros2_bag_record_and_watches_it(stubs, fake_ros2, tmp_path, file_name,
                                                    arguments, sim_time):
    bag = str(tmp_path / 'walk_bag')
    actions = actions_of(load(file_name), record='True', bag=bag, **arguments)
    (recorder,) = [a for a in actions if kind(a) == 'ExecuteProcess']
    cmd = recorder.kwargs['cmd']
    assert cmd[:3] == ['ros2', 'bag', 'record']
    assert cmd[cmd.index('--output') + 1] == bag
    assert cmd[cmd.index('--storage') + 1] == 'mcap'
    assert cmd[cmd.index('--exclude-regex') + 1] == '^/clock$'
    assert '--all-topics' in cmd
    # stamped with /clock in simulation; on the robot there is no /clock
    assert ('--use-sim-time' in cmd) is sim_time
    (handler,) = [a for a in actions if kind(a) == 'RegisterEventHandler']
    (on_exit,) = handler.args
    assert kind(on_exit) == 'OnProcessExit'
    assert on_exit.kwargs['target_action'] is recorder
    assert actions.index(recorder) > max(actions.index(n) for n in nodes_of(actions).values())


def test_a_recorder_that_dies_mid_run_stops_the_launch(stubs, fake_ros2, tmp_path):
    actions = actions_of(load('sim.launch.py'), record='true', bag='b')
    (handler,) = [a for a in actions if kind(a) == 'RegisterEventHandler']
    on_exit = handler.args[0].kwargs['on_exit']

    def exited(returncode, shutting_down=False):
        return on_exit(types.SimpleNamespace(returncode=returncode),
                       Context({}, is_shutdown=shutting_down))
    (died,) = exited(1)
    assert kind(died) == 'OpaqueFunction'  # an action that raises: launch stops, exit code 1
    with pytest.raises(stubs.RecorderError) as error:
        died.kwargs['function'](Context({}), *died.kwargs['args'])
    assert 'exited with code 1' in str(error.value) and 'bag b' in str(error.value)
    for quiet in (exited(0), exited(0, shutting_down=True), exited(-15, shutting_down=True)):
        assert [kind(a) for a in quiet] == ['LogInfo']  # stopping anyway: only say how
    assert 'may be incomplete' in exited(-15, shutting_down=True)[0].kwargs['msg']


# --- refusals: raised before any node is returned ----------------------------------------

@pytest.mark.parametrize('file_name', sorted(EXPECTED_ARGUMENTS))
def test_record_without_ros2_on_path_is_refused(stubs, no_ros2, file_name):
    with pytest.raises(stubs.LaunchArgumentError, match='no `ros2` on PATH'):
        actions_of(load(file_name), record='true')
    assert actions_of(load(file_name))  # not recording: runs


@pytest.mark.parametrize('script, message', [
    # ros2cli from its sources (the pip route): no `bag` verb
    ('echo "ros2: error: argument Call `ros2 <command> -h`: invalid choice: \'bag\'" >&2\n'
     'exit 2\n', 'needs rosbag2, but `ros2 bag record --help` failed (ros2: error: argument'),
    # rosbag2 without its MCAP plugin
    ('echo "  -s {sqlite3}, --storage {sqlite3}"\nexit 0\n', 'offers no mcap storage'),
])
def test_record_without_rosbag2_is_refused(stubs, fake_ros2, script, message):
    fake_ros2.write_text('#!/bin/sh\n' + script)
    with pytest.raises(stubs.LaunchArgumentError, match=re.escape(message)):
        actions_of(load('sim.launch.py'), record='true')


def test_record_into_an_existing_bag_is_refused(stubs, fake_ros2, tmp_path):
    (tmp_path / 'old').mkdir()
    with pytest.raises(stubs.LaunchArgumentError, match='old exists'):
        actions_of(load('sim.launch.py'), record='true', bag=str(tmp_path / 'old'))
    with pytest.raises(stubs.LaunchArgumentError, match='bag:= directory'):
        actions_of(load('sim.launch.py'), record='true', bag='')


@pytest.mark.parametrize('file_name, name', [('sim.launch.py', 'record'),
                                             ('robot.launch.py', 'record'),
                                             ('suite.launch.py', 'use_sim_time')])
def test_a_boolean_that_is_not_one_is_refused(stubs, file_name, name):
    with pytest.raises(stubs.LaunchArgumentError, match=f'{name}:=yes please is not a boolean'):
        actions_of(load(file_name), **{name: 'yes please'})


@pytest.mark.parametrize('content, message', [
    (None, 'cannot read scenario file'),
    ('duration: 5.0\ncommands:\n  - {t: 0.0, vxx: 0.1}\n', 'unknown key'),
    ('duration: -1.0\n', 'duration'),
    ('duration: 5.0\nplanner: {no_such_field: 1}\n', 'no_such_field'),
])
def test_a_bad_scenario_stops_the_launch_before_any_node(stubs, tmp_path, content, message):
    path = tmp_path / 'scenario.yaml'
    if content is not None:
        path.write_text(content)
    for plant in ('pybullet', 'lip'):
        with pytest.raises(stubs.LaunchArgumentError) as error:
            actions_of(load('sim.launch.py'), plant=plant, scenario=str(path))
        assert str(error.value).startswith(f'scenario:={path}: ')
        assert message in str(error.value) and str(path) in str(error.value)


def test_an_unknown_plant_is_refused_even_past_launchs_choices(stubs):
    with pytest.raises(stubs.LaunchArgumentError, match='plant:=gazebo'):
        actions_of(load('sim.launch.py'), plant='gazebo')


def test_a_missing_parameter_file_is_refused(stubs, monkeypatch, tmp_path):
    from ismpc_ros.suite import config
    monkeypatch.setenv(config.CONFIG_DIR_ENV, str(tmp_path))  # an empty folder
    for file_name in EXPECTED_ARGUMENTS:
        with pytest.raises(stubs.LaunchArgumentError, match='does not exist'):
            actions_of(load(file_name))


def test_robot_checks_its_driver_before_any_node(stubs, monkeypatch):
    def missing():
        raise stubs.LaunchArgumentError('no nao_lola_client')
    monkeypatch.setattr(stubs, 'check_driver_package', missing)
    with pytest.raises(stubs.LaunchArgumentError, match='no nao_lola_client'):
        actions_of(load('robot.launch.py'))


def test_the_driver_check_names_the_missing_package(raw_stubs, monkeypatch, tmp_path):
    pytest.importorskip('ament_index_python')
    monkeypatch.setenv('AMENT_PREFIX_PATH', str(tmp_path))  # no package at all
    with pytest.raises(raw_stubs.LaunchArgumentError, match='nao_lola_client package'):
        actions_of(load('robot.launch.py'))


@pytest.mark.parametrize('plant', ['pybullet', 'lip'])
def test_sim_starts_the_suite_description(stubs, plant):
    from ismpc_ros.suite import description
    scenario = str(REPO / 'config' / 'scenarios' / 'straight.yaml')
    nodes = nodes_of(actions_of(load('sim.launch.py'), plant=plant, scenario=scenario))
    wanted = description.suite(plant, scenario=True)
    assert list(nodes) == [n.executable for n in wanted if n.role == description.PLANT] + \
        [n.executable for n in wanted if n.role in (description.SUITE, description.VIEWER)] + \
        ['scenario_player']
    for n in wanted:
        assert parameters(nodes[n.executable])[0] == n.files[0]


@pytest.mark.parametrize('file_name', ['robot.launch.py', 'suite.launch.py'])
def test_the_robot_runs_the_suite_description_without_a_plant(stubs, file_name):
    from ismpc_ros.suite import description
    nodes = nodes_of(actions_of(load(file_name)))
    nodes.pop('nao_lola_client', None)
    assert list(nodes) == [n.executable for n in description.suite(None)]


def test_a_scenarios_bridge_section_reaches_the_bridge(stubs, tmp_path):
    scenario = tmp_path / 'limp.yaml'
    scenario.write_text('duration: 2.0\nbridge: {startup: limp, accelerometer: lola}\n')
    nodes = nodes_of(actions_of(load('sim.launch.py'), scenario=str(scenario)))
    overrides = parameters(nodes['nao_sim_bridge'])[1]
    assert (overrides['startup'], overrides['accelerometer']) == ('limp', 'lola')
    assert overrides['publish_clock'] is True
    nodes = nodes_of(actions_of(load('sim.launch.py'), scenario=str(scenario), plant='lip'))
    assert 'startup' not in parameters(nodes['lip_plant'])[1]


def test_the_bridge_options_are_launch_arguments_of_the_bridge_node(stubs, tmp_path):
    # ros2 launch ismpc sim.launch.py bridge_startup:=limp bridge_accelerometer:=lola
    arguments = declared(load('sim.launch.py'))
    for key in ('startup', 'accelerometer'):
        assert arguments[f'bridge_{key}']['default_value'] == ''  # not given: unchanged
    nodes = nodes_of(actions_of(load('sim.launch.py'), bridge_startup='limp',
                                bridge_accelerometer='lola'))
    overrides = parameters(nodes['nao_sim_bridge'])[1]
    assert (overrides['startup'], overrides['accelerometer']) == ('limp', 'lola')
    assert overrides['publish_clock'] is True
    # they are the bridge's own parameters of those names
    from ismpc_ros.nodes.nao_sim_bridge import NaoSimBridgeParameters
    fields = NaoSimBridgeParameters.__dataclass_fields__
    assert fields['startup'].default == 'standing' and fields['accelerometer'].default == 'sim'
    # not given: the bridge's file and defaults (nothing overridden)
    overrides = parameters(nodes_of(actions_of(load('sim.launch.py')))['nao_sim_bridge'])[1]
    assert 'startup' not in overrides and 'accelerometer' not in overrides
    # over a scenario's bridge: section, an argument given wins, an empty one leaves it
    scenario = tmp_path / 'limp.yaml'
    scenario.write_text('duration: 2.0\nbridge: {startup: limp, accelerometer: lola}\n')
    nodes = nodes_of(actions_of(load('sim.launch.py'), scenario=str(scenario),
                                bridge_accelerometer='sim'))
    overrides = parameters(nodes['nao_sim_bridge'])[1]
    assert (overrides['startup'], overrides['accelerometer']) == ('limp', 'sim')


@pytest.mark.parametrize('arguments, refusal', [
    ({'bridge_startup': 'floppy'}, r"bridge_startup:=floppy is not one of \['standing', 'limp'\]"),
    ({'bridge_accelerometer': 'LOLA'}, r'bridge_accelerometer:=LOLA is not one of'),
    ({'bridge_startup': 'limp', 'plant': 'lip'}, r'bridge_startup:=limp is for the simulated NAO'),
])
def test_a_bridge_argument_that_cannot_be_honoured_is_refused_before_any_node(stubs, arguments,
                                                                             refusal):
    with pytest.raises(stubs.LaunchArgumentError, match=refusal):
        actions_of(load('sim.launch.py'), **arguments)
