"""Nominal postures of the NAO model: a bent-knee standing posture at a chosen CoM height."""

import numpy as np

from ismpc_sim_bridge.model import (
    LEFT_SOLE_FRAME,
    LOLA_INDEX,
    LOLA_LOWER_LIMITS,
    LOLA_UPPER_LIMITS,
    NUM_LOLA_JOINTS,
    RIGHT_SOLE_FRAME,
    lola_to_urdf_positions,
    urdf_path,
)

# Arms hanging slightly forward and out, elbows bent (keeps hands clear of the thighs) [rad].
ARM_POSTURE: dict[str, float] = {
    'LShoulderPitch': 1.45, 'LShoulderRoll': 0.15, 'LElbowYaw': -1.2, 'LElbowRoll': -0.5,
    'LWristYaw': 0.0, 'LHand': 0.0,
    'RShoulderPitch': 1.45, 'RShoulderRoll': -0.15, 'RElbowYaw': 1.2, 'RElbowRoll': 0.5,
    'RWristYaw': 0.0, 'RHand': 0.0,
}
DEFAULT_COM_HEIGHT = 0.26  # [m] above the sole plane, the paper's walking CoM height


class _PinocchioModel:
    """Lazily built Pinocchio model (free-flyer at the torso) shared by the posture helpers."""

    _instance = None

    def __init__(self):
        import pinocchio as pin  # optional import: only the posture helpers need it

        self.pin = pin
        self.model = pin.buildModelFromUrdf(urdf_path(), pin.JointModelFreeFlyer())
        self.data = self.model.createData()
        self.left = self.model.getFrameId(LEFT_SOLE_FRAME)
        self.right = self.model.getFrameId(RIGHT_SOLE_FRAME)

    @classmethod
    def get(cls) -> '_PinocchioModel':
        if cls._instance is None:
            cls._instance = cls()
        return cls._instance

    def configuration(self, lola_positions: np.ndarray) -> np.ndarray:
        q = self.pin.neutral(self.model)
        for name, value in lola_to_urdf_positions(lola_positions).items():
            q[self.model.joints[self.model.getJointId(name)].idx_q] = value
        return q

    def com_and_soles(self, lola_positions: np.ndarray):
        q = self.configuration(lola_positions)
        com = self.pin.centerOfMass(self.model, self.data, q)
        self.pin.framesForwardKinematics(self.model, self.data, q)
        return (com.copy(), self.data.oMf[self.left].translation.copy(),
                self.data.oMf[self.right].translation.copy())


def leg_posture(hip_pitch: float, knee_pitch: float, arms: dict[str, float] | None = None):
    """A symmetric posture with flat feet and an upright torso.

    The ankle pitch is ``-(hip_pitch + knee_pitch)`` so that the soles stay parallel to the
    torso's xy plane; hip yaw-pitch and all roll joints are zero.

    Args:
        hip_pitch: Hip pitch of both legs [rad].
        knee_pitch: Knee pitch of both legs [rad].
        arms: Arm joint values (default :data:`ARM_POSTURE`).

    Returns:
        Array of shape (25,) in LoLA index order [rad].
    """
    q = np.zeros(NUM_LOLA_JOINTS)
    for name, value in (ARM_POSTURE if arms is None else arms).items():
        q[LOLA_INDEX[name]] = value
    for side in 'LR':
        q[LOLA_INDEX[f'{side}HipPitch']] = hip_pitch
        q[LOLA_INDEX[f'{side}KneePitch']] = knee_pitch
        q[LOLA_INDEX[f'{side}AnklePitch']] = -(hip_pitch + knee_pitch)
    return q


def com_above_soles(lola_positions) -> np.ndarray:
    """Whole-body CoM relative to the midpoint of the two sole frames, torso axes.

    Args:
        lola_positions: 25 joint positions in LoLA order [rad].

    Returns:
        (x, y, z) of the CoM minus the soles' midpoint [m] (z = CoM height when standing flat).
    """
    com, left, right = _PinocchioModel.get().com_and_soles(np.asarray(lola_positions, float))
    return com - 0.5 * (left + right)


def standing_posture(com_height: float = DEFAULT_COM_HEIGHT, com_forward: float = 0.0,
                     arms: dict[str, float] | None = None) -> np.ndarray:
    """Bent-knee standing posture with the CoM at a given height above the soles.

    Solves (Newton, finite differences) for the hip and knee pitch of :func:`leg_posture` so that
    the whole-body CoM is ``com_height`` above the sole plane and ``com_forward`` ahead of the
    sole centres (0 = over the sole centres), torso upright, feet flat and hip-width apart.

    Args:
        com_height: CoM height above the soles [m]; reachable range about 0.20 to 0.295 m.
        com_forward: CoM x offset from the sole centres [m].
        arms: Arm joint values (default :data:`ARM_POSTURE`).

    Returns:
        Array of shape (25,) in LoLA index order [rad], within the joint limits.

    Raises:
        ValueError: If the height is not reachable within the joint limits.
    """
    target = np.array([com_forward, com_height])
    x = np.array([-0.4, 0.8])  # hip pitch, knee pitch [rad]

    def residual(v):
        rel = com_above_soles(leg_posture(v[0], v[1], arms))
        return np.array([rel[0], rel[2]]) - target

    r = residual(x)
    for _ in range(30):
        if np.max(np.abs(r)) < 1e-7:
            break
        eps = 1e-6
        jac = np.column_stack([(residual(x + eps * e) - r) / eps for e in np.eye(2)])
        x = x - np.linalg.lstsq(jac, r, rcond=None)[0]
        x[1] = max(x[1], 0.0)
        r = residual(x)
    q = leg_posture(x[0], x[1], arms)
    if np.max(np.abs(r)) > 1e-5 or np.any(q < LOLA_LOWER_LIMITS) or np.any(q > LOLA_UPPER_LIMITS):
        raise ValueError(f'com_height: {com_height} m (forward {com_forward} m) is not reachable '
                         'standing with flat feet within the joint limits')
    return q
