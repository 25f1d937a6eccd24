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
