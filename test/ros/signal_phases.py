"""Run `ismpc walk` (LIP plant) once per case with signals sent at a chosen phase of the walk;
print, per case, the exit code, stderr and what the run directory holds (as JSON).

`python signal_phases.py OUT_DIR SCENARIO CASES_JSON`, CASES_JSON a list of
[phase, signal name, how many]. The signals are sent by the walk's own process at the start of
the phase (`os.kill` of itself: the handler runs before the phase's next line), so each case
hits its phase every time:

* startup: building the nodes;  * loop: a step at t >= 0.3 s;  * close: closing the bag;
* summary: reading the bag for the summary;  * plots: drawing the plots;
* write: writing summary.json.

Only the `plots` cases draw the plots.
"""

import contextlib
import io
import json
import os
from pathlib import Path
import signal
import sys


def _send(number: int, count: int) -> None:
    for _ in range(count):
        os.kill(os.getpid(), number)


def _patch(phase: str, number: int, count: int):
    """(object, attribute, replacement) that sends the signals at the start of `phase`."""
    from ismpc_ros.plots import walk as plots
    from ismpc_ros.runs import standalone
    from ismpc_ros.runtime import Runtime
    from ismpc_ros.runtime.recorder import BagRecorder

    def before(function, when=lambda *args, **kwargs: True):
        sent = []

        def wrapper(*args, **kwargs):
            if not sent and when(*args, **kwargs):
                sent.append(True)
                _send(number, count)
            return function(*args, **kwargs)
        return wrapper
    targets = {
        'startup': (standalone, 'build_suite'),
        'loop': (Runtime, 'run'),
        'close': (BagRecorder, 'close'),
        'summary': (standalone.reading, 'read_run'),
        'plots': (plots, 'plot_run'),
        'write': (standalone, 'json_safe'),
    }
    owner, name = targets[phase]
    original = getattr(owner, name)
    when = (lambda runtime, **kwargs: runtime.now_ns >= 300_000_000) if phase == 'loop' \
        else (lambda *args, **kwargs: True)
    return owner, name, original, before(original, when)


def main() -> None:
    from ismpc_ros import cli
    out, scenario, cases = Path(sys.argv[1]), sys.argv[2], json.loads(sys.argv[3])
    results = []
    for index, (phase, name, count) in enumerate(cases):
        number = int(getattr(signal, name))
        owner, attribute, original, replacement = _patch(phase, number, count)
        run = out / f'{index}_{phase}_{name}_{count}'
        err = io.StringIO()
        setattr(owner, attribute, replacement)
        try:
            with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
                code = cli.main(['walk', '--plant', 'lip', '--scenario', scenario, '--out',
                                 str(run), *([] if phase == 'plots' else ['--no-plots'])])
        finally:
            setattr(owner, attribute, original)
        summary = run / 'summary.json'
        results.append({
            'case': [phase, name, count], 'code': code, 'stderr': err.getvalue(),
            'bag': sorted(p.name for p in (run / 'bag').iterdir()) if (run / 'bag').is_dir()
            else None,
            'summary': json.loads(summary.read_text()) if summary.is_file() else None,
            'lock': (run / '.ismpc.lock').exists(),
            'plots': sorted(p.name for p in run.glob('*.png'))})
    print(json.dumps(results))


if __name__ == '__main__':
    main()
