"""The nao_sim_bridge node in the standalone runtime (headless PyBullet, seeded, ~1 s of sim each).

Contract topics, types and rate (docs/interface.md sections 1-2), the LoLA command semantics
through the effectors/* topics, sim/push, sim/reset and the clock modes.
"""

from dataclasses import replace
import logging
import math

import numpy as np
import pytest

from ismpc_ros.nodes.nao_sim_bridge import NaoSimBridgeNode
from ismpc_ros.params.declaration import ParameterError
from ismpc_ros.runtime import Runtime
from ismpc_ros.wire import msgs
from ismpc_sim_bridge import model

pytest.importorskip('pybullet')

CYCLE_NS = 12_000_000
CONTRACT = {
    '/sensors/joint_positions': 'nao_lola_sensor_msgs/msg/JointPositions',
    '/sensors/joint_stiffnesses': 'nao_lola_sensor_msgs/msg/JointStiffnesses',
    '/sensors/fsr': 'nao_lola_sensor_msgs/msg/FSR',
    '/sensors/accelerometer': 'nao_lola_sensor_msgs/msg/Accelerometer',
    '/sensors/gyroscope': 'nao_lola_sensor_msgs/msg/Gyroscope',
    '/sensors/angle': 'nao_lola_sensor_msgs/msg/Angle',
    '/joint_states': 'sensor_msgs/msg/JointState',
    '/imu': 'sensor_msgs/msg/Imu',
    '/sim/ground_truth/odom': 'nav_msgs/msg/Odometry',
    '/sim/ground_truth/com': 'ismpc/msg/CoMState',
    '/sim/ground_truth/cop': 'geometry_msgs/msg/PointStamped',
    '/sim/ground_truth/feet': 'geometry_msgs/msg/PoseArray',
}
SUBSCRIBED = {
    '/effectors/joint_positions': 'nao_lola_command_msgs/msg/JointPositions',
    '/effectors/joint_stiffnesses': 'nao_lola_command_msgs/msg/JointStiffnesses',
    '/sim/push': 'ismpc/msg/Push',
    '/sim/reset': 'std_msgs/msg/Empty',
}
HEAD_YAW, HEAD_PITCH = model.LOLA_INDEX['HeadYaw'], model.LOLA_INDEX['HeadPitch']


def _ns(header) -> int:
    return _ns_of(header.stamp)


def _ns_of(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


@pytest.fixture
def graph():
    """(runtime, bridge, probe node) with the bridge on default parameters."""
    runtime = Runtime()
    bridge = NaoSimBridgeNode(runtime.create_node('nao_sim_bridge'))
    probe = runtime.create_node('probe')
    yield runtime, bridge, probe
    runtime.close()
    bridge.close()


def _collect(probe, topic, type_name):
    received = []
    probe.create_subscription(msgs.get(type_name), topic, received.append, 100)
    return received


def _published(publisher):
    """The messages `publisher` is given from now on (the bridge's own, not the runtime's)."""
    sent = []
    publish = publisher.publish
    publisher.publish = lambda msg: (sent.append(msg), publish(msg))[1]
    return sent


def _at(runtime, probe, t, action):
    """Run `action()` once, in a probe timer callback at sim time t [s] (not on a bridge tick)."""
    timer = None

    def fire():
        timer.cancel()
        action()

    timer = probe.create_timer(t - runtime.now_ns * 1e-9, fire)


def _command(probe, kind='positions'):
    type_name = f'nao_lola_command_msgs/msg/Joint{kind.capitalize()}'
    publisher = probe.create_publisher(msgs.get(type_name), f'effectors/joint_{kind}', 1)

    def send(indexes, values):
        msg = msgs.get(type_name)()
        msg.indexes = np.asarray(indexes, dtype=np.uint8)
        setattr(msg, kind, np.asarray(values, dtype=np.float32))
        publisher.publish(msg)

    return send


def test_publishes_every_contract_topic_once_per_lola_cycle(graph):
    runtime, bridge, probe = graph
    received = {topic: _collect(probe, topic, type_name) for topic, type_name in
                CONTRACT.items()}
    runtime.run(until=1.2)
    types = dict(runtime.topic_names_and_types())
    for topic, type_name in {**CONTRACT, **SUBSCRIBED}.items():
        assert types[topic] == [type_name], topic
    for topic, messages in received.items():
        assert len(messages) == 100, topic  # 1.2 s / 12 ms; standing: always in contact
    stamps = [_ns(m.header) for m in received['/joint_states']]
    assert stamps == [CYCLE_NS * (k + 1) for k in range(100)]
    for topic in ('/imu', '/sim/ground_truth/odom', '/sim/ground_truth/com',
                  '/sim/ground_truth/feet', '/sim/ground_truth/cop'):
        assert [_ns(m.header) for m in received[topic]] == stamps, topic

    joint_state = received['/joint_states'][-1]
    assert list(joint_state.name) == list(model.LOLA_JOINT_NAMES)
    assert len(joint_state.position) == len(joint_state.velocity) == 25
    np.testing.assert_allclose(joint_state.position,
                               received['/sensors/joint_positions'][-1].positions, atol=1e-6)
    np.testing.assert_allclose(received['/sensors/joint_stiffnesses'][-1].stiffnesses, 1.0)
    fsr = received['/sensors/fsr'][-1]
    total = sum(getattr(fsr, name) for name in model.FSR_FIELD_NAMES)
    assert total == pytest.approx(bridge.sim.total_mass, rel=0.05)  # kg, as LoLA reports
    assert received['/sensors/accelerometer'][-1].z == pytest.approx(9.81, abs=0.3)
    imu = received['/imu'][-1]
    assert imu.header.frame_id == model.IMU_FRAME
    assert imu.linear_acceleration.z == pytest.approx(9.81, abs=0.3)
    assert abs(imu.angular_velocity.x) < 0.05 and imu.orientation.w == pytest.approx(1, abs=1e-3)
    assert imu.orientation_covariance[0] == pytest.approx(bridge.config.angle_noise ** 2)
    assert imu.orientation_covariance[8] > 1.0  # yaw: not observed
    odom = received['/sim/ground_truth/odom'][-1]
    assert (odom.header.frame_id, odom.child_frame_id) == ('odom', 'base_link')
    com = received['/sim/ground_truth/com'][-1]
    assert com.position.z == pytest.approx(0.26, abs=0.005)
    feet = received['/sim/ground_truth/feet'][-1]
    assert len(feet.poses) == 2
    # sole centres: the ankles 100 mm apart, each sole centre 5.62 mm outward of its ankle
    assert feet.poses[0].position.y - feet.poses[1].position.y == pytest.approx(0.1112, abs=2e-3)
    cop = received['/sim/ground_truth/cop'][-1].point
    assert (cop.x, cop.y) == pytest.approx((com.position.x, com.position.y), abs=5e-3)


@pytest.mark.parametrize('in_child', [False, True])
def test_publish_ground_truth_false_publishes_everything_else(in_child):
    runtime = Runtime()
    bridge = NaoSimBridgeNode(runtime.create_node('nao_sim_bridge', parameter_overrides={
        'publish_ground_truth': False, 'messages_in_physics_process': in_child}))
    probe = runtime.create_node('probe')
    try:
        received = {topic: _collect(probe, topic, type_name) for topic, type_name in
                    CONTRACT.items()}
        runtime.run(until=0.12)
    finally:
        runtime.close()
        bridge.close()
    for topic, messages in received.items():
        assert len(messages) == (0 if topic.startswith('/sim/ground_truth/') else 10), topic


def test_fsr_field_names_are_the_message_field_order():
    # lola_sensor_msgs builds sensors/fsr positionally from the cells in FSR_FIELD_NAMES order
    cls = msgs.get('nao_lola_sensor_msgs/msg/FSR')
    fields = (tuple(cls.get_fields_and_field_types()) if msgs.backend() == 'rclpy'
              else cls._ismpc_fields)
    assert fields == tuple(model.FSR_FIELD_NAMES)


def test_commands_merge_per_index_are_retained_and_clamped(graph):
    runtime, bridge, probe = graph
    send = _command(probe)
    positions = _collect(probe, '/sensors/joint_positions',
                         'nao_lola_sensor_msgs/msg/JointPositions')
    _at(runtime, probe, 0.105, lambda: send([HEAD_YAW], [0.5]))
    _at(runtime, probe, 0.205, lambda: send([HEAD_PITCH], [2.0]))  # above the 0.514872 limit
    runtime.run(until=1.0)
    lola = bridge.sim.lola.positions
    assert lola[HEAD_YAW] == pytest.approx(0.5, abs=1e-6)  # kept after the second message
    assert lola[HEAD_PITCH] == pytest.approx(model.LOLA_UPPER_LIMITS[HEAD_PITCH], abs=1e-6)
    measured = positions[-1].positions
    assert measured[HEAD_YAW] == pytest.approx(0.5, abs=0.01)
    assert measured[HEAD_PITCH] == pytest.approx(0.514872, abs=0.01)
    standing = bridge.sim.standing_posture
    others = [i for i in range(25) if i not in (HEAD_YAW, HEAD_PITCH)]
    np.testing.assert_allclose(lola[others], standing[others], atol=1e-9)  # untouched


def test_depth_one_keeps_the_newest_of_queued_commands(graph):
    runtime, bridge, probe = graph
    send = _command(probe)

    def burst():
        send([HEAD_PITCH], [0.3])  # dropped: both are queued before the bridge takes one
        send([HEAD_YAW], [-0.4])

    _at(runtime, probe, 0.105, burst)
    runtime.run(until=0.2)
    lola = bridge.sim.lola.positions
    assert lola[HEAD_YAW] == pytest.approx(-0.4, abs=1e-6)
    assert lola[HEAD_PITCH] == bridge.sim.standing_posture[HEAD_PITCH]


def test_length_mismatch_is_rejected_with_an_error_and_nothing_applied(graph, caplog):
    runtime, bridge, probe = graph
    send_positions = _command(probe)
    send_stiffnesses = _command(probe, 'stiffnesses')
    _at(runtime, probe, 0.105, lambda: send_positions([HEAD_YAW, HEAD_PITCH], [0.5]))
    _at(runtime, probe, 0.205, lambda: send_stiffnesses([HEAD_YAW], [0.2, 0.3]))
    before = bridge.sim.lola.positions, bridge.sim.lola.stiffnesses
    with caplog.at_level(logging.ERROR, logger='ismpc'):
        runtime.run(until=0.5)
    assert bridge.rejected_commands == 2
    np.testing.assert_array_equal(bridge.sim.lola.positions, before[0])
    np.testing.assert_array_equal(bridge.sim.lola.stiffnesses, before[1])
    errors = [r.getMessage() for r in caplog.records if r.levelno == logging.ERROR]
    assert len(errors) == 2
    assert 'effectors/joint_positions' in errors[0] and '2 indexes but 1' in errors[0]
    assert 'effectors/joint_stiffnesses' in errors[1] and 'nothing applied' in errors[1]


def test_stiffness_zero_is_limp_and_stiffness_is_clamped(graph):
    runtime, bridge, probe = graph
    send_positions = _command(probe)
    send_stiffnesses = _command(probe, 'stiffnesses')
    positions = _collect(probe, '/sensors/joint_positions',
                         'nao_lola_sensor_msgs/msg/JointPositions')
    stiffnesses = _collect(probe, '/sensors/joint_stiffnesses',
                           'nao_lola_sensor_msgs/msg/JointStiffnesses')
    _at(runtime, probe, 0.105, lambda: send_stiffnesses([HEAD_YAW], [0.0]))
    _at(runtime, probe, 0.205, lambda: send_positions([HEAD_YAW], [0.8]))
    runtime.run(until=0.7)
    assert stiffnesses[-1].stiffnesses[HEAD_YAW] == 0.0
    assert abs(positions[-1].positions[HEAD_YAW]) < 0.05  # limp: the target is not tracked
    _at(runtime, probe, 0.705, lambda: send_stiffnesses([HEAD_YAW], [1.5]))
    runtime.run(until=1.3)
    assert stiffnesses[-1].stiffnesses[HEAD_YAW] == 1.0  # clamped to [0, 1]
    assert positions[-1].positions[HEAD_YAW] == pytest.approx(0.8, abs=0.01)


def test_lhipyawpitch_drives_both_hip_yaw_pitch_joints(graph):
    runtime, bridge, probe = graph
    send = _command(probe)
    index = model.LOLA_INDEX['LHipYawPitch']
    assert 'RHipYawPitch' not in model.LOLA_INDEX
    _at(runtime, probe, 0.105, lambda: send([index], [-0.15]))
    runtime.run(until=0.8)
    joints = bridge.sim.urdf_joint_positions()
    assert joints['LHipYawPitch'] == pytest.approx(-0.15, abs=0.01)
    assert joints['RHipYawPitch'] == pytest.approx(joints['LHipYawPitch'], abs=0.005)


def test_push_on_the_topic_moves_the_robot_and_bad_pushes_are_rejected(graph, caplog):
    runtime, bridge, probe = graph
    com = _collect(probe, '/sim/ground_truth/com', 'ismpc/msg/CoMState')
    publisher = probe.create_publisher(msgs.get('ismpc/msg/Push'), 'sim/push', 10)

    def push(link='', force=(0.0, 15.0, 0.0)):
        msg = msgs.get('ismpc/msg/Push')()
        msg.header.frame_id = 'odom'
        msg.link = link
        msg.force.x, msg.force.y, msg.force.z = (float(f) for f in force)
        msg.duration = 0.1
        publisher.publish(msg)

    _at(runtime, probe, 0.295, lambda: push(link='no_such_link'))
    with caplog.at_level(logging.ERROR, logger='ismpc'):
        runtime.run(until=0.5)
    assert any('rejected sim/push' in r.getMessage() for r in caplog.records)
    quiet = np.array([m.position.y for m in com])
    assert np.ptp(quiet) < 1e-3  # the rejected push did nothing
    _at(runtime, probe, 0.505, push)
    runtime.run(until=1.0)
    pushed = np.array([m.position.y for m in com[len(quiet):]])
    assert pushed.max() - quiet[-1] > 3e-3  # moved along +y by the force
    assert not bridge.fallen


def test_reset_restores_the_standing_robot_and_the_clock_runs_on(graph):
    runtime, bridge, probe = graph
    send = _command(probe)
    states = _collect(probe, '/joint_states', 'sensor_msgs/msg/JointState')
    com = _collect(probe, '/sim/ground_truth/com', 'ismpc/msg/CoMState')
    reset = probe.create_publisher(msgs.get('std_msgs/msg/Empty'), 'sim/reset', 10)
    _at(runtime, probe, 0.105, lambda: send([HEAD_YAW, model.LOLA_INDEX['LShoulderPitch']],
                                            [0.6, 0.3]))
    runtime.run(until=0.6)
    initial = com[0].position.x
    _at(runtime, probe, 0.605, lambda: reset.publish(msgs.get('std_msgs/msg/Empty')()))
    runtime.run(until=0.612)
    np.testing.assert_allclose(bridge.sim.lola.positions, bridge.sim.standing_posture)
    assert states[-1].position[HEAD_YAW] == pytest.approx(0.0, abs=0.01)
    assert com[-1].position.x == pytest.approx(initial, abs=1e-3)
    stamps = [_ns(m.header) for m in states]
    assert np.all(np.diff(stamps) == CYCLE_NS)  # sim time monotonic, no jump at the reset
    assert bridge.sim.time == pytest.approx(0.012)  # the world restarted one cycle ago


def test_publish_clock_mode_keeps_its_own_time_and_publishes_clock():
    runtime = Runtime()
    with pytest.raises(ParameterError, match='use_sim_time false'):
        NaoSimBridgeNode(runtime.create_node('on_sim_time',
                                             parameter_overrides={'publish_clock': True}))
    bridge = NaoSimBridgeNode(runtime.create_node('nao_sim_bridge', parameter_overrides={
        'publish_clock': True, 'use_sim_time': False, 'real_time_factor': 2.0}))
    probe = runtime.create_node('probe')
    states = _collect(probe, '/joint_states', 'sensor_msgs/msg/JointState')
    try:
        runtime.run(until=0.12)  # here the runtime's clock plays the wall clock
        # a cycle per 6 ms, /clock on the steps of the cycles (12 ms) and of the 10 ms timers
        # over 0.24 s of sim time: 20 + 24 - 4 (at 60 ms, 120 ms, 180 ms, 240 ms both)
        assert runtime.topic_message_counts()['/clock'] == 40
        assert [_ns(m.header) for m in states] == [CYCLE_NS * (k + 1) for k in range(20)]
        assert bridge.sim.time == pytest.approx(0.24)
    finally:
        runtime.close()
        bridge.close()


def test_publish_clock_on_every_step_when_clock_timer_period_is_0():
    runtime = Runtime()
    bridge = NaoSimBridgeNode(runtime.create_node('nao_sim_bridge', parameter_overrides={
        'publish_clock': True, 'use_sim_time': False, 'real_time_factor': 2.0,
        'clock_timer_period': 0.0}))
    clocks = _published(bridge._pub_clock)
    try:
        runtime.run(until=0.12)
        assert [_ns_of(m.clock) for m in clocks] == [2_000_000 * (k + 1) for k in range(120)]
    finally:
        runtime.close()
        bridge.close()


def test_publish_clock_thinned_keeps_every_timer_instant():
    runtime = Runtime()
    bridge = NaoSimBridgeNode(runtime.create_node('nao_sim_bridge', parameter_overrides={
        'publish_clock': True, 'use_sim_time': False, 'real_time_factor': 2.0}))
    clocks = _published(bridge._pub_clock)
    try:
        runtime.run(until=0.12)
        stamps = [_ns_of(m.clock) for m in clocks]
        wanted = sorted({k * CYCLE_NS for k in range(1, 21)} | {k * 10**7 for k in range(1, 25)})
        assert stamps == wanted
    finally:
        runtime.close()
        bridge.close()


def test_simulator_parameters_are_validated_with_their_name():
    runtime = Runtime()
    with pytest.raises(ParameterError, match='physics_dt'):
        NaoSimBridgeNode(runtime.create_node('nao_sim_bridge',
                                             parameter_overrides={'sim.physics_dt': 0.003}))
    runtime.close()


def _reply_run(physics_process: bool, messages_here: bool = False, raw: list | None = None
               ) -> list:
    """The bridge with a probe answering each joint_states with a head command, 0.3 s
    (`raw`: gets the bytes of every contract topic, in publication order)."""
    runtime = Runtime()
    bridge = NaoSimBridgeNode(runtime.create_node('nao_sim_bridge', parameter_overrides={
        'physics_process': physics_process, 'messages_in_physics_process': not messages_here}))
    probe = runtime.create_node('probe')
    send = _command(probe)
    states = []

    def answer(msg):
        states.append((_ns(msg.header), list(msg.position)))
        send([HEAD_YAW], [0.02 * len(states)])  # a reply that depends on the sample
    probe.create_subscription(msgs.get('sensor_msgs/msg/JointState'), 'joint_states', answer,
                              10)
    if raw is not None:
        for topic, type_name in CONTRACT.items():
            probe.create_subscription(msgs.get(type_name), topic,
                                      lambda data, topic=topic: raw.append((topic, data)), 10,
                                      raw=True)
    try:
        runtime.run(until=0.3)
        assert bridge.sim.process is physics_process
    finally:
        runtime.close()
        bridge.close()
    return states


def test_the_messages_are_the_same_bytes_made_in_either_process():
    child, here = [], []
    _reply_run(True, raw=child)
    _reply_run(True, messages_here=True, raw=here)
    assert len(child) > 12 * 20
    assert child == here


def test_the_cycle_bytes_are_the_pure_conversions_serialised(nao_cycle_samples):
    from ismpc_ros.nodes import nao_sim_bridge as bridge
    from ismpc_ros.wire import conversions
    samples = nao_cycle_samples
    covariances = bridge.imu_covariances(0.01, 0.02, 0.03)
    encode = bridge.CycleMessages('odom', 'base_link', 'imu_frame', covariances, msgs.backend())
    offset = 7 * CYCLE_NS
    for sample in samples:
        t_ns = offset + int(round(sample.time * 1e9))
        truth, sensors = sample.ground_truth, sample.sensors
        expected = [*bridge.lola_sensor_msgs(sensors).items(),
                    ('imu', bridge.imu_msg(t_ns, 'imu_frame', sensors, covariances)),
                    ('sim/ground_truth/odom', bridge.odometry_msg(
                        t_ns, 'odom', 'base_link', truth.torso_position,
                        truth.torso_orientation, truth.torso_linear_velocity,
                        truth.torso_angular_velocity)),
                    ('sim/ground_truth/com', conversions.com_state_msg(
                        t_ns * 1e-9, 'odom', truth.com_position, truth.com_velocity,
                        truth.com_acceleration))]
        if truth.cop is not None and np.isfinite(truth.cop).all():
            expected.append(('sim/ground_truth/cop', conversions.point_stamped_msg(
                t_ns * 1e-9, 'odom', truth.cop)))
        expected += [('sim/ground_truth/feet', bridge.feet_msg(t_ns, 'odom', truth)),
                     ('joint_states', bridge.joint_state_msg(t_ns, sensors))]
        assert encode(sample, offset) == [
            (topic, bytes(msgs.serialize(msg))) for topic, msg in expected]
        # without the ground truth: the same messages less sim/ground_truth/*
        without = bridge.CycleMessages('odom', 'base_link', 'imu_frame', covariances,
                                       msgs.backend(), ground_truth=False)
        assert without(sample, offset) == [
            (topic, bytes(msgs.serialize(msg))) for topic, msg in expected
            if not topic.startswith('sim/ground_truth/')]


def test_the_physics_process_changes_nothing_but_the_speed():
    # replies to each sample go through the child process and back: the same joint states
    in_process, child = _reply_run(False), _reply_run(True)
    assert len(in_process) == 25
    assert child == in_process
    # a reply to the sample at t acts from t + 12 ms: the head starts moving a cycle later
    head = [position[HEAD_YAW] for _, position in in_process]
    assert abs(head[1] - head[0]) < 2e-3  # only encoder noise: no command has acted yet
    assert head[-1] - head[0] > 0.05


# --- the cycle's messages packed from the values (CycleMessages.packed) --------------------------
# frame ids of every UTF-8 length modulo 8 (0 to 7, then 13, 2 and 6 bytes)
CDR_FRAMES = ['', 'a', 'od', 'odo', 'odom', 'base_', 'sole_l', 'odom_ff', 'x' * 13, 'é', '左足']


def _random_sample(rng, time: float | None = None):
    """A SimSample of random values, now and then NaN, +-inf, -0.0, subnormal or huge (float32
    fields within float32's range, the rest anywhere), random lengths of joint_states' velocity
    and effort (0 included), the cop absent, not finite or a 3-vector."""
    from ismpc_sim_bridge.physics import FallStatus, GroundTruth, LolaSensors, SimSample
    special64 = [0.0, -0.0, math.nan, math.inf, -math.inf, 5e-324, 1e300, -2.5e-308]
    special32 = [0.0, -0.0, math.nan, math.inf, -math.inf, 1e-45, 3.4e38, -1.2e-38]

    def values(n, special=special64, p=0.1):
        out = rng.normal(size=n) * float(rng.choice([1.0, 1e-3, 1e3]))
        mask = rng.random(n) < p
        out[mask] = rng.choice(special, size=int(mask.sum()))
        return out

    def quaternion():
        q = values(4, p=0.03)
        return q / np.linalg.norm(q) if rng.random() < 0.8 else q

    cop = [None, np.array([math.nan, 0.1, 0.0]), values(3)][int(rng.integers(3))]
    sensors = LolaSensors(
        joint_positions=values(25, special32), joint_stiffnesses=rng.random(25),
        joint_velocities=values(int(rng.choice([25, 0, 1, 3, 30]))),
        joint_efforts=values(int(rng.choice([25, 0, 2, 7]))), fsr=values(8, special32),
        accelerometer=values(3, special32), gyroscope=values(3, special32),
        # the angle makes the IMU orientation too: finite but for a NaN now and then
        angle=values(2, [math.nan, -0.0, 1e-45, 3.0], p=0.05), imu_orientation=quaternion())
    truth = GroundTruth(
        torso_position=values(3), torso_orientation=quaternion(),
        torso_linear_velocity=values(3), torso_angular_velocity=values(3),
        com_position=values(3), com_velocity=values(3), com_acceleration=values(3), cop=cop,
        left_sole_position=values(3), left_sole_orientation=quaternion(),
        right_sole_position=values(3), right_sole_orientation=quaternion(),
        left_normal_force=1.0, right_normal_force=2.0, contact_links=())
    if time is None:
        time = float(rng.choice([0.0, 1e-10, 0.012, 12.345678901, rng.uniform(0.0, 1e4)]))
    return SimSample(time, sensors, truth, FallStatus())


def _with_finite_angle(sample):
    """`sample` with a finite angle (an IMU orientation to make: no ValueError)."""
    return replace(sample, sensors=replace(sample.sensors, angle=np.array([0.01, -0.02])))


def _outcome(function, *args):
    """What `function(*args)` gives: its value, or the class of the exception it raises."""
    try:
        return function(*args)
    except Exception as exc:  # noqa: BLE001 (comparing which exception, if any)
        return type(exc)


def test_packed_cycle_bytes_are_the_serialised_messages_for_random_samples():
    from ismpc_ros.nodes import nao_sim_bridge as bridge
    rng = np.random.default_rng(11)
    outcomes = []
    for index in range(600):
        sample = _random_sample(rng)
        frame = CDR_FRAMES[index % len(CDR_FRAMES)]
        encode = bridge.CycleMessages(
            frame, CDR_FRAMES[(index * 5 + 3) % len(CDR_FRAMES)],
            CDR_FRAMES[(index * 7 + 1) % len(CDR_FRAMES)],
            bridge.imu_covariances(*rng.uniform(0.0, 0.1, 3)), msgs.backend(),
            ground_truth=bool(index % 3))
        offset = int(rng.choice([0, CYCLE_NS, 10 ** 12 + 7, -CYCLE_NS]))
        t_ns = offset + int(round(sample.time * 1e9))
        expected = _outcome(encode.serialized, sample, t_ns)
        assert _outcome(encode.packed, sample, t_ns) == expected
        assert _outcome(encode, sample, offset) == expected
        outcomes.append(expected)
        if isinstance(expected, list):  # cop: only with the ground truth, in contact, finite
            cop = sample.ground_truth.cop
            assert ('sim/ground_truth/cop' in dict(expected)) == (
                encode.ground_truth and cop is not None and bool(np.isfinite(cop).all()))
        # and each function on its own
        if isinstance(expected, list):
            topics = dict(expected)
            for name, value in bridge.lola_sensor_cdr(sample.sensors):
                assert value == topics[name]
            assert bridge.joint_state_cdr(t_ns, sample.sensors) == topics['joint_states']
    encoded = [o for o in outcomes if isinstance(o, list)]
    assert len(encoded) > 400  # most samples can be encoded (a NaN angle cannot: ValueError)
    topics = {topic for o in encoded for topic, _ in o}
    assert 'sim/ground_truth/cop' in topics and 'sim/ground_truth/odom' in topics
    assert any('sim/ground_truth/cop' not in dict(o) for o in encoded if len(o) > 8)


def test_out_of_range_values_fail_as_the_messages_fail():
    # a float32 field beyond float32's range, a stamp beyond int32 seconds: the messages
    # cannot be serialised, nor packed (OverflowError both ways; the stamp: struct.error, or
    # MessageTypeError from the messages' strict checks of the tests)
    from ismpc_ros.nodes import nao_sim_bridge as bridge
    rng = np.random.default_rng(2)
    encode = bridge.CycleMessages('odom', 'base_link', 'imu', bridge.imu_covariances(
        0.1, 0.1, 0.1), msgs.backend())
    sample = _with_finite_angle(_random_sample(rng, time=1.0))
    bad = [replace(sample, sensors=replace(sample.sensors, fsr=np.full(8, 1e39))),
           replace(sample, sensors=replace(sample.sensors, gyroscope=np.full(3, -1e300))),
           replace(sample, time=2.0 ** 31)]
    assert isinstance(encode.serialized(sample, 10 ** 9), list)
    for odd in bad:
        t_ns = int(round(odd.time * 1e9))
        for outcome in (_outcome(encode.serialized, odd, t_ns), _outcome(encode.packed, odd, t_ns),
                        _outcome(encode, odd, 0)):
            assert isinstance(outcome, type) and issubclass(outcome, Exception)


def test_arrays_of_another_size_go_the_messages_way():
    # the writer refuses a float32[25] field of another length (FastPathError): so do the
    # packed functions, and CycleMessages then gives what the messages give (rosbags' verdict)
    from ismpc_ros.nodes import nao_sim_bridge as bridge
    sample = _with_finite_angle(_random_sample(np.random.default_rng(4), time=0.5))
    sample = replace(sample, sensors=replace(sample.sensors, joint_positions=np.zeros(24)))
    with pytest.raises(bridge.fast_cdr.FastPathError):
        bridge.lola_sensor_cdr(sample.sensors)
    encode = bridge.CycleMessages('odom', 'base_link', 'imu', bridge.imu_covariances(
        0.1, 0.1, 0.1), msgs.backend())
    assert _outcome(encode, sample, 0) == _outcome(encode.serialized, sample, 0)
    odd_covariances = bridge.CycleMessages('odom', 'base_link', 'imu',
                                           (np.zeros(9), np.zeros(8), np.zeros(9)),
                                           msgs.backend())
    with pytest.raises(bridge.fast_cdr.FastPathError):
        odd_covariances.packed(sample, 0)
    assert _outcome(odd_covariances, sample, 0) == _outcome(odd_covariances.serialized,
                                                            sample, 0)


def test_cycle_messages_builds_no_message_objects_on_the_rosbags_backend(monkeypatch):
    from ismpc_ros.nodes import nao_sim_bridge as bridge
    sample = _with_finite_angle(_random_sample(np.random.default_rng(8), time=0.1))
    encode = bridge.CycleMessages('odom', 'base_link', 'imu', bridge.imu_covariances(
        0.1, 0.1, 0.1), msgs.backend())
    expected = encode.serialized(sample, 100_000_000)

    def no_objects(*args, **kwargs):
        raise AssertionError('a message object was built')
    for name in ('lola_sensor_msgs', 'imu_msg', 'odometry_msg', 'feet_msg', 'joint_state_msg'):
        monkeypatch.setattr(bridge, name, no_objects)
    monkeypatch.setattr(bridge.conversions, 'com_state_msg', no_objects)
    monkeypatch.setattr(bridge.conversions, 'point_stamped_msg', no_objects)
    assert encode(sample, 0) == expected


# --- the real driver's start-up and sensor conventions (bridge: startup, accelerometer) -------
def _bridge(**parameters):
    runtime = Runtime()
    bridge = NaoSimBridgeNode(runtime.create_node('nao_sim_bridge',
                                                  parameter_overrides=parameters))
    return runtime, bridge, runtime.create_node('probe')


@pytest.mark.parametrize('in_child', [False, True])
def test_limp_start_has_stiffness_zero_until_a_command_and_the_joints_give_way(in_child):
    runtime, bridge, probe = _bridge(startup='limp', messages_in_physics_process=in_child)
    try:
        stiffnesses = _collect(probe, '/sensors/joint_stiffnesses',
                               'nao_lola_sensor_msgs/msg/JointStiffnesses')
        positions = _collect(probe, '/sensors/joint_positions',
                             'nao_lola_sensor_msgs/msg/JointPositions')
        send = _command(probe, 'stiffnesses')
        _at(runtime, probe, 0.7005, lambda: send(list(range(25)), [0.4] * 25))
        runtime.run(until=1.0)
    finally:
        runtime.close()
        bridge.close()
    stamps = [CYCLE_NS * (k + 1) for k in range(len(stiffnesses))]
    before = [m for m, t in zip(stiffnesses, stamps) if t <= 700_000_000]
    after = [m for m, t in zip(stiffnesses, stamps) if t >= 724_000_000]
    assert len(before) == 58 and after
    for msg in before:  # limp, as nao_lola_client sends its unset arrays from the first cycle
        np.testing.assert_array_equal(msg.stiffnesses, 0.0)
    for msg in after:  # then what was commanded (a LoLA cycle later)
        np.testing.assert_allclose(msg.stiffnesses, 0.4, atol=1e-6)
    # the joints went where gravity left them: far from the standing posture they started in
    moved = np.abs(np.asarray(positions[57].positions) - bridge.sim.standing_posture)
    assert moved.max() > 0.2
    knees = [model.LOLA_INDEX['LKneePitch'], model.LOLA_INDEX['RKneePitch']]
    assert moved[knees].min() > 0.02
    assert not bridge.fallen  # held upright meanwhile (the hand of a limp start)


def test_standing_start_is_stiff_from_the_first_cycle(graph):
    runtime, bridge, probe = graph
    stiffnesses = _collect(probe, '/sensors/joint_stiffnesses',
                           'nao_lola_sensor_msgs/msg/JointStiffnesses')
    runtime.run(until=0.05)
    np.testing.assert_allclose(stiffnesses[0].stiffnesses, 1.0)


@pytest.mark.parametrize('convention, sign', [('sim', 1.0), ('lola', -1.0)])
@pytest.mark.parametrize('in_child', [False, True])
def test_accelerometer_convention_on_both_topics(convention, sign, in_child):
    runtime, bridge, probe = _bridge(accelerometer=convention,
                                     messages_in_physics_process=in_child)
    try:
        accelerometer = _collect(probe, '/sensors/accelerometer',
                                 'nao_lola_sensor_msgs/msg/Accelerometer')
        imu = _collect(probe, '/imu', 'sensor_msgs/msg/Imu')
        runtime.run(until=0.3)
        truth = bridge.last_sample.sensors.accelerometer  # the specific force
    finally:
        runtime.close()
        bridge.close()
    last, message = accelerometer[-1], imu[-1]
    assert last.z == pytest.approx(sign * 9.81, abs=0.3)
    np.testing.assert_allclose([last.x, last.y, last.z], sign * truth, atol=1e-5)
    np.testing.assert_allclose([message.linear_acceleration.x, message.linear_acceleration.y,
                                message.linear_acceleration.z], sign * truth, atol=1e-5)
    if convention == 'lola':  # no orientation, as nao_lola_client's toImu
        assert message.orientation_covariance[0] == -1.0
        assert list(message.orientation_covariance[1:]) == [0.0] * 8
        assert (message.orientation.x, message.orientation.y, message.orientation.z,
                message.orientation.w) == (0.0, 0.0, 0.0, 1.0)
    else:
        assert message.orientation_covariance[0] > 0.0


def test_bridge_options_are_checked():
    for bad in ({'startup': 'crouching'}, {'accelerometer': 'naoqi'}):
        runtime = Runtime()
        try:
            with pytest.raises(ParameterError, match=next(iter(bad))):
                NaoSimBridgeNode(runtime.create_node('nao_sim_bridge',
                                                     parameter_overrides=bad))
        finally:
            runtime.close()


def test_lola_convention_packed_bytes_are_the_serialised_messages():
    from ismpc_ros.nodes import nao_sim_bridge as bridge
    rng = np.random.default_rng(5)
    encode = bridge.CycleMessages('odom', 'base_link', 'imu', bridge.imu_covariances(
        0.1, 0.1, 0.1, orientation=False), msgs.backend(), accelerometer='lola')
    plain = bridge.CycleMessages('odom', 'base_link', 'imu', bridge.imu_covariances(
        0.1, 0.1, 0.1, orientation=False), msgs.backend())
    for _ in range(50):
        sample = _with_finite_angle(_random_sample(rng, time=0.5))
        expected = _outcome(encode.serialized, sample, 500_000_000)
        assert _outcome(encode.packed, sample, 500_000_000) == expected
        assert _outcome(encode, sample, 0) == expected
        if isinstance(expected, list):  # the accelerometer's bytes differ, the rest do not
            mine, other = dict(expected), dict(plain(sample, 0))
            assert mine['sensors/accelerometer'] != other['sensors/accelerometer']
            assert mine['joint_states'] == other['joint_states']
