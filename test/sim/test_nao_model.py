"""The NAO model: one table, one URDF, and PyBullet and Pinocchio agreeing on it."""

from pathlib import Path

import numpy as np
import pinocchio as pin
import pybullet
from pybullet_utils import bullet_client
import pytest

from ismpc_sim_bridge import model
from ismpc_sim_bridge.model.posture import com_above_soles, standing_posture
from ismpc_sim_bridge.model.urdf import URDF_FILE, generate_urdf, write_urdf

INTERFACE_ORDER = (
    'HeadYaw HeadPitch LShoulderPitch LShoulderRoll LElbowYaw LElbowRoll LWristYaw LHipYawPitch '
    'LHipRoll LHipPitch LKneePitch LAnklePitch LAnkleRoll RHipRoll RHipPitch RKneePitch '
    'RAnklePitch RAnkleRoll RShoulderPitch RShoulderRoll RElbowYaw RElbowRoll RWristYaw LHand '
    'RHand').split()


def test_shipped_urdf_is_the_generated_one():
    assert Path(model.urdf_path()) == URDF_FILE
    assert URDF_FILE.read_text(encoding='utf-8') == generate_urdf()
    assert '<mesh' not in generate_urdf()


def test_joint_tables():
    assert list(model.LOLA_JOINT_NAMES) == INTERFACE_ORDER
    assert len(model.URDF_JOINT_NAMES) == 26
    assert set(model.URDF_JOINT_NAMES) == set(INTERFACE_ORDER) | {'RHipYawPitch'}
    assert model.JOINT_SPECS['RHipYawPitch'].mimic == 'LHipYawPitch'
    assert model.LOLA_LOWER_LIMITS.shape == (25,)
    assert np.all(model.LOLA_LOWER_LIMITS < model.LOLA_UPPER_LIMITS)
    knee = model.LOLA_INDEX['LKneePitch']
    assert model.LOLA_UPPER_LIMITS[knee] == pytest.approx(2.11255)
    assert model.LOLA_MAX_EFFORT[knee] == pytest.approx(3.023)
    s = np.sqrt(0.5)
    assert np.allclose(model.JOINT_SPECS['LHipYawPitch'].axis, (0.0, s, -s))
    assert np.allclose(model.JOINT_SPECS['RHipYawPitch'].axis, (0.0, s, s))


def test_lola_urdf_mapping_couples_the_hips():
    q = np.arange(25) * 0.01
    urdf = model.lola_to_urdf_positions(q)
    assert urdf['RHipYawPitch'] == urdf['LHipYawPitch'] == pytest.approx(0.07)
    assert np.allclose(model.urdf_to_lola_positions(urdf), q)
    with pytest.raises(ValueError, match='lola_positions'):
        model.lola_to_urdf_positions(np.zeros(26))


def test_total_mass():
    assert model.TOTAL_MASS == pytest.approx(5.305, abs=0.01)
    pin_model = pin.buildModelFromUrdf(model.urdf_path(), pin.JointModelFreeFlyer())
    assert pin.computeTotalMass(pin_model) == pytest.approx(model.TOTAL_MASS, abs=1e-9)


def test_sole_and_fsr_geometry():
    # the measured sole: -50..+110 mm along x about the ankle, 38.78 mm inward and 50.02 mm
    # outward; its centre (the sole frame) 30 mm ahead and 5.62 mm outward, FootHeight below
    assert np.allclose(model.SOLE_IN_ANKLE['l'], (0.03, 0.00562, -0.04519))
    assert np.allclose(model.SOLE_IN_ANKLE['r'], (0.03, -0.00562, -0.04519))
    assert model.SOLE_SIZE == pytest.approx((0.16, 0.0888))
    for side, outward in (('l', 1.0), ('r', -1.0)):
        centre = model.SOLE_IN_ANKLE[side]
        assert centre[0] + model.SOLE_SIZE[0] / 2 == pytest.approx(0.110)
        assert centre[0] - model.SOLE_SIZE[0] / 2 == pytest.approx(-0.050)
        assert outward * centre[1] + model.SOLE_SIZE[1] / 2 == pytest.approx(0.05002)
        cells = model.FSR_POSITIONS_IN_SOLE[side]
        assert cells.shape == (4, 3)
        assert cells[:, 0].mean() == pytest.approx(-0.0098, abs=1e-3)  # FSR centroid behind
        assert np.all(np.abs(cells[:, 0]) < model.SOLE_SIZE[0] / 2)
        assert np.all(np.abs(cells[:, 1]) < model.SOLE_SIZE[1] / 2)
    # the collision box is the sole rectangle
    for foot, side in zip(model.FOOT_LINKS, 'lr'):
        (box,) = model.LINK_SPECS[foot].collisions
        assert box.size[:2] == pytest.approx(model.SOLE_SIZE)
        assert box.xyz[:2] == pytest.approx(tuple(model.SOLE_IN_ANKLE[side][:2]))
    assert model.FSR_FIELD_NAMES[0] == 'l_foot_front_left'
    assert model.FSR_FIELD_NAMES[7] == 'r_foot_back_right'


def _pybullet_reference(client, body):
    """Per-name joint indices and link indices of a PyBullet body."""
    joints, links = {}, {}
    for i in range(client.getNumJoints(body)):
        info = client.getJointInfo(body, i)
        joints[info[1].decode()] = i
        links[info[12].decode()] = i
    return joints, links


def _pybullet_com(client, body):
    n = client.getNumJoints(body)
    masses = [client.getDynamicsInfo(body, i)[0] for i in range(-1, n)]
    positions = [client.getBasePositionAndOrientation(body)[0]] + [
        client.getLinkState(body, i)[0] for i in range(n)]
    return (np.array(masses)[:, None] * np.array(positions)).sum(0) / sum(masses), sum(masses)


@pytest.mark.parametrize('frames', [True, False])
def test_pybullet_and_pinocchio_agree(tmp_path, frames):
    """Mass, whole-body CoM and both sole poses at random configurations and base poses."""
    rng = np.random.default_rng(3)
    pin_model = pin.buildModelFromUrdf(model.urdf_path(), pin.JointModelFreeFlyer())
    data = pin_model.createData()
    sole_ids = [pin_model.getFrameId(n) for n in (model.LEFT_SOLE_FRAME, model.RIGHT_SOLE_FRAME)]
    client = bullet_client.BulletClient(connection_mode=pybullet.DIRECT)
    try:
        body = client.loadURDF(str(write_urdf(tmp_path / 'nao.urdf', frames=frames)),
                               flags=pybullet.URDF_USE_INERTIA_FROM_FILE)
        joints, links = _pybullet_reference(client, body)
        inertial = client.getDynamicsInfo(body, -1)[3:5]
        for _ in range(5):
            lola = rng.uniform(model.LOLA_LOWER_LIMITS, model.LOLA_UPPER_LIMITS)
            urdf = model.lola_to_urdf_positions(lola)
            position = rng.uniform(-1.0, 1.0, 3)
            orientation = pin.Quaternion(pin.exp3(rng.uniform(-1.0, 1.0, 3))).coeffs()
            q = pin.neutral(pin_model)
            q[:3], q[3:7] = position, orientation
            for name, value in urdf.items():
                q[pin_model.joints[pin_model.getJointId(name)].idx_q] = value
                client.resetJointState(body, joints[name], value)
            base = client.multiplyTransforms(position.tolist(), orientation.tolist(), *inertial)
            client.resetBasePositionAndOrientation(body, *base)
            com_bullet, mass_bullet = _pybullet_com(client, body)
            assert mass_bullet == pytest.approx(model.TOTAL_MASS, abs=1e-6)
            assert np.allclose(pin.centerOfMass(pin_model, data, q), com_bullet, atol=1e-6)
            pin.framesForwardKinematics(pin_model, data, q)
            for frame_id, foot, side in zip(sole_ids, model.FOOT_LINKS, 'lr'):
                state = client.getLinkState(body, links[foot], computeForwardKinematics=1)
                sole = client.multiplyTransforms(state[4], state[5],
                                                 model.SOLE_IN_ANKLE[side].tolist(), (0, 0, 0, 1))
                assert np.allclose(data.oMf[frame_id].translation, sole[0], atol=1e-6)
                rot = np.array(client.getMatrixFromQuaternion(sole[1])).reshape(3, 3)
                assert np.allclose(data.oMf[frame_id].rotation, rot, atol=1e-6)
            if frames:  # the sole frame links themselves, where PyBullet has them
                for frame_id, name in zip(sole_ids, (model.LEFT_SOLE_FRAME,
                                                     model.RIGHT_SOLE_FRAME)):
                    state = client.getLinkState(body, links[name], computeForwardKinematics=1)
                    assert np.allclose(data.oMf[frame_id].translation, state[4], atol=1e-6)
    finally:
        client.disconnect()


def test_standing_posture_reaches_the_com_height():
    q = standing_posture(0.26)
    assert np.allclose(com_above_soles(q)[[0, 2]], (0.0, 0.26), atol=1e-5)
    assert np.all(q >= model.LOLA_LOWER_LIMITS) and np.all(q <= model.LOLA_UPPER_LIMITS)
    q23 = standing_posture(0.23)
    assert q23[model.LOLA_INDEX['LKneePitch']] > q[model.LOLA_INDEX['LKneePitch']]
    with pytest.raises(ValueError, match='com_height'):
        standing_posture(0.29)  # straight legs put the CoM about 0.278 m high


def test_the_planner_and_the_analysis_use_the_model_sole():
    from ismpc_ros.bags import reading
    from ismpc_ros.params.files import load_ros_parameters
    from ismpc_ros.suite import description
    assert (reading.FOOT_LENGTH, reading.FOOT_WIDTH) == pytest.approx(model.SOLE_SIZE)
    values = load_ros_parameters(description.planner_file('pybullet'), 'gait_planner')
    assert (values['planner.sole_length'], values['planner.sole_width']) == \
        pytest.approx(model.SOLE_SIZE)
    # the nominal stance: the ankles under the hips, the sole centres 2 x 5.62 mm further out
    ankles = 2 * model.JOINT_SPECS['LHipYawPitch'].xyz[1]
    soles = ankles + model.SOLE_IN_ANKLE['l'][1] - model.SOLE_IN_ANKLE['r'][1]
    assert values['planner.foot_separation'] == pytest.approx(soles, abs=1e-3)
