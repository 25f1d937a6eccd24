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

import dataclasses
import json
from pathlib import Path
import shutil
import time

import numpy as np

from ismpc_core.errors import IsmpcError, ScenarioError
from ismpc_ros import analysis, config
from ismpc_ros.nodes.gait_planner import PLANNER_PREFIX, GaitPlannerNode
from ismpc_ros.nodes.lip_plant import LipPlantNode
from ismpc_ros.nodes.scenario_player import ScenarioPlayerNode
from ismpc_ros.parameters import config_parameter_fields
from ismpc_ros.runtime import Runtime

PLANTS = ('pybullet', 'lip')
CHUNK = 0.1  # [s] simulated time between fall checks


class OutputDirError(IsmpcError):
    """The output directory holds a previous run."""


def planner_overrides(planner: dict, config_cls: type, where: str) -> dict:
    """`planner.<field>` parameter overrides of a scenario's planner section.

    Integers given for float fields become floats (ROS would refuse them).

    Raises:
        ScenarioError: a key is not a field of the planner configuration.
    """
    fields = {name: default for name, default, _ in config_parameter_fields(config_cls)}
    known = {f.name for f in dataclasses.fields(config_cls)}
    overrides = {}
    for key, value in planner.items():
        if key not in known:
            raise ScenarioError(f'{where}: planner key {key!r} is not a parameter of the gait '
                                f'planner; known: {sorted(fields)}')
        if key not in fields:
            raise ScenarioError(f'{where}: planner key {key!r} cannot be set from a scenario')
        default = fields[key]
        if isinstance(default, float) and isinstance(value, int) and \
                not isinstance(value, bool):
            value = float(value)
        if isinstance(default, tuple) and isinstance(value, (list, tuple)):
            value = [float(v) for v in value]
        overrides[PLANNER_PREFIX + key] = value
    return overrides


def _planner_classes(config_cls, planner_cls):
    if config_cls is None or planner_cls is None:
        from ismpc_core.planner import GaitPlanner, GaitPlannerConfig
        config_cls = config_cls or GaitPlannerConfig
        planner_cls = planner_cls or GaitPlanner
    return config_cls, planner_cls


def _node_parameters(node_name: str, overrides: dict | None = None,
                     file: Path | None = None) -> dict:
    """The node's parameter file values (as a launch file passes them) plus overrides.

    Raises:
        ConfigFileError: the file (default config/<node>.yaml) does not exist.
    """
    from ismpc_ros.graph import load_ros_parameters
    path = config.config_file(f'{node_name}.yaml') if file is None else file
    values = load_ros_parameters(path, node_name)
    values.update(overrides or {})
    return values


def _robot_graph(runtime, scenario, overrides, seed, config_cls, planner_cls,
                 physics_process=True):
    """scenario_player, nao_sim_bridge, state_estimator, gait_planner, whole_body."""
    from ismpc_ros.nodes.nao_sim_bridge import NaoSimBridgeNode
    from ismpc_ros.nodes.state_estimator import StateEstimatorNode
    from ismpc_ros.nodes.whole_body import WholeBodyNode
    ScenarioPlayerNode(runtime.create_node('scenario_player'), scenario=scenario)
    bridge = NaoSimBridgeNode(runtime.create_node(
        'nao_sim_bridge', parameter_overrides=_node_parameters(
            'nao_sim_bridge', {'seed': int(seed), 'publish_clock': False,
                               'physics_process': bool(physics_process)})))
    try:
        StateEstimatorNode(runtime.create_node(
            'state_estimator', parameter_overrides=_node_parameters('state_estimator')))
        planner = GaitPlannerNode(runtime.create_node(
            'gait_planner', parameter_overrides=_node_parameters(
                'gait_planner', overrides, config.planner_file('pybullet'))),
            config_cls=config_cls, planner_cls=planner_cls)
        WholeBodyNode(runtime.create_node(
            'whole_body', parameter_overrides=_node_parameters('whole_body')))
        _viewer_nodes(runtime, robot=True)
    except BaseException:
        bridge.close()  # and its physics process
        raise
    return bridge, planner


def _viewer_nodes(runtime, robot: bool) -> None:
    """walk_visualizer (walk/markers) and, on the robot, robot_state (/tf of every link,
    /robot_description), so that the bag opens in Foxglove or RViz as it is."""
    from ismpc_ros.nodes.walk_visualizer import WalkVisualizerNode
    WalkVisualizerNode(runtime.create_node(
        'walk_visualizer', parameter_overrides=_node_parameters('walk_visualizer')))
    if robot:
        from ismpc_ros.nodes.robot_state import RobotStateNode
        RobotStateNode(runtime.create_node(
            'robot_state', parameter_overrides=_node_parameters('robot_state')))


def _track(plant_node, path: list) -> None:
    """Add the true torso's xy motion since the last call to path = [length, last xy]."""
    sample = getattr(plant_node, 'last_sample', None)
    if sample is None:
        return
    xy = np.asarray(sample.ground_truth.torso_position[:2], dtype=float)
    if path:
        path[0] += float(np.linalg.norm(xy - path[1]))
        path[1] = xy
    else:
        path.extend([0.0, xy])


def _progress_line(t: float, planner_node, path: list) -> str:
    """'t = ... s, distance ... m (torso path, 0.1 s samples), planner status'."""
    output = getattr(planner_node, 'last_output', None)
    status = output.status.name if output is not None else 'NO_STATE'
    distance = f'{path[0]:.2f} m' if path else 'n/a'
    return f'  t = {t:5.1f} s   distance {distance}   planner {status}'


def run_walk(scenario, out_dir: Path | str, *, plant: str = 'pybullet', seed: int = 0,
             plots: bool = True, overwrite: bool = False, config_cls=None,
             planner_cls=None, progress=None, progress_period: float = 2.0,
             physics_process: bool = True) -> dict:
    """Walk a scenario in the standalone runtime and leave the run directory.

    Args:
        scenario: an `ismpc_core.scenario.Scenario` (see `load_scenario`).
        out_dir: the run directory (created; its bag/ must not exist unless `overwrite`).
        plant: 'pybullet' (the simulated NAO, default) or 'lip'.
        seed: seed of the plant's noise.
        plots: write the PNG plots.
        overwrite: replace an existing run in out_dir.
        config_cls: planner configuration class (default ismpc_core.planner's).
        planner_cls: planner class (default ismpc_core.planner.GaitPlanner).
        progress: optional callable given a progress line every `progress_period` sim seconds.
        progress_period: [s] of sim time.
        physics_process: with the pybullet plant, step the physics in the bridge's child
            process (its `physics_process` parameter; the samples are the same either way).

    Returns:
        The summary (also written to out_dir/summary.json).

    Raises:
        ScenarioError: the scenario's planner section names unknown parameters.
        OutputDirError: out_dir/bag exists and overwrite is false.
        ParameterError: a parameter is out of range.
    """
    if plant not in PLANTS:
        raise IsmpcError(f'unknown plant {plant!r}; available: {list(PLANTS)}')
    config_cls, planner_cls = _planner_classes(config_cls, planner_cls)
    where = getattr(scenario, 'name', '') or 'scenario'
    overrides = planner_overrides(dict(scenario.planner), config_cls, where)
    config_cls.from_dict({k[len(PLANNER_PREFIX):]: v for k, v in overrides.items()})  # validate
    out_dir = Path(out_dir)
    bag = out_dir / 'bag'
    if bag.exists():
        if not overwrite:
            raise OutputDirError(f'{bag} exists: choose another --out or pass --overwrite')
        shutil.rmtree(bag)
    out_dir.mkdir(parents=True, exist_ok=True)

    runtime = Runtime(seed=seed, record=bag)
    wall_start = time.perf_counter()
    plant_node = None
    try:
        if plant == 'pybullet':
            plant_node, planner_node = _robot_graph(runtime, scenario, overrides, seed,
                                                    config_cls, planner_cls, physics_process)
        else:
            # the LIP's own planner file; the plant's pendulum is the planner's model
            planner_values = _node_parameters('gait_planner', overrides,
                                              config.planner_file('lip'))
            ScenarioPlayerNode(runtime.create_node('scenario_player'), scenario=scenario)
            plant_node = LipPlantNode(runtime.create_node(
                'lip_plant', parameter_overrides=_node_parameters(
                    'lip_plant', {**config.lip_plant_overrides(planner_values),
                                  'seed': int(seed)})))
            planner_node = GaitPlannerNode(
                runtime.create_node('gait_planner', parameter_overrides=planner_values),
                config_cls=config_cls, planner_cls=planner_cls)
            _viewer_nodes(runtime, robot=False)
        end = float(scenario.duration)
        path, next_report = [], 0.0
        startup = time.perf_counter() - wall_start  # building the nodes (and the physics)
        loop = 0.0  # [s] wall time inside the closed loop
        while runtime.now_ns * 1e-9 < end - 1e-9 and not plant_node.fallen:
            loop_start = time.perf_counter()
            runtime.run(until=min(end, runtime.now_ns * 1e-9 + CHUNK))
            loop += time.perf_counter() - loop_start
            now = runtime.now_ns * 1e-9
            _track(plant_node, path)
            if progress is not None and (now >= next_report - 1e-9 or now >= end - 1e-9):
                progress(_progress_line(now, planner_node, path))
                next_report += progress_period
        sim_duration = runtime.now_ns * 1e-9
    finally:
        runtime.close()
        if plant_node is not None and hasattr(plant_node, 'close'):
            plant_node.close()
    run = analysis.read_run(bag)
    # the closed loop's rate, as a simulator reports it while running: start-up (building
    # the nodes, loading the model, starting the physics process) is reported apart
    summary = analysis.summarize(run, duration=sim_duration, fall_time=plant_node.fall_time,
                                 real_time_factor=sim_duration / loop if loop > 0 else None)
    summary['startup_seconds'] = float(startup)
    summary['loop_seconds'] = float(loop)
    summary['plant'] = plant
    summary['seed'] = int(seed)
    summary['scenario'] = where
    (out_dir / 'summary.json').write_text(json.dumps(summary, indent=2, allow_nan=False) + '\n',
                                          encoding='utf-8')
    if plots:
        from ismpc_ros.plots import plot_run
        plot_run(run, out_dir, title=f'{where} ({plant} plant)')
    return summary
