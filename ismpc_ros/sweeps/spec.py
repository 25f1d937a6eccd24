"""Sweep specifications (`config/sweeps/*.yaml`) and the points they name.

A sweep is many `ismpc walk` runs of one base scenario, each with some parameters changed.
The spec file:

```yaml
description: free text
scenario: ../scenarios/straight.yaml   # the base scenario (relative to this file)
plant: pybullet                  # or lip
duration: 6.0                    # optional: replaces the scenario's duration [s]
sampling: grid                   # grid (every combination) or random (count points)
count: 100                       # random only
sampling_seed: 0                 # random only: the draw is a function of this seed
axes:                            # what varies: values [...] or range [low, high] (+ count)
  push.force: {range: [10.0, 30.0], count: 3}     # [N]
  push.direction: {values: [0, 90, 180, 270]}     # [deg] in odom, 0 = +x, 90 = +y (left)
  seed: {values: [0, 1]}
push: {step_start: 3.9, phase: 0.5, duration: 0.1}  # the swept push's fixed values
metrics: [fell, fall_time, velocity_error, cop_in_support, mpc_tick_p99]
timeout: 300                     # [s] wall time of one point before it is killed
physics_in_process: true         # one process (one core) per point: the same samples
```

Axis (and fixed `parameters:`) names:

* `seed`: the walk's `--seed`;
* `push.force` [N], `push.direction` [deg], `push.duration` [s], `push.time` [s] or
  `push.phase` (fraction of a step from `push.step_start`, a touchdown: the push is at
  `step_start + phase * step_duration`, step_duration the planner's): one push added to the
  scenario's own, horizontal, `force * (cos direction, sin direction, 0)` in odom, on the torso;
* scenario paths: `duration`, `commands[i].vx` (`vy`, `wz`, `t`), `pushes[i].t`
  (`duration`, `force[k]`), `planner.<field>` (the gait planner's configuration);
* `<node>.<parameter>` for `whole_body`, `state_estimator`, `nao_sim_bridge`, `gait_planner`,
  `lip_plant`, `scenario_player`: a parameter of that node's file in `config/`, which must
  already be there (`whole_body.controller.swing_apex_height`). Each such point gets a copy
  of the config folder with the changed file (`ISMPC_CONFIG_DIR`).

A push map (`push_map:` instead of `axes:`) is in `sweep_push_map`.
"""

from dataclasses import dataclass, field
import hashlib
import json
import math
from pathlib import Path
import re

import numpy as np

from ismpc_core.errors import InputFileError
from ismpc_core.files import excerpt, finite_float, load_yaml

PLANTS = ('pybullet', 'lip')
SAMPLINGS = ('grid', 'random')
NODES = ('whole_body', 'state_estimator', 'nao_sim_bridge', 'gait_planner', 'lip_plant',
         'scenario_player')
PUSH_KEYS = ('force', 'direction', 'duration', 'time', 'phase', 'step_start')
# summary.json keys a sweep can keep; dicts are kept as one column per listed sub-key
METRICS = {
    'fell': None, 'fall_time': None, 'duration': None, 'distance': None,
    'displacement': None, 'velocity_error': ('vx', 'vy', 'wz'), 'cop_in_support': None,
    'mpc_tick_p50': None, 'mpc_tick_p99': None, 'mpc_tick_max': None,
    'mpc_fallbacks': None, 'real_time_factor': None, 'startup_seconds': None,
    'loop_seconds': None,
}
DEFAULT_METRICS = ('fell', 'fall_time', 'distance', 'velocity_error', 'cop_in_support',
                   'mpc_tick_p99', 'mpc_fallbacks')
_TOP_KEYS = {'description', 'scenario', 'plant', 'duration', 'sampling', 'count',
             'sampling_seed', 'axes', 'parameters', 'push', 'metrics', 'timeout',
             'physics_in_process', 'push_map'}
_SCENARIO_PATH = re.compile(
    r'^(duration|commands\[(\d+)\]\.(vx|vy|wz|t)|pushes\[(\d+)\]\.(t|duration|force\[[0-2]\])'
    r'|planner\.[A-Za-z_]\w*)$')
_NODE_PATH = re.compile(r'^(' + '|'.join(NODES) + r')\.([A-Za-z_][\w.]*)$')


MAX_POINTS = 1_000_000  # points of one sweep (preparing them takes about a minute)
MAX_TIMEOUT = 1e6  # [s] of one point


class SweepError(InputFileError):
    """A sweep spec is invalid, or its output directory holds a different sweep."""


def metric_columns(metrics) -> list[str]:
    """The table columns of a metric list (`velocity_error` -> `velocity_error.vx`, ...)."""
    columns = []
    for name in metrics:
        sub = METRICS[name]
        columns.extend([f'{name}.{k}' for k in sub] if sub else [name])
    return columns


def check_parameter_name(name: str, where: str) -> None:
    """Raise SweepError unless `name` is an axis or parameter name (module docstring)."""
    if name == 'seed' or (name.startswith('push.') and name[5:] in PUSH_KEYS):
        return
    if _SCENARIO_PATH.match(name) or _NODE_PATH.match(name):
        return
    raise SweepError(
        f'{where}: {name!r} is not a sweepable name: seed, push.<{"|".join(PUSH_KEYS)}>, '
        'duration, commands[i].<vx|vy|wz|t>, pushes[i].<t|duration|force[k]>, '
        f'planner.<field> or <node>.<parameter> with node one of {list(NODES)}')


@dataclass(frozen=True)
class Axis:
    """One varied parameter: explicit values, or a range [low, high] (count for a grid)."""

    name: str
    values: tuple = ()
    low: float | None = None
    high: float | None = None
    count: int | None = None

    def __post_init__(self):
        where = f'axis {self.name!r}'
        if bool(self.values) == (self.low is not None):
            raise SweepError(f'{where}: give either values or range')
        if self.low is not None:
            if not (math.isfinite(self.low) and math.isfinite(self.high)) or \
                    self.high < self.low:
                raise SweepError(f'{where}: range must be finite with low <= high, got '
                                 f'[{self.low}, {self.high}]')
        if self.count is not None and not 1 <= self.count <= MAX_POINTS:
            raise SweepError(f'{where}: count must be in [1, {MAX_POINTS}], got '
                             f'{excerpt(self.count)}')
        if len(self.values) > MAX_POINTS:
            raise SweepError(f'{where}: more than {MAX_POINTS} values')
        if self.name == 'seed' and any(not isinstance(v, int) for v in self.values):
            raise SweepError(f'{where}: seeds must be integers')

    def grid(self) -> list:
        """The values a grid takes (a range needs a count)."""
        if self.values:
            return list(self.values)
        if self.count is None:
            raise SweepError(f'axis {self.name!r}: a range in a grid needs a count')
        if self.name == 'seed':
            return sorted({int(round(v)) for v in np.linspace(self.low, self.high, self.count)})
        return [float(v) for v in np.linspace(self.low, self.high, self.count)]

    def draw(self, rng: np.random.Generator):
        """One random value: uniform in the range (integers for seeds), or one of the values."""
        if self.values:
            return self.values[int(rng.integers(len(self.values)))]
        if self.name == 'seed':
            return int(rng.integers(int(self.low), int(self.high) + 1))
        return float(rng.uniform(self.low, self.high))


@dataclass(frozen=True)
class PushMapSpec:
    """Bisection of the largest survivable push per (variant, direction, phase).

    Attributes:
        directions: [deg] in odom (0 = +x, forward; 90 = +y, left).
        phases: fractions of a step after `push.step_start` (a touchdown).
        duration: [s] of every push.
        max_force: [N] upper end of the bisection; a cell that survives it is censored.
        tolerance: [N] the bisection stops when the bracket is this narrow.
        points_per_round: forces tried per cell and round (0 = enough to fill the workers).
        variants: name -> fixed parameters, one map each (e.g. feedback on and off).
    """

    directions: tuple[float, ...]
    phases: tuple[float, ...]
    duration: float = 0.1
    max_force: float = 80.0
    tolerance: float = 2.0
    points_per_round: int = 0
    variants: dict = field(default_factory=lambda: {'': {}})

    def __post_init__(self):
        if not self.directions:
            raise SweepError('push_map.directions: give at least one direction')
        if not self.phases or any(not 0.0 <= p < 1.0 for p in self.phases):
            raise SweepError(f'push_map.phases must be in [0, 1), got {list(self.phases)}')
        if not self.duration > 0.0:
            raise SweepError(f'push_map.duration must be positive, got {self.duration}')
        if not self.max_force > 0.0:
            raise SweepError(f'push_map.max_force must be positive, got {self.max_force}')
        if not 0.0 < self.tolerance < self.max_force:
            raise SweepError(f'push_map.tolerance must be in (0, max_force), got '
                             f'{self.tolerance}')
        if self.points_per_round < 0:
            raise SweepError('push_map.points_per_round must be >= 0')
        for name, values in self.variants.items():
            for key in values:
                check_parameter_name(key, f'push_map.variants.{name}')


@dataclass(frozen=True)
class SweepSpec:
    """A parsed sweep spec; see the module docstring for the file format."""

    scenario: Path
    scenario_data: dict
    plant: str = 'pybullet'
    sampling: str = 'grid'
    count: int | None = None
    sampling_seed: int = 0
    axes: tuple[Axis, ...] = ()
    parameters: dict = field(default_factory=dict)
    push: dict = field(default_factory=dict)
    metrics: tuple[str, ...] = DEFAULT_METRICS
    timeout: float = 600.0
    physics_in_process: bool = True
    push_map: PushMapSpec | None = None
    description: str = ''
    source: str = ''

    def __post_init__(self):
        if not isinstance(self.plant, str) or self.plant not in PLANTS:
            raise SweepError(f'{self.source}: plant must be one of {list(PLANTS)}, got '
                             f'{excerpt(self.plant)}')
        if not isinstance(self.sampling, str) or self.sampling not in SAMPLINGS:
            raise SweepError(f'{self.source}: sampling must be one of {list(SAMPLINGS)}, got '
                             f'{excerpt(self.sampling)}')
        if self.sampling == 'random' and (self.count is None or
                                          not 1 <= self.count <= MAX_POINTS):
            raise SweepError(f'{self.source}: random sampling needs a count in [1, '
                             f'{MAX_POINTS}], got {excerpt(self.count)}')
        if not 0.0 < self.timeout <= MAX_TIMEOUT:
            raise SweepError(f'{self.source}: timeout must be in (0, {MAX_TIMEOUT:g}] s, got '
                             f'{self.timeout}')
        size = math.prod(len(a.values) or a.count or 1 for a in self.axes)
        if self.sampling == 'grid' and size > MAX_POINTS:
            raise SweepError(f'{self.source}: the grid has {size} points, more than the '
                             f'{MAX_POINTS} a sweep may have')
        unknown = [m for m in self.metrics if m not in METRICS]
        if unknown:
            raise SweepError(f'{self.source}: unknown metric(s) {unknown}; known: '
                             f'{sorted(METRICS)}')
        names = [a.name for a in self.axes]
        if len(set(names)) != len(names):
            raise SweepError(f'{self.source}: an axis is listed twice')
        for name in names + list(self.parameters):
            check_parameter_name(name, self.source)
        if self.push_map is None and not self.axes:
            raise SweepError(f'{self.source}: give axes (or a push_map)')
        if self.push_map is not None and self.axes:
            raise SweepError(f'{self.source}: a push map has no axes; use push_map.variants')
        for key in self.push:
            if key not in PUSH_KEYS:
                raise SweepError(f'{self.source}: push key {key!r} unknown; known: '
                                 f'{list(PUSH_KEYS)}')

    def points(self) -> list[dict]:
        """Every point's parameters (fixed `parameters` first, then the axes), in order.

        Grid: the Cartesian product, the last axis varying fastest. Random: `count` draws,
        each axis independently, from a generator seeded with `sampling_seed`.
        """
        if self.push_map is not None:
            raise SweepError(f'{self.source}: a push map has no fixed point list')
        base = dict(self.parameters)
        if self.sampling == 'random':
            rng = np.random.default_rng(self.sampling_seed)
            return [{**base, **{a.name: a.draw(rng) for a in self.axes}}
                    for _ in range(self.count)]
        points = [dict(base)]
        for axis in self.axes:
            points = [{**p, axis.name: v} for p in points for v in axis.grid()]
        return points

    def fingerprint(self) -> str:
        """A hash of everything that decides the points' results (spec and base scenario)."""
        data = {
            'scenario': self.scenario_data, 'plant': self.plant, 'sampling': self.sampling,
            'count': self.count, 'sampling_seed': self.sampling_seed,
            'axes': [vars(a) for a in self.axes], 'parameters': self.parameters,
            'push': self.push, 'metrics': list(self.metrics),
            'physics_in_process': self.physics_in_process,
            'push_map': vars(self.push_map) if self.push_map else None,
        }
        return hashlib.sha256(json.dumps(data, sort_keys=True, default=str).encode()
                              ).hexdigest()[:16]


def point_id(params: dict) -> str:
    """A stable name of a point: a hash of its parameters (12 hex digits)."""
    return hashlib.sha256(json.dumps(params, sort_keys=True).encode()).hexdigest()[:12]


def _number(value, where: str) -> float:
    if finite_float(value) is None:
        raise SweepError(f'{where}: must be a finite number, got {excerpt(value)}')
    return value


def _seed(value, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < 2**63:
        raise SweepError(f'{where}: must be an integer in [0, 2**63), got {excerpt(value)}')
    return value


def _optional(data: dict, key: str, kind: type, default, where: str, what: str):
    """`data[key]`, `default` when missing or null; another type is refused (`axes: 0` is not
    an empty mapping)."""
    value = data.get(key)
    if value is None:
        return default
    if not isinstance(value, kind) or isinstance(value, bool) and kind is not bool:
        raise SweepError(f'{where}: key {key!r} must be {what}, got {excerpt(value)}')
    return value


def _axis(name: str, entry, where: str) -> Axis:
    if not isinstance(entry, dict) or not set(entry) <= {'values', 'range', 'count'}:
        raise SweepError(f'{where}: expected {{values: [...]}} or {{range: [low, high], '
                         f'count: N}}, got {excerpt(entry)}')
    count = entry.get('count')
    if count is not None and (isinstance(count, bool) or not isinstance(count, int)):
        raise SweepError(f'{where}: count must be an integer, got {excerpt(count)}')
    if 'values' in entry:
        values = entry['values']
        if not isinstance(values, list) or not values:
            raise SweepError(f'{where}: values must be a non-empty list')
        for v in values:
            if not isinstance(v, str):
                _number(v, where)
        return Axis(name, values=tuple(values), count=count)
    bounds = entry.get('range')
    if not isinstance(bounds, list) or len(bounds) != 2:
        raise SweepError(f'{where}: range must be [low, high]')
    low, high = (float(_number(b, where)) for b in bounds)
    return Axis(name, low=low, high=high, count=count)


def parse_spec(data, source: str = '<spec>') -> SweepSpec:
    """Validate a sweep spec mapping (as loaded from YAML) and load its base scenario.

    Raises:
        SweepError: naming the file and the key; ScenarioError for a bad base scenario.
    """
    from ismpc_core.scenario import load_scenario_data
    if not isinstance(data, dict):
        raise SweepError(f'{source}: expected a mapping')
    unknown = sorted(excerpt(k, 40) for k in data if k not in _TOP_KEYS)
    if unknown:
        raise SweepError(f'{source}: unknown key(s) {", ".join(unknown[:5])}; allowed: '
                         f'{sorted(_TOP_KEYS)}')
    if 'scenario' not in data or not isinstance(data['scenario'], str):
        raise SweepError(f"{source}: key 'scenario' (a scenario file) is required")
    scenario = Path(data['scenario'])
    if not scenario.is_absolute():
        scenario = (Path(source).parent / scenario).resolve()
    scenario_data = load_scenario_data(scenario)  # a malformed one fails here, naming its file
    if 'duration' in data:
        scenario_data['duration'] = _number(data['duration'], f'{source}: duration')
    axes = _optional(data, 'axes', dict, {}, source, 'a mapping of names to axes')
    parameters = _optional(data, 'parameters', dict, {}, source, 'a mapping')
    push = _optional(data, 'push', dict, {}, source, 'a mapping')
    for key, value in push.items():
        _number(value, f'{source}: push.{key}')
    metrics = data.get('metrics', list(DEFAULT_METRICS))
    if not isinstance(metrics, list) or not all(isinstance(m, str) for m in metrics):
        raise SweepError(f"{source}: key 'metrics' must be a list of names")
    push_map = data.get('push_map')
    if push_map is not None:
        push_map = _push_map(push_map, source)
    count = data.get('count')
    if count is not None and (isinstance(count, bool) or not isinstance(count, int)):
        raise SweepError(f"{source}: key 'count' must be an integer")
    physics_in_process = data.get('physics_in_process', True)
    if not isinstance(physics_in_process, bool):
        raise SweepError(f"{source}: key 'physics_in_process' must be true or false")
    return SweepSpec(
        scenario=scenario, scenario_data=scenario_data, plant=data.get('plant', 'pybullet'),
        sampling=data.get('sampling', 'grid'), count=count,
        sampling_seed=_seed(data.get('sampling_seed', 0), f'{source}: sampling_seed'),
        axes=tuple(_axis(str(k), v, f'{source}: axes.{k}') for k, v in axes.items()),
        parameters=dict(parameters), push=dict(push), metrics=tuple(metrics),
        timeout=float(_number(data.get('timeout', 600.0), f'{source}: timeout')),
        physics_in_process=physics_in_process, push_map=push_map,
        description=_optional(data, 'description', str, '', source, 'a string'),
        source=source)


def _push_map(data, source: str) -> PushMapSpec:
    where = f'{source}: push_map'
    allowed = {'directions', 'phases', 'duration', 'max_force', 'tolerance',
               'points_per_round', 'variants'}
    if not isinstance(data, dict) or not set(data) <= allowed:
        raise SweepError(f'{where}: expected a mapping with keys among {sorted(allowed)}')
    directions = data.get('directions', 8)
    if isinstance(directions, int) and not isinstance(directions, bool):
        if directions < 1:
            raise SweepError(f'{where}.directions must be >= 1')
        directions = [360.0 * i / directions for i in range(directions)]
    if not isinstance(directions, list):
        raise SweepError(f'{where}.directions: a count or a list of angles [deg]')
    phases = data.get('phases', [0.5])
    if not isinstance(phases, list):
        raise SweepError(f'{where}.phases: a list of step fractions')
    variants = data.get('variants')
    if variants is None:
        variants = {'': {}}
    if not isinstance(variants, dict) or not variants or \
            not all(isinstance(v, dict) or v is None for v in variants.values()):
        raise SweepError(f'{where}.variants: a mapping of names to parameter mappings')
    return PushMapSpec(
        directions=tuple(float(_number(d, f'{where}.directions')) for d in directions),
        phases=tuple(float(_number(p, f'{where}.phases')) for p in phases),
        duration=float(_number(data.get('duration', 0.1), f'{where}.duration')),
        max_force=float(_number(data.get('max_force', 80.0), f'{where}.max_force')),
        tolerance=float(_number(data.get('tolerance', 2.0), f'{where}.tolerance')),
        points_per_round=int(_number(data.get('points_per_round', 0),
                                     f'{where}.points_per_round')),
        variants={str(k): dict(v or {}) for k, v in variants.items()})


def load_spec(path) -> SweepSpec:
    """Read and validate a sweep spec file.

    Raises:
        SweepError: unreadable file, bad YAML or invalid content (names file and key).
    """
    path = Path(path)
    data = load_yaml(path, what='sweep spec', error=SweepError)
    return parse_spec(data, str(path))
