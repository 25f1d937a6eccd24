"""The CLI under hostile input, signals and faults: a clear line and the documented exit code,
nothing lost, no traceback (issue 11's reproductions, one test each)."""

import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import pytest

from ismpc_ros import cli
from ismpc_ros.bags import reading
from ismpc_ros.runs.standalone import _close_all

REPO = Path(__file__).resolve().parents[2]
WALK_AND_STOP = REPO / 'config' / 'scenarios' / 'walk_and_stop.yaml'


def _lip_walk(out, *extra, scenario=WALK_AND_STOP):
    return cli.main(['walk', '--plant', 'lip', '--scenario', str(scenario), '--out', str(out),
                     '--no-plots', *extra])


def _one_line_error(capsys, *words):
    err = capsys.readouterr().err.strip()
    assert 'Traceback' not in err and len(err.splitlines()) == 1, err
    for word in words:
        assert word in err, err
    return err


def _env():
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join([str(REPO), env.get('PYTHONPATH', '')])
    return env


def test_version_and_every_help_gives_defaults_and_exit_codes(capsys):
    with pytest.raises(SystemExit) as done:
        cli.main(['--version'])
    assert done.value.code == 0 and capsys.readouterr().out.startswith('ismpc ')
    parser = cli.build_parser()
    commands = parser._subparsers._group_actions[0].choices
    for name, sub in commands.items():
        text = sub.format_help()
        if name == 'suite':  # a node process: 0 on a stop signal, as ros2 launch expects
            assert 'exit codes:' in text and 'also when stopped by SIGINT' in text, name
        else:
            assert 'exit codes:' in text and '130' in text and '143' in text, name
    assert '(default: pybullet)' in commands['walk'].format_help()
    assert '(default: 8.0)' in commands['lip-compare'].format_help()


def test_overwrite_refuses_a_directory_with_user_files_and_touches_nothing(tmp_path, capsys):
    """D3: --overwrite on a directory whose bag/ holds a user's file."""
    (tmp_path / 'd' / 'bag').mkdir(parents=True)
    (tmp_path / 'd' / 'bag' / 'thesis.tex').write_text('x')
    assert _lip_walk(tmp_path / 'd', '--overwrite') == 2
    _one_line_error(capsys, 'thesis.tex', 'nothing was touched')
    assert (tmp_path / 'd' / 'bag' / 'thesis.tex').read_text() == 'x'
    (tmp_path / 'e').mkdir()
    (tmp_path / 'e' / 'notes.txt').write_text('y')
    (tmp_path / 'e' / 'summary.json').write_text('{}')
    assert _lip_walk(tmp_path / 'e', '--overwrite') == 2  # no manifest: the user's files
    _one_line_error(capsys, 'summary.json', 'no run recorded writing it')
    assert (tmp_path / 'e' / 'summary.json').read_text() == '{}'


def test_overwrite_replaces_a_previous_run_entirely(tmp_path, capsys):
    """D4: --overwrite --no-plots leaves no PNG of the previous run."""
    short = tmp_path / 'short.yaml'
    short.write_text('duration: 1.0e0\ncommands: [{t: 0.0, vx: 5e-2}]\n')  # YAML 1.2 numbers
    out = tmp_path / 'run'
    assert cli.main(['walk', '--plant', 'lip', '--scenario', str(short), '--out',
                     str(out)]) == 0
    assert (out / 'top_view.png').is_file()
    assert _lip_walk(out, scenario=short) == 2  # no --overwrite: refused
    _one_line_error(capsys, 'previous run', '--overwrite')
    assert _lip_walk(out, '--overwrite', scenario=short) == 0
    assert sorted(p.name for p in out.iterdir()) == ['.ismpc-run.json', 'bag', 'summary.json']


@pytest.mark.parametrize('where', ['file', 'below_file', 'unwritable'])
def test_bad_output_directories_are_one_line_and_exit_2(tmp_path, capsys, where):
    """D2, in walk and in plot."""
    (tmp_path / 'f').write_text('x')
    locked = tmp_path / 'locked'
    locked.mkdir()
    locked.chmod(0o500)
    out = {'file': tmp_path / 'f', 'below_file': tmp_path / 'f' / 'run',
           'unwritable': locked / 'run'}[where]
    try:
        if where == 'unwritable' and os.access(locked, os.W_OK):
            pytest.skip('running as a user who may write anywhere')
        assert _lip_walk(out) == 2
        _one_line_error(capsys, str(tmp_path))
        assert not (tmp_path / 'f').is_dir() and not (locked / 'run').exists()
    finally:
        locked.chmod(0o700)


def test_plot_into_a_file_is_one_line_and_exit_2(tmp_path, capsys):
    short = tmp_path / 'short.yaml'
    short.write_text('duration: 0.5\n')
    assert _lip_walk(tmp_path / 'run', scenario=short) == 0
    (tmp_path / 'f').write_text('x')
    capsys.readouterr()
    assert cli.main(['plot', str(tmp_path / 'run'), '--out', str(tmp_path / 'f' / 'png')]) == 2
    _one_line_error(capsys, 'error')


def test_bad_arguments_and_scenarios_name_the_value_and_exit_2(tmp_path, capsys):
    """D5 (no run directory left), D1, D14, D15, the planner section naming the file."""
    with pytest.raises(SystemExit) as done:
        _lip_walk(tmp_path / 'seed', '--seed', '-1')
    assert done.value.code == 2 and not (tmp_path / 'seed').exists()
    assert '--seed' in capsys.readouterr().err
    binary = tmp_path / 'binary.yaml'
    binary.write_bytes(b'\xff\xfe\x00duration')
    assert _lip_walk(tmp_path / 'x', scenario=binary) == 2
    _one_line_error(capsys, 'binary.yaml', 'UTF-8')
    assert _lip_walk(tmp_path / 'x', scenario=Path('/dev/zero')) == 2
    _one_line_error(capsys, '/dev/zero', 'not a regular file')
    planner = tmp_path / 'planner.yaml'
    planner.write_text('duration: 1\nplanner: {velocity_average_samples: -3}\n')
    assert _lip_walk(tmp_path / 'x', scenario=planner) == 2
    _one_line_error(capsys, str(planner), 'velocity_average_samples')
    assert not (tmp_path / 'x').exists()
    for argv in (['lip-compare', '--duration', '-1', '--out', str(tmp_path / 'c')],
                 ['lip-walk', '--max-push', '--push-duration', '-1']):
        with pytest.raises(SystemExit) as done:
            cli.main(argv)
        assert done.value.code == 2
        assert 'must be finite and > 0' in capsys.readouterr().err
    assert not (tmp_path / 'c').exists()


def test_a_push_on_an_unknown_link_is_refused_before_the_walk(tmp_path, capsys):
    """D13."""
    scenario = tmp_path / 'link.yaml'
    scenario.write_text('duration: 1\npushes: [{t: 0.5, force: [1, 0, 0], duration: 0.1, '
                        'link: no_such_link}]\n')
    assert cli.main(['walk', '--scenario', str(scenario), '--out', str(tmp_path / 'run'),
                     '--no-plots', '--physics-in-process']) == 2
    _one_line_error(capsys, 'link.yaml', 'pushes[0]', 'no_such_link')
    assert not (tmp_path / 'run').exists()


def test_an_absurd_push_gives_a_summary_with_nulls_and_never_ok_after_it(tmp_path, capsys):
    """D8 at the node level, D9: a 1e300 N push on the LIP."""
    scenario = tmp_path / 'big.yaml'
    scenario.write_text('duration: 2\ncommands: [{t: 0, vx: 0.05}]\n'
                        'pushes: [{t: 1.0, force: [1.0e300, 0, 0], duration: 0.1}]\n')
    assert _lip_walk(tmp_path / 'run', scenario=scenario) == 1  # the LIP fell
    summary = json.loads((tmp_path / 'run' / 'summary.json').read_text())
    assert summary['fell'] and 'distance' in summary['non_finite']
    run = reading.read_run(tmp_path / 'run')
    after = run.status.values['status'][run.status.t > 1.0]
    assert after.size and (after != 0).all()  # NO_STATE: the state is beyond any bound


def test_an_unexpected_exception_is_exit_3_with_the_traceback_in_the_run_directory(
        tmp_path, capsys, monkeypatch):
    import ismpc_ros.runs.standalone

    def broken(*args, **kwargs):
        raise RuntimeError('something nobody foresaw')
    monkeypatch.setattr(ismpc_ros.runs.standalone.reading, 'summarize', broken)
    assert _lip_walk(tmp_path / 'run') == 3
    err = _one_line_error(capsys, 'internal error', 'something nobody foresaw')
    log = tmp_path / 'run' / cli.ERROR_LOG
    assert str(log) in err and 'Traceback' in log.read_text()
    assert cli.ERROR_LOG in json.loads((tmp_path / 'run' / '.ismpc-run.json').read_text())[
        'entries']  # the run's: --overwrite removes it


def test_a_full_disk_is_one_line_and_both_closes_run():
    """D7: the plant (and its physics process) is closed when closing the runtime fails."""
    closed = []

    class Failing:
        def close(self):
            closed.append('runtime')
            raise OSError(28, 'No space left on device')

    class Plant:
        def close(self):
            closed.append('plant')
    with pytest.raises(OSError):
        _close_all(Failing(), Plant())
    assert closed == ['runtime', 'plant']
    assert 'disk is full' in cli._os_error_line(OSError(28, 'No space left on device', 'x'))


def _start_walk(tmp_path, out, scenario=WALK_AND_STOP):
    return subprocess.Popen(
        [sys.executable, '-m', 'ismpc_ros.cli', 'walk', '--plant', 'lip', '--scenario',
         str(scenario), '--out', str(out), '--no-plots'],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_env(), cwd=tmp_path)


def _wait_for_progress(process, lines=2):
    seen = []
    while len(seen) < lines:
        line = process.stdout.readline()
        assert line, f'the walk ended early: {process.stderr.read()}'
        if 'walked' in line:
            seen.append(line)
    return seen


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM, signal.SIGHUP])
def test_sigint_sigterm_and_sighup_close_the_bag_and_say_where_it_is(tmp_path, signum):
    """D6: the bag keeps its metadata, the summary says interrupted, one line, 130/143."""
    out = tmp_path / 'run'
    process = _start_walk(tmp_path, out)
    progress = _wait_for_progress(process)
    assert 'speed' in progress[-1] and 'm/s' in progress[-1]
    process.send_signal(signum)
    stdout, stderr = process.communicate(timeout=120)
    assert process.returncode == 128 + signum
    assert 'Traceback' not in stderr and f'interrupted by {signal.Signals(signum).name}' in \
        stderr and str(out / 'bag') in stderr
    assert (out / 'bag' / 'metadata.yaml').is_file()
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['interrupted'] and summary['signal'] == signum
    assert summary['duration'] < 10.0


def test_a_bag_killed_hard_is_recovered_by_bag_info_and_plot(tmp_path, capsys):
    """D6 after SIGKILL: no metadata.yaml, no MCAP footer; streamed, and said so."""
    long = tmp_path / 'long.yaml'
    long.write_text('duration: 60\ncommands: [{t: 0, vx: 0.0}, {t: 0.5, vx: 0.05}]\n')
    out = tmp_path / 'run'
    process = _start_walk(tmp_path, out, scenario=long)
    _wait_for_progress(process, lines=3)
    deadline = time.monotonic() + 60
    mcap = out / 'bag' / 'bag.mcap'
    while mcap.stat().st_size < 2**21 and time.monotonic() < deadline:  # two closed chunks
        time.sleep(0.2)
    process.kill()
    process.communicate(timeout=60)
    assert not (out / 'bag' / 'metadata.yaml').exists()
    assert cli.main(['bag-info', str(out)]) == 0
    text = capsys.readouterr().out
    assert 'recovered by streaming bag.mcap' in text and 'mpc_status: OK' in text
    lines = text.splitlines()
    header = next(line for line in lines if line.startswith('topic'))
    rows = [line for line in lines if line.startswith('/') and '/msg/' in line]
    column = header.index('count') + len('count')
    assert all(row[column - 1].isdigit() and row[column] == ' ' for row in rows)  # aligned
    run = reading.read_run(out)
    assert run.recovered and run.status is not None and len(run.status) > 50
    assert cli.main(['plot', str(out), '--out', str(tmp_path / 'png')]) == 0
    assert (tmp_path / 'png' / 'top_view.png').is_file()


def test_a_truncated_mcap_keeps_every_complete_chunk(tmp_path):
    short = tmp_path / 'short.yaml'
    short.write_text('duration: 8\ncommands: [{t: 0, vx: 0.05}]\n')  # 2.7 MB: 2 chunks
    assert _lip_walk(tmp_path / 'run', scenario=short) == 0
    bag = tmp_path / 'run' / 'bag'
    complete = reading.read_run(bag)
    data = (bag / 'bag.mcap').read_bytes()
    (bag / 'metadata.yaml').unlink()
    (bag / 'bag.mcap').write_bytes(data[:len(data) * 2 // 3])  # cut in a record
    cut = reading.read_run(bag)
    assert cut.recovered and 'incomplete record' in cut.recovered
    assert 0 < len(cut.status) < len(complete.status)
    assert (cut.status.values['status'] == complete.status.values['status'][:len(cut.status)]
            ).all()


def test_pybullet_prints_nothing_on_import_and_connect(tmp_path):
    done = subprocess.run([sys.executable, '-c', 'from ismpc_sim_bridge.physics import NaoSim; '
                           'NaoSim().close() if hasattr(NaoSim, "close") else None'],
                          capture_output=True, text=True, env=_env(), cwd=tmp_path, timeout=120)
    assert done.returncode == 0, done.stderr
    assert 'argv[0]' not in done.stdout + done.stderr
    assert 'build time' not in done.stdout + done.stderr
