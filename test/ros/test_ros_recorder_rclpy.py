"""The rclpy route's recorder (ismpc_ros.ros.recorder): its pure parts, then the real process.

The process tests (skipped without rclpy) start `python -m ismpc_ros.ros.recorder` as a
subprocess on a ROS domain of their own (from the pid, localhost discovery only), publish from an
in-process rclpy node, stop it with a signal and read the bag back with rosbags and with the
project's reader. Every wait is on a condition with an upper bound; no assertion is on time.
"""

import itertools
import os
from pathlib import Path
import signal
import subprocess
import sys
import time
from types import SimpleNamespace

import pytest
from rosbags.interfaces import QosDurability, QosHistory, QosLiveliness, QosReliability
import yaml

from ismpc_ros.ros import recorder as ros_recorder

_DOMAINS = itertools.count()
INFINITE_NS = 2**63 - 1


def _profile(reliability=1, durability=2, history=3, depth=0, deadline=INFINITE_NS):
    """Stand-in for an rclpy QoSProfile as discovery reports it (rmw's enum values)."""
    duration = SimpleNamespace(nanoseconds=deadline)
    infinite = SimpleNamespace(nanoseconds=INFINITE_NS)
    return SimpleNamespace(history=history, depth=depth, reliability=reliability,
                           durability=durability, deadline=duration, lifespan=infinite,
                           liveliness=1, liveliness_lease_duration=infinite,
                           avoid_ros_namespace_conventions=False)


# --- pure functions (no rclpy) -------------------------------------------------------------

def test_type_names_split_into_package_and_name():
    assert ros_recorder.split_type_name('geometry_msgs/msg/Twist') == (
        'geometry_msgs', 'msg', 'Twist')
    for bad in ('geometry_msgs/Twist', 'example_interfaces/srv/AddTwoInts', 'a//b', ''):
        with pytest.raises(ValueError, match='pkg/msg/Name'):
            ros_recorder.split_type_name(bad)


def test_hidden_topics_have_a_token_starting_with_underscore():
    assert ros_recorder.topic_is_hidden('/_private')
    assert ros_recorder.topic_is_hidden('/robot/_internal/state')
    assert not ros_recorder.topic_is_hidden('/robot/walk/com_state')
    assert not ros_recorder.topic_is_hidden('/a_b')


def test_request_qos_adapts_to_all_publishers_as_rosbag2():
    reliable, best_effort, transient = _profile(1), _profile(2), _profile(1, durability=1)
    assert ros_recorder.request_policies([reliable, reliable]) == (True, False)
    assert ros_recorder.request_policies([reliable, best_effort]) == (False, False)
    assert ros_recorder.request_policies([transient, transient]) == (True, True)
    assert ros_recorder.request_policies([transient, reliable]) == (True, False)
    assert ros_recorder.request_policies([]) == (True, False)  # rosbag2's default profile


def test_offered_qos_is_stored_as_the_rmw_reports_it():
    qos = ros_recorder.stored_qos(_profile(2, durability=1, deadline=1_500_000_000))
    assert qos.history is QosHistory.UNKNOWN and qos.depth == 0
    assert qos.reliability is QosReliability.BEST_EFFORT
    assert qos.durability is QosDurability.TRANSIENT_LOCAL
    assert qos.liveliness is QosLiveliness.AUTOMATIC
    assert (qos.deadline.sec, qos.deadline.nsec) == (1, 500_000_000)
    assert (qos.lifespan.sec, qos.lifespan.nsec) == (9223372036, 854775807)


def test_type_hash_is_the_one_the_publishers_agree_on():
    assert ros_recorder.agreed_type_hash(['RIHS01_aa', '', 'RIHS01_aa']) == 'RIHS01_aa'
    assert ros_recorder.agreed_type_hash(['RIHS01_aa', 'RIHS01_bb']) == ''
    assert ros_recorder.agreed_type_hash([]) == ''


def test_arguments_before_ros_args_are_the_recorders():
    args = ros_recorder.parse_arguments(['-o', 'out/bag', '--ros-args', '-p',
                                         'use_sim_time:=true'])
    assert args.output == Path('out/bag') and args.exclude_regex == '^/clock$'
    assert not args.use_sim_time
    args = ros_recorder.parse_arguments(['--ros-args', '-r', '__ns:=/x', '--', '-o', 'b',
                                         '--use-sim-time'])
    assert args.output == Path('b') and args.use_sim_time
    with pytest.raises(SystemExit):
        ros_recorder.parse_arguments(['-o', 'b', '--exclude-regex', '('])


def test_an_existing_output_directory_is_refused_with_exit_code_2(tmp_path):
    (tmp_path / 'bag').mkdir()
    done = subprocess.run([sys.executable, '-m', 'ismpc_ros.ros.recorder', '-o', 'bag'],
                          cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert "output folder 'bag' already exists" in done.stderr
    assert 'Traceback' not in done.stderr
    assert not any((tmp_path / 'bag').iterdir())


# --- the recorder process (rclpy) ----------------------------------------------------------

@pytest.fixture
def ros(monkeypatch):
    """(rclpy, an initialised context, the environment of the recorder) on a domain of its own."""
    rclpy = pytest.importorskip('rclpy')
    domain = 1 + (os.getpid() * 7 + next(_DOMAINS)) % 100
    monkeypatch.setenv('ROS_DOMAIN_ID', str(domain))
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    yield rclpy, context, dict(os.environ)
    rclpy.try_shutdown(context=context)


class _Recorder:
    """The recorder subprocess; its output goes to files (a full pipe would block it)."""

    def __init__(self, directory: Path, env: dict, args=(), ros_args=()):
        self.bag = directory / 'bag'
        self.log = directory / 'recorder.log'
        command = [sys.executable, '-m', 'ismpc_ros.ros.recorder', '-o', str(self.bag), *args]
        if ros_args:
            command += ['--ros-args', *ros_args]
        with open(self.log, 'w') as log:
            self.process = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT,
                                            env=env)

    def stop(self, *signals: int, timeout: float = 60.0) -> str:
        """Send the signals, wait for the exit; the log."""
        for signum in signals:
            self.process.send_signal(signum)
        self.process.wait(timeout=timeout)
        return self.log.read_text()

    def kill(self) -> None:
        if self.process.poll() is None:
            self.process.kill()
            self.process.wait(timeout=30)


@pytest.fixture
def recorder_process():
    started = []

    def start(directory, env, args=(), ros_args=()):
        started.append(_Recorder(directory, env, args, ros_args))
        return started[-1]

    yield start
    for recorder in started:
        recorder.kill()


def _spin_until(node, condition, timeout: float = 30.0, step=None) -> bool:
    """Spin `node` (optionally calling `step` each round) until `condition()`; bounded."""
    from rclpy.executors import SingleThreadedExecutor
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    deadline = time.monotonic() + timeout
    try:
        while time.monotonic() < deadline:
            if step is not None:
                step()
            if condition():
                return True
            executor.spin_once(timeout_sec=0.02)
        return condition()
    finally:
        executor.remove_node(node)
        executor.shutdown()


def _assert_clean_exit(recorder, log):
    assert recorder.process.returncode == 0, log
    assert 'Traceback' not in log and 'context is invalid' not in log, log
    assert 'Recording stopped' in log


def _read_bag(bag: Path):
    """{topic: [(log_time, publish_time, message)]}, the connections and metadata.yaml."""
    from mcap.reader import make_reader
    from rosbags.rosbag2 import Reader

    from ismpc_ros.wire import msgs
    store = msgs.typestore()
    with Reader(bag) as reader:
        connections = {c.topic: c for c in reader.connections}
        messages = {topic: [] for topic in connections}
        for connection, stamp, raw in reader.messages():
            messages[connection.topic].append(
                [stamp, None, store.deserialize_cdr(raw, connection.msgtype)])
    with open(next(bag.glob('*.mcap')), 'rb') as stream:
        mcap_reader = make_reader(stream)
        channels = {c.id: c.topic for c in mcap_reader.get_summary().channels.values()}
        seen = {topic: 0 for topic in connections}
        for _, channel, record in mcap_reader.iter_messages(log_time_order=False):
            topic = channel.topic
            assert channels[channel.id] == topic
            messages[topic][seen[topic]][1] = record.publish_time
            seen[topic] += 1
    metadata = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    return messages, connections, metadata


@pytest.mark.ros
def test_sim_time_recording_stopped_by_sigint(tmp_path, ros, recorder_process):
    rclpy, context, env = ros
    from geometry_msgs.msg import Twist
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import String

    node = rclpy.create_node('talker', context=context)
    latched = node.create_publisher(
        String, 'chatter', QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    twist = node.create_publisher(Twist, 'cmd_vel', 200)
    clock = node.create_publisher(Clock, '/clock', 10)
    latched.publish(String(data='hello'))  # before the recorder exists: latched
    wall_before = time.time_ns()
    recorder = recorder_process(tmp_path, env, ros_args=('-p', 'use_sim_time:=true'))
    ticks = itertools.count()

    def publish_clock(base_ns: int, tick: int) -> None:
        stamp = Clock()
        stamp.clock.sec, stamp.clock.nanosec = divmod(base_ns + 10_000_000 * tick, 10**9)
        clock.publish(stamp)

    # The recorder subscribes only once /clock has started; clock at 10 s + 10 ms a round.
    assert _spin_until(node, lambda: twist.get_subscription_count() >= 1
                       and latched.get_subscription_count() >= 1,
                       step=lambda: publish_clock(10 * 10**9, next(ticks)))
    for i in range(100):  # the clock from 20 s, a Twist after each clock tick
        publish_clock(20 * 10**9, i)
        message = Twist()
        message.linear.x = float(i)
        twist.publish(message)
    from rclpy.duration import Duration
    assert twist.wait_for_all_acked(Duration(seconds=30))
    log = recorder.stop(signal.SIGINT)
    node.destroy_node()
    _assert_clean_exit(recorder, log)
    assert 'waiting for /clock' in log and 'Sim time /clock found' in log

    messages, connections, metadata = _read_bag(recorder.bag)
    assert metadata['version'] == 9 and metadata['storage_identifier'] == 'mcap'
    assert '/clock' not in connections
    assert connections['/cmd_vel'].msgtype == 'geometry_msgs/msg/Twist'
    assert connections['/chatter'].msgtype == 'std_msgs/msg/String'
    assert [m.linear.x for _, _, m in messages['/cmd_vel']] == [float(i) for i in range(100)]
    assert [m.data for _, _, m in messages['/chatter']] == ['hello']
    # log times: sim time (never 0, never wall time), in order
    stamps = [t for topic in ('/cmd_vel', '/chatter') for t, _, _ in messages[topic]]
    assert all(10 * 10**9 <= t <= 20 * 10**9 + 990_000_000 for t in stamps)
    cmd_stamps = [t for t, _, _ in messages['/cmd_vel']]
    assert cmd_stamps == sorted(cmd_stamps)
    if os.environ.get('ISMPC_EXECUTOR', 'events') == 'single':
        # publish times: the sender's DDS source timestamps (wall clock)
        assert all(wall_before <= p <= time.time_ns() for _, p, _ in messages['/cmd_vel'])
    else:  # the events executor hands no message info: the publish time is the log time
        assert all(p == t for t, p, _ in messages['/cmd_vel'])
    topics = {t['topic_metadata']['name']: t for t in metadata['topics_with_message_count']}
    assert topics['/cmd_vel']['message_count'] == 100
    offered = topics['/chatter']['topic_metadata']['offered_qos_profiles']
    assert [(q['reliability'], q['durability']) for q in offered] == [('reliable',
                                                                       'transient_local')]
    assert topics['/cmd_vel']['topic_metadata']['type_description_hash'].startswith('RIHS01_')

    from ismpc_ros.bags.reading import read_run
    run = read_run(recorder.bag)
    counts = {t.name: (t.msgtype, t.count) for t in run.topics}
    assert counts['/cmd_vel'] == ('geometry_msgs/msg/Twist', 100)
    assert list(run.cmd_vel.values['command'][:, 0]) == [float(i) for i in range(100)]


@pytest.mark.ros
def test_system_time_recording_stopped_by_sigterm(tmp_path, ros, recorder_process):
    rclpy, context, env = ros
    from rclpy.duration import Duration
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import Imu
    from std_msgs.msg import String

    node = rclpy.create_node('talker', context=context)
    reliable = node.create_publisher(String, 'robot/status', 100)
    best_effort = node.create_publisher(Imu, 'robot/imu', qos_profile_sensor_data)
    # not recorded: hidden, no publisher, a type the typestore lacks (newer than rosbags')
    hidden = node.create_publisher(String, 'robot/_hidden', 10)
    node.create_subscription(String, 'robot/listen_only', lambda _: None, 10)
    from nav_msgs.msg import Goals
    unknown = node.create_publisher(Goals, 'robot/goals', 10)
    wall_before = time.time_ns()
    recorder = recorder_process(tmp_path, env, ros_args=('-p', 'use_sim_time:=false'))
    assert _spin_until(node, lambda: reliable.get_subscription_count() >= 1
                       and best_effort.get_subscription_count() >= 1)
    for i in range(50):
        best_effort.publish(Imu())
        reliable.publish(String(data=str(i)))
        hidden.publish(String(data=str(i)))
        unknown.publish(Goals())
    assert reliable.wait_for_all_acked(Duration(seconds=30))
    log = recorder.stop(signal.SIGTERM)
    wall_after = time.time_ns()
    node.destroy_node()
    _assert_clean_exit(recorder, log)
    assert 'Recording stopped (SIGTERM)' in log
    assert log.count("has unknown type 'nav_msgs/msg/Goals'") == 1

    messages, connections, metadata = _read_bag(recorder.bag)
    assert not {'/robot/_hidden', '/robot/listen_only', '/robot/goals'} & set(connections)
    assert [m.data for _, _, m in messages['/robot/status']] == [str(i) for i in range(50)]
    assert 1 <= len(messages['/robot/imu']) <= 50  # best effort: no count is promised
    # without sim time the log time is the rmw's reception time (system time)
    assert all(wall_before <= t <= wall_after and wall_before <= p <= t
               for t, p, _ in messages['/robot/status'])
    topics = {t['topic_metadata']['name']: t['topic_metadata']
              for t in metadata['topics_with_message_count']}
    (imu_qos,) = topics['/robot/imu']['offered_qos_profiles']
    assert imu_qos['reliability'] == 'best_effort' and imu_qos['durability'] == 'volatile'
    assert metadata['message_count'] == sum(len(m) for m in messages.values())


@pytest.mark.ros
def test_a_second_signal_during_the_stop_leaves_a_readable_bag(tmp_path, ros,
                                                               recorder_process):
    rclpy, context, env = ros
    from std_msgs.msg import String

    node = rclpy.create_node('talker', context=context)
    publisher = node.create_publisher(String, 'chatter', 10)
    recorder = recorder_process(tmp_path, env, args=('--exclude-regex', '^/(clock|rosout)$'))
    assert _spin_until(node, lambda: publisher.get_subscription_count() >= 1)
    publisher.publish(String(data='one'))
    log = recorder.stop(signal.SIGINT, signal.SIGTERM, signal.SIGINT)
    node.destroy_node()
    _assert_clean_exit(recorder, log)
    messages, connections, metadata = _read_bag(recorder.bag)
    assert '/rosout' not in connections and '/chatter' in connections
    assert metadata['version'] == 9
