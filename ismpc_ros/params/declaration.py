"""ROS parameters declared from one schema per node, checked at startup and on every live set.

A schema is a frozen dataclass whose fields are made with `parameter(...)`::

    @dataclass(frozen=True)
    class PlantParameters:
        mass: float = parameter(5.3, 'robot mass [kg]', minimum=0.1, maximum=100.0)
        frame_id: str = parameter('odom', 'frame of the published state', read_only=True)

`declare_parameters(node, PlantParameters)` declares every field on the node (rclpy's or the
runtime's) with a ParameterDescriptor (description, floating_point_range / integer_range,
read_only), reads the values back (launch-file or YAML overrides included) and returns a schema
instance; anything out of range is a `ParameterError` naming the node, the parameter and the
allowed range, before the node does any work. `watch_parameters` vets live changes
(`ros2 param set`) the same way and hands the node a new, valid instance.
"""

from collections.abc import Callable
import dataclasses
import math

from ismpc_core.errors import IsmpcError
from ismpc_ros.wire import msgs

_METADATA_KEY = 'ismpc_parameter'


class ParameterError(IsmpcError, ValueError):
    """A parameter value is out of range, of the wrong type, or inconsistent."""


@dataclasses.dataclass(frozen=True)
class ParameterSpec:
    """How one schema field appears as a ROS parameter.

    Attributes:
        description: shown by `ros2 param describe` (units in brackets).
        minimum: smallest allowed value (numbers only; None = unbounded).
        maximum: largest allowed value (numbers only; None = unbounded).
        read_only: cannot be changed after startup.
        choices: allowed values (strings only; empty = any).
    """

    description: str
    minimum: float | None = None
    maximum: float | None = None
    read_only: bool = False
    choices: tuple[str, ...] = ()


def parameter(default, description: str, *, minimum: float | None = None,
              maximum: float | None = None, read_only: bool = False,
              choices: tuple[str, ...] = ()):
    """A schema field: its default, and how it is declared (see `ParameterSpec`)."""
    spec = ParameterSpec(description, minimum, maximum, read_only, tuple(choices))
    if isinstance(default, list):
        default = tuple(default)
    return dataclasses.field(default=default, metadata={_METADATA_KEY: spec})


def spec_of(field: dataclasses.Field) -> ParameterSpec:
    """The ParameterSpec of a schema field (an empty one for plain fields)."""
    return field.metadata.get(_METADATA_KEY) or ParameterSpec('')


def check_value(name: str, value, default, spec: ParameterSpec) -> str:
    """Why `value` is not acceptable for a field (empty string when it is)."""
    if isinstance(default, bool):
        if not isinstance(value, bool):
            return f'{name} must be a bool, got {value!r}'
        return ''
    if isinstance(default, (int, float)):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return f'{name} must be a number, got {value!r}'
        if isinstance(default, int) and not isinstance(value, int):
            return f'{name} must be an integer, got {value!r}'
        if not math.isfinite(value):
            return f'{name} must be finite, got {value!r}'
        if spec.minimum is not None and value < spec.minimum:
            return f'{name} = {value!r} is below its minimum {spec.minimum} ({spec.description})'
        if spec.maximum is not None and value > spec.maximum:
            return f'{name} = {value!r} is above its maximum {spec.maximum} ({spec.description})'
        return ''
    if isinstance(default, str):
        if not isinstance(value, str):
            return f'{name} must be a string, got {value!r}'
        if spec.choices and value not in spec.choices:
            return f'{name} = {value!r} is not one of {list(spec.choices)}'
    return ''


def _interface_class(node, name: str) -> type:
    """A class for the node's own parameter API: the rosidl one behind the `cdr` transport
    (`ismpc_ros.ros.adapter.FastTransportNode.interface_class`), else the backend's."""
    return getattr(node, 'interface_class', msgs.get)(name)


def descriptor_for(name: str, default, spec: ParameterSpec, node=None):
    """The rcl_interfaces/msg/ParameterDescriptor declared for a field."""
    def cls(type_name):
        return _interface_class(node, type_name)
    descriptor = cls('rcl_interfaces/msg/ParameterDescriptor')()
    descriptor.name = name
    description = spec.description
    if spec.choices:
        description += f' (one of: {", ".join(spec.choices)})'
    descriptor.description = description
    descriptor.read_only = bool(spec.read_only)
    bounded = spec.minimum is not None or spec.maximum is not None
    if bounded and isinstance(default, float):
        bounds = cls('rcl_interfaces/msg/FloatingPointRange')()
        bounds.from_value = float(-math.inf if spec.minimum is None else spec.minimum)
        bounds.to_value = float(math.inf if spec.maximum is None else spec.maximum)
        bounds.step = 0.0
        descriptor.floating_point_range = [bounds]
    elif bounded and isinstance(default, int) and not isinstance(default, bool):
        bounds = cls('rcl_interfaces/msg/IntegerRange')()
        bounds.from_value = int(-2 ** 63 if spec.minimum is None else math.ceil(spec.minimum))
        bounds.to_value = int(2 ** 63 - 1 if spec.maximum is None else math.floor(spec.maximum))
        bounds.step = 0
        descriptor.integer_range = [bounds]
    return descriptor


def _ros_value(value):
    return list(value) if isinstance(value, tuple) else value


def _schema_value(value, default):
    if isinstance(default, tuple) and isinstance(value, list):
        return tuple(value)
    if isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return value


def validate(schema: type, values: dict, where: str = ''):
    """A schema instance from `{field: value}`, every field checked.

    Raises:
        ParameterError: a value is of the wrong type or out of range, or the schema's own
            `__post_init__` rejects the combination (message names the parameter).
    """
    prefix = f'{where}: ' if where else ''
    for field in dataclasses.fields(schema):
        if field.name in values:
            problem = check_value(field.name, values[field.name], field.default, spec_of(field))
            if problem:
                raise ParameterError(prefix + problem)
    try:
        return schema(**values)
    except (ValueError, TypeError) as exc:
        raise ParameterError(f'{prefix}{exc}') from exc


def declare_parameters(node, schema: type, prefix: str = ''):
    """Declare every field of `schema` on `node` and return the validated values.

    Args:
        node: an rclpy Node or a runtime Node.
        schema: a frozen dataclass made of `parameter(...)` fields.
        prefix: parameter name prefix, e.g. 'planner.' (fields become 'planner.<field>').

    Returns:
        An instance of `schema` holding the node's parameter values.

    Raises:
        ParameterError: a value (default or override) is unacceptable; the message names the
            node, the parameter and the allowed values.
    """
    where = node.get_fully_qualified_name()
    values = {}
    for field in dataclasses.fields(schema):
        name = prefix + field.name
        spec = spec_of(field)
        try:
            declared = node.declare_parameter(name, _ros_value(field.default),
                                              descriptor_for(name, field.default, spec,
                                                             node))
        except Exception as exc:  # rclpy's and the runtime's exception types differ
            raise ParameterError(f'{where}: cannot declare parameter {name!r}: {exc}') from exc
        values[field.name] = _schema_value(declared.value, field.default)
    return validate(schema, values, where)


def watch_parameters(node, schema: type, current: Callable[[], object],
                     apply: Callable[[object], None], prefix: str = '') -> Callable:
    """Vet live changes of the schema's parameters; `apply(new_instance)` when accepted.

    Args:
        node: the node the parameters were declared on.
        schema: the schema passed to `declare_parameters`.
        current: returns the node's current schema instance.
        apply: called with the new instance after an accepted change.
        prefix: the prefix passed to `declare_parameters`.

    Returns:
        The on-set-parameters callback that was registered.
    """
    names = {prefix + f.name: f.name for f in dataclasses.fields(schema)}
    result_cls = _interface_class(node, 'rcl_interfaces/msg/SetParametersResult')

    def on_set(parameters):
        changes = {names[p.name]: p.value for p in parameters if p.name in names}
        if not changes:
            return result_cls(successful=True, reason='')
        defaults = {f.name: f.default for f in dataclasses.fields(schema)}
        merged = dataclasses.asdict(current())
        merged.update({k: _schema_value(v, defaults[k]) for k, v in changes.items()})
        try:
            updated = validate(schema, merged, node.get_fully_qualified_name())
        except ParameterError as exc:
            node.get_logger().warning(f'rejected parameter change: {exc}')
            return result_cls(successful=False, reason=str(exc))
        apply(updated)
        return result_cls(successful=True, reason='')

    node.add_on_set_parameters_callback(on_set)
    return on_set


def schema_defaults(schema: type) -> dict:
    """`{field: default}` of a schema (what a node uses when nothing is overridden)."""
    return {f.name: f.default for f in dataclasses.fields(schema)}


def _field_default(field: dataclasses.Field):
    if field.default is not dataclasses.MISSING:
        return field.default
    if field.default_factory is not dataclasses.MISSING:
        return field.default_factory()
    return dataclasses.MISSING


def _is_parameter_value(value) -> bool:
    if isinstance(value, (bool, int, float, str)):
        return True
    return (isinstance(value, (tuple, list)) and len(value) > 0 and
            all(isinstance(v, float) for v in value))


def config_parameter_fields(config_cls: type) -> list[tuple[str, object, ParameterSpec]]:
    """(field, default, spec) of a core config dataclass's fields that map to ROS parameters.

    Scalars (bool, int, float, str) and non-empty tuples of floats; the spec comes from the
    field's `ismpc_parameter` metadata, or the `description`/`minimum`/`maximum` metadata keys.
    """
    result = []
    for field in dataclasses.fields(config_cls):
        default = _field_default(field)
        if default is dataclasses.MISSING or not _is_parameter_value(default):
            continue
        spec = field.metadata.get(_METADATA_KEY) or ParameterSpec(
            field.metadata.get('description', f'{config_cls.__name__}.{field.name}'),
            field.metadata.get('minimum'), field.metadata.get('maximum'))
        result.append((field.name, default, spec))
    return result


def declare_config_parameters(node, config_cls: type, prefix: str, read_only: bool = True):
    """Declare a core config's fields as `<prefix><field>` parameters; return the config.

    The core config validates itself (`config_cls.from_dict`, or the constructor), so a bad
    value is reported with the core's message, prefixed by the node and parameter name.

    Raises:
        ParameterError: a value is rejected by ROS or by the config's validation.
    """
    where = node.get_fully_qualified_name()
    values = {}
    for name, default, spec in config_parameter_fields(config_cls):
        spec = dataclasses.replace(spec, read_only=read_only or spec.read_only)
        full = prefix + name
        try:
            declared = node.declare_parameter(full, _ros_value(default),
                                              descriptor_for(full, default, spec, node))
        except Exception as exc:  # rclpy's and the runtime's exception types differ
            raise ParameterError(f'{where}: cannot declare parameter {full!r}: {exc}') from exc
        value = _schema_value(declared.value, default)
        problem = check_value(full, value, default, spec)
        if problem:
            raise ParameterError(f'{where}: {problem}')
        values[name] = value
    build = getattr(config_cls, 'from_dict', None) or (lambda d: config_cls(**d))
    try:
        return build(values)
    except (ValueError, TypeError) as exc:
        raise ParameterError(f'{where}: parameter {prefix}{exc}') from exc
