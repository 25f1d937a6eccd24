"""`ismpc walk` end to end: planner node closed on the LIP plant node, bag per
docs/interface.md."""

import json
from pathlib import Path

from fake_planner import FakeConfig, FakePlanner
import numpy as np
import pytest
import yaml

from ismpc_core.errors import ScenarioError
from ismpc_core.scenario import load_scenario
from ismpc_ros import cli
from ismpc_ros.bags.reading import read_run
from ismpc_ros.runs.standalone import OutputDirError
from ismpc_ros.runs.standalone import run_walk as _run_walk


def run_walk(*args, **kwargs):
    """These tests walk the LIP plant (the PyBullet robot is test/sim's)."""
    return _run_walk(*args, plant='lip', **kwargs)

# docs/interface.md section 3 (+ the section 2 topics a simulator publishes), resolved.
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
    '/walk/markers': 'visualization_msgs/msg/MarkerArray',   # walk_visualizer, 15 Hz
}
SUMMARY_KEYS = {'fell', 'fall_time', 'duration', 'distance', 'velocity_error', 'cop_in_support',
                'mpc_tick_p50', 'mpc_tick_p99', 'mpc_tick_max', 'mpc_fallbacks',
                'real_time_factor', 'startup_seconds', 'loop_seconds'}


def _scenario(tmp_path: Path, duration=2.0, planner=None) -> Path:
    path = tmp_path / 'scenario.yaml'
    path.write_text(yaml.safe_dump({
        'duration': duration, 'planner': planner or {},
        'commands': [{'t': 0.0, 'vx': 0.0}, {'t': 0.5, 'vx': 0.05}],
        'pushes': [{'t': 1.0, 'force': [0.0, 1.0, 0.0], 'duration': 0.05}]}))
    return path


# docs/interface.md sections 1 and 3: every suite topic is reliable, keep-last 10.
EXPECTED_QOS = {'reliability': 'reliable', 'history': 'keep_last', 'depth': 10,
                'durability': 'volatile'}
PLANNER_PERIOD = 0.01  # [s] the gait_planner's timer (planner.sampling_period)


def check_bag_against_interface(out: Path, duration: float) -> dict:
    """The run directory's bag holds docs/interface.md's topics, types, QoS and rates.

    Returns the topics, `{name: TopicInfo}`.
    """
    meta = yaml.safe_load((out / 'bag' / 'metadata.yaml').read_text())
    info = meta['rosbag2_bagfile_information']
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert [p.endswith('.mcap') for p in info['relative_file_paths']] == [True]
    for entry in info['topics_with_message_count']:
        qos = entry['topic_metadata']['offered_qos_profiles']
        qos = yaml.safe_load(qos) if isinstance(qos, str) else qos
        assert {k: qos[0][k] for k in EXPECTED_QOS} == EXPECTED_QOS, entry
    run = read_run(out / 'bag')
    topics = {t.name: t for t in run.topics}
    assert {name: t.msgtype for name, t in topics.items()} == EXPECTED_TOPICS
    ticks = int(round(duration / PLANNER_PERIOD))
    for name in EXPECTED_TOPICS:
        if name == '/walk/markers':
            assert topics[name].rate == pytest.approx(15.0), name
        elif name.startswith('/walk/') or name.startswith('/sim/ground_truth/'):
            # every 10 ms tick, from 0.01 s to the end, stamped in sim time
            assert topics[name].count == ticks, name
            assert topics[name].first == pytest.approx(PLANNER_PERIOD), name
            assert topics[name].last == pytest.approx(duration), name
            assert topics[name].rate == pytest.approx(1.0 / PLANNER_PERIOD), name
    assert topics['/cmd_vel'].rate == pytest.approx(20.0)
    assert topics['/sim/push'].count == 1 and topics['/sim/push'].first == pytest.approx(1.0)
    # The header stamps are sim time too, equal to the bag's receive stamps.
    assert run.status.t[0] == pytest.approx(PLANNER_PERIOD)
    return topics


def test_fake_walk_leaves_bag_summary_and_plots(tmp_path):
    out = tmp_path / 'run'
    summary = run_walk(load_scenario(_scenario(tmp_path)), out, config_cls=FakeConfig,
                       planner_cls=FakePlanner)
    assert SUMMARY_KEYS <= set(summary)
    assert json.loads((out / 'summary.json').read_text())['duration'] == pytest.approx(2.0)
    assert (out / 'top_view.png').stat().st_size > 1000
    assert (out / 'time_series.png').stat().st_size > 1000
    check_bag_against_interface(out, 2.0)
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


def test_real_planner_walks_a_scenario_through_the_cli(tmp_path):
    # `ismpc walk --plant lip` with ismpc_core.planner: the bag is docs/interface.md's, and the
    # planner walks the commanded velocity without falling or failing.
    pytest.importorskip('ismpc_core.planner')
    out = tmp_path / 'run'
    scenario = _scenario(tmp_path, duration=4.0)
    code = cli.main(['walk', '--plant', 'lip', '--scenario', str(scenario), '--out', str(out),
                     '--no-plots'])
    summary = json.loads((out / 'summary.json').read_text())
    assert SUMMARY_KEYS <= set(summary)
    assert not summary['fell'] and summary['fall_time'] is None and code == 0
    assert summary['duration'] == pytest.approx(4.0)
    counts = summary['mpc_status_counts']  # a plan every tick: OK (rarely INACCURATE)
    assert sum(counts.values()) == 400 and set(counts) <= {'0', '1'}, counts
    assert counts['0'] >= 390 and summary['mpc_fallbacks'] == 0, counts
    assert summary['cop_in_support'] == pytest.approx(1.0)
    assert 0.0 < summary['mpc_tick_p50'] <= summary['mpc_tick_p99'] <= summary['mpc_tick_max']
    # the closed loop's rate, start-up apart
    assert summary['real_time_factor'] == pytest.approx(summary['duration']
                                                        / summary['loop_seconds'])
    assert summary['startup_seconds'] > 0.0
    assert summary['velocity_error']['windows'] >= 1
    assert summary['velocity_error']['vx'] < 0.01  # [m/s], of 0.05 commanded
    # windows of whole gait cycles (2 x 0.3 s steps): the lateral sway averages out
    assert summary['velocity_error']['window'] == pytest.approx(1.2)
    assert summary['velocity_error']['vy'] < 0.005
    check_bag_against_interface(out, 4.0)
    run = read_run(out)
    # 0.05 m/s from 0.5 s on: 0.175 m forward, the lateral sway of the gait around y = 0.
    start, end = run.com_state.values['position'][[0, -1], :2]
    np.testing.assert_allclose(end - start, [0.05 * 3.5, 0.0], atol=0.02)
    assert summary['distance'] >= float(np.linalg.norm(end - start))
    phases = {phase for _, phase, _ in run.plans}
    assert {0, 1} <= phases and phases <= {0, 1, 2}  # it stepped with both feet
    for _, phase, steps in run.plans:
        assert steps and all(side in (0, 1) for side, *_ in steps)
        if phase in (0, 1):  # single stance: the support foot comes first
            assert steps[0][0] == phase
    # The plant followed the planner: the CoM ended near the last CoM reference.
    np.testing.assert_allclose(run.com_state.values['position'][-1, :2],
                               run.com_ref.values['position'][-1, :2], atol=2e-3)


def test_bag_info_and_plot_read_a_ros2_bag_record_style_bag(tmp_path, capsys):
    # What `ros2 bag record` leaves under a namespace: SQLite storage (the pre-Iron default),
    # metadata version 8, resolved /robot/... names, no plant ground truth.
    from rosbags.rosbag2 import StoragePlugin, Writer

    from ismpc_ros.runtime.recorder import offered_qos
    from ismpc_ros.wire import conversions, msgs
    store = msgs.typestore()
    bag = tmp_path / 'ros2_bag'
    status_cls = msgs.get('ismpc/msg/MpcStatus')
    with Writer(bag, version=8, storage_plugin=StoragePlugin.SQLITE3) as writer:
        qos = [offered_qos(10)]
        state = writer.add_connection('/robot/walk/com_state', 'ismpc/msg/CoMState',
                                      typestore=store, offered_qos_profiles=qos)
        status = writer.add_connection('/robot/walk/mpc_status', 'ismpc/msg/MpcStatus',
                                       typestore=store, offered_qos_profiles=qos)
        for i in range(1, 51):
            t = 100.0 + i * 0.01  # wall-clock-like stamps, not from zero
            stamp = int(round(t * 1e9))
            writer.write(state, stamp, bytes(msgs.serialize(conversions.com_state_msg(
                t, 'odom', [0.001 * i, 0.0, 0.26], [0.1, 0.0, 0.0]))))
            writer.write(status, stamp, bytes(msgs.serialize(status_cls(
                status=status_cls.OK if i > 10 else status_cls.NO_STATE, tick_time=0.002))))
    assert cli.main(['bag-info', str(bag)]) == 0
    out = capsys.readouterr().out
    assert '/robot/walk/com_state' in out and '100.00' in out
    assert 'OK 40, NO_STATE 10' in out and 'p50 2.00 ms' in out
    run = read_run(bag)
    assert len(run.com_state) == 50 and run.status is not None
    assert cli.main(['plot', str(bag), '--out', str(tmp_path / 'png')]) == 0
    assert (tmp_path / 'png' / 'time_series.png').is_file()


def test_every_shipped_scenario_loads_and_its_planner_keys_are_node_parameters(repo):
    # `ismpc walk --scenario config/scenarios/X.yaml` and `sim.launch.py scenario:=...` read
    # these (installed with config/); a planner key must be a gait_planner parameter.
    planner = pytest.importorskip('ismpc_core.planner')
    from ismpc_ros.suite.description import planner_overrides
    paths = sorted((repo / 'config' / 'scenarios').glob('*.yaml'))
    assert paths
    for path in paths:
        scenario = load_scenario(path)
        assert scenario.duration > 0 and scenario.commands, path
        overrides = planner_overrides(dict(scenario.planner), planner.GaitPlannerConfig,
                                      path.name)
        assert all(key.startswith('planner.') for key in overrides)


def test_real_planner_walks_are_deterministic(tmp_path):
    # Same scenario, same seed: the same trajectory to the bit (only wall-clock tick times,
    # which are measurements, may differ).
    pytest.importorskip('ismpc_core.planner')
    scenario = load_scenario(_scenario(tmp_path, duration=1.5))
    runs = [read_run(tmp_path / name) for name in ('a', 'b')
            if run_walk(scenario, tmp_path / name, plots=False, seed=3)]
    for key in ('com_state', 'com_ref', 'zmp_ref'):
        first, second = (getattr(run, key) for run in runs)
        assert np.array_equal(first.t, second.t), key
        for name in first.values:
            assert np.array_equal(first.values[name], second.values[name]), (key, name)
    assert runs[0].plans == runs[1].plans
