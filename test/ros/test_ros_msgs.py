"""The message facade: rclpy-like classes from rosbags' typestore."""

import math

import numpy as np
import pytest

from ismpc_ros import msgs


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


def test_backend_is_rosbags_without_rclpy():
    try:
        import rclpy  # noqa: F401
    except ImportError:
        assert msgs.backend() == 'rosbags'
    else:
        pytest.skip('rclpy is installed: the rclpy backend is the default')
