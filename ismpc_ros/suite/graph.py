"""Node sets for the standalone runtime, described like a launch file, and ros__parameters YAML.

A graph file (`ismpc run-graph FILE`)::

    duration: 10.0                 # [s] default run length
    namespace: ''                  # prefix of every node's namespace
    nodes:                         # created in this order (ties in time run in this order)
      - executable: lip_plant      # as `ros2 run ismpc <executable>`
        name: lip_plant            # optional (default: the executable)
        namespace: ''              # optional
        parameter_files: [../config/lip_plant.yaml]   # ros__parameters files, relative to FILE
        parameters: {mode: lip}    # overrides, like launch's parameters=[{...}]

A `lip_plant` beside a `gait_planner` in the same namespace is the planner's pendulum: its
`com_height`, `reference_period` and `integration_period` are always the planner's
(`ismpc_ros.suite.description.follow_planners`), as in every launcher. The suite's own graph
files (launch/*.graph.yaml) are generated from `ismpc_ros.suite.description`.

Parameter files use the ROS 2 format (`ismpc_ros.params.files`), so the files in config/ serve
`ros2 launch` and the runtime alike.
"""

import dataclasses
from dataclasses import dataclass, field
import importlib
from pathlib import Path

from ismpc_core.errors import InputFileError
from ismpc_core.files import excerpt, finite_float, load_yaml
from ismpc_ros.params.files import flatten
from ismpc_ros.suite.description import SuiteNode, follow_planners

# executable -> 'module:class' of the node logic (the same names `ros2 run ismpc` knows).
EXECUTABLES = {
    'gait_planner': 'ismpc_ros.nodes.gait_planner:GaitPlannerNode',
    'lip_plant': 'ismpc_ros.nodes.lip_plant:LipPlantNode',
    'scenario_player': 'ismpc_ros.nodes.scenario_player:ScenarioPlayerNode',
    'nao_sim_bridge': 'ismpc_ros.nodes.nao_sim_bridge:NaoSimBridgeNode',
    'state_estimator': 'ismpc_ros.nodes.state_estimator:StateEstimatorNode',
    'whole_body': 'ismpc_ros.nodes.whole_body:WholeBodyNode',
    'walk_visualizer': 'ismpc_ros.nodes.walk_visualizer:WalkVisualizerNode',
    'robot_state': 'ismpc_ros.nodes.robot_state:RobotStateNode',
}
_GRAPH_KEYS = {'duration', 'namespace', 'nodes'}
_NODE_KEYS = {'executable', 'name', 'namespace', 'parameter_files', 'parameters'}


MAX_DURATION = 1e6  # [s] as a scenario's (ismpc_core.scenario.MAX_DURATION)


class GraphFileError(InputFileError):
    """A graph or parameter file is malformed (names the file and the key)."""


def node_class(executable: str):
    """The node logic class of an executable name.

    Raises:
        GraphFileError: unknown executable.
    """
    if executable not in EXECUTABLES:
        raise GraphFileError(f'unknown executable {executable!r}; known: {sorted(EXECUTABLES)}')
    module, _, name = EXECUTABLES[executable].partition(':')
    return getattr(importlib.import_module(module), name)


@dataclass(frozen=True)
class NodeSpec:
    """One node of a graph."""

    executable: str
    name: str
    namespace: str = ''
    parameters: dict = field(default_factory=dict)


@dataclass(frozen=True)
class GraphSpec:
    """A parsed graph file."""

    nodes: tuple[NodeSpec, ...]
    duration: float = 10.0
    namespace: str = ''


def load_graph(path: Path | str) -> GraphSpec:
    """Parse a graph file (see the module docstring).

    Raises:
        GraphFileError: unknown keys, wrong types, unknown executables, missing files.
    """
    path = Path(path)
    content = load_yaml(path, what='graph file', error=GraphFileError)
    if content is None:
        content = {}
    if not isinstance(content, dict):
        raise GraphFileError(f'{path}: expected a mapping with a nodes list')
    unknown = sorted(excerpt(k, 40) for k in content if k not in _GRAPH_KEYS)
    if unknown:
        raise GraphFileError(f'{path}: unknown key(s) {", ".join(unknown[:5])}; allowed: '
                             f'{sorted(_GRAPH_KEYS)}')
    duration = content.get('duration', 10.0)
    number = finite_float(duration)
    if number is None or not 0 < number <= MAX_DURATION:
        raise GraphFileError(f'{path}: key duration must be a number of seconds in (0, '
                             f'{MAX_DURATION:g}], got {excerpt(duration)}')
    namespace = _optional(content, 'namespace', str, '', path, 'a string')
    entries = content.get('nodes')
    if not isinstance(entries, list) or not entries:
        raise GraphFileError(f'{path}: key nodes must be a non-empty list, got '
                             f'{excerpt(entries)}')
    nodes = []
    for i, entry in enumerate(entries):
        where = f'{path}: nodes[{i}]'
        if not isinstance(entry, dict):
            raise GraphFileError(f'{where} must be a mapping, got {excerpt(entry)}')
        unknown = sorted(excerpt(k, 40) for k in entry if k not in _NODE_KEYS)
        if unknown:
            raise GraphFileError(f'{where}: unknown key(s) {", ".join(unknown[:5])}; allowed: '
                                 f'{sorted(_NODE_KEYS)}')
        executable = entry.get('executable')
        if not isinstance(executable, str) or executable not in EXECUTABLES:
            raise GraphFileError(f'{where}: key executable must be one of '
                                 f'{sorted(EXECUTABLES)}, got {excerpt(executable)}')
        name = _optional(entry, 'name', str, executable, where, 'a string')
        node_ns = '/'.join(t for t in (namespace, _optional(entry, 'namespace', str, '', where,
                                                            'a string')) if t)
        files = _optional(entry, 'parameter_files', list, [], where, 'a list of files')
        if not all(isinstance(f, str) and f for f in files):
            raise GraphFileError(f'{where}: key parameter_files must be a list of file names, '
                                 f'got {excerpt(files)}')
        overrides = _optional(entry, 'parameters', dict, {}, where, 'a mapping')
        parameters = SuiteNode(executable, 'graph', tuple(path.parent / f for f in files),
                               flatten(overrides), node_ns, name=name).values()
        nodes.append(NodeSpec(executable, name, node_ns, parameters))
    followed = follow_planners([(n.executable, n.namespace, n.parameters) for n in nodes])
    nodes = tuple(dataclasses.replace(n, parameters=values) for n, values in zip(nodes, followed))
    return GraphSpec(nodes, number, namespace)


def _optional(data: dict, key: str, kind: type, default, where, what: str):
    """`data[key]`, `default` when missing or null; a value of another type is refused (a
    `name: 0` is not the default name)."""
    value = data.get(key)
    if value is None:
        return default
    if not isinstance(value, kind) or isinstance(value, bool):
        raise GraphFileError(f'{where}: key {key} must be {what}, got {excerpt(value)}')
    return value


def build_graph(runtime, spec: GraphSpec, extra_kwargs: dict | None = None) -> dict:
    """Create a graph's nodes in a runtime; returns `{name: node logic object}`.

    Overrides that no node declared are reported as warnings (rclpy ignores them silently;
    here they are usually typos).

    Args:
        runtime: an `ismpc_ros.runtime.Runtime`.
        spec: the parsed graph.
        extra_kwargs: `{node name: {kwarg: value}}` passed to node constructors.
    """
    extra_kwargs = extra_kwargs or {}
    created = {}
    for node_spec in spec.nodes:
        handle = runtime.create_node(node_spec.name, namespace=node_spec.namespace,
                                     parameter_overrides=node_spec.parameters)
        cls = node_class(node_spec.executable)
        created[node_spec.name] = cls(handle, **extra_kwargs.get(node_spec.name, {}))
        unused = sorted(k for k in node_spec.parameters if not handle.has_parameter(k))
        if unused:
            handle.get_logger().warning(f'parameters never declared (typos?): {unused}')
    return created
