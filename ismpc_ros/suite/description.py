"""THE description of the suite: which nodes run, with which parameter files and overrides.

Every way of running the suite is built from `suite()`: the standalone walk
(`ismpc_ros.runs.standalone`), `ismpc walk --middleware rclpy` (`ismpc_ros.runs.processes`), the
composed `ismpc suite`, the launch files (`ismpc_ros.suite.launch`), the graph files of
`ismpc run-graph` (`launch/*.graph.yaml` are generated from it: `python -m
ismpc_ros.suite.description` rewrites them, `--check` fails when they are out of date) and the
parameter page of docs/. What differs between them is only how a node is started (a runtime
object, a process, a launch_ros Node) and what that way adds itself (the clock, a seed).

The suites, in start order (the standalone runtime runs ties in time in this order):

    plant     'pybullet'                         'lip'              None (the real NAO)
    player    scenario_player (scenario=True)    scenario_player    scenario_player
    plant     nao_sim_bridge                     lip_plant          -  (nao_lola_client)
    suite     state_estimator                    -                  state_estimator
              gait_planner (gait_planner.yaml)   gait_planner       gait_planner
                                                 (gait_planner_lip.yaml)
              whole_body (a lifecycle node)      -                  whole_body
    viewer    walk_visualizer, robot_state       walk_visualizer    walk_visualizer, robot_state

On the LIP plant the LIP publishes walk/com_state itself, so an estimator and a whole-body
node would only idle. The planner's file is the plant's (the robot's planner runs on its own
LIP, the LIP's closes its loop on the measured state; see config/gait_planner.yaml), and the
LIP plant's pendulum (com_height, reference_period, integration_period) is always read from
that very file with the scenario's `planner:` overrides applied (`lip_plant_overrides`), so
the plant and the planner's model cannot disagree. A scenario's `bridge:` section (`startup`,
`accelerometer`: how the simulated NAO's driver behaves) is the nao_sim_bridge's parameters of
those names (`bridge_parameters`), so every launcher gives the bridge the same. The gait
planner walks on cmd_vel only once the whole-body node says the robot stands (its
`wait_for_ready`): true in the robot's file (simulated or real), false in the LIP's, whose
suite has no whole-body node; being in the plant's file, every launcher and `ros2 run ...
--params-file` get it the same.
"""

import argparse
import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
import sys

from ismpc_core.errors import ConfigError, ScenarioError
from ismpc_core.files import excerpt, finite_float, shorten
from ismpc_ros.nodes.gait_planner import PLANNER_PREFIX
from ismpc_ros.params.files import load_ros_parameters
from ismpc_ros.suite import config

PLANTS = ('pybullet', 'lip')  # the simulated plants; None is the real robot (its own driver)
PLANNER_FILES = {'pybullet': 'gait_planner.yaml', 'lip': 'gait_planner_lip.yaml'}
ROBOT_PLANNER_PLANT = 'pybullet'  # the NAO's planner file, simulated or real
# roles of the nodes of a suite
PLAYER, PLANT, SUITE, VIEWER = 'player', 'plant', 'suite', 'viewer'
# Niceness added to a simulated run's processes by role (`ismpc walk --middleware rclpy`,
# sim.launch.py), the recorder's RECORDER_NICENESS; the control nodes (SUITE) keep the
# caller's. On two cores the walk under rclpy uses most of both; when the machine is short,
# the kernel then delays the simulated plant, not the controllers: sim time (the plant's
# /clock) slows and the controllers keep up with it, where at equal priority they came late
# against a plant that went on, missed ticks and joint commands, and fell (docs/stalls.md).
# The plant's physics is the simulation's cost, not the robot's: a real NAO's world does not
# share its CPU. Logging and the scenario's cmd_vel wait for spare time. On the real robot
# (robot.launch.py) the driver keeps its priority; only the recorder is lowered.
NICENESS = {PLANT: 5, PLAYER: 10, VIEWER: 10, SUITE: 0}
RECORDER_NICENESS = 10
# the graph files generated from the suite (for `ismpc run-graph`), relative to the repository
GRAPH_FILES = {'pybullet': 'nao_sim.graph.yaml', 'lip': 'lip_sim.graph.yaml'}


@dataclass(frozen=True)
class SuiteNode:
    """One node of a suite: what it runs, the parameter files it is given (in order) and the
    overrides on top of them, as a launch file's `parameters=[*files, {...}]`."""

    executable: str
    role: str
    files: tuple[Path, ...] = ()
    parameters: dict = field(default_factory=dict)
    namespace: str = ''
    lifecycle: bool = False
    name: str = ''  # default: the executable's (as `ros2 run ismpc <executable>` names it)

    def __post_init__(self):
        if not self.name:
            object.__setattr__(self, 'name', self.executable)

    def values(self) -> dict:
        """The flat `{name: value}` the node receives: each file as rcl applies a
        `--params-file` (for this node's fully qualified name), then the overrides.

        Raises:
            ParameterFileError: a file is missing or malformed.
        """
        values = {}
        namespace = '/' + self.namespace.strip('/')
        for path in self.files:
            values.update(load_ros_parameters(path, self.name, namespace))
        values.update(self.parameters)
        return values

    def with_parameters(self, extra: dict) -> 'SuiteNode':
        """The same node with `extra` overrides on top of its own."""
        return dataclasses.replace(self, parameters={**self.parameters, **extra})


def planner_file(plant: str) -> Path:
    """The gait planner's parameter file for a plant ('pybullet' or 'lip').

    Raises:
        ConfigFileError: unknown plant, or the file does not exist.
    """
    if plant not in PLANNER_FILES:
        raise config.ConfigFileError(f'unknown plant {plant!r}; available: {list(PLANTS)}')
    return config.config_file(PLANNER_FILES[plant])


def shipped_files(executable: str) -> list[Path]:
    """Every parameter file of config/ some suite gives the executable (the planner has two:
    the robot's and the LIP's), in `PLANTS` order; files that are missing are left out."""
    names = [PLANNER_FILES[plant] for plant in PLANTS] if executable == 'gait_planner' \
        else [f'{executable}.yaml']
    return [config.config_dir() / name for name in names
            if (config.config_dir() / name).is_file()]


def lip_plant_overrides(planner_parameters: dict) -> dict:
    """The LIP plant's parameters that must equal the planner's model.

    Args:
        planner_parameters: the gait planner's flat parameters (`planner.com_height`, ...),
            as its file and overrides give them; missing ones take `GaitPlannerConfig`'s
            defaults.

    Returns:
        `{'com_height', 'reference_period', 'integration_period'}` for the lip_plant node.
    """
    from ismpc_core.planner import GaitPlannerConfig
    defaults = GaitPlannerConfig()
    height = planner_parameters.get(PLANNER_PREFIX + 'com_height', defaults.com_height)
    period = planner_parameters.get(PLANNER_PREFIX + 'sampling_period',
                                    defaults.sampling_period)
    return {'com_height': float(height), 'reference_period': float(period),
            'integration_period': float(period)}


def planner_overrides(planner: dict, config_cls: type | None = None,
                      where: str = 'scenario') -> dict:
    """`planner.<field>` parameter overrides of a scenario's planner section.

    Integers given for float fields become floats (ROS would refuse them).

    Args:
        planner: the scenario's `planner:` mapping.
        config_cls: the planner configuration class (default `GaitPlannerConfig`).
        where: names the scenario in errors.

    Raises:
        ScenarioError: a key is not a field of the planner configuration.
    """
    from ismpc_ros.params.declaration import config_parameter_fields
    if config_cls is None:
        from ismpc_core.planner import GaitPlannerConfig
        config_cls = GaitPlannerConfig
    fields = {name: default for name, default, _ in config_parameter_fields(config_cls)}
    known = {f.name for f in dataclasses.fields(config_cls)}
    overrides = {}
    for key, value in planner.items():
        key = str(key)
        if key not in known:
            raise ScenarioError(f'{where}: planner key {key!r} is not a parameter of the gait '
                                f'planner; known: {sorted(fields)}')
        if key not in fields:
            raise ScenarioError(f'{where}: planner key {key!r} cannot be set from a scenario')
        default = fields[key]
        if isinstance(value, int) and not isinstance(value, bool):
            if isinstance(default, float):
                if finite_float(value) is None:
                    raise ScenarioError(f'{where}: planner key {key!r} must be a finite '
                                        f'number, got {excerpt(value)}')
                value = float(value)
            elif not -2**63 <= value < 2**63:  # a ROS integer parameter is an int64
                raise ScenarioError(f'{where}: planner key {key!r} is out of range, got '
                                    f'{excerpt(value)}')
        if isinstance(default, tuple) and isinstance(value, (list, tuple)):
            numbers = [finite_float(v) for v in value]
            if None in numbers:
                raise ScenarioError(f'{where}: planner key {key!r} must be a list of finite '
                                    f'numbers, got {excerpt(value)}')
            value = numbers
        overrides[PLANNER_PREFIX + key] = value
    return overrides


def checked_planner_overrides(planner: dict, config_cls: type | None = None,
                              where: str = 'scenario') -> dict:
    """`planner_overrides`, and the configuration they make must be valid.

    Raises:
        ScenarioError: an unknown key, or a value the configuration refuses.
    """
    if config_cls is None:
        from ismpc_core.planner import GaitPlannerConfig
        config_cls = GaitPlannerConfig
    overrides = planner_overrides(planner, config_cls, where)
    try:
        config_cls.from_dict({k[len(PLANNER_PREFIX):]: v for k, v in overrides.items()})
    except (ConfigError, TypeError, ValueError, OverflowError) as exc:
        raise ScenarioError(f'{where}: planner: {shorten(exc)}') from exc
    return overrides


def bridge_parameters(bridge: dict | None, where: str = 'scenario') -> dict:
    """The nao_sim_bridge parameters of a scenario's `bridge:` section (`startup`,
    `accelerometer`: the keys are the parameters' names).

    Raises:
        ScenarioError: an unknown key or value (`ismpc_core.scenario.parse_bridge`).
    """
    from ismpc_core.scenario import parse_bridge
    return dict(parse_bridge(dict(bridge or {}), where))


def suite(plant: str | None, *, planner: dict | None = None, scenario: bool = False,
          viewers: bool = True, namespace: str = '',
          bridge: dict | None = None) -> tuple[SuiteNode, ...]:
    """The nodes of a suite, in start order (see the module docstring).

    Args:
        plant: 'pybullet' (the simulated NAO), 'lip' (the LIP plant) or None (the real
            robot: the suite between its driver's topics and cmd_vel).
        planner: `planner.<field>` overrides of the gait planner (`planner_overrides`);
            with the LIP plant they reach its pendulum too.
        scenario: include the scenario_player (its `scenario` is the caller's to set).
        viewers: include walk_visualizer (and robot_state with a robot) for RViz/Foxglove.
        namespace: of every node.
        bridge: a scenario's `bridge:` section (`bridge_parameters`): the simulated NAO's
            start-up and accelerometer convention, overrides of the nao_sim_bridge node (the
            LIP plant and the real robot have no such node: ignored there).

    Raises:
        ConfigFileError: unknown plant, or a parameter file is missing.
        ScenarioError: the bridge section has an unknown key or value.
    """
    if plant is not None and plant not in PLANTS:
        raise config.ConfigFileError(f'unknown plant {plant!r}; available: {list(PLANTS)}')
    planner = dict(planner or {})
    bridge = bridge_parameters(bridge)
    robot = plant != 'lip'

    def node(executable, role, files=None, parameters=None, lifecycle=False):
        files = (config.config_file(f'{executable}.yaml'),) if files is None else files
        return SuiteNode(executable, role, tuple(files), dict(parameters or {}), namespace,
                         lifecycle)
    nodes = []
    if scenario:
        nodes.append(node('scenario_player', PLAYER))
    gait_planner = node('gait_planner', SUITE, (planner_file(plant or ROBOT_PLANNER_PLANT),),
                        planner)
    if plant == 'pybullet':
        nodes.append(node('nao_sim_bridge', PLANT, parameters=bridge))
    elif plant == 'lip':
        nodes.append(node('lip_plant', PLANT,
                          parameters=lip_plant_overrides(gait_planner.values())))
    if robot:
        nodes.append(node('state_estimator', SUITE))
    nodes.append(gait_planner)
    if robot:
        nodes.append(node('whole_body', SUITE, lifecycle=True))
    if viewers:
        nodes.append(node('walk_visualizer', VIEWER))
        if robot:
            nodes.append(node('robot_state', VIEWER))
    return tuple(nodes)


def node(executable: str, plant: str | None = 'pybullet') -> SuiteNode:
    """One node of a plant's suite (with its viewers and player), by executable.

    Raises:
        KeyError: the suite has no such node.
    """
    for n in suite(plant, scenario=True):
        if n.executable == executable:
            return n
    raise KeyError(f'the {plant} suite has no {executable} node')


def follow_planners(nodes: list[tuple[str, str, dict]]) -> list[dict]:
    """The parameters of a node list where each lip_plant follows the gait_planner of its
    namespace (`lip_plant_overrides`), as in every suite.

    Args:
        nodes: (executable, namespace, flat parameters) of each node, as a graph file gives.

    Returns:
        Each node's parameters, in order (a lip_plant's with the pendulum of its planner).
    """
    planners = {ns: values for executable, ns, values in nodes if executable == 'gait_planner'}
    result = []
    for executable, ns, values in nodes:
        if executable == 'lip_plant' and ns in planners:
            values = {**values, **lip_plant_overrides(planners[ns])}
        result.append(values)
    return result


# --- graph files ----------------------------------------------------------------------------

def graph_text(plant: str, repository: Path) -> str:
    """The graph file of a plant's suite (without player) for `ismpc run-graph`.

    The runtime's clock replaces the plant's /clock; add a scenario_player (or use `ismpc
    walk`) to drive cmd_vel. Files are given relative to the graph file in launch/.
    """
    lines = ['# Generated by `python -m ismpc_ros.suite.description` from the suite description',
             '# (ismpc_ros/suite/description.py): do not edit. The nodes of sim.launch.py with',
             f'# plant:={plant} for the standalone runtime: `ismpc run-graph launch/'
             f'{GRAPH_FILES[plant]}`.',
             "# The runtime's clock replaces the plant's /clock; add a scenario_player (or use",
             '# `ismpc walk`) to drive cmd_vel.'
             + (" The lip_plant's pendulum is the gait_planner's." if plant == 'lip' else ''),
             *(['# The NAO as the real driver starts it: a copy of this file with `parameters:',
                '# {startup: limp, accelerometer: lola}` on nao_sim_bridge (as sim.launch.py '
                'bridge_startup:=limp',
                '# bridge_accelerometer:=lola).'] if plant == 'pybullet' else []),
             'duration: 5.0', "namespace: ''", 'nodes:']
    for n in suite(plant):
        lines.append(f'  - executable: {n.executable}')
        files = ', '.join(f'../{Path(f).resolve().relative_to(repository).as_posix()}'
                          for f in n.files)
        lines.append(f'    parameter_files: [{files}]')
    return '\n'.join(lines) + '\n'


def main(argv: list[str] | None = None) -> int:
    """Write launch/*.graph.yaml from the suite (`--check`: exit 1 if any is out of date)."""
    parser = argparse.ArgumentParser(prog='python -m ismpc_ros.suite.description',
                                     description=main.__doc__)
    parser.add_argument('--check', action='store_true')
    args = parser.parse_args(argv)
    repository = config.SOURCE_CONFIG_DIR.parent
    stale = []
    for plant, name in GRAPH_FILES.items():
        path = repository / 'launch' / name
        text = graph_text(plant, repository)
        if path.is_file() and path.read_text(encoding='utf-8') == text:
            continue
        stale.append(str(path))
        if not args.check:
            path.write_text(text, encoding='utf-8')
    if args.check and stale:
        print(f'out of date (run `python -m ismpc_ros.suite.description`): {stale}',
              file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
