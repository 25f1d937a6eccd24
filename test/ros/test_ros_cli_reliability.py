"""The CLI's reliability, third round (issue 27): what it reads, the run directory, signals in
every phase, sweeps, native code, exit codes. One test per class of fault; each fails without
its fix (a hang or an exhausted machine is bounded here by a timeout and an address-space
limit on the process under test)."""

import json
import os
from pathlib import Path
import resource
import subprocess
import sys
import textwrap

import pytest

REPO = Path(__file__).resolve().parents[2]
SHORT = 'duration: 0.5\ncommands: [{t: 0.0, vx: 0.05}]\n'
MEMORY_LIMIT = 3 << 30  # [bytes] of address space for a process under test (a runaway read
# or an alias bomb ends in MemoryError there, not in the machine's OOM killer)

# Runs `ismpc` once per case in one process (one start-up for many cases) and prints, per
# case, the exit code and what went to stderr.
_CASES = textwrap.dedent("""
    import contextlib, io, json, sys
    from ismpc_ros import cli
    results = []
    for argv in json.loads(sys.argv[1]):
        err = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            try:
                code = cli.main(argv)
            except SystemExit as exc:
                code = exc.code
        results.append([code, err.getvalue()])
    print(json.dumps(results))
""")


def _env():
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join([str(REPO), env.get('PYTHONPATH', '')])
    return env


def _limit_memory():
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))


def run_cases(tmp_path, cases, timeout=120):
    """[(exit code, stderr)] of `ismpc <argv>` for each argv, in one bounded process."""
    done = subprocess.run([sys.executable, '-c', _CASES, json.dumps(cases)],
                          capture_output=True, text=True, env=_env(), cwd=tmp_path,
                          timeout=timeout, preexec_fn=_limit_memory)
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads(done.stdout.splitlines()[-1])


def assert_one_line(result, code, *words):
    got, err = result
    err = err.strip()
    assert got == code and 'Traceback' not in err and len(err.splitlines()) == 1, result
    assert len(err) < 600, err  # a short excerpt, never the whole value
    for word in words:
        assert word in err, err


def _alias_bomb(key='duration'):
    """A 'billion laughs' under one key: 9 levels of 9 aliases, 9^9 values in 350 bytes."""
    parts, previous = ['a: &a [lol, lol, lol, lol, lol, lol, lol, lol, lol]'], 'a'
    for name in 'bcdefghi':
        parts.append(f'{name}: &{name} [' + ', '.join(['*' + previous] * 9) + ']')
        previous = name
    return f'{key}: {{' + ', '.join(parts) + '}\n'


def test_every_input_file_is_a_capped_regular_file_read_without_blocking(tmp_path):
    """Findings 1 and 6: a FIFO, /dev/zero and an alias bomb as scenario, sweep spec, graph
    and parameter file: each refused at once, exit 2, one line naming the file."""
    fifo = tmp_path / 'fifo.yaml'
    os.mkfifo(fifo)
    bomb = tmp_path / 'bomb.yaml'
    bomb.write_text(_alias_bomb())
    spec_bomb = tmp_path / 'spec_bomb.yaml'
    spec_bomb.write_text('scenario: s.yaml\n' + _alias_bomb('axes'))
    spec_fifo = tmp_path / 'spec_fifo.yaml'
    spec_fifo.write_text(f'scenario: {fifo}\nplant: lip\naxes: {{seed: {{values: [0]}}}}\n')
    graphs = {}
    for name, parameter_file in (('zero', '/dev/zero'), ('fifo', str(fifo)),
                                 ('bomb', str(bomb))):
        graphs[name] = tmp_path / f'graph_{name}.yaml'
        graphs[name].write_text('duration: 0.5\nnodes:\n  - executable: lip_plant\n'
                                f'    parameter_files: [{parameter_file}]\n')
    walk = ['walk', '--plant', 'lip', '--no-plots', '--out', str(tmp_path / 'run'),
            '--scenario']
    cases = [walk + [str(fifo)], walk + ['/dev/zero'], walk + [str(bomb)],
             ['sweep', str(fifo), '--out', str(tmp_path / 's')],
             ['sweep', '/dev/zero', '--out', str(tmp_path / 's')],
             ['sweep', str(spec_bomb), '--out', str(tmp_path / 's')],
             ['sweep', str(spec_fifo), '--out', str(tmp_path / 's')],
             ['run-graph', str(fifo)], ['run-graph', str(bomb)],
             *(['run-graph', str(g)] for g in graphs.values())]
    results = run_cases(tmp_path, cases)
    expected = [(fifo, 'FIFO'), ('/dev/zero', 'character device'), (bomb, 'alias'),
                (fifo, 'FIFO'), ('/dev/zero', 'character device'), (spec_bomb, 'alias'),
                (fifo, 'FIFO'), (fifo, 'FIFO'), (bomb, 'not a valid graph file'),
                ('/dev/zero', 'character device'), (fifo, 'FIFO'), (bomb, 'alias')]
    for result, (path, what) in zip(results, expected, strict=True):
        assert_one_line(result, 2, str(path), what)
    assert not (tmp_path / 'run').exists() and not (tmp_path / 's').exists()


def test_yaml_that_would_be_misread_is_refused(tmp_path):
    """Finding 10: a key twice (a 2 s scenario walked 30 s), `planner: 0` and `link: 0`
    read as empty; finding 9: a 400-digit integer (exit 3: OverflowError)."""
    files = {'twice': 'duration: 2\nduration: 30\n', 'planner': 'duration: 1\nplanner: 0\n',
             'link': 'duration: 1\npushes: [{t: 0.5, force: [1, 0, 0], link: 0}]\n',
             'huge': 'duration: 1' + '0' * 400 + '\n',
             'digits': 'duration: 1\ncommands: [{t: 0, vx: ' + '9' * 5000 + '}]\n',
             'planner_huge': 'duration: 1\nplanner: {step_duration: 1' + '0' * 400 + '}\n'}
    for name, text in files.items():
        (tmp_path / f'{name}.yaml').write_text(text)
    cases = [['walk', '--plant', 'lip', '--no-plots', '--out', str(tmp_path / 'run'),
              '--scenario', str(tmp_path / f'{name}.yaml')] for name in files]
    results = run_cases(tmp_path, cases)
    words = {'twice': ["'duration' twice", 'line 2'], 'planner': ["'planner'", 'mapping'],
             'link': ["'link'", 'string'], 'huge': ['duration', '401 digits'],
             'digits': ['4300 digits'], 'planner_huge': ['step_duration', '401 digits']}
    for result, name in zip(results, files, strict=True):
        assert_one_line(result, 2, f'{name}.yaml', *words[name])
    assert not (tmp_path / 'run').exists()


def _walk(out, scenario, *extra):
    from ismpc_ros import cli
    return cli.main(['walk', '--plant', 'lip', '--scenario', str(scenario), '--out', str(out),
                     '--no-plots', *extra])


def _error_line(capsys):
    err = capsys.readouterr().err.strip()
    assert 'Traceback' not in err and len(err.splitlines()) == 1, err
    return err


def _start_walk(tmp_path, out, scenario, *extra):
    return subprocess.Popen(
        [sys.executable, '-m', 'ismpc_ros.cli', 'walk', '--plant', 'lip', '--scenario',
         str(scenario), '--out', str(out), '--no-plots', *extra],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_env(), cwd=tmp_path)


def _wait_for(process, word='walked'):
    for line in process.stdout:
        if word in line:
            return line
    raise AssertionError(f'the walk ended early: {process.stderr.read()}')


def test_a_live_run_directory_is_locked_and_a_stale_lock_is_not(tmp_path, capsys):
    """Finding 3: walk B --overwrite into walk A's directory deleted A's live bag."""
    import signal
    long = tmp_path / 'long.yaml'
    long.write_text('duration: 600\ncommands: [{t: 0, vx: 0.05}]\n')
    short = tmp_path / 'short.yaml'
    short.write_text(SHORT)
    out = tmp_path / 'run'
    walk_a = _start_walk(tmp_path, out, long)
    try:
        _wait_for(walk_a)
        assert _walk(out, short, '--overwrite') == 2
        err = _error_line(capsys)
        assert 'in use by another run' in err and f'pid {walk_a.pid}' in err, err
        assert (out / 'bag' / 'bag.mcap').is_file() and (out / '.ismpc.lock').is_file()
    finally:
        walk_a.send_signal(signal.SIGTERM)
        _, stderr = walk_a.communicate(timeout=120)
    assert walk_a.returncode == 143, stderr
    assert json.loads((out / 'summary.json').read_text())['interrupted']
    assert (out / 'bag' / 'metadata.yaml').is_file() and not (out / '.ismpc.lock').exists()
    # a lock left by a run that died (the kernel dropped its flock; its pid is gone)
    (out / '.ismpc.lock').write_text('pid 999999999 on elsewhere: ismpc walk\n')
    assert _walk(out, short, '--overwrite') == 0
    assert json.loads((out / 'summary.json').read_text())['duration'] == 0.5
    assert not (out / '.ismpc.lock').exists()


def test_overwrite_removes_only_what_the_manifest_lists_all_or_nothing(tmp_path, capsys,
                                                                        monkeypatch):
    """Finding 5: a user's logs/, params/ and summary.json wiped by --overwrite; a removal
    that fails half-way had already deleted bag/. Finding 10: a metadata.yaml.tmp left in
    bag/ blocked --overwrite."""
    short = tmp_path / 'short.yaml'
    short.write_text(SHORT)
    users = tmp_path / 'users'
    for name, text in (('logs/my.log', 'a'), ('params/mine.yaml', 'x: 1'),
                       ('summary.json', '{"mine": 1}')):
        (users / name).parent.mkdir(parents=True, exist_ok=True)
        (users / name).write_text(text)
    assert _walk(users, short, '--overwrite') == 2
    assert 'summary.json' in _error_line(capsys)
    assert sorted(str(p.relative_to(users)) for p in users.rglob('*')) == [
        'logs', 'logs/my.log', 'params', 'params/mine.yaml', 'summary.json']

    out = tmp_path / 'run'
    assert _walk(out, short) == 0
    (out / 'notes.txt').write_text('mine')  # beside a run: left alone
    (out / 'bag' / 'metadata.yaml.tmp').write_text('left by a full disk')
    assert _walk(out, short, '--overwrite') == 0
    assert (out / 'notes.txt').read_text() == 'mine'
    assert not (out / 'bag' / 'metadata.yaml.tmp').exists()
    (out / 'bag' / 'thesis.tex').write_text('x')  # in the run's bag/: not the run's
    assert _walk(out, short, '--overwrite') == 2
    assert 'bag/thesis.tex' in _error_line(capsys)
    (out / 'bag' / 'thesis.tex').unlink()

    import shutil
    real_rename, real_rmtree, real_unlink = os.rename, shutil.rmtree, os.unlink

    def refuse(path):
        if 'summary.json' in str(path):
            raise PermissionError(13, 'Permission denied', str(path))
    monkeypatch.setattr(os, 'rename', lambda a, b: (refuse(a), real_rename(a, b)))
    monkeypatch.setattr(os, 'unlink', lambda p, **k: (refuse(p), real_unlink(p, **k)))
    monkeypatch.setattr(shutil, 'rmtree', lambda p, *a, **k: (refuse(p), real_rmtree(p, *a, **k)))
    before = sorted(str(p.relative_to(out)) for p in out.rglob('*'))
    assert _walk(out, short, '--overwrite') == 2  # summary.json cannot go: nothing goes
    assert 'nothing was touched' in _error_line(capsys)
    assert sorted(str(p.relative_to(out)) for p in out.rglob('*')) == before


def test_an_internal_error_never_replaces_a_users_file(tmp_path, capsys, monkeypatch):
    """Finding 4: an internal error wrote error.log over the user's file of that name."""
    from ismpc_ros import cli
    import ismpc_ros.runs.standalone
    short = tmp_path / 'short.yaml'
    short.write_text(SHORT)
    out = tmp_path / 'run'
    out.mkdir()
    (out / 'error.log').write_text('my notes')

    def broken(*args, **kwargs):
        raise RuntimeError('something nobody foresaw')
    monkeypatch.setattr(ismpc_ros.runs.standalone.reading, 'summarize', broken)
    assert cli.main(['walk', '--plant', 'lip', '--scenario', str(short), '--out', str(out),
                     '--no-plots']) == 3
    err = _error_line(capsys)
    assert 'internal error' in err and str(out / 'error.log') not in err
    assert (out / 'error.log').read_text() == 'my notes'


def _command(name, out, short, walk):
    """The argv of a quick run of `name` writing into directory `out`; the entry it writes."""
    return {
        'lip-compare': (['lip-compare', '--out', str(out), '--duration', '2.5', '--horizons',
                         '0.6', '--no-tail-study', '--no-plots'], 'metrics.json'),
        'lip-walk': (['lip-walk', '--scenario', str(short), '--out', str(out), '--no-plots'],
                     'short/'),
        'bench': (['bench', '--json', str(out / 'bench.json'), '--horizons', '20', '--ticks',
                   '5', '--warmup', '1', '--rounds', '1', '--schemes', 'ismpc'], 'bench.json'),
        'plot': (['plot', str(walk / 'bag'), '--out', str(out)], 'top_view.png'),
    }[name]


@pytest.mark.parametrize('name', ['lip-compare', 'lip-walk', 'bench', 'plot'])
def test_every_commands_output_is_locked_and_manifested_like_a_walks(tmp_path, capsys, name):
    """Issue 27, findings 3-5 for the other commands: `plot`, `lip-compare`, `lip-walk` and
    `bench --json` wrote into their output over anything there (a user's file, a live run's
    output), without a lock or a record of what they wrote."""
    from ismpc_ros import cli
    from ismpc_ros.runs.directory import MANIFEST, RunDirectory
    short = tmp_path / 'short.yaml'
    short.write_text(SHORT)
    walk = tmp_path / 'walk'
    assert _walk(walk, short) == 0
    capsys.readouterr()

    def run(out, *extra):
        argv, entry = _command(name, out, short, walk)
        return cli.main([*argv, *extra]), entry
    out = tmp_path / 'out'
    code, entry = run(out)
    assert code == 0, capsys.readouterr().err
    entries = json.loads((out / MANIFEST).read_text())['entries']
    assert entry.rstrip('/') in entries and not (out / '.ismpc.lock').exists()
    before = (out / entry.rstrip('/')).stat().st_mtime_ns
    capsys.readouterr()
    assert run(out)[0] == 2  # a previous run's output: only with --overwrite
    err = _error_line(capsys)
    assert 'holds a previous run' in err and entry in err and '--overwrite' in err, err
    assert (out / entry.rstrip('/')).stat().st_mtime_ns == before
    assert run(out, '--overwrite')[0] == 0
    capsys.readouterr()

    users = tmp_path / 'users'  # a file of the output's name that no run wrote
    users.mkdir()
    mine = users / entry.rstrip('/')
    if entry.endswith('/'):
        mine.mkdir()
        (mine / 'notes.txt').write_text('mine')
    else:
        mine.write_text('mine')
    for extra in ((), ('--overwrite',)):
        assert run(users, *extra)[0] == 2
        err = _error_line(capsys)
        assert 'no run recorded writing it' in err and 'nothing was touched' in err, err
    assert sorted(p.name for p in users.rglob('*')) == sorted(
        [mine.name] + (['notes.txt'] if entry.endswith('/') else []))
    assert (mine / 'notes.txt' if entry.endswith('/') else mine).read_text() == 'mine'

    held = RunDirectory.open(out, [], shared=True, command='a test')  # another run holds it
    try:
        assert run(out, '--overwrite')[0] == 2
        assert 'in use by another run' in _error_line(capsys)
    finally:
        held.close()
    if name in ('plot', 'bench'):  # shared: what other runs recorded there stays
        other = walk if name == 'plot' else out
        if name == 'plot':
            assert cli.main(['plot', str(walk), '--overwrite']) == 0
        kept = json.loads((other / MANIFEST).read_text())['entries']
        assert all((other / n).exists() for n in kept)
        if name == 'plot':
            assert {'bag', 'summary.json', 'top_view.png'} <= set(kept)
            assert (walk / 'bag' / 'metadata.yaml').is_file()


def test_an_internal_error_of_any_command_never_replaces_a_users_file(tmp_path, capsys,
                                                                    monkeypatch):
    """Finding 4 for the other commands: the traceback goes to DIR/error.log only where no
    such file is (and is recorded), else to a file under the temporary directory."""
    from ismpc_ros import cli
    from ismpc_ros.commands import lip_compare
    from ismpc_ros.runs.directory import MANIFEST

    def broken(*args, **kwargs):
        raise RuntimeError('something nobody foresaw')
    monkeypatch.setattr(lip_compare, '_compare', broken)
    argv, _ = _command('lip-compare', tmp_path / 'users', tmp_path, tmp_path)
    (tmp_path / 'users').mkdir()
    (tmp_path / 'users' / 'error.log').write_text('my notes')
    assert cli.main(argv) == 3
    err = _error_line(capsys)
    assert 'internal error' in err and str(tmp_path / 'users' / 'error.log') not in err, err
    assert (tmp_path / 'users' / 'error.log').read_text() == 'my notes'
    argv, _ = _command('lip-compare', tmp_path / 'out', tmp_path, tmp_path)
    assert cli.main(argv) == 3
    log = tmp_path / 'out' / 'error.log'
    assert str(log) in _error_line(capsys) and 'RuntimeError' in log.read_text()
    assert 'error.log' in json.loads((tmp_path / 'out' / MANIFEST).read_text())['entries']


@pytest.mark.parametrize('out', ['', '/'])
def test_out_must_name_a_directory_of_its_own(tmp_path, capsys, monkeypatch, out):
    """Finding 10: --out '' wrote into the current directory, --out / was not refused."""
    from ismpc_ros import cli
    short = tmp_path / 'short.yaml'
    short.write_text(SHORT)
    cwd = tmp_path / 'cwd'
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    import ismpc_ros.runs.standalone
    import ismpc_ros.sweeps.run

    def never(*args, **kwargs):  # (without the check, a walk into / would write /bag)
        raise AssertionError(f'a run was started with --out {out!r}')
    monkeypatch.setattr(ismpc_ros.runs.standalone, 'run_walk', never)
    monkeypatch.setattr(ismpc_ros.sweeps.run, 'run_sweep', never)
    for command in (['walk', '--plant', 'lip', '--scenario', str(short)],
                    ['sweep', str(short)]):
        with pytest.raises(SystemExit) as done:
            cli.main([*command, '--out', out])
        assert done.value.code == 2 and '--out' in capsys.readouterr().err
    assert list(cwd.iterdir()) == []


PHASES = ('startup', 'loop', 'close', 'summary', 'plots', 'write')


def test_sigterm_and_sighup_in_every_phase_keep_the_bag_and_the_summary(tmp_path):
    """Finding 2: signals were deferred only inside the loop (after it, the bag lost its
    footer and metadata.yaml and there was no summary.json); SIGHUP was not handled at all;
    finding 10: after a second signal no summary and no line saying where the bag is."""
    import signal
    scenario = tmp_path / 'walk.yaml'
    scenario.write_text('duration: 1.0\ncommands: [{t: 0.0, vx: 0.05}]\n')
    cases = [[phase, name, 1] for phase in PHASES for name in ('SIGTERM', 'SIGHUP')]
    cases += [['startup', 'SIGTERM', 2], ['loop', 'SIGINT', 2], ['close', 'SIGTERM', 2],
              ['summary', 'SIGHUP', 2], ['plots', 'SIGINT', 2]]
    done = subprocess.run([sys.executable, str(Path(__file__).parent / 'signal_phases.py'),
                           str(tmp_path), str(scenario), json.dumps(cases)],
                          capture_output=True, text=True, env=_env(), cwd=tmp_path,
                          timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    for result in json.loads(done.stdout.splitlines()[-1]):
        (phase, name, count), number = result['case'], int(getattr(signal, result['case'][1]))
        case = f'{name} x{count} in {phase}: {result}'
        assert result['code'] == 128 + number, case
        assert result['bag'] == ['bag.mcap', 'metadata.yaml'], case  # closed, with metadata
        summary = result['summary']
        assert summary is not None and summary['interrupted'] and summary['signal'] == number, \
            case
        err = result['stderr'].strip()
        assert len(err.splitlines()) == 1 and f'interrupted by {name}' in err, case
        assert '/bag is closed' in err and 'Traceback' not in err, case
        assert not result['lock'], case
        if count == 1 and phase in ('startup', 'loop', 'close', 'summary', 'write'):
            assert 'metrics' not in summary and summary['duration'] == pytest.approx(
                {'startup': 0.0, 'loop': 0.3}.get(phase, 1.0), abs=0.11), case
        if count == 2 and phase != 'plots':  # a second signal: the bag closed, no metrics
            assert summary.get('metrics', '').startswith('skipped after a second signal'), case
        if count == 2 and phase == 'plots':  # the metrics were there: the plots are cut
            assert 'metrics' not in summary and summary['plot_error'].startswith('skipped'), \
                case
        if phase == 'plots':
            assert (result['plots'] == ['time_series.png', 'top_view.png']) == (count == 1), case


def test_a_full_disk_names_the_file_and_says_where_the_bag_is(tmp_path, capsys):
    """Finding 10: 'ismpc walk: error: File too large', no file named, no word of the bag."""
    scenario = tmp_path / 'walk.yaml'
    scenario.write_text('duration: 10\ncommands: [{t: 0, vx: 0.05}]\n')  # 4 MB of bag
    out = tmp_path / 'run'

    def limit_file_size():  # the first 1 MB chunk fits, the second does not
        resource.setrlimit(resource.RLIMIT_FSIZE, (1_500_000, 1_500_000))
    done = subprocess.run([sys.executable, '-m', 'ismpc_ros.cli', 'walk', '--plant', 'lip',
                           '--scenario', str(scenario), '--out', str(out), '--no-plots'],
                          capture_output=True, text=True, env=_env(), cwd=tmp_path,
                          timeout=300, preexec_fn=limit_file_size)
    err = done.stderr.strip()
    assert done.returncode == 2 and len(err.splitlines()) == 1, err
    assert str(out / 'bag' / 'bag.mcap') in err and 'ulimit -f' in err, err
    assert f'the bag {out / "bag"} keeps what was written' in err, err
    from ismpc_ros import cli
    capsys.readouterr()
    assert cli.main(['bag-info', str(out)]) == 0  # its first chunk, recovered
    assert 'recovered by streaming' in capsys.readouterr().out
    short = tmp_path / 'short.yaml'
    short.write_text(SHORT)
    assert _walk(out, short, '--overwrite') == 0  # the manifest covers what it left


def test_a_walk_under_a_memory_limit_it_cannot_meet_is_refused_before_it_starts(tmp_path):
    """Finding 8: under `ulimit -v 450000` the walk spun in OpenBLAS's allocator (from the
    whole-body SVD, the GIL held) and two SIGTERMs did nothing; only SIGKILL ended it."""
    out = tmp_path / 'run'

    def limit(resource_id, kib):
        def apply():
            resource.setrlimit(resource_id, (kib * 1024, kib * 1024))
        return apply
    for plant, resource_id, kib, words in (
            ('pybullet', resource.RLIMIT_AS, 450_000, ['ulimit -v 450000', 'pybullet']),
            ('lip', resource.RLIMIT_DATA, 150_000, ['ulimit -d 150000', 'lip'])):
        done = subprocess.run(
            [sys.executable, '-m', 'ismpc_ros.cli', 'walk', '--plant', plant, '--scenario',
             str(REPO / 'config' / 'scenarios' / 'straight.yaml'), '--out', str(out),
             '--no-plots'], capture_output=True, text=True, env=_env(), cwd=tmp_path,
            timeout=120, preexec_fn=limit(resource_id, kib))
        err = done.stderr.strip()
        assert done.returncode == 2 and len(err.splitlines()) == 1, err
        for word in words:
            assert word in err, err
        assert not out.exists()


def _under_memory_limit(kib):
    def apply():
        resource.setrlimit(resource.RLIMIT_AS, (kib * 1024, kib * 1024))
    return apply


def test_the_robots_graph_and_sweep_under_a_memory_limit_are_refused_before_they_start(
        tmp_path):
    """Finding 8 beyond the walk: `run-graph` of the robot's graph under `ulimit -v 450000`
    spun in OpenBLAS as the walk did (alive 10 s after SIGTERM); a sweep ran every walk to
    be refused, one error row each, exit 1."""
    spec = tmp_path / 'spec.yaml'
    (tmp_path / 'base.yaml').write_text('duration: 1\ncommands: [{t: 0, vx: 0.05}]\n')
    spec.write_text(f"scenario: {tmp_path / 'base.yaml'}\nplant: pybullet\n"
                    'axes:\n  duration: {values: [5.0, 6.0]}\n')
    for argv in (['run-graph', str(REPO / 'launch' / 'nao_sim.graph.yaml'), '--duration', '5'],
                 ['sweep', str(spec), '--out', str(tmp_path / 'sweep')]):
        done = subprocess.run([sys.executable, '-m', 'ismpc_ros.cli', *argv],
                              capture_output=True, text=True, env=_env(), cwd=tmp_path,
                              timeout=120, preexec_fn=_under_memory_limit(450_000))
        err = done.stderr.strip()
        assert done.returncode == 2 and len(err.splitlines()) == 1, (argv, err)
        assert 'ulimit -v 450000' in err and 'OpenBLAS' in err, err
    assert not (tmp_path / 'sweep').exists()


@pytest.mark.parametrize('argv, started', [
    (['bench', '--schemes', 'ismpc', '--horizons', '2000', '--rounds', '1'], 'scheme'),
    (['lip-compare', '--out', 'out', '--horizons', '20', '--duration', '30', '--no-plots'],
     'out/.ismpc.lock')])
def test_heavy_numerics_under_a_memory_limit_end_on_sigterm(tmp_path, argv, started):
    """Finding 8 for the other heavy native paths: the largest bench horizon and a 20 s
    lip-compare horizon under `ulimit -v 450000` (OSQP and numpy: a failed allocation is a
    MemoryError, exit 2, not a spin) end on SIGTERM with 143 once they are computing."""
    import signal
    process = subprocess.Popen([sys.executable, '-m', 'ismpc_ros.cli', *argv],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               env={**_env(), 'PYTHONUNBUFFERED': '1'}, cwd=tmp_path,
                               preexec_fn=_under_memory_limit(450_000))
    try:
        if '/' in started:  # the run holds its directory: it computes from here
            _wait(lambda: (tmp_path / started).exists() or process.poll() is not None, 120,
                  'lip-compare did not start')
        else:
            for line in process.stdout:
                if line.startswith(started):
                    break
        assert process.poll() is None, process.communicate()
        process.send_signal(signal.SIGTERM)
        _, err = process.communicate(timeout=60)  # a bound: a spin would never end
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 143 and 'interrupted by SIGTERM' in err, err


def _sweep_spec(tmp_path, durations, timeout=900):
    base = tmp_path / 'base.yaml'
    base.write_text('duration: 1\ncommands: [{t: 0, vx: 0.05}]\n')
    spec = tmp_path / 'spec.yaml'
    spec.write_text(f'scenario: {base}\nplant: lip\ntimeout: {timeout}\n'
                    f'axes:\n  duration: {{values: {list(durations)}}}\n')
    return spec


def _start_sweep(tmp_path, spec, out, *extra):
    return subprocess.Popen([sys.executable, '-m', 'ismpc_ros.cli', 'sweep', str(spec), '--out',
                             str(out), '--workers', '2', *extra], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env=_env(), cwd=tmp_path)


def _walk_pids(out) -> dict:
    """{point directory: pid} of the walks whose lock is in the sweep's points/."""
    from ismpc_ros.runs.directory import lock_holder
    pids = {}
    for point in sorted((out / 'points').glob('*')):
        holder = lock_holder(point)
        if holder and holder.startswith('pid '):
            pids[point] = int(holder.split()[1])
    return pids


def _alive(pid: int) -> bool:
    try:
        state = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()[0]
    except OSError:
        return False
    return state not in ('Z', 'X')


def _wait(condition, timeout: float, what: str):
    import time
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, what
        time.sleep(0.2)


def test_no_walk_outlives_a_killed_sweep(tmp_path):
    """Finding 7: SIGKILL of `ismpc sweep` left its walks running as orphans."""
    import signal
    out = tmp_path / 'sweep'
    sweep = _start_sweep(tmp_path, _sweep_spec(tmp_path, [600.0, 601.0]), out)
    pids = {}
    try:
        _wait(lambda: len(pids.update(_walk_pids(out)) or pids) == 2, 120,
              'the two walks did not start')
        sweep.send_signal(signal.SIGKILL)
        sweep.communicate(timeout=60)
        _wait(lambda: not any(_alive(pid) for pid in pids.values()), 60,
              f'walks outlived their sweep: {pids}')
    finally:
        for pid in pids.values():  # (the walks of this test, should they be left)
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)
    for point in pids:  # each closed its bag (the parent-death signal is SIGTERM)
        assert (point / 'bag' / 'metadata.yaml').is_file(), point
    assert (out / 'results.csv').read_text().count('\n') == 1  # the header: nothing finished


def _walks_of(out) -> list[int]:
    """Pids of the live walks whose command line names a directory below `out`."""
    pids = []
    for entry in Path('/proc').iterdir():
        if entry.name.isdigit():
            try:
                command = (entry / 'cmdline').read_bytes().split(b'\0')
            except OSError:
                continue
            if b'walk' in command and any(str(out).encode() in part for part in command) \
                    and _alive(int(entry.name)):
                pids.append(int(entry.name))
    return pids


def test_sigterm_stops_scheduling_at_once(tmp_path):
    """Finding 7: a sweep of many points printed 'interrupted' on SIGTERM and went on for
    minutes (the points were all handed to the pool first, and the walks killed at the signal
    made room for queued ones before the pool was shut down)."""
    import signal
    spec = tmp_path / 'spec.yaml'
    (tmp_path / 'base.yaml').write_text('duration: 1\ncommands: [{t: 0, vx: 0.05}]\n')
    spec.write_text(f'scenario: {tmp_path / "base.yaml"}\nplant: lip\ntimeout: 900\naxes:\n'
                    '  duration: {range: [600.0, 700.0], count: 50000}\n')
    out = tmp_path / 'sweep'
    sweep = _start_sweep(tmp_path, spec, out)
    try:
        _wait_for(sweep, '50000 points')  # the points are ready: scheduling begins
        _wait(lambda: _walks_of(out), 60, 'no walk started')  # scheduling is under way
        sweep.send_signal(signal.SIGTERM)
        stdout, _ = sweep.communicate(timeout=60)
        _wait(lambda: not _walks_of(out), 30, f'walks left: {_walks_of(out)}')
    finally:
        if sweep.poll() is None:
            sweep.kill()
        for pid in _walks_of(out):
            os.kill(pid, signal.SIGKILL)
    assert sweep.returncode == 143 and 'interrupted' in stdout, stdout
    started = list((out / 'points').iterdir()) if (out / 'points').is_dir() else []
    assert len(started) <= 2, started  # none started after the signal


def test_a_ctrl_c_reaches_every_walk_and_a_resume_runs_only_what_did_not_finish(tmp_path):
    """Finding 7: the walks ran in sessions of their own, out of the terminal's reach; in
    the sweep's process group, each takes the ^C itself, closes its bag, and is not a
    result (a resume runs it again; finished points are skipped)."""
    import csv
    import signal
    out = tmp_path / 'sweep'
    spec = _sweep_spec(tmp_path, [0.3, 0.4] + [600.0 + i for i in range(20)])
    sweep = subprocess.Popen([sys.executable, '-m', 'ismpc_ros.cli', 'sweep', str(spec),
                              '--out', str(out), '--workers', '2'], stdout=subprocess.PIPE,
                             stderr=subprocess.STDOUT, text=True, env=_env(), cwd=tmp_path,
                             start_new_session=True)  # a terminal of its own, as it were
    pids = {}
    try:
        _wait_for(sweep, '[2/22]')  # the two short points are done, two long ones run
        _wait(lambda: len(pids.update(_walk_pids(out)) or pids) == 2, 120,
              'the two long walks did not start')
        os.killpg(sweep.pid, signal.SIGINT)  # ^C: the terminal signals the foreground group
        stdout, _ = sweep.communicate(timeout=60)
    finally:
        if sweep.poll() is None:
            sweep.kill()
        for pid in pids.values():
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)
    assert sweep.returncode == 130 and 'interrupted' in stdout, stdout
    for point in pids:  # each walk was stopped (the ^C, or the sweep's SIGTERM on it when
        # that comes first: the two race) and closed its bag
        summary = json.loads((point / 'summary.json').read_text())
        assert summary['interrupted'] and summary['signal'] in (signal.SIGINT, signal.SIGTERM), \
            point
        assert (point / 'bag' / 'metadata.yaml').is_file(), point
    with open(out / 'results.csv', newline='') as table:
        rows = list(csv.DictReader(table))
    assert sorted(float(r['duration']) for r in rows) == [0.3, 0.4]  # finished ones only
    assert {r['status'] for r in rows} == {'ok'}
    resumed = subprocess.run([sys.executable, '-m', 'ismpc_ros.cli', 'sweep', str(spec),
                              '--out', str(out), '--limit', '2'], capture_output=True,
                             text=True, env=_env(), cwd=tmp_path, timeout=120)
    assert resumed.returncode == 0 and '2 points (2 already in' in resumed.stdout, resumed


def test_a_point_still_held_by_a_walk_is_not_run_again_into_its_directory(tmp_path,
                                                                          monkeypatch):
    """Finding 7: a resume ran points again into the directories their orphaned walks still
    wrote into (it deleted them first)."""
    from ismpc_ros.runs.directory import RunDirectory
    from ismpc_ros.runs.standalone import WALK_OUTPUTS
    from ismpc_ros.sweeps import point
    from ismpc_ros.sweeps.spec import load_spec
    monkeypatch.setattr(point, 'LOCK_WAIT', 0.5)
    spec = load_spec(_sweep_spec(tmp_path, [0.3]))
    run_dir = tmp_path / 'points' / 'p'
    walk = point.prepare_point({'duration': 0.3}, spec.scenario_data, 'lip', {})
    task = {'id': 'p', 'params': {'duration': 0.3}, 'walk': walk, 'plant': 'lip',
            'metrics': ['fell'], 'timeout': 60, 'physics_in_process': True,
            'run_dir': str(run_dir), 'keep_bags': False}
    held = RunDirectory.open(run_dir, WALK_OUTPUTS, command='ismpc walk')  # a live walk's
    try:
        (run_dir / 'walk.log').write_text('still running')
        row = point.run_point(task)
        assert row['status'] == point.INTERRUPTED and 'still in use' in row['message'], row
        assert (run_dir / 'walk.log').read_text() == 'still running'
    finally:
        held.close()
    point.allow_running()
    assert point.run_point(task)['status'] == 'ok'  # once it is free


def _bag_of(path, topics):
    """A bag of (topic, type, [raw CDR, ...]) written by the suite's recorder."""
    from ismpc_ros.runtime.recorder import BagRecorder, offered_qos
    from ismpc_ros.wire import msgs
    with BagRecorder(path, msgs.typestore()) as recorder:
        for topic, msgtype, payloads in topics:
            recorder.add_topic(topic, msgtype, offered_qos(10))
            for i, data in enumerate(payloads):
                recorder.write(topic, i * 10**8, data)
    return path


def test_damaged_and_foreign_bags_are_read_as_far_as_they_can_be(tmp_path):
    """Finding 9: a 4 KB bit flip (OverflowError), a foreign bag (AttributeError: no
    'position'), a message that does not deserialise (SerdeError) and `plot` of a bag
    without walk topics were internal errors (exit 3); a bit-flipped bag is now recovered as
    a truncated one is. Finding 10: `bag-info` exited 0 for a file with nothing readable;
    finding 1: a bag's files are read as regular files (a FIFO listed in metadata.yaml)."""
    import shutil

    from ismpc_ros.wire import msgs
    walk = tmp_path / 'walk.yaml'
    walk.write_text('duration: 10\ncommands: [{t: 0, vx: 0.05}]\n')  # 4 MB: 4 chunks
    assert _walk(tmp_path / 'run', walk) == 0
    complete = tmp_path / 'run' / 'bag'
    flipped = tmp_path / 'flipped'
    shutil.copytree(complete, flipped)
    data = bytearray((flipped / 'bag.mcap').read_bytes())
    for start in (409_600, 2_000_000):  # 4 KB each, in two chunks
        data[start:start + 4096] = bytes(b ^ 0xFF for b in data[start:start + 4096])
    (flipped / 'bag.mcap').write_bytes(bytes(data))
    string = msgs.typestore().types['std_msgs/msg/String']
    text = msgs.typestore().serialize_cdr(string(data='hello'), 'std_msgs/msg/String')
    foreign = _bag_of(tmp_path / 'foreign', [('/walk/com_state', 'std_msgs/msg/String',
                                              [text] * 5)])
    chatter = _bag_of(tmp_path / 'chatter', [('/chatter', 'std_msgs/msg/String', [text] * 5)])
    garbled = _bag_of(tmp_path / 'garbled', [('/walk/mpc_status', 'ismpc/msg/MpcStatus',
                                              [b'\x00\x01\x00\x00\x05'] * 5)])
    junk = tmp_path / 'junk'
    junk.mkdir()
    (junk / 'junk.mcap').write_bytes(b'\x89MCAP0\r\n' + bytes(range(256)) * 400)
    listed_fifo = tmp_path / 'listed_fifo'
    shutil.copytree(complete, listed_fifo)
    (listed_fifo / 'bag.mcap').unlink()
    os.mkfifo(listed_fifo / 'bag.mcap')
    cases = [['bag-info', str(flipped)], ['plot', str(flipped), '--out', str(tmp_path / 'p')],
             ['bag-info', str(foreign)], ['plot', str(foreign), '--out', str(tmp_path / 'p')],
             ['plot', str(chatter), '--out', str(tmp_path / 'p')], ['bag-info', str(garbled)],
             ['bag-info', str(junk)], ['bag-info', str(listed_fifo)]]
    results = run_cases(tmp_path, cases)
    assert [code for code, _ in results] == [0, 0, 0, 2, 2, 0, 2, 2], results
    assert_one_line(results[3], 2, 'nothing to plot')
    assert_one_line(results[4], 2, 'nothing to plot')
    assert_one_line(results[6], 2, 'junk.mcap', 'nothing in it is readable')
    assert_one_line(results[7], 2, 'bag.mcap', 'FIFO')
    from ismpc_ros.bags import reading
    whole, damaged = reading.read_run(complete), reading.read_run(flipped)
    assert 'recovered by streaming' in damaged.recovered and 'damaged' in damaged.recovered
    assert len(whole.status) * 0.5 < len(damaged.status) < len(whole.status)
    assert (tmp_path / 'p' / 'top_view.png').is_file()
    notes = reading.read_run(foreign).notes + reading.read_run(garbled).notes
    assert any('std_msgs/msg/String, not ismpc/msg/CoMState' in n for n in notes), notes
    assert any('5 messages did not deserialise' in n for n in notes), notes


def test_absurd_numbers_are_bad_input_naming_the_option(tmp_path, capsys, monkeypatch):
    """Finding 9: absurd bench horizons (MemoryError, 'Maximum allowed size exceeded'),
    `run-graph --duration 1e308` (OverflowError) were internal errors, exit 3; finding 10:
    bench's errors named internal fields (horizon_duration), not --horizons."""
    from ismpc_ros import cli
    graph = REPO / 'launch' / 'lip_sim.graph.yaml'
    for argv, option in ((['bench', '--horizons', '100000000'], '--horizons'),
                         (['bench', '--horizons', '1' + '0' * 21], '--horizons'),
                         (['bench', '--horizons', '0'], '--horizons'),
                         (['run-graph', str(graph), '--duration', '1e308'], '--duration'),
                         (['lip-compare', '--out', str(tmp_path / 'c'), '--duration', '1e7'],
                          '--duration'),
                         (['lip-compare', '--out', str(tmp_path / 'c'), '--horizons', '1e6'],
                          '--horizons'),
                         (['sweep', 'spec.yaml', '--out', str(tmp_path / 's'), '--workers',
                           '0'], '--workers')):
        with pytest.raises(SystemExit) as done:
            cli.main(argv)
        err = capsys.readouterr().err
        assert done.value.code == 2 and f'argument {option}:' in err, (argv, err)
        assert 'horizon_duration' not in err
    # within argparse's range but past the planner's 10 s, or past the footsteps' plan
    assert cli.main(['bench', '--horizons', '1500', '--schemes', 'planner']) == 2
    err = _error_line(capsys)
    assert '--horizons 1500' in err and 'horizon_duration' not in err, err
    import ismpc_ros.commands.bench as bench
    assert bench.assigned_plan(5, 1, 2000).end_time >= (5 + 1 + 2000) * 0.01

    def greedy(args):
        raise MemoryError('Unable to allocate 2.98 GiB')
    monkeypatch.setattr(bench, 'run', greedy)  # the machine refuses what was asked: 2, not 3
    monkeypatch.setattr(cli, '_commands', lambda: [bench])
    assert cli.main(['bench']) == 2
    err = _error_line(capsys)
    assert 'out of memory' in err and 'internal error' not in err
    assert not (tmp_path / 'c').exists() and not (tmp_path / 's').exists()


def test_every_commands_help_states_the_exit_codes_and_bad_input_is_2(tmp_path):
    """The README's exit codes true for every command (issue 27): each --help has the table
    (with what 1 means for it, and `ismpc suite`'s 0 on a stop signal), and a bad input to
    each is 2 with one line; `suite` answered 1 to a scenario it could not read."""
    from ismpc_ros import cli
    parser = cli.build_parser()
    commands = next(a for a in parser._actions if a.dest == 'command').choices
    readme = (REPO / 'README.md').read_text(encoding='utf-8')
    for name, sub in commands.items():
        epilog = sub.epilog
        assert '2    bad input or usage' in epilog and '3    a defect of ours' in epilog, name
        stopped = '130  interrupted by SIGINT' in epilog
        assert stopped != (name == 'suite'), (name, epilog)
        assert f'`ismpc {name}' in readme, name
    assert '`ismpc suite` is a node process: 0' in readme
    bad = tmp_path / 'bad.yaml'
    bad.write_text('duration: [1\n')
    (tmp_path / 'dir.json').mkdir()
    cases = {'walk': ['walk', '--plant', 'lip', '--scenario', str(bad), '--out', 'w'],
             'lip-compare': ['lip-compare', '--out', 'l', '--duration', '1', '--transient', '2'],
             'lip-walk': ['lip-walk', '--scenario', str(bad), '--out', 'lw'],
             'sweep': ['sweep', str(bad), '--out', 's'],
             'bag-info': ['bag-info', str(bad)],
             'plot': ['plot', str(tmp_path / 'nothing')],
             'run-graph': ['run-graph', str(bad)],
             'bench': ['bench', '--json', str(tmp_path / 'dir.json')],
             'suite': ['suite', '--plant', 'lip', '--scenario', str(bad)]}
    assert set(cases) | {'ros-build'} == set(commands)  # (ros-build would build)
    results = run_cases(tmp_path, list(cases.values()))
    for name, result in zip(cases, results):
        if name == 'suite':  # (under rclpy the node's FATAL line comes with its log lines)
            assert result[0] == 2, result
        else:
            assert_one_line(result, 2)
    assert sorted(p.name for p in tmp_path.iterdir()) == ['bad.yaml', 'dir.json']


def test_ros_build_never_removes_what_it_did_not_build(tmp_path, capsys, monkeypatch):
    """`ismpc ros-build --prefix DIR --clean` removed DIR whole (a user's directory), and every
    build removed DIR/src: the prefix is a run directory now, resumed by a build, cleaned of
    exactly what a build recorded; a prefix an older ismpc built is taken as a build."""
    from ismpc_ros import cli
    from ismpc_ros.commands import ros_build
    from ismpc_ros.wire import ros_env
    builds = []

    def fake_build(base, log=print, clean=False):  # what colcon leaves, in seconds
        builds.append(base)
        for name in ('src/stand_in', 'build/ismpc', 'install/ismpc', 'log/latest'):
            (base / name).mkdir(parents=True, exist_ok=True)
        (base / 'build.log').write_text('built')
        (base / 'setup.sh').write_text('export X=1')
        return base / 'install'
    monkeypatch.setattr(ros_env, 'check_can_build', lambda: None)
    monkeypatch.setattr(ros_env, 'build', fake_build)
    monkeypatch.setattr(ros_build, '_check', lambda install: 0)

    users = tmp_path / 'users'
    (users / 'src').mkdir(parents=True)
    (users / 'src' / 'thesis.tex').write_text('mine')
    for extra in ((), ('--clean',)):
        assert cli.main(['ros-build', '--prefix', str(users), *extra]) == 2
        err = _error_line(capsys)
        assert 'src/ (holding thesis.tex)' in err and '--prefix' in err, err
    assert builds == [] and (users / 'src' / 'thesis.tex').read_text() == 'mine'

    prefix = tmp_path / 'prefix'
    assert cli.main(['ros-build', '--prefix', str(prefix)]) == 0
    (prefix / 'notes.txt').write_text('mine')  # beside a build: left alone
    (prefix / 'install' / 'ismpc' / 'old').write_text('a file of the earlier build')
    assert cli.main(['ros-build', '--prefix', str(prefix)]) == 0  # built on
    assert (prefix / 'install' / 'ismpc' / 'old').is_file()
    assert cli.main(['ros-build', '--prefix', str(prefix), '--clean']) == 0
    assert not (prefix / 'install' / 'ismpc' / 'old').exists()
    assert (prefix / 'notes.txt').read_text() == 'mine' and len(builds) == 3

    older = tmp_path / 'older'  # an older ismpc's build, without a manifest
    assert fake_build(older) == older / 'install'
    (older / 'install' / 'ismpc' / 'old').write_text('x')
    monkeypatch.setattr(ros_env, 'is_built', lambda install: install == older / 'install')
    assert cli.main(['ros-build', '--prefix', str(older), '--clean']) == 0
    assert not (older / 'install' / 'ismpc' / 'old').exists()
