"""One point of a sweep: its scenario, its parameter files, and its `ismpc walk` process.

`prepare_point` turns a point's parameters (`sweep_spec`) into a scenario mapping, a seed and
per-node parameter overrides, and checks them before anything runs. `run_point` (what an
executor calls, in a thread of the local pool or in a Ray worker) writes them into the
point's run directory, runs `python -m ismpc_ros.cli walk` there as a process of its own,
and returns the point's table row: status (`ok`, `fell`, `error`, `timeout`), the chosen
metrics of its summary.json, its wall time, and the CPU time and peak resident memory of its
process tree. It never raises: a point that cannot run is an `error` row with the reason in
`message`.

No walk outlives its sweep. A walk runs in the sweep's process group (a terminal's ^C, or a
`kill` of the group, reaches every walk, and each closes its bag) with a parent-death signal
(Linux `prctl(PR_SET_PDEATHSIG, SIGTERM)`): when the sweep dies, even by SIGKILL, the kernel
sends its walks SIGTERM. `stop_running` (an interrupted sweep) first stops any new walk from
starting, then sends every running walk SIGTERM at once and SIGKILL to those still there
`STOP_GRACE` seconds later. A point whose walk was interrupted is not a result: its row's
status is `interrupted`, which the table never records, so a resume runs it again.
"""

import copy
import math
import os
from pathlib import Path
import re
import shutil
import signal
import subprocess
import sys
import threading
import time

import yaml

from ismpc_core.errors import IsmpcError
from ismpc_core.files import excerpt, finite_float
from ismpc_ros.runs.children import parent_death_signal
from ismpc_ros.runs.directory import wait_unlocked
from ismpc_ros.sweeps.spec import METRICS, SweepError

STATUSES = ('ok', 'fell', 'error', 'timeout')  # what a finished point's row says
INTERRUPTED = 'interrupted'  # a point that did not finish (never recorded)
_INDEXED = re.compile(r'^(commands|pushes)\[(\d+)\]\.(\w+)(?:\[([0-2])\])?$')
RSS_SAMPLE_PERIOD = 0.2  # [s]
STOP_GRACE = 10.0  # [s] for a walk to close its bag after SIGTERM before SIGKILL
LOCK_WAIT = 30.0  # [s] for a walk of a killed sweep to leave a point's directory
# exit codes of a walk stopped by a signal (128 + SIGINT / SIGTERM / SIGHUP; -N: killed by N)
_SIGNALLED = {128 + signal.SIGINT, 128 + signal.SIGTERM, 128 + signal.SIGHUP,
              -signal.SIGINT, -signal.SIGTERM, -signal.SIGHUP, -signal.SIGKILL}
# the walk processes running in this process's threads (`stop_running`); once `_STOPPING` is
# set, no walk starts
_RUNNING: set = set()
_RUNNING_LOCK = threading.Lock()
_STOPPING = threading.Event()


def _step_duration(data: dict, plant: str, node_overrides: dict) -> float:
    """[s] the planner's step duration: the scenario's planner section, else its file."""
    planner = data.get('planner') or {}
    if 'step_duration' in planner:
        return float(planner['step_duration'])
    key = 'planner.step_duration'
    if key in node_overrides.get('gait_planner', {}):
        return float(node_overrides['gait_planner'][key])
    from ismpc_ros.suite import description
    return float(description.node('gait_planner', plant).values()[key])


def swept_push(push: dict, step_duration: float) -> dict:
    """The scenario entry of a sweep's push.

    The force is horizontal: magnitude F [N] at direction theta [deg] in odom gives
    `F (cos theta, sin theta, 0)`. Its time is `push.time` if given, else
    `step_start + phase * step_duration` (phase a fraction of the step after a touchdown).

    Raises:
        SweepError: no force given, or neither a time nor a step_start.
    """
    if 'force' not in push:
        raise SweepError('the swept push needs push.force [N] (fixed or an axis)')
    if 'time' in push:
        t = float(push['time'])
    elif 'step_start' in push:
        t = float(push['step_start']) + float(push.get('phase', 0.0)) * step_duration
    else:
        raise SweepError('the swept push needs push.time or push.step_start (+ push.phase)')
    theta = math.radians(float(push.get('direction', 0.0)))
    force = float(push['force'])
    return {'t': t, 'force': [force * math.cos(theta), force * math.sin(theta), 0.0],
            'duration': float(push.get('duration', 0.1)), 'link': ''}


def prepare_point(params: dict, scenario_data: dict, plant: str, push: dict) -> dict:
    """A point's walk: `{'scenario': mapping, 'seed': int, 'nodes': {node: {name: value}}}`.

    Args:
        params: the point's parameters (names as in `sweep_spec`).
        scenario_data: the base scenario mapping (not modified).
        plant: 'pybullet' or 'lip'.
        push: the spec's fixed push values (the point's push.* parameters win).

    Raises:
        SweepError: a path that the base scenario does not have, a bad push.
        ScenarioError: the resulting scenario is invalid (names the point's key), or a
            planner key is not a planner parameter.
        ConfigError: a planner value out of range.
        SweepError: a node parameter that its file does not set, or of another type (a
            value out of the node's range is found by the node when the walk starts: such
            a point is an error row).
    """
    from ismpc_core.scenario import parse_scenario
    data = copy.deepcopy(scenario_data)
    seed, nodes, push = 0, {}, dict(push)
    for name, value in params.items():
        match = _INDEXED.match(name)
        if name == 'seed':
            seed = int(value)
        elif name.startswith('push.'):
            push[name[5:]] = value
        elif name == 'duration':
            data['duration'] = value
        elif name.startswith('planner.'):
            data['planner'] = {**(data.get('planner') or {}), name[8:]: value}
        elif match:
            key, index, field, component = match.groups()
            entries = data.get(key) or []
            if int(index) >= len(entries):
                raise SweepError(f'{name}: the base scenario has {len(entries)} {key}')
            entry = entries[int(index)]
            if component is None:
                entry[field] = value
            else:
                force = list(entry.get(field, [0.0, 0.0, 0.0]))
                force[int(component)] = value
                entry[field] = force
        else:
            node, parameter = name.split('.', 1)
            nodes.setdefault(node, {})[parameter] = value
    if push:
        entry = swept_push(push, _step_duration(data, plant, nodes))
        data['pushes'] = sorted([*(data.get('pushes') or []), entry], key=lambda p: p['t'])
    where = f'point {params}'
    parse_scenario(data, where)
    if data.get('planner'):  # as run_walk checks them, before the walk starts
        from ismpc_core.planner import GaitPlannerConfig
        from ismpc_ros.suite import description
        description.planner_overrides(data['planner'], GaitPlannerConfig, where)
        GaitPlannerConfig.from_dict(data['planner'])
    if nodes:
        node_files(nodes)
    return {'scenario': data, 'seed': seed, 'nodes': nodes}


def _same_kind(old, value) -> bool:
    """Whether a swept value can replace a file's value (ROS refuses a changed type)."""
    if isinstance(old, bool) or isinstance(value, bool):
        return isinstance(old, bool) and isinstance(value, bool)
    if isinstance(old, (int, float)):
        return isinstance(value, (int, float)) and finite_float(value) is not None and \
            (isinstance(old, float) or isinstance(value, int))
    return isinstance(value, type(old))


def _set_nested(mapping: dict, dotted: str, value, where: str) -> None:
    keys = dotted.split('.')
    for key in keys[:-1]:
        if not isinstance(mapping.get(key), dict):
            raise SweepError(f'{where}: no parameter {dotted!r} in the file')
        mapping = mapping[key]
    if keys[-1] not in mapping or isinstance(mapping[keys[-1]], dict):
        raise SweepError(f'{where}: no parameter {dotted!r} in the file (only parameters '
                         'the file sets can be swept)')
    old = mapping[keys[-1]]
    if not _same_kind(old, value):
        raise SweepError(f'{where}: the file sets {excerpt(old)} ({type(old).__name__}); '
                         f'{excerpt(value)} is not a value of that type')
    if isinstance(old, float) and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    mapping[keys[-1]] = value


def node_files(nodes: dict) -> dict:
    """{file name: content} of the parameter files that the nodes' overrides change, with the
    overrides written in: what `write_config_dir` writes (`prepare_point` calls it to check a
    point before any runs).

    Raises:
        SweepError: a node without a file, or a parameter its file does not set (or of
            another type).
        ParameterFileError: a file of the parameter folder cannot be read.
    """
    from ismpc_ros.params.files import node_key_matches, read_parameter_file
    from ismpc_ros.suite import config, description
    source = config.config_dir()
    contents = {}
    for node, values in nodes.items():
        names = [path.name for path in description.shipped_files(node)]
        if not names:
            raise SweepError(f'{source}: no parameter file of the node {node!r}')
        for name in names:
            if name not in contents:
                contents[name] = copy.deepcopy(read_parameter_file(source / name))
            entries = [v for k, v in contents[name].items()
                       if isinstance(k, str) and node_key_matches(k, f'/{node}')
                       and isinstance(v, dict) and isinstance(v.get('ros__parameters'), dict)]
            if not entries:
                raise SweepError(f'{name}: has no entry for the node {node}')
            for parameter, value in values.items():
                _set_nested(entries[-1]['ros__parameters'], parameter, value,
                            f'{node}.{parameter} ({name})')
    return contents


def write_config_dir(nodes: dict, directory: Path) -> Path:
    """A copy of the parameter folder with the nodes' overrides written into their files.

    Raises:
        SweepError: a parameter that its node's file does not set.
    """
    from ismpc_ros.suite import config
    source = config.config_dir()
    contents = node_files(nodes)
    directory.mkdir(parents=True, exist_ok=True)
    for path in source.glob('*.yaml'):
        if path.name not in contents and path.is_file():
            shutil.copy2(path, directory / path.name)
    for name, content in contents.items():
        (directory / name).write_text(yaml.safe_dump(content, sort_keys=False),
                                      encoding='utf-8')
    return directory


def _tree_usage(pid: int) -> tuple[int, float]:
    """Resident memory [bytes] and CPU time [s] of a process and its descendants (Linux
    /proc; (0, 0.0) elsewhere)."""
    rss, cpu, stack = 0, 0.0, [pid]
    page, tick = os.sysconf('SC_PAGE_SIZE'), os.sysconf('SC_CLK_TCK')
    while stack:
        p = stack.pop()
        try:
            with open(f'/proc/{p}/statm') as f:
                rss += int(f.read().split()[1]) * page
            with open(f'/proc/{p}/stat') as f:
                fields = f.read().rsplit(')', 1)[1].split()
            # utime, stime, and cutime, cstime of its children already reaped
            cpu += sum(int(v) for v in fields[11:15]) / tick
            for task in os.listdir(f'/proc/{p}/task'):
                with open(f'/proc/{p}/task/{task}/children') as f:
                    stack.extend(int(c) for c in f.read().split())
        except (OSError, ValueError, IndexError):
            continue
    return rss, cpu


class _Usage:
    """Samples a process tree's resident memory and CPU time every RSS_SAMPLE_PERIOD.

    The peak memory is that of the samples; the CPU time is the last sample's, so it misses
    at most one period of the process's end.
    """

    def __init__(self, pid: int):
        self.peak, self.cpu = 0, 0.0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, args=(pid,), daemon=True)
        self._thread.start()

    def _run(self, pid):
        while not self._stop.is_set():
            rss, cpu = _tree_usage(pid)
            self.peak, self.cpu = max(self.peak, rss), max(self.cpu, cpu)
            self._stop.wait(RSS_SAMPLE_PERIOD)

    def stop(self) -> tuple[float | None, float | None]:
        """Stop sampling: (peak resident memory [MiB], CPU time [s]), None where unknown."""
        self._stop.set()
        self._thread.join()
        return (self.peak / 2**20 if self.peak else None), (self.cpu if self.peak else None)


def _stop_walks(processes) -> None:
    """SIGTERM to every walk at once (each closes its bag), SIGKILL `STOP_GRACE` s later."""
    processes = [p for p in processes if p.poll() is None]
    for process in processes:
        try:
            process.send_signal(signal.SIGTERM)
        except ProcessLookupError:
            pass
    deadline = time.monotonic() + STOP_GRACE
    for process in processes:
        try:
            process.wait(max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            try:
                process.kill()
            except ProcessLookupError:
                pass
            process.wait()


def stop_running() -> None:
    """Start no more walks, and stop the ones running in this process (an interrupted sweep)."""
    _STOPPING.set()
    with _RUNNING_LOCK:
        processes = list(_RUNNING)
    _stop_walks(processes)


kill_running = stop_running  # the first version's name


def allow_running() -> None:
    """Walks may start again (a new sweep in this process)."""
    _STOPPING.clear()


def metrics_of(summary: dict, metrics) -> dict:
    """The chosen metrics of a summary as flat columns (None where absent)."""
    row = {}
    for name in metrics:
        sub = METRICS[name]
        value = summary.get(name)
        if sub:
            for key in sub:
                row[f'{name}.{key}'] = value.get(key) if isinstance(value, dict) else None
        else:
            row[name] = value
    return row


def _last_line(path: Path) -> str:
    try:
        lines = [ln for ln in path.read_text(errors='replace').splitlines() if ln.strip()]
    except OSError:
        return ''
    return lines[-1][-300:] if lines else ''


def run_point(task: dict) -> dict:
    """Run one point and return its table row; never raises.

    Args:
        task: `id`, `params`, `walk` (from `prepare_point`), `plant`, `metrics`, `timeout`
            [s], `physics_in_process`, `run_dir`, `keep_bags`.

    Returns:
        `{'point', 'status', **params, **metrics, 'seconds', 'cpu_seconds', 'peak_rss_mb',
        'run_dir', 'message'}`.
    """
    import json
    row = {'point': task['id'], 'status': 'error', **task['params'],
           **metrics_of({}, task['metrics']), 'seconds': None, 'cpu_seconds': None,
           'peak_rss_mb': None, 'run_dir': str(task['run_dir']), 'message': ''}
    start = time.perf_counter()
    try:
        run_dir = Path(task['run_dir'])
        if _STOPPING.is_set():
            return {**row, 'status': INTERRUPTED, 'message': 'the sweep was stopping'}
        if run_dir.exists():  # a point cut short: its walk may still be closing its bag
            holder = wait_unlocked(run_dir, LOCK_WAIT)
            if holder:
                return {**row, 'status': INTERRUPTED, 'message': f'{run_dir} is still in use '
                        f'({holder})'}
            shutil.rmtree(run_dir)
        run_dir.mkdir(parents=True)
        walk = task['walk']
        scenario = run_dir / 'scenario.yaml'
        scenario.write_text(yaml.safe_dump(walk['scenario'], sort_keys=False), encoding='utf-8')
        env = dict(os.environ)
        if walk['nodes']:
            from ismpc_ros.suite.config import CONFIG_DIR_ENV
            env[CONFIG_DIR_ENV] = str(write_config_dir(walk['nodes'], run_dir / 'config'))
        command = [sys.executable, '-m', 'ismpc_ros.cli', 'walk', '--plant', task['plant'],
                   '--scenario', str(scenario), '--out', str(run_dir), '--seed',
                   str(walk['seed']), '--no-plots']
        if task['physics_in_process'] and task['plant'] == 'pybullet':
            command.append('--physics-in-process')
        log = run_dir / 'walk.log'
        with open(log, 'wb') as out:
            with _RUNNING_LOCK:  # no walk starts once the sweep is stopping
                if _STOPPING.is_set():
                    return {**row, 'status': INTERRUPTED, 'message': 'the sweep was stopping'}
                process = subprocess.Popen(command, stdout=out, stderr=subprocess.STDOUT,
                                           stdin=subprocess.DEVNULL, env=env,
                                           preexec_fn=parent_death_signal(os.getpid()))
                _RUNNING.add(process)
            usage = _Usage(process.pid)
            try:
                code = process.wait(task['timeout'])
            except subprocess.TimeoutExpired:
                code = None
            finally:
                if process.poll() is None:
                    _stop_walks([process])
                with _RUNNING_LOCK:
                    _RUNNING.discard(process)
                row['peak_rss_mb'], row['cpu_seconds'] = usage.stop()
        summary_path = run_dir / 'summary.json'
        if code is None:
            row['status'] = 'timeout'
            row['message'] = f'killed after {task["timeout"]:g} s'
        elif code in _SIGNALLED or _STOPPING.is_set() and code not in (0, 1):
            row['status'] = INTERRUPTED  # not a result: a resume runs it again
            row['message'] = f'the walk was interrupted (exit code {code})'
            # the signal that stopped it (128 + N, or -N): a ^C to the terminal's group
            # reaches the walk before the sweep sees its own, and the sweep exits as it would
            row['signal'] = code - 128 if code > 128 else (-code if code < 0 else None)
        elif summary_path.is_file() and code in (0, 1):
            summary = json.loads(summary_path.read_text(encoding='utf-8'))
            row.update(metrics_of(summary, task['metrics']))
            row['status'] = 'fell' if summary.get('fell') else 'ok'
        else:
            row['message'] = f'exit code {code}: {_last_line(log)}'
        if row['status'] == 'ok' and not task['keep_bags']:
            shutil.rmtree(run_dir / 'bag', ignore_errors=True)
    except (OSError, IsmpcError, ValueError, yaml.YAMLError) as exc:
        row['message'] = f'{type(exc).__name__}: {exc}'
    row['seconds'] = time.perf_counter() - start
    return row
