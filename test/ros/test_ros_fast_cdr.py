"""The struct-based CDR writers and readers (ismpc_ros.wire.fast_cdr) against rosbags' serde."""

import numpy as np
import pytest
from rosbags.serde import SerdeError

from ismpc_ros.wire import conversions, fast_cdr, msgs

BASE, NAME, ARRAY, SEQUENCE = 1, 2, 3, 4
# Empty, ASCII, multi-byte UTF-8 and every length modulo 8 (the alignment after a string).
TEXTS = ['', 'a', 'od', 'odo', 'odom', 'base_', 'é', 'Füße/左足', '🦶 step', 'x' * 13,
         'sole_frame']
# Values rosbags packs: its struct code for byte is signed ('b').
INT_RANGES = {'byte': (0, 127), 'char': (0, 255), 'int8': (-128, 127), 'uint8': (0, 255),
              'int16': (-2**15, 2**15 - 1), 'uint16': (0, 2**16 - 1),
              'int32': (-2**31, 2**31 - 1), 'uint32': (0, 2**32 - 1),
              'int64': (-2**63, 2**63 - 1), 'uint64': (0, 2**64 - 1)}
SUITE_TYPES = ['ismpc/msg/CoMState', 'geometry_msgs/msg/PointStamped', 'geometry_msgs/msg/Twist',
               'ismpc/msg/MpcStatus', 'ismpc/msg/FootstepPlan', 'ismpc/msg/Footstep',
               'ismpc/msg/Push', 'nav_msgs/msg/Path', 'rosgraph_msgs/msg/Clock',
               'nao_lola_command_msgs/msg/JointPositions', 'sensor_msgs/msg/JointState',
               'sensor_msgs/msg/Imu', 'nav_msgs/msg/Odometry', 'tf2_msgs/msg/TFMessage']


def _scalar(rng, typ: str):
    if typ == 'string':
        return TEXTS[rng.integers(len(TEXTS))]
    if typ == 'bool':
        return bool(rng.integers(2))
    if typ in ('float32', 'float64'):
        value = float(rng.normal() * 10.0)
        return float(np.float32(value)) if typ == 'float32' else value
    low, high = INT_RANGES[typ]
    return int(rng.integers(low, high, endpoint=True, dtype=np.int64 if low < 0 else np.uint64))


def _value(rng, store, desc, max_length: int):
    kind, detail = desc
    if kind == BASE:
        return _scalar(rng, detail[0])
    if kind == NAME:
        return random_message(rng, store, detail, max_length)
    sub, size = detail
    count = size if kind == ARRAY else int(rng.integers(0, max_length + 1))
    if sub[0] == BASE and sub[1][0] != 'string':
        return np.array([_scalar(rng, sub[1][0]) for _ in range(count)],
                        dtype=msgs._DTYPES[sub[1][0]])
    return [_value(rng, store, sub, max_length) for _ in range(count)]


def random_message(rng, store, name: str, max_length: int = 3):
    """A facade message with random fields; sequences of 0..max_length elements."""
    fields = store.fielddefs[name][1]
    values = [_value(rng, store, desc, max_length) for _, desc in fields]
    return store.types[name]._ismpc_build(*values)


def assert_same(a, b, path='msg'):
    """Same classes, values, array dtypes and writability, recursively."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        assert type(a) is np.ndarray and type(b) is np.ndarray, path
        assert (a.dtype, a.shape) == (b.dtype, b.shape), path
        assert a.tobytes() == b.tobytes(), path
        assert a.flags.writeable == b.flags.writeable, path
    elif isinstance(a, list):
        assert type(b) is list and len(a) == len(b), path
        for index, (x, y) in enumerate(zip(a, b)):
            assert_same(x, y, f'{path}[{index}]')
    elif hasattr(a, '__msgtype__'):
        assert type(a) is type(b), path
        for field in type(a)._ismpc_fields:
            assert_same(getattr(a, field), getattr(b, field), f'{path}.{field}')
    else:
        assert type(a) is type(b) and (a == b or (a != a and b != b)), (path, a, b)


@pytest.fixture(scope='module')
def store():
    return msgs.typestore()


@pytest.fixture(scope='module')
def codecs(store):
    return fast_cdr.Codecs(store)


def _check(store, codecs, name, message):
    reference = bytes(store.serialize_cdr(message, name))
    data = codecs.writer(name)(message)
    assert type(data) is bytes and data == reference
    expected = store.deserialize_cdr(reference, name)
    assert_same(codecs.reader(name)(reference), expected)
    assert bytes(msgs.serialize(message)) == reference
    assert_same(msgs.deserialize(reference, type(message)), expected)
    assert_same(msgs.deserializer(type(message))(reference), expected)
    assert msgs.serializer(name)(message) == reference


def test_every_type_matches_rosbags_byte_for_byte(store, codecs):
    rng = np.random.default_rng(7)
    for name in sorted(store.fielddefs):
        _check(store, codecs, name, random_message(rng, store, name, max_length=0))  # empty
        for _ in range(6):
            _check(store, codecs, name, random_message(rng, store, name))


@pytest.mark.parametrize('name', SUITE_TYPES)
def test_suite_types_round_trip_like_rosbags(store, codecs, name):
    rng = np.random.default_rng(11)
    for index in range(60):
        _check(store, codecs, name, random_message(rng, store, name, max_length=index % 6))


def test_default_and_converted_messages(store, codecs):
    times = np.arange(12) * 0.05
    messages = [msgs.get(name)() for name in SUITE_TYPES]
    for frame in ('', 'map', 'odom', 'odom_link', 'sole_左'):  # every phase of a pose
        messages.append(conversions.path_msg(1.5, frame, times, np.column_stack([times, -times]),
                                             z=0.26))
        messages.append(conversions.com_state_msg(2.0, frame, [0.1, -0.2, 0.26], [0.3, 0, 0]))
    for message in messages:
        _check(store, codecs, message.__msgtype__, message)


def _flat(store, name, message, values, lengths):
    """The leaves of `message` as `Codecs.packer` takes them, and its layout's lengths."""
    for field, (kind, detail) in store.fielddefs[name][1]:
        value = getattr(message, field)
        if kind == BASE and detail[0] == 'string':
            encoded = value.encode()
            lengths.append(len(encoded))
            values += [len(encoded) + 1, encoded]
        elif kind == BASE:
            values.append(value)
        elif kind == NAME:
            _flat(store, detail, value, values, lengths)
        else:
            sub, _ = detail
            if kind == SEQUENCE:
                lengths.append(len(value))
                values.append(len(value))
            if sub[0] == BASE and sub[1][0] != 'string':
                values.append(value.view(np.uint8).tobytes())
                continue
            for element in value:
                if sub[0] == NAME:
                    _flat(store, sub[1], element, values, lengths)
                else:  # strings
                    encoded = element.encode()
                    lengths.append(len(encoded))
                    values += [len(encoded) + 1, encoded]


def test_packer_packs_flat_values_like_the_writer(store, codecs):
    rng = np.random.default_rng(5)
    for name in sorted(store.fielddefs):
        for index in range(4):
            message = random_message(rng, store, name, max_length=index)
            values, lengths = [fast_cdr.CDR_LE_HEADER], []
            _flat(store, name, message, values, lengths)
            packed = codecs.packer(name, tuple(lengths)).pack(*values)
            assert packed == bytes(store.serialize_cdr(message, name)), name
    assert codecs.packer('ismpc/msg/CoMState', (4,)) is codecs.packer('ismpc/msg/CoMState', (4,))
    with pytest.raises(fast_cdr.FastPathError):
        codecs.packer('ismpc/msg/NoSuchType')
    with pytest.raises(StopIteration):
        codecs.packer('ismpc/msg/CoMState')  # the frame id's length is missing


def test_many_lengths_overflow_the_struct_cache(store, codecs):
    status = msgs.get('ismpc/msg/MpcStatus')
    for length in range(fast_cdr._CACHE_LIMIT + 20):
        _check(store, codecs, 'ismpc/msg/MpcStatus', status(message='é' * length, cost=0.5))


def _outcome(function, *args):
    try:
        return bytes(function(*args))
    except Exception as exc:  # noqa: BLE001 (comparing which exception, if any)
        return type(exc)


def test_what_the_writer_refuses_goes_to_rosbags(store, codecs):
    # Unchecked builders can put values in fields that rosbags may or may not take: the result
    # (bytes or exception class) of msgs.serialize is always rosbags' own.
    point = msgs.get('geometry_msgs/msg/Point')._ismpc_build  # unchecked, as in production
    joints = msgs.get('nao_lola_sensor_msgs/msg/JointPositions')._ismpc_build
    commands = msgs.get('nao_lola_command_msgs/msg/JointPositions')._ismpc_build
    odd = [
        point(1, 2, 3),  # ints in float64 fields: rosbags packs them
        point('x', 2.0, 3.0),
        joints(np.zeros(3, dtype=np.float32)),  # a fixed array of the wrong length
        joints(np.zeros(25, dtype=np.float64)),  # ... of the wrong item size
        commands([1, 2], np.zeros(2, dtype=np.float32)),  # a list, not an array
        commands(np.zeros(2, dtype=np.uint8), np.zeros(2, dtype=np.float64)),
        msgs.get('std_msgs/msg/String')._ismpc_build(b'bytes'),
        msgs.get('std_msgs/msg/Byte')._ismpc_build(200),  # rosbags packs byte signed
    ]
    for message in odd:
        name = message.__msgtype__
        expected = _outcome(store.serialize_cdr, message, name)
        assert _outcome(msgs.serialize, message) == expected, message
        assert _outcome(msgs.serializer(name), message) == expected, message
    with pytest.raises(fast_cdr.FastPathError):
        codecs.writer('nao_lola_sensor_msgs/msg/JointPositions')(odd[2])


def test_malformed_data_raises_rosbags_errors(store, codecs):
    status = msgs.get('ismpc/msg/MpcStatus')
    good = bytes(msgs.serialize(status(message='fine')))
    no_terminator = bytearray(good)
    no_terminator[good.index(b'fine\x00') + 4] = ord('!')  # (the string's NUL)
    bad = [good[:-3], bytes(no_terminator), good + b'\x00' * 8, b'\x00', b'',
           b'\x00\x01\x00\x00' + b'\xff' * 12]
    for data in bad:
        with pytest.raises(SerdeError):
            store.deserialize_cdr(data, 'ismpc/msg/MpcStatus')
        with pytest.raises(SerdeError):
            msgs.deserialize(data, status)
        with pytest.raises(SerdeError):
            msgs.deserializer(status)(data)
        with pytest.raises(Exception):  # noqa: B017 (the fast reader refuses, any error)
            codecs.reader('ismpc/msg/MpcStatus')(data)


def test_big_endian_data_is_read_by_rosbags(store):
    rng = np.random.default_rng(5)
    for name in SUITE_TYPES:
        message = random_message(rng, store, name)
        data = bytes(store.serialize_cdr(message, name, little_endian=False))
        assert_same(msgs.deserialize(data, type(message)), store.deserialize_cdr(data, name))


def test_readers_give_independent_messages(codecs):
    name = 'ismpc/msg/FootstepPlan'
    plan = msgs.get(name)(phase=1)
    plan.steps = [msgs.get('ismpc/msg/Footstep')(side=1)]
    data = codecs.writer(name)(plan)
    first, second = codecs.reader(name)(data), codecs.reader(name)(data)
    first.steps[0].pose.position.x = 5.0
    first.steps.append(msgs.get('ismpc/msg/Footstep')())
    assert second.steps[0].pose.position.x == 0.0 and len(second.steps) == 1
    assert codecs.reader(name)(data) == msgs.deserialize(data, type(plan))


def test_repeated_string_sequences_read_like_rosbags(store, codecs):
    # the reader reuses the strings of the last sequence read when the same bytes come again:
    # the same names, different names, different counts, a shifted position, then the first
    name = 'sensor_msgs/msg/JointState'
    header = msgs.get('std_msgs/msg/Header')
    messages = []
    for frame, names in (('', ['a', 'bb', 'ccc']), ('', ['a', 'bb', 'ccc']),
                         ('', ['a', 'bb', 'cc']), ('', ['a', 'bb']), ('', []), ('', []),
                         ('odom', ['a', 'bb', 'ccc']), ('', ['a', 'bb', 'ccc'])):
        message = msgs.get(name)(header=header(frame_id=frame), name=names,
                                 position=np.arange(len(names), dtype=float))
        messages.append(message)
    read = codecs.reader(name)
    for message in messages:
        reference = bytes(store.serialize_cdr(message, name))
        first, second = read(reference), read(reference)
        expected = store.deserialize_cdr(reference, name)
        assert_same(first, expected)
        assert_same(second, expected)
        second.name.append('x')  # each read gives its own list
        assert_same(read(reference), expected)


# Shapes the released types lack (fixed arrays of strings and messages, sequences of messages
# that hold sequences, bounded fields) and awkward alignments.
EXTRA_TYPES = {
    'fast_cdr_test/msg/Inner': 'uint8 tag\nfloat64[] values\nstring label\nint16 last\n',
    'fast_cdr_test/msg/Corner': 'bool flag\ngeometry_msgs/Point point\n',
    'fast_cdr_test/msg/Outer': ('int8 before\nfast_cdr_test/Inner[] inners\nstring[] tags\n'
                                'fast_cdr_test/Corner[2] corners\n'),
    'fast_cdr_test/msg/Everything': (
        'uint8 first\nfloat64[3] fixed_after_byte\nstring[3] names\n'
        'fast_cdr_test/Corner[2] corners\nfloat64[] maybe_empty\nfloat64 after_sequence\n'
        'fast_cdr_test/Inner[] inners\nbool[4] flags\nbyte[] raw\nchar[] chars\n'
        'int16[<=3] bounded\nstring<=5 short\nstring[] words\nfast_cdr_test/Outer[] outers\n'
        'int64 tail\nuint8 odd_end\n'),
}


@pytest.fixture(scope='module')
def extra_store():
    from ismpc_ros.wire.typestore import build_typestore, register_definitions
    store = build_typestore()
    register_definitions(store, EXTRA_TYPES)
    builder = msgs._FacadeBuilder(store)
    for name in list(store.fielddefs):
        builder.build(name)
    store.types.update(builder.classes)
    return store


def test_unusual_shapes_match_rosbags(extra_store):
    codecs = fast_cdr.Codecs(extra_store)
    rng = np.random.default_rng(13)
    for name in EXTRA_TYPES:
        for index in range(80):
            message = random_message(rng, extra_store, name, max_length=index % 5)
            reference = bytes(extra_store.serialize_cdr(message, name))
            assert codecs.writer(name)(message) == reference
            assert_same(codecs.reader(name)(reference),
                        extra_store.deserialize_cdr(reference, name))


def test_types_without_a_fast_path_use_rosbags(codecs):
    assert codecs.writer('nope/msg/Unknown') is None and codecs.reader('nope/msg/Unknown') is None
    assert msgs.serializer('nope/msg/Unknown') is msgs.serialize
