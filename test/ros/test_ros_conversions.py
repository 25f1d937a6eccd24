"""Pure conversions between messages and ismpc_core.types."""

import dataclasses
import math

from fake_planner import FakeConfig, FakePlanner
import numpy as np
import pytest

from ismpc_core.errors import StateError
from ismpc_core.types import (
    Phase,
    PlannedFootstep,
    PlannerObservation,
    PlannerStatus,
    Side,
    VelocityReference,
)
from ismpc_ros.wire import conversions, msgs


def _output(status=PlannerStatus.OK, time=1.25):
    planner = FakePlanner(FakeConfig(horizon_steps=5))
    observation = PlannerObservation(com_position=np.array([0.1, -0.2]),
                                     com_velocity=np.zeros(2))
    planner.status = status
    return planner.step(observation, VelocityReference(vx=0.1), time)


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
    observation = conversions.observation_from_com_state(msg)
    np.testing.assert_allclose(observation.com_position, [0.1, 0.2])
    np.testing.assert_allclose(observation.com_velocity, [0.3, -0.1])
    assert observation.zmp is None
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


CDR_FRAMES = ['', 'a', 'od', 'odo', 'odom', 'base_', 'sole_l', 'odom_ff', 'x' * 13, 'é', '左足']


def _random_output(rng, base):
    """A planner output with random values, lengths and edge cases (NaN, inf, negative times,
    no footsteps, no predicted samples, a ZMP prediction shorter than the CoM's)."""
    def value():
        return float(rng.choice([rng.normal(), 0.0, -0.0, math.nan, math.inf, -math.inf,
                                 1e300, 5e-324], p=[0.6] + [0.4 / 7] * 7))

    def when():
        return float(rng.choice([rng.uniform(0.0, 5.0), 0.0, -1.0, -math.inf, math.inf,
                                 2.0 ** 31 + 0.5, 1.0000000005]))
    steps = [PlannedFootstep(Side(int(rng.integers(2))), np.array([value(), value()]),
                             float(rng.uniform(-4, 4)), when(), when())
             for _ in range(int(rng.integers(0, 7)))]
    samples = int(rng.integers(0, 31))
    times = np.sort(rng.uniform(-0.1, 3.0, samples))
    com = rng.normal(size=(samples, 2))
    zmp = rng.normal(size=(samples - int(rng.integers(2)) if samples else 0, 2))
    return dataclasses.replace(
        base, time=float(rng.choice([rng.uniform(0, 100), 0.0, 1e-10, 12.345678901])),
        com_position=np.array([value(), value(), float(rng.uniform(0.2, 0.3))]),
        com_velocity=np.array([value(), value(), 0.0]),
        com_acceleration=np.array([value(), value(), value()]),
        zmp=np.array([value(), value()]), phase=Phase(int(rng.integers(3))), footsteps=steps,
        prediction_times=times, com_prediction=com, zmp_prediction=zmp,
        status=PlannerStatus(int(rng.integers(4))), solve_time=value(), tick_time=value(),
        iterations=int(rng.integers(0, 4000)), cost=value(), stability_residual=value(),
        message=str(rng.choice(['', 'ok', 'QP failed: é', 'x' * int(rng.integers(20))])))


def test_cdr_functions_give_the_bytes_of_the_serialised_messages():
    rng = np.random.default_rng(3)
    base = _output()

    def serialized(message):
        return bytes(msgs.serialize(message))
    for index in range(300):
        output = _random_output(rng, base)
        frame = CDR_FRAMES[index % len(CDR_FRAMES)]
        stride = int(rng.integers(1, 8))
        tick = float(rng.uniform(0, 0.01))
        assert conversions.com_ref_cdr(output, frame) == serialized(
            conversions.com_ref_msg(output, frame))
        assert conversions.zmp_ref_cdr(output, frame) == serialized(
            conversions.zmp_ref_msg(output, frame))
        assert conversions.footstep_plan_cdr(output, frame) == serialized(
            conversions.footstep_plan_msg(output, frame))
        assert conversions.prediction_cdr(output, frame, stride) == tuple(
            serialized(m) for m in conversions.prediction_msgs(output, frame, stride))
        assert conversions.path_cdr(output.time, frame, output.prediction_times,
                                    output.zmp_prediction[:len(output.prediction_times)],
                                    z=0.1, stride=stride) == serialized(
            conversions.path_msg(output.time, frame, output.prediction_times,
                                 output.zmp_prediction[:len(output.prediction_times)], z=0.1,
                                 stride=stride))
        assert conversions.mpc_status_cdr(output, frame, tick) == serialized(
            conversions.mpc_status_msg(output, frame, tick))
        assert conversions.mpc_status_cdr(output, frame) == serialized(
            conversions.mpc_status_msg(output, frame))
        assert conversions.com_state_cdr(output.time, frame, output.com_position[:2],
                                         output.com_velocity) == serialized(
            conversions.com_state_msg(output.time, frame, output.com_position[:2],
                                      output.com_velocity))
        assert conversions.point_stamped_cdr(output.time, frame, output.com_position) == \
            serialized(conversions.point_stamped_msg(output.time, frame, output.com_position))


def test_cdr_functions_refuse_a_nan_time_like_the_messages():
    output = dataclasses.replace(_output(), time=math.nan)
    for function in (conversions.com_ref_cdr, conversions.zmp_ref_cdr,
                     conversions.footstep_plan_cdr, conversions.prediction_cdr,
                     conversions.mpc_status_cdr, conversions.com_ref_msg,
                     conversions.footstep_plan_msg, conversions.prediction_msgs):
        with pytest.raises(StateError, match='NaN'):
            function(output, 'odom')
    step = PlannedFootstep(Side.LEFT, np.zeros(2), 0.0, math.nan, 1.0)
    with pytest.raises(StateError, match='NaN'):
        conversions.footstep_plan_cdr(dataclasses.replace(_output(), footsteps=[step]), 'odom')


def test_never_is_documented_as_it_is_sent():
    # the contract (docs/interface.md) and the message's comment say what TIME_NEVER is on the
    # wire, in the numbers a user sees with `ros2 topic echo walk/footsteps`
    from pathlib import Path
    repo = Path(__file__).resolve().parents[2]
    sec, nanosec = conversions.TIME_NEVER
    assert (sec, nanosec) == (2147483647, 999999999)  # the largest builtin_interfaces/Time
    shown = f'{{sec: {sec}, nanosec: {nanosec}}}'
    assert shown in (repo / 'docs' / 'interface.md').read_text(encoding='utf-8')
    assert shown in (repo / 'msg_defs' / 'Footstep.msg').read_text(encoding='utf-8')
    # and a time beyond it is sent as never too (it cannot be told apart)
    assert (conversions.time_to_msg(3e9).sec, conversions.time_to_msg(3e9).nanosec) == \
        conversions.TIME_NEVER
