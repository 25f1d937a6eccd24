"""Message classes that behave the same under rclpy and under the standalone runtime.

Node code gets its classes here and uses them as with rclpy::

    Twist = msgs.get('geometry_msgs/msg/Twist')
    twist = Twist()
    twist.linear.x = 0.1

Two backends, one per process at a time (`backend()`):

- `rclpy`: `get` returns the rosidl-generated class. A node process under ROS selects it
  (`ismpc_ros.ros.adapter`); `auto` picks it only when rclpy *and* the suite's own messages
  (`ismpc.msg`, from a sourced workspace or `ismpc ros-build`, see `wire.ros_env`) import.
- `rosbags`: otherwise, and always for the standalone runtime unless `ISMPC_MSG_BACKEND` says
  otherwise (`prefer_backend`), so that `ismpc walk` is the same with or without rclpy
  installed.

On the rosbags backend `get` returns a class built from rosbags' typestore (`typestore()`): a
subclass of rosbags' dataclass (so rosbags serialises it) that is default-constructible and checks
assignments the way rosidl's Python classes do (a float field takes a `float`, not an `int`), so
code that works here does not raise AssertionError under rclpy. Hot loops build messages with
`constructor(name)(*fields)` instead, unchecked on this backend except under
`ISMPC_MSG_CHECKS=strict`, which the test suite sets.
"""

import functools
import importlib
import os

import numpy as np
from rosbags.typesys.store import Typestore

from ismpc_core.errors import IsmpcError
from ismpc_ros.wire import fast_cdr
from ismpc_ros.wire.typestore import build_typestore

BACKEND_ENV = 'ISMPC_MSG_BACKEND'  # 'auto' (default), 'rclpy' or 'rosbags'

_NODETYPE_BASE, _NODETYPE_NAME, _NODETYPE_ARRAY, _NODETYPE_SEQUENCE = 1, 2, 3, 4
_DTYPES = {
    'bool': np.bool_, 'byte': np.uint8, 'char': np.uint8, 'octet': np.uint8,
    'int8': np.int8, 'uint8': np.uint8, 'int16': np.int16, 'uint16': np.uint16,
    'int32': np.int32, 'uint32': np.uint32, 'int64': np.int64, 'uint64': np.uint64,
    'float32': np.float32, 'float64': np.float64,
}
_INT_RANGES = {name: (int(np.iinfo(dt).min), int(np.iinfo(dt).max))
               for name, dt in _DTYPES.items() if name not in ('bool', 'float32', 'float64')}


class MessageTypeError(IsmpcError, TypeError):
    """Unknown message type, or a field assigned a value of the wrong type."""


def normalize_type_name(name: str) -> str:
    """'geometry_msgs/Twist' or 'geometry_msgs/msg/Twist' -> 'geometry_msgs/msg/Twist'.

    Raises:
        MessageTypeError: not of the form package/[msg/]Name.
    """
    parts = name.strip('/').split('/')
    if len(parts) == 2:
        parts = [parts[0], 'msg', parts[1]]
    if len(parts) != 3 or not all(parts):
        raise MessageTypeError(f'not a message type name: {name!r} (use package/msg/Name)')
    return '/'.join(parts)


_selected: str | None = None  # the backend in use, once decided


def _auto_backend() -> str:
    try:
        importlib.import_module('rclpy')
    except ImportError:
        return 'rosbags'
    from ismpc_ros.wire import ros_env
    return 'rclpy' if ros_env.activate() else 'rosbags'


def packs_cdr() -> bool:
    """Whether a node should publish CDR bytes it packs itself (`fast_cdr.Codecs.packer`):
    on the rosbags backend (the standalone runtime, rclpy's 'cdr' transport) of a host the
    packers work on; under rclpy's own classes nodes publish message objects."""
    return fast_cdr.SUPPORTED and backend() == 'rosbags'


def backend() -> str:
    """'rclpy' (rosidl classes) or 'rosbags' (typestore classes), decided once per process
    (`$ISMPC_MSG_BACKEND`: auto, the default, rclpy or rosbags) unless `select_backend`
    changes it."""
    global _selected
    if _selected is None:
        choice = os.environ.get(BACKEND_ENV, 'auto')
        if choice not in ('auto', 'rclpy', 'rosbags'):
            raise MessageTypeError(f'{BACKEND_ENV} must be auto, rclpy or rosbags, got '
                                   f'{choice!r}')
        _selected = _auto_backend() if choice == 'auto' else choice
    return _selected


def select_backend(name: str) -> str:
    """Use `name` ('rclpy' or 'rosbags') from now on in this process; returns the previous one.

    Classes obtained before stay what they are: a process selects its backend before it builds
    nodes (a node process under ROS: rclpy; the standalone runtime: `prefer_backend`).

    Raises:
        MessageTypeError: unknown name, or 'rclpy' without the suite's messages importable.
    """
    global _selected
    if name not in ('rclpy', 'rosbags'):
        raise MessageTypeError(f'unknown message backend {name!r}; use rclpy or rosbags')
    previous = _selected
    if name == 'rclpy' and previous != 'rclpy':
        from ismpc_ros.wire import ros_env
        if not ros_env.activate():
            raise MessageTypeError(
                "the suite's ROS messages (ismpc.msg) cannot be imported: source a workspace "
                "where the ismpc package is built, or run `ismpc ros-build` (pip install -e "
                "'.[ros]' first)")
    if name != previous:
        _CLASSES.clear()
        _SERVICES.clear()
        for cached in (_rclpy_class, constructor, serializer, deserializer):
            cached.cache_clear()
    _selected = name
    return previous or name


def inherit_backend(name: str) -> str:
    """`select_backend(name)` unless this process has decided its backend already: for code
    that a parent process hands to a helper process (the bridge's physics process makes the
    parent's messages with the parent's backend)."""
    if _selected is None:
        select_backend(name)
    return backend()


def prefer_backend(name: str) -> str:
    """`select_backend(name)` unless `$ISMPC_MSG_BACKEND` names a backend explicitly."""
    if os.environ.get(BACKEND_ENV, 'auto') != 'auto':
        return backend()
    select_backend(name)
    return name


def get(name: str) -> type:
    """The message class for a type name, e.g. `get('ismpc/msg/CoMState')`.

    Raises:
        MessageTypeError: the type is unknown to the active backend.
    """
    cls = _CLASSES.get(name)
    if cls is not None:
        return cls
    full = normalize_type_name(name)
    if backend() == 'rclpy':
        cls = _rclpy_class(full)
    else:
        store = typestore()
        if full not in store.types:
            raise MessageTypeError(f'unknown message type {full!r}')
        cls = store.types[full]
    _CLASSES[name] = cls
    return cls


_CLASSES: dict[str, type] = {}  # cache of get(): it runs in every message conversion


_SERVICES: dict[str, type] = {}  # cache of service()


def _service_name(name: str) -> str:
    parts = name.strip('/').split('/')
    if len(parts) == 2:
        parts = [parts[0], 'srv', parts[1]]
    if len(parts) != 3 or parts[1] != 'srv' or not all(parts):
        raise MessageTypeError(f'not a service type name: {name!r} (use package/srv/Name)')
    return '/'.join(parts)


def service(name: str) -> type:
    """The service type of 'pkg/srv/Name' (e.g. 'std_srvs/srv/Trigger') for `create_service`
    and `create_client`: on the rclpy backend rosidl's class, on the rosbags backend a class
    with the same `Request` and `Response` attributes (typestore messages
    'pkg/srv/Name_Request' and '_Response', `ismpc_ros.wire.typestore.SERVICES`).

    Raises:
        MessageTypeError: unknown to the active backend.
    """
    cls = _SERVICES.get(name)
    if cls is not None:
        return cls
    full = _service_name(name)
    if backend() == 'rclpy':
        cls = rclpy_service_class(full)
    else:
        store = typestore()
        if f'{full}_Request' not in store.types:
            raise MessageTypeError(f'unknown service type {full!r}')
        package, _, short = full.split('/')
        cls = type(short, (), {'Request': get(f'{full}_Request'),
                               'Response': get(f'{full}_Response'), '__srvtype__': full,
                               '__module__': __name__,
                               '__qualname__': f'{package}.srv.{short}',
                               '__doc__': f'The service type {full} (rosbags backend).'})
    _SERVICES[name] = cls
    return cls


def service_type_name(srv_type: type) -> str:
    """'pkg/srv/Name' of a service type of either backend."""
    name = getattr(srv_type, '__srvtype__', None)
    if name:
        return name
    module = srv_type.__module__.split('.')  # rosidl: pkg.srv._name
    if len(module) >= 2 and module[1] == 'srv':
        return f'{module[0]}/srv/{srv_type.__name__}'
    raise MessageTypeError(f'{srv_type!r} is not a service type')


@functools.cache
def rclpy_service_class(name: str) -> type:
    """rosidl's class of a service type, whichever backend is selected (rclpy's services and
    clients under the `cdr` transport).

    Raises:
        MessageTypeError: the type's package is not built (or not importable).
    """
    package, _, short = _service_name(name).split('/')
    try:
        return getattr(importlib.import_module(f'{package}.srv'), short)
    except (ImportError, AttributeError) as exc:
        raise MessageTypeError(f'unknown service type {name!r} (is its package built and '
                               f'sourced?): {exc}') from exc


def type_name(msg_or_class) -> str:
    """'pkg/msg/Name' of a message instance or class of either backend."""
    cls = msg_or_class if isinstance(msg_or_class, type) else type(msg_or_class)
    name = getattr(cls, '__msgtype__', None)
    if name:
        return name
    module = cls.__module__.split('.')  # rosidl: pkg.msg._name
    if len(module) >= 2 and module[1] == 'msg':
        return f'{module[0]}/msg/{cls.__name__}'
    raise MessageTypeError(f'{cls!r} is not a message class')


def rclpy_class(name: str) -> type:
    """The rosidl-generated class of a type, whichever backend is selected (the type support
    of rclpy's publishers and subscriptions, the classes of its APIs).

    Raises:
        MessageTypeError: the type's package is not built (or not importable).
    """
    return _rclpy_class(normalize_type_name(name))


@functools.cache
def _rclpy_class(full: str) -> type:
    package, _, name = full.split('/')
    try:
        return getattr(importlib.import_module(f'{package}.msg'), name)
    except (ImportError, AttributeError) as exc:
        raise MessageTypeError(f'unknown message type {full!r} (is its package built and '
                               f'sourced?): {exc}') from exc


@functools.cache
def typestore() -> Typestore:
    """rosbags typestore of the runtime, with every class replaced by its facade (`get`).

    Built once per process; deserialising with it yields facade instances too.
    """
    store = build_typestore()
    builder = _FacadeBuilder(store)
    for name in list(store.fielddefs):
        builder.build(name)
    store.types.update(builder.classes)
    return store


class _FacadeBuilder:
    """Builds default-constructible, assignment-checking subclasses of rosbags' dataclasses."""

    def __init__(self, store: Typestore):
        self.store = store
        self.classes: dict[str, type] = {}

    def build(self, name: str) -> type:
        if name in self.classes:
            return self.classes[name]
        base = self.store.types[name]
        fields = self.store.fielddefs[name][1]
        # Resolve nested types first, so the default factories capture facade classes.
        for _, desc in fields:
            for ref in _referenced_types(desc):
                self.build(ref)
        factories = {fname: self._factory(desc) for fname, desc in fields}
        checkers = {fname: self._checker(name, fname, desc) for fname, desc in fields}
        order = tuple(factories)
        cls = type(base.__name__.split('__')[-1], (base,), {
            '__init__': _make_init(name, order, factories, checkers),
            '__setattr__': _make_setattr(name, checkers),
            '__module__': __name__,
            '__qualname__': name.replace('/', '.'),
            '_ismpc_fields': order,
        })
        cls._ismpc_build = _make_builder(cls, order)
        self.classes[name] = cls
        return cls

    def _factory(self, desc):
        kind, detail = desc
        if kind == _NODETYPE_BASE:
            return _base_default(detail[0])  # a type: calling it gives the default value
        if kind == _NODETYPE_NAME:
            return self.classes[detail]
        sub, size = detail
        if sub[0] == _NODETYPE_BASE and sub[1][0] != 'string':
            dtype = _DTYPES[sub[1][0]]
            length = size if kind == _NODETYPE_ARRAY else 0
            return lambda: np.zeros(length, dtype=dtype)
        if kind == _NODETYPE_ARRAY:
            element = self._factory(sub)
            return lambda: [element() for _ in range(size)]
        return list

    def _checker(self, msgtype, fname, desc):
        kind, detail = desc
        where = f'{msgtype}.{fname}'
        if kind == _NODETYPE_BASE:
            return _base_checker(where, detail[0])
        if kind == _NODETYPE_NAME:
            return _nested_checker(where, detail)
        sub, size = detail
        fixed = size if kind == _NODETYPE_ARRAY else None
        bound = size if kind == _NODETYPE_SEQUENCE and size else None
        if sub[0] == _NODETYPE_BASE and sub[1][0] != 'string':
            return _array_checker(where, _DTYPES[sub[1][0]], fixed, bound)
        element = (_base_checker(where, 'string') if sub[0] == _NODETYPE_BASE
                   else _nested_checker(where, sub[1]))
        return _list_checker(where, element, fixed, bound)


def _referenced_types(desc):
    kind, detail = desc
    if kind == _NODETYPE_NAME:
        return [detail]
    if kind in (_NODETYPE_ARRAY, _NODETYPE_SEQUENCE):
        return _referenced_types(detail[0])
    return []


def _base_default(typ: str):
    if typ == 'string':
        return str
    if typ == 'bool':
        return bool
    if typ.startswith('float'):
        return float
    return int


def _base_checker(where: str, typ: str):
    if typ == 'string':
        def check(value):
            if not isinstance(value, str):
                raise MessageTypeError(f'{where} must be a str, got {value!r}')
            return value
    elif typ == 'bool':
        def check(value):
            if not isinstance(value, bool):
                raise MessageTypeError(f'{where} must be a bool, got {value!r}')
            return value
    elif typ.startswith('float'):
        def check(value):
            # rosidl classes accept only float (np.float64 is one), never int.
            if not isinstance(value, float):
                raise MessageTypeError(f'{where} must be a float, got {value!r}')
            return value
    else:
        low, high = _INT_RANGES[typ]

        def check(value):
            if not isinstance(value, (int, np.integer)) or not low <= value <= high:
                raise MessageTypeError(f'{where} must be an int in [{low}, {high}] ({typ}), '
                                       f'got {value!r}')
            return int(value)
    return check


def _nested_checker(where: str, msgtype: str):
    def check(value):
        if getattr(value, '__msgtype__', None) != msgtype:
            raise MessageTypeError(f'{where} must be a {msgtype}, got {type(value).__name__}')
        return value
    return check


def _array_checker(where: str, dtype, fixed: int | None, bound: int | None):
    def check(value):
        try:
            array = np.asarray(value, dtype=dtype)
        except (TypeError, ValueError) as exc:
            raise MessageTypeError(f'{where}: {exc}') from exc
        if array.ndim != 1:
            raise MessageTypeError(f'{where} must be one-dimensional, got shape {array.shape}')
        if fixed is not None and array.shape[0] != fixed:
            raise MessageTypeError(f'{where} must have {fixed} elements, got {array.shape[0]}')
        if bound is not None and array.shape[0] > bound:
            raise MessageTypeError(f'{where} takes at most {bound} elements')
        return array
    return check


def _list_checker(where: str, element, fixed: int | None, bound: int | None):
    def check(value):
        items = [element(item) for item in value]
        if fixed is not None and len(items) != fixed:
            raise MessageTypeError(f'{where} must have {fixed} elements, got {len(items)}')
        if bound is not None and len(items) > bound:
            raise MessageTypeError(f'{where} takes at most {bound} elements')
        return items
    return check


def _make_init(msgtype: str, order, factories, checkers):
    def slow_init(self, args, kwargs):
        if len(args) > len(order):
            raise MessageTypeError(f'{msgtype} takes at most {len(order)} positional fields')
        unknown = set(kwargs) - set(factories)
        if unknown:
            raise MessageTypeError(f'{msgtype} has no field(s) {sorted(unknown)}; fields: '
                                   f'{list(order)}')
        # Positional values come from rosbags' deserialiser (trusted); keywords are checked
        # like assignments, as rosidl's constructors do.
        for fname, value in zip(order, args):
            object.__setattr__(self, fname, value)
        for fname in order[len(args):]:
            if fname in kwargs:
                object.__setattr__(self, fname, checkers[fname](kwargs[fname]))
            else:
                object.__setattr__(self, fname, factories[fname]())

    # The no-argument case runs for every nested default, and the all-positional case for
    # every deserialised message and `constructor`: generate straight-line code for both.
    namespace = {'_set': object.__setattr__, '_slow': slow_init}
    lines = ['def init(self, *args, **kwargs):']
    if order:
        lines += [f'    if len(args) == {len(order)} and not kwargs:',
                  f'        ({", ".join(f"_v{i}" for i in range(len(order)))},) = args']
        lines += [f'        _set(self, {fname!r}, _v{i})' for i, fname in enumerate(order)]
        lines.append('        return')
    lines += ['    if args or kwargs:', '        return _slow(self, args, kwargs)']
    for fname in order:
        factory = factories[fname]
        if factory in (int, float, str, bool):
            lines.append(f'    _set(self, {fname!r}, {factory()!r})')
        else:
            namespace[f'_f_{fname}'] = factory
            lines.append(f'    _set(self, {fname!r}, _f_{fname}())')
    if not order:
        lines.append('    pass')
    exec('\n'.join(lines), namespace)  # noqa: S102 (field names come from parsed .msg files)
    return namespace['init']


CHECKS_ENV = 'ISMPC_MSG_CHECKS'  # 'strict': `constructor` checks every field (the tests set it)


@functools.cache
def constructor(name: str):
    """A fast builder of `name` messages from all their fields, positionally, in .msg order.

    For hot loops (one nav_msgs/Path pose after another): on the rosbags backend it is the
    trusted positional path of the deserialiser, without the per-assignment checks, so callers
    must pass values of the field types (`float(...)`, `int(...)`, nested messages of the right
    class); on the rclpy backend it passes them as keywords, which rosidl checks. With
    `ISMPC_MSG_CHECKS=strict` (set by the test suite) the rosbags backend checks them as
    rosidl would, so a conversion that passes the tests cannot fail under rclpy.

    Raises:
        MessageTypeError: the type is unknown to the active backend.
    """
    cls = get(name)
    if backend() == 'rclpy':
        fields = tuple(cls.get_fields_and_field_types())
    elif os.environ.get(CHECKS_ENV) == 'strict':
        fields = cls._ismpc_fields
    else:
        return cls._ismpc_build

    def build(*values):
        if len(values) != len(fields):
            raise MessageTypeError(f'{name} has {len(fields)} fields {list(fields)}, got '
                                   f'{len(values)} values')
        return cls(**dict(zip(fields, values)))
    return build


def float64_sequence(values):
    """`values` (flattened) as a `float64[]` field takes them from `constructor` on the active
    backend: a new float64 array on the rosbags backend (what its checked setter makes and its
    writer reads), a list of floats on the rclpy backend (what rosidl's setters take). The
    same floats either way."""
    array = np.array(values, dtype=np.float64).reshape(-1)
    return array.tolist() if backend() == 'rclpy' else array


def _make_builder(cls: type, order):
    """`build(*fields)`: a new `cls` with its attributes stored directly (no __init__)."""
    arguments = ', '.join(f'_v{i}' for i in range(len(order)))
    lines = [f'def build({arguments}):', '    obj = _new(_cls)', '    d = obj.__dict__']
    lines += [f'    d[{fname!r}] = _v{i}' for i, fname in enumerate(order)]
    lines.append('    return obj')
    namespace = {'_new': object.__new__, '_cls': cls}
    exec('\n'.join(lines), namespace)  # noqa: S102 (field names come from parsed .msg files)
    return namespace['build']


def _make_setattr(msgtype: str, checkers):
    def setattr_checked(self, fname, value):
        checker = checkers.get(fname)
        if checker is None:
            raise MessageTypeError(f'{msgtype} has no field {fname!r}')
        object.__setattr__(self, fname, checker(value))
    return setattr_checked


@functools.cache
def codecs() -> fast_cdr.Codecs:
    """The struct-based CDR writers and readers of the rosbags backend (`wire.fast_cdr`)."""
    return fast_cdr.Codecs(typestore())


def serialize(msg) -> bytes | memoryview:
    """CDR bytes of a message of either backend (what DDS and rosbag2 carry).

    Facade messages are written by `fast_cdr`'s writer of their type, one `struct` pack per
    message; the bytes are always `typestore().serialize_cdr(msg, type)`'s (tested for every
    type). A message that writer cannot take (a field of the wrong type, an array of the wrong
    length, ...) goes through rosbags, which then serialises it or raises its own error.
    """
    name = getattr(type(msg), '__msgtype__', None)
    if not name:
        from rclpy.serialization import serialize_message  # rosidl class: only under ROS
        return serialize_message(msg)
    write = codecs().writer(name)
    if write is not None:
        try:
            return write(msg)
        except Exception:  # noqa: BLE001 (rosbags below reports what is wrong, if anything)
            pass
    return typestore().serialize_cdr(msg, name)


def packer(name: str, lengths: tuple = ()):
    """`fast_cdr.Codecs.packer` of the rosbags typestore: the `struct.Struct` that packs a
    `name` message's CDR from its flat field values (`lengths`: its strings' and sequences'),
    for nodes that publish bytes they pack themselves (`packs_cdr`).

    Raises:
        FastPathError: the host is big-endian, or the type is unknown.
    """
    return codecs().packer(name, lengths)


@functools.cache
def serializer(name: str):
    """`serialize` for messages of one type: `write(msg) -> bytes` (the runtime keeps one per
    topic, skipping the per-message look-ups of `serialize`)."""
    full = normalize_type_name(name)
    write = codecs().writer(full) if backend() == 'rosbags' else None
    if write is None:
        return serialize
    store = typestore()

    def serialize_one(msg) -> bytes | memoryview:
        try:
            return write(msg)
        except Exception:  # noqa: BLE001 (rosbags below reports what is wrong, if anything)
            return store.serialize_cdr(msg, full)
    return serialize_one


@functools.cache
def deserializer(cls: type):
    """`deserialize` into one class: `read(data) -> msg` (the runtime keeps one per
    subscription)."""
    name = getattr(cls, '__msgtype__', None)
    read = codecs().reader(name) if name and hasattr(cls, '_ismpc_build') else None
    if read is None:
        return functools.partial(_deserialize_into, cls)
    store = typestore()

    def deserialize_one(data):
        try:
            return read(data)
        except Exception:  # noqa: BLE001 (rosbags below reports what is wrong, if anything)
            return store.deserialize_cdr(data, name)
    return deserialize_one


def _deserialize_into(cls: type, data):
    return deserialize(data, cls)


def deserialize(data: bytes | memoryview, cls: type):
    """A message of class `cls` (either backend) from CDR bytes.

    On the rosbags backend `fast_cdr`'s reader of the type builds the message (the same
    facade objects as `typestore().deserialize_cdr`, tested for every type); data it does not
    take (big-endian, malformed) goes through rosbags, which reads it or raises its own error.
    """
    name = getattr(cls, '__msgtype__', None)
    if name:
        read = codecs().reader(name)
        if read is not None:
            try:
                return read(data)
            except Exception:  # noqa: BLE001 (rosbags below reports what is wrong, if anything)
                pass
        return typestore().deserialize_cdr(data, name)
    from rclpy.serialization import deserialize_message
    return deserialize_message(bytes(data), cls)
