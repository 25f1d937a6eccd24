"""The standalone runtime: names, scheduling, delivery, parameters, logging."""

import logging

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from ismpc_ros.runtime import (
    GraphError,
    InvalidParameterTypeException,
    InvalidParameterValueException,
    Parameter,
    ParameterNotDeclaredException,
    Runtime,
)
from ismpc_ros.runtime.names import InvalidNameError, resolve_topic_name
from ismpc_ros.wire import msgs

Twist = msgs.get('geometry_msgs/msg/Twist')


@pytest.mark.parametrize('name, namespace, expected', [
    ('cmd_vel', '', '/cmd_vel'),
    ('cmd_vel', '/robot', '/robot/cmd_vel'),
    ('walk/com_state', 'robot/', '/robot/walk/com_state'),
    ('/clock', '/robot', '/clock'),
    ('~/debug', '/robot', '/robot/node/debug'),
])
def test_topic_names_resolve_like_rcl(name, namespace, expected):
    assert resolve_topic_name(name, namespace, 'node') == expected


@pytest.mark.parametrize('name', ['', 'a//b', 'a/', '1abc', 'a b', '~x'])
def test_invalid_topic_names_are_rejected(name):
    with pytest.raises(InvalidNameError):
        resolve_topic_name(name, '/', 'node')


def test_timers_fire_on_sim_time_in_creation_order(runtime):
    calls = []
    a = runtime.create_node('a')
    b = runtime.create_node('b')
    a.create_timer(0.01, lambda: calls.append(('a', runtime.now_ns)))
    b.create_timer(0.02, lambda: calls.append(('b', runtime.now_ns)))
    runtime.run(until=0.04)
    assert calls == [('a', 10_000_000), ('a', 20_000_000), ('b', 20_000_000),
                     ('a', 30_000_000), ('a', 40_000_000), ('b', 40_000_000)]
    assert a.get_clock().now().nanoseconds == 40_000_000


def test_time_advances_without_timers(runtime):
    runtime.run(duration=1.5)
    assert runtime.now_ns == 1_500_000_000


def test_timer_cancel_and_reset(runtime):
    node = runtime.create_node('n')
    calls = []
    timer = node.create_timer(0.1, lambda: calls.append(runtime.now_ns))
    runtime.run(until=0.2)
    timer.cancel()
    runtime.run(until=0.5)
    assert calls == [100_000_000, 200_000_000]
    timer.reset()
    runtime.run(until=0.7)
    assert calls[2:] == [600_000_000, 700_000_000]


def test_messages_are_copies_delivered_after_the_publishing_callback(runtime):
    talker = runtime.create_node('talker', namespace='robot')
    listener = runtime.create_node('listener', namespace='robot')
    publisher = talker.create_publisher(Twist, 'cmd_vel', 10)
    received = []
    listener.create_subscription(Twist, '/robot/cmd_vel', received.append, 10)
    sent = Twist()

    def tick():
        sent.linear.x = runtime.now_ns * 1e-9
        publisher.publish(sent)
        assert received == [] or received[-1].linear.x < sent.linear.x  # not yet delivered

    talker.create_timer(0.1, tick)
    runtime.run(until=0.3)
    assert [m.linear.x for m in received] == pytest.approx([0.1, 0.2, 0.3])
    assert received[0] is not sent
    assert publisher.topic_name == '/robot/cmd_vel'
    assert runtime.topic_names_and_types() == [('/robot/cmd_vel', ['geometry_msgs/msg/Twist'])]


def test_a_raw_subscription_gets_the_cdr_bytes(runtime):
    # as rclpy's raw=True: the bytes, which msgs.deserialize reads back
    node = runtime.create_node('node')
    publisher = node.create_publisher(Twist, 'cmd_vel', 10)
    raw, typed = [], []
    node.create_subscription(Twist, 'cmd_vel', raw.append, 10, raw=True)
    node.create_subscription(Twist, 'cmd_vel', typed.append, 10)
    sent = Twist()
    sent.linear.x = 0.25
    node.create_timer(0.1, lambda: publisher.publish(sent))
    runtime.run(until=0.2)
    assert len(raw) == len(typed) == 2
    assert all(type(data) is bytes and data == bytes(msgs.serialize(sent)) for data in raw)
    assert msgs.deserialize(raw[0], Twist) == typed[0]


def test_published_cdr_bytes_are_recorded_as_they_are_and_delivered_as_messages(tmp_path):
    # as rclpy's publish of serialized data: no type check on bytes, no serialisation
    rt = Runtime(record=tmp_path / 'bag')
    node = rt.create_node('node')
    publisher = node.create_publisher(Twist, 'cmd_vel', 10)
    typed = []
    node.create_subscription(Twist, 'cmd_vel', typed.append, 10)
    sent = Twist()
    sent.linear.x = 0.5
    data = bytes(msgs.serialize(sent))
    node.create_timer(0.1, lambda: publisher.publish(data))
    rt.run(until=0.2)
    rt.close()
    assert typed == [sent, sent] and typed[0] is not typed[1]
    with AnyReader([tmp_path / 'bag'], default_typestore=msgs.typestore()) as reader:
        assert [bytes(raw) for _, _, raw in reader.messages()] == [data, data]


def test_each_subscriber_gets_its_own_copy(runtime):
    plan_type = msgs.get('ismpc/msg/FootstepPlan')
    joints_type = msgs.get('nao_lola_command_msgs/msg/JointPositions')
    node = runtime.create_node('n')
    plans = node.create_publisher(plan_type, 'plan', 10)
    joints = node.create_publisher(joints_type, 'joints', 10)
    seen = {'plan': [], 'joints': []}

    def vandal(message):  # changes everything it can of its copy
        if hasattr(message, 'steps'):
            message.steps[0].pose.position.x = 9.0
            message.steps.append(msgs.get('ismpc/msg/Footstep')())
            message.header.frame_id = 'changed'
        else:
            with pytest.raises(ValueError):
                message.positions[0] = 9.0  # read-only views of the payload, as rosbags'
            message.positions = np.zeros(2, dtype=np.float32)

    for topic, message_type in (('plan', plan_type), ('joints', joints_type)):
        node.create_subscription(message_type, topic, vandal, 10)
        node.create_subscription(message_type, topic, seen[topic].append, 10)
        node.create_subscription(message_type, topic, vandal, 10)
        node.create_subscription(message_type, topic, seen[topic].append, 10)
    plan = plan_type(phase=2)
    plan.header.frame_id = 'odom'
    plan.steps = [msgs.get('ismpc/msg/Footstep')(side=1)]
    command = joints_type(indexes=[3, 4], positions=[0.5, -0.5])

    def tick():
        plans.publish(plan)
        joints.publish(command)

    node.create_timer(0.1, tick)
    runtime.run(until=0.2)
    assert len(seen['plan']) == 4 and len(seen['joints']) == 4
    for received in seen['plan']:
        assert received == plan and received is not plan
        assert received.steps[0].pose.position.x == 0.0 and len(received.steps) == 1
    for received in seen['joints']:
        assert received.positions.tolist() == [0.5, -0.5]
    assert plan.header.frame_id == 'odom' and len(plan.steps) == 1


def test_a_message_is_serialised_once_for_all_subscribers_and_the_bag(tmp_path, monkeypatch):
    calls = []
    original = msgs.serializer

    def counting(name):
        serialize = original(name)

        def serialize_counted(message):
            calls.append(name)
            return serialize(message)
        return serialize_counted

    monkeypatch.setattr(msgs, 'serializer', counting)
    rt = Runtime(record=tmp_path / 'bag')
    node = rt.create_node('n')
    publisher = node.create_publisher(Twist, 'x', 10)
    received = []
    for _ in range(3):
        node.create_subscription(Twist, 'x', received.append, 10)
    node.create_timer(0.1, lambda: publisher.publish(Twist()))
    rt.run(until=0.3)
    rt.close()
    assert calls == ['geometry_msgs/msg/Twist'] * 3 and len(received) == 9
    assert rt.recorder.message_counts == {'/x': 3}


def test_delivery_follows_publication_order_across_topics(runtime):
    node = runtime.create_node('n')
    order = []
    publishers = {name: node.create_publisher(Twist, name, 10) for name in ('a', 'b', 'c')}
    for name in ('c', 'a', 'b'):  # subscribed in another order than published
        node.create_subscription(Twist, name, lambda m, name=name: order.append(
            (name, m.linear.x)), 10)

    def tick():
        for value, name in enumerate(('b', 'a', 'c', 'a')):
            message = Twist()
            message.linear.x = float(value)
            publishers[name].publish(message)

    node.create_timer(0.1, tick)
    runtime.run(until=0.1)
    assert order == [('b', 0.0), ('a', 1.0), ('c', 2.0), ('a', 3.0)]


def test_keep_last_depth_drops_old_messages(runtime):
    node = runtime.create_node('n')
    publisher = node.create_publisher(Twist, 'x', 10)
    received = []
    node.create_subscription(Twist, 'x', lambda m: received.append(m.linear.x), 1)

    def burst():
        for value in (1.0, 2.0, 3.0):
            message = Twist()
            message.linear.x = value
            publisher.publish(message)

    node.create_timer(0.1, burst)
    runtime.run(until=0.1)
    assert received == [3.0]


def test_graph_errors(runtime):
    node = runtime.create_node('n')
    node.create_publisher(Twist, 'x', 10)
    with pytest.raises(GraphError, match='has type'):
        node.create_publisher(msgs.get('std_msgs/msg/String'), 'x', 10)
    publisher = node.create_publisher(Twist, 'y', 10)
    with pytest.raises(msgs.MessageTypeError):
        publisher.publish(msgs.get('std_msgs/msg/String')())
    with pytest.raises(GraphError, match='exists already'):
        runtime.create_node('n')
    with pytest.raises(GraphError, match='positive'):
        node.create_timer(0.0, lambda: None)


def test_clock_is_published_only_to_subscribers(runtime):
    node = runtime.create_node('n')
    stamps = []
    node.create_subscription(msgs.get('rosgraph_msgs/msg/Clock'), '/clock',
                             lambda m: stamps.append((m.clock.sec, m.clock.nanosec)), 10)
    node.create_timer(0.5, lambda: None)
    runtime.run(until=1.0)
    assert stamps == [(0, 500_000_000), (1, 0)]


def test_destroyed_node_stops(runtime):
    node = runtime.create_node('n')
    calls = []
    node.create_timer(0.1, lambda: calls.append(1))
    node.destroy_node()
    runtime.run(until=1.0)
    assert calls == [] and runtime.nodes == []


def test_runs_are_deterministic():
    def trace(seed):
        rt = Runtime(seed=seed)
        node = rt.create_node('n')
        values = []
        publisher = node.create_publisher(Twist, 'x', 10)
        node.create_subscription(Twist, 'x', lambda m: values.append(m.linear.x), 10)

        def tick():
            message = Twist()
            message.linear.x = float(rt.rng.normal())
            publisher.publish(message)

        node.create_timer(0.01, tick)
        rt.run(until=0.5)
        rt.close()
        return values

    assert trace(3) == trace(3)
    assert trace(3) != trace(4)


def _descriptor(low, high, read_only=False):
    descriptor = msgs.get('rcl_interfaces/msg/ParameterDescriptor')()
    bounds = msgs.get('rcl_interfaces/msg/FloatingPointRange')(from_value=low, to_value=high,
                                                              step=0.0)
    descriptor.floating_point_range = [bounds]
    descriptor.read_only = read_only
    return descriptor


def test_parameters_follow_rclpy_rules():
    rt = Runtime()
    node = rt.create_node('n', parameter_overrides={'gain': 2.0, 'name': 'x', 'count': 3})
    assert node.get_parameter('use_sim_time').value is True
    assert node.declare_parameter('gain', 1.0, _descriptor(0.0, 5.0)).value == 2.0
    assert node.declare_parameter('name', 'y').value == 'x'
    with pytest.raises(InvalidParameterTypeException):
        node.declare_parameter('count', 1.0)  # an int override for a double parameter
    with pytest.raises(ParameterNotDeclaredException):
        node.get_parameter('nope')
    results = node.set_parameters([Parameter('gain', value=9.0), Parameter('gain', value=4.0),
                                   Parameter('gain', value=4)])
    assert [r.successful for r in results] == [False, True, False]
    assert 'out of range' in results[0].reason
    assert node.get_parameter('gain').value == 4.0
    node.declare_parameter('fixed', 1.0, _descriptor(0.0, 5.0, read_only=True))
    assert not node.set_parameters([Parameter('fixed', value=2.0)])[0].successful
    rt.close()


def test_out_of_range_override_is_rejected_at_declaration():
    rt = Runtime()
    node = rt.create_node('n', parameter_overrides={'gain': 7.0})
    with pytest.raises(InvalidParameterValueException, match='out of range'):
        node.declare_parameter('gain', 1.0, _descriptor(0.0, 5.0))
    rt.close()


def test_on_set_callbacks_can_veto(runtime):
    node = runtime.create_node('n')
    node.declare_parameter('gain', 1.0)
    result_cls = msgs.get('rcl_interfaces/msg/SetParametersResult')
    node.add_on_set_parameters_callback(
        lambda params: result_cls(successful=params[0].value < 3.0, reason='too big'))
    assert node.set_parameters([Parameter('gain', value=2.0)])[0].successful
    result = node.set_parameters([Parameter('gain', value=3.5)])[0]
    assert not result.successful and result.reason == 'too big'
    assert node.get_parameter('gain').value == 2.0


def test_logger_throttles_on_sim_time(runtime, caplog):
    node = runtime.create_node('n', namespace='robot')
    logger = node.get_logger()

    def tick():
        logger.warning('throttled', throttle_duration_sec=1.0)
        logger.info('once', once=True)
        logger.info('skipped', skip_first=True)

    node.create_timer(0.1, tick)
    with caplog.at_level(logging.INFO, logger='ismpc'):
        runtime.run(until=2.5)
    lines = [r.getMessage() for r in caplog.records]
    throttled = [line for line in lines if 'throttled' in line]
    assert throttled == ['[WARN] [0.100] [robot.n]: throttled',
                         '[WARN] [1.100] [robot.n]: throttled',
                         '[WARN] [2.100] [robot.n]: throttled']
    assert sum('once' in line for line in lines) == 1
    assert sum('skipped' in line for line in lines) == 24


def _stalled_pair(runtime, depth: int):
    """Node a publishes 1, 2, ... every 0.1 s; node b keeps what it receives and its ticks."""
    a, b = runtime.create_node('a'), runtime.create_node('b')
    publisher = a.create_publisher(Twist, 'x', 10)
    sent, got, ticks = [0], [], []

    def tick():
        sent[0] += 1
        msg = Twist()
        msg.linear.x = float(sent[0])
        publisher.publish(msg)
    a.create_timer(0.1, tick)
    b.create_subscription(Twist, 'x', lambda m: got.append((runtime.now_ns, m.linear.x)), depth)
    b.create_timer(0.25, lambda: ticks.append(runtime.now_ns))
    return got, ticks


def test_a_stalled_node_gets_nothing_then_its_queue_and_one_tick_per_timer(runtime):
    got, ticks = _stalled_pair(runtime, depth=3)
    runtime.stall('b', 0.35, 0.6)  # 0.35 s to 0.95 s
    runtime.run(until=1.5)
    ms = 1_000_000
    # before: every message; during: nothing; at 0.95 s the three its depth kept (7, 8, 9 of
    # the six sent meanwhile), then every one again
    assert got[:3] == [(100 * ms, 1.0), (200 * ms, 2.0), (300 * ms, 3.0)]
    assert got[3:6] == [(950 * ms, 7.0), (950 * ms, 8.0), (950 * ms, 9.0)]
    assert [v for _, v in got[6:]] == [10.0, 11.0, 12.0, 13.0, 14.0, 15.0]
    # its timer: due at 0.5 and 0.75 s, fires once at 0.95 s, then keeps its phase (1.0 s)
    assert ticks == [250 * ms, 950 * ms, 1000 * ms, 1250 * ms, 1500 * ms]


def test_the_other_nodes_go_on_during_a_stall(runtime):
    got, _ = _stalled_pair(runtime, depth=10)
    runtime.stall('a', 0.15, 0.3)  # the publisher: its 0.2, 0.3, 0.4 s ticks become one
    runtime.run(until=0.6)
    ms = 1_000_000
    assert got == [(100 * ms, 1.0), (450 * ms, 2.0), (500 * ms, 3.0), (600 * ms, 4.0)]


def test_a_stall_must_name_one_node_and_lie_ahead(runtime):
    runtime.create_node('a')
    with pytest.raises(GraphError, match='no single node'):
        runtime.stall('nobody', 1.0, 0.1)
    runtime.run(until=0.5)
    with pytest.raises(GraphError, match='future'):
        runtime.stall('a', 0.2, 0.1)
    with pytest.raises(GraphError, match='future'):
        runtime.stall('a', 1.0, 0.0)
