"""State estimator: filters, support detection, accuracy on a synthetic walk, bad inputs.

The synthetic walk is the whole-body controller's own kinematic configuration along a scripted
gait (feet flat, support feet fixed): exact ground truth by forward kinematics, from which the
sensors are synthesised with seeded noise.
"""

import dataclasses
import math

import numpy as np
import pytest

pin = pytest.importorskip('pinocchio')

from ismpc_core.errors import ConfigError  # noqa: E402
from ismpc_core.estimation import (  # noqa: E402
    NAO_FSR_CELLS_IN_SOLE,
    ConstantVelocityFilter,
    EstimatorConfig,
    EstimatorInput,
    StateEstimator,
    SupportDetector,
    quaternion_of,
    rotation_of_quaternion,
    rotation_rpy,
    rpy_of,
)
from ismpc_core.estimation.estimator import GRAVITY  # noqa: E402
from ismpc_core.types import Phase, Side  # noqa: E402
from ismpc_core.wholebody import RobotModel, WholeBodyConfig, WholeBodyController  # noqa: E402
from ismpc_core.wholebody.scripted import ScriptedGait  # noqa: E402
from ismpc_sim_bridge import model as nao  # noqa: E402
from ismpc_sim_bridge.model.posture import standing_posture  # noqa: E402

DT = 0.012  # [s]


@pytest.fixture(scope='module')
def robot():
    return RobotModel.from_urdf(nao.urdf_path())


# ------------------------------------------------------------------ pieces
def test_rotation_helpers_round_trip():
    rng = np.random.default_rng(1)
    for _ in range(20):
        roll, pitch, yaw = rng.uniform(-1.2, 1.2, 3)
        rotation = rotation_rpy(roll, pitch, yaw)
        np.testing.assert_allclose(rotation, pin.rpy.rpyToMatrix(roll, pitch, yaw), atol=1e-12)
        np.testing.assert_allclose(rpy_of(rotation), (roll, pitch, yaw), atol=1e-12)
        quaternion = quaternion_of(rotation)
        np.testing.assert_allclose(
            pin.Quaternion(quaternion[3], *quaternion[:3]).toRotationMatrix(), rotation,
            atol=1e-12)


def test_constant_velocity_filter_tracks_a_ramp():
    rng = np.random.default_rng(2)
    kf = ConstantVelocityFilter(acceleration_density=0.01, measurement_variance=1e-6)
    velocity = np.array([0.1, -0.05, 0.0])
    errors = []
    for k in range(300):
        t = k * DT
        kf.update(velocity * t + rng.normal(0.0, 1e-3, 3), DT)
        if k > 100:
            errors.append(kf.velocity - velocity)
    assert np.sqrt(np.mean(np.square(errors))) < 0.015
    assert np.max(np.abs(np.asarray(errors))) < 0.04


def test_support_detector_hysteresis():
    detector = SupportDetector(contact_load=0.3, switch_fraction=0.6, min_total_load=1.0)
    left, right = np.full(4, 1.0), np.full(4, 0.2)
    assert detector.update(np.concatenate([left, right])).support is Side.LEFT
    # right carries 55 %: not enough to take over
    state = detector.update(np.concatenate([np.full(4, 0.45), np.full(4, 0.55)]))
    assert state.support is Side.LEFT and state.left_contact and state.right_contact
    assert detector.update(np.concatenate([np.full(4, 0.35), np.full(4, 0.65)])).support \
        is Side.RIGHT
    # back to 55 % left: right keeps support
    assert detector.update(np.concatenate([np.full(4, 0.55), np.full(4, 0.45)])).support \
        is Side.RIGHT
    assert detector.update(np.zeros(8)).support is None  # lifted


# ------------------------------------------------------------------ synthetic walk
def _synthetic_walk(robot, seed, torso_pitch=0.0, steps=4, joint_noise=5e-4, angle_noise=2e-3):
    """Ground truth (CoM, CoM velocity, torso pose) and noisy sensors of a scripted walk."""
    rng = np.random.default_rng(seed)
    controller = WholeBodyController(robot, WholeBodyConfig(torso_pitch=torso_pitch))
    gait = ScriptedGait(steps=steps, step_length=0.04, shift_duration=0.6, swing_duration=0.4,
                        start_time=0.6)
    data = robot.model.createData()
    command = None
    truth, configurations, phases = [], [], []
    t_end = gait.end_time + 0.3
    for k in range(int(t_end / DT)):
        t = k * DT
        joints = standing_posture(0.26) if command is None else command.joint_positions
        command = controller.step(joints, gait.reference(t), t)
        assert not command.status.holding, command.message
        q = controller.configuration
        configurations.append(q)
        truth.append(pin.centerOfMass(robot.model, data, q).copy())
        phases.append(command.phase)
    # drop the controller's first cycles (it moves the posture to the lean): the estimator
    # starts on a robot at rest, as a real one does
    warm_up = 25
    truth, configurations, phases = truth[warm_up:], configurations[warm_up:], phases[warm_up:]
    truth = np.array(truth)
    accel_com = np.gradient(np.gradient(truth, DT, axis=0), DT, axis=0)
    samples, torso_truth = [], []
    for k, q in enumerate(configurations):
        rotation = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()
        torso_truth.append((q[0:3].copy(), rotation))
        k1 = min(k + 1, len(configurations) - 1)
        q1 = configurations[k1]
        rotation1 = pin.Quaternion(q1[6], q1[3], q1[4], q1[5]).toRotationMatrix()
        omega = pin.log3(rotation.T @ rotation1) / DT if k1 != k else np.zeros(3)
        k0 = max(k - 1, 0)
        accel_world = (configurations[k1][0:3] - 2 * q[0:3] + configurations[k0][0:3]) / DT ** 2
        specific_force = rotation.T @ (accel_world + np.array([0.0, 0.0, GRAVITY]))
        roll, pitch, _ = rpy_of(rotation)
        joints = robot.joint_positions(q) + rng.normal(0.0, joint_noise, 25)
        loads = _fsr_loads(robot, data, q, phases[k], truth[k], accel_com[k])
        samples.append(EstimatorInput(
            joint_positions=joints,
            accelerometer=specific_force + rng.normal(0.0, 0.05, 3),
            gyroscope=omega + rng.normal(0.0, 0.01, 3),
            fsr=np.maximum(loads + rng.normal(0.0, 0.01, 8), 0.0),
            angle=np.array([roll, pitch]) + rng.normal(0.0, angle_noise, 2)))
    velocity = np.gradient(truth, DT, axis=0)
    return samples, truth, velocity, torso_truth, phases


def _fsr_loads(robot, data, q, phase, com, com_acceleration):
    """FSR cell loads [kg] whose centre of pressure is the LIP ZMP of the true CoM motion.

    ZMP p = c - c''_xy h / (g + c''_z); the weights w >= 0 of the loaded cells solve
    sum w = 1, sum w r_i = p with the least deviation from equal shares (minimum norm), then are
    clipped at 0 and renormalised.
    """
    pin.framesForwardKinematics(robot.model, data, q)
    cells = np.asarray(NAO_FSR_CELLS_IN_SOLE)
    points, columns = [], []
    for offset, frame, side_phase in ((0, robot.left_sole, Phase.LEFT_STANCE),
                                      (4, robot.right_sole, Phase.RIGHT_STANCE)):
        if phase not in (Phase.DOUBLE_STANCE, side_phase):
            continue
        placement = data.oMf[frame]
        for i in range(4):
            local = np.array([cells[offset + i, 0], cells[offset + i, 1], 0.0])
            points.append((placement.rotation @ local + placement.translation)[:2])
            columns.append(offset + i)
    points = np.array(points)
    vertical = GRAVITY + com_acceleration[2]
    zmp = com[:2] - com_acceleration[:2] * com[2] / vertical
    a = np.vstack([np.ones(len(points)), points.T])
    w0 = np.full(len(points), 1.0 / len(points))
    w = w0 + a.T @ np.linalg.solve(a @ a.T, np.concatenate([[1.0], zmp]) - a @ w0)
    w = np.maximum(w, 0.0)
    w /= w.sum()
    loads = np.zeros(8)
    loads[columns] = w * robot.total_mass * vertical / GRAVITY
    return loads


def _estimate(robot, samples, torso_truth, config=None):
    first_position, first_rotation = torso_truth[0]
    config = config or EstimatorConfig()
    config = dataclasses.replace(config, initial_torso_xy=(first_position[0], first_position[1]),
                                 initial_yaw=rpy_of(first_rotation)[2])
    estimator = StateEstimator(robot, config)
    return [estimator.update(sample, k * DT) for k, sample in enumerate(samples)]


@pytest.fixture(scope='module')
def walk(robot):
    return _synthetic_walk(robot, seed=3)


def test_com_estimate_accuracy_on_a_synthetic_walk(robot, walk):
    samples, truth, velocity, torso_truth, phases = walk
    outputs = _estimate(robot, samples, torso_truth)
    assert all(o.valid for o in outputs)
    position = np.array([o.com_position for o in outputs])
    estimated_velocity = np.array([o.com_velocity for o in outputs])
    error = np.linalg.norm(position - truth, axis=1)
    settled = slice(10, None)
    # measured (seed 3): max 1.9 mm, rms 1.3 mm; velocity rms 0.011 m/s, max 0.039 m/s
    assert np.max(error[settled]) < 0.004  # [m]
    assert np.sqrt(np.mean(error[settled] ** 2)) < 0.0025
    velocity_error = np.linalg.norm(estimated_velocity - velocity, axis=1)
    assert np.sqrt(np.mean(velocity_error[settled] ** 2)) < 0.02  # [m/s]
    assert np.max(velocity_error[settled]) < 0.08
    # the support switched with the gait, and the phase followed the FSR
    supports = {o.support for o in outputs}
    assert supports == {Side.LEFT, Side.RIGHT}
    assert {o.phase for o in outputs} >= {Phase.LEFT_STANCE, Phase.RIGHT_STANCE,
                                          Phase.DOUBLE_STANCE}
    # torso pose and velocity
    torso = np.array([o.torso_position for o in outputs])
    true_torso = np.array([p for p, _ in torso_truth])
    assert np.max(np.linalg.norm(torso - true_torso, axis=1)[settled]) < 0.008
    yaw_error = [abs(rpy_of(rotation_from(o.torso_orientation))[2] - rpy_of(r)[2])
                 for o, (_, r) in zip(outputs, torso_truth)]
    assert max(yaw_error) < 0.01


def rotation_from(quaternion):
    return pin.Quaternion(quaternion[3], *quaternion[:3]).toRotationMatrix()


def test_estimate_with_a_leaning_torso_and_complementary_filter(robot):
    samples, truth, _, torso_truth, _ = _synthetic_walk(robot, seed=4, torso_pitch=0.15,
                                                        steps=2)
    true_pitch = np.array([rpy_of(rotation)[1] for _, rotation in torso_truth])
    # leaning 0.15 rad, less in single support (the torso is the lowest-priority task): with
    # the CoM over the measured sole's centre, 30 mm ahead of the ankles, about 0.08 rad
    assert np.min(true_pitch[20:]) > 0.07
    # CoM error bounds: with the angle sensor 0.9 mm is measured; gyro only 10.8 mm (9.8 mm
    # with the old sole, 10 mm further back)
    for use_angle, tolerance, bound in ((True, 0.005, 0.002), (False, 0.03, 0.012)):
        outputs = _estimate(robot, samples, torso_truth, EstimatorConfig(use_angle=use_angle))
        position = np.array([o.com_position for o in outputs])
        error = np.linalg.norm(position - truth, axis=1)[20:]
        assert np.max(error) < bound, use_angle
        pitch = np.array([rpy_of(rotation_from(o.torso_orientation))[1] for o in outputs])
        np.testing.assert_allclose(pitch[20:], true_pitch[20:], atol=tolerance)


def test_gyro_yaw_matches_kinematic_yaw(robot, walk):
    samples, truth, _, torso_truth, _ = walk
    outputs = _estimate(robot, samples, torso_truth, EstimatorConfig(yaw_source='gyro'))
    error = np.linalg.norm(np.array([o.com_position for o in outputs]) - truth, axis=1)
    assert np.max(error[10:]) < 0.01


def _biased(samples, bias, rng, stand_samples):
    """`stand_samples` standing samples (the first sample's pose, at rest) and then the walk,
    every gyro reading offset by `bias`."""
    first = samples[0]
    stand = [dataclasses.replace(first, gyroscope=bias + rng.normal(0.0, 0.01, 3))
             for _ in range(stand_samples)]
    return stand + [dataclasses.replace(s, gyroscope=s.gyroscope + bias) for s in samples]


def _yaws(outputs):
    return np.unwrap([rpy_of(rotation_of_quaternion(o.torso_orientation))[2] for o in outputs])


def test_gyro_bias_is_measured_standing_and_removed_from_the_yaw(robot, walk):
    """A gyro offset, measured in 3 s of standing, no longer turns the gyro yaw walking."""
    samples, _, _, torso_truth, _ = walk
    bias = np.array([0.004, -0.006, 0.01])  # [rad/s]
    stand = 250  # 3 s
    biased = _biased(samples, bias, np.random.default_rng(7), stand)
    torso = [torso_truth[0]] * stand + list(torso_truth)
    true_yaw = np.unwrap([rpy_of(rotation)[2] for _, rotation in torso])
    drift = {}
    for tau in (1.0, 0.0):
        config = EstimatorConfig(yaw_source='gyro', gyro_bias_time_constant=tau)
        first_position, first_rotation = torso[0]
        estimator = StateEstimator(robot, dataclasses.replace(
            config, initial_torso_xy=tuple(first_position[:2]),
            initial_yaw=rpy_of(first_rotation)[2]))
        outputs = [estimator.update(sample, k * DT) for k, sample in enumerate(biased)]
        assert all(o.valid for o in outputs)
        error = _yaws(outputs) - true_yaw
        drift[tau] = abs(error[-1] - error[stand])  # [rad] over the walk
        if tau > 0.0:
            # 2.7 time constants of standing leave 7 % of the yaw axis' bias (measured:
            # 0.0097 of 0.01); roll and pitch also calibrate in the scripted gait's 0.6 s
            # weight shifts, on a swaying torso (measured: 0.0053 of 0.004, -0.0052 of -0.006)
            assert abs(estimator.gyro_bias[2] - bias[2]) < 0.001
            np.testing.assert_allclose(estimator.gyro_bias[:2], bias[:2], atol=0.003)
    walk_time = len(samples) * DT
    # uncalibrated, the yaw turns at the bias rate; calibrated, at what is left of it
    assert drift[0.0] > 0.8 * bias[2] * walk_time
    assert drift[1.0] < 0.1 * drift[0.0]


def test_gyro_bias_is_held_on_one_foot(robot, walk):
    """No calibration outside standing: a single support's rates are motion, not bias."""
    samples, _, _, _, phases = walk
    estimator = StateEstimator(robot, EstimatorConfig(yaw_source='gyro'))
    bias = np.array([0.0, 0.0, 0.01])
    for k, sample in enumerate(_biased(samples[:1], bias, np.random.default_rng(8), 250)):
        estimator.update(sample, k * DT)
    calibrated = estimator.gyro_bias
    assert abs(calibrated[2] - 0.01) < 0.0015
    single = [s for s, phase in zip(samples, phases) if phase is Phase.LEFT_STANCE][:20]
    assert len(single) == 20
    # a steady single support (the same sample), the gyro reading a yaw rate beside the bias
    t = 251 * DT
    for sample in [single[0]] * 100:
        t += DT
        estimator.update(dataclasses.replace(sample, gyroscope=bias + [0.0, 0.0, 0.02]), t)
    np.testing.assert_array_equal(estimator.gyro_bias, calibrated)


def test_gyro_bias_options_are_validated():
    for name, value in (('gyro_bias_time_constant', -1.0), ('gyro_still_time', math.nan),
                        ('gyro_still_rate', 0.0)):
        with pytest.raises(ValueError, match=name):
            EstimatorConfig(**{name: value})


def test_estimate_is_continuous_across_support_switches(robot, walk):
    samples, _, _, torso_truth, _ = walk
    outputs = _estimate(robot, samples, torso_truth)
    position = np.array([o.com_position for o in outputs])
    jumps = np.linalg.norm(np.diff(position, axis=0), axis=1)
    assert np.max(jumps) < 0.004  # [m] per 12 ms cycle: no re-anchoring jumps


def test_bad_samples_repeat_the_last_estimate(robot, walk):
    samples, _, _, torso_truth, _ = walk
    estimator = StateEstimator(robot)
    first = estimator.update(samples[0], 0.0)
    assert first.valid
    broken = dataclasses.replace(samples[1], joint_positions=np.full(25, np.nan))
    out = estimator.update(broken, DT)
    assert not out.valid and 'NaN' in out.message
    np.testing.assert_array_equal(out.com_position, first.com_position)
    for bad in (dataclasses.replace(samples[1], fsr=np.zeros(3)),
                dataclasses.replace(samples[1], gyroscope=None)):
        assert not estimator.update(bad, DT).valid
    assert not estimator.update(samples[1], 0.0).valid  # time did not advance
    assert estimator.update(samples[1], DT).valid
    fresh = StateEstimator(robot)
    out = fresh.update(broken, 0.0)
    assert not out.valid and np.all(np.isnan(out.com_position))


def test_estimator_config_validation():
    with pytest.raises(ValueError, match='yaw_source'):
        EstimatorConfig(yaw_source='magnetometer')
    with pytest.raises(ValueError, match='switch_fraction'):
        EstimatorConfig(switch_fraction=0.5)
    with pytest.raises(ValueError, match='com_measurement_std'):
        EstimatorConfig(com_measurement_std=0.0)


def test_reset_redefines_odom(robot, walk):
    samples, _, _, _, _ = walk
    estimator = StateEstimator(robot)
    estimator.update(samples[0], 0.0)
    estimator.reset(torso_xy=(1.0, 2.0), yaw=math.pi / 2)
    out = estimator.update(samples[1], DT)
    np.testing.assert_allclose(out.torso_position[:2], (1.0, 2.0), atol=1e-9)
    assert rpy_of(rotation_from(out.torso_orientation))[2] == pytest.approx(math.pi / 2,
                                                                           abs=0.01)


def test_rotation_of_quaternion_inverts_quaternion_of():
    rng = np.random.default_rng(4)
    for _ in range(20):
        rotation = rotation_rpy(*rng.uniform(-3.0, 3.0, 3))
        np.testing.assert_allclose(rotation_of_quaternion(quaternion_of(rotation)), rotation,
                                   atol=1e-12)


# --- the accelerometer's convention and plausibility ------------------------------------------
def _negated(samples):
    """The samples as LoLA gives them: the specific force negated."""
    return [dataclasses.replace(s, accelerometer=-s.accelerometer) for s in samples]


def test_lolas_sign_is_found_standing_and_gives_the_same_estimate(robot, walk):
    samples, _, _, torso_truth, _ = walk
    for use_angle in (False, True):  # without the angle the accelerometer makes the tilt
        reference = _estimate(robot, samples, torso_truth,
                              EstimatorConfig(accelerometer='sim', use_angle=use_angle))
        for convention in ('auto', 'lola'):
            outputs = _estimate(robot, _negated(samples), torso_truth, EstimatorConfig(
                accelerometer=convention, use_angle=use_angle))
            assert all(o.valid for o in outputs), convention
            for mine, theirs in zip(outputs, reference):
                np.testing.assert_array_equal(mine.com_position, theirs.com_position)
    estimator = StateEstimator(robot)
    assert estimator.accelerometer_sign is None
    estimator.update(_negated(samples)[0], 0.0)
    assert estimator.accelerometer_sign == -1.0
    estimator.reset()
    assert estimator.accelerometer_sign == -1.0  # a sensor property: kept


def test_an_upside_down_reading_is_never_valid(robot, walk):
    # LoLA's sign taken for the specific force: it used to give roll 180 deg, CoM z -0.26 m,
    # valid; now an error naming the parameter, whether the tilt comes from it or the angle
    samples, _, _, torso_truth, _ = walk
    # the walk after 0.36 s of standing still (the check needs gyro_still_time 0.3 s of it)
    samples = [samples[0]] * 30 + list(samples)
    for use_angle in (False, True):
        outputs = _estimate(robot, _negated(samples), torso_truth,
                            EstimatorConfig(accelerometer='sim', use_angle=use_angle))
        assert not any(o.valid for o in outputs)
        latched = [o for o in outputs if o.config_error]
        assert latched and all('convention mismatch:' in o.message for o in latched)
        assert 'estimator.accelerometer' in latched[0].message and 'lola' in latched[0].message
        # before it is latched (0.3 s standing), each still sample says so, not valid
        assert all(o.config_error or 'implausible' in o.message or
                   "off the legs' kinematic vertical" in o.message for o in outputs)


def test_a_still_double_support_is_no_convention_evidence_until_it_lasts(robot, walk):
    # on a loaded machine a walk's double support (0.05 s, both feet loaded, the gyro quiet)
    # with gravity 31 deg off the support sole's vertical (a foot still landing) latched
    # "convention mismatch ... until a restart": the walk never went on. Evidence is only a
    # robot that has stood still for gyro_still_time
    samples, _, _, _, _ = walk
    still = samples[0]
    tilt = math.radians(31.0)
    off = dataclasses.replace(still, accelerometer=GRAVITY * np.array(
        [math.sin(tilt), 0.0, math.cos(tilt)]), gyroscope=np.zeros(3), angle=None)
    config = EstimatorConfig(accelerometer='sim', use_angle=False)
    estimator = StateEstimator(robot, config)
    k = 0
    for sample in [still] * 40 + [off] * 4 + [still] * 10:  # 0.048 s of it
        out = estimator.update(sample, k * DT)
        k += 1
        assert not out.config_error
        assert out.valid == (sample is still), out.message  # (those samples are not valid)
    assert out.valid
    latched = []
    for sample in [off] * 40:  # 0.48 s standing like that: evidence
        latched.append(estimator.update(sample, k * DT))
        k += 1
    assert not latched[20].config_error  # (0.25 s in: not yet)
    assert latched[-1].config_error and 'mismatch' in latched[-1].message
    assert not estimator.update(still, k * DT).valid  # latched until a restart


def test_auto_waits_for_the_robot_to_stand_still(robot, walk):
    samples, _, _, _, _ = walk
    estimator = StateEstimator(robot)
    lifted = dataclasses.replace(samples[0], fsr=np.zeros(8))  # nobody on the feet
    swinging = dataclasses.replace(samples[0], gyroscope=np.array([0.0, 1.0, 0.0]))
    sideways = dataclasses.replace(samples[0], accelerometer=np.array([GRAVITY, 0.0, 0.0]))
    for k, sample in enumerate((lifted, swinging, sideways)):
        out = estimator.update(sample, k * DT)
        assert not out.valid and 'convention not' in out.message and not out.config_error
        assert estimator.accelerometer_sign is None
    assert estimator.update(samples[0], 3 * DT).valid


def test_a_fallen_robot_lying_still_is_no_convention_mismatch(robot, walk):
    # lying on its side after a fall, still, its feet touching the ground (0.4 kg each in
    # PyBullet): gravity across the legs is no evidence against the sign found standing; it
    # latched "mismatch ... until a restart", and the robot put back on its feet never got a
    # valid estimate again
    samples, _, _, _, _ = walk
    lying = dict(accelerometer=np.array([0.0, GRAVITY, 0.0]), fsr=np.full(8, 0.1),
                 gyroscope=np.zeros(3))
    for angle in (np.array([-1.6, 0.7]), None):  # the IMU's angle, or none (then: the load)
        estimator = StateEstimator(robot)
        assert estimator.update(samples[0], 0.0).valid  # the sign found standing
        lain = [estimator.update(dataclasses.replace(samples[0], angle=angle, **lying), k * DT)
                for k in range(1, 20)]
        assert not any(o.config_error or 'mismatch' in o.message for o in lain)
        assert not lain[-1].valid  # (implausible: tilted, or lifted)
        back = [estimator.update(samples[0], k * DT) for k in range(20, 120)]  # on its feet
        assert not any(o.config_error for o in back) and back[-1].valid


@pytest.mark.parametrize('change, config, message', [
    ({'angle': np.array([0.9, 0.0])}, {}, 'torso roll 52 deg'),
    ({'angle': np.array([0.0, -0.7])}, {}, 'pitch -40 deg'),
    ({}, {'min_com_height': 0.27}, "outside the model's range [0.270, 0.318]"),
    ({}, {'max_com_height': 0.2}, "outside the model's range [0.150, 0.200]"),
])
def test_an_implausible_estimate_is_never_valid(robot, walk, change, config, message):
    samples, _, _, torso_truth, _ = walk
    samples = [dataclasses.replace(s, **change) for s in samples[:30]]
    outputs = _estimate(robot, samples, torso_truth, EstimatorConfig(**config))
    assert not any(o.valid for o in outputs)
    assert message in outputs[-1].message and not outputs[-1].config_error


def test_a_gravity_far_from_g_is_never_valid(robot, walk):
    samples, _, _, torso_truth, _ = walk
    in_g = [dataclasses.replace(s, accelerometer=s.accelerometer / GRAVITY) for s in samples[:30]]
    outputs = _estimate(robot, in_g, torso_truth, EstimatorConfig(accelerometer='sim'))
    assert not any(o.valid for o in outputs)
    assert 'implausible accelerometer: |a| = 1.00' in outputs[-1].message
    # the check is low-passed: a step's impact does not make the estimate invalid
    spiky = list(samples[:40])
    spiky[20] = dataclasses.replace(spiky[20], accelerometer=spiky[20].accelerometer * 3.0)
    assert all(o.valid for o in _estimate(robot, spiky, torso_truth))


def test_the_models_com_range():
    robot = RobotModel.from_urdf(nao.urdf_path())
    low, high = StateEstimator(robot).com_height_range
    assert low == 0.15 and high == pytest.approx(0.2975 + 0.02, abs=1e-3)
    with pytest.raises(ConfigError, match='accelerometer'):
        EstimatorConfig(accelerometer='naoqi')
    with pytest.raises(ConfigError, match='max_com_height'):
        EstimatorConfig(min_com_height=0.2, max_com_height=0.1)


def test_an_unseen_support_switch_is_anchored_by_the_planned_step_not_the_plans_frame(robot):
    # the priors are the planner's footsteps, in the plan's frame; the odometry's frame is
    # another (after 15 s under rclpy 95 mm apart): anchored at the prior itself the estimate
    # jumped by that offset. Whatever rigid transform separates the frames, the new sole is
    # where the planned step from the old support puts it in the odometry
    from ismpc_core.estimation.estimator import _Anchor
    rng = np.random.default_rng(4)
    estimator = StateEstimator(robot)
    for _ in range(20):
        old_xy, old_yaw = rng.uniform(-2, 2, 2), rng.uniform(-3, 3)
        step = rng.uniform([-0.05, 0.08], [0.1, 0.12])  # in the old sole's frame
        turn_step = rng.uniform(-0.3, 0.3)
        c, s = math.cos(old_yaw), math.sin(old_yaw)
        new_xy = old_xy + np.array([c * step[0] - s * step[1], s * step[0] + c * step[1]])
        new_yaw = old_yaw + turn_step
        # the plan's frame: rotated by phi and shifted by t against the odometry
        phi, t = rng.uniform(-0.5, 0.5), rng.uniform(-0.2, 0.2, 2)
        cp, sp = math.cos(phi), math.sin(phi)

        def planned(xy, yaw, cp=cp, sp=sp, t=t, phi=phi):
            return (cp * xy[0] - sp * xy[1] + t[0], sp * xy[0] + cp * xy[1] + t[1], yaw + phi)
        estimator._anchor = _Anchor(Side.LEFT, np.array([*old_xy, 0.0]), old_yaw)
        estimator._priors = {}
        estimator.set_support_prior(Side.LEFT, *planned(old_xy, old_yaw))
        estimator.set_support_prior(Side.RIGHT, *planned(new_xy, new_yaw))
        anchor = estimator._prior_anchor(Side.RIGHT)
        np.testing.assert_allclose(anchor.position[:2], new_xy, atol=1e-12)
        assert anchor.yaw == pytest.approx(new_yaw, abs=1e-12)
    # without the old support's prior: the prior itself (as before)
    estimator._priors = {}
    estimator.set_support_prior(Side.RIGHT, 0.3, -0.1, 0.2)
    anchor = estimator._prior_anchor(Side.RIGHT)
    assert anchor.position[:2].tolist() == [0.3, -0.1] and anchor.yaw == 0.2


def test_an_unseen_switch_after_a_short_gap_carries_the_torso_through_it(robot, walk):
    # after a gap of samples up to unseen_switch_predict_gap the new sole is placed by the
    # kinematics from the torso predicted at constant velocity: p + v dt + R s, whatever the
    # planner's footsteps say (a foot that landed off its plan); after a longer gap, or
    # without a finite last estimate, the prior
    from ismpc_core.estimation.estimator import _Anchor
    estimator = StateEstimator(robot)
    estimator.update(walk[0][0], 0.0)  # a last estimate
    last = estimator.output
    soles = {side: np.eye(4) for side in Side}
    soles[Side.LEFT][0:3, 3] = [0.0, 0.05, -0.3]
    soles[Side.RIGHT][0:3, 3] = [0.01, -0.05, -0.3]
    estimator._anchor = _Anchor(Side.LEFT, np.array([0.2, 0.1, 0.0]), 0.0)
    estimator.set_support_prior(Side.RIGHT, 5.0, 5.0, 0.0)  # far off: must not be used
    velocity = np.array([0.1, -0.2, 0.0])
    estimator._last = dataclasses.replace(last, torso_linear_velocity=velocity)
    dt = 0.15
    assert estimator._predictable(dt) and not estimator._predictable(0.25)
    anchor = estimator._predicted_anchor(Side.RIGHT, np.eye(3), soles, np.zeros(3), dt)
    expected = last.torso_position + velocity * dt + np.array([0.01, -0.05, -0.3])
    np.testing.assert_allclose(anchor.position[:2], expected[:2], atol=1e-12)
    assert anchor.side is Side.RIGHT and anchor.position[2] == 0.0 and anchor.yaw == 0.0
    estimator._last = dataclasses.replace(last, torso_linear_velocity=np.full(3, np.nan))
    assert not estimator._predictable(dt)
    with pytest.raises(ConfigError, match='unseen_switch_predict_gap'):
        EstimatorConfig(unseen_switch_predict_gap=-0.1)


# --- a push: the support sole turning under the robot (docs/push-recovery.md, "The estimate
# after a push"), on a rigid two-legged body whose joints do not move --------------------------
class _RigidLegs:
    """Kinematics of a rigid body: the soles' pitch relative to the torso from joints[0]
    (left) and joints[1] (right), else fixed; soles 0.3 m below the torso, CoM 0.25 m above
    the soles."""

    def soles_and_com_in_torso(self, joints):
        soles = []
        for side, y in ((0, 0.05), (1, -0.05)):
            sole = np.eye(4)
            sole[0:3, 0:3] = rotation_rpy(0.0, float(joints[side]), 0.0)
            sole[0:3, 3] = (0.0, y, -0.3)
            soles.append(sole)
        return soles[0], soles[1], np.array([0.0, 0.0, -0.05])


def _front_loads(side: Side, total: float = 5.3) -> np.ndarray:
    """All the load on one sole's two front cells (a sole on its toe)."""
    fsr = np.zeros(8)
    offset = 0 if side is Side.LEFT else 4
    fsr[offset:offset + 2] = total / 2
    return fsr


def _turn_about(pivot, rotation, point):
    return pivot + rotation @ (np.asarray(point) - pivot)


def _rigid_turn(axis: str, angle_of_t, times, pivot):
    """Samples and the true CoM of the rigid body (upright, left sole centred at (0, 0.05, 0))
    turned by angle_of_t(t) about `axis` ('y' pitch, 'z' yaw) through the world point `pivot`,
    the left sole on its toe; gyro = the body rate (one axis: exact), IMU angle = the tilt."""
    samples, com, previous = [], [], None
    for t in times:
        angle = angle_of_t(t)
        rotation = rotation_rpy(0.0, angle, 0.0) if axis == 'y' else rotation_rpy(0, 0, angle)
        rate = 0.0 if previous is None else (angle - previous[1]) / (t - previous[0])
        previous = (t, angle)
        gyro = np.array([0.0, rate, 0.0]) if axis == 'y' else np.array([0.0, 0.0, rate])
        roll, pitch, _ = rpy_of(rotation)
        samples.append(EstimatorInput(np.zeros(25), rotation.T @ np.array([0.0, 0.0, GRAVITY]),
                                      gyro, _front_loads(Side.LEFT), np.array([roll, pitch])))
        com.append(_turn_about(pivot, rotation, (0.0, 0.0, 0.25)))
    return samples, np.array(com)


def _rigid_errors(samples, truth, times, **config):
    estimator = StateEstimator(_RigidLegs(), EstimatorConfig(accelerometer='sim', **config))
    outputs = [estimator.update(s, t) for s, t in zip(samples, times)]
    assert all(o.valid for o in outputs), [o.message for o in outputs if not o.valid][:1]
    estimate = np.array([o.com_position for o in outputs])
    return np.linalg.norm(estimate[:, :2] - truth[:, :2], axis=1)


# the left sole's centre of pressure on its two front cells (NAO_FSR_CELLS_IN_SOLE)
_TOE = np.array([0.05025, 0.05 + (0.0299 - 0.0231) / 2, 0.0])


def test_a_sole_rolling_over_its_toe_is_in_the_gyro_fused_tilt_at_once():
    # 0.1 rad in 0.1 s about the front edge (an 18 N forward push rolls the sole so): the
    # kinematic fusion's offset lags (tau 0.03 s: the CoM 0.25 m above the sole ~7 mm
    # behind), the gyro's does not
    times = np.arange(0.0, 0.7, DT)
    samples, truth = _rigid_turn('y', lambda t: float(np.clip(t - 0.3, 0.0, 0.1)), times, _TOE)
    lagging = _rigid_errors(samples, truth, times, tilt_fusion='kinematics',
                            tilt_fusion_time_constant=0.03)
    gyro = _rigid_errors(samples, truth, times, tilt_fusion='gyro',
                         tilt_fusion_time_constant=0.1)
    assert lagging.max() > 5e-3
    assert gyro.max() < 1.5e-3  # (the CoM filter's own lag behind the turn)


def test_a_sole_spinning_on_its_toe_moves_the_anchor_about_the_centre_of_pressure():
    # 0.2 rad of yaw in 0.2 s about the toe, 50 mm ahead of the sole's centre: a fixed anchor
    # (the centre) puts |(Rz - I)(centre - toe)| = 10 mm into the CoM estimate
    times = np.arange(0.0, 0.8, DT)
    samples, truth = _rigid_turn('z', lambda t: float(np.clip(t - 0.3, 0.0, 0.2)), times, _TOE)
    fixed = _rigid_errors(samples, truth, times, yaw_source='gyro', tilt_fusion='gyro',
                          pivot_on_cop=False)
    pivoting = _rigid_errors(samples, truth, times, yaw_source='gyro', tilt_fusion='gyro')
    assert fixed[-1] > 8e-3
    assert pivoting.max() < 0.5e-3


def test_the_kinematic_tilt_fusion_is_continuous_across_a_support_switch():
    # the left sole rolled 0.05 rad onto its toe (the torso upright: the kinematic tilt through
    # it is -0.05, the IMU - kinematic offset +0.05), then the right one lands flat and takes
    # the load: the tilt through it is 0, and the offset of the rolled sole added to it
    # stepped the tilt by 0.05 rad, the CoM estimate by 0.05 x 0.25 m in one sample
    config = EstimatorConfig(accelerometer='sim', tilt_fusion='kinematics',
                             tilt_fusion_time_constant=0.03, pivot_on_cop=False)
    estimator = StateEstimator(_RigidLegs(), config)
    upright = (np.array([0.0, 0.0, GRAVITY]), np.zeros(3), np.zeros(2))
    positions = []
    for k in range(80):
        right_loaded = k >= 50
        joints = np.zeros(25)
        joints[0] = 0.05  # the left sole pitched down at the front: on its toe
        fsr = _front_loads(Side.RIGHT) if right_loaded else _front_loads(Side.LEFT)
        if right_loaded:
            fsr[4:8] = 5.3 / 4  # flat: all four cells
        out = estimator.update(EstimatorInput(joints, upright[0], upright[1], fsr, upright[2]),
                               k * DT)
        assert out.valid, out.message
        assert out.support is (Side.RIGHT if right_loaded else Side.LEFT)
        positions.append(out.com_position)
    steps = np.linalg.norm(np.diff(np.array(positions)[:, :2], axis=0), axis=1)
    assert steps[45:].max() < 1e-3
