"""Scenario files (`config/scenarios/*.yaml`), docs/scenarios.md.

```yaml
duration: 20.0                 # [s] simulated
description: free text         # optional
planner: {}                    # optional overrides of the gait planner's parameters
commands:                      # piecewise-constant cmd_vel; each entry holds until the next
  - {t: 0.0, vx: 0.0}
  - {t: 1.0, vx: 0.08, vy: 0.0, wz: 0.0}
  - {t: 5.0, silent: true}     # no cmd_vel at all from here (a silent teleop)
pushes:                        # published on sim/push at time t
  - {t: 8.0, force: [0.0, 10.0, 0.0], duration: 0.1, link: ''}
bridge:                        # optional: the simulated NAO's driver behaviour (pybullet plant)
  startup: standing            # standing (default) | limp: stiffness 0 until a command, as
                               #   nao_lola_client starts the real robot (held upright meanwhile)
  accelerometer: sim           # sim (default, +9.81 on z upright) | lola: LoLA's raw sign
                               #   (-9.81 upright) and no imu orientation, as on the robot
```

Missing keys default to 0 / empty. A `silent` entry (no vx, vy, wz beside it) stands for a teleop
that stops publishing without sending zero: the scenario player publishes nothing until the next
entry, and the gait planner's `cmd_vel_timeout` stops the robot; code that reads the commands
without a middleware (`Scenario.reference_at`) takes it as zero, what the timeout leads to. Unknown
keys, wrong types, negative durations and non-monotonic times are rejected with a `ScenarioError`
naming the file and the key, before anything runs. Numbers follow YAML 1.2 (`1e6` and `1.0e6` are
floats; PyYAML alone reads them as strings, YAML 1.1). A file must be UTF-8 text of at most
`MAX_FILE_BYTES`.
"""

from dataclasses import dataclass, field
import math
from pathlib import Path
import re

import yaml

from ismpc_core.errors import ScenarioError
from ismpc_core.types import VelocityReference

_TOP_KEYS = {'duration', 'description', 'planner', 'commands', 'pushes', 'bridge'}
# the bridge: section, key -> allowed values (the first is the default); the nao_sim_bridge
# parameters of the same names
BRIDGE_OPTIONS = {'startup': ('standing', 'limp'), 'accelerometer': ('sim', 'lola')}
_COMMAND_KEYS = {'t', 'vx', 'vy', 'wz', 'silent'}
_PUSH_KEYS = {'t', 'force', 'duration', 'link'}
MAX_FILE_BYTES = 1 << 20  # [bytes] a scenario is a few hundred; this refuses /dev/zero & co.


class _Yaml12Loader(yaml.SafeLoader):
    """PyYAML's safe loader with YAML 1.2's float syntax (core schema).

    YAML 1.1 (PyYAML) needs a dot and a signed exponent, so `1e6` and `1.0e6` load as strings;
    YAML 1.2 reads both as floats, as every YAML 1.2 parser and JSON do.
    """


_Yaml12Loader.add_implicit_resolver(
    'tag:yaml.org,2002:float',
    re.compile(r'^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?'
               r'|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$'),
    list('-+0123456789.'))


@dataclass(frozen=True)
class Command:
    """A velocity command that holds from time t [s] until the next one (`silent`: no
    command is sent at all, the reference is zero)."""

    t: float
    reference: VelocityReference
    silent: bool = False


@dataclass(frozen=True)
class Push:
    """An external force [N] (odom frame) on a link ('' = torso) from t for duration [s]."""

    t: float
    force: tuple[float, float, float]
    duration: float
    link: str = ''

    @property
    def impulse(self) -> tuple[float, float, float]:
        """Force times duration [N s]."""
        return tuple(f * self.duration for f in self.force)


@dataclass(frozen=True)
class Scenario:
    """A parsed scenario; see the module docstring for the file format."""

    duration: float
    commands: tuple[Command, ...] = ()
    pushes: tuple[Push, ...] = ()
    planner: dict = field(default_factory=dict)
    bridge: dict = field(default_factory=dict)  # the bridge: keys given (`BRIDGE_OPTIONS`)
    description: str = ''
    name: str = ''
    source: str = ''  # the file it came from (error messages name it)

    def command_at(self, t: float) -> Command | None:
        """The command entry in force at time t (None before the first)."""
        current = None
        for command in self.commands:
            if command.t <= t + 1e-12:
                current = command
            else:
                break
        return current

    def reference_at(self, t: float) -> VelocityReference:
        """The command in force at time t (zero before the first, and while silent)."""
        command = self.command_at(t)
        return VelocityReference() if command is None else command.reference

    def silent_at(self, t: float) -> bool:
        """Whether no command is sent at time t (a `silent` entry is in force)."""
        command = self.command_at(t)
        return command is not None and command.silent


def _number(value, where: str, key: str, *, minimum: float | None = None) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f'{where}: key {key!r} must be a number, got {value!r}')
    value = float(value)
    if not math.isfinite(value):
        raise ScenarioError(f'{where}: key {key!r} must be finite, got {value!r}')
    if minimum is not None and value < minimum:
        raise ScenarioError(f'{where}: key {key!r} must be >= {minimum}, got {value!r}')
    return value


def _check_keys(entry, allowed: set[str], where: str) -> None:
    if not isinstance(entry, dict):
        raise ScenarioError(f'{where}: expected a mapping, got {type(entry).__name__}')
    unknown = sorted(set(map(str, entry)) - allowed)
    if unknown:
        raise ScenarioError(
            f'{where}: unknown key(s) {unknown}; allowed: {sorted(allowed)}')


def parse_bridge(bridge, source: str = '<scenario>') -> dict:
    """A scenario's `bridge:` section, checked: {key: value} of the keys given.

    Raises:
        ScenarioError: not a mapping, an unknown key, or a value not in `BRIDGE_OPTIONS`.
    """
    if bridge is None:
        return {}
    where = f'{source}: bridge'
    _check_keys(bridge, set(BRIDGE_OPTIONS), where)
    checked = {}
    for key, value in bridge.items():
        allowed = BRIDGE_OPTIONS[str(key)]
        if value not in allowed:
            raise ScenarioError(f'{where}: key {str(key)!r} must be one of {list(allowed)}, '
                                f'got {value!r}')
        checked[str(key)] = value
    return checked


def parse_scenario(data, source: str = '<scenario>') -> Scenario:
    """Validate a scenario mapping (as loaded from YAML).

    Args:
        data: the mapping.
        source: file name used in error messages.

    Raises:
        ScenarioError: naming the file and the offending key.
    """
    _check_keys(data, _TOP_KEYS, source)
    if 'duration' not in data:
        raise ScenarioError(f"{source}: key 'duration' is required")
    duration = _number(data['duration'], source, 'duration', minimum=0.0)
    if duration <= 0.0:
        raise ScenarioError(f"{source}: key 'duration' must be positive, got {duration}")
    description = data.get('description', '') or ''
    if not isinstance(description, str):
        raise ScenarioError(f"{source}: key 'description' must be a string")
    planner = data.get('planner') or {}
    if not isinstance(planner, dict):
        raise ScenarioError(f"{source}: key 'planner' must be a mapping")

    bridge = parse_bridge(data.get('bridge'), source)

    commands = []
    raw_commands = data.get('commands') or []
    if not isinstance(raw_commands, list):
        raise ScenarioError(f"{source}: key 'commands' must be a list")
    last_t = -math.inf
    for i, entry in enumerate(raw_commands):
        where = f'{source}: commands[{i}]'
        _check_keys(entry, _COMMAND_KEYS, where)
        t = _number(entry.get('t', 0.0), where, 't', minimum=0.0)
        if t <= last_t:
            raise ScenarioError(f"{where}: key 't' must increase, got {t} after {last_t}")
        last_t = t
        silent = entry.get('silent', False)
        if not isinstance(silent, bool):
            raise ScenarioError(f"{where}: key 'silent' must be true or false, got {silent!r}")
        if silent and set(entry) & {'vx', 'vy', 'wz'}:
            raise ScenarioError(f"{where}: a silent entry sends nothing: no 'vx', 'vy' or "
                                "'wz' beside 'silent: true'")
        ref = VelocityReference(*(
            _number(entry.get(k, 0.0), where, k) for k in ('vx', 'vy', 'wz')))
        commands.append(Command(t, ref, silent))

    pushes = []
    raw_pushes = data.get('pushes') or []
    if not isinstance(raw_pushes, list):
        raise ScenarioError(f"{source}: key 'pushes' must be a list")
    last_t = -math.inf
    for i, entry in enumerate(raw_pushes):
        where = f'{source}: pushes[{i}]'
        _check_keys(entry, _PUSH_KEYS, where)
        t = _number(entry.get('t', 0.0), where, 't', minimum=0.0)
        if t < last_t:
            raise ScenarioError(f"{where}: key 't' must not decrease, got {t} after {last_t}")
        last_t = t
        force = entry.get('force', [0.0, 0.0, 0.0])
        if not isinstance(force, list) or len(force) != 3:
            raise ScenarioError(f"{where}: key 'force' must be a list of 3 numbers [N]")
        force = tuple(_number(f, where, 'force') for f in force)
        push_duration = _number(entry.get('duration', 0.0), where, 'duration', minimum=0.0)
        link = entry.get('link', '') or ''
        if not isinstance(link, str):
            raise ScenarioError(f"{where}: key 'link' must be a string")
        pushes.append(Push(t, force, push_duration, link))

    return Scenario(duration=duration, commands=tuple(commands), pushes=tuple(pushes),
                    planner=dict(planner), bridge=bridge, description=description,
                    name=Path(source).stem if source else '', source=source)


def load_scenario(path) -> Scenario:
    """Read and validate a scenario file.

    Raises:
        ScenarioError: unreadable, larger than `MAX_FILE_BYTES`, not UTF-8, bad YAML, or
            invalid content (the message names the file and the key).
    """
    path = Path(path)
    try:
        if path.is_dir():
            raise ScenarioError(f'{path}: is a directory, not a scenario file')
        with path.open('rb') as stream:
            raw = stream.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise ScenarioError(f'{path}: cannot read scenario file: {exc.strerror}') from exc
    if len(raw) > MAX_FILE_BYTES:
        raise ScenarioError(f'{path}: larger than {MAX_FILE_BYTES} bytes: not a scenario file')
    try:
        text = raw.decode('utf-8')
    except UnicodeDecodeError as exc:
        raise ScenarioError(f'{path}: not UTF-8 text (byte {exc.start}): not a scenario '
                            'file') from exc
    try:
        data = yaml.load(text, Loader=_Yaml12Loader)  # noqa: S506 (a SafeLoader subclass)
    except yaml.YAMLError as exc:
        raise ScenarioError(f'{path}: not valid YAML: {exc}') from exc
    except RecursionError as exc:
        raise ScenarioError(f'{path}: YAML nested too deeply') from exc
    return parse_scenario(data if data is not None else {}, str(path))
