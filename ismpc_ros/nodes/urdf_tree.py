"""A URDF's kinematic tree: the per-joint transforms robot_state_publisher puts on /tf.

Pure Python and numpy (no ROS): `UrdfTree.from_text(urdf)` parses the joints, and
`joint_transforms(positions)` gives, for every joint, the transform of its child link in its
parent link:

    T_parent_child(q) = T_origin * R(axis, q)            (revolute, continuous)
    T_parent_child(q) = T_origin * Trans(axis * q)       (prismatic)
    T_parent_child    = T_origin                         (fixed)

with `T_origin` the joint's `<origin xyz rpy>` (URDF: rotation R = Rz(yaw) Ry(pitch) Rx(roll)).
A `<mimic>` joint takes `multiplier * q_leader + offset` (PyBullet ignores `<mimic>`; NAO's
RHipYawPitch follows LHipYawPitch this way). A joint without a position stays at 0.

`rooted_at(frame)` re-roots the tree at another link (TF allows one parent per frame): the NAO
URDF's root is `torso`, with `base_link` its fixed child, while the state estimator publishes
`odom -> base_link`; re-rooted at `base_link`, the edge `torso -> base_link` is published as
`base_link -> torso` (its inverse) and the tree hangs from the estimator's frame.
"""

from dataclasses import dataclass
import math
import xml.etree.ElementTree as ElementTree

import numpy as np

from ismpc_core.errors import IsmpcError


class UrdfError(IsmpcError, ValueError):
    """A URDF cannot be read as a kinematic tree (names the joint or link)."""


def _floats(text: str | None, count: int, where: str) -> np.ndarray:
    if text is None:
        return np.zeros(count)
    try:
        values = np.array([float(v) for v in text.split()])
    except ValueError as exc:
        raise UrdfError(f'{where}: not {count} numbers: {text!r}') from exc
    if values.shape != (count,) or not np.all(np.isfinite(values)):
        raise UrdfError(f'{where}: expected {count} finite numbers, got {text!r}')
    return values


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """URDF's fixed-axis roll-pitch-yaw: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def axis_angle_matrix(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues: R = I + sin(a) K + (1 - cos(a)) K^2, K the cross matrix of the unit axis."""
    x, y, z = axis
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)


def matrix_to_quaternion(rotation: np.ndarray) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation matrix (Shepperd's method: the largest diagonal first)."""
    m = rotation
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0.0:
        s = 2.0 * math.sqrt(trace + 1.0)
        q = ((m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4)
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = (s / 4, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s)
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = ((m[0, 1] + m[1, 0]) / s, s / 4, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = ((m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, s / 4, (m[1, 0] - m[0, 1]) / s)
    return tuple(float(v) for v in q)


@dataclass(frozen=True)
class Joint:
    """One URDF joint (the fields robot_state_publisher uses)."""

    name: str
    kind: str                 # revolute, continuous, prismatic, fixed (floating, planar: fixed)
    parent: str
    child: str
    origin: np.ndarray        # (4, 4) T_parent_joint
    axis: np.ndarray          # (3,) unit axis in the joint frame
    mimic: tuple[str, float, float] | None = None  # (leader, multiplier, offset)
    inverted: bool = False    # published child -> parent (see `UrdfTree.rooted_at`)


def _homogeneous(rotation: np.ndarray, translation) -> np.ndarray:
    transform = np.eye(4)
    transform[:3, :3] = rotation
    transform[:3, 3] = translation
    return transform


def _inverse(transform: np.ndarray) -> np.ndarray:
    rotation = transform[:3, :3].T
    return _homogeneous(rotation, -rotation @ transform[:3, 3])


class UrdfTree:
    """The joints of a URDF, with their transforms as functions of the joint positions."""

    def __init__(self, joints: list[Joint], root: str):
        self.joints = tuple(joints)
        self.root = root

    @classmethod
    def from_text(cls, urdf: str) -> 'UrdfTree':
        """Parse a URDF document.

        Raises:
            UrdfError: not XML, a joint without parent or child, a link with two parents,
                malformed numbers, or not exactly one root link.
        """
        try:
            robot = ElementTree.fromstring(urdf)
        except ElementTree.ParseError as exc:
            raise UrdfError(f'the robot description is not XML: {exc}') from exc
        links = [link.get('name') for link in robot.findall('link')]
        joints, parents = [], {}
        for element in robot.findall('joint'):
            name = element.get('name') or '?'
            where = f'joint {name!r}'
            parent, child = element.find('parent'), element.find('child')
            if parent is None or child is None or not parent.get('link') or \
                    not child.get('link'):
                raise UrdfError(f'{where}: needs <parent link=...> and <child link=...>')
            if child.get('link') in parents:
                raise UrdfError(f'{where}: link {child.get("link")!r} has two parents')
            parents[child.get('link')] = parent.get('link')
            origin = element.find('origin')
            xyz = _floats(origin.get('xyz') if origin is not None else None, 3, where)
            rpy = _floats(origin.get('rpy') if origin is not None else None, 3, where)
            axis_element = element.find('axis')
            axis = _floats(axis_element.get('xyz') if axis_element is not None else '1 0 0',
                           3, where)
            norm = float(np.linalg.norm(axis))
            kind = element.get('type', 'fixed')
            if kind in ('revolute', 'continuous', 'prismatic') and norm < 1e-12:
                raise UrdfError(f'{where}: zero axis')
            mimic_element = element.find('mimic')
            mimic = None
            if mimic_element is not None:
                mimic = (mimic_element.get('joint', ''),
                         float(mimic_element.get('multiplier', 1.0)),
                         float(mimic_element.get('offset', 0.0)))
            joints.append(Joint(name, kind, parent.get('link'), child.get('link'),
                                _homogeneous(rpy_matrix(*rpy), xyz),
                                axis / norm if norm > 0 else axis, mimic))
        roots = [link for link in links if link not in parents]
        if len(roots) != 1:
            raise UrdfError(f'the robot description needs exactly one root link, has {roots}')
        return cls(joints, roots[0])

    @property
    def links(self) -> tuple[str, ...]:
        """Every link (frame) of the tree, the root first."""
        return (self.root,) + tuple(j.child for j in self.joints)

    @property
    def movable_joints(self) -> tuple[str, ...]:
        """Names of the joints whose transform depends on a position (mimic ones included)."""
        return tuple(j.name for j in self.joints if j.kind in ('revolute', 'continuous',
                                                               'prismatic'))

    def rooted_at(self, frame: str) -> 'UrdfTree':
        """The same tree hanging from `frame` (every edge on the path to the old root
        inverted).

        Raises:
            UrdfError: `frame` is no link of the tree.
        """
        if frame == self.root:
            return self
        by_child = {j.child: j for j in self.joints}
        if frame not in by_child:
            raise UrdfError(f'link {frame!r} is not in the robot description')
        flip, link = set(), frame
        while link in by_child:
            flip.add(by_child[link].name)
            link = by_child[link].parent
        joints = []
        for j in self.joints:
            if j.name in flip:
                j = Joint(j.name, j.kind, j.child, j.parent, j.origin, j.axis, j.mimic,
                          not j.inverted)
            joints.append(j)
        return UrdfTree(joints, frame)

    def joint_transforms(self, positions: dict[str, float]) -> list[tuple[str, str, np.ndarray]]:
        """(parent frame, child frame, (4, 4) T_parent_child) of every joint.

        Args:
            positions: joint name -> position [rad or m]; missing joints (and non-finite
                values) count as 0, mimic joints follow their leader.
        """
        result = []
        for j in self.joints:
            transform = j.origin
            if j.kind in ('revolute', 'continuous', 'prismatic'):
                if j.mimic is not None:
                    q = j.mimic[1] * _position(positions, j.mimic[0]) + j.mimic[2]
                else:
                    q = _position(positions, j.name)
                if j.kind == 'prismatic':
                    motion = _homogeneous(np.eye(3), j.axis * q)
                else:
                    motion = _homogeneous(axis_angle_matrix(j.axis, q), np.zeros(3))
                transform = transform @ motion
            # an inverted edge was swapped to (child, parent) in rooted_at: publish T^-1
            result.append((j.parent, j.child, _inverse(transform) if j.inverted else transform))
        return result


def _quaternion_product(a, b) -> tuple[float, float, float, float]:
    """a * b of (x, y, z, w) quaternions (b's rotation first)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz)


class PoseSolver:
    """`UrdfTree.joint_transforms` as translations and quaternions, for publishing often.

    A revolute joint turns its child about the joint origin, so its translation is the
    origin's and its rotation is q_origin * q_axis(angle), with q_axis(a) = (sin(a/2) axis,
    cos(a/2)): a few multiplications instead of 4x4 matrices. Prismatic and inverted joints
    go through the matrices.
    """

    def __init__(self, tree: UrdfTree):
        self.tree = tree
        self._rows = []
        for j in tree.joints:
            origin_q = matrix_to_quaternion(j.origin[:3, :3])
            origin_t = tuple(float(v) for v in j.origin[:3, 3])
            fast = not j.inverted and j.kind in ('revolute', 'continuous', 'fixed')
            self._rows.append((j, fast, origin_t, origin_q, tuple(float(v) for v in j.axis)))

    def poses(self, positions: dict[str, float]) -> list[tuple[str, str, tuple, tuple]]:
        """(parent, child, (x, y, z) [m], (qx, qy, qz, qw)) of every joint (see
        `UrdfTree.joint_transforms` for the positions' rules)."""
        result = []
        for j, fast, origin_t, origin_q, axis in self._rows:
            if not fast:
                matrix = UrdfTree([j], j.parent).joint_transforms(positions)[0][2]
                result.append((j.parent, j.child, tuple(float(v) for v in matrix[:3, 3]),
                               matrix_to_quaternion(matrix[:3, :3])))
                continue
            if j.kind == 'fixed':
                result.append((j.parent, j.child, origin_t, origin_q))
                continue
            q = j.mimic[1] * _position(positions, j.mimic[0]) + j.mimic[2] if j.mimic \
                else _position(positions, j.name)
            s, c = math.sin(0.5 * q), math.cos(0.5 * q)
            rotation = _quaternion_product(origin_q, (axis[0] * s, axis[1] * s, axis[2] * s, c))
            result.append((j.parent, j.child, origin_t, rotation))
        return result


def _position(positions: dict[str, float], name: str) -> float:
    value = positions.get(name, 0.0)
    return float(value) if math.isfinite(value) else 0.0
