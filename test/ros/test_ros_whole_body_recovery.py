"""The whole_body node's recovery: `~/reset`, the lifecycle's re-synchronisation, the fall
(low stiffness until reset) and its reasons logged at most once a second each."""

import logging

import numpy as np
import pytest
from test_ros_whole_body_node import PERIOD, RAMP, Robot, _collect, _node, _start

from ismpc_core.wholebody import RobotModel, WholeBodyStatus
from ismpc_ros.wire import conversions, msgs
from ismpc_sim_bridge import model as nao
from ismpc_sim_bridge.model.posture import standing_posture

TRACKING = (WholeBodyStatus.OK, WholeBodyStatus.SATURATED)


@pytest.fixture(scope='module')
def robot():
    return RobotModel.from_urdf(nao.urdf_path())


@pytest.fixture(scope='module')
def stand():
    return standing_posture(0.26)


def _imu(runtime, pitch):
    """sensors/angle every LoLA cycle, the torso pitched by pitch() [rad]."""
    node = runtime.create_node('imu')
    pub = node.create_publisher(msgs.get('nao_lola_sensor_msgs/msg/Angle'), 'sensors/angle', 10)

    def tick():
        msg = msgs.get('nao_lola_sensor_msgs/msg/Angle')()
        msg.x, msg.y = 0.0, float(pitch())
        pub.publish(msg)
    return node.create_timer(PERIOD, tick)


def _reset(runtime):
    trigger = msgs.service('std_srvs/srv/Trigger')
    client = runtime.create_node(f'caller_{len(runtime.nodes)}').create_client(
        trigger, '/whole_body/reset')
    return client.call(trigger.Request())


def _stiffness(message) -> float:
    return float(np.max(message.stiffnesses))


def test_each_reason_is_logged_at_most_once_a_second(runtime, robot, caplog):
    node = _node(runtime, robot)
    ticker = runtime.create_node('ticker')
    kinds = iter(range(10**6))

    def tick():  # two reasons alternating every cycle, as after a fall
        k = next(kinds)
        node._report('a' if k % 2 else 'b', f'reason {"a" if k % 2 else "b"} at cycle {k}')
    ticker.create_timer(PERIOD, tick)
    with caplog.at_level(logging.WARNING, logger='ismpc'):
        runtime.run(until=3.0)
    lines = [r.getMessage() for r in caplog.records]
    for kind in 'ab':
        times = [float(m.split('] [')[1]) for m in lines if f'reason {kind}' in m]
        assert len(times) == 3 and np.all(np.diff(times) >= 1.0 - 1e-9)


def test_an_implausible_reference_is_said_once_a_second_not_twice_a_cycle(runtime, robot, stand,
                                                                           caplog):
    node = _node(runtime, robot)
    _, _, _, planner = _start(runtime, robot, stand)
    runtime.run(until=0.5)
    publish = planner._pub_com.publish

    def absurd(msg):  # what the planner sent after a fall before it had a fall latch
        msg.velocity.x = 55.9
        publish(msg)
    planner._pub_com.publish = absurd
    with caplog.at_level(logging.WARNING, logger='ismpc'):
        runtime.run(until=2.5)
    assert node.last_status is WholeBodyStatus.HOLD_INVALID_REFERENCE
    lines = [r.getMessage() for r in caplog.records]
    assert len([m for m in lines if 'max_com_speed' in m]) == 2  # 0.5 s and 1.5 s
    # the controller's own hold on the same cause is not said again (it was, every cycle)
    assert not [m for m in lines if 'HOLD_INVALID_REFERENCE' in m]


def test_a_fall_lowers_the_stiffness_until_reset_then_it_ramps_again(runtime, robot, stand,
                                                                     caplog):
    node = _node(runtime, robot)
    positions, stiffnesses, sensors, _ = _start(runtime, robot, stand)
    tilt = {'pitch': 0.0}
    _imu(runtime, lambda: tilt['pitch'])
    runtime.run(until=0.5)
    assert node.last_status in TRACKING and _stiffness(stiffnesses[-1]) == 1.0
    tilt['pitch'] = 1.2  # lying
    lying = stand.copy()
    lying[0] += 0.3  # the measured joints move as the body lands
    sensors.override = lying
    count = len(stiffnesses)
    with caplog.at_level(logging.INFO, logger='ismpc'):
        runtime.run(until=1.5)
    assert node.fallen.startswith('torso tilt 1.20 rad')
    assert node.last_status is WholeBodyStatus.HOLD_FALLEN and node.last_status.holding
    after = [_stiffness(m) for m in stiffnesses[count:]]
    # fall_stiffness from the first joint state that has the new angle (the IMU's timer
    # fires after the robot's, so within one cycle)
    assert all(s == 0.0 for s in after[1:]) and len(after) > 50
    np.testing.assert_allclose(positions[-1].positions, robot.clamp(lying), atol=1e-6)
    errors = [r for r in caplog.records if r.levelno >= logging.ERROR]
    assert len(errors) == 1 and 'has fallen' in errors[0].getMessage()
    tilt['pitch'] = 0.0  # stood up (a sim/reset): still latched
    sensors.override = None
    runtime.run(until=2.0)
    assert node.fallen and _stiffness(stiffnesses[-1]) == 0.0
    response = _reset(runtime)
    assert response.success and 'ramping' in response.message
    count = len(stiffnesses)
    runtime.run(until=2.05)
    assert not node.fallen and not node.controller.initialised
    ramp = [_stiffness(m) for m in stiffnesses[count:]]
    # from initial_stiffness (no sensors/joint_stiffnesses here), holding the measured posture
    assert ramp[0] < 0.3 and np.all(np.diff(ramp) > 0.0)
    np.testing.assert_allclose(positions[-1].positions, stand, atol=1e-6)
    runtime.run(until=2.5)
    assert node.last_status in TRACKING and _stiffness(stiffnesses[-1]) == 1.0


def test_a_reset_while_the_robot_lies_detects_the_fall_again(runtime, robot, stand):
    node = _node(runtime, robot)
    _, stiffnesses, _, _ = _start(runtime, robot, stand)
    _imu(runtime, lambda: 1.2)
    runtime.run(until=0.5)
    assert node.fallen
    assert _reset(runtime).success
    runtime.run(until=0.6)
    assert node.fallen and _stiffness(stiffnesses[-1]) == 0.0


def test_reset_drops_a_hold_and_re_anchors_to_the_measured_robot(runtime, robot, stand):
    node = _node(runtime, robot)
    positions, _, _, planner = _start(runtime, robot, stand, step_at=0.8, step_to=None)
    planner.step_to = planner.right + np.array([0.5, 0.0])  # out of reach: a hold
    runtime.run(until=1.2)
    assert node.last_status is WholeBodyStatus.HOLD_UNREACHABLE_FOOTSTEP
    planner.step_at = None  # the planner was reset too: standing again
    assert _reset(runtime).success
    assert not node.controller.initialised
    runtime.run(until=1.3)
    # the ramp's hold first, then tracking the new plan from the measured joints
    np.testing.assert_allclose(positions[-1].positions, stand, atol=1e-6)
    runtime.run(until=1.6)
    assert node.last_status in TRACKING


def test_reset_of_an_inactive_node_commands_nothing(runtime, robot, stand):
    node = _node(runtime, robot, autostart=False)
    positions = _collect(runtime, '/effectors/joint_positions',
                         'nao_lola_command_msgs/msg/JointPositions')
    Robot(runtime, stand)
    runtime.run(until=0.2)
    response = _reset(runtime)
    assert response.success and 'inactive' in response.message
    runtime.run(until=0.4)
    assert positions == [] and not node.active


def test_lifecycle_activation_re_synchronises(runtime, robot, stand):
    node = _node(runtime, robot)
    node.manual_activation()
    node.activate()
    _, stiffnesses, _, _ = _start(runtime, robot, stand)
    tilt = {'pitch': 1.0}
    _imu(runtime, lambda: tilt['pitch'])
    runtime.run(until=0.3)
    assert node.fallen
    node.deactivate()
    tilt['pitch'] = 0.0
    runtime.run(until=0.4)
    assert not node.fallen and not node.controller.initialised  # forgotten
    node.activate()
    count = len(stiffnesses)
    runtime.run(until=0.8)
    assert node.last_status in TRACKING
    assert _stiffness(stiffnesses[count]) < 0.3  # ramped again


def test_the_fall_parameters_are_checked(runtime, robot):
    from ismpc_ros.params.declaration import ParameterError
    with pytest.raises(ParameterError, match='fall_tilt'):
        _node(runtime, robot, fall_tilt=0.0)
    node = _node(runtime.__class__(), robot, fall_stiffness=0.1)
    assert node.params.fall_stiffness == 0.1
    assert conversions.tilt_of_roll_pitch(0.3, 0.4) == pytest.approx(
        np.arccos(np.cos(0.3) * np.cos(0.4)))


def test_walk_ready_is_true_once_standing_false_after_a_fall_a_reset_or_deactivate(
        runtime, robot, stand):
    # the gait planner walks on cmd_vel only while walk/ready is true (its wait_for_ready)
    ready = []
    probe = runtime.create_node('ready_probe')  # (before the node: the runtime does not latch)
    probe.create_subscription(msgs.get('std_msgs/msg/Bool'), 'walk/ready',
                              lambda m: ready.append((runtime.now_ns * 1e-9, m.data)), 10)
    node = _node(runtime, robot, height_settle_duration=0.2)
    _start(runtime, robot, stand)
    tilt = {'pitch': 0.0}
    _imu(runtime, lambda: tilt['pitch'])
    ramp = (1.0 - 0.2) * RAMP  # from initial_stiffness 0.2, from the first joint state
    runtime.run(until=0.25)
    assert [r for _, r in ready] == [False]  # the ramp, then the blend (0.2 s)
    runtime.run(until=0.5)
    assert [r for _, r in ready] == [False, True]
    # at the first tracking step after the ramp and the blend
    assert PERIOD + ramp + 0.2 <= ready[1][0] <= PERIOD + ramp + 0.2 + 2 * PERIOD
    tilt['pitch'] = 1.2  # a fall
    runtime.run(until=0.7)
    assert [r for _, r in ready] == [False, True, False] and node.fallen
    tilt['pitch'] = 0.0
    runtime.run(until=0.8)
    assert len(ready) == 3  # still fallen: not ready until ~/reset
    assert _reset(runtime).success
    runtime.run(until=0.9)
    assert len(ready) == 3  # ramping again
    runtime.run(until=1.3)
    assert [r for _, r in ready][3:] == [True] and ready[3][0] >= 0.8 + ramp + 0.2
    node.deactivate()
    runtime.run(until=1.4)
    assert [r for _, r in ready][4:] == [False]
