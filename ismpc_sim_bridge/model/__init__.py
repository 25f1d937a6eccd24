"""The NAO H25 V5 model: URDF path, joint tables in LoLA order, frames, sole and FSR geometry.

Typical use::

    from ismpc_sim_bridge import model
    pin_model = pinocchio.buildModelFromUrdf(model.urdf_path(), pinocchio.JointModelFreeFlyer())
    q_lola = np.zeros(model.NUM_LOLA_JOINTS)           # LoLA index order (docs/interface.md 1)
    q_urdf = model.lola_to_urdf_positions(q_lola)      # dict joint name -> position, 26 joints

The URDF has 26 revolute joints: the 25 LoLA joints plus ``RHipYawPitch``, which carries a
``<mimic joint="LHipYawPitch"/>`` tag (one motor on the real robot). Engines that ignore mimic
(PyBullet; Pinocchio's default parser) see it as a free joint, so the user couples it.
"""

import numpy as np

from ismpc_sim_bridge.model.table import (
    FOOT_HEIGHT,
    FSR_CELL_NAMES,
    FSR_XY_IN_ANKLE,
    IMU_XYZ_IN_TORSO,
    JOINTS,
    LEG_MOTORS,
    LINKS,
    SOLE_CENTRE_IN_ANKLE,
    SOLE_LENGTH,
    SOLE_WIDTH,
    JointSpec,
    LinkSpec,
    MotorSpec,
)
from ismpc_sim_bridge.model.urdf import URDF_FILE, generate_urdf

# LoLA JointIndexes order (docs/interface.md section 1); there is no RHipYawPitch index.
LOLA_JOINT_NAMES: tuple[str, ...] = (
    'HeadYaw', 'HeadPitch', 'LShoulderPitch', 'LShoulderRoll', 'LElbowYaw', 'LElbowRoll',
    'LWristYaw', 'LHipYawPitch', 'LHipRoll', 'LHipPitch', 'LKneePitch', 'LAnklePitch',
    'LAnkleRoll', 'RHipRoll', 'RHipPitch', 'RKneePitch', 'RAnklePitch', 'RAnkleRoll',
    'RShoulderPitch', 'RShoulderRoll', 'RElbowYaw', 'RElbowRoll', 'RWristYaw', 'LHand', 'RHand',
)
NUM_LOLA_JOINTS = len(LOLA_JOINT_NAMES)  # 25
LOLA_INDEX: dict[str, int] = {name: i for i, name in enumerate(LOLA_JOINT_NAMES)}

# Joints coupled to a LoLA joint: URDF name -> the LoLA joint it always equals.
COUPLED_JOINTS: dict[str, str] = {'RHipYawPitch': 'LHipYawPitch'}

# Revolute joints of the URDF, in URDF order (26: the LoLA joints and RHipYawPitch).
URDF_JOINT_NAMES: tuple[str, ...] = tuple(j.name for j in JOINTS if j.kind == 'revolute')
JOINT_SPECS: dict[str, JointSpec] = {j.name: j for j in JOINTS}
LINK_SPECS: dict[str, LinkSpec] = {link.name: link for link in LINKS}

# Limits in LoLA index order, as float arrays of shape (25,).
LOLA_LOWER_LIMITS = np.array([JOINT_SPECS[n].lower for n in LOLA_JOINT_NAMES])  # [rad]
LOLA_UPPER_LIMITS = np.array([JOINT_SPECS[n].upper for n in LOLA_JOINT_NAMES])  # [rad]
LOLA_MAX_EFFORT = np.array([JOINT_SPECS[n].effort for n in LOLA_JOINT_NAMES])  # [N m]
LOLA_MAX_VELOCITY = np.array([JOINT_SPECS[n].velocity for n in LOLA_JOINT_NAMES])  # [rad/s]

TOTAL_MASS = sum(link.inertial.mass for link in LINKS if link.inertial is not None)  # [kg]

# Frame names (URDF links; Pinocchio frames of the same names).
TORSO_FRAME = 'torso'  # root link; the free-flyer is attached here
BASE_FRAME = 'base_link'  # identical to torso, for TF odom -> base_link
IMU_FRAME = 'ImuTorsoAccelerometer_frame'
LEFT_SOLE_FRAME = 'l_sole'
RIGHT_SOLE_FRAME = 'r_sole'
LEFT_FOOT_LINK = 'LFoot'  # ankle-roll link carrying the sole box
RIGHT_FOOT_LINK = 'RFoot'
FOOT_LINKS = (LEFT_FOOT_LINK, RIGHT_FOOT_LINK)

# Sole geometry: the sole frame is the centre of the sole rectangle on the ground plane, 30 mm
# forward of the ankle and 5.62 mm outward (model/table.py gives the measured outline).
SOLE_IN_ANKLE: dict[str, np.ndarray] = {  # 'l' / 'r' -> (3,) [m], in the foot link frame
    side: np.array([*SOLE_CENTRE_IN_ANKLE[side], -FOOT_HEIGHT]) for side in ('l', 'r')}
SOLE_SIZE = (SOLE_LENGTH, SOLE_WIDTH)  # [m] (x, y): 0.160 x 0.0888
SOLE_CORNERS_IN_SOLE = np.array([  # [m] (x, y, z) front-left, front-right, back-right, back-left
    [SOLE_LENGTH / 2, SOLE_WIDTH / 2, 0.0], [SOLE_LENGTH / 2, -SOLE_WIDTH / 2, 0.0],
    [-SOLE_LENGTH / 2, -SOLE_WIDTH / 2, 0.0], [-SOLE_LENGTH / 2, SOLE_WIDTH / 2, 0.0]])
IMU_IN_TORSO = np.array(IMU_XYZ_IN_TORSO)  # [m]

# FSR cells: names in nao_lola_sensor_msgs/FSR field order, positions in the sole frames.
FSR_CELLS = FSR_CELL_NAMES  # front_left, front_right, back_left, back_right
FSR_FIELD_NAMES: tuple[str, ...] = tuple(
    f'{side}_foot_{cell}' for side in ('l', 'r') for cell in FSR_CELL_NAMES)
FSR_POSITIONS_IN_SOLE: dict[str, np.ndarray] = {  # 'l' / 'r' -> (4, 3) [m]
    side: np.array([[x - SOLE_IN_ANKLE[side][0], y - SOLE_IN_ANKLE[side][1], 0.0]
                    for x, y in FSR_XY_IN_ANKLE[side]])
    for side in ('l', 'r')
}


def urdf_path() -> str:
    """Path of the NAO URDF (generated from the table, shipped in the package).

    If the shipped file is missing (e.g. a bare source tree), it is generated first.

    Returns:
        Absolute path of ``nao_h25v5.urdf``, as a string (PyBullet and Pinocchio take str).
    """
    if not URDF_FILE.exists():
        URDF_FILE.write_text(generate_urdf(), encoding='utf-8')
    return str(URDF_FILE)


def lola_to_urdf_positions(lola_positions) -> dict[str, float]:
    """Map 25 LoLA joint values to the 26 URDF revolute joints (RHipYawPitch = LHipYawPitch).

    Args:
        lola_positions: Sequence of 25 values in LoLA index order [rad].

    Returns:
        Joint name -> value, for every name in :data:`URDF_JOINT_NAMES`.

    Raises:
        ValueError: If the length is not 25.
    """
    values = np.asarray(lola_positions, dtype=float).reshape(-1)
    if values.shape[0] != NUM_LOLA_JOINTS:
        raise ValueError(
            f'lola_positions: expected {NUM_LOLA_JOINTS} values, got {values.shape[0]}')
    out = {name: float(values[i]) for i, name in enumerate(LOLA_JOINT_NAMES)}
    for coupled, source in COUPLED_JOINTS.items():
        out[coupled] = out[source]
    return {name: out[name] for name in URDF_JOINT_NAMES}


def urdf_to_lola_positions(urdf_positions: dict[str, float]) -> np.ndarray:
    """Map URDF joint values (name -> value) to the 25 LoLA joints (RHipYawPitch dropped).

    Args:
        urdf_positions: Joint name -> value [rad]; must contain every LoLA joint.

    Returns:
        Array of shape (25,) in LoLA index order.

    Raises:
        ValueError: If a LoLA joint is missing.
    """
    missing = [n for n in LOLA_JOINT_NAMES if n not in urdf_positions]
    if missing:
        raise ValueError(f'urdf_positions: missing joints {missing}')
    return np.array([float(urdf_positions[n]) for n in LOLA_JOINT_NAMES])


__all__ = [
    'BASE_FRAME', 'COUPLED_JOINTS', 'FOOT_LINKS', 'FSR_CELLS', 'FSR_FIELD_NAMES',
    'FSR_POSITIONS_IN_SOLE', 'IMU_FRAME', 'IMU_IN_TORSO', 'JOINT_SPECS', 'LEFT_FOOT_LINK',
    'LEG_MOTORS', 'MotorSpec',
    'LEFT_SOLE_FRAME', 'LINK_SPECS', 'LOLA_INDEX', 'LOLA_JOINT_NAMES', 'LOLA_LOWER_LIMITS',
    'LOLA_MAX_EFFORT', 'LOLA_MAX_VELOCITY', 'LOLA_UPPER_LIMITS', 'NUM_LOLA_JOINTS',
    'RIGHT_FOOT_LINK', 'RIGHT_SOLE_FRAME', 'SOLE_CORNERS_IN_SOLE', 'SOLE_IN_ANKLE', 'SOLE_SIZE',
    'TORSO_FRAME', 'TOTAL_MASS', 'URDF_JOINT_NAMES', 'generate_urdf', 'lola_to_urdf_positions',
    'urdf_path', 'urdf_to_lola_positions',
]
