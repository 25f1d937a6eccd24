"""`ismpc walk` end to end: planner node closed on the LIP plant node, bag per INTERFACE.md."""

import json
from pathlib import Path

from fake_planner import FakeConfig, FakePlanner
import pytest
import yaml

from ismpc_core.errors import ScenarioError
from ismpc_core.scenario import load_scenario
from ismpc_ros import cli
from ismpc_ros.analysis import read_run
from ismpc_ros.walk import OutputDirError, run_walk

# INTERFACE.md section 3 (+ the section 2 topics a simulator publishes), resolved.
EXPECTED_TOPICS = {
    '/cmd_vel': 'geometry_msgs/msg/Twist',
    '/walk/com_state': 'ismpc/msg/CoMState',
    '/walk/com_ref': 'ismpc/msg/CoMState',
    '/walk/zmp_ref': 'geometry_msgs/msg/PointStamped',
    '/walk/footsteps': 'ismpc/msg/FootstepPlan',
    '/walk/com_prediction': 'nav_msgs/msg/Path',
    '/walk/zmp_prediction': 'nav_msgs/msg/Path',
    '/walk/mpc_status': 'ismpc/msg/MpcStatus',
    '/sim/push': 'ismpc/msg/Push',
    '/sim/ground_truth/com': 'ismpc/msg/CoMState',
    '/sim/ground_truth/cop': 'geometry_msgs/msg/PointStamped',
}
SUMMARY_KEYS = {'fell', 'fall_time', 'duration', 'distance', 'velocity_error', 'cop_in_support',
                'mpc_tick_p50', 'mpc_tick_p99', 'mpc_fallbacks', 'real_time_factor'}


def _scenario(tmp_path: Path, duration=2.0, planner=None) -> Path:
    path = tmp_path / 'scenario.yaml'
    path.write_text(yaml.safe_dump({
        'duration': duration, 'planner': planner or {},
        'commands': [{'t': 0.0, 'vx': 0.0}, {'t': 0.5, 'vx': 0.05}],
        'pushes': [{'t': 1.0, 'force': [0.0, 1.0, 0.0], 'duration': 0.05}]}))
    return path


def test_fake_walk_leaves_bag_summary_and_plots(tmp_path):
    out = tmp_path / 'run'
    summary = run_walk(load_scenario(_scenario(tmp_path)), out, config_cls=FakeConfig,
                       planner_cls=FakePlanner)
    assert SUMMARY_KEYS <= set(summary)
    assert json.loads((out / 'summary.json').read_text())['duration'] == pytest.approx(2.0)
    assert (out / 'top_view.png').stat().st_size > 1000
    assert (out / 'time_series.png').stat().st_size > 1000
    run = read_run(out / 'bag')
    topics = {t.name: t for t in run.topics}
    assert {name: t.msgtype for name, t in topics.items()} == EXPECTED_TOPICS
    for name in EXPECTED_TOPICS:
        if name.startswith('/walk/') or name.startswith('/sim/ground_truth/'):
            assert topics[name].count == 200, name  # every 10 ms tick, from 0.01 s to 2 s
            assert topics[name].rate == pytest.approx(100.0)
    assert topics['/cmd_vel'].rate == pytest.approx(20.0)
    assert topics['/sim/push'].count == 1 and topics['/sim/push'].first == pytest.approx(1.0)
    assert summary['mpc_status_counts'] == {'0': 200}


def test_walk_refuses_to_overwrite_and_rejects_unknown_planner_keys(tmp_path):
    scenario = load_scenario(_scenario(tmp_path, duration=0.2))
    run_walk(scenario, tmp_path / 'run', config_cls=FakeConfig, planner_cls=FakePlanner,
             plots=False)
    with pytest.raises(OutputDirError):
        run_walk(scenario, tmp_path / 'run', config_cls=FakeConfig, planner_cls=FakePlanner)
    run_walk(scenario, tmp_path / 'run', config_cls=FakeConfig, planner_cls=FakePlanner,
             plots=False, overwrite=True)
    bad = load_scenario(_scenario(tmp_path, planner={'no_such_key': 1.0}))
    with pytest.raises(ScenarioError, match='no_such_key'):
        run_walk(bad, tmp_path / 'bad', config_cls=FakeConfig, planner_cls=FakePlanner)
    assert not (tmp_path / 'bad').exists()


def test_walk_is_deterministic(tmp_path):
    scenario = load_scenario(_scenario(tmp_path, duration=0.5))
    first = run_walk(scenario, tmp_path / 'a', config_cls=FakeConfig, planner_cls=FakePlanner,
                     plots=False)
    second = run_walk(scenario, tmp_path / 'b', config_cls=FakeConfig,
                      planner_cls=FakePlanner, plots=False)
    assert first['distance'] == second['distance']
    run_a, run_b = read_run(tmp_path / 'a'), read_run(tmp_path / 'b')
    assert (run_a.com_state.values['position'] == run_b.com_state.values['position']).all()


def test_cli_bag_info_plot_and_run_graph(tmp_path, capsys, repo):
    run_walk(load_scenario(_scenario(tmp_path, duration=0.5)), tmp_path / 'run',
             config_cls=FakeConfig, planner_cls=FakePlanner, plots=False)
    assert cli.main(['bag-info', str(tmp_path / 'run')]) == 0
    out = capsys.readouterr().out
    assert '/walk/mpc_status' in out and 'ismpc/msg/MpcStatus' in out and 'OK 50' in out
    assert cli.main(['plot', str(tmp_path / 'run' / 'bag'), '--out', str(tmp_path / 'png')]) == 0
    assert (tmp_path / 'png' / 'top_view.png').is_file()
    graph = tmp_path / 'graph.yaml'
    graph.write_text(yaml.safe_dump({'duration': 0.2, 'nodes': [
        {'executable': 'lip_plant',
         'parameter_files': [str(repo / 'config' / 'lip_plant.yaml')],
         'parameters': {'initial_x': 0.01}}]}))
    assert cli.main(['run-graph', str(graph), '--quiet', '--record', str(tmp_path / 'g')]) == 0
    out = capsys.readouterr().out
    assert '/walk/com_state' in out and '20 msgs' in out
    assert (tmp_path / 'g' / 'metadata.yaml').is_file()


def test_cli_reports_bad_files_cleanly(tmp_path, capsys):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('nodes: [{executable: nope}]\n')
    assert cli.main(['run-graph', str(bad)]) == 2
    assert 'executable' in capsys.readouterr().err
    assert cli.main(['bag-info', str(tmp_path)]) == 2


def test_real_planner_walks_a_scenario(tmp_path):
    pytest.importorskip('ismpc_core.planner')
    out = tmp_path / 'run'
    scenario = _scenario(tmp_path, duration=3.0)
    code = cli.main(['walk', '--plant', 'lip', '--scenario', str(scenario), '--out', str(out),
                     '--no-plots'])
    summary = json.loads((out / 'summary.json').read_text())
    assert code == 0 and not summary['fell']
    assert summary['mpc_status_counts'].get('0', 0) > 250
    run = read_run(out)
    assert {t.name: t.msgtype for t in run.topics} == EXPECTED_TOPICS
