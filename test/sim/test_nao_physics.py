"""The simulator core: standing, sensors, ground truth, pushes and falls (headless, seeded)."""

import math

import numpy as np
import pytest

from ismpc_sim_bridge import model
from ismpc_sim_bridge.physics import NaoSim, NaoSimConfig, fall_reason


@pytest.fixture(scope='module')
def sim():
    with NaoSim(seed=7) as nao:
        yield nao


def test_config_validation_names_the_field():
    with pytest.raises(ValueError, match='physics_dt'):
        NaoSimConfig(physics_dt=0.003)
    with pytest.raises(ValueError, match='lola_cycle'):
        NaoSimConfig(physics_dt=0.0007)
    with pytest.raises(ValueError, match='initial_stiffness'):
        NaoSimConfig(initial_stiffness=1.5)
    with pytest.raises(ValueError, match='accelerometer_noise'):
        NaoSimConfig(accelerometer_noise=-1.0)
    assert NaoSimConfig(physics_dt=0.0005).substeps == 24
    assert NaoSimConfig().substeps == 6  # the 2 ms default


def test_reset_state(sim):
    sample = sim.reset()
    truth = sample.ground_truth
    assert sample.time == 0.0 and not sample.fall.fell
    assert sim.total_mass == pytest.approx(model.TOTAL_MASS, abs=1e-6)
    # standing posture: CoM 0.26 m above the soles, over the sole centres, soles on the ground
    assert truth.com_position[2] == pytest.approx(0.26, abs=2e-3)
    assert truth.left_sole_position[2] == pytest.approx(0.0, abs=1e-3)
    # ankles under the hips (100 mm apart), sole centres 5.62 mm outward of each
    assert truth.right_sole_position[1] - truth.left_sole_position[1] == pytest.approx(-0.11124)
    assert truth.com_position[0] == pytest.approx(truth.left_sole_position[0], abs=1e-3)
    assert np.allclose(sample.sensors.joint_stiffnesses, 1.0)


def test_stands_five_seconds_and_sensors_read_standing(sim):
    sim.reset()
    samples = [sim.step_cycle() for _ in range(int(round(5.0 / 0.012)))]
    last = samples[-1]
    assert last.time == pytest.approx(5.0, abs=0.012)
    assert not any(s.fall.fell for s in samples)
    com = np.array([s.ground_truth.com_position for s in samples])
    assert np.all(np.abs(com[:, 2] - 0.26) < 0.005)  # CoM height held
    assert np.ptp(com[:, 0]) < 0.002 and np.ptp(com[:, 1]) < 0.002  # no drift
    for start, end in ((samples[0].ground_truth.left_sole_position,
                        last.ground_truth.left_sole_position),
                       (samples[0].ground_truth.right_sole_position,
                        last.ground_truth.right_sole_position)):
        assert np.linalg.norm(end[:2] - start[:2]) < 2e-4  # the feet do not creep
    late = samples[-100:]
    fsr = np.array([s.sensors.fsr for s in late])
    assert fsr.sum(1).mean() == pytest.approx(sim.total_mass, rel=0.02)  # FSR total = mass
    assert np.all(fsr > 0.2)  # every cell loaded standing flat
    # both feet carry about half the weight
    assert fsr[:, :4].sum(1).mean() == pytest.approx(fsr[:, 4:].sum(1).mean(), rel=0.25)
    acc = np.array([s.sensors.accelerometer for s in late]).mean(0)
    assert acc[2] == pytest.approx(9.81, abs=0.1)
    assert np.all(np.abs(acc[:2]) < 0.1)
    gyro = np.array([s.sensors.gyroscope for s in late]).mean(0)
    assert np.all(np.abs(gyro) < 0.01)
    angle = np.array([s.sensors.angle for s in late]).mean(0)
    assert np.all(np.abs(angle) < 0.02)
    # CoP of the contacts under the CoM in static balance
    assert np.allclose(last.ground_truth.cop[:2], last.ground_truth.com_position[:2], atol=3e-3)
    assert last.ground_truth.contact_links == (model.LEFT_FOOT_LINK, model.RIGHT_FOOT_LINK)
    left = last.ground_truth.left_normal_force + last.ground_truth.right_normal_force
    assert left == pytest.approx(sim.total_mass * 9.81, rel=0.02)


def test_fsr_follow_the_centre_of_pressure(sim):
    """Leaning forward (ankles pitched down: negative AnklePitch) loads the front cells."""
    sim.reset()
    ankles = [model.LOLA_INDEX['LAnklePitch'], model.LOLA_INDEX['RAnklePitch']]
    q = sim.standing_posture[ankles]
    for k in range(40):  # ramp over 0.48 s: a step would rock the rigid robot onto its toes
        sim.apply_joint_positions(ankles, q - 0.06 * (k + 1) / 40)
        sim.step_cycle()
    sample = sim.run(1.0)
    assert not sample.fall.fell
    fsr = sample.sensors.fsr
    assert fsr[[0, 1, 4, 5]].sum() > 1.5 * fsr[[2, 3, 6, 7]].sum()  # front > back
    truth = sample.ground_truth
    sole_x = 0.5 * (truth.left_sole_position[0] + truth.right_sole_position[0])
    assert truth.cop[0] > sole_x + 0.01
    assert truth.cop[0] == pytest.approx(truth.com_position[0], abs=3e-3)  # static balance
    # the FSR centre of pressure (cell loads at the cell positions) agrees with the true one
    cells = np.vstack([model.FSR_POSITIONS_IN_SOLE['l'] + truth.left_sole_position,
                       model.FSR_POSITIONS_IN_SOLE['r'] + truth.right_sole_position])
    assert fsr @ cells[:, 0] / fsr.sum() == pytest.approx(truth.cop[0], abs=5e-3)


def _lift(sim, height: float, velocity=None, angular_velocity=None) -> None:
    """Reset, then put the robot's base `height` [m] up, with a base velocity if given."""
    sim.reset()
    client = sim.client
    position, orientation = client.getBasePositionAndOrientation(sim.robot)
    client.resetBasePositionAndOrientation(sim.robot, (position[0], position[1], height),
                                           orientation)
    if velocity is not None:
        client.resetBaseVelocity(sim.robot, velocity, angular_velocity)


def test_free_fall_reads_zero_specific_force(sim):
    _lift(sim, 2.0)
    sim.step_cycle()
    sample = sim.step_cycle()
    assert np.linalg.norm(sample.sensors.accelerometer) < 0.3
    assert sample.ground_truth.cop is None
    assert sample.ground_truth.com_velocity[2] < -0.1
    assert np.all(sample.sensors.fsr == 0.0)


def test_the_ground_truth_com_is_of_the_current_state_in_the_air(sim):
    # no link on the ground, so no contact read refreshes Bullet's cached link frames: the
    # CoM must still be that of the state the sample reports, not the step before's
    _lift(sim, 2.0, (0.3, 0.0, 0.0), (0.0, 2.0, 0.0))
    sim.step_cycle()
    sample = sim.step_cycle()
    client = sim.client
    assert not client.getContactPoints(bodyA=sim.robot)
    links = list(range(client.getNumJoints(sim.robot)))
    states = client.getLinkStates(sim.robot, links, computeForwardKinematics=1)
    positions = [client.getBasePositionAndOrientation(sim.robot)[0]] + [s[0] for s in states]
    masses = np.array([client.getDynamicsInfo(sim.robot, i)[0] for i in [-1] + links])[:, None]
    np.testing.assert_allclose(sample.ground_truth.com_position,
                               (masses * np.array(positions)).sum(0) / sim.total_mass,
                               rtol=0.0, atol=1e-12)


def test_gyroscope_and_ground_truth_follow_a_rotation(sim):
    sim.reset()
    client = sim.client
    position, orientation = client.getBasePositionAndOrientation(sim.robot)
    client.resetBasePositionAndOrientation(sim.robot, (position[0], position[1], 2.0),
                                           orientation)
    client.resetBaseVelocity(sim.robot, (0.0, 0.0, 0.0), (0.0, 0.0, 1.0))  # yaw 1 rad/s
    sample = sim.step_cycle()
    assert sample.sensors.gyroscope[2] == pytest.approx(1.0, abs=0.05)
    assert sample.ground_truth.torso_angular_velocity[2] == pytest.approx(1.0, abs=0.05)


@pytest.mark.parametrize('force, falls', [
    ((0.0, 15.0, 0.0), False),  # 1.5 N s: the capture point stays in the support polygon
    ((0.0, -15.0, 0.0), False),
    ((12.0, 0.0, 0.0), False),
    ((0.0, 60.0, 0.0), True),  # 6 N s: ~1.1 m/s CoM velocity, far outside
    ((40.0, 0.0, 0.0), True),
])
def test_push_falls_or_not_as_physics_says(sim, force, falls):
    sim.reset()
    sim.run(0.1)
    sim.push(force, duration=0.1)
    sample = sim.run(2.0)
    assert sample.fall.fell == falls
    if falls:
        assert sample.fall.fall_time > 0.1
        # fell in the push direction
        direction = np.array(force[:2]) / np.linalg.norm(force[:2])
        assert (sample.ground_truth.com_position[:2] @ direction) > 0.05


def test_push_rejects_bad_input(sim):
    with pytest.raises(ValueError, match='link'):
        sim.push((1.0, 0.0, 0.0), 0.1, link='NoSuchLink')
    with pytest.raises(ValueError, match='duration'):
        sim.push((1.0, 0.0, 0.0), -0.1)
    with pytest.raises(ValueError, match='force'):
        sim.push((1.0, 0.0), 0.1)


def test_push_on_a_named_link_moves_it(sim):
    sim.reset()
    sim.push((0.0, 0.0, 30.0), duration=0.1, link='LWrist')
    before = sim.urdf_joint_positions()['LShoulderPitch']
    sim.run(0.1)
    assert sim.urdf_joint_positions()['LShoulderPitch'] < before - 0.05  # arm lifted


def test_limp_robot_falls_and_the_fall_latches(sim):
    sample = sim.reset(stiffness=0.0)
    assert not sample.fall.fell
    sample = sim.run(1.5)
    assert sample.fall.fell
    assert sample.fall.reason in ('tilt', 'height') or sample.fall.reason.startswith('contact:')
    first = sample.fall.fall_time
    assert 0.0 < first < 1.5
    assert sim.step_cycle().fall.fall_time == first  # latched
    assert not sim.reset().fall.fell  # cleared by a reset


def test_fall_reason_definition():
    upright = np.eye(3)
    assert fall_reason(upright, 0.30, 0.31, []) == ''
    tilt = 0.6
    tilted = np.array([[1.0, 0.0, 0.0], [0.0, math.cos(tilt), -math.sin(tilt)],
                       [0.0, math.sin(tilt), math.cos(tilt)]])
    assert fall_reason(tilted, 0.30, 0.31, []) == 'tilt'
    assert fall_reason(upright, 0.18, 0.31, []) == 'height'  # below 60 % of 0.31 m
    assert fall_reason(upright, 0.30, 0.31, ['LWrist', 'Head']) == 'contact:Head,LWrist'


def test_seeded_noise_is_reproducible():
    readings = []
    for _ in range(2):
        with NaoSim(seed=11) as nao:
            nao.run(0.12)
            readings.append(nao.step_cycle().sensors.accelerometer)
    assert np.array_equal(readings[0], readings[1])


def test_the_com_and_the_noise_are_numpys_bit_for_bit(sim):
    # the CoM is summed on floats and the noise drawn at once (for speed): the same bits as
    # numpy's mass-weighted sum over the links and one rng.normal call per sensor
    sim.reset(seed=5)
    sim.apply_joint_positions([model.LOLA_INDEX['LKneePitch']], [0.6])  # something moving
    sample = sim.run(0.06)
    client = sim.client
    links = list(range(client.getNumJoints(sim.robot)))
    states = client.getLinkStates(sim.robot, links, computeLinkVelocity=1)
    positions = [client.getBasePositionAndOrientation(sim.robot)[0]] + [s[0] for s in states]
    velocities = [client.getBaseVelocity(sim.robot)[0]] + [s[6] for s in states]
    masses = np.array([client.getDynamicsInfo(sim.robot, i)[0] for i in [-1] + links])[:, None]
    truth = sample.ground_truth
    assert truth.com_position.tobytes() == (
        (masses * np.array(positions)).sum(0) / sim.total_mass).tobytes()
    assert truth.com_velocity.tobytes() == (
        (masses * np.array(velocities)).sum(0) / sim.total_mass).tobytes()
    cfg = sim.config
    rng = np.random.default_rng(5)
    for _ in range(6):  # the reset's sample and 5 cycles, each sensor's noise in turn
        joint_noise = rng.normal(0.0, cfg.joint_position_noise, 25)
        for scale, size in ((cfg.fsr_noise, 8), (cfg.accelerometer_noise, 3),
                            (cfg.gyroscope_noise, 3), (cfg.angle_noise, 2)):
            rng.normal(0.0, scale, size)
    joints = sim.urdf_joint_positions()
    measured = np.array([joints[n] for n in model.LOLA_JOINT_NAMES])
    assert sample.sensors.joint_positions.tobytes() == (measured + joint_noise).tobytes()


def test_limp_start_is_held_upright_while_its_joints_give_way_then_let_go():
    with NaoSim(seed=3) as nao:
        start = nao.reset(stiffness=0.0, hold=True)
        assert nao.held
        standing = nao.standing_posture
        for _ in range(80):  # ~1 s: limp, nobody commands
            sample = nao.step_cycle()
        assert nao.held and not sample.fall.fell
        np.testing.assert_array_equal(sample.sensors.joint_stiffnesses, 0.0)
        moved = np.abs(sample.sensors.joint_positions - standing)
        assert moved.max() > 0.2  # the arms hang, the knees give way
        knees = [model.LOLA_INDEX['LKneePitch'], model.LOLA_INDEX['RKneePitch']]
        assert moved[knees].min() > 0.02
        sunk = start.ground_truth.torso_position[2] - sample.ground_truth.torso_position[2]
        assert sunk == pytest.approx(nao.config.hold_sag, abs=0.005)
        # stiff legs at the measured posture: the hand lets go, the robot stands by itself
        nao.apply_joint_positions(list(range(25)), sample.sensors.joint_positions)
        nao.apply_joint_stiffnesses(list(range(25)), [0.5] * 25)
        nao.step_cycle()
        assert nao.held  # below hold_release_stiffness
        nao.apply_joint_stiffnesses(list(range(25)), [1.0] * 25)
        nao.step_cycle()
        assert not nao.held
        sample = nao.run(1.0)
        assert not sample.fall.fell
        assert sample.ground_truth.left_normal_force + sample.ground_truth.right_normal_force \
            == pytest.approx(nao.total_mass * 9.81, rel=0.05)
        assert not nao.reset().fall.fell and not nao.held  # a plain reset lets go too


def test_a_limp_robot_nobody_holds_falls():
    with NaoSim(seed=3) as nao:
        nao.reset(stiffness=0.0)
        assert nao.run(1.0).fall.fell  # why the real robot is held during its start-up
