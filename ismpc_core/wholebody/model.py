"""Pinocchio model of the robot with the LoLA joint order and the coupled hip joint.

Pinocchio is imported here and only in this subpackage. The model is built from a URDF with a
free-flyer root at the torso; Pinocchio's parser ignores `<mimic>`, so RHipYawPitch is a joint of
its own in `q` and this class keeps it equal to LHipYawPitch: in the controller's velocity space
the pair is one column (its Jacobian column is the sum of the two).
"""

from dataclasses import dataclass, field
import math

import numpy as np
import pinocchio as pin

from ismpc_core.errors import ConfigError
from ismpc_core.wholebody.joints import LOLA_JOINT_NAMES


@dataclass(frozen=True)
class ModelSpec:
    """Names that tie the URDF to the controller.

    Attributes:
        joint_names: the command/measurement joints, in LoLA index order.
        coupled_joints: (follower, leader) URDF joint pairs with follower == leader always.
        left_sole_frame: frame at the left sole centre on the ground plane.
        right_sole_frame: same, right foot.
        torso_frame: the root body frame (free-flyer) whose orientation the torso task controls.
    """

    joint_names: tuple[str, ...] = LOLA_JOINT_NAMES
    coupled_joints: tuple[tuple[str, str], ...] = (('RHipYawPitch', 'LHipYawPitch'),)
    left_sole_frame: str = 'l_sole'
    right_sole_frame: str = 'r_sole'
    torso_frame: str = 'torso'

    def __post_init__(self):
        if len(set(self.joint_names)) != len(self.joint_names) or not self.joint_names:
            raise ConfigError('joint_names', 'must be a non-empty tuple of distinct names')
        for follower, leader in self.coupled_joints:
            if leader not in self.joint_names:
                raise ConfigError('coupled_joints', f'leader {leader!r} is not a command joint')
            if follower in self.joint_names:
                raise ConfigError('coupled_joints', f'follower {follower!r} must not be a '
                                  'command joint (it has no index of its own)')


@dataclass
class RobotModel:
    """Pinocchio model, data and index maps of the robot (free-flyer at the torso).

    Build it with :meth:`from_urdf`. `q` below is Pinocchio's configuration
    (x, y, z, qx, qy, qz, qw, joints...), `v` its velocity (base twist in the torso frame, then
    joint rates); "command joints" are the `spec.joint_names` (25 for the NAO).

    Attributes:
        model: the Pinocchio model.
        data: its data (scratch: every method overwrites it).
        spec: the names used.
        q_index: per command joint, its index in q (-1 if the URDF lacks it).
        v_index: per command joint, its index in v (-1 if absent).
        follower_q_index / follower_v_index / leader_of_follower: coupled joints (follower ->
            index of its leader among the command joints).
        lower, upper: position limits per command joint [rad] (+-inf if absent).
        velocity_limit: per command joint [rad/s] (inf if absent or not given).
        left_sole, right_sole, torso: frame ids.
        total_mass: [kg].
    """

    model: 'pin.Model'
    data: 'pin.Data'
    spec: ModelSpec
    q_index: np.ndarray
    v_index: np.ndarray
    follower_q_index: np.ndarray
    follower_v_index: np.ndarray
    leader_of_follower: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    velocity_limit: np.ndarray
    left_sole: int
    right_sole: int
    torso: int
    total_mass: float
    _index_of: dict = field(default_factory=dict)

    def __post_init__(self):
        # the command joints the URDF has and their q indexes, and the neutral q (what
        # `configuration` and `joint_positions` use, every cycle)
        self._present = self.q_index >= 0
        self._q_index_present = self.q_index[self._present]
        self._neutral = pin.neutral(self.model)
        self._neutral.flags.writeable = False

    @classmethod
    def from_urdf(cls, urdf_path: str, spec: ModelSpec | None = None) -> 'RobotModel':
        """Load a URDF with a free-flyer root and map it to the command joints.

        Args:
            urdf_path: path of the URDF file.
            spec: names (default: the NAO's, ModelSpec()).

        Returns:
            The model.

        Raises:
            ConfigError: a frame or a coupled joint named by the spec is missing from the URDF.
        """
        spec = spec or ModelSpec()
        model = pin.buildModelFromUrdf(str(urdf_path), pin.JointModelFreeFlyer())
        data = model.createData()
        n = len(spec.joint_names)
        q_index = -np.ones(n, dtype=int)
        v_index = -np.ones(n, dtype=int)
        lower = np.full(n, -np.inf)
        upper = np.full(n, np.inf)
        velocity = np.full(n, np.inf)
        for i, name in enumerate(spec.joint_names):
            if not model.existJointName(name):
                continue
            joint = model.joints[model.getJointId(name)]
            if joint.nq != 1 or joint.nv != 1:
                raise ConfigError('joint_names', f'{name!r} is not a 1-DoF joint')
            q_index[i], v_index[i] = joint.idx_q, joint.idx_v
            lower[i] = model.lowerPositionLimit[joint.idx_q]
            upper[i] = model.upperPositionLimit[joint.idx_q]
            if model.velocityLimit[joint.idx_v] > 0.0:
                velocity[i] = model.velocityLimit[joint.idx_v]
        follower_q, follower_v, leaders = [], [], []
        for follower, leader in spec.coupled_joints:
            if not model.existJointName(follower):
                raise ConfigError('coupled_joints', f'{follower!r} is not in the URDF')
            joint = model.joints[model.getJointId(follower)]
            follower_q.append(joint.idx_q)
            follower_v.append(joint.idx_v)
            leader_index = spec.joint_names.index(leader)
            leaders.append(leader_index)
            # the shared motor must respect both joints' limits
            lower[leader_index] = max(lower[leader_index], model.lowerPositionLimit[joint.idx_q])
            upper[leader_index] = min(upper[leader_index], model.upperPositionLimit[joint.idx_q])
        frame_ids = []
        for field_name in ('left_sole_frame', 'right_sole_frame', 'torso_frame'):
            frame = getattr(spec, field_name)
            if not model.existFrame(frame):
                raise ConfigError(field_name, f'frame {frame!r} is not in the URDF')
            frame_ids.append(model.getFrameId(frame))
        return cls(model=model, data=data, spec=spec, q_index=q_index, v_index=v_index,
                   follower_q_index=np.array(follower_q, dtype=int),
                   follower_v_index=np.array(follower_v, dtype=int),
                   leader_of_follower=np.array(leaders, dtype=int), lower=lower, upper=upper,
                   velocity_limit=velocity, left_sole=frame_ids[0], right_sole=frame_ids[1],
                   torso=frame_ids[2], total_mass=float(pin.computeTotalMass(model)),
                   _index_of={name: i for i, name in enumerate(spec.joint_names)})

    @property
    def num_joints(self) -> int:
        """Number of command joints (25 for the NAO)."""
        return len(self.spec.joint_names)

    def index(self, name: str) -> int:
        """Index of a command joint by name (raises KeyError if unknown)."""
        return self._index_of[name]

    def configuration(self, joint_positions: np.ndarray,
                      base_position: np.ndarray | None = None,
                      base_rotation: np.ndarray | None = None) -> np.ndarray:
        """Pinocchio q from command-joint positions and a base pose.

        Args:
            joint_positions: (n,) in command order [rad]; followers copy their leaders.
            base_position: torso position in the world [m] (default origin).
            base_rotation: torso rotation matrix (3, 3) (default identity).

        Returns:
            q, shape (model.nq,).
        """
        q = self._neutral.copy()  # (pin.neutral's q, made once)
        q[self._q_index_present] = joint_positions[self._present]
        q[self.follower_q_index] = joint_positions[self.leader_of_follower]
        if base_position is not None:
            q[0:3] = base_position
        if base_rotation is not None:
            q[3:7] = pin.Quaternion(np.asarray(base_rotation)).coeffs()
        return q

    def joint_positions(self, q: np.ndarray, default: np.ndarray | None = None) -> np.ndarray:
        """Command-joint positions from q (joints absent from the URDF take `default`, or 0)."""
        out = np.zeros(self.num_joints) if default is None else np.array(default, dtype=float)
        out[self._present] = q[self._q_index_present]
        return out

    def clamp(self, joint_positions: np.ndarray) -> np.ndarray:
        """Clip command-joint positions to the limits (the leader uses both joints' limits)."""
        return np.clip(joint_positions, self.lower, self.upper)

    def soles_and_com_in_torso(self, joint_positions: np.ndarray
                               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Forward kinematics with the torso at the origin.

        Args:
            joint_positions: (n,) in command order [rad].

        Returns:
            (transform_left_sole_to_torso (4, 4), transform_right_sole_to_torso (4, 4),
            com_in_torso (3,)) [m].
        """
        q = self.configuration(joint_positions)
        com = pin.centerOfMass(self.model, self.data, q, False)
        left = pin.updateFramePlacement(self.model, self.data, self.left_sole)
        right = pin.updateFramePlacement(self.model, self.data, self.right_sole)
        return left.homogeneous, right.homogeneous, com.copy()


def rotation_yaw(rotation: np.ndarray) -> float:
    """Yaw of a rotation matrix in the Z-Y-X (yaw-pitch-roll) convention [rad].

    Derivation: for R = Rz(psi) Ry(theta) Rx(phi), the first column is
    (c_psi c_theta, s_psi c_theta, -s_theta), so psi = atan2(R[1, 0], R[0, 0])
    (for |theta| < pi/2).
    Left-multiplying by Rz(a) rotates that column by a in the xy plane: the yaw adds exactly.
    """
    return math.atan2(rotation[1, 0], rotation[0, 0])


def rotation_z(yaw: float) -> np.ndarray:
    """Rotation matrix about z by `yaw` [rad]."""
    c, s = math.cos(yaw), math.sin(yaw)
    # (from a flat tuple: a third faster than from nested lists, the same C array)
    return np.array((c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)).reshape(3, 3)


def rotation_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll) [rad]."""
    return pin.rpy.rpyToMatrix(roll, pitch, yaw)
