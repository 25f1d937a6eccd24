"""The gait_planner node's command: cmd_vel saturation, rate limit and timeout, its `~/reset`
service, the fall latch and the finiteness guard (fake planner, standalone runtime)."""

import logging
import math

from fake_planner import FakeConfig, FakePlanner
import numpy as np
import pytest

from ismpc_core.types import PlannerStatus
from ismpc_ros.nodes.gait_planner import GaitPlannerNode
from ismpc_ros.params.declaration import ParameterError
from ismpc_ros.runtime import Parameter
from ismpc_ros.wire import conversions, msgs

FALLEN, STOPPED = 5, 3


class _Teleop:
    """A cmd_vel publisher at 20 Hz while `command` is not None (None: silent)."""

    def __init__(self, runtime, command=(0.0, 0.0, 0.0)):
        self.node = runtime.create_node('teleop')
        self.command = command
        self.publisher = self.node.create_publisher(msgs.get('geometry_msgs/msg/Twist'),
                                                    'cmd_vel', 10)
        self.node.create_timer(0.05, self.publish)

    def publish(self):
        if self.command is None:
            return
        twist = msgs.get('geometry_msgs/msg/Twist')()
        twist.linear.x, twist.linear.y, twist.angular.z = (float(v) for v in self.command)
        self.publisher.publish(twist)


def _estimator(runtime, tilt=lambda t: 0.0, yaw=0.0, speed=lambda t: 0.0):
    """walk/com_state (CoM velocity speed(t) along x), odom (heading yaw) and the IMU's
    sensors/angle (torso pitched by tilt(t)) every 10 ms."""
    node = runtime.create_node('estimator')
    state = node.create_publisher(msgs.get('ismpc/msg/CoMState'), 'walk/com_state', 10)
    odom = node.create_publisher(msgs.get('nav_msgs/msg/Odometry'), 'odom', 10)
    angle = node.create_publisher(msgs.get('nao_lola_sensor_msgs/msg/Angle'), 'sensors/angle',
                                  10)

    def tick():
        t = runtime.now_ns * 1e-9
        state.publish(conversions.com_state_msg(t, 'odom', [0.05, 0.0, 0.26],
                                                [speed(t), 0.0, 0.0]))
        msg = msgs.get('nav_msgs/msg/Odometry')()
        msg.header = conversions.header(t, 'odom')
        msg.pose.pose.orientation = conversions.yaw_to_quaternion(yaw)
        odom.publish(msg)
        imu = msgs.get('nao_lola_sensor_msgs/msg/Angle')()
        imu.x, imu.y = 0.0, float(tilt(t))
        angle.publish(imu)
    node.create_timer(0.01, tick)


def _planner(runtime, **overrides):
    # no whole_body here: walk on cmd_vel at once unless a test waits for walk/ready
    overrides = {'wait_for_ready': False, **overrides}
    node = runtime.create_node('gait_planner', parameter_overrides=overrides)
    return GaitPlannerNode(node, config_cls=FakeConfig, planner_cls=FakePlanner)


def _references(planner, start=0.0, end=math.inf):
    fake = planner.planner
    return np.array([(t, r.vx, r.vy, r.wz) for (t, _), r in zip(fake.steps, fake.references)
                     if start <= t <= end])


def test_a_step_to_linear_x_100_ramps_to_the_forward_limit(runtime):
    _estimator(runtime)
    _Teleop(runtime, (100.0, 0.0, 0.0))
    planner = _planner(runtime)
    runtime.run(until=1.0)
    refs = _references(planner)
    # FakeConfig's max_forward_velocity 0.15 at the default 0.5 m/s^2: 0.3 s of ramp
    assert refs[:, 1].max() == 0.15 and np.all(refs[:, 2:] == 0.0)
    steps = np.diff(refs[:, 1])
    assert steps.max() == pytest.approx(0.5 * 0.01) and steps.min() >= 0.0
    # the first cmd_vel at 0.05 s (the teleop's first timer call): 0.15 at 0.05 + 0.3
    reached = refs[np.argmax(refs[:, 1] == 0.15), 0]
    assert reached == pytest.approx(0.35, abs=1e-6)


def test_three_saturated_axes_are_scaled_jointly(runtime):
    _estimator(runtime)
    _Teleop(runtime, (100.0, 100.0, 100.0))
    planner = _planner(runtime, max_linear_acceleration=100.0, max_angular_acceleration=100.0)
    runtime.run(until=0.5)
    vx, vy, wz = _references(planner)[-1, 1:]
    # each axis at its limit (FakeConfig's 0.15, 0.08, 0.6), then onto the p = 6 sphere
    np.testing.assert_allclose([vx / 0.15, vy / 0.08, wz / 0.6], 3 ** (-1 / 6))
    # off: the per-axis box
    planner.node.set_parameters([Parameter('velocity_limit_exponent', value=0.0)])
    runtime.run(until=0.6)
    np.testing.assert_allclose(_references(planner)[-1, 1:], [0.15, 0.08, 0.6])


def test_a_silent_teleop_stops_the_robot_after_the_timeout(runtime, caplog):
    _estimator(runtime)
    teleop = _Teleop(runtime, (0.1, 0.0, 0.0))
    planner = _planner(runtime)
    with caplog.at_level(logging.INFO, logger='ismpc'):
        runtime.run(until=1.0)
    assert _references(planner)[-1, 1] == 0.1
    assert not [r for r in caplog.records if 'cmd_vel' in r.getMessage()]  # nothing to say
    teleop.command = None  # the last cmd_vel was at 1.0 s
    with caplog.at_level(logging.INFO, logger='ismpc'):
        runtime.run(until=3.0)
    refs = _references(planner, 1.0)
    moving = refs[refs[:, 1] > 0.0, 0]
    assert moving.max() == pytest.approx(1.5, abs=1e-6)  # exactly the timeout: still 0.1
    assert np.all(refs[refs[:, 0] > 1.5 + 1e-6, 1] == 0.0)
    warnings = [r.getMessage() for r in caplog.records if 'no cmd_vel' in r.getMessage()]
    assert warnings == ['[WARN] [1.510] [gait_planner]: no cmd_vel for 0.50 s (cmd_vel_timeout): '
                        'the command is zero, stopping']
    # the timeout's stop is an urgent one (its closing step may stagger), only after it
    times = np.array([t for t, _ in planner.planner.steps])
    urgent = np.array(planner.planner.urgent)
    assert not urgent[times <= 1.5 + 1e-6].any() and urgent[times > 1.5 + 1e-6].all()
    teleop.command = (0.1, 0.0, 0.0)
    with caplog.at_level(logging.INFO, logger='ismpc'):
        runtime.run(until=4.0)
    assert _references(planner)[-1, 1] == pytest.approx(0.1)
    assert len([r for r in caplog.records if 'cmd_vel again' in r.getMessage()]) == 1
    assert not planner.planner.urgent[-1]


def test_a_zero_command_decelerates_at_its_limit_the_timeout_at_once(runtime):
    _estimator(runtime)
    teleop = _Teleop(runtime, (0.15, 0.0, 0.0))
    planner = _planner(runtime, max_linear_deceleration=0.5)
    runtime.run(until=1.0)
    teleop.command = (0.0, 0.0, 0.0)  # from 1.05 s
    runtime.run(until=2.0)
    refs = _references(planner, 1.0)
    # 0.15 m/s at 0.5 m/s^2: zero 0.3 s after the zero command
    assert refs[refs[:, 0] < 1.35 - 0.011, 1].min() > 0.0
    assert np.all(refs[refs[:, 0] > 1.35 + 0.011, 1] == 0.0)
    assert np.diff(refs[:, 1]).min() == pytest.approx(-0.5 * 0.01)
    assert not any(planner.planner.urgent)  # a zero command is a command: not an urgent stop
    teleop.command = (0.15, 0.0, 0.0)
    runtime.run(until=3.0)
    teleop.command = None  # the last cmd_vel at 3.0 s
    runtime.run(until=4.0)
    refs = _references(planner, 3.0)
    assert refs[refs[:, 0] <= 3.5 + 1e-6, 1].min() == 0.15
    assert np.all(refs[refs[:, 0] > 3.5 + 1e-6, 1] == 0.0)


def test_a_stream_of_nan_is_a_silent_teleop(runtime, caplog):
    _estimator(runtime)
    teleop = _Teleop(runtime, (0.1, 0.0, 0.0))
    planner = _planner(runtime)
    runtime.run(until=1.0)
    teleop.command = (math.nan, 0.0, 0.0)
    with caplog.at_level(logging.WARNING, logger='ismpc'):
        runtime.run(until=3.0)
    refs = _references(planner, 1.6)
    assert np.all(refs[:, 1] == 0.0)
    ignored = [r for r in caplog.records if 'ignoring cmd_vel' in r.getMessage()]
    assert 1 <= len(ignored) <= 3  # throttled: once a second


def test_command_parameters_are_checked(runtime):
    with pytest.raises(ParameterError, match='velocity_limit_exponent must be 0'):
        _planner(runtime, velocity_limit_exponent=0.5)
    other = runtime.__class__()
    planner = _planner(other)
    for name, value in (('cmd_vel_timeout', -1.0), ('max_linear_acceleration', -1.0),
                        ('velocity_limit_exponent', 0.9), ('fall_tilt', 0.0)):
        assert not planner.node.set_parameters([Parameter(name, value=value)])[0].successful
    assert planner.node.set_parameters([Parameter('cmd_vel_timeout', value=0.0)])[0].successful
    assert planner.shaper.timeout == 0.0
    other.close()


def _trigger(runtime, name='/gait_planner/reset'):
    caller = f'caller_{len(runtime.nodes)}'
    client = runtime.create_node(caller).create_client(msgs.service('std_srvs/srv/Trigger'),
                                                       name)
    return client.call(msgs.service('std_srvs/srv/Trigger').Request())


def test_reset_restarts_the_plan_from_the_latest_estimate_and_the_command_from_rest(runtime):
    _estimator(runtime, yaw=0.3)
    _Teleop(runtime, (0.1, 0.0, 0.0))
    planner = _planner(runtime)
    runtime.run(until=1.0)
    assert len(planner.planner.resets) == 1 and _references(planner)[-1, 1] == 0.1
    response = _trigger(runtime)
    assert response.success and 'restarts standing' in response.message
    runtime.run(until=2.0)
    assert len(planner.planner.resets) == 2
    assert planner.planner.resets[0][2] == 0.0  # the first start: initial_yaw
    time, com, yaw = planner.planner.resets[1]
    assert time == pytest.approx(1.01) and yaw == pytest.approx(0.3)  # the measured heading
    np.testing.assert_allclose(com, [0.05, 0.0])
    refs = _references(planner, 1.005, 1.5)
    assert refs[0, 1] == 0.0 and refs[-1, 1] == 0.1  # ramped up again


def test_after_reset_the_plan_restarts_only_once_the_robot_stands_still(runtime, caplog):
    # the estimate of a robot put back on its feet jumps: its velocity takes ~0.15 s to settle
    _estimator(runtime, speed=lambda t: 3.0 if 1.0 <= t < 1.3 else 0.0)
    planner = _planner(runtime)
    status = []
    runtime.create_node('probe').create_subscription(
        msgs.get('ismpc/msg/MpcStatus'), 'walk/mpc_status', status.append, 100)
    runtime.run(until=1.0)
    assert _trigger(runtime).success
    with caplog.at_level(logging.INFO, logger='ismpc'):
        runtime.run(until=2.0)
    assert len(planner.planner.resets) == 2
    assert planner.planner.resets[1][0] == pytest.approx(1.3)  # the first still estimate
    waiting = [s for s in status if 'stand still' in s.message]
    assert len(waiting) == 29 and all(s.status == s.NO_STATE for s in waiting)  # 1.01-1.29 s
    said = [r for r in caplog.records if 'waiting for the robot to stand still' in r.getMessage()]
    assert len(said) == 1


def test_a_fall_latches_fallen_until_reset_and_nothing_else_is_published(runtime, caplog):
    fallen = {'until': 2.0}
    _estimator(runtime, tilt=lambda t: 1.2 if 1.0 <= t < fallen['until'] else 0.0)
    planner = _planner(runtime)
    status = []
    probe = runtime.create_node('probe')
    probe.create_subscription(msgs.get('ismpc/msg/MpcStatus'), 'walk/mpc_status',
                              status.append, 100)
    refs = []
    probe.create_subscription(msgs.get('ismpc/msg/CoMState'), 'walk/com_ref', refs.append, 100)
    with caplog.at_level(logging.INFO, logger='ismpc'):
        runtime.run(until=3.0)
    codes = np.array([s.status for s in status])
    times = np.array([conversions.time_from_msg(s.header.stamp) for s in status])
    first = times[codes == FALLEN].min()
    assert 1.0 <= first <= 1.02
    assert np.all(codes[times >= first] == FALLEN)  # latched: the robot stood up at 2 s
    assert 'fallen: torso tilt 1.20 rad > fall_tilt 0.50 rad' in status[-1].message
    last_ref = max(conversions.time_from_msg(m.header.stamp) for m in refs)
    assert last_ref < first
    errors = [r for r in caplog.records if r.levelno >= logging.ERROR]
    assert len(errors) == 1 and 'has fallen' in errors[0].getMessage()
    assert _trigger(runtime).success
    runtime.run(until=4.0)
    assert status[-1].status == 0 and len(planner.planner.resets) == 2
    # a reset while it still lies: FALLEN again at the next tick
    fallen['until'] = 99.0
    runtime.run(until=4.5)
    planner.node.set_parameters([Parameter('fall_tilt', value=1.5)])  # (the tilt is 0 now)
    assert _trigger(runtime).success
    runtime.run(until=5.0)
    assert status[-1].status == 0


def test_a_non_finite_output_is_withheld(runtime, caplog):
    _estimator(runtime)
    planner = _planner(runtime)
    refs = []
    probe = runtime.create_node('probe')
    probe.create_subscription(msgs.get('ismpc/msg/CoMState'), 'walk/com_ref', refs.append, 100)
    status = []
    probe.create_subscription(msgs.get('ismpc/msg/MpcStatus'), 'walk/mpc_status',
                              status.append, 100)
    runtime.run(until=0.5)
    step = planner.planner.step

    def diverged(observation, reference, time, urgent=False):
        output = step(observation, reference, time, urgent=urgent)
        output.com_velocity = np.array([math.inf, 0.0, 0.0])
        return output
    planner.planner.step = diverged
    count = len(refs)
    with caplog.at_level(logging.WARNING, logger='ismpc'):
        runtime.run(until=2.5)
    assert len(refs) == count
    assert status[-1].status == STOPPED and 'com_velocity' in status[-1].message
    warned = [r for r in caplog.records if 'not finite' in r.getMessage()]
    assert len(warned) == 2  # once a second
    assert all(math.isfinite(m.velocity.x) for m in refs)
    planner.planner.status = PlannerStatus.OK


class _WholeBody:
    """walk/ready as the whole_body node publishes it (latched, on each change)."""

    def __init__(self, runtime, ready=False):
        from ismpc_ros.nodes import latched_qos
        self.node = runtime.create_node('whole_body')
        self.publisher = self.node.create_publisher(msgs.get('std_msgs/msg/Bool'), 'walk/ready',
                                                    latched_qos(self.node))
        self.set(ready)

    def set(self, ready):
        self.publisher.publish(msgs.get('std_msgs/msg/Bool')(data=ready))


def _statuses(runtime):
    status = []
    probe = runtime.create_node('status_probe')
    probe.create_subscription(msgs.get('ismpc/msg/MpcStatus'), 'walk/mpc_status',
                              status.append, 1000)
    return status


def _codes(status, start=0.0, end=math.inf):
    return {s.status for s in status
            if start <= conversions.time_from_msg(s.header.stamp) <= end}


def test_by_default_cmd_vel_is_not_walked_on_without_walk_ready(runtime, caplog):
    # `ros2 run ismpc gait_planner` on the robot without whole_body (or before it stands):
    # the robot is never walked, and the status says why
    _estimator(runtime)
    _Teleop(runtime, (0.1, 0.0, 0.0))
    planner = _planner(runtime, wait_for_ready=True)
    status = _statuses(runtime)
    with caplog.at_level(logging.INFO, logger='ismpc'):
        runtime.run(until=2.0)
    refs = _references(planner)
    assert len(refs) > 150 and np.all(refs[:, 1:] == 0.0)  # planned, standing
    assert _codes(status, 0.02) == {6}  # STANDING_UP
    assert 'no walk/ready received yet' in status[-1].message
    said = [r.getMessage() for r in caplog.records if 'walk/ready' in r.getMessage()]
    assert len(said) == 1 and 'planning standing' in said[0]


def test_the_default_waits_for_ready():
    from ismpc_ros.nodes.gait_planner import GaitPlannerNodeParameters
    assert GaitPlannerNodeParameters().wait_for_ready is True


def test_cmd_vel_is_walked_on_once_whole_body_is_ready_from_rest(runtime, caplog):
    _estimator(runtime)
    _Teleop(runtime, (0.1, 0.0, 0.0))
    planner = _planner(runtime, wait_for_ready=True)
    whole_body = _WholeBody(runtime, ready=False)
    status = _statuses(runtime)
    whole_body.node.create_timer(1.0, lambda: whole_body.set(True))  # ready at 1.0 s
    with caplog.at_level(logging.INFO, logger='ismpc'):
        runtime.run(until=1.0)
        assert np.all(_references(planner)[:, 1:] == 0.0)
        assert _codes(status, 0.02, 0.99) == {6}
        assert 'whole_body does not stand the robot (walk/ready false' in status[-1].message
        runtime.run(until=1.9)
    refs = _references(planner, 1.0)
    # ready at 1.0 s: the reference ramps from rest at max_linear_acceleration (0.5 m/s^2),
    # 0.1 m/s after 0.2 s, never a step
    assert np.diff(refs[:, 1]).max() == pytest.approx(0.5 * 0.01)
    assert refs[refs[:, 0] < 1.19, 1].max() < 0.1 and refs[-1, 1] == pytest.approx(0.1)
    assert _codes(status, 1.02, 1.9) == {0}
    said = [r.getMessage() for r in caplog.records if 'walk/ready' in r.getMessage()]
    assert len(said) == 2 and 'walking on cmd_vel' in said[1]


def test_readiness_lost_stands_the_plan_at_the_deceleration_limit(runtime):
    _estimator(runtime)
    _Teleop(runtime, (0.1, 0.0, 0.0))
    planner = _planner(runtime, wait_for_ready=True)
    whole_body = _WholeBody(runtime, ready=True)
    status = _statuses(runtime)
    runtime.run(until=1.0)
    assert _references(planner)[-1, 1] == pytest.approx(0.1)
    whole_body.set(False)  # a reset of whole_body: it ramps again
    runtime.run(until=2.0)
    refs = _references(planner, 1.0)
    assert np.diff(refs[:, 1]).min() == pytest.approx(-1.0 * 0.01)  # max_linear_deceleration
    assert np.all(refs[refs[:, 0] > 1.12, 1] == 0.0)
    assert _codes(status, 1.02, 2.0) == {6}
    # live: a planner told not to wait walks again
    planner.node.set_parameters([Parameter('wait_for_ready', value=False)])
    runtime.run(until=2.5)
    assert _references(planner)[-1, 1] == pytest.approx(0.1)
