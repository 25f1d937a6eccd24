"""`ismpc walk` without the CLI: the gait planner node closed on a plant, recorded.

Graphs (creation order = order at equal times):

* `pybullet` (default, the robot): scenario_player (cmd_vel, sim/push), nao_sim_bridge (the
  PyBullet NAO behind nao_lola_client's topics), state_estimator (walk/com_state from
  joint_states, imu, fsr), gait_planner, whole_body (effectors/*), each with its
  `config/<node>.yaml`, as `sim.launch.py` starts them;
* `lip`: scenario_player, lip_plant (the LIP behind walk/com_state), gait_planner.

Leaves in the output directory what docs/outputs.md asks (bag/, summary.json,
top_view.png, time_series.png); the LIP plant has no ground-truth topics.
"""

import json
import math
import os
from pathlib import Path
import shutil
import time

import numpy as np

from ismpc_core.errors import IsmpcError, ScenarioError
from ismpc_ros.bags import reading
from ismpc_ros.runtime import Runtime
from ismpc_ros.runtime.interrupt import StopRequest
from ismpc_ros.suite import description
from ismpc_sim_bridge.errors import SimulationProcessError

PLANTS = description.PLANTS
CHUNK = 0.1  # [s] simulated time between fall checks (and signal checks)
SEED_LIMIT = 2**32  # seeds are in [0, 2**32), numpy's and PyBullet's range
# What a run writes into its directory (`ismpc walk`, both middlewares): what `--overwrite`
# may replace, each with the entries it may hold (None: a file).
RUN_OUTPUTS = {'bag': ('metadata.yaml', '*.mcap'), 'logs': ('*.log', '*.cpu.json'),
               'params': ('*.yaml',),
               'summary.json': None, 'top_view.png': None, 'time_series.png': None,
               'error.log': None}


class OutputDirError(IsmpcError):
    """The output directory cannot take the run (it holds a previous run or other files, it is
    a file, or it cannot be written)."""


class WalkFailedError(IsmpcError):
    """The closed loop could not go on (the physics process died); the bag and summary.json
    were kept. `exit_code` 3: an internal failure, not bad input."""

    exit_code = 3


def _previous_outputs(out_dir: Path) -> tuple[list[Path], list[str]]:
    """A run directory's entries that a run wrote, and the others (as 'name' strings)."""
    ours, others = [], []
    for entry in sorted(out_dir.iterdir()):
        patterns = RUN_OUTPUTS.get(entry.name, ())
        if patterns is None and entry.is_file() and not entry.is_symlink():
            ours.append(entry)
        elif patterns and entry.is_dir() and not entry.is_symlink():
            inside = sorted(entry.iterdir())
            strange = [p.name for p in inside
                       if p.is_symlink() or not p.is_file()
                       or not any(p.match(pattern) for pattern in patterns)]
            if strange:
                others.extend(f'{entry.name}/{name}' for name in strange)
            else:
                ours.append(entry)
        else:
            others.append(entry.name + ('/' if entry.is_dir() else ''))
    return ours, others


def prepare_run_dir(out_dir: Path | str, overwrite: bool, subdirs: tuple[str, ...] = ()) -> Path:
    """Check the run directory and make it ready; nothing is touched unless every check passes.

    A directory that holds a previous run's outputs (`RUN_OUTPUTS`) is refused unless
    `overwrite`; with `overwrite` those outputs are removed, and the directory is refused,
    untouched, when it holds anything else too (a run never deletes what it did not write).

    Args:
        out_dir: the run directory (created with its parents when missing).
        overwrite: replace a previous run's outputs.
        subdirs: subdirectories to create (e.g. 'logs').

    Returns:
        The directory.

    Raises:
        OutputDirError: naming the path and why.
    """
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise OutputDirError(f'{out_dir} exists and is not a directory: choose another --out')
    ancestor = out_dir
    while not ancestor.exists():
        if ancestor.parent == ancestor:
            break
        ancestor = ancestor.parent
    if ancestor.exists() and not ancestor.is_dir():
        raise OutputDirError(f'{out_dir}: {ancestor} is a file, not a directory')
    if ancestor.exists() and not os.access(ancestor, os.W_OK | os.X_OK):
        raise OutputDirError(f'{out_dir}: {ancestor} is not writable (permission denied)')
    if out_dir.is_dir():
        try:
            ours, others = _previous_outputs(out_dir)
        except OSError as exc:
            raise OutputDirError(f'{out_dir}: cannot list it: {exc.strerror}') from exc
        blocked = [name for name in others if name.split('/')[0].rstrip('/') in RUN_OUTPUTS]
        if blocked:  # where this run would write, something a run did not write
            raise OutputDirError(
                f'{out_dir} holds files no run wrote where a run writes '
                f'({", ".join(blocked[:5])}{", ..." if len(blocked) > 5 else ""}): nothing was '
                'touched; choose another --out')
        if ours and not overwrite:
            raise OutputDirError(f'{out_dir} holds a previous run ({ours[0].name}): choose '
                                 'another --out or pass --overwrite')
        if ours and others:
            raise OutputDirError(
                f'{out_dir} holds files no run wrote ({", ".join(others[:5])}'
                f'{", ..." if len(others) > 5 else ""}): --overwrite replaces only a previous '
                'run, so nothing was touched; choose another --out')
        for entry in ours:
            try:
                shutil.rmtree(entry) if entry.is_dir() else entry.unlink()
            except OSError as exc:
                raise OutputDirError(f'{entry}: cannot remove it: {exc.strerror}') from exc
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        for name in subdirs:
            (out_dir / name).mkdir(exist_ok=True)
    except OSError as exc:
        raise OutputDirError(f'{out_dir}: cannot create it: {exc.strerror}') from exc
    return out_dir


def json_safe(value, path: str = '', replaced: list | None = None):
    """`value` with every non-finite float replaced by None (JSON has no inf or NaN).

    The paths of the replaced values are appended to `replaced` (e.g. 'distance').
    """
    if isinstance(value, dict):
        return {k: json_safe(v, f'{path}.{k}' if path else str(k), replaced)
                for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v, f'{path}[{i}]', replaced) for i, v in enumerate(value)]
    if isinstance(value, (float, np.floating)) and not math.isfinite(value):
        if replaced is not None:
            replaced.append(path)
        return None
    return value


def check_push_links(scenario, link_names, where: str) -> None:
    """Every push of the scenario names '' (the torso) or a link of the plant.

    Raises:
        ScenarioError: naming the file, the push and the known links.
    """
    known = set(link_names) | {'', 'base_link'}
    for i, push in enumerate(scenario.pushes):
        if push.link not in known:
            raise ScenarioError(f"{where}: pushes[{i}]: key 'link': unknown link {push.link!r}; "
                                f"known: '' (the torso), {sorted(known - {''})}")


def _planner_classes(config_cls, planner_cls):
    if config_cls is None or planner_cls is None:
        from ismpc_core.planner import GaitPlanner, GaitPlannerConfig
        config_cls = config_cls or GaitPlannerConfig
        planner_cls = planner_cls or GaitPlanner
    return config_cls, planner_cls


def build_suite(runtime, plant: str, scenario, *, overrides: dict | None = None, seed: int = 0,
                physics_process: bool = True, config_cls=None, planner_cls=None) -> dict:
    """The plant's suite (`ismpc_ros.suite.description.suite`, with the scenario_player and
    the viewers) as node objects of a runtime, in the description's order.

    What the standalone runtime adds to the description: the scenario object itself (not its
    file), the plant's noise seed, no /clock from the plant (the runtime is the clock), the
    bridge's `physics_process`, and the planner classes.

    Args:
        runtime: an `ismpc_ros.runtime.Runtime`.
        plant: 'pybullet' or 'lip'.
        scenario: the loaded scenario the scenario_player plays.
        overrides: `planner.<field>` overrides (`description.planner_overrides`).
        seed: the plant's noise seed.
        physics_process: the bridge steps its physics in a child process.
        config_cls, planner_cls: the planner's configuration and class (default the core's).

    Returns:
        {node name: node object}; on an error every node created so far is closed (the
        bridge's physics process with it) before it propagates.
    """
    from ismpc_ros.suite.graph import node_class
    config_cls, planner_cls = _planner_classes(config_cls, planner_cls)
    added = {'nao_sim_bridge': {'seed': int(seed), 'publish_clock': False,
                                'physics_process': bool(physics_process)},
             'lip_plant': {'seed': int(seed)}}
    kwargs = {'scenario_player': {'scenario': scenario},
              'gait_planner': {'config_cls': config_cls, 'planner_cls': planner_cls}}
    nodes = {}
    try:
        for n in description.suite(plant, planner=overrides, scenario=True,
                                   bridge=getattr(scenario, 'bridge', None)):
            handle = runtime.create_node(n.name, parameter_overrides={
                **n.values(), **added.get(n.executable, {})})
            nodes[n.name] = node_class(n.executable)(handle, **kwargs.get(n.executable, {}))
    except BaseException:
        for node in nodes.values():
            close = getattr(node, 'close', None)
            if close is not None:
                close()
        raise
    return nodes


def _position(plant_node) -> np.ndarray | None:
    """The plant's true xy [m]: the torso of the robot, the CoM of the LIP (None: no sample)."""
    sample = getattr(plant_node, 'last_sample', None)
    if sample is not None:
        return np.asarray(sample.ground_truth.torso_position[:2], dtype=float)
    state = getattr(plant_node, 'state', None)
    return None if state is None else np.asarray(state[0][:2], dtype=float)


class Progress:
    """Progress lines: time, displacement from the start, speed over the last period, status.

    The displacement is the straight line from the start (the torso path with its sideways
    sway is about 1.7 times longer on the robot and says little about the walk).
    """

    def __init__(self, plant_node, planner_node):
        self._plant, self._planner = plant_node, planner_node
        self._start = None
        self._last = None  # (t [s], xy [m]) of the previous line

    def line(self, t: float) -> str:
        """'t = 2.0 s  walked 0.10 m  speed 0.05 m/s  planner OK'."""
        xy = _position(self._plant)
        output = getattr(self._planner, 'last_output', None)
        status = output.status.name if output is not None else 'NO_STATE'
        walked = speed = 'n/a'
        if xy is not None and np.all(np.isfinite(xy)):
            if self._start is None:
                self._start = xy
            walked = f'{np.linalg.norm(xy - self._start):.2f} m'
            if self._last is not None and t > self._last[0]:
                speed = f'{np.linalg.norm(xy - self._last[1]) / (t - self._last[0]):.3f} m/s'
            self._last = (t, xy)
        elif xy is not None:
            walked = 'non-finite'
        return f'  t = {t:5.1f} s   walked {walked:>7s}   speed {speed:>9s}   planner {status}'


def run_walk(scenario, out_dir: Path | str, *, plant: str = 'pybullet', seed: int = 0,
             plots: bool = True, overwrite: bool = False, config_cls=None,
             planner_cls=None, progress=None, progress_period: float = 2.0,
             physics_process: bool = True, on_start=None) -> dict:
    """Walk a scenario in the standalone runtime and leave the run directory.

    Everything that can be checked is checked before the directory is touched (plant, seed,
    the scenario's planner section, the directory). SIGINT or SIGTERM during the walk ends it
    between two 0.1 s steps: the bag is closed with its metadata and the summary says
    `interrupted` (with the signal); a second signal raises at once. An exception or a full
    disk closes the bag and the physics process all the same.

    Args:
        scenario: an `ismpc_core.scenario.Scenario` (see `load_scenario`).
        out_dir: the run directory (see `prepare_run_dir`).
        plant: 'pybullet' (the simulated NAO, default) or 'lip'.
        seed: seed of the plant's noise, in [0, 2**32).
        plots: write the PNG plots.
        overwrite: replace a previous run in out_dir (only what a run wrote).
        config_cls: planner configuration class (default ismpc_core.planner's).
        planner_cls: planner class (default ismpc_core.planner.GaitPlanner).
        progress: optional callable given a progress line every `progress_period` sim seconds.
        progress_period: [s] of sim time.
        physics_process: with the pybullet plant, step the physics in the bridge's child
            process (its `physics_process` parameter; the samples are the same either way).
        on_start: optional callable given the runtime and {node name: node logic} once the
            graph is built (fault injection, instrumentation).

    Returns:
        The summary (also written to out_dir/summary.json).

    Raises:
        ScenarioError: the scenario's planner section is invalid, or a push names an unknown
            link (the message names the file).
        WalkFailedError: the physics process died mid-walk (bag and summary kept).
        OutputDirError: out_dir holds a previous run and overwrite is false, or it holds other
            files, or it cannot be written.
        ParameterError: a parameter is out of range.
    """
    if plant not in PLANTS:
        raise IsmpcError(f'unknown plant {plant!r}; available: {list(PLANTS)}')
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or \
            not 0 <= seed < SEED_LIMIT:
        raise IsmpcError(f'seed must be an integer in [0, 2**32), got {seed!r}')
    config_cls, planner_cls = _planner_classes(config_cls, planner_cls)
    where = getattr(scenario, 'source', '') or getattr(scenario, 'name', '') or 'scenario'
    overrides = description.checked_planner_overrides(dict(scenario.planner), config_cls, where)
    created = not Path(out_dir).exists()
    out_dir = prepare_run_dir(out_dir, overwrite)
    bag = out_dir / 'bag'

    runtime = Runtime(seed=seed, record=bag)
    wall_start = time.perf_counter()
    plant_node, stop, sim_duration, loop, startup = None, StopRequest(), 0.0, 0.0, 0.0
    started = False  # the closed loop ran (before: a refused input leaves nothing behind)
    failure = None  # why the loop could not go on
    try:
        with stop:
            nodes = build_suite(runtime, plant, scenario, overrides=overrides, seed=seed,
                                physics_process=physics_process, config_cls=config_cls,
                                planner_cls=planner_cls)
            plant_node = nodes['nao_sim_bridge' if plant == 'pybullet' else 'lip_plant']
            planner_node = nodes['gait_planner']
            if plant == 'pybullet':
                check_push_links(scenario, plant_node.sim.link_names, where)
            if on_start is not None:
                on_start(runtime, nodes)
            end = float(scenario.duration)
            reporter, next_report = Progress(plant_node, planner_node), 0.0
            startup = time.perf_counter() - wall_start  # building the nodes (and the physics)
            started = True
            while runtime.now_ns * 1e-9 < end - 1e-9 and not plant_node.fallen \
                    and stop.signal is None and failure is None:
                loop_start = time.perf_counter()
                try:
                    runtime.run(until=min(end, runtime.now_ns * 1e-9 + CHUNK))
                except SimulationProcessError as exc:  # the plant is gone: keep what it made
                    failure = f'at t = {runtime.now_ns * 1e-9:.2f} s: {exc}'
                loop += time.perf_counter() - loop_start  # [s] wall time inside the loop
                now = runtime.now_ns * 1e-9
                if progress is not None and (now >= next_report - 1e-9 or now >= end - 1e-9):
                    progress(reporter.line(now))
                    next_report += progress_period
            sim_duration = runtime.now_ns * 1e-9
    except BaseException:
        _close_all(runtime, plant_node, raise_first=False)  # the exception that came first wins
        if not started:
            _remove_unstarted(out_dir, created)
        raise
    if failure is None:
        _close_all(runtime, plant_node)
    else:
        _close_all(runtime, plant_node, raise_first=False)  # the plant's close fails too
    run = reading.read_run(bag)
    # the closed loop's rate, as a simulator reports it while running: start-up (building
    # the nodes, loading the model, starting the physics process) is reported apart
    summary = reading.summarize(run, duration=sim_duration, fall_time=plant_node.fall_time,
                                 real_time_factor=sim_duration / loop if loop > 0 else None)
    summary['startup_seconds'] = float(startup)
    summary['loop_seconds'] = float(loop)
    summary['plant'] = plant
    summary['seed'] = int(seed)
    summary['scenario'] = where
    summary['interrupted'] = stop.signal is not None
    summary['signal'] = stop.signal
    summary['failure'] = failure
    plot_error = None
    if plots:
        from ismpc_ros.plots.walk import plot_run
        try:
            plot_run(run, out_dir, title=f'{where} ({plant} plant)')
        except (ValueError, OverflowError, FloatingPointError) as exc:
            plot_error = f'{type(exc).__name__}: {exc}'  # non-finite data (a blown-up plant)
    summary['plot_error'] = plot_error
    replaced = []
    summary = json_safe(summary, replaced=replaced)
    summary['non_finite'] = replaced  # values that were inf or NaN (null in the file)
    (out_dir / 'summary.json').write_text(json.dumps(summary, indent=2, allow_nan=False) + '\n',
                                          encoding='utf-8')
    if failure is not None:
        raise WalkFailedError(f'the walk stopped {failure}; the bag and summary.json are kept in '
                         f'{out_dir}')
    return summary


def _remove_unstarted(out_dir: Path, created: bool) -> None:
    """Remove what a run refused during its start-up wrote: its empty bag (and the directory
    when this run created it and it is empty)."""
    shutil.rmtree(out_dir / 'bag', ignore_errors=True)
    if created:
        try:
            out_dir.rmdir()
        except OSError:
            pass


def _close_all(runtime, plant_node, raise_first: bool = True) -> None:
    """Close the runtime (and its bag) and the plant (and its physics process), both even
    when the first raises; the first error is raised after both were tried (`raise_first`)."""
    errors = []
    for close in (runtime.close, getattr(plant_node, 'close', None)):
        if close is None:
            continue
        try:
            close()
        except Exception as exc:  # noqa: BLE001 (re-raised below, after the other close)
            errors.append(exc)
    if errors and raise_first:
        raise errors[0]
