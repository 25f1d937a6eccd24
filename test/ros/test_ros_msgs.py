"""The message facade: rclpy-like classes from rosbags' typestore."""

import math

import numpy as np
import pytest

from ismpc_ros.wire import msgs


def test_classes_are_default_constructible_and_nested():
    twist = msgs.get('geometry_msgs/msg/Twist')()
    assert twist.linear.x == 0.0 and twist.angular.z == 0.0
    twist.linear.x = 0.25
    assert twist.linear.x == 0.25
    path = msgs.get('nav_msgs/Path')()  # short form is accepted too
    assert path.poses == [] and path.header.frame_id == ''
    odom = msgs.get('nav_msgs/msg/Odometry')()
    assert odom.pose.covariance.shape == (36,)


def test_assignments_are_checked_like_rosidl():
    point = msgs.get('geometry_msgs/msg/Point')()
    with pytest.raises(msgs.MessageTypeError, match='must be a float'):
        point.x = 1  # rosidl's setter asserts isinstance(value, float)
    with pytest.raises(msgs.MessageTypeError, match='no field'):
        point.w = 1.0
    status = msgs.get('ismpc/msg/MpcStatus')()
    with pytest.raises(msgs.MessageTypeError, match=r'\[0, 255\]'):
        status.status = 256
    with pytest.raises(msgs.MessageTypeError, match='must be a geometry_msgs/msg/Point'):
        msgs.get('geometry_msgs/msg/Pose')().position = msgs.get('geometry_msgs/msg/Vector3')()
    with pytest.raises(msgs.MessageTypeError, match='must be a float'):
        msgs.get('geometry_msgs/msg/Point')(x=1)


def test_constants_and_type_names():
    status_cls = msgs.get('ismpc/msg/MpcStatus')
    assert (status_cls.OK, status_cls.FALLBACK, status_cls.STOPPED, status_cls.NO_STATE) == (
        0, 2, 3, 4)
    plan_cls = msgs.get('ismpc/msg/FootstepPlan')
    assert plan_cls.DOUBLE_STANCE == 2
    assert msgs.type_name(plan_cls()) == 'ismpc/msg/FootstepPlan'
    assert msgs.type_name(plan_cls) == 'ismpc/msg/FootstepPlan'


def test_round_trip_through_cdr_keeps_values_and_class():
    plan_cls = msgs.get('ismpc/msg/FootstepPlan')
    step_cls = msgs.get('ismpc/msg/Footstep')
    plan = plan_cls(phase=plan_cls.RIGHT_STANCE)
    step = step_cls(side=step_cls.RIGHT)
    step.pose.position.x = 0.1
    step.liftoff.sec = 3
    plan.steps = [step, step_cls()]
    back = msgs.deserialize(msgs.serialize(plan), plan_cls)
    assert type(back) is plan_cls
    assert back.phase == 1 and len(back.steps) == 2
    assert back.steps[0].pose.position.x == 0.1 and back.steps[0].liftoff.sec == 3
    back.steps[0].pose.position.y = 0.5  # deserialised objects are facades: still checked
    with pytest.raises(msgs.MessageTypeError):
        back.steps[0].pose.position.y = 1


def test_arrays_are_converted_and_length_checked():
    command = msgs.get('nao_lola_command_msgs/msg/JointPositions')(indexes=[7, 8],
                                                                   positions=[0.1, -0.2])
    assert command.indexes.dtype == np.uint8
    np.testing.assert_allclose(command.positions, [0.1, -0.2], rtol=1e-6)
    sensors = msgs.get('nao_lola_sensor_msgs/msg/JointPositions')()
    with pytest.raises(msgs.MessageTypeError, match='25 elements'):
        sensors.positions = [0.0] * 24
    back = msgs.deserialize(msgs.serialize(command), type(command))
    assert back.indexes.tolist() == [7, 8]


def test_unknown_types_and_names_are_errors():
    with pytest.raises(msgs.MessageTypeError, match='unknown message type'):
        msgs.get('ismpc/msg/Nope')
    with pytest.raises(msgs.MessageTypeError, match='not a message type name'):
        msgs.get('Twist')


def test_non_finite_floats_are_allowed_in_fields():
    status = msgs.get('ismpc/msg/MpcStatus')()
    status.cost = math.nan
    back = msgs.deserialize(msgs.serialize(status), type(status))
    assert math.isnan(back.cost)


def test_auto_backend_is_rclpy_only_with_the_suites_messages():
    # rclpy alone is not enough: without ismpc.msg the nodes could not build their messages
    try:
        import rclpy  # noqa: F401
    except ImportError:
        assert msgs._auto_backend() == 'rosbags'
        return
    from ismpc_ros.wire import ros_env
    assert msgs._auto_backend() == ('rclpy' if ros_env.activate() else 'rosbags')


def test_select_backend_refuses_unknown_names():
    with pytest.raises(msgs.MessageTypeError, match='unknown message backend'):
        msgs.select_backend('zenoh')


def test_serialize_matches_rosbags_byte_for_byte_as_sizes_grow():
    # msgs.serialize writes into a buffer sized from earlier messages of the type; a larger
    # message must fall back and still give rosbags' exact bytes.
    from ismpc_ros.wire import conversions
    store = msgs.typestore()
    rng = np.random.default_rng(3)
    messages = []
    for n in (0, 1, 3, 40, 2, 200):
        times = np.arange(n) * 0.01
        messages.append(conversions.path_msg(0.5, 'odom' * (n % 3 + 1), times,
                                             rng.normal(size=(n, 2))))
        plan = msgs.get('ismpc/msg/FootstepPlan')(phase=n % 3)
        plan.steps = [msgs.get('ismpc/msg/Footstep')(side=i % 2) for i in range(n % 7)]
        messages.append(plan)
        messages.append(msgs.get('ismpc/msg/MpcStatus')(message='x' * (n * 7), cost=1.5))
        messages.append(msgs.get('nao_lola_command_msgs/msg/JointPositions')(
            indexes=list(range(n % 26)), positions=rng.normal(size=n % 26)))
    mixed = conversions.path_msg(1.0, 'odom', [0.1, 0.2, 0.3], np.ones((3, 2)))
    mixed.poses[1].header.frame_id = 'base_link'  # not one frame: the generic serialiser
    messages.append(mixed)
    for frame in ('', 'map', 'odom_link'):  # every alignment phase of the per-pose layout
        messages.append(conversions.path_msg(2.0, frame, np.arange(5) * 0.1,
                                             rng.normal(size=(5, 2)), z=0.26))
    for message in messages:
        data = msgs.serialize(message)
        assert bytes(data) == bytes(store.serialize_cdr(message, message.__msgtype__))
        back = msgs.deserialize(data, type(message))
        assert bytes(msgs.serialize(back)) == bytes(data)


@pytest.fixture
def builders(monkeypatch):
    """Switch msgs.constructor between 'fast' (production) and 'strict' (tests) builders."""
    def use(mode: str) -> None:
        if mode == 'strict':
            monkeypatch.setenv(msgs.CHECKS_ENV, 'strict')
        else:
            monkeypatch.delenv(msgs.CHECKS_ENV, raising=False)
        msgs.constructor.cache_clear()
    yield use
    msgs.constructor.cache_clear()


def test_fast_and_strict_builders_make_the_same_messages(builders):
    from ismpc_core.types import PlannedFootstep, Side
    from ismpc_ros.wire import conversions

    def build():
        times = np.arange(7) * 0.01
        return [conversions.com_state_msg(1.25, 'odom', [0.1, -0.2, 0.26], [0.3, 0.0, 0.0]),
                conversions.point_stamped_msg(2.0, 'odom', [0.5, 0.25]),
                conversions.path_msg(0.5, 'odom', times, np.column_stack([times, -times]),
                                     z=0.26, stride=3),
                conversions.footstep_msg(PlannedFootstep(Side.RIGHT, np.array([0.1, -0.05]),
                                                         0.3, -math.inf, math.inf))]
    builders('strict')
    strict = build()
    with pytest.raises(msgs.MessageTypeError, match='must be a float'):
        msgs.constructor('geometry_msgs/msg/Point')(1, 2.0, 3.0)  # rosidl would assert too
    builders('fast')
    fast = build()
    point = msgs.constructor('geometry_msgs/msg/Point')(1.0, 2.0, 3.0)
    assert type(point) is msgs.get('geometry_msgs/msg/Point') and point.z == 3.0
    with pytest.raises(msgs.MessageTypeError):
        point.x = 1  # built unchecked, still checked afterwards
    for a, b in zip(strict, fast):
        assert type(a) is type(b)
        assert bytes(msgs.serialize(a)) == bytes(msgs.serialize(b))
