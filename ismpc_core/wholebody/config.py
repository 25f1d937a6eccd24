"""Configuration of the whole-body kinematic controller (frozen, self-validating)."""

from dataclasses import dataclass
import math

from ismpc_core.errors import ConfigError
from ismpc_core.wholebody.joints import LEG_JOINT_NAMES, LOLA_JOINT_NAMES

# Nominal posture [rad]: arms hanging slightly forward and out, elbows bent (hands clear of the
# thighs), head straight, knees bent as for a CoM height of about 0.26 m. The IK joints (legs)
# use it only in the null space of the tasks; the other joints are driven to it.
DEFAULT_POSTURE: tuple[tuple[str, float], ...] = (
    ('HeadYaw', 0.0), ('HeadPitch', 0.0),
    ('LShoulderPitch', 1.45), ('LShoulderRoll', 0.15), ('LElbowYaw', -1.2),
    ('LElbowRoll', -0.5), ('LWristYaw', 0.0), ('LHand', 0.0),
    ('RShoulderPitch', 1.45), ('RShoulderRoll', -0.15), ('RElbowYaw', 1.2),
    ('RElbowRoll', 0.5), ('RWristYaw', 0.0), ('RHand', 0.0),
    ('LHipYawPitch', 0.0), ('LHipRoll', 0.0), ('LHipPitch', -0.45), ('LKneePitch', 0.95),
    ('LAnklePitch', -0.5), ('LAnkleRoll', 0.0),
    ('RHipRoll', 0.0), ('RHipPitch', -0.45), ('RKneePitch', 0.95), ('RAnklePitch', -0.5),
    ('RAnkleRoll', 0.0),
)


def _positive(name: str, value: float) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
        raise ConfigError(name, f'must be a finite number > 0, got {value!r}')


def _non_negative(name: str, value: float) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0.0):
        raise ConfigError(name, f'must be a finite number >= 0, got {value!r}')


@dataclass(frozen=True)
class StepBounds:
    """Reachable footstep region, relative to the other foot's sole frame.

    A planned step outside it is refused (the controller holds and reports) before the foot
    leaves the ground. Lateral distances are measured outwards (y for a left step, -y for right).

    Attributes:
        max_forward: [m] step x ahead of the other sole.
        max_backward: [m] step x behind it (positive number).
        min_width: [m] sole-centre lateral distance, lower bound (feet must not collide).
        max_width: [m] upper bound.
        max_yaw: [rad] |yaw difference| between the soles.
        max_height: [m] |z difference| between the soles.
    """

    max_forward: float = 0.15
    max_backward: float = 0.12
    min_width: float = 0.06
    max_width: float = 0.25
    max_yaw: float = 0.7
    max_height: float = 0.04

    def __post_init__(self):
        for name in ('max_forward', 'max_backward', 'min_width', 'max_width', 'max_yaw',
                     'max_height'):
            _non_negative(name, getattr(self, name))
        if self.min_width >= self.max_width:
            raise ConfigError('min_width', f'must be < max_width ({self.max_width})')


@dataclass(frozen=True)
class WholeBodyConfig:
    """Whole-body controller parameters.

    Attributes:
        control_period: command period, also the integration step of the kinematic model
            (LoLA: 0.012) [s].
        max_reference_age: a reference older than this is stale: hold [s].
        swing_apex_height: swing foot lift at mid-swing [m].
        ground_height: z of the ground in odom, for planned footsteps [m].
        convergence_gain: fraction of a task error corrected per cycle, in (0, 1]; feed-forward
            velocities are always applied in full.
        posture_gain: same for the null-space posture task, in [0, 1].
        damping: damping of the pseudoinverses (singular values are m/rad or rad/rad).
        joint_velocity_scale: fraction of the URDF velocity limits usable, in (0, 1].
        joint_limit_margin: distance kept from the position limits by the IK [rad].
        ik_joints: command joints moved by the IK (the legs); LHipYawPitch is the one column of
            the coupled hip pair. Other joints are driven to `posture`, rate-limited.
        posture: (name, value) pairs [rad] for every command joint (missing ones: 0).
        torso_pitch: torso pitch reference (0 = upright) [rad].
        step_bounds: reachable footstep region.
        tracking_tolerance: CoM or sole error after a cycle above this is reported [m].
        reanchor_to_measured: True = start each cycle from the measured joints (the base is
            re-placed so the support foot stays where it is); False (default, usual for a
            position-controlled NAO) = integrate the commanded configuration, measured joints
            used only at start.
        min_swing_duration: a swing shorter than this is stretched [s].
        max_contact_mismatch: a plan that puts a foot the controller has on the ground (it
            never swung there, e.g. after a refused step) farther than this from where it
            stands is refused: hold [m].
        tilt_compensation_gain: fraction k of the measured torso roll and pitch (the whole
            robot rocking on a sole edge, which the kinematic model does not see) added to the
            torso orientation reference, in [0, 1]: k = 1 puts the model's torso where the real
            one is, so the joints bring the support sole back flat on the ground, but nothing
            brings the torso back upright (it drifted to 0.22 rad in 15 s of PyBullet walking);
            0.75 keeps it within 0.012 rad and survives twice the push of k = 0
            (benchmarks/pybullet_walk.py). 0 = off (the default; the tilt is only used when
            step() is given it).
        max_tilt_compensation: bound of that correction per axis [rad].
        ankle_roll_damping: gain D [s] of the roll damper at the ankles: each ankle roll
            joint of a foot in contact (the scheduler's contact, both in double support) is
            commanded D times the torso's measured roll rate (the gyro's x) more than the IK
            gives, outside the IK (the internal configuration does not keep it). On a foot
            that stands, turning the foot relative to the shank by +D w turns the leg, and
            the body on it, by -D w: a velocity feedback that opposes the whole robot
            rolling on a sole edge. Without it the PyBullet NAO can fall, after a push, into
            a rocking gait: the body rolls +-0.11 rad (+-0.007 unpushed) from the outer edge of
            one sole to the other, the swing sole touches down mid-swing and the walk slows
            to 0.045 m/s (benchmarks/push_recovery.py; docs/push-recovery.md). The
            kinematic model and the LIP cannot see it: the CoM's sway is unchanged. 0 = off
            (the default); at most 0.2.
        ankle_roll_damping_onset, ankle_roll_damping_full: the damper's gain is scaled from 0
            to 1 as the roll rate's rms over the last `ankle_roll_damping_window` rises from
            the onset to the full value [rad/s]. A fast walk rolls the torso over flat soles
            (rms 0.26-0.40 rad/s at 0.16-0.2 m/s), which the damper must leave alone: with it
            always on, D = 0.02 already takes the CoP in support of (0.16, 0.08, 0.48) from
            99.3 to 95.5 %, and 0.05 makes it fall; the rocking gait is 0.96 rad/s, a slow
            walk 0.09. full = 0: no scaling (always on).
        ankle_roll_damping_window: time constant of that rms (a first-order low-pass of the
            squared rate) [s].
    """

    control_period: float = 0.012
    max_reference_age: float = 0.05
    swing_apex_height: float = 0.02
    ground_height: float = 0.0
    convergence_gain: float = 0.5
    posture_gain: float = 0.05
    damping: float = 5e-3
    joint_velocity_scale: float = 0.8
    joint_limit_margin: float = 0.005
    ik_joints: tuple[str, ...] = LEG_JOINT_NAMES
    posture: tuple[tuple[str, float], ...] = DEFAULT_POSTURE
    torso_pitch: float = 0.0
    step_bounds: StepBounds = StepBounds()
    tracking_tolerance: float = 0.02
    reanchor_to_measured: bool = False
    min_swing_duration: float = 0.02
    max_contact_mismatch: float = 0.03
    tilt_compensation_gain: float = 0.0
    max_tilt_compensation: float = 0.2
    ankle_roll_damping: float = 0.0
    ankle_roll_damping_onset: float = 0.0
    ankle_roll_damping_full: float = 0.0
    ankle_roll_damping_window: float = 0.5

    def __post_init__(self):
        for name in ('control_period', 'max_reference_age', 'damping', 'tracking_tolerance',
                     'min_swing_duration', 'max_contact_mismatch', 'ankle_roll_damping_window'):
            _positive(name, getattr(self, name))
        for name in ('swing_apex_height', 'joint_limit_margin', 'max_tilt_compensation'):
            _non_negative(name, getattr(self, name))
        if not math.isfinite(self.ground_height):
            raise ConfigError('ground_height', 'must be finite')
        if not (math.isfinite(self.torso_pitch) and abs(self.torso_pitch) < 0.5):
            raise ConfigError('torso_pitch', f'must be within (-0.5, 0.5) rad, got '
                              f'{self.torso_pitch}')
        if not 0.0 < self.convergence_gain <= 1.0:
            raise ConfigError('convergence_gain', f'must be in (0, 1], got '
                              f'{self.convergence_gain}')
        if not 0.0 <= self.tilt_compensation_gain <= 1.0:
            raise ConfigError('tilt_compensation_gain', f'must be in [0, 1], got '
                              f'{self.tilt_compensation_gain}')
        if not (math.isfinite(self.ankle_roll_damping)
                and 0.0 <= self.ankle_roll_damping <= 0.2):
            raise ConfigError('ankle_roll_damping', f'must be in [0, 0.2] s, got '
                              f'{self.ankle_roll_damping}')
        onset, full = self.ankle_roll_damping_onset, self.ankle_roll_damping_full
        if not (math.isfinite(onset) and math.isfinite(full) and onset >= 0.0
                and (full == 0.0 or full > onset)):
            raise ConfigError('ankle_roll_damping_full', f'must be 0 (no scaling) or above '
                              f'ankle_roll_damping_onset >= 0, got {full} and {onset}')
        if not 0.0 <= self.posture_gain <= 1.0:
            raise ConfigError('posture_gain', f'must be in [0, 1], got {self.posture_gain}')
        if not 0.0 < self.joint_velocity_scale <= 1.0:
            raise ConfigError('joint_velocity_scale', f'must be in (0, 1], got '
                              f'{self.joint_velocity_scale}')
        if not self.ik_joints or len(set(self.ik_joints)) != len(self.ik_joints):
            raise ConfigError('ik_joints', 'must be a non-empty tuple of distinct joint names')
        unknown = [n for n in self.ik_joints if n not in LOLA_JOINT_NAMES]
        if unknown:
            raise ConfigError('ik_joints', f'unknown joints {unknown}')
        names = [name for name, _ in self.posture]
        unknown = [n for n in names if n not in LOLA_JOINT_NAMES]
        if unknown or len(set(names)) != len(names):
            raise ConfigError('posture', f'unknown or repeated joints {unknown or names}')
        if not all(math.isfinite(value) for _, value in self.posture):
            raise ConfigError('posture', 'values must be finite')
        if not isinstance(self.step_bounds, StepBounds):
            raise ConfigError('step_bounds', 'must be a StepBounds')
