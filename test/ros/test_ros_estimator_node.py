"""The state_estimator node in the standalone runtime: against the bridge's ground truth, and on
synthetic sensor streams for bad input (no physics needed there).
"""

import logging
import math

import numpy as np
import pytest

from ismpc_ros.nodes.state_estimator import (
    InputError,
    JointOrder,
    StateEstimatorNode,
    fsr_sample,
    imu_sample,
)
from ismpc_ros.runtime import Runtime
from ismpc_ros.wire import msgs
from ismpc_sim_bridge import model

pytest.importorskip('pinocchio')

CYCLE = 0.012  # [s]
# Bounds of the estimate against the simulator's ground truth, standing then swaying side to side
# (27 mm peak to peak, 2 s period) for 4 s. Measured with seed 0: 0.4 mm, 6 mm/s rms, 0.4 mm;
# over 10 s and seeds 0 and 1: at most 1.4 mm, 8 mm/s rms, 1.4 mm. The bounds leave 2.5-3x
# margin and catch e.g. a 0.02 rad roll bias of the IMU (1.3 mm, 1.5 mm).
COM_POSITION_BOUND = 0.001  # [m] max horizontal error
COM_VELOCITY_RMS_BOUND = 0.02  # [m/s] rms of the horizontal velocity error
TORSO_POSITION_BOUND = 0.001  # [m] max error of the odom torso position


def _ns(header) -> int:
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


def _by_stamp(probe, topic, type_name):
    received = {}
    probe.create_subscription(msgs.get(type_name), topic,
                              lambda m: received.__setitem__(_ns(m.header), m), 100)
    return received


def _xy(vector) -> np.ndarray:
    return np.array([vector.x, vector.y])


def _sway(probe, amplitude=0.1, period=2.0):
    """Side-to-side sway, feet flat: hips and ankles roll by +-amplitude in parallel [rad]."""
    standing = model.LOLA_INDEX
    indexes = [standing['LHipRoll'], standing['RHipRoll'], standing['LAnkleRoll'],
               standing['RAnkleRoll']]
    from ismpc_sim_bridge.model.posture import standing_posture
    q0 = standing_posture()[indexes]
    cls = msgs.get('nao_lola_command_msgs/msg/JointPositions')
    publisher = probe.create_publisher(cls, 'effectors/joint_positions', 1)
    clock = probe.get_clock()

    def tick():
        t = clock.now().nanoseconds * 1e-9
        a = amplitude * min(t / period, 1.0) * math.sin(2.0 * math.pi * t / period)
        msg = cls()
        msg.indexes = np.array(indexes, dtype=np.uint8)
        msg.positions = (q0 + np.array([a, a, -a, -a])).astype(np.float32)
        publisher.publish(msg)

    probe.create_timer(0.01, tick)


@pytest.fixture
def simulated():
    """(runtime, bridge, estimator node factory, probe) around a headless NaoSim."""
    pytest.importorskip('pybullet')
    from ismpc_ros.nodes.nao_sim_bridge import NaoSimBridgeNode
    runtime = Runtime()
    bridge = NaoSimBridgeNode(runtime.create_node('nao_sim_bridge'))
    probe = runtime.create_node('probe')
    yield runtime, bridge, probe
    runtime.close()
    bridge.close()


def test_estimate_follows_the_ground_truth_standing_and_swaying(simulated):
    runtime, bridge, probe = simulated
    estimator = StateEstimatorNode(runtime.create_node('state_estimator'))
    _sway(probe)
    estimate = _by_stamp(probe, '/walk/com_state', 'ismpc/msg/CoMState')
    truth = _by_stamp(probe, '/sim/ground_truth/com', 'ismpc/msg/CoMState')
    odom = _by_stamp(probe, '/odom', 'nav_msgs/msg/Odometry')
    true_odom = _by_stamp(probe, '/sim/ground_truth/odom', 'nav_msgs/msg/Odometry')
    tf = []
    probe.create_subscription(msgs.get('tf2_msgs/msg/TFMessage'), '/tf', tf.append, 100)
    runtime.run(until=4.0)

    assert estimator.held == estimator.bad_inputs == 0 and not bridge.fallen
    assert len(estimate) == len(truth) == len(odom) == len(tf) == round(4.0 / CYCLE)
    assert sorted(estimate) == sorted(truth)  # one estimate per joint state, same stamps
    stamps = sorted(truth)
    true_com = np.array([_xy(truth[s].position) for s in stamps])
    assert np.ptp(true_com[:, 1]) > 0.02  # it did sway
    position_error = np.linalg.norm(
        np.array([_xy(estimate[s].position) for s in stamps]) - true_com, axis=1)
    velocity_error = np.linalg.norm(
        np.array([_xy(estimate[s].velocity) - _xy(truth[s].velocity) for s in stamps]), axis=1)
    torso_error = np.linalg.norm(np.array(
        [[odom[s].pose.pose.position.x - true_odom[s].pose.pose.position.x,
          odom[s].pose.pose.position.y - true_odom[s].pose.pose.position.y,
          odom[s].pose.pose.position.z - true_odom[s].pose.pose.position.z] for s in stamps]),
        axis=1)
    assert position_error.max() < COM_POSITION_BOUND
    assert math.sqrt(np.mean(velocity_error ** 2)) < COM_VELOCITY_RMS_BOUND
    assert torso_error.max() < TORSO_POSITION_BOUND
    assert abs(estimate[stamps[-1]].position.z - truth[stamps[-1]].position.z) < 0.003
    last = tf[-1].transforms[0]
    assert (last.header.frame_id, last.child_frame_id) == ('odom', 'base_link')
    assert last.transform.translation.x == odom[stamps[-1]].pose.pose.position.x


def test_walk_feet_is_published_only_while_subscribed(simulated):
    runtime, bridge, probe = simulated
    estimator = StateEstimatorNode(runtime.create_node('state_estimator'))
    published = []
    publish = estimator._pub_feet.publish
    estimator._pub_feet.publish = lambda msg: (published.append(msg), publish(msg))[1]
    runtime.run(until=0.5)
    assert estimator.last_output is not None and published == []  # estimating, unheard
    feet = _by_stamp(probe, '/walk/feet', 'ismpc/msg/FootstepPlan')
    runtime.run(until=1.0)
    assert len(feet) == len(published) > 0.4 / CYCLE
    last = feet[max(feet)]
    assert [step.side for step in last.steps] == [0, 1]  # one per foot, left first


def test_use_ground_truth_republishes_the_simulator_truth(simulated):
    runtime, _, probe = simulated
    node = StateEstimatorNode(runtime.create_node(
        'state_estimator', parameter_overrides={'use_ground_truth': True}))
    estimate = _by_stamp(probe, '/walk/com_state', 'ismpc/msg/CoMState')
    truth = _by_stamp(probe, '/sim/ground_truth/com', 'ismpc/msg/CoMState')
    odom = _by_stamp(probe, '/odom', 'nav_msgs/msg/Odometry')
    runtime.run(until=0.24)
    assert node.estimator is None and len(estimate) == len(odom) == 20
    for stamp, msg in truth.items():
        assert _xy(estimate[stamp].position) == pytest.approx(_xy(msg.position))


# --- synthetic sensors: bad input ----------------------------------------------------------------
class SyntheticRobot:
    """Publishes a standing robot's imu, sensors/fsr and joint_states every 12 ms; `faults`
    maps a cycle number to what goes wrong in it. `gravity`: the accelerometer's reading
    standing upright (-9.81: LoLA's sign); `orientation`: the imu's (roll, pitch), None: none
    (as nao_lola_client); `ahead`: [s] the stamps are ahead of the clock (a clock offset);
    `angle`: publish sensors/angle (LoLA's roll and pitch, upright), as the driver does."""

    def __init__(self, runtime, faults, gravity=9.81, orientation=(0.0, 0.0), ahead=0.0,
                 angle=True):
        from ismpc_sim_bridge.model.posture import standing_posture
        self.node = runtime.create_node('synthetic_robot')
        self.gravity, self.orientation, self.ahead = gravity, orientation, ahead
        self._angle = self.node.create_publisher(
            msgs.get('nao_lola_sensor_msgs/msg/Angle'), 'sensors/angle', 10) if angle else None
        self.faults = faults
        self.cycle = 0
        self.posture = standing_posture()
        self._imu = self.node.create_publisher(msgs.get('sensor_msgs/msg/Imu'), 'imu', 10)
        self._fsr = self.node.create_publisher(msgs.get('nao_lola_sensor_msgs/msg/FSR'),
                                               'sensors/fsr', 10)
        self._joints = self.node.create_publisher(msgs.get('sensor_msgs/msg/JointState'),
                                                  'joint_states', 10)
        self.node.create_timer(CYCLE, self.tick)

    def tick(self):
        self.cycle += 1
        fault = self.faults.get(self.cycle, '')
        from ismpc_core.estimation import quaternion_of, rotation_rpy
        now = self.node.get_clock().now().nanoseconds + round(self.ahead * 1e9)
        stamp = msgs.get('builtin_interfaces/msg/Time')()
        stamp.sec, stamp.nanosec = divmod(now, 1_000_000_000)
        imu = msgs.get('sensor_msgs/msg/Imu')()
        imu.header.stamp = stamp
        if self.orientation is None:
            imu.orientation.w = 1.0
            imu.orientation_covariance[0] = -1.0
        else:
            q = quaternion_of(rotation_rpy(*self.orientation, 0.0))
            imu.orientation.x, imu.orientation.y, imu.orientation.z, imu.orientation.w = q
        # a real IMU is never bit-identical from one sample to the next (a frozen one is: the
        # node holds then, see frozen_imu_samples): a 1e-6 m/s^2 wobble, far below its noise
        imu.linear_acceleration.z = math.nan if fault == 'nan imu' else \
            self.gravity + 1e-6 * (self.cycle % 3)
        fsr = msgs.get('nao_lola_sensor_msgs/msg/FSR')()
        for name in model.FSR_FIELD_NAMES:
            setattr(fsr, name, 5.3 / 8)
        joints = msgs.get('sensor_msgs/msg/JointState')()
        joints.header.stamp = stamp
        joints.name = list(model.LOLA_JOINT_NAMES)
        position = self.posture.copy()
        if fault == 'nan joint':
            position[model.LOLA_INDEX['LKneePitch']] = math.nan
        joints.position = position.tolist()
        if fault == 'short joint state':
            joints.position = position[:20].tolist()
        if fault == 'no imu':
            imu = None
        if imu is not None:
            self._imu.publish(imu)
        if self._angle is not None:
            self._angle.publish(msgs.get('nao_lola_sensor_msgs/msg/Angle')())
        self._fsr.publish(fsr)
        self._joints.publish(joints)


def test_bad_input_is_reported_and_held_never_raised(caplog):
    faults = {20: 'nan joint', 120: 'short joint state', 220: 'nan imu', 320: 'no imu'}
    runtime = Runtime()
    SyntheticRobot(runtime, faults)
    node = StateEstimatorNode(runtime.create_node('state_estimator'))
    probe = runtime.create_node('probe')
    estimate = _by_stamp(probe, '/walk/com_state', 'ismpc/msg/CoMState')
    with caplog.at_level(logging.WARNING, logger='ismpc'):
        runtime.run(until=400 * CYCLE)
    runtime.close()
    bad = {round(c * CYCLE * 1e9) for c in faults}
    # 'no imu': its joint state is paired with the previous cycle's IMU sample (12 ms old, within
    # input_timeout), as a real bridge with a lost message would be; the others are held
    held = bad - {round(320 * CYCLE * 1e9)}
    assert node.held == 3 and node.bad_inputs == 1  # the NaN IMU leaves its cycle without one
    assert not held & set(estimate) and len(estimate) == 400 - 3
    assert all(np.all(np.isfinite(_xy(m.position))) for m in estimate.values())
    warnings = [r.getMessage() for r in caplog.records if 'holding the estimate' in r.getMessage()]
    assert len(warnings) == 3  # faults 1.2 s apart: throttling lets each through
    assert 'LKneePitch' in warnings[0] and '25 names but 20 positions' in warnings[1]
    assert 'imu linear_acceleration is not finite' in warnings[2]
    before, after = estimate[round(19 * CYCLE * 1e9)], estimate[round(21 * CYCLE * 1e9)]
    assert _xy(after.position) == pytest.approx(_xy(before.position), abs=1e-3)  # held through


def test_stale_imu_holds_the_estimate():
    runtime = Runtime()
    robot = SyntheticRobot(runtime, {c: 'no imu' for c in range(10, 30)})
    node = StateEstimatorNode(runtime.create_node('state_estimator',
                                                  parameter_overrides={'input_timeout': 0.03}))
    probe = runtime.create_node('probe')
    estimate = _by_stamp(probe, '/walk/com_state', 'ismpc/msg/CoMState')
    runtime.run(until=40 * CYCLE)
    runtime.close()
    assert robot.cycle == 40
    # cycles 10 and 11 still pair with the IMU of cycle 9 (<= 30 ms); 12..29 are held
    assert node.held == 18 and node.bad_inputs == 0 and len(estimate) == 40 - 18


def test_message_conversions_report_bad_fields():
    order = JointOrder(model.LOLA_JOINT_NAMES)
    msg = msgs.get('sensor_msgs/msg/JointState')()
    msg.name = list(reversed(model.LOLA_JOINT_NAMES))
    msg.position = [float(i) for i in range(25)]
    np.testing.assert_array_equal(order.positions(msg), np.arange(25.0)[::-1])
    msg.name = list(model.LOLA_JOINT_NAMES[:-1]) + ['Tail']
    with pytest.raises(InputError, match='lacks'):
        order.positions(msg)
    imu = msgs.get('sensor_msgs/msg/Imu')()
    imu.orientation.w = 1.0
    imu.orientation_covariance = np.array([-1.0] + [0.0] * 8)
    assert imu_sample(imu)[2] is None  # REP-145: no orientation
    imu.orientation_covariance = np.zeros(9)
    imu.orientation.x = math.sin(0.05)
    imu.orientation.w = math.cos(0.05)
    assert imu_sample(imu)[2] == pytest.approx([0.1, 0.0])  # roll 0.1 rad
    imu.orientation.w = 2.0
    with pytest.raises(InputError, match='unit quaternion'):
        imu_sample(imu)
    fsr = msgs.get('nao_lola_sensor_msgs/msg/FSR')()
    fsr.r_foot_back_left = math.inf
    with pytest.raises(InputError, match='sensors/fsr'):
        fsr_sample(fsr)


def test_yawed_start_odometry_pose_and_body_twist_match_the_ground_truth():
    pytest.importorskip('pybullet')
    from ismpc_ros.nodes.nao_sim_bridge import NaoSimBridgeNode
    from ismpc_ros.nodes.state_estimator import stamp_ns
    yaw, start = 0.6, (0.3, -0.2)
    runtime = Runtime()
    bridge = NaoSimBridgeNode(runtime.create_node('nao_sim_bridge', parameter_overrides={
        'initial_x': start[0], 'initial_y': start[1], 'initial_yaw': yaw}))
    StateEstimatorNode(runtime.create_node('state_estimator', parameter_overrides={
        'estimator.initial_torso_xy': list(start), 'estimator.initial_yaw': yaw}))
    probe = runtime.create_node('probe')
    _sway(probe, period=1.0)
    odom = _by_stamp(probe, '/odom', 'nav_msgs/msg/Odometry')
    truth = _by_stamp(probe, '/sim/ground_truth/odom', 'nav_msgs/msg/Odometry')
    try:
        runtime.run(until=2.5)
    finally:
        runtime.close()
        bridge.close()
    stamps = [s for s in sorted(truth) if s >= 1_000_000_000]  # after the first sway period
    assert stamps and all(stamp_ns(odom[s].header) == s for s in stamps)

    def twist(msg):
        return np.array([msg.twist.twist.linear.x, msg.twist.twist.linear.y])

    true_twist = np.array([twist(truth[s]) for s in stamps])
    # swaying along the robot's own y axis: in base_link the twist is lateral whatever the yaw
    assert np.ptp(true_twist[:, 1]) > 0.05 and np.max(np.abs(true_twist[:, 0])) < 0.02
    estimated_twist = np.array([twist(odom[s]) for s in stamps])
    rms = math.sqrt(np.mean((estimated_twist - true_twist) ** 2))
    cos_yaw, sin_yaw = math.cos(yaw), math.sin(yaw)
    in_odom = estimated_twist @ np.array([[cos_yaw, sin_yaw], [-sin_yaw, cos_yaw]])  # R v
    rms_if_odom = math.sqrt(np.mean((in_odom - true_twist) ** 2))
    # measured 0.013 m/s, and 0.035 m/s if the twist were given in odom (the frame is visible)
    assert rms < 0.02 and rms_if_odom > 2.0 * rms  # [m/s]
    for s in stamps[::20]:
        estimate, true = odom[s].pose.pose, truth[s].pose.pose
        assert (estimate.position.x, estimate.position.y) == pytest.approx(
            (true.position.x, true.position.y), abs=1e-3)
        yaw_estimate = 2 * math.atan2(estimate.orientation.z, estimate.orientation.w)
        assert yaw_estimate == pytest.approx(yaw, abs=0.01)


# --- the estimate's messages packed from the values ---------------------------------------------
# frame ids of every UTF-8 length modulo 8 (0 to 7, then 13, 2 and 6 bytes)
CDR_FRAMES = ['', 'a', 'od', 'odo', 'odom', 'base_', 'sole_l', 'odom_ff', 'x' * 13, 'é', '左足']


def _random_estimate(rng):
    """An EstimatorOutput of random values, now and then NaN, +-inf, -0.0, subnormal or huge;
    the orientation a unit quaternion mostly."""
    from ismpc_core.estimation import EstimatorOutput
    special = [0.0, -0.0, math.nan, math.inf, -math.inf, 5e-324, 1e300, -2.5e-308]

    def values(n, p=0.1):
        out = rng.normal(size=n) * float(rng.choice([1.0, 1e-3, 1e3]))
        mask = rng.random(n) < p
        out[mask] = rng.choice(special, size=int(mask.sum()))
        return out
    orientation = values(4, p=0.03)
    if rng.random() < 0.8:
        orientation = orientation / np.linalg.norm(orientation)
    return EstimatorOutput(float(rng.uniform(0, 100)), values(3), values(3), values(3),
                           orientation, values(3), values(3), None, None)


def test_estimate_cdr_is_the_serialised_odometry_and_transform():
    from ismpc_ros.nodes.state_estimator import (
        estimate_cdr,
        odometry_from_estimate,
        transform_from_odometry,
    )
    rng = np.random.default_rng(6)
    for index in range(500):
        estimate = _random_estimate(rng)
        frame = CDR_FRAMES[index % len(CDR_FRAMES)]
        child = CDR_FRAMES[(index * 7 + 2) % len(CDR_FRAMES)]
        t_ns = int(rng.choice([0, 12_000_000, 10 ** 12 + 7, int(rng.integers(0, 2 ** 62))
                               // 10 ** 9 * 1000 + 1]))
        odometry = odometry_from_estimate(t_ns, frame, child, estimate)
        assert estimate_cdr(t_ns, frame, child, estimate) == (
            bytes(msgs.serialize(odometry)),
            bytes(msgs.serialize(transform_from_odometry(odometry))))


@pytest.mark.parametrize('publish_tf', [True, False])
def test_the_node_publishes_the_bytes_of_the_estimate_messages(publish_tf):
    from ismpc_ros.nodes.state_estimator import odometry_from_estimate, transform_from_odometry
    from ismpc_ros.wire import conversions
    runtime = Runtime()
    SyntheticRobot(runtime, {})
    node = StateEstimatorNode(runtime.create_node('state_estimator', parameter_overrides={
        'publish_tf': publish_tf, 'frame_id': 'world_é', 'base_frame_id': 'torso'}))
    estimates = []
    update = node.estimator.update

    def recorded(sample, t):
        estimates.append(update(sample, t))
        return estimates[-1]
    node.estimator.update = recorded
    published = []
    for publisher in (node._pub_state, node._pub_odom, node._pub_tf):
        publish = publisher.publish

        def kept(data, publish=publish, topic=publisher.topic_name):
            published.append((topic, data))
            publish(data)
        publisher.publish = kept
    probe = runtime.create_node('probe')
    received = []
    for topic, type_name in (('/walk/com_state', 'ismpc/msg/CoMState'),
                             ('/odom', 'nav_msgs/msg/Odometry'),
                             ('/tf', 'tf2_msgs/msg/TFMessage')):
        probe.create_subscription(msgs.get(type_name), topic,
                                  lambda data, topic=topic: received.append((topic, data)),
                                  100, raw=True)
    try:
        runtime.run(until=30 * CYCLE)
    finally:
        runtime.close()
    assert len(estimates) == 30 and all(e.valid for e in estimates)
    expected = []
    for estimate in estimates:
        t_ns = int(round(estimate.time * 1e9))
        odometry = odometry_from_estimate(t_ns, 'world_é', 'torso', estimate)
        expected += [('/walk/com_state', conversions.com_state_msg(
            t_ns * 1e-9, 'world_é', estimate.com_position, estimate.com_velocity)),
            ('/odom', odometry)]
        if publish_tf:
            expected.append(('/tf', transform_from_odometry(odometry)))
    expected = [(topic, bytes(msgs.serialize(msg))) for topic, msg in expected]
    assert all(type(data) is bytes for _, data in published)  # no message objects
    assert published == expected
    assert sorted(received) == sorted(expected)


# --- the accelerometer's convention, plausibility, the driver and the clock --------------------
def _synthetic(caplog, robot=None, until=1.0, **parameters):
    """(node, estimate stamps published, error lines) of a run on a SyntheticRobot (None: no
    driver at all); the log records of this run only."""
    caplog.clear()
    runtime = Runtime()
    if robot is not None:
        SyntheticRobot(runtime, {}, **robot)
    node = StateEstimatorNode(runtime.create_node('state_estimator',
                                                  parameter_overrides=parameters))
    probe = runtime.create_node('probe')
    estimate = _by_stamp(probe, '/walk/com_state', 'ismpc/msg/CoMState')
    with caplog.at_level(logging.WARNING, logger='ismpc'):
        runtime.run(until=until)
    runtime.close()
    errors = [r.getMessage() for r in caplog.records if r.levelno >= logging.ERROR]
    return node, estimate, errors


@pytest.mark.parametrize('convention', ['auto', 'lola'])
def test_lolas_accelerometer_sign_without_orientation_gives_the_upright_estimate(
        caplog, convention):
    node, estimate, errors = _synthetic(
        caplog, {'gravity': -9.81, 'orientation': None},
        **{'estimator.accelerometer': convention})
    # valid from the second sample: the first imu without orientation makes the estimator
    # subscribe sensors/angle, whose first message is the next cycle's
    assert len(estimate) == 82 and not errors
    assert node.estimator.accelerometer_sign == -1.0
    com = list(estimate.values())[-1].position
    assert com.z == pytest.approx(0.26, abs=0.005)  # not -0.26: roll 0, not 180 deg


def test_the_wrong_accelerometer_convention_is_an_error_naming_the_parameter(caplog):
    # LoLA's sign read as the specific force: upside down, never valid (it was: roll 180 deg,
    # CoM z -0.26 m, valid)
    node, estimate, errors = _synthetic(caplog, {'gravity': -9.81, 'orientation': None},
                                        **{'estimator.accelerometer': 'sim'})
    assert estimate == {} and node.held == 83
    assert errors and all('estimator.accelerometer' in e for e in errors)
    assert 'set estimator.accelerometer to lola' in errors[0]
    # and the other way round
    _, estimate, errors = _synthetic(caplog, {'gravity': 9.81, 'orientation': None},
                                     **{'estimator.accelerometer': 'lola'})
    assert estimate == {} and 'set estimator.accelerometer to sim' in errors[-1]


def test_without_sensors_angle_the_filter_takes_over_after_a_wait(caplog):
    node, estimate, errors = _synthetic(caplog, {'gravity': -9.81, 'orientation': None,
                                                 'angle': False})
    # 2 x input_timeout for sensors/angle's first message, then the complementary filter
    assert len(estimate) == 83 - 9 and not errors
    assert min(estimate) == 10 * round(CYCLE * 1e9)
    warnings = [r.getMessage() for r in caplog.records if 'holding the estimate' in r.getMessage()]
    assert 'waiting for sensors/angle' in warnings[0]
    assert list(estimate.values())[-1].position.z == pytest.approx(0.26, abs=0.005)


def test_the_simulators_sign_is_found_too(caplog):
    node, estimate, errors = _synthetic(caplog, {'gravity': 9.81, 'orientation': None})
    assert len(estimate) == 82 and not errors and node.estimator.accelerometer_sign == 1.0


@pytest.mark.parametrize('robot, message', [
    ({'gravity': 1.0, 'orientation': None}, 'not known yet'),  # in g, not m/s^2: never still
    ({'gravity': 9.81, 'orientation': (0.9, 0.0)}, 'implausible estimate: torso roll 52 deg'),
])
def test_an_implausible_estimate_is_never_published(caplog, robot, message):
    # (2.5 s: the warnings are throttled to one a second, the first may be about sensors/angle)
    node, estimate, _ = _synthetic(caplog, robot, until=2.5,
                                   **{'estimator.accelerometer': 'auto'})
    assert estimate == {} and node.held == 208
    warnings = [r.getMessage() for r in caplog.records if 'holding the estimate' in r.getMessage()]
    assert any(message in w for w in warnings), warnings


def test_an_implausible_gravity_is_never_valid_with_the_convention_set(caplog):
    node, estimate, _ = _synthetic(caplog, {'gravity': 1.0, 'orientation': None}, until=2.5,
                                   **{'estimator.accelerometer': 'sim'})
    assert estimate == {} and node.held == 208
    warnings = [r.getMessage() for r in caplog.records if 'holding the estimate' in r.getMessage()]
    assert any('implausible accelerometer' in w for w in warnings), warnings


def test_missing_driver_topics_are_an_error_naming_the_release_and_the_topics(caplog):
    node, _, errors = _synthetic(caplog, None, until=3.5)
    assert node.missing_driver_topics == ['/joint_states', '/imu']
    assert len(errors) == 1
    assert 'nao_lola >= 1.2.0' in errors[0] and '/joint_states and no /imu' in errors[0]
    node, _, errors = _synthetic(caplog, None, until=6.5, driver_timeout=2.0)
    assert len([e for e in errors if 'nao_lola >= 1.2.0' in e]) >= 3  # every driver_timeout


def test_a_driver_that_publishes_is_not_reported(caplog):
    node, estimate, errors = _synthetic(caplog, {}, until=3.5)
    assert node.missing_driver_topics == [] and not errors and len(estimate) > 200


def test_only_the_missing_topic_is_named(caplog):
    runtime = Runtime()
    robot = SyntheticRobot(runtime, {c: 'no imu' for c in range(1, 400)})
    node = StateEstimatorNode(runtime.create_node('state_estimator'))
    with caplog.at_level(logging.WARNING, logger='ismpc'):
        runtime.run(until=3.5)
    runtime.close()
    assert robot.cycle > 250 and node.missing_driver_topics == ['/imu']
    errors = [r.getMessage() for r in caplog.records if r.levelno >= logging.ERROR]
    assert errors and 'no /imu from the robot driver' in errors[0] and 'joint_states' in errors[0]


def test_a_clock_offset_is_an_error_naming_time_sync(caplog):
    node, estimate, errors = _synthetic(caplog, {'ahead': 0.5}, until=1.0)
    assert estimate == {} and node.held > 70
    assert errors and 'time sync' in errors[0] and 'ahead' in errors[0]
    # within future_stamp_tolerance: no error
    _, estimate, errors = _synthetic(caplog, {'ahead': 0.05}, until=1.0)
    assert estimate and not [e for e in errors if 'time sync' in e]


def test_on_sim_time_a_stamp_ahead_of_a_stale_clock_is_no_clock_offset(caplog):
    # after a SIGSTOP under rclpy the joint states come before the next /clock: the node's
    # clock reads the stall's start, up to a stall behind the stamps. Each such sample was
    # dropped as a clock offset ("time sync") and the estimate held; on sim time the stamps
    # and the clock are one clock, so up to STALE_CLOCK_LIMIT_NS ahead is a stale clock
    from ismpc_ros.nodes import STALE_CLOCK_LIMIT_NS
    for ahead, offset in ((0.5, False), (STALE_CLOCK_LIMIT_NS * 1e-9 + 0.5, True)):
        caplog.clear()
        runtime = Runtime()
        SyntheticRobot(runtime, {}, ahead=ahead)
        node = StateEstimatorNode(runtime.create_node('state_estimator'))
        node._clock.ros_time_is_active = True
        probe = runtime.create_node('probe')
        estimate = _by_stamp(probe, '/walk/com_state', 'ismpc/msg/CoMState')
        with caplog.at_level(logging.WARNING, logger='ismpc'):
            runtime.run(until=1.0)
        runtime.close()
        errors = [r.getMessage() for r in caplog.records if r.levelno >= logging.ERROR]
        assert bool([e for e in errors if 'time sync' in e]) == offset, (ahead, errors)
        assert bool(estimate) != offset, ahead


@pytest.mark.parametrize('convention', ['sim', 'lola'])
def test_the_estimate_of_the_simulated_robot_in_either_convention(convention):
    pytest.importorskip('pybullet')
    from ismpc_ros.nodes.nao_sim_bridge import NaoSimBridgeNode
    runtime = Runtime()
    bridge = NaoSimBridgeNode(runtime.create_node('nao_sim_bridge', parameter_overrides={
        'accelerometer': convention}))
    try:
        node = StateEstimatorNode(runtime.create_node('state_estimator'))
        probe = runtime.create_node('probe')
        estimate = _by_stamp(probe, '/walk/com_state', 'ismpc/msg/CoMState')
        truth = _by_stamp(probe, '/sim/ground_truth/com', 'ismpc/msg/CoMState')
        runtime.run(until=1.0)
    finally:
        runtime.close()
        bridge.close()
    assert node.estimator.accelerometer_sign == (1.0 if convention == 'sim' else -1.0)
    assert len(estimate) >= 80
    # as exact either way: without the imu's orientation (the real driver's) the estimator
    # takes LoLA's sensors/angle (with the complementary filter instead: ~10 mm off in 3 s)
    for stamp, msg in estimate.items():
        assert msg.position.z == pytest.approx(truth[stamp].position.z, abs=0.002)
        assert _xy(msg.position) == pytest.approx(_xy(truth[stamp].position),
                                                  abs=COM_POSITION_BOUND)
