"""Run `ismpc walk` (LIP plant) once per case with signals sent at a chosen phase of the walk;
print, per case, the exit code, stderr and what the run directory holds (as JSON).

`python signal_phases.py OUT_DIR SCENARIO CASES_JSON [runtime|rclpy]`, CASES_JSON a list of
[phase, signal name, how many] or [phase, signal name, how many, 'group']. The signals are
sent by the walk's own process at the start of the phase (`os.kill` of itself: the handler
runs before the phase's next line; with 'group', `os.killpg` of its process group, as a
terminal's ^C or hang-up reaches every process of the walk: run this script in a session of
its own), so each case hits its phase every time. The standalone runtime's phases:

* startup: building the nodes;  * loop: a step at t >= 0.3 s;  * close: closing the bag;
* summary: reading the bag for the summary;  * plots: drawing the plots;
* write: writing summary.json.

`--middleware rclpy`'s (every node a process):

* checks: finding the node executables (before the run directory);
* startup: the first look at the graph (the recorder and the nodes just started);
* loop: the first spin once /clock runs;  * close: stopping the first process;
* summary, plots, write: as above.

Only the `plots` cases draw the plots. With rclpy, `alive` lists the processes of the case
(found by a marker in their environment) still alive once `ismpc walk` returned.
"""

import contextlib
import json
import os
from pathlib import Path
import signal
import sys
import tempfile

CASE_ENV = 'ISMPC_SIGNAL_CASE'  # the marker of a case's processes


def _send(number: int, count: int, group: bool) -> None:
    for _ in range(count):
        if group:
            os.killpg(0, number)
        else:
            os.kill(os.getpid(), number)


def _targets(middleware: str) -> dict:
    """{phase: (owner, attribute, when)} where a phase starts."""
    from ismpc_ros.plots import walk as plots
    if middleware == 'rclpy':
        from ismpc_ros.runs import processes
        return {
            'checks': (processes, '_executable_dir', None),
            'startup': (processes._Monitor, 'graph_ready', None),
            'loop': (processes._Monitor, 'spin',
                     lambda monitor, *args: monitor.clock.first is not None),
            'close': (processes._Process, 'stop', None),
            'summary': (processes.reading, 'read_run', None),
            'plots': (plots, 'plot_run', None),
            'write': (processes, 'json_safe', None),
        }
    from ismpc_ros.runs import standalone
    from ismpc_ros.runtime import Runtime
    from ismpc_ros.runtime.recorder import BagRecorder
    return {
        'startup': (standalone, 'build_suite', None),
        'loop': (Runtime, 'run', lambda runtime, **kwargs: runtime.now_ns >= 300_000_000),
        'close': (BagRecorder, 'close', None),
        'summary': (standalone.reading, 'read_run', None),
        'plots': (plots, 'plot_run', None),
        'write': (standalone, 'json_safe', None),
    }


def _patch(middleware: str, phase: str, number: int, count: int, group: bool):
    """(object, attribute, original, replacement) that sends the signals at the start of
    `phase`."""
    owner, name, when = _targets(middleware)[phase]
    original = getattr(owner, name)
    sent = []

    def wrapper(*args, **kwargs):
        if not sent and (when is None or when(*args, **kwargs)):
            sent.append(True)
            _send(number, count, group)
        return original(*args, **kwargs)
    return owner, name, original, wrapper


def _alive(marker: str) -> list[int]:
    """Pids of live processes (not zombies) whose environment carries the marker."""
    found = []
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            environ = (entry / 'environ').read_bytes().split(b'\0')
            state = (entry / 'stat').read_text().rsplit(')', 1)[1].split()[0]
        except OSError:
            continue
        if marker.encode() in environ and state not in ('Z', 'X'):
            found.append(int(entry.name))
    return found


def main() -> None:
    from ismpc_ros import cli
    out, scenario, cases = Path(sys.argv[1]), sys.argv[2], json.loads(sys.argv[3])
    middleware = sys.argv[4] if len(sys.argv) > 4 else 'runtime'
    results = []
    for index, (phase, name, count, *group) in enumerate(cases):
        number = int(getattr(signal, name))
        owner, attribute, original, replacement = _patch(middleware, phase, number, count,
                                                         bool(group))
        run = out / f'{index}_{phase}_{name}_{count}{"_group" if group else ""}'
        marker = f'{CASE_ENV}={os.getpid()}-{index}'
        os.environ[CASE_ENV] = marker.split('=', 1)[1]
        # real files: rclpy's EventsExecutor enables faulthandler, which needs a file number
        err, printed = tempfile.TemporaryFile('w+'), tempfile.TemporaryFile('w+')
        setattr(owner, attribute, replacement)
        try:
            with contextlib.redirect_stderr(err), contextlib.redirect_stdout(printed):
                code = cli.main(['walk', '--plant', 'lip', '--scenario', scenario, '--out',
                                 str(run), '--middleware', middleware,
                                 *([] if phase == 'plots' else ['--no-plots'])])
        finally:
            setattr(owner, attribute, original)
        err.seek(0)
        summary = run / 'summary.json'
        results.append({
            'case': [phase, name, count, *group], 'code': code, 'stderr': err.read(),
            'bag': sorted(p.name for p in (run / 'bag').iterdir()) if (run / 'bag').is_dir()
            else None,
            'summary': json.loads(summary.read_text()) if summary.is_file() else None,
            'lock': (run / '.ismpc.lock').exists(),
            'plots': sorted(p.name for p in run.glob('*.png')),
            'alive': _alive(marker)})
    print(json.dumps(results))


if __name__ == '__main__':
    main()
