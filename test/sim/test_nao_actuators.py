"""The NAO's actuators in the simulator: one hip yaw-pitch motor, DC motor line, dead band."""

import numpy as np
import pytest

from ismpc_sim_bridge import model
from ismpc_sim_bridge.physics import NaoSim, NaoSimConfig, dc_motor_torque_limit

IDX = model.LOLA_INDEX


@pytest.fixture(scope='module')
def sim():
    with NaoSim(seed=3) as nao:
        yield nao


def _joint_torque(sim, name):
    client = sim.client
    index = next(i for i in range(client.getNumJoints(sim.robot))
                 if client.getJointInfo(sim.robot, i)[1].decode() == name)
    return client.getJointState(sim.robot, index)[3]


def test_the_dc_motor_line_and_the_current_limit():
    line, omega0 = 8.0, 4.0
    assert dc_motor_torque_limit(3.0, 0.0, line, omega0) == pytest.approx(3.0)  # current
    assert dc_motor_torque_limit(3.0, 3.0, line, omega0) == pytest.approx(2.0)  # the line
    assert dc_motor_torque_limit(3.0, -3.0, line, omega0) == pytest.approx(2.0)  # either sign
    assert dc_motor_torque_limit(3.0, 5.0, line, omega0, 0.05) == pytest.approx(0.05)
    assert dc_motor_torque_limit(0.0, 0.0, line, omega0, 0.05) == pytest.approx(0.05)  # limp


def test_hip_yaw_pitch_is_one_joint_with_one_motor(sim):
    sim.reset()
    sim.apply_joint_positions([IDX['LHipYawPitch']], [-0.3])
    for k in range(60):
        sim.step_cycle()
        q = sim.urdf_joint_positions()
        # a gear constraint, solved with the contacts in 30 iterations: a few mrad apart
        # while the feet on the ground load it, like the real linkage's backlash
        tolerance = 6e-3 if k < 20 else 3e-3
        assert q['RHipYawPitch'] == pytest.approx(q['LHipYawPitch'], abs=tolerance)
        assert _joint_torque(sim, 'RHipYawPitch') == 0.0  # no motor of its own
    assert q['LHipYawPitch'] == pytest.approx(-0.3, abs=0.01)
    assert not sim.last_sample.fall.fell


def test_a_fast_knee_stays_under_its_motor_line(sim):
    sim.reset()
    cfg = sim.config
    knees = [IDX['LKneePitch'], IDX['RKneePitch']]
    motor = model.LEG_MOTORS['LKneePitch']
    start = sim.last_sample.sensors.joint_positions[knees]
    sim.apply_joint_positions(knees, start + 0.5)  # a sudden crouch: far beyond no-load speed
    saturated = 0
    for _ in range(10):
        sensors = sim.step_cycle().sensors
        speed = np.abs(sensors.joint_velocities[knees])
        torque = np.abs(sensors.joint_efforts[knees])
        line = cfg.gear_efficiency * motor.stall_torque * (1.0 - speed / motor.no_load_speed)
        # the limit is set from the speed at the start of each 2 ms step: allow its change
        assert np.all(torque <= np.maximum(line, 0.0) + 0.4)
        saturated += int(np.any((speed > 1.0) & (torque > 0.5 * line)))
    assert saturated > 0  # the line was reached, not just respected
    assert np.max(np.abs(sim.last_sample.sensors.joint_velocities)) <= motor.no_load_speed + 0.1


def test_a_loaded_leg_joint_rests_at_the_edge_of_the_dead_band():
    with NaoSim(seed=3, config=NaoSimConfig(joint_position_noise=0.0)) as nao:
        nao.run(1.0)
        true = model.urdf_to_lola_positions(nao.urdf_joint_positions())
        error = np.abs(true - nao.lola.positions)
        band = nao.config.servo_dead_band
        legs = [IDX[f'{s}{j}'] for s in 'LR' for j in ('HipPitch', 'KneePitch', 'AnklePitch')]
        assert np.all(error[legs] <= band + 1e-3)  # + what 30 solver iterations leave
    with NaoSim(seed=3, config=NaoSimConfig(joint_position_noise=0.0,
                                            servo_dead_band=0.0)) as stiff:
        stiff.run(1.0)
        true = model.urdf_to_lola_positions(stiff.urdf_joint_positions())
        stiff_error = np.abs(true - stiff.lola.positions)
    # the loaded joints sag by about the band more than a servo without one lets them
    assert np.all(error[legs] - stiff_error[legs] > 0.7 * band)
