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
without a middleware (`Scenario.reference_at`) takes it as zero, what the timeout leads to.
Unknown keys, wrong types, negative durations and non-monotonic times are rejected with a
`ScenarioError` naming the file and the key, before anything runs; so is a key given twice, and
a value of the wrong type where a key may be left out (`planner: 0` is not an empty planner
section). Numbers follow YAML 1.2 (`1e6` and `1.0e6` are floats; PyYAML alone reads them as
strings, YAML 1.1); durations and times are at most `MAX_DURATION`. A file is read by
`ismpc_core.files` (a regular UTF-8 file of at most `MAX_FILE_BYTES`).
"""

from dataclasses import dataclass, field
import math
from pathlib import Path

from ismpc_core.errors import ScenarioError
from ismpc_core.files import MAX_YAML_BYTES, excerpt, finite_float, load_yaml
from ismpc_core.types import VelocityReference

_TOP_KEYS = {'duration', 'description', 'planner', 'commands', 'pushes', 'bridge'}
# the bridge: section, key -> allowed values (the first is the default); the nao_sim_bridge
# parameters of the same names
BRIDGE_OPTIONS = {'startup': ('standing', 'limp'), 'accelerometer': ('sim', 'lola')}
_COMMAND_KEYS = {'t', 'vx', 'vy', 'wz', 'silent'}
_PUSH_KEYS = {'t', 'force', 'duration', 'link'}
MAX_FILE_BYTES = MAX_YAML_BYTES  # [bytes] a scenario is a few hundred
# [s] the longest scenario and the latest time in one (11.6 days simulated): more is a typo
# (and the runtime's nanosecond clock, an int64, ends at 9.2e9 s)
MAX_DURATION = 1e6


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


def _number(value, where: str, key: str, *, minimum: float | None = None,
            maximum: float | None = None) -> float:
    number = finite_float(value)
    if number is None:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ScenarioError(f'{where}: key {key!r} must be a number, got {excerpt(value)}')
        raise ScenarioError(f'{where}: key {key!r} must be a finite number, got '
                            f'{excerpt(value)}')
    if minimum is not None and number < minimum:
        raise ScenarioError(f'{where}: key {key!r} must be >= {minimum}, got {excerpt(value)}')
    if maximum is not None and number > maximum:
        raise ScenarioError(f'{where}: key {key!r} must be <= {maximum:g}, got '
                            f'{excerpt(value)}')
    return number


def _check_keys(entry, allowed: set[str], where: str) -> None:
    if not isinstance(entry, dict):
        raise ScenarioError(f'{where}: expected a mapping, got {type(entry).__name__}')
    unknown = sorted(excerpt(k, 40) for k in entry if not isinstance(k, str) or k not in allowed)
    if unknown:
        more = f' and {len(unknown) - 5} more' if len(unknown) > 5 else ''
        raise ScenarioError(
            f'{where}: unknown key(s) {", ".join(unknown[:5])}{more}; allowed: '
            f'{sorted(allowed)}')


def _entry(data: dict, key: str, kind: type, default, where: str, what: str):
    """`data[key]` when it is a `kind`; `default` when missing or null (YAML `~` or nothing);
    anything else (`planner: 0`, `link: 0`) is refused, never read as empty."""
    value = data.get(key)
    if value is None:
        return default
    if not isinstance(value, kind) or isinstance(value, bool) and kind is not bool:
        raise ScenarioError(f'{where}: key {key!r} must be {what}, got {excerpt(value)}')
    return value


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
    duration = _number(data['duration'], source, 'duration', minimum=0.0,
                       maximum=MAX_DURATION)
    if duration <= 0.0:
        raise ScenarioError(f"{source}: key 'duration' must be positive, got {duration}")
    description = _entry(data, 'description', str, '', source, 'a string')
    planner = _entry(data, 'planner', dict, {}, source, 'a mapping')
    raw_commands = _entry(data, 'commands', list, [], source, 'a list')
    raw_pushes = _entry(data, 'pushes', list, [], source, 'a list')

    bridge = parse_bridge(data.get('bridge'), source)

    commands = []
    last_t = -math.inf
    for i, entry in enumerate(raw_commands):
        where = f'{source}: commands[{i}]'
        _check_keys(entry, _COMMAND_KEYS, where)
        t = _number(entry.get('t', 0.0), where, 't', minimum=0.0, maximum=MAX_DURATION)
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
    last_t = -math.inf
    for i, entry in enumerate(raw_pushes):
        where = f'{source}: pushes[{i}]'
        _check_keys(entry, _PUSH_KEYS, where)
        t = _number(entry.get('t', 0.0), where, 't', minimum=0.0, maximum=MAX_DURATION)
        if t < last_t:
            raise ScenarioError(f"{where}: key 't' must not decrease, got {t} after {last_t}")
        last_t = t
        force = _entry(entry, 'force', list, [0.0, 0.0, 0.0], where, 'a list of 3 numbers [N]')
        if len(force) != 3:
            raise ScenarioError(f"{where}: key 'force' must be a list of 3 numbers [N], got "
                                f'{excerpt(force)}')
        force = tuple(_number(f, where, 'force') for f in force)
        push_duration = _number(entry.get('duration', 0.0), where, 'duration', minimum=0.0,
                                maximum=MAX_DURATION)
        link = _entry(entry, 'link', str, '', where, "a string (a link name, '' the torso)")
        pushes.append(Push(t, force, push_duration, link))

    return Scenario(duration=duration, commands=tuple(commands), pushes=tuple(pushes),
                    planner=dict(planner), bridge=bridge, description=description,
                    name=Path(source).stem if source else '', source=source)


def load_scenario_data(path) -> dict:
    """A scenario file's mapping, read and checked as `load_scenario` reads it (what a sweep
    varies).

    Raises:
        ScenarioError: as `load_scenario`.
    """
    path = Path(path)
    data = load_yaml(path, limit=MAX_FILE_BYTES, what='scenario file', error=ScenarioError)
    data = data if data is not None else {}
    parse_scenario(data, str(path))
    return data


def load_scenario(path) -> Scenario:
    """Read and validate a scenario file (`ismpc_core.files.load_yaml`: a regular file of at
    most `MAX_FILE_BYTES`, UTF-8, one YAML document, no key twice, no alias bomb).

    Raises:
        ScenarioError: unreadable, not a regular file (a FIFO, /dev/zero), too large, not
            UTF-8, bad YAML, or invalid content (the message names the file and the key).
    """
    path = Path(path)
    data = load_yaml(path, limit=MAX_FILE_BYTES, what='scenario file', error=ScenarioError)
    return parse_scenario(data if data is not None else {}, str(path))
