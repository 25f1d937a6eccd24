"""`ismpc sweep`: specs, points, the bisection, the executors, resuming, failures (LIP walks)."""

import math

from conftest import REPO
import pytest

from ismpc_core.errors import ConfigError, ScenarioError
from ismpc_ros.params.files import load_ros_parameters
from ismpc_ros.sweeps.executors import ExecutorError, LocalExecutor, make_executor
from ismpc_ros.sweeps.point import prepare_point, swept_push, write_config_dir
from ismpc_ros.sweeps.push_map import (
    PushCell,
    bisect_limits,
    largest_survivable_pushes,
    plot_push_map,
)
from ismpc_ros.sweeps.run import ResultsTable, run_sweep
from ismpc_ros.sweeps.spec import SweepError, load_spec, parse_spec

SCENARIO = str(REPO / 'config' / 'scenarios' / 'lateral_push.yaml')
# what must not differ between two runs of the same point (timings do)
DETERMINISTIC = ('point', 'status', 'fell', 'fall_time', 'distance', 'velocity_error.vx',
                 'velocity_error.vy', 'velocity_error.wz', 'mpc_fallbacks')


def _lip_spec(**extra):
    """Two LIP walks of 2.5 s with position noise: the seed changes the result."""
    data = {'scenario': SCENARIO, 'plant': 'lip', 'duration': 2.5,
            'parameters': {'lip_plant.position_noise': 0.002},
            'axes': {'seed': {'values': [1, 2]}},
            'metrics': ['fell', 'fall_time', 'distance', 'velocity_error', 'mpc_fallbacks'],
            'timeout': 120}
    data.update(extra)
    return parse_spec(data, str(REPO / 'config' / 'sweeps' / 'test.yaml'))


class _Counting:
    """An executor that counts the tasks it is given."""

    def __init__(self, inner):
        self.inner, self.tasks = inner, []
        self.name, self.workers = inner.name, inner.workers

    def imap_unordered(self, tasks):
        self.tasks.extend(tasks)
        return self.inner.imap_unordered(tasks)


# --- specs ---------------------------------------------------------------------------------

def test_every_shipped_spec_parses_and_names_its_points():
    specs = sorted((REPO / 'config' / 'sweeps').glob('*.yaml'))
    assert specs
    for path in specs:
        spec = load_spec(path)
        if spec.push_map is None:
            points = spec.points()
            assert points
            prepare_point(points[0], spec.scenario_data, spec.plant, spec.push)  # no raise


def test_grid_is_the_product_in_axis_order_and_random_is_seeded():
    spec = _lip_spec(axes={'push.force': {'range': [10.0, 30.0], 'count': 3},
                           'seed': {'values': [0, 1]}}, push={'time': 3.0})
    points = spec.points()
    assert [(p['push.force'], p['seed']) for p in points] == [
        (10.0, 0), (10.0, 1), (20.0, 0), (20.0, 1), (30.0, 0), (30.0, 1)]
    assert all(p['lip_plant.position_noise'] == 0.002 for p in points)
    random = dict(sampling='random', count=50, push={'time': 3.0},
                  axes={'push.force': {'range': [5.0, 6.0]}, 'seed': {'range': [3, 4]}})
    first, again = _lip_spec(**random).points(), _lip_spec(**random).points()
    assert first == again
    assert {p['seed'] for p in first} == {3, 4}
    assert all(5.0 <= p['push.force'] <= 6.0 for p in first)
    other = _lip_spec(**random, sampling_seed=1).points()
    assert other != first


@pytest.mark.parametrize('change, words', [
    ({'bogus': 1}, 'bogus'),
    ({'axes': {'planner com_height': {'values': [0.25]}}}, 'not a sweepable name'),
    ({'axes': {'whole_bod.x': {'values': [1]}}}, 'not a sweepable name'),
    ({'metrics': ['fel']}, 'unknown metric'),
    ({'sampling': 'random'}, 'count'),
    ({'axes': {'push.force': {'range': [1.0, 2.0]}}}, 'needs a count'),
    ({'axes': {'seed': {'values': [0.5]}}}, 'integers'),
    ({'axes': {'push.force': {'range': [3.0, 1.0], 'count': 2}}}, 'low <= high'),
    ({'plant': 'mujoco'}, 'plant'),
    ({'timeout': 0}, 'timeout'),
    ({'push': {'strength': 3.0}}, 'strength'),
])
def test_bad_specs_are_refused_naming_the_key(change, words):
    with pytest.raises(SweepError, match=words):
        _lip_spec(**change).points()


def test_a_bad_base_scenario_is_refused_naming_its_file(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('duration: 1.0\ncommands: [{t: 0.0, vz: 1.0}]\n')
    with pytest.raises(ScenarioError, match='bad.yaml'):
        parse_spec({'scenario': str(bad), 'axes': {'seed': {'values': [0]}}})


# --- points --------------------------------------------------------------------------------

def test_the_swept_push_is_horizontal_at_its_phase():
    push = swept_push({'force': 20.0, 'direction': 90.0, 'step_start': 3.9, 'phase': 0.5,
                       'duration': 0.2}, step_duration=0.3)
    assert push['t'] == pytest.approx(4.05)
    assert push['force'] == pytest.approx([0.0, 20.0, 0.0], abs=1e-12)
    assert push['duration'] == 0.2
    push = swept_push({'force': 10.0, 'direction': 225.0, 'time': 2.0}, step_duration=0.3)
    assert push['force'] == pytest.approx([-10 / math.sqrt(2), -10 / math.sqrt(2), 0.0])
    with pytest.raises(SweepError, match='step_start'):
        swept_push({'force': 1.0}, step_duration=0.3)


def test_a_point_changes_what_its_parameters_name_and_nothing_else():
    spec = _lip_spec()
    base = spec.scenario_data
    walk = prepare_point({'seed': 7, 'commands[1].vx': 0.05, 'planner.com_height': 0.24,
                          'pushes[0].force[1]': 0.0, 'push.force': 5.0, 'push.phase': 0.0,
                          'push.step_start': 3.9, 'whole_body.stiffness': 0.9},
                         base, 'lip', {})
    data = walk['scenario']
    assert walk['seed'] == 7
    assert walk['nodes'] == {'whole_body': {'stiffness': 0.9}}
    assert data['commands'][1]['vx'] == 0.05 and base['commands'][1]['vx'] == 0.08
    assert data['planner'] == {'com_height': 0.24}
    assert [p['t'] for p in data['pushes']] == pytest.approx([3.9, 4.1])  # sorted by time
    assert data['pushes'][1]['force'][1] == 0.0 and base['pushes'][0]['force'][1] == -10.0
    with pytest.raises(SweepError, match='has 1 pushes'):
        prepare_point({'pushes[1].t': 1.0}, base, 'lip', {})
    with pytest.raises(ScenarioError):
        prepare_point({'duration': -1.0}, base, 'lip', {})
    with pytest.raises(ScenarioError, match='not a parameter'):
        prepare_point({'planner.no_such_field': 1.0}, base, 'lip', {})
    with pytest.raises(ConfigError, match='com_height'):
        prepare_point({'planner.com_height': -0.2}, base, 'lip', {})


def test_node_overrides_go_into_a_copy_of_the_config_folder(tmp_path):
    directory = write_config_dir({'whole_body': {'controller.swing_apex_height': 0.02},
                                  'gait_planner': {'planner.step_duration': 0.4}}, tmp_path)
    values = load_ros_parameters(directory / 'whole_body.yaml', 'whole_body')
    assert values['controller.swing_apex_height'] == 0.02
    assert values['stiffness'] == 1.0  # the rest as in config/
    for name in ('gait_planner.yaml', 'gait_planner_lip.yaml'):
        assert load_ros_parameters(directory / name, 'gait_planner')[
            'planner.step_duration'] == 0.4
    assert load_ros_parameters(REPO / 'config' / 'whole_body.yaml', 'whole_body')[
        'controller.swing_apex_height'] != 0.02
    with pytest.raises(SweepError, match='no parameter'):
        write_config_dir({'whole_body': {'controller.no_such_gain': 1.0}}, tmp_path / 'b')


# --- the bisection -------------------------------------------------------------------------

@pytest.mark.parametrize('k', [1, 3])
def test_bisection_brackets_each_cells_threshold_in_parallel_rounds(k):
    thresholds = {PushCell(0.0, 0.5): 23.3, PushCell(90.0, 0.5): 7.1,
                  PushCell(180.0, 0.5): 100.0}  # the last one survives max_force
    rounds = []

    def evaluate(points):
        rounds.append(len(points))
        return [force <= thresholds[cell] for cell, force in points]

    found = bisect_limits(list(thresholds), evaluate, max_force=64.0, tolerance=1.0,
                          points_per_round=k)
    for cell, threshold in thresholds.items():
        lo, hi, walks = found[cell]
        if threshold >= 64.0:
            assert (lo, hi, walks) == (64.0, None, 1)
        else:
            assert lo <= threshold < hi and hi - lo <= 1.0
    assert rounds[0] == 3  # max_force in every cell at once
    assert all(n == 2 * k for n in rounds[1:])  # the two open cells, k forces each
    assert len(rounds) - 1 == math.ceil(math.log(64.0) / math.log(k + 1))


def test_bisection_does_not_trust_a_survival_above_a_fall():
    def evaluate(points):  # falls at 20-40 N and from 50 N: round 1 sees 16 ok, 32 fell, 48 ok
        return [not (20.0 <= force < 40.0 or force >= 50.0) for _, force in points]

    (lo, hi, _), = bisect_limits([PushCell(0.0, 0.0)], evaluate, max_force=64.0,
                                 tolerance=1.0, points_per_round=3).values()
    assert lo < 20.0 <= hi and hi - lo <= 1.0


# --- running -------------------------------------------------------------------------------

def test_sweep_runs_resumes_and_refuses_another_spec(tmp_path):
    spec = _lip_spec()
    executor = _Counting(LocalExecutor(2))
    rows = run_sweep(spec, tmp_path, executor=executor)
    assert [r['seed'] for r in rows] == [1, 2]
    assert [r['status'] for r in rows] == ['ok', 'ok']
    assert rows[0]['distance'] != rows[1]['distance']  # the noise seed matters
    assert all(r['peak_rss_mb'] > 20 for r in rows)
    assert not (tmp_path / 'points' / rows[0]['point'] / 'bag').exists()  # ok: bag dropped
    assert (tmp_path / 'points' / rows[0]['point'] / 'summary.json').is_file()
    again = run_sweep(spec, tmp_path, executor=executor)
    assert len(executor.tasks) == 2  # nothing rerun
    assert [{k: r[k] for k in DETERMINISTIC} for r in again] == \
        [{k: r[k] for k in DETERMINISTIC} for r in rows]
    with pytest.raises(SweepError, match='different sweep'):
        run_sweep(_lip_spec(duration=2.0), tmp_path, executor=executor)
    executor.inner.close()


def test_an_interrupted_sweep_resumes_without_redoing_finished_points(tmp_path):
    spec = _lip_spec(axes={'seed': {'values': [1, 2, 3]}})
    executor = _Counting(LocalExecutor(2))
    first = run_sweep(spec, tmp_path, executor=executor, limit=1)
    table = tmp_path / 'results.csv'
    with open(table, 'a') as f:
        f.write('0123456789ab,ok,7')  # a row torn by the interruption is dropped
    rows = run_sweep(spec, tmp_path, executor=executor)
    assert [r['seed'] for r in rows] == [1, 2, 3]
    assert [t['params']['seed'] for t in executor.tasks] == [1, 2, 3]  # seed 1 ran once
    assert rows[0] == first[0]
    assert table.read_text().count('\n') == 4  # header + 3 rows
    executor.inner.close()


def test_the_table_reads_back_what_it_wrote_also_ids_that_look_like_numbers(tmp_path):
    columns = ['point', 'status', 'seed', 'fell', 'distance', 'message']
    table = ResultsTable(tmp_path / 'results.csv', columns)
    rows = [{'point': '10464214e808', 'status': 'fell', 'seed': 3, 'fell': True,
             'distance': 0.1 + 0.2, 'message': ''},
            {'point': '123456789012', 'status': 'error', 'seed': 4, 'fell': None,
             'distance': None, 'message': 'exit code 2: 1.5'}]
    for row in rows:
        table.append(row)
    again = ResultsTable(tmp_path / 'results.csv', columns)
    assert list(again.rows.values()) == list(table.rows.values()) == rows


def test_a_crashing_and_a_hanging_point_are_recorded_and_the_sweep_goes_on(tmp_path):
    spec = _lip_spec(axes={'lip_plant.mass': {'values': [5.3, -1.0]}}, parameters={})
    rows = run_sweep(spec, tmp_path / 'crash', executor=LocalExecutor(2))
    assert [r['status'] for r in rows] == ['ok', 'error']
    assert 'exit code 2' in rows[1]['message'] and 'mass' in rows[1]['message']
    assert (tmp_path / 'crash' / 'points' / rows[1]['point'] / 'walk.log').is_file()
    rows = run_sweep(_lip_spec(timeout=0.3, duration=20.0), tmp_path / 'hang',
                     executor=LocalExecutor(2))
    assert [r['status'] for r in rows] == ['timeout', 'timeout']
    assert all(r['seconds'] < 15.0 for r in rows)  # killed, not waited for
    assert 'killed after 0.3 s' in rows[0]['message']


def test_push_map_api_on_the_lip(tmp_path):
    cells = [PushCell(90.0, 0.667), PushCell(270.0, 0.667)]
    limits = largest_survivable_pushes(
        SCENARIO, cells, step_start=3.9, out_dir=tmp_path, plant='lip', max_force=32.0,
        tolerance=4.0, parameters={'pushes[0].force[1]': 0.0, 'duration': 5.0})
    assert [lim.cell for lim in limits] == cells
    for lim in limits:
        # the LIP's own limits (docs/paper.md, `ismpc lip-walk --max-push`): 1.22 and 1.59 N s
        assert 8.0 <= lim.force < 20.0 and lim.fall_force - lim.force <= 4.0
        assert lim.impulse == pytest.approx(lim.force * 0.1)
    assert limits[1].force > limits[0].force  # towards the swing foot (-y) takes more
    png = plot_push_map(limits, tmp_path / 'map.png')
    assert png.stat().st_size > 10_000


def test_cli_runs_a_limited_sweep_and_refuses_a_bad_address(tmp_path, capsys):
    from ismpc_ros.cli import main
    code = main(['sweep', str(REPO / 'config' / 'sweeps' / 'lip_smoke.yaml'), '--out',
                 str(tmp_path), '--limit', '1'])
    out = capsys.readouterr().out
    assert code == 0
    assert '[1/1]' in out and 'ETA' in out and '1 points: 1 ok' in out
    with pytest.raises(ExecutorError, match='for --executor ray'):
        make_executor('local', address='auto')


def test_ray_gives_the_local_executors_results(tmp_path):
    pytest.importorskip('ray')
    spec = _lip_spec()
    local = LocalExecutor(2)
    expected = run_sweep(spec, tmp_path / 'local', executor=local)
    local.close()
    ray = make_executor('ray', workers=2)
    try:
        got = run_sweep(spec, tmp_path / 'ray', executor=ray)
    finally:
        ray.close()
    assert [{k: r[k] for k in DETERMINISTIC} for r in got] == \
        [{k: r[k] for k in DETERMINISTIC} for r in expected]
    assert [r['status'] for r in got] == ['ok', 'ok']
