"""LoLA command semantics: the pure state class, then their effect in the physics."""

import numpy as np
import pytest

from ismpc_core.errors import IsmpcError
from ismpc_sim_bridge import model
from ismpc_sim_bridge.errors import LolaCommandError
from ismpc_sim_bridge.lola import LolaCommandState
from ismpc_sim_bridge.physics import NaoSim, NaoSimConfig

IDX = model.LOLA_INDEX


def test_commands_merge_per_index_and_persist():
    lola = LolaCommandState()
    initial = lola.positions  # zeros clamped to the limits (the elbow rolls exclude 0)
    lola.apply_positions([IDX['HeadYaw'], IDX['LKneePitch']], [0.3, 1.0])
    lola.apply_positions([IDX['HeadPitch']], [0.2])
    q = lola.positions
    assert q[IDX['HeadYaw']] == pytest.approx(0.3)  # kept from the first message
    assert q[IDX['LKneePitch']] == pytest.approx(1.0)
    assert q[IDX['HeadPitch']] == pytest.approx(0.2)
    assert np.count_nonzero(q != initial) == 3
    lola.apply_stiffnesses([IDX['HeadYaw']], [0.7])
    lola.apply_stiffnesses([], [])  # empty message: nothing changes
    assert lola.stiffnesses[IDX['HeadYaw']] == pytest.approx(0.7)
    assert np.count_nonzero(lola.stiffnesses) == 1
    lola.apply_positions([0, 0], [0.1, 0.2])  # repeated index: the last value wins
    assert lola.positions[0] == pytest.approx(0.2)


@pytest.mark.parametrize('indexes, values, field', [
    ([0, 1], [0.1], 'positions'),
    ([0], [0.1, 0.2], 'positions'),
    ([25], [0.1], 'indexes'),
    ([-1], [0.1], 'indexes'),
    ([0.5], [0.1], 'indexes'),
    ([0, 1], [0.1, float('nan')], 'positions'),
])
def test_bad_position_command_is_rejected_whole(indexes, values, field):
    lola = LolaCommandState(positions=np.full(25, 0.01), stiffnesses=np.ones(25))
    before = lola.positions
    with pytest.raises(LolaCommandError) as info:
        lola.apply_positions(indexes, values)
    assert info.value.field == field
    assert isinstance(info.value, IsmpcError)
    assert np.array_equal(lola.positions, before)  # nothing applied


@pytest.mark.parametrize('as_array', [False, True])
def test_a_command_for_every_joint_merges_as_one_per_index(as_array):
    # every joint in order takes a path of its own (no indexing): the same state, bit for bit,
    # as the same command in two halves, and rejected whole as any other
    rng = np.random.default_rng(4)
    positions = rng.uniform(-3.0, 3.0, 25)  # beyond some limits: clamped
    stiffnesses = rng.uniform(-0.5, 1.5, 25)
    indexes = np.arange(25) if as_array else list(range(25))
    whole, halves = LolaCommandState(), LolaCommandState()
    whole.apply_positions(indexes, positions)
    whole.apply_stiffnesses(indexes, stiffnesses)
    for part in (slice(0, 12), slice(12, 25)):
        halves.apply_positions(list(range(25))[part][::-1], positions[part][::-1])
        halves.apply_stiffnesses(list(range(25))[part], stiffnesses[part])
    assert whole.positions.tobytes() == halves.positions.tobytes()
    assert whole.stiffnesses.tobytes() == halves.stiffnesses.tobytes()
    before = whole.positions
    with pytest.raises(LolaCommandError, match='25 indexes but 24 positions') as info:
        whole.apply_positions(indexes, positions[:24])
    assert info.value.field == 'positions'
    with pytest.raises(LolaCommandError, match='non-finite') as info:
        whole.apply_stiffnesses(indexes, np.full(25, np.inf))
    assert info.value.field == 'stiffnesses'
    assert np.array_equal(whole.positions, before)


def test_bad_stiffness_command_is_rejected_whole():
    lola = LolaCommandState(stiffnesses=np.full(25, 0.5))
    with pytest.raises(LolaCommandError, match='stiffnesses'):
        lola.apply_stiffnesses([0, 1, 2], [1.0, 1.0])
    assert np.all(lola.stiffnesses == 0.5)


def test_targets_and_stiffnesses_are_clamped():
    lola = LolaCommandState()
    lola.apply_positions([IDX['LKneePitch'], IDX['RElbowRoll']], [5.0, -5.0])
    knee, elbow = IDX['LKneePitch'], IDX['RElbowRoll']
    assert lola.positions[knee] == pytest.approx(model.LOLA_UPPER_LIMITS[knee])
    assert lola.positions[elbow] == pytest.approx(model.LOLA_LOWER_LIMITS[elbow])
    lola.apply_stiffnesses([0, 1], [1.5, -0.2])
    assert lola.stiffnesses[0] == 1.0 and lola.stiffnesses[1] == 0.0


def test_lhipyawpitch_drives_both_hips():
    lola = LolaCommandState()
    lola.apply_positions([IDX['LHipYawPitch']], [-0.4])
    lola.apply_stiffnesses([IDX['LHipYawPitch']], [0.8])
    urdf_q = dict(zip(model.URDF_JOINT_NAMES, lola.urdf_positions()))
    urdf_s = dict(zip(model.URDF_JOINT_NAMES, lola.urdf_stiffnesses()))
    assert urdf_q['RHipYawPitch'] == urdf_q['LHipYawPitch'] == pytest.approx(-0.4)
    assert urdf_s['RHipYawPitch'] == urdf_s['LHipYawPitch'] == pytest.approx(0.8)


# --- in the physics ------------------------------------------------------------------------------
@pytest.fixture(scope='module')
def sim():
    with NaoSim(seed=1, config=NaoSimConfig(joint_position_noise=0.0)) as nao:
        yield nao


def test_sim_rejects_a_mismatched_command(sim):
    sim.reset()
    before = sim.lola.positions
    with pytest.raises(LolaCommandError):
        sim.apply_joint_positions([0, 1], [0.5])
    assert np.array_equal(sim.lola.positions, before)


def test_sim_hip_yaw_pitch_coupling(sim):
    sim.reset()
    sim.apply_joint_positions([IDX['LHipYawPitch']], [-0.2])
    sim.run(0.3)
    joints = sim.urdf_joint_positions()
    assert joints['LHipYawPitch'] == pytest.approx(-0.2, abs=0.02)
    assert joints['RHipYawPitch'] == pytest.approx(joints['LHipYawPitch'], abs=0.02)


def _raise_arm(sim, stiffness: float):
    """Ask for a horizontal left arm (from hanging) at a stiffness; shoulder samples over 1.2 s.

    Returns:
        (positions [rad], motor torques [N m]) of LShoulderPitch per cycle.
    """
    sim.reset()
    j = IDX['LShoulderPitch']
    sim.apply_joint_stiffnesses([j], [stiffness])
    sim.apply_joint_positions([j], [0.0])  # arm forward, horizontal: gravity torque ~0.5 N m
    samples = [sim.step_cycle() for _ in range(100)]
    return (np.array([s.sensors.joint_positions[j] for s in samples]),
            np.array([s.sensors.joint_efforts[j] for s in samples]))


def test_stiffness_scales_the_servo_and_zero_is_limp(sim):
    j = IDX['LShoulderPitch']
    effort = model.LOLA_MAX_EFFORT[j]
    q_full, tau_full = _raise_arm(sim, 1.0)
    assert np.all(np.abs(q_full[-40:]) < 0.02)  # holds the arm horizontal
    assert np.all(np.abs(tau_full[-40:]) < effort)
    q_weak, tau_weak = _raise_arm(sim, 0.3)
    # 0.3 x 1.329 N m < the gravity torque: the servo saturates at the scaled limit and the arm
    # swings back down instead of holding
    assert np.max(np.abs(tau_weak)) == pytest.approx(0.3 * effort, rel=1e-3)
    assert np.max(q_weak[-40:]) > 0.3
    q_limp, tau_limp = _raise_arm(sim, 0.0)
    # limp: only gearbox friction, the arm stays hanging where the posture left it (~1.45 rad)
    assert np.all(q_limp > 1.2)
    assert np.max(np.abs(tau_limp)) <= sim.config.joint_friction + 1e-9
    assert sim.last_sample.sensors.joint_stiffnesses[j] == 0.0


def test_sim_clamps_targets_to_limits(sim):
    sim.reset()
    j = IDX['HeadPitch']
    sim.apply_joint_positions([j], [3.0])
    sample = sim.run(0.5)
    upper = model.LOLA_UPPER_LIMITS[j]
    assert sim.lola.positions[j] == pytest.approx(upper)
    assert sample.sensors.joint_positions[j] == pytest.approx(upper, abs=0.02)
