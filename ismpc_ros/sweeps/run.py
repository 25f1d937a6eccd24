"""`ismpc sweep`: many walks of one scenario, one table of results.

A sweep spec (`sweep_spec`) names a base scenario, the parameters to vary and the metrics to
keep. Each point is one `ismpc walk` in the standalone runtime (deterministic given its
seed), run by an executor (`sweep_executors`: a local pool by default, or Ray). The output
directory holds:

* `results.csv`: one row per finished point, in the order they finished: `point` (a hash of
  its parameters), `status` (`ok`, `fell`, `error`, `timeout`), the parameters, the metrics,
  `seconds` (its wall time), `cpu_seconds` and `peak_rss_mb` (its process tree's CPU time
  and peak resident memory, sampled every 0.2 s), `run_dir` and `message` (why an `error`);
* `points/<point>/`: each point's scenario.yaml, walk.log and summary.json; its bag only for
  a point that failed, or with `keep_bags`;
* `sweep.json`: the spec's fingerprint, so that a rerun into the same directory resumes
  (points already in the table are not run again) and a different spec is refused.

Rows are appended and flushed as points finish, so an interrupted sweep loses only the points
that were running.
"""

import csv
from dataclasses import dataclass
import json
import math
from pathlib import Path
import time

from ismpc_core.files import read_capped
from ismpc_ros.runs.directory import ANY, Output, RunDirectory
from ismpc_ros.runs.limits import check_memory
from ismpc_ros.sweeps.point import STATUSES, prepare_point
from ismpc_ros.sweeps.spec import SweepError, metric_columns, point_id

TABLE = 'results.csv'
STATE = 'sweep.json'
POINTS = Output('points', (ANY,))  # every point's run directory, the sweep's entirely
# what a sweep writes into its directory (runs.directory); push maps add the last two
SWEEP_OUTPUTS = (Output(TABLE), Output(STATE), POINTS, Output('push_map.csv'),
                 Output('push_map.png'))
TAIL_COLUMNS = ('seconds', 'cpu_seconds', 'peak_rss_mb', 'run_dir', 'message')
# read back as written: a point's hash can look like a number ('10464214e808' is 1e808)
TEXT_COLUMNS = frozenset({'point', 'status', 'variant', 'run_dir', 'message'})


class SweepInterrupted(KeyboardInterrupt):
    """A walk of the sweep was interrupted by a signal the sweep did not send: exit 128 + that
    signal (a ^C to the terminal's process group reaches a walk before the sweep handles its
    own: 130, as the sweep's own SIGINT; else 143); finished points are kept, and rerunning
    the sweep resumes it."""

    signal = 15

    def __init__(self, message: str, signum: int | None = None):
        super().__init__(message)
        if signum in (2, 1, 15):  # SIGINT, SIGHUP, SIGTERM: the walk's, as the sweep's own
            self.signal = int(signum)


def _cell(value) -> str:
    if value is None:
        return ''
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return repr(value)  # round-trips exactly
    return str(value)


def _parse_cell(text: str, column: str = ''):
    if column in TEXT_COLUMNS:
        return text
    if text == '':
        return None
    if text in ('true', 'false'):
        return text == 'true'
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


class ResultsTable:
    """`results.csv`: rows appended and flushed one at a time, read back typed."""

    def __init__(self, path: Path, columns: list[str]):
        self.path = Path(path)
        self.columns = list(columns)
        self.rows: dict[str, dict] = {}
        if self.path.is_file() and self.path.stat().st_size > 0:
            with open(self.path, newline='', encoding='utf-8') as f:
                reader = csv.DictReader(f)
                if reader.fieldnames != self.columns:
                    raise SweepError(f"{self.path}: its columns are not this sweep's; choose "
                                     'another --out or pass --overwrite')
                for raw in reader:
                    # a line torn by an interruption (too few or too many cells) is dropped
                    if raw.get('status') in STATUSES and None not in raw and \
                            None not in raw.values():
                        self.rows[raw['point']] = {k: _parse_cell(v, k) for k, v in raw.items()}
        with open(self.path, 'w', newline='', encoding='utf-8') as f:
            writer = csv.DictWriter(f, self.columns)
            writer.writeheader()
            for row in self.rows.values():
                writer.writerow({k: _cell(row.get(k)) for k in self.columns})

    def append(self, row: dict) -> None:
        """Write a row; it is kept as it reads back (a fresh and a resumed sweep agree)."""
        cells = {k: _cell(row.get(k)) for k in self.columns}
        with open(self.path, 'a', newline='', encoding='utf-8') as f:
            csv.DictWriter(f, self.columns).writerow(cells)
        self.rows[row['point']] = {k: _parse_cell(v, k) for k, v in cells.items()}


def _clock(seconds: float) -> str:
    if not math.isfinite(seconds):
        return '--:--'
    seconds = int(round(seconds))
    return f'{seconds // 3600:d}:{seconds // 60 % 60:02d}:{seconds % 60:02d}'


class Progress:
    """'[done/total] failures, elapsed, ETA' lines, one per finished point."""

    def __init__(self, total: int, already: int, printer, label: str = ''):
        self.total, self.done, self.printer, self.label = total, already, printer, label
        self.failed = {'fell': 0, 'error': 0, 'timeout': 0}
        self._start = time.perf_counter()
        self._new = 0

    def update(self, row: dict) -> None:
        self.done += 1
        self._new += 1
        if row['status'] in self.failed:
            self.failed[row['status']] += 1
        if self.printer is None:
            return
        elapsed = time.perf_counter() - self._start
        eta = elapsed / self._new * (self.total - self.done)
        failures = ', '.join(f'{v} {k}' for k, v in self.failed.items() if v) or 'none failed'
        self.printer(f'  {self.label}[{self.done}/{self.total}] {failures}; elapsed '
                     f'{_clock(elapsed)}, ETA {_clock(eta)}')


@dataclass(frozen=True)
class SweepRun:
    """Where a sweep writes, and how: shared by grid sweeps and push maps."""

    spec: object  # SweepSpec
    out_dir: Path
    table: ResultsTable
    executor: object
    keep_bags: bool = False
    progress: object = None  # callable(str) or None
    directory: object = None  # the locked RunDirectory

    def close(self) -> None:
        """Release the output directory (its lock)."""
        if self.directory is not None:
            self.directory.close()

    def will_write(self, name: str) -> Path:
        """Record a file of the sweep's (push_map.csv) in its manifest; its path."""
        return self.directory.will_write(Output(name)) if self.directory is not None \
            else self.out_dir / name

    def task(self, params: dict, labels: dict | None = None, walk: dict | None = None) -> dict:
        """The executor's task of a point (its walk prepared and checked here unless given:
        `prepare_point`)."""
        spec = self.spec
        if walk is None:
            walk = prepare_point(params, spec.scenario_data, spec.plant, spec.push)
        labels = dict(labels or {})
        ident = point_id({**params, **labels})
        return {'id': ident, 'params': {**labels, **params}, 'walk': walk, 'plant': spec.plant,
                'metrics': list(spec.metrics), 'timeout': spec.timeout,
                'physics_in_process': spec.physics_in_process,
                'run_dir': str(self.out_dir / 'points' / ident), 'keep_bags': self.keep_bags}

    def run(self, tasks: list[dict], label: str = '') -> list[dict]:
        """Run the tasks not yet in the table; return every task's row, in task order.

        Raises:
            SweepInterrupted: a walk was interrupted (not by this sweep, which would have
                raised its own KeyboardInterrupt): the sweep stops, its finished points kept.
        """
        todo = [t for t in tasks if t['id'] not in self.table.rows]
        todo = list({t['id']: t for t in todo}.values())  # a point asked twice runs once
        progress = Progress(len(tasks), len(tasks) - len(todo), self.progress, label)
        if todo:
            rows = self.executor.imap_unordered(todo)
            try:
                for row in rows:
                    if row['status'] not in STATUSES:  # not a result: never recorded
                        raise SweepInterrupted(f'point {row["point"]}: {row["message"]}',
                                               row.get('signal'))
                    self.table.append(row)
                    progress.update(row)
            finally:
                rows.close()  # no new walk starts, the running ones stop
        return [self.table.rows[t['id']] for t in tasks]


def open_run(spec, out_dir, columns: list[str], *, executor, overwrite: bool = False,
             keep_bags: bool = False, progress=None) -> SweepRun:
    """Lock, then create or resume, the output directory of a sweep (`runs.directory`: a
    second sweep into it is refused while this one runs; `overwrite` removes only what the
    previous sweep's manifest lists). Close the returned run (`SweepRun.close`) when done.

    Raises:
        OutputDirError: out_dir is in use, or holds files no sweep wrote where one writes.
        SweepError: out_dir holds a different sweep and overwrite is false.
        MemoryLimitError: the local executor's walks would have too little memory
            (`runs.limits.check_memory`).
    """
    if getattr(executor, 'name', '') == 'local':  # its walks inherit this process's limits
        # (each would be refused: the sweep is refused before any runs)
        check_memory(spec.plant, f"each of the sweep's walks on the {spec.plant} plant")
    directory = RunDirectory.open(out_dir, SWEEP_OUTPUTS, overwrite=overwrite, resume=True,
                                  command='ismpc sweep')
    try:
        out_dir = directory.path
        fingerprint = spec.fingerprint()
        if STATE in directory.previous:
            try:
                previous = json.loads(read_capped(out_dir / STATE, 1 << 20, 'sweep state',
                                                  error=SweepError)).get('fingerprint')
            except (ValueError, AttributeError) as exc:
                raise SweepError(f'{out_dir / STATE}: not a sweep state: choose another --out '
                                 'or pass --overwrite') from exc
            if previous != fingerprint:
                raise SweepError(f'{out_dir} holds a different sweep (spec or base scenario '
                                 'changed): choose another --out or pass --overwrite')
        elif TABLE in directory.previous:
            raise SweepError(f'{out_dir / TABLE} exists without {STATE}: choose another --out '
                             'or pass --overwrite')
        directory.will_write(POINTS)
        directory.will_write(Output(TABLE))
        directory.will_write(Output(STATE)).write_text(
            json.dumps({'fingerprint': fingerprint, 'spec': spec.source}, indent=2) + '\n',
            encoding='utf-8')
        table = ResultsTable(out_dir / TABLE, columns)
    except BaseException:
        directory.close()
        raise
    return SweepRun(spec, out_dir, table, executor, keep_bags, progress, directory)


def table_columns(spec, parameter_names: list[str]) -> list[str]:
    """`point`, `status`, the parameters, the metrics, then times, memory, run_dir, message."""
    return ['point', 'status', *parameter_names, *metric_columns(spec.metrics), *TAIL_COLUMNS]


def run_sweep(spec, out_dir, *, executor, limit: int | None = None, keep_bags: bool = False,
              overwrite: bool = False, progress=None) -> list[dict]:
    """Run (or resume) a grid or random sweep; the rows of its points, in point order.

    Every point's walk is prepared and checked before the output directory is touched, so a
    bad axis value (or a node parameter that its file does not set) fails the sweep at once
    instead of as many error rows.

    Raises:
        SweepError: bad spec values, or out_dir holds a different sweep.
        ScenarioError: a point's scenario is invalid.
    """
    points = spec.points()
    if limit is not None:
        if limit < 1:
            raise SweepError(f'--limit must be >= 1, got {limit}')
        points = points[:limit]
    names = list(dict.fromkeys(name for p in points for name in p))
    walks = [prepare_point(p, spec.scenario_data, spec.plant, spec.push) for p in points]
    run = open_run(spec, out_dir, table_columns(spec, names), executor=executor,
                   overwrite=overwrite, keep_bags=keep_bags, progress=progress)
    try:
        tasks = [run.task(p, walk=w) for p, w in zip(points, walks)]
        if progress is not None:
            done = sum(t['id'] in run.table.rows for t in tasks)
            progress(f'{len(tasks)} points ({done} already in {run.table.path}), '
                     f'{executor.name} executor, {executor.workers} workers')
        return run.run(tasks)
    finally:
        run.close()
