"""The NAO H25 V5 model as one table: links, inertias, joints, frames, collision shapes, FSR cells.

This table is the single source of truth of the robot model: :mod:`ismpc_sim_bridge.model.urdf`
turns it into the URDF that PyBullet and Pinocchio load. The numbers are the published NAO H25 V5
data (Aldebaran documentation "Links", "Joints", "Masses", "FSR"; ../shared/NAO.md): link lengths
and joint axes/limits/efforts/velocities from the joint and link pages, masses, CoM offsets and
inertia tensors (about the CoM, in the link frame) from the masses pages, which the Apache-2.0
H25 V5 URDFs carry as well. Collision geometry is the project's own: primitive shapes only, box
feet of the real sole size, no meshes.

Frames: x forward, y left, z up; every joint frame of the legs and arms coincides with its parent's
at the zero configuration (rotation-free origins), as on the real NAO.
"""

from dataclasses import dataclass
import math

Vector3 = tuple[float, float, float]


@dataclass(frozen=True)
class Inertial:
    """Mass properties of a link.

    Attributes:
        mass: Link mass [kg].
        com: Centre of mass in the link frame [m].
        inertia: Inertia tensor about the CoM, axes of the link frame, as
            (ixx, ixy, ixz, iyy, iyz, izz) [kg m^2].
    """

    mass: float
    com: Vector3
    inertia: tuple[float, float, float, float, float, float]

    def __post_init__(self):
        if not self.mass >= 0.0:
            raise ValueError(f'mass: must be >= 0, got {self.mass}')
        if len(self.com) != 3:
            raise ValueError(f'com: needs 3 values, got {len(self.com)}')
        if len(self.inertia) != 6:
            raise ValueError(f'inertia: needs 6 values, got {len(self.inertia)}')


@dataclass(frozen=True)
class Collision:
    """A primitive collision shape attached to a link.

    Attributes:
        shape: 'box', 'sphere' or 'cylinder' (cylinder axis = z of its origin frame).
        size: Box (x, y, z) edge lengths, sphere (radius,), cylinder (radius, length) [m].
        xyz: Origin of the shape in the link frame [m].
        rpy: Orientation of the shape in the link frame, roll-pitch-yaw [rad].
    """

    shape: str
    size: tuple[float, ...]
    xyz: Vector3 = (0.0, 0.0, 0.0)
    rpy: Vector3 = (0.0, 0.0, 0.0)

    def __post_init__(self):
        sizes = {'box': 3, 'sphere': 1, 'cylinder': 2}
        if self.shape not in sizes:
            raise ValueError(f'shape: must be one of {sorted(sizes)}, got {self.shape!r}')
        if len(self.size) != sizes[self.shape] or min(self.size) <= 0.0:
            raise ValueError(f'size: {self.shape} needs {sizes[self.shape]} positive values')


@dataclass(frozen=True)
class LinkSpec:
    """A link of the model.

    Attributes:
        name: Link (and Pinocchio body frame) name.
        inertial: Mass properties, or None for a massless frame link.
        collisions: Primitive collision shapes (may be empty).
    """

    name: str
    inertial: Inertial | None = None
    collisions: tuple[Collision, ...] = ()


@dataclass(frozen=True)
class JointSpec:
    """A joint of the model (revolute or fixed).

    Attributes:
        name: Joint name (the NAO name for actuated joints).
        parent: Parent link name.
        child: Child link name.
        xyz: Origin of the joint (= child link frame at q = 0) in the parent frame [m].
        kind: 'revolute' or 'fixed'.
        axis: Unit rotation axis in the joint frame (revolute only).
        lower: Lower position limit [rad].
        upper: Upper position limit [rad].
        effort: Maximum torque [N m].
        velocity: Maximum speed [rad/s].
        mimic: Name of the joint this one always equals (the real robot's single hip yaw-pitch
            motor), or None.
    """

    name: str
    parent: str
    child: str
    xyz: Vector3
    kind: str = 'revolute'
    axis: Vector3 = (0.0, 0.0, 0.0)
    lower: float = 0.0
    upper: float = 0.0
    effort: float = 0.0
    velocity: float = 0.0
    mimic: str | None = None

    def __post_init__(self):
        if self.kind not in ('revolute', 'fixed'):
            raise ValueError(f'kind: must be revolute or fixed, got {self.kind!r}')
        if self.kind == 'revolute':
            if abs(math.sqrt(sum(a * a for a in self.axis)) - 1.0) > 1e-6:
                raise ValueError(f'axis: {self.name} axis must be a unit vector, got {self.axis}')
            if not self.lower < self.upper:
                raise ValueError(f'lower: {self.name} needs lower < upper')
            if not (self.effort > 0.0 and self.velocity > 0.0):
                raise ValueError(f'effort: {self.name} needs positive effort and velocity')


# --- published dimensions [m] (NAO H25 V5 "Links" page) -----------------------------------------
NECK_OFFSET_Z = 0.1265
SHOULDER_OFFSET_Y = 0.098
SHOULDER_OFFSET_Z = 0.100
UPPER_ARM_LENGTH = 0.105
ELBOW_OFFSET_Y = 0.015
LOWER_ARM_LENGTH = 0.05595
HAND_OFFSET_X = 0.05775
HAND_OFFSET_Z = 0.01231
HIP_OFFSET_Y = 0.050
HIP_OFFSET_Z = 0.085
THIGH_LENGTH = 0.100
TIBIA_LENGTH = 0.1029
FOOT_HEIGHT = 0.04519  # ankle -> sole plane

# --- sole and FSR cells ------------------------------------------------------------------------
# The sole is a rectangle on the ground plane, placed about the ankle as an SPL team measured it
# on the real foot (public RobotDimensions of a B-Human-derived code base, in mm: sole origin
# below the ankle; 110 to the front edge, 50 to the back edge, 50.02 to the outer edge, 38.78
# to the inner edge; sole centre (30, +-5.62), friction 0.7). Aldebaran publishes only the
# overall size (about 160 x 88 mm); centred 20 mm forward and 0 mm sideways, as this model had
# it before, the outer edge ended 5.6 mm short of the real one: the lateral support ended
# 94 mm from the robot's midline instead of 100.
SOLE_FRONT_IN_ANKLE = 0.110  # [m] ankle axis -> front edge
SOLE_BACK_IN_ANKLE = 0.050  # [m] ankle axis -> back edge
SOLE_OUTER_IN_ANKLE = 0.05002  # [m] ankle axis -> outer edge (+y for the left foot)
SOLE_INNER_IN_ANKLE = 0.03878  # [m] ankle axis -> inner edge
SOLE_LENGTH = SOLE_FRONT_IN_ANKLE + SOLE_BACK_IN_ANKLE  # [m] along x: 0.160
SOLE_WIDTH = SOLE_OUTER_IN_ANKLE + SOLE_INNER_IN_ANKLE  # [m] along y: 0.0888
FOOT_BOX_HEIGHT = 0.02  # [m] thickness of the collision box, bottom face on the sole plane
# The sole frame sits at the centre of the sole rectangle on the ground plane: 30 mm forward of
# the ankle axis and 5.62 mm outward (+y on the left foot, -y on the right). The FSR cells'
# centroid is 10 mm behind it (20.2 mm forward of the ankle).
SOLE_CENTRE_X_IN_ANKLE = 0.5 * (SOLE_FRONT_IN_ANKLE - SOLE_BACK_IN_ANKLE)  # [m] 0.030
SOLE_CENTRE_OUTWARD_IN_ANKLE = 0.5 * (SOLE_OUTER_IN_ANKLE - SOLE_INNER_IN_ANKLE)  # [m] 0.00562
SOLE_CENTRE_IN_ANKLE = {  # side -> (x, y) [m] of the sole centre in the foot link frame
    'l': (SOLE_CENTRE_X_IN_ANKLE, SOLE_CENTRE_OUTWARD_IN_ANKLE),
    'r': (SOLE_CENTRE_X_IN_ANKLE, -SOLE_CENTRE_OUTWARD_IN_ANKLE),
}
# FSR cell positions in the ankle (foot link) frame, x and y [m], Aldebaran "FSR" page; the cells
# lie on the sole plane. Order = nao_lola_sensor_msgs/FSR fields: front_left, front_right,
# back_left, back_right.
FSR_CELL_NAMES = ('front_left', 'front_right', 'back_left', 'back_right')
FSR_XY_IN_ANKLE = {
    'l': ((0.07025, 0.0299), (0.07025, -0.0231), (-0.03025, 0.0299), (-0.02965, -0.0191)),
    'r': ((0.07025, 0.0231), (0.07025, -0.0299), (-0.03025, 0.0191), (-0.02965, -0.0299)),
}
IMU_XYZ_IN_TORSO = (-0.008, 0.00606, 0.027)  # ImuTorsoAccelerometer_frame [m]

_SQ = math.sqrt(0.5)


@dataclass(frozen=True)
class MotorSpec:
    """A leg joint's DC motor and gearbox, as seen at the joint.

    A DC motor at full voltage gives the torque tau = tau_stall (1 - omega / omega_0) at speed
    omega (the speed-torque line: back-EMF eats the voltage), so the torque it can give falls
    linearly from stall to zero at no-load speed. Through the gearbox (ratio n, efficiency
    eta) the joint sees n times the motor torque, times eta, at 1/n of its speed.

    Attributes:
        name: Motor and gear type.
        ratio: Gear reduction ratio.
        no_load_speed: omega_0 at the joint [rad/s] (also the joint's velocity limit).
        stall_torque: tau_stall at the joint before gearbox losses [N m] (motor stall x ratio).
        nominal_torque: Continuous (thermally sustainable) torque at the joint [N m].
    """

    name: str
    ratio: float
    no_load_speed: float
    stall_torque: float
    nominal_torque: float


# NAO leg motors: Maxon RE-max 24 with two gear ratios (published NAO motor page, V3.2 onwards;
# ../shared/MEASURED.md): type A drives the hip yaw-pitch, hip rolls and ankle rolls, type B the
# hip, knee and ankle pitches. Their no-load speeds at the joint are the joints' velocity limits.
MOTOR_A = MotorSpec('RE-max 24, ratio 201.3', 201.3, 4.16174, 11.97, 2.47)
MOTOR_B = MotorSpec('RE-max 24, ratio 130.85', 130.85, 6.40239, 7.78, 1.61)
LEG_MOTORS: dict[str, MotorSpec] = {
    f'{side}{joint}': motor
    for side in 'LR'
    for joint, motor in (('HipYawPitch', MOTOR_A), ('HipRoll', MOTOR_A), ('HipPitch', MOTOR_B),
                         ('KneePitch', MOTOR_B), ('AnklePitch', MOTOR_B),
                         ('AnkleRoll', MOTOR_A))
}

# --- links: (mass [kg], CoM [m], inertia about CoM [kg m^2]) -------------------------------------
# The hand joint (LHand/RHand, finger closure) moves a nearly massless finger link; 1 g of the
# published "wrist and hand" mass is put there so the physics engine has a sane link to drive
# (the sum is unchanged).
_FINGER_MASS = 0.001
_FINGER_INERTIA = (1e-8, 0.0, 0.0, 1e-8, 0.0, 1e-8)

_INERTIALS = {
    'torso': (1.04956, (-0.00413, 0.0, 0.04342),
              (0.00308361, 1.43116e-05, -3.30211e-05, 0.0028835, -2.70793e-05, 0.0015924)),
    'Neck': (0.07842, (-1e-05, 0.0, -0.02742),
             (1.60324e-05, 1.57e-09, 3.16276e-09, 1.70394e-05, -5.295e-08, 5.53372e-06)),
    'Head': (0.60533, (-0.00112, 0.0, 0.05258),
             (0.000957766, 8.78814e-06, 5.33702e-06, 0.000816836, -2.99579e-05, 0.000984976)),
    'LPelvis': (0.06981, (-0.00781, -0.01114, 0.02661),
                (2.3407e-05, 1.07922e-06, -1.76003e-06, 4.76355e-05, 2.76058e-06, 4.97021e-05)),
    'LHip': (0.14053, (-0.01549, 0.00029, -0.00515),
             (2.38445e-05, -6.53605e-07, 7.12893e-06, 6.08246e-05, -2.14072e-07, 5.43691e-05)),
    'LThigh': (0.38968, (0.00138, 0.00221, -0.05373),
               (0.000509844, 2.11296e-06, 5.64129e-05, 0.000465358, -7.91029e-06, 0.000301098)),
    'LTibia': (0.30142, (0.00453, 0.00225, -0.04936),
               (0.000446171, 3.70584e-06, -3.09008e-05, 0.000388084, 6.01953e-06, 0.000185516)),
    'LAnkle': (0.13416, (0.00045, 0.00029, 0.00685),
                    (3.22034e-05, -8.83212e-09, 4.27549e-06, 6.7943e-05, 2.84849e-07,
                     5.48269e-05)),
    'LFoot': (0.17184, (0.02542, 0.0033, -0.03239),
              (8.72911e-05, 8.71925e-06, -2.10563e-06, 0.000353024, 3.73459e-07, 0.000412846)),
    'RPelvis': (0.06981, (-0.00781, 0.01114, 0.02661),
                (3.18766e-05, -1.07152e-06, -1.77295e-06, 5.18361e-05, -7.00664e-06,
                 5.39657e-05)),
    'RHip': (0.14053, (-0.01549, -0.00029, -0.00515),
             (2.38475e-05, 6.12085e-07, 7.10235e-06, 6.0824e-05, 2.12392e-07, 5.43727e-05)),
    'RThigh': (0.38968, (0.00138, -0.00221, -0.05373),
               (0.000510607, -2.02799e-06, 5.69893e-05, 0.0004665, 7.09563e-06, 0.000301333)),
    'RTibia': (0.30142, (0.00453, -0.00225, -0.04936),
               (0.000446921, -3.96872e-06, -3.94009e-05, 0.000387711, -5.00034e-06, 0.000183741)),
    'RAnkle': (0.13416, (0.00045, -0.00029, 0.00685),
                    (3.22017e-05, 4.68321e-08, 4.28821e-06, 6.79885e-05, -2.71089e-07,
                     5.48747e-05)),
    'RFoot': (0.17184, (0.02542, -0.0033, -0.03239),
              (8.71513e-05, -8.53992e-06, -2.35184e-06, 0.000352156, -4.81708e-07, 0.000412125)),
    'LShoulder': (0.09304, (-0.00165, -0.02663, 0.00014),
                  (1.83025e-05, 2.06011e-06, 1.88776e-09, 1.39005e-05, -3.66592e-07, 2.01862e-05)),
    'LBicep': (0.15777, (0.02455, 0.00563, 0.0033),
               (8.7181e-05, -2.53381e-05, -1.4213e-05, 0.000274712, 4.71439e-07, 0.000241812)),
    'LElbow': (0.06483, (-0.02744, 0.0, -0.00014),
               (5.59588e-06, 4.21e-09, 2.92241e-07, 2.66179e-05, -1.84e-09, 2.76294e-05)),
    'LForeArm': (0.07761, (0.02556, 0.00281, 0.00076),
                 (2.46746e-05, 3.23152e-06, 1.58221e-06, 3.83837e-05, 1.39194e-07, 3.59708e-05)),
    'LWrist': (0.18533 - _FINGER_MASS, (0.03434, -0.00088, 0.00308),
               (6.86477e-05, 1.15465e-07, -2.87254e-06, 0.000135756, 2.67539e-06, 0.000133228)),
    'LFingers': (_FINGER_MASS, (0.0, 0.0, 0.0), _FINGER_INERTIA),
    'RShoulder': (0.09304, (-0.00165, 0.02663, 0.00014),
                  (1.83025e-05, -2.06011e-06, 1.88776e-09, 1.39005e-05, 3.66592e-07, 2.01862e-05)),
    'RBicep': (0.15777, (0.02455, -0.00563, 0.0033),
               (0.000103401, 5.48849e-05, -1.32643e-05, 0.00027077, 9.16707e-06, 0.000254529)),
    'RElbow': (0.06483, (-0.02744, 0.0, -0.00014),
               (5.59588e-06, 4.21e-09, 2.92241e-07, 2.66179e-05, -1.84e-09, 2.76294e-05)),
    'RForeArm': (0.07761, (0.02556, -0.00281, 0.00076),
                 (2.47331e-05, -3.2418e-06, 9.06451e-07, 3.84719e-05, -1.38804e-07, 3.59319e-05)),
    'RWrist': (0.18533 - _FINGER_MASS, (0.03434, 0.00088, 0.00308),
               (6.86477e-05, 1.13165e-05, -2.87254e-06, 0.000135756, 3.68003e-06, 0.000133228)),
    'RFingers': (_FINGER_MASS, (0.0, 0.0, 0.0), _FINGER_INERTIA),
}

_Y_CYL = (math.pi / 2.0, 0.0, 0.0)  # cylinder axis along the link's y
_X_CYL = (0.0, math.pi / 2.0, 0.0)  # cylinder axis along the link's x


def _foot_shapes(side: str) -> tuple[Collision, ...]:
    """Box foot of the real sole size and place, its bottom face on the sole plane.

    (Four small corner spheres were tried for a fixed set of contact points: they let a limp,
    collapsing robot sink into the ground and launch itself; with friction anchors the box's
    contact manifold is steady enough.)
    """
    x, y = SOLE_CENTRE_IN_ANKLE[side]
    return (Collision('box', (SOLE_LENGTH, SOLE_WIDTH, FOOT_BOX_HEIGHT),
                      (x, y, -FOOT_HEIGHT + FOOT_BOX_HEIGHT / 2.0)),)


_COLLISIONS = {
    'torso': (Collision('box', (0.09, 0.13, 0.17), (-0.01, 0.0, 0.035)),),
    'Head': (Collision('sphere', (0.065,), (0.0, 0.0, 0.055)),),
    'LThigh': (Collision('cylinder', (0.03, 0.07), (0.0, 0.0, -0.05)),),
    'RThigh': (Collision('cylinder', (0.03, 0.07), (0.0, 0.0, -0.05)),),
    'LTibia': (Collision('cylinder', (0.028, 0.07), (0.0, 0.0, -0.05)),),
    'RTibia': (Collision('cylinder', (0.028, 0.07), (0.0, 0.0, -0.05)),),
    'LFoot': _foot_shapes('l'),
    'RFoot': _foot_shapes('r'),
    'LBicep': (Collision('cylinder', (0.025, 0.07), (0.05, 0.0, 0.0), _X_CYL),),
    'RBicep': (Collision('cylinder', (0.025, 0.07), (0.05, 0.0, 0.0), _X_CYL),),
    'LForeArm': (Collision('cylinder', (0.022, 0.05), (0.025, 0.0, 0.0), _X_CYL),),
    'RForeArm': (Collision('cylinder', (0.022, 0.05), (0.025, 0.0, 0.0), _X_CYL),),
    'LWrist': (Collision('box', (0.07, 0.045, 0.04), (0.04, 0.0, 0.0)),),
    'RWrist': (Collision('box', (0.07, 0.045, 0.04), (0.04, 0.0, 0.0)),),
}


def _link(name: str) -> LinkSpec:
    mass, com, inertia = _INERTIALS[name]
    return LinkSpec(name, Inertial(mass, com, inertia), _COLLISIONS.get(name, ()))


def _rev(name, parent, child, xyz, axis, lower, upper, effort, velocity, mimic=None):
    return JointSpec(name, parent, child, xyz, 'revolute', axis, lower, upper, effort, velocity,
                     mimic)


X = (1.0, 0.0, 0.0)
Y = (0.0, 1.0, 0.0)
Z = (0.0, 0.0, 1.0)

# Frame links (massless): sole frames, IMU, base_link (= torso, for TF), FSR cells.
FRAME_LINK_NAMES = ('base_link', 'ImuTorsoAccelerometer_frame', 'l_sole', 'r_sole') + tuple(
    f'{side}_sole_fsr_{cell}' for side in 'lr' for cell in FSR_CELL_NAMES)

LINKS: tuple[LinkSpec, ...] = tuple(_link(n) for n in _INERTIALS) + tuple(
    LinkSpec(n) for n in FRAME_LINK_NAMES)

# Joints, parent before child. Limits [rad], effort [N m], velocity [rad/s]: NAO.md table (H25 V5).
JOINTS: tuple[JointSpec, ...] = (
    _rev('HeadYaw', 'torso', 'Neck', (0.0, 0.0, NECK_OFFSET_Z), Z,
         -2.08567, 2.08567, 1.547, 8.26797),
    _rev('HeadPitch', 'Neck', 'Head', (0.0, 0.0, 0.0), Y, -0.671952, 0.514872, 1.532, 7.19407),
    # left leg
    _rev('LHipYawPitch', 'torso', 'LPelvis', (0.0, HIP_OFFSET_Y, -HIP_OFFSET_Z), (0.0, _SQ, -_SQ),
         -1.14529, 0.740718, 3.348, 4.16174),
    _rev('LHipRoll', 'LPelvis', 'LHip', (0.0, 0.0, 0.0), X, -0.379435, 0.79046, 3.348, 4.16174),
    _rev('LHipPitch', 'LHip', 'LThigh', (0.0, 0.0, 0.0), Y, -1.53589, 0.48398, 3.023, 6.40239),
    _rev('LKneePitch', 'LThigh', 'LTibia', (0.0, 0.0, -THIGH_LENGTH), Y,
         -0.0923279, 2.11255, 3.023, 6.40239),
    _rev('LAnklePitch', 'LTibia', 'LAnkle', (0.0, 0.0, -TIBIA_LENGTH), Y,
         -1.18944, 0.922581, 3.023, 6.40239),
    _rev('LAnkleRoll', 'LAnkle', 'LFoot', (0.0, 0.0, 0.0), X,
         -0.397761, 0.768992, 3.348, 4.16174),
    # right leg; RHipYawPitch is the same motor as LHipYawPitch on the real robot
    _rev('RHipYawPitch', 'torso', 'RPelvis', (0.0, -HIP_OFFSET_Y, -HIP_OFFSET_Z), (0.0, _SQ, _SQ),
         -1.14529, 0.740718, 3.348, 4.16174, mimic='LHipYawPitch'),
    _rev('RHipRoll', 'RPelvis', 'RHip', (0.0, 0.0, 0.0), X, -0.79046, 0.379435, 3.348, 4.16174),
    _rev('RHipPitch', 'RHip', 'RThigh', (0.0, 0.0, 0.0), Y, -1.53589, 0.48398, 3.023, 6.40239),
    _rev('RKneePitch', 'RThigh', 'RTibia', (0.0, 0.0, -THIGH_LENGTH), Y,
         -0.0923279, 2.11255, 3.023, 6.40239),
    _rev('RAnklePitch', 'RTibia', 'RAnkle', (0.0, 0.0, -TIBIA_LENGTH), Y,
         -1.1863, 0.932006, 3.0226, 6.40239),
    _rev('RAnkleRoll', 'RAnkle', 'RFoot', (0.0, 0.0, 0.0), X,
         -0.768992, 0.397761, 3.348, 4.16174),
    # left arm
    _rev('LShoulderPitch', 'torso', 'LShoulder', (0.0, SHOULDER_OFFSET_Y, SHOULDER_OFFSET_Z), Y,
         -2.08567, 2.08567, 1.329, 8.26797),
    _rev('LShoulderRoll', 'LShoulder', 'LBicep', (0.0, 0.0, 0.0), Z,
         -0.314159, 1.32645, 1.7835, 7.19407),
    _rev('LElbowYaw', 'LBicep', 'LElbow', (UPPER_ARM_LENGTH, ELBOW_OFFSET_Y, 0.0), X,
         -2.08567, 2.08567, 1.547, 8.26797),
    _rev('LElbowRoll', 'LElbow', 'LForeArm', (0.0, 0.0, 0.0), Z,
         -1.54462, -0.0349066, 1.532, 7.19407),
    _rev('LWristYaw', 'LForeArm', 'LWrist', (LOWER_ARM_LENGTH, 0.0, 0.0), X,
         -1.82387, 1.82387, 0.4075, 24.6229),
    _rev('LHand', 'LWrist', 'LFingers', (HAND_OFFSET_X, 0.0, -HAND_OFFSET_Z), X,
         0.0, 1.0, 0.292, 8.33),
    # right arm
    _rev('RShoulderPitch', 'torso', 'RShoulder', (0.0, -SHOULDER_OFFSET_Y, SHOULDER_OFFSET_Z), Y,
         -2.08567, 2.08567, 1.329, 8.26797),
    _rev('RShoulderRoll', 'RShoulder', 'RBicep', (0.0, 0.0, 0.0), Z,
         -1.32645, 0.314159, 1.783, 7.19407),
    _rev('RElbowYaw', 'RBicep', 'RElbow', (UPPER_ARM_LENGTH, -ELBOW_OFFSET_Y, 0.0), X,
         -2.08567, 2.08567, 1.547, 8.26797),
    _rev('RElbowRoll', 'RElbow', 'RForeArm', (0.0, 0.0, 0.0), Z,
         0.0349066, 1.54462, 1.532, 7.19407),
    _rev('RWristYaw', 'RForeArm', 'RWrist', (LOWER_ARM_LENGTH, 0.0, 0.0), X,
         -1.82387, 1.82387, 0.4075, 24.6229),
    _rev('RHand', 'RWrist', 'RFingers', (HAND_OFFSET_X, 0.0, -HAND_OFFSET_Z), X,
         0.0, 1.0, 0.292, 8.33),
    # frames
    JointSpec('base_link_joint', 'torso', 'base_link', (0.0, 0.0, 0.0), 'fixed'),
    JointSpec('imu_joint', 'torso', 'ImuTorsoAccelerometer_frame', IMU_XYZ_IN_TORSO, 'fixed'),
    JointSpec('l_sole_joint', 'LFoot', 'l_sole', (*SOLE_CENTRE_IN_ANKLE['l'], -FOOT_HEIGHT),
              'fixed'),
    JointSpec('r_sole_joint', 'RFoot', 'r_sole', (*SOLE_CENTRE_IN_ANKLE['r'], -FOOT_HEIGHT),
              'fixed'),
) + tuple(
    JointSpec(f'{side}_sole_fsr_{cell}_joint', f'{side}_sole', f'{side}_sole_fsr_{cell}',
              (xy[0] - SOLE_CENTRE_IN_ANKLE[side][0], xy[1] - SOLE_CENTRE_IN_ANKLE[side][1], 0.0),
              'fixed')
    for side in 'lr' for cell, xy in zip(FSR_CELL_NAMES, FSR_XY_IN_ANKLE[side])
)

ROOT_LINK = 'torso'
