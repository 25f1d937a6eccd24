"""Pure conversions between messages and ismpc_core.types."""

import dataclasses
import math

from fake_planner import FakeConfig, FakePlanner
import numpy as np
import pytest

from ismpc_core.errors import StateError
from ismpc_core.types import (
    PlannedFootstep,
    PlannerObservation,
    PlannerStatus,
    Side,
    VelocityReference,
)
from ismpc_ros import conversions, msgs


def _output(status=PlannerStatus.OK, time=1.25):
    planner = FakePlanner(FakeConfig(horizon_steps=5))
    observation = PlannerObservation(com_position=np.array([0.1, -0.2]),
                                     com_velocity=np.zeros(2),
                                     reference=VelocityReference(vx=0.1))
    planner.status = status
    return planner.step(observation, time)


def test_time_round_trip_and_never():
    for t in (0.0, 1.5, 12.000000001, 1e6):
        assert conversions.time_from_msg(conversions.time_to_msg(t)) == pytest.approx(t,
                                                                                      abs=1e-9)
    never = conversions.time_to_msg(math.inf)
    assert (never.sec, never.nanosec) == conversions.TIME_NEVER
    assert conversions.time_from_msg(never) == math.inf
    assert conversions.time_to_msg(-1.0).sec == 0
    # the real planner marks a foot standing since before the plan with touchdown -inf
    since_ever = conversions.time_to_msg(-math.inf)
    assert (since_ever.sec, since_ever.nanosec) == (0, 0)
    with pytest.raises(StateError):
        conversions.time_to_msg(math.nan)


def test_twist_to_velocity_reference_rejects_non_finite():
    twist = conversions.twist_from_velocity_reference(VelocityReference(0.1, -0.05, 0.2))
    assert conversions.velocity_reference_from_twist(twist) == VelocityReference(0.1, -0.05,
                                                                                 0.2)
    for field, value in (('x', math.nan), ('y', math.inf)):
        bad = msgs.get('geometry_msgs/msg/Twist')()
        setattr(bad.linear, field, value)
        with pytest.raises(StateError, match=f'linear.{field}'):
            conversions.velocity_reference_from_twist(bad)
    bad = msgs.get('geometry_msgs/msg/Twist')()
    bad.angular.z = -math.inf
    with pytest.raises(StateError, match='angular.z'):
        conversions.velocity_reference_from_twist(bad)
    ignored = msgs.get('geometry_msgs/msg/Twist')()
    ignored.linear.z = math.nan  # not used by the walk: not an error
    assert conversions.velocity_reference_from_twist(ignored) == VelocityReference()


def test_com_state_to_observation():
    msg = conversions.com_state_msg(2.0, 'odom', [0.1, 0.2, 0.26], [0.3, -0.1, 0.0])
    assert msg.header.stamp.sec == 2 and msg.header.frame_id == 'odom'
    observation = conversions.observation_from_com_state(msg, VelocityReference(vx=0.1))
    np.testing.assert_allclose(observation.com_position, [0.1, 0.2])
    np.testing.assert_allclose(observation.com_velocity, [0.3, -0.1])
    assert observation.reference.vx == 0.1 and observation.zmp is None
    msg.velocity.y = math.nan
    with pytest.raises(StateError, match='velocity'):
        conversions.observation_from_com_state(msg)


def test_planner_output_to_references():
    output = _output()
    com_ref = conversions.com_ref_msg(output, 'odom')
    assert msgs.type_name(com_ref) == 'ismpc/msg/CoMState'
    assert conversions.time_from_msg(com_ref.header.stamp) == pytest.approx(1.25)
    assert (com_ref.position.x, com_ref.position.z) == pytest.approx((0.101, 0.26))
    zmp = conversions.zmp_ref_msg(output, 'odom')
    assert (zmp.point.x, zmp.point.y, zmp.point.z) == pytest.approx((0.101, -0.2, 0.0))


def test_footstep_plan_round_trip():
    output = _output()
    plan = conversions.footstep_plan_msg(output, 'odom')
    assert plan.phase == plan.DOUBLE_STANCE
    assert [s.side for s in plan.steps] == [0, 1]
    back = [conversions.footstep_from_msg(s) for s in plan.steps]
    for original, restored in zip(output.footsteps, back):
        assert restored.side == original.side
        np.testing.assert_allclose(restored.position, original.position)
        assert restored.touchdown == pytest.approx(original.touchdown, abs=1e-9)
        assert restored.liftoff == pytest.approx(original.liftoff, abs=1e-9)
    assert back[1].liftoff == math.inf


@pytest.mark.parametrize('yaw', [0.0, 0.4, -2.0, 3.1])
def test_yaw_quaternion_round_trip(yaw):
    step = PlannedFootstep(Side.LEFT, np.zeros(2), yaw, 0.0, 1.0)
    restored = conversions.footstep_from_msg(conversions.footstep_msg(step))
    assert restored.yaw == pytest.approx(yaw)


def test_prediction_paths_and_stride():
    output = _output()
    path = conversions.com_prediction_msg(output, 'odom')
    assert len(path.poses) == 5
    assert [conversions.time_from_msg(p.header.stamp) for p in path.poses] == pytest.approx(
        output.prediction_times)
    assert path.poses[0].pose.position.z == pytest.approx(0.26)
    assert path.poses[0].pose.orientation.w == 1.0
    strided = conversions.zmp_prediction_msg(output, 'odom', stride=2)
    assert len(strided.poses) == 3  # samples 0, 2, 4
    strided = conversions.zmp_prediction_msg(output, 'odom', stride=3)
    assert len(strided.poses) == 3  # samples 0, 3 and the last one, 4
    assert strided.poses[-1].pose.position.x == pytest.approx(output.zmp_prediction[-1, 0])


@pytest.mark.parametrize('stride', [1, 2, 3])
def test_prediction_msgs_are_the_two_paths(stride):
    output = _output()
    com, zmp = conversions.prediction_msgs(output, 'odom', stride)
    assert bytes(msgs.serialize(com)) == bytes(msgs.serialize(
        conversions.com_prediction_msg(output, 'odom', stride)))
    assert bytes(msgs.serialize(zmp)) == bytes(msgs.serialize(
        conversions.zmp_prediction_msg(output, 'odom', stride)))
    shorter = dataclasses.replace(output, zmp_prediction=output.zmp_prediction[:-1])
    _, zmp = conversions.prediction_msgs(shorter, 'odom', stride)  # its own stamps then
    assert bytes(msgs.serialize(zmp)) == bytes(msgs.serialize(
        conversions.zmp_prediction_msg(shorter, 'odom', stride)))


def test_mpc_status_and_hold():
    status = conversions.mpc_status_msg(_output(PlannerStatus.FALLBACK), 'odom', tick_time=0.003)
    assert status.status == status.FALLBACK
    assert status.tick_time == 0.003 and status.iterations == 5 and status.cost == 1.5
    hold = conversions.hold_status_msg(3.0, 'odom', 'no state')
    assert hold.status == hold.NO_STATE and hold.message == 'no state'
