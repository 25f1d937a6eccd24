"""The whole_body node in the standalone runtime: feed messages, check the commands."""

import logging
import math

import numpy as np
import pytest

from ismpc_core.types import PlannedFootstep, Side
from ismpc_core.wholebody import LOLA_JOINT_NAMES, RobotModel, WholeBodyStatus
from ismpc_ros.nodes.whole_body import (
    WholeBodyNode,
    joint_positions_from_joint_state,
    reference_from_msgs,
)
from ismpc_ros.params.declaration import ParameterError
from ismpc_ros.wire import conversions, msgs
from ismpc_sim_bridge import model as nao
from ismpc_sim_bridge.model.posture import standing_posture

PERIOD = 0.012  # [s] LoLA cycle
RAMP = 0.096   # [s] 8 cycles


@pytest.fixture(scope='module')
def robot():
    return RobotModel.from_urdf(nao.urdf_path())


@pytest.fixture(scope='module')
def stand():
    return standing_posture(0.26)


def _node(runtime, robot, **overrides):
    # these robots publish no sensors/joint_stiffnesses: ramp from initial_stiffness at once
    # (the wait for a reported stiffness is tested on its own below)
    params = {'ramp_duration': RAMP, 'initial_stiffness': 0.2, 'stiffness_timeout': 0.0,
              **overrides}
    return WholeBodyNode(runtime.create_node('whole_body', parameter_overrides=params),
                         model=robot)


def _collect(runtime, topic, type_name):
    received = []
    node = runtime.create_node('probe_' + topic.strip('/').replace('/', '_'))
    node.create_subscription(msgs.get(type_name), topic, received.append, 100)
    return received


class Robot:
    """Publishes joint_states every LoLA cycle (the posture, or what `joints()` returns)."""

    def __init__(self, runtime, posture, topic='joint_states'):
        self.runtime = runtime
        self.posture = np.array(posture, dtype=float)
        self.override = None
        node = runtime.create_node('robot')
        if topic == 'joint_states':
            self._pub = node.create_publisher(msgs.get('sensor_msgs/msg/JointState'),
                                              'joint_states', 10)
        else:
            self._pub = node.create_publisher(
                msgs.get('nao_lola_sensor_msgs/msg/JointPositions'), topic, 10)
        self.topic = topic
        self.timer = node.create_timer(PERIOD, self.tick)

    def tick(self):
        values = self.posture if self.override is None else self.override
        if self.topic == 'joint_states':
            msg = msgs.get('sensor_msgs/msg/JointState')()
            msg.header = conversions.header(self.runtime.now_ns * 1e-9, '')
            msg.name = list(LOLA_JOINT_NAMES)
            msg.position = np.asarray(values, dtype=np.float64)
        else:
            msg = msgs.get('nao_lola_sensor_msgs/msg/JointPositions')()
            msg.positions = np.asarray(values, dtype=np.float32)
        self._pub.publish(msg)


class Planner:
    """Publishes walk/com_ref and walk/footsteps every 10 ms: a standing plan or a step."""

    def __init__(self, runtime, robot, stand, step_at=None, step_to=None, lag=0.0,
                 lead=0.01):
        self.runtime = runtime
        self.lag = lag
        self.lead = lead
        left, right, com = robot.soles_and_com_in_torso(stand)
        # odom = the torso frame shifted down so the soles are on the ground
        z0 = -left[2, 3]
        self.left = left[0:2, 3].copy()
        self.right = right[0:2, 3].copy()
        self.com = np.array([com[0], com[1], com[2] + z0])
        self.step_at, self.step_to = step_at, step_to
        node = runtime.create_node('planner')
        self._pub_com = node.create_publisher(msgs.get('ismpc/msg/CoMState'), 'walk/com_ref', 10)
        self._pub_plan = node.create_publisher(msgs.get('ismpc/msg/FootstepPlan'),
                                               'walk/footsteps', 10)
        self.timer = node.create_timer(0.01, self.tick)

    def footsteps(self):
        never = math.inf
        if self.step_at is None:
            return [PlannedFootstep(Side.LEFT, self.left, 0.0, 0.0, never),
                    PlannedFootstep(Side.RIGHT, self.right, 0.0, 0.0, never)]
        # the right foot steps to step_to between step_at and step_at + 0.3 s
        return [PlannedFootstep(Side.LEFT, self.left, 0.0, 0.0, never),
                PlannedFootstep(Side.RIGHT, self.right, 0.0, 0.0, self.step_at),
                PlannedFootstep(Side.RIGHT, np.asarray(self.step_to), 0.0, self.step_at + 0.3,
                                never)]

    def tick(self):
        t = max(0.0, self.runtime.now_ns * 1e-9 - self.lag)
        # the CoM over the left foot while the right one steps
        com = self.com.copy()
        if self.step_at is not None:
            s = min(max((t - (self.step_at - 0.5)) / 0.4, 0.0), 1.0)
            com[1] += (self.left[1] - com[1]) * 0.8 * s
        self._pub_com.publish(conversions.com_state_msg(t, 'odom', com, [0.0, 0.0, 0.0]))
        plan = msgs.get('ismpc/msg/FootstepPlan')()
        plan.header = conversions.header(t, 'odom')
        plan.phase = 2
        plan.steps = [conversions.footstep_msg(s) for s in self.footsteps()]
        self._pub_plan.publish(plan)


def _start(runtime, robot, stand, **planner_kwargs):
    positions = _collect(runtime, '/effectors/joint_positions',
                         'nao_lola_command_msgs/msg/JointPositions')
    stiffnesses = _collect(runtime, '/effectors/joint_stiffnesses',
                           'nao_lola_command_msgs/msg/JointStiffnesses')
    sensors = Robot(runtime, stand)
    planner = Planner(runtime, robot, stand, **planner_kwargs)
    return positions, stiffnesses, sensors, planner


def test_ramps_stiffness_holding_the_posture_then_commands_all_joints(runtime, robot, stand):
    node = _node(runtime, robot)
    positions, stiffnesses, _, _ = _start(runtime, robot, stand)
    runtime.run(until=RAMP - 1e-6)
    ramp = [float(m.stiffnesses[0]) for m in stiffnesses]
    assert ramp[0] == pytest.approx(0.2, abs=1e-6)
    assert all(b >= a - 1e-7 for a, b in zip(ramp, ramp[1:])) and ramp[-1] < 1.0
    for msg in positions:  # the measured posture, held
        np.testing.assert_allclose(msg.positions, stand, atol=1e-6)
    runtime.run(until=0.5)
    assert node.last_status in (WholeBodyStatus.OK, WholeBodyStatus.SATURATED)
    assert node.height.started  # the CoM height blends from the measured one
    last = positions[-1]
    assert list(last.indexes) == list(range(25)) and len(last.positions) == 25
    assert float(stiffnesses[-1].stiffnesses[0]) == pytest.approx(1.0)
    # one command per joint state (83.3 Hz)
    assert len(positions) == pytest.approx(0.5 / PERIOD, abs=1)


def test_ramp_starts_from_the_reported_stiffness(runtime, robot, stand):
    node = _node(runtime, robot, initial_stiffness=0.0)
    stiffnesses = _collect(runtime, '/effectors/joint_stiffnesses',
                           'nao_lola_command_msgs/msg/JointStiffnesses')
    source = runtime.create_node('bridge')
    pub = source.create_publisher(msgs.get('nao_lola_sensor_msgs/msg/JointStiffnesses'),
                                  'sensors/joint_stiffnesses', 10)
    msg = msgs.get('nao_lola_sensor_msgs/msg/JointStiffnesses')()
    msg.stiffnesses = np.full(25, 0.6, dtype=np.float32)
    pub.publish(msg)
    runtime.run(until=0.001)
    Robot(runtime, stand)
    runtime.run(until=0.05)
    assert node.active
    assert float(stiffnesses[0].stiffnesses[0]) == pytest.approx(0.6, abs=1e-6)


def _stiffness_publisher(runtime):
    source = runtime.create_node('bridge')
    pub = source.create_publisher(msgs.get('nao_lola_sensor_msgs/msg/JointStiffnesses'),
                                  'sensors/joint_stiffnesses', 10)

    def publish(value):
        msg = msgs.get('nao_lola_sensor_msgs/msg/JointStiffnesses')()
        msg.stiffnesses = np.full(25, value, dtype=np.float32)
        pub.publish(msg)
    return publish


def test_waits_for_the_reported_stiffness_that_arrives_after_the_joint_states(
        runtime, robot, stand):
    # Under DDS the topics of one LoLA cycle arrive in any order: a stiffness reported a few
    # cycles after the first joint state is still the ramp's start, never initial_stiffness.
    node = _node(runtime, robot, initial_stiffness=0.0, stiffness_timeout=0.1)
    stiffnesses = _collect(runtime, '/effectors/joint_stiffnesses',
                           'nao_lola_command_msgs/msg/JointStiffnesses')
    positions = _collect(runtime, '/effectors/joint_positions',
                         'nao_lola_command_msgs/msg/JointPositions')
    Robot(runtime, stand)
    runtime.run(until=0.05)
    assert stiffnesses == [] and positions == [] and not node.active
    _stiffness_publisher(runtime)(1.0)   # the robot stands stiff
    runtime.run(until=0.1)
    assert node.active
    assert float(stiffnesses[0].stiffnesses[0]) == pytest.approx(1.0, abs=1e-6)


def test_ramps_from_initial_stiffness_when_none_is_reported_in_time(runtime, robot, stand):
    node = _node(runtime, robot, initial_stiffness=0.3, stiffness_timeout=0.1)
    stiffnesses = _collect(runtime, '/effectors/joint_stiffnesses',
                           'nao_lola_command_msgs/msg/JointStiffnesses')
    Robot(runtime, stand)
    runtime.run(until=0.09)
    assert stiffnesses == [] and not node.active
    runtime.run(until=0.2)
    assert node.active
    assert float(stiffnesses[0].stiffnesses[0]) == pytest.approx(0.3, abs=1e-6)


def test_manual_activation_before_any_joint_state_commands_nothing_until_measured(
        runtime, robot, stand):
    # a lifecycle `activate` that comes before the robot is up (the 0.2 s fall under
    # ros2 launch): armed, but no stiffness is commanded from an unmeasured value
    node = _node(runtime, robot, stiffness_timeout=0.1)
    node.manual_activation()
    stiffnesses = _collect(runtime, '/effectors/joint_stiffnesses',
                           'nao_lola_command_msgs/msg/JointStiffnesses')
    node.activate()
    runtime.run(until=0.3)
    assert stiffnesses == []
    report = _stiffness_publisher(runtime)
    report(0.9)
    Robot(runtime, stand)
    runtime.run(until=0.35)
    assert stiffnesses and float(stiffnesses[0].stiffnesses[0]) == pytest.approx(0.9, abs=1e-6)


def test_autostart_goes_through_the_activation_request(runtime, robot, stand):
    # what the lifecycle wrapper installs: the transition, which then calls activate()
    node = _node(runtime, robot)
    calls = []

    def request():
        calls.append(runtime.now_ns)
        node.activate()
    node.activation_request = request
    Robot(runtime, stand)
    runtime.run(until=0.1)
    assert len(calls) == 1 and node.active


def test_tracks_a_step_and_the_foot_lands_where_planned(runtime, robot, stand):
    node = _node(runtime, robot)
    positions, _, _, planner = _start(runtime, robot, stand, step_at=0.7,
                                      step_to=None)
    planner.step_to = planner.right + np.array([0.03, 0.0])
    runtime.run(until=1.3)
    assert node.last_status in (WholeBodyStatus.OK, WholeBodyStatus.SATURATED)
    joints = np.asarray(positions[-1].positions, dtype=float)
    left, right, _ = robot.soles_and_com_in_torso(joints)
    # the right sole moved 3 cm forward relative to the left one, both flat
    before_l, before_r, _ = robot.soles_and_com_in_torso(stand)
    moved = (right[0:3, 3] - left[0:3, 3]) - (before_r[0:3, 3] - before_l[0:3, 3])
    np.testing.assert_allclose(moved, [0.03, 0.0, 0.0], atol=2e-3)
    assert node.phase is not None


def test_lola_joint_positions_input(runtime, robot, stand):
    node = _node(runtime, robot, joint_input='sensors/joint_positions')
    positions = _collect(runtime, '/effectors/joint_positions',
                         'nao_lola_command_msgs/msg/JointPositions')
    Robot(runtime, stand, topic='sensors/joint_positions')
    Planner(runtime, robot, stand)
    runtime.run(until=0.3)
    assert node.last_status in (WholeBodyStatus.OK, WholeBodyStatus.SATURATED)
    np.testing.assert_allclose(positions[-1].positions, stand, atol=0.02)


def test_nan_joint_state_holds_and_reports(runtime, robot, stand, caplog):
    node = _node(runtime, robot)
    positions, _, sensors, _ = _start(runtime, robot, stand)
    runtime.run(until=0.3)
    good = np.asarray(positions[-1].positions, dtype=float)
    bad = stand.copy()
    bad[9] = np.nan
    sensors.override = bad
    with caplog.at_level(logging.WARNING, logger='ismpc'):
        runtime.run(until=1.5)
    assert node.last_status is WholeBodyStatus.HOLD_INVALID_JOINT_STATE
    np.testing.assert_allclose(positions[-1].positions, good, atol=1e-6)
    assert all(np.all(np.isfinite(m.positions)) for m in positions)
    warnings = [r for r in caplog.records if 'HOLD_INVALID_JOINT_STATE' in r.getMessage()]
    assert 1 <= len(warnings) <= 2  # throttled to once per second
    sensors.override = None
    runtime.run(until=1.6)
    assert node.last_status in (WholeBodyStatus.OK, WholeBodyStatus.SATURATED)


def test_nan_before_activation_waits(runtime, robot, stand):
    node = _node(runtime, robot)
    positions = _collect(runtime, '/effectors/joint_positions',
                         'nao_lola_command_msgs/msg/JointPositions')
    sensors = Robot(runtime, stand)
    sensors.override = np.full(25, np.nan)
    runtime.run(until=0.2)
    assert not node.active and positions == []
    sensors.override = None
    runtime.run(until=0.3)
    assert node.active and positions


def test_stale_reference_holds_then_resumes(runtime, robot, stand, caplog):
    node = _node(runtime, robot)
    positions, _, _, planner = _start(runtime, robot, stand)
    runtime.run(until=0.3)
    planner.timer.cancel()
    with caplog.at_level(logging.WARNING, logger='ismpc'):
        runtime.run(until=0.4)
    assert node.last_status is WholeBodyStatus.HOLD_STALE_REFERENCE
    assert any('STALE' in r.getMessage() for r in caplog.records)
    held = np.asarray(positions[-1].positions)
    np.testing.assert_allclose(positions[-2].positions, held)
    planner.timer.reset()
    runtime.run(until=0.45)
    assert node.last_status in (WholeBodyStatus.OK, WholeBodyStatus.SATURATED)


def test_reference_stamped_too_far_in_the_past_is_stale(runtime, robot, stand):
    node = _node(runtime, robot)
    _start(runtime, robot, stand, lag=0.06)
    runtime.run(until=0.3)
    assert node.last_status is WholeBodyStatus.HOLD_STALE_REFERENCE


def test_reference_within_the_age_limit_is_tracked(runtime, robot, stand):
    node = _node(runtime, robot)
    _start(runtime, robot, stand, lag=0.03)
    runtime.run(until=0.3)
    assert node.last_status in (WholeBodyStatus.OK, WholeBodyStatus.SATURATED)


def test_unreachable_footstep_holds_and_reports(runtime, robot, stand, caplog):
    node = _node(runtime, robot)
    positions, _, _, planner = _start(runtime, robot, stand, step_at=0.8, step_to=None)
    planner.step_to = planner.right + np.array([0.5, 0.0])  # half a metre: out of reach
    runtime.run(until=0.3)
    with caplog.at_level(logging.WARNING, logger='ismpc'):
        runtime.run(until=1.2)
    assert node.last_status is WholeBodyStatus.HOLD_UNREACHABLE_FOOTSTEP
    assert any('reachable' in r.getMessage() for r in caplog.records)
    # the feet never left the ground: both soles flat at their initial relative pose
    joints = np.asarray(positions[-1].positions, dtype=float)
    left, right, _ = robot.soles_and_com_in_torso(joints)
    before_l, before_r, _ = robot.soles_and_com_in_torso(stand)
    np.testing.assert_allclose(right[0:3, 3] - left[0:3, 3],
                               before_r[0:3, 3] - before_l[0:3, 3], atol=1e-3)


def test_no_reference_holds_the_ramp_posture(runtime, robot, stand):
    node = _node(runtime, robot)
    positions = _collect(runtime, '/effectors/joint_positions',
                         'nao_lola_command_msgs/msg/JointPositions')
    Robot(runtime, stand)
    runtime.run(until=0.5)
    assert node.last_status is WholeBodyStatus.HOLD_NO_REFERENCE
    np.testing.assert_allclose(positions[-1].positions, stand, atol=1e-6)


def test_autostart_off_waits_for_activate(runtime, robot, stand):
    node = _node(runtime, robot, autostart=False)
    positions = _collect(runtime, '/effectors/joint_positions',
                         'nao_lola_command_msgs/msg/JointPositions')
    Robot(runtime, stand)
    Planner(runtime, robot, stand)
    runtime.run(until=0.2)
    assert positions == [] and not node.active
    node.activate()
    runtime.run(until=0.5)
    assert node.active and node.last_status in (WholeBodyStatus.OK, WholeBodyStatus.SATURATED)


def test_lifecycle_hooks_activate_deactivate_and_ramp_again(runtime, robot, stand):
    """What the rclpy lifecycle wrapper calls: manual_activation on configure (autostart
    ignored from then on), activate() and deactivate() on the transitions."""
    node = _node(runtime, robot)            # autostart true, as in config/whole_body.yaml
    node.manual_activation()
    positions = _collect(runtime, '/effectors/joint_positions',
                         'nao_lola_command_msgs/msg/JointPositions')
    stiffnesses = _collect(runtime, '/effectors/joint_stiffnesses',
                           'nao_lola_command_msgs/msg/JointStiffnesses')
    Robot(runtime, stand)
    Planner(runtime, robot, stand)
    runtime.run(until=0.2)
    assert positions == [] and not node.active      # joint states alone do not activate
    node.activate()
    runtime.run(until=0.5)
    assert node.active and positions
    node.deactivate()
    count = len(positions)
    runtime.run(until=0.7)
    assert len(positions) <= count + 1 and not node.active   # at most the cycle in flight
    before = len(stiffnesses)
    node.activate()                                     # the ramp starts again from low
    runtime.run(until=0.75)
    ramped = [float(np.max(m.stiffnesses)) for m in stiffnesses[before:]]
    assert ramped and ramped[0] < 1.0


def test_bad_parameter_is_refused(runtime, robot):
    with pytest.raises(ParameterError, match='max_reference_age'):
        _node(runtime, robot, max_reference_age=-1.0)
    with pytest.raises(ParameterError, match='joint_input'):
        WholeBodyNode(runtime.create_node('wb2', parameter_overrides={'joint_input': 'x'}),
                      model=robot)


def test_joint_state_by_name_and_missing_joints():
    msg = msgs.get('sensor_msgs/msg/JointState')()
    names = list(reversed(LOLA_JOINT_NAMES)) + ['RHipYawPitch']
    msg.name = names
    msg.position = np.arange(26, dtype=np.float64)
    joints = joint_positions_from_joint_state(msg)
    assert joints[0] == 24.0 and joints[24] == 0.0  # reordered by name, extra ignored
    msg.name = names[:-2]
    msg.position = np.arange(24, dtype=np.float64)
    assert np.isnan(joint_positions_from_joint_state(msg)).sum() == 1
    msg.position = np.arange(3, dtype=np.float64)
    assert np.all(np.isnan(joint_positions_from_joint_state(msg)))


def test_reference_time_is_the_older_stamp_and_the_com_moves_back():
    com = conversions.com_state_msg(1.0, 'odom', [0.1, 0.0, 0.26], [0.2, 0.0, 0.0])
    plan = msgs.get('ismpc/msg/FootstepPlan')()
    plan.header = conversions.header(0.98, 'odom')
    plan.steps = [conversions.footstep_msg(PlannedFootstep(Side.LEFT, np.array([0.0, 0.05]),
                                                           0.0, 0.5, math.inf))]
    reference = reference_from_msgs(com, plan, 0.01)
    assert reference.time == pytest.approx(0.98)
    # CoM for 1.01 s was 0.1 m: at 0.98 s, 0.03 s earlier at 0.2 m/s
    np.testing.assert_allclose(reference.com_position, [0.094, 0.0, 0.26])
    assert reference.footsteps[0].liftoff == math.inf


def test_imu_angle_feeds_the_tilt_compensation(runtime, robot, stand):
    node = _node(runtime, robot, **{'controller.tilt_compensation_gain': 1.0})
    _start(runtime, robot, stand)
    imu = runtime.create_node('imu')
    pub = imu.create_publisher(msgs.get('nao_lola_sensor_msgs/msg/Angle'), 'sensors/angle', 10)

    def tick():
        msg = msgs.get('nao_lola_sensor_msgs/msg/Angle')()
        msg.x, msg.y = 0.04, 0.0
        pub.publish(msg)

    timer = imu.create_timer(PERIOD, tick)
    runtime.run(until=1.0)
    assert node.last_status in (WholeBodyStatus.OK, WholeBodyStatus.SATURATED)
    q = node.controller.configuration
    rotation = _torso_rotation(robot, q)
    assert math.atan2(rotation[2, 1], rotation[2, 2]) == pytest.approx(0.04, abs=3e-3)
    timer.cancel()  # an old angle is ignored: back upright
    runtime.run(until=2.0)
    rotation = _torso_rotation(robot, node.controller.configuration)
    assert math.atan2(rotation[2, 1], rotation[2, 2]) == pytest.approx(0.0, abs=3e-3)


def test_gyro_feeds_the_ankle_roll_damper(runtime, robot, stand):
    node = _node(runtime, robot, **{'controller.ankle_roll_damping': 0.05})
    _start(runtime, robot, stand)
    imu = runtime.create_node('imu')
    pub = imu.create_publisher(msgs.get('nao_lola_sensor_msgs/msg/Gyroscope'),
                               'sensors/gyroscope', 10)

    def tick():
        msg = msgs.get('nao_lola_sensor_msgs/msg/Gyroscope')()
        msg.x, msg.y, msg.z = 0.4, -0.3, 0.1
        pub.publish(msg)

    timer = imu.create_timer(PERIOD, tick)
    runtime.run(until=1.0)
    assert node.last_status in (WholeBodyStatus.OK, WholeBodyStatus.SATURATED)
    ik = robot.joint_positions(node.controller.configuration)
    offset = node.last_command - ik
    rolls = [LOLA_JOINT_NAMES.index(n) for n in ('LAnkleRoll', 'RAnkleRoll')]
    # standing: both feet in contact, each ankle roll 0.05 s x 0.4 rad/s more, nothing else
    np.testing.assert_allclose(offset[rolls], 0.02, atol=1e-6)
    np.testing.assert_allclose(np.delete(offset, rolls), 0.0, atol=1e-9)
    timer.cancel()  # an old rate is ignored: no damping
    runtime.run(until=2.0)
    np.testing.assert_allclose(node.last_command,
                               robot.joint_positions(node.controller.configuration), atol=1e-9)


def _torso_rotation(robot, q):
    import pinocchio as pin
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    return data.oMf[robot.torso].rotation


def test_on_sim_time_a_stale_clock_reads_the_last_joint_states_stamp(robot, stand):
    # after a SIGSTOP under rclpy the joint states (reliable) came before the next /clock
    # (best effort, depth 1): the node clock still read the stall's start, 0.3 s back, and
    # the controller held on a plan "stamped 0.204 s after the node clock"
    from ismpc_ros.runtime import Runtime
    runtime = Runtime()
    Robot(runtime, stand)
    node = _node(runtime, robot)
    runtime.run(until=0.5)
    clock = node._clock.now().nanoseconds
    assert 0 < clock - node._sample_ns <= PERIOD * 1e9  # (the last cycle's stamp)
    node._sample_ns = clock + 300_000_000  # a stamp 0.3 s ahead of this node's clock
    assert node._now() == pytest.approx(clock * 1e-9)  # wall clock (the robot): the clock
    node._clock.ros_time_is_active = True  # on sim time: the clock is stale
    assert node._now() == pytest.approx(clock * 1e-9 + 0.3)
    node._sample_ns = clock + 2_000_000_000  # 2 s ahead: a restarted simulation, not this
    assert node._now() == pytest.approx(clock * 1e-9)
    runtime.close()
