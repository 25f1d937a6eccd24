"""One description of the suite (`ismpc_ros.suite.description`): every way of running it runs
the nodes it names with the files it names."""

from pathlib import Path

import pytest

from ismpc_core.scenario import load_scenario
from ismpc_ros.suite import config, description

REPO = Path(__file__).resolve().parents[2]
STRAIGHT = REPO / 'config' / 'scenarios' / 'straight.yaml'


def _names(nodes, roles) -> list[str]:
    return [n.name for n in nodes if n.role in roles]


@pytest.mark.parametrize('plant', description.PLANTS)
def test_the_graph_files_are_the_description(plant):
    path = REPO / 'launch' / description.GRAPH_FILES[plant]
    assert path.read_text(encoding='utf-8') == description.graph_text(plant, REPO), \
        'run `python -m ismpc_ros.suite.description`'
    from ismpc_ros.suite.graph import load_graph
    spec = load_graph(path)
    nodes = description.suite(plant)
    assert [n.executable for n in spec.nodes] == [n.executable for n in nodes]
    for graph_node, node in zip(spec.nodes, nodes):
        assert graph_node.parameters == node.values()  # the lip_plant's pendulum included


def test_the_lip_plant_takes_its_pendulum_from_the_planners_file_and_overrides():
    nodes = {n.name: n for n in description.suite('lip', planner={'planner.com_height': 0.3})}
    planner = nodes['gait_planner'].values()
    assert planner['planner.com_height'] == 0.3
    assert nodes['lip_plant'].values()['com_height'] == 0.3
    assert nodes['lip_plant'].values()['reference_period'] == \
        planner['planner.sampling_period']
    assert nodes['gait_planner'].files == (config.config_dir() / 'gait_planner_lip.yaml',)
    assert description.node('gait_planner', None).files == \
        (config.config_dir() / 'gait_planner.yaml',)


@pytest.mark.parametrize('plant', [*description.PLANTS, None])
def test_the_planner_waits_for_walk_ready_exactly_where_a_whole_body_node_runs(plant):
    # whole_body publishes walk/ready; a planner that waited without one would never walk,
    # one that did not wait beside one would walk a robot still limp
    nodes = {n.executable: n for n in description.suite(plant)}
    assert nodes['gait_planner'].values()['wait_for_ready'] is ('whole_body' in nodes)
    assert ('whole_body' in nodes) is (plant != 'lip')


def test_an_unknown_plant_is_refused():
    with pytest.raises(config.ConfigFileError, match='gazebo'):
        description.suite('gazebo')


@pytest.mark.parametrize('plant', description.PLANTS)
def test_the_standalone_walk_builds_the_description(plant):
    from ismpc_ros.runs.standalone import build_suite
    from ismpc_ros.runtime import Runtime
    runtime = Runtime(seed=0)
    nodes = build_suite(runtime, plant, load_scenario(STRAIGHT), physics_process=False)
    try:
        assert list(nodes) == [n.name for n in description.suite(plant, scenario=True)]
    finally:
        runtime.close()
        for node in nodes.values():
            getattr(node, 'close', lambda: None)()


@pytest.mark.parametrize('plant', description.PLANTS)
@pytest.mark.parametrize('layout', ['processes', 'composed'])
def test_the_process_walk_starts_the_description(plant, layout, tmp_path):
    from ismpc_ros.runs.processes import _plan
    processes, names, _ = _plan(load_scenario(STRAIGHT), STRAIGHT, plant, layout, 0, tmp_path,
                                Path('/bin'), 1.0)
    nodes = description.suite(plant, scenario=True, viewers=False)
    assert sorted(names[1:]) == sorted(_names(nodes, (description.SUITE, description.PLAYER)))
    assert processes[-1][0] == _names(nodes, (description.PLANT,))[0]
    # the simulated world and the logging below the controllers (description.NICENESS)
    nice = {name: n for name, _, n in processes}
    assert nice['recorder'] == description.RECORDER_NICENESS > 0
    assert nice[processes[-1][0]] == description.NICENESS[description.PLANT] > 0
    if layout == 'processes':
        started = {name for name, _, _ in processes[1:]}
        assert started == {n.name for n in nodes}
        for node in nodes:
            (command,) = [c for name, c, _ in processes if name == node.name]
            given = [command[i + 1] for i, a in enumerate(command) if a == '--params-file']
            assert given[:len(node.files)] == [str(f) for f in node.files]
            assert nice[node.name] == description.NICENESS[node.role]
        assert {nice[n.name] for n in nodes if n.role == description.SUITE} == {0}


@pytest.mark.parametrize('plant', description.PLANTS)
def test_the_composed_suite_is_the_description(plant):
    from ismpc_ros.commands.suite import specs
    nodes, files = specs(plant, str(STRAIGHT), use_sim_time=True)
    suite = description.suite(plant, scenario=True, viewers=False)
    wanted = [n for n in suite if n.role == description.SUITE] + \
        [n for n in suite if n.role == description.PLAYER]
    assert [s.node_name for s in nodes] == [n.name for n in wanted]
    assert [s.lifecycle for s in nodes] == [n.lifecycle for n in wanted]
    assert files == [str(f) for n in wanted for f in n.files]


LIMP = {'startup': 'limp', 'accelerometer': 'lola'}


def _limp_scenario(tmp_path) -> Path:
    path = tmp_path / 'limp.yaml'
    path.write_text('duration: 1.0\nbridge: {startup: limp, accelerometer: lola}\n'
                    'commands:\n  - {t: 0.0, vx: 0.0}\n', encoding='utf-8')
    return path


def test_a_scenarios_bridge_section_is_the_bridges_parameters():
    (bridge,) = [n for n in description.suite('pybullet', bridge=LIMP)
                 if n.executable == 'nao_sim_bridge']
    assert {k: bridge.values()[k] for k in LIMP} == LIMP
    # no bridge on the LIP plant nor on the robot: nothing of it anywhere
    for plant in ('lip', None):
        assert all(set(LIMP).isdisjoint(n.parameters) for n in description.suite(
            plant, bridge=LIMP))
    from ismpc_core.errors import ScenarioError
    with pytest.raises(ScenarioError, match='startup'):
        description.suite('pybullet', bridge={'startup': 'sitting'})


def test_the_bridge_section_reaches_the_bridge_in_every_launcher(tmp_path):
    path = _limp_scenario(tmp_path)
    scenario = load_scenario(path)
    assert scenario.bridge == LIMP
    # the standalone walk
    from ismpc_ros.runs.standalone import build_suite
    from ismpc_ros.runtime import Runtime
    runtime = Runtime(seed=0)
    nodes = build_suite(runtime, 'pybullet', scenario, physics_process=False)
    try:
        bridge = nodes['nao_sim_bridge']
        assert (bridge.params.startup, bridge.params.accelerometer) == ('limp', 'lola')
        assert bridge.sim.lola.stiffnesses.max() == 0.0
    finally:
        runtime.close()
        for node in nodes.values():
            getattr(node, 'close', lambda: None)()
    # the process walk (both layouts start the plant the same way): a parameter file of its own
    import yaml

    from ismpc_ros.runs.processes import _plan
    processes, _, _ = _plan(scenario, path, 'pybullet', 'processes', 0, tmp_path, Path('/bin'),
                            1.0)
    command = {name: cmd for name, cmd, _ in processes}['nao_sim_bridge']
    given = [command[i + 1] for i, a in enumerate(command) if a == '--params-file']
    values = yaml.safe_load(Path(given[-1]).read_text())['/**/nao_sim_bridge']['ros__parameters']
    assert values == LIMP
