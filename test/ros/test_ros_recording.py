"""rosbag2 recording of the runtime: metadata v9, MCAP, sim-time stamps, readable by both."""

from pathlib import Path

from mcap.reader import make_reader
import numpy as np
from rosbags.highlevel import AnyReader
import yaml

from ismpc_ros.runtime import Runtime
from ismpc_ros.runtime.recorder import BagRecorder, offered_qos
from ismpc_ros.wire import conversions, msgs


def _record(bag: Path) -> None:
    rt = Runtime(record=bag, start_time=2.0)
    node = rt.create_node('talker', namespace='robot')
    twist_pub = node.create_publisher(msgs.get('geometry_msgs/msg/Twist'), 'cmd_vel', 10)
    status_pub = node.create_publisher(msgs.get('ismpc/msg/MpcStatus'), 'walk/mpc_status', 1)
    node.create_subscription(msgs.get('rosgraph_msgs/msg/Clock'), '/clock', lambda m: None, 10)

    def tick():
        twist = msgs.get('geometry_msgs/msg/Twist')()
        twist.linear.x = rt.now_ns * 1e-9
        twist_pub.publish(twist)
        status = msgs.get('ismpc/msg/MpcStatus')(status=2, message='fallback')
        status_pub.publish(status)

    node.create_timer(0.25, tick)
    rt.run(until=3.0)
    rt.close()


def test_metadata_is_version_9_mcap(tmp_path):
    bag = tmp_path / 'bag'
    _record(bag)
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['version'] == 9
    assert info['storage_identifier'] == 'mcap'
    assert len(info['relative_file_paths']) == 1
    assert info['relative_file_paths'][0].endswith('.mcap')
    assert info['message_count'] == 8
    assert info['starting_time']['nanoseconds_since_epoch'] == 2_250_000_000
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    assert set(topics) == {'/robot/cmd_vel', '/robot/walk/mpc_status'}  # no /clock
    qos = topics['/robot/walk/mpc_status']['topic_metadata']['offered_qos_profiles'][0]
    assert qos['reliability'] == 'reliable' and qos['depth'] == 1


def test_bag_reads_back_with_rosbags(tmp_path):
    bag = tmp_path / 'bag'
    _record(bag)
    with AnyReader([bag], default_typestore=msgs.typestore()) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == {
            '/robot/cmd_vel': 'geometry_msgs/msg/Twist',
            '/robot/walk/mpc_status': 'ismpc/msg/MpcStatus'}
        values = [(t, reader.deserialize(raw, c.msgtype)) for c, t, raw in reader.messages()
                  if c.topic == '/robot/cmd_vel']
    assert [t for t, _ in values] == [2_250_000_000, 2_500_000_000, 2_750_000_000,
                                      3_000_000_000]
    assert [m.linear.x for _, m in values] == [2.25, 2.5, 2.75, 3.0]


def test_bag_reads_back_with_the_mcap_reader(tmp_path):
    bag = tmp_path / 'bag'
    _record(bag)
    (mcap_file,) = bag.glob('*.mcap')
    with open(mcap_file, 'rb') as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        channels = {c.topic: c for c in summary.channels.values()}
        assert channels['/robot/walk/mpc_status'].message_encoding == 'cdr'
        schema = summary.schemas[channels['/robot/walk/mpc_status'].schema_id]
        assert schema.name == 'ismpc/msg/MpcStatus' and schema.encoding == 'ros2msg'
        assert b'float64 stability_residual' in schema.data
        stamps = []
        for _, _channel, message in reader.iter_messages(topics=['/robot/walk/mpc_status']):
            stamps.append(message.log_time)
            decoded = msgs.deserialize(message.data, msgs.get('ismpc/msg/MpcStatus'))
            assert decoded.status == 2 and decoded.message == 'fallback'
    assert stamps == [2_250_000_000, 2_500_000_000, 2_750_000_000, 3_000_000_000]


def test_existing_bag_directory_is_refused(tmp_path):
    import pytest

    from ismpc_ros.runtime.recorder import RecorderError
    (tmp_path / 'bag').mkdir()
    with pytest.raises(RecorderError, match='exists'):
        Runtime(record=tmp_path / 'bag')


def _write_many(recorder: BagRecorder, rng) -> list[tuple[str, int, bytes]]:
    """Several topics, more than one MCAP chunk (> 1 MiB), uneven stamps; what was written."""
    store = msgs.typestore()
    topics = {'/a': 'geometry_msgs/msg/Twist', '/b': 'nav_msgs/msg/Path',
              '/c': 'ismpc/msg/MpcStatus'}
    for depth, (topic, msgtype) in enumerate(topics.items(), start=1):
        recorder.add_topic(topic, msgtype, offered_qos(depth))
    recorder.add_topic('/a', 'geometry_msgs/msg/Twist', offered_qos(5))  # once only
    written = []
    for i in range(3000):
        topic = ('/a', '/b', '/c')[i % 3]
        if topic == '/b':
            times = np.arange(int(rng.integers(0, 40))) * 0.01
            message = conversions.path_msg(i * 0.01, 'odom', times,
                                           rng.normal(size=(len(times), 2)))
        elif topic == '/c':
            message = msgs.get('ismpc/msg/MpcStatus')(message='ü' * int(rng.integers(9)))
        else:
            message = msgs.get('geometry_msgs/msg/Twist')()
            message.linear.x = float(rng.normal())
        data = msgs.serialize(message)
        assert bytes(data) == bytes(store.serialize_cdr(message, topics[topic]))
        stamp = 5_000_000 * i + int(rng.integers(0, 3_000_000))  # not monotonic across topics
        recorder.write(topic, stamp, data)
        written.append((topic, stamp, bytes(data)))
    return written


def test_fast_append_writes_what_rosbags_writer_writes(tmp_path):
    bags = {}
    for mode in ('fast', 'rosbags'):
        bag = tmp_path / mode / 'bag'
        with BagRecorder(bag, msgs.typestore()) as recorder:
            if mode == 'fast':
                assert recorder._storage is not None  # the fast path is in use here
            else:
                recorder._storage = None  # every message through rosbags' Writer.write
            written = _write_many(recorder, np.random.default_rng(2))
            assert recorder.message_counts == {'/a': 1000, '/b': 1000, '/c': 1000}
        bags[mode] = bag
    (fast,), (reference,) = (list(bags[m].glob('*.mcap')) for m in ('fast', 'rosbags'))
    assert fast.read_bytes() == reference.read_bytes()
    assert ((bags['fast'] / 'metadata.yaml').read_text()
            == (bags['rosbags'] / 'metadata.yaml').read_text())
    with open(fast, 'rb') as stream:
        summary = make_reader(stream).get_summary()
        assert len(summary.chunk_indexes) > 1
        assert summary.statistics.message_count == 3000
    with AnyReader([bags['fast']], default_typestore=msgs.typestore()) as reader:
        back = sorted((c.topic, t, bytes(raw)) for c, t, raw in reader.messages())
    assert back == sorted(written)


def test_runtime_bag_holds_the_published_bytes(tmp_path):
    bag = tmp_path / 'bag'
    rt = Runtime(record=bag)
    node = rt.create_node('n')
    plan_type = msgs.get('ismpc/msg/FootstepPlan')
    publisher = node.create_publisher(plan_type, 'walk/footsteps', 10)
    sent = []

    def tick():
        plan = plan_type(phase=len(sent) % 3)
        plan.header.frame_id = 'odom'
        plan.steps = [msgs.get('ismpc/msg/Footstep')(side=i % 2) for i in range(len(sent))]
        publisher.publish(plan)
        sent.append(bytes(msgs.typestore().serialize_cdr(plan, 'ismpc/msg/FootstepPlan')))

    node.create_timer(0.1, tick)
    node.create_subscription(plan_type, 'walk/footsteps', lambda m: m.steps.clear(), 10)
    rt.run(until=0.5)
    rt.close()
    with AnyReader([bag], default_typestore=msgs.typestore()) as reader:
        assert [bytes(raw) for _, _, raw in reader.messages()] == sent


def test_the_runtime_closes_full_chunks_between_callbacks_not_inside_them(tmp_path):
    bag = tmp_path / 'bag'
    rt = Runtime(record=bag)
    node = rt.create_node('n')
    path_type = msgs.get('nav_msgs/msg/Path')
    publisher = node.create_publisher(path_type, 'walk/com_prediction', 10)
    times = np.arange(2000) * 0.01
    big = conversions.path_msg(0.0, 'odom', times, np.zeros((times.size, 2)))  # ~0.1 MB
    seen = []

    def tick():
        storage = rt.recorder._storage
        chunk = storage.chunk
        for _ in range(4):
            publisher.publish(big)
        # inside the callback the full chunk stays open (no bag I/O in the node's time)
        seen.append((storage.chunk is chunk, rt.recorder.chunk_full))

    node.create_timer(0.01, tick)
    rt.run(until=0.2)
    assert all(same for same, _ in seen)
    assert any(full for _, full in seen)  # chunks did fill up, and were closed after
    assert not rt.recorder.chunk_full
    rt.close()
    with open(next(bag.glob('*.mcap')), 'rb') as stream:
        summary = make_reader(stream).get_summary()
        assert len(summary.chunk_indexes) > 3
        assert summary.statistics.message_count == 80
    with AnyReader([bag], default_typestore=msgs.typestore()) as reader:
        assert sum(1 for _ in reader.messages()) == 80


def test_a_topic_stores_every_publishers_qos_and_the_given_type_hash(tmp_path):
    bag = tmp_path / 'bag'
    with BagRecorder(bag, msgs.typestore()) as recorder:
        recorder.add_topic('/a', 'std_msgs/msg/String',
                           [offered_qos(7), offered_qos(1, reliable=False, transient_local=True)],
                           type_hash='RIHS01_' + 'ab' * 32)
        recorder.add_topic('/b', 'std_msgs/msg/String', offered_qos(3))
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    topics = {t['topic_metadata']['name']: t['topic_metadata']
              for t in info['topics_with_message_count']}
    first, second = topics['/a']['offered_qos_profiles']
    assert (first['depth'], first['reliability'], first['durability']) == (7, 'reliable',
                                                                            'volatile')
    assert (second['depth'], second['reliability'], second['durability']) == (
        1, 'best_effort', 'transient_local')
    assert topics['/a']['type_description_hash'] == 'RIHS01_' + 'ab' * 32
    # without a hash: the typestore's, as before
    assert (topics['/b']['type_description_hash']
            == msgs.typestore().hash_rihs01('std_msgs/msg/String'))
    with AnyReader([bag], default_typestore=msgs.typestore()) as reader:
        assert reader.connections[0].msgdef.data.startswith('string data')


def test_write_stores_a_publish_time_apart_from_the_log_time(tmp_path):
    bag = tmp_path / 'bag'
    string = msgs.get('std_msgs/msg/String')
    with BagRecorder(bag, msgs.typestore()) as recorder:
        recorder.add_topic('/a', 'std_msgs/msg/String', offered_qos(10))
        recorder.write('/a', 2_000, msgs.serialize(string(data='x')), publish_time_ns=1_500)
        recorder.write('/a', 3_000, msgs.serialize(string(data='y')))  # publish = log time
    with open(next(bag.glob('*.mcap')), 'rb') as stream:
        times = [(m.log_time, m.publish_time)
                 for _, _, m in make_reader(stream).iter_messages()]
    assert times == [(2_000, 1_500), (3_000, 3_000)]
    with AnyReader([bag], default_typestore=msgs.typestore()) as reader:
        assert [t for _, t, _ in reader.messages()] == [2_000, 3_000]
