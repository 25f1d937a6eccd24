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

import errno
import json
import math
from pathlib import Path
import signal
import time

import numpy as np

from ismpc_core.errors import IsmpcError, ScenarioError
from ismpc_ros.bags import reading
from ismpc_ros.runs.directory import (  # noqa: F401 (OutputDirError: run_walk raises it)
    ERROR_LOG,
    Output,
    OutputDirError,
    RunDirectory,
)
from ismpc_ros.runs.limits import check_memory
from ismpc_ros.runtime import Runtime
from ismpc_ros.runtime.interrupt import Aborted, StopRequest
from ismpc_ros.suite import description
from ismpc_sim_bridge.errors import SimulationProcessError

PLANTS = description.PLANTS
CHUNK = 0.1  # [s] simulated time between fall checks (and signal checks)
SEED_LIMIT = 2**32  # seeds are in [0, 2**32), numpy's and PyBullet's range
# What a walk writes into its run directory (`runs.directory`): the files, and the directories
# with the files they hold; `ismpc walk --middleware rclpy` adds LOGS and PARAMS.
BAG = Output('bag', ('*.mcap', 'metadata.yaml', 'metadata.yaml.tmp'))
SUMMARY = Output('summary.json')
PLOTS = (Output('top_view.png'), Output('time_series.png'))
PUSH_PLOT = Output('push_response.png')  # only when the run was pushed (plots.push)
LOGS = Output('logs', ('*.log', '*.cpu.json'))
PARAMS = Output('params', ('*.yaml',))
WALK_OUTPUTS = (BAG, SUMMARY, *PLOTS, PUSH_PLOT, Output(ERROR_LOG))


def plot_outputs(run) -> tuple:
    """The plots a run gets: `PLOTS`, and `PUSH_PLOT` when it was pushed."""
    return PLOTS + ((PUSH_PLOT,) if run.pushes else ())


class WalkFailedError(IsmpcError):
    """The closed loop could not go on (the physics process died); the bag and summary.json
    were kept. `exit_code` 3: an internal failure, not bad input."""

    exit_code = 3


def open_run_dir(out_dir: Path | str, overwrite: bool,
                 outputs: tuple[Output, ...] = WALK_OUTPUTS) -> RunDirectory:
    """Lock the walk's run directory and make it ready (`runs.directory.RunDirectory.open`):
    nothing is touched unless every check passes; with `overwrite`, exactly what the previous
    run's manifest lists is removed.

    Raises:
        OutputDirError: naming the path and why.
    """
    return RunDirectory.open(out_dir, outputs, overwrite=overwrite, command='ismpc walk')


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
        ready = getattr(self._planner, 'ready', None)  # (a ReadyGate: the robot stands)
        if output is not None and ready is not None and not ready.ready and \
                output.status.name in ('OK', 'INACCURATE'):
            status = 'STANDING_UP'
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
    the scenario's planner section, the directory, which is locked for the run). SIGINT,
    SIGTERM or SIGHUP at any moment, from the start-up to the summary, ends the walk at the
    next 0.1 s step (or skips what is left: the plots): the bag is closed with its metadata
    and the summary says `interrupted` (with the first signal). A second signal stops the
    walk or the start-up at once, then the bag is closed all the same and a short summary
    (without the metrics, `metrics` says why) is written; no signal cuts the closing of the
    bag or the writing of the summary in half. An exception or a full disk closes the bag and
    the physics process all the same.

    Args:
        scenario: an `ismpc_core.scenario.Scenario` (see `load_scenario`).
        out_dir: the run directory (see `open_run_dir`).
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
        BagWriteError: the bag could not be written (a full disk, the file-size limit): the
            message names the file and says what the bag keeps.
        MemoryLimitError: `ulimit -v` or `ulimit -d` leaves the walk too little memory.
        OutputDirError: out_dir holds a previous run and overwrite is false, or it holds other
            files, or it cannot be written.
        ParameterError: a parameter is out of range.
    """
    stop = StopRequest()
    with stop:  # from here to the end: SIGINT, SIGTERM and SIGHUP only ask the walk to stop
        if plant not in PLANTS:
            raise IsmpcError(f'unknown plant {plant!r}; available: {list(PLANTS)}')
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or \
                not 0 <= seed < SEED_LIMIT:
            raise IsmpcError(f'seed must be an integer in [0, 2**32), got {seed!r}')
        config_cls, planner_cls = _planner_classes(config_cls, planner_cls)
        where = getattr(scenario, 'source', '') or getattr(scenario, 'name', '') or 'scenario'
        overrides = description.checked_planner_overrides(dict(scenario.planner), config_cls,
                                                          where)
        check_memory(plant)  # (native code under a limit it cannot meet hangs for good)
        run_dir = open_run_dir(out_dir, overwrite)  # (a removal is not cut in half)
        try:
            return _walk(run_dir, stop, scenario, where, overrides, plant=plant, seed=seed,
                         plots=plots, config_cls=config_cls, planner_cls=planner_cls,
                         progress=progress, progress_period=progress_period,
                         physics_process=physics_process, on_start=on_start)
        except Exception as exc:
            if not isinstance(exc, IsmpcError):  # a defect of ours: its traceback beside the bag
                exc.ismpc_error_log = run_dir.write_error_log(exc)
            raise
        finally:
            run_dir.close()


class BagWriteError(IsmpcError):
    """The bag (or summary.json) could not be written: the disk is full, the file-size limit
    (`ulimit -f`) is reached; the message names the file and says what the bag keeps."""


def _write_error(exc: OSError, default: Path, bag: Path, t: float) -> BagWriteError:
    path = exc.filename if exc.filename is not None else default
    reason = exc.strerror or str(exc)
    reason += {errno.ENOSPC: ' (the disk is full)', errno.EDQUOT: ' (the disk quota is used up)',
               errno.EFBIG: ' (the file-size limit, ulimit -f)'}.get(exc.errno, '')
    return BagWriteError(f'{path}: cannot write it: {reason}; the walk stopped at t = {t:.2f} '
                         f's and the bag {bag} keeps what was written before (`ismpc bag-info '
                         f'{bag}` reads it)')


def _say(progress, line: str):
    """Give a progress line; a closed terminal (SIGHUP) ends the lines, not the walk."""
    if progress is None:
        return None
    try:
        progress(line)
    except OSError:
        return None
    return progress


def _walk(run_dir: RunDirectory, stop: StopRequest, scenario, where: str, overrides: dict, *,
          plant, seed, plots, config_cls, planner_cls, progress, progress_period,
          physics_process, on_start) -> dict:
    """`run_walk` in a locked run directory, its signals in `stop`."""
    out_dir = run_dir.path
    bag = run_dir.will_write(BAG)
    mcap = bag / f'{bag.name}.mcap'

    runtime = Runtime(seed=seed, record=bag)
    wall_start = time.perf_counter()
    plant_node, sim_duration, loop, startup = None, 0.0, 0.0, 0.0
    started = False  # the closed loop ran (before: a refused input leaves nothing behind)
    failure = None  # why the loop could not go on
    try:
        try:
            with stop.abortable():
                if stop.signal is None:  # the start-up: the nodes, the model, the physics
                    nodes = build_suite(runtime, plant, scenario, overrides=overrides,
                                        seed=seed, physics_process=physics_process,
                                        config_cls=config_cls, planner_cls=planner_cls)
                    plant_node = nodes['nao_sim_bridge' if plant == 'pybullet' else 'lip_plant']
                    planner_node = nodes['gait_planner']
                    if plant == 'pybullet':
                        check_push_links(scenario, plant_node.sim.link_names, where)
                    if on_start is not None:
                        on_start(runtime, nodes)
                    reporter = Progress(plant_node, planner_node)
                end = float(scenario.duration)
                next_report = 0.0
                startup = time.perf_counter() - wall_start  # the nodes (and the physics)
                started = True
                while stop.signal is None and runtime.now_ns * 1e-9 < end - 1e-9 \
                        and not plant_node.fallen and failure is None:
                    loop_start = time.perf_counter()
                    try:
                        runtime.run(until=min(end, runtime.now_ns * 1e-9 + CHUNK))
                    except SimulationProcessError as exc:  # the plant is gone: keep its data
                        failure = f'at t = {runtime.now_ns * 1e-9:.2f} s: {exc}'
                    loop += time.perf_counter() - loop_start  # [s] wall time in the loop
                    now = runtime.now_ns * 1e-9
                    if progress is not None and (now >= next_report - 1e-9
                                                 or now >= end - 1e-9):
                        progress = _say(progress, reporter.line(now))
                        next_report += progress_period
        except Aborted:  # a second signal: stop now, keep the record
            started = True
        sim_duration = runtime.now_ns * 1e-9
    except BaseException as exc:
        _close_all(runtime, plant_node, raise_first=False)  # the first exception wins
        if not started:
            run_dir.discard()  # a refused input leaves nothing behind
        if isinstance(exc, OSError):
            raise _write_error(exc, mcap, bag, runtime.now_ns * 1e-9) from exc
        raise
    try:  # closing the bag (signals only counted): its footer and metadata.yaml written whole
        _close_all(runtime, plant_node, raise_first=failure is None)
    except OSError as exc:
        raise _write_error(exc, mcap, bag, sim_duration) from exc
    fall_time = getattr(plant_node, 'fall_time', None)
    rtf = sim_duration / loop if loop > 0 else None
    plot_error = 'skipped: interrupted' if plots else None
    summary = short_summary(sim_duration, fall_time, rtf)  # what a second signal leaves
    try:
        with stop.abortable():  # a second signal skips the metrics (reading the bag) and plots
            run = reading.read_run(bag)
            # the closed loop's rate, as a simulator reports it while running: start-up
            # (building the nodes, loading the model, the physics process) is reported apart
            summary = reading.summarize(run, duration=sim_duration, fall_time=fall_time,
                                        real_time_factor=rtf)
            if plots and stop.signal is None:
                plot_error = plot_walk(run, out_dir, run_dir, f'{where} ({plant} plant)')
            elif not plots:
                plot_error = None
    except Aborted:
        pass
    if stop.signal is not None and plot_error is not None and plot_error.startswith('skipped'):
        plot_error = f'skipped: interrupted by {signal.Signals(stop.signal).name}'
    summary['startup_seconds'] = float(startup)
    summary['loop_seconds'] = float(loop)
    summary['plant'] = plant
    summary['seed'] = int(seed)
    summary['scenario'] = where
    summary['plot_error'] = plot_error
    summary['failure'] = failure
    replaced = []
    summary = json_safe(summary, replaced=replaced)
    summary['non_finite'] = replaced  # values that were inf or NaN (null in the file)
    seen = -1
    while seen != stop.signal:  # a signal while it is written: written again, saying so
        seen = stop.signal
        summary['interrupted'] = seen is not None  # (a signal during the plots counts)
        summary['signal'] = seen
        try:
            run_dir.will_write(SUMMARY).write_text(
                json.dumps(summary, indent=2, allow_nan=False) + '\n', encoding='utf-8')
        except OSError as exc:
            raise _write_error(exc, out_dir / SUMMARY.name, bag, sim_duration) from exc
    if failure is not None:
        raise WalkFailedError(f'the walk stopped {failure}; the bag and summary.json are kept in '
                              f'{out_dir}')
    return summary


def plot_walk(run, out_dir: Path, run_dir, title: str) -> str | None:
    """The walk's plots (`PLOTS`, and `PUSH_PLOT` when it was pushed; recorded in the run
    directory's manifest first) into `out_dir`; returns None, or why they could not be drawn
    (the plot_error of summary.json: a non-finite series, a blown-up plant)."""
    from ismpc_ros.plots.push import plot_push_response
    from ismpc_ros.plots.walk import plot_run
    for output in plot_outputs(run):
        run_dir.will_write(output)
    try:
        plot_run(run, out_dir, title=title)
        if run.pushes:
            plot_push_response(run, out_dir / BAG.name, out_dir / PUSH_PLOT.name)
    except (ValueError, OverflowError, FloatingPointError) as exc:
        return f'{type(exc).__name__}: {exc}'
    return None


def short_summary(duration: float, fall_time, real_time_factor) -> dict:
    """summary.json after a second signal: what is known without reading the bag."""
    keys = ('distance', 'displacement', 'velocity_error', 'cop_in_support', 'mpc_tick_p50',
            'mpc_tick_p99', 'mpc_tick_max', 'mpc_fallbacks', 'mpc_status_counts', 'topics')
    return {'fell': fall_time is not None, 'fall_time': fall_time, 'duration': float(duration),
            **dict.fromkeys(keys), 'real_time_factor': real_time_factor,
            'metrics': 'skipped after a second signal: `ismpc bag-info` reads the bag'}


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
