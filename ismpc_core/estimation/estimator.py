"""CoM and torso state estimation from joint positions, IMU and FSR only (no ground truth).

Kinematic odometry anchored at the support foot:

- torso orientation R = Rz(psi) Ry(theta) Rx(phi): roll phi and pitch theta (`tilt_fusion`)
  either from the legs' kinematics (support sole flat) corrected by the low-passed difference
  to the IMU (the LoLA `angle` when given, else a complementary filter of gyro and
  accelerometer), or from the gyro pulled toward the IMU angle (`_fuse_tilt`); yaw psi
  from the kinematics (default: the support sole keeps its anchored yaw, psi = psi_anchor -
  yaw(Ry(theta) Rx(phi) R_sole_in_torso), exact since a left factor Rz adds to the yaw) or
  integrated from the gyro (which sees a sole turning under a push, the kinematics cannot);
- gyro bias b: while the robot stands (both feet in contact for `gyro_still_time`) the gyro
  measures its bias alone, on each axis whose w - b is below `gyro_still_rate` (the yaw
  axis always: no turn on two feet without a slip; pitch and roll only between the ankles'
  sway), so b_k = b_(k-1) + a (w_k - b_(k-1)), a = dt / (tau + dt)
  (`gyro_bias_time_constant` tau); every use of the gyro takes w - b. Walking, b is held: a
  walk's double support is far shorter than `gyro_still_time`, and its rates are not bias;
- torso position p = p_anchor - R p_sole_in_torso (the support sole does not slip; with
  `pivot_on_cop` it turns about its FSR centre of pressure, which moves its centre, the
  anchor: `_pivot_anchor`);
- CoM c = p + R c_in_torso (whole-body CoM from the joint positions);
- when the FSR support detection switches foot, the new support sole's pose is computed from the
  kinematics (with the old anchor), flattened onto the ground (z = ground height,
  roll = pitch = 0, x, y and yaw kept) and fixed; the pose is averaged over the samples since the
  new sole touched down (FSR contact), which divides the joint noise entering the odometry's
  random walk by sqrt(samples);
- velocities from Kalman filters: the CoM's with the LIP as process model and the FSR centre of
  pressure as input (:class:`~ismpc_core.estimation.filters.LipComFilter`), the torso's with
  constant velocity (:class:`~ismpc_core.estimation.filters.ConstantVelocityFilter`).

Before any of it, two checks that make an estimate never valid when the sensors disagree with
the robot (`EstimatorOutput.valid` False, its `message` says why; `config_error` when a
parameter is to blame):

- the accelerometer's convention (`accelerometer`): `sim` is the specific force (+g on the
  torso's z standing upright, what the simulated bridge gives by default), `lola` LoLA's raw
  sign (the specific force negated: -g upright, what nao_lola_client forwards); `auto`
  (default) finds it on the first sample at which the robot stands still on both feet (FSR),
  from the side of the legs' kinematic vertical (the support sole's z axis in the torso frame)
  that gravity is on (a question of 180 deg), and no estimate is valid before. On every such
  sample the measured gravity must lie within `gravity_angle_tolerance` of that vertical,
  else that estimate is not valid; when the mismatch lasts `gyro_still_time` of standing
  still, no estimate is valid from then on (the error is latched until a restart: a parameter
  is wrong) and the message names `estimator.accelerometer` (a convention set wrong, or an
  accelerometer mounted otherwise). Latched on one sample, a walk's double support (0.05 s,
  the gyro quiet) with a foot still landing on a loaded machine latched a false mismatch
  (gravity 31 deg off) that stopped the walk for good; a wrong sign stays 180 deg off;
- plausibility: an estimate whose torso roll or pitch exceeds `max_tilt`, whose CoM height
  above the ground is outside [`min_com_height`, `max_com_height`] (the model's: its CoM
  with the legs straight, plus 2 cm, unless set), or whose low-passed accelerometer
  (`gravity_time_constant`) is further than `max_gravity_deviation` from g is not valid (an
  upside-down reading made roll 180 deg and CoM z -0.26 m: a planner must never walk on it).
  The filters go on (the estimate is valid again once plausible).

The kinematics come from any object with `soles_and_com_in_torso(joints) -> (T_left, T_right,
com)` (4x4 sole-to-torso transforms, CoM in the torso frame), e.g.
:class:`ismpc_core.wholebody.RobotModel`; this module itself needs numpy only.
"""

from dataclasses import dataclass
import math
from typing import Protocol

import numpy as np

from ismpc_core.errors import ConfigError
from ismpc_core.estimation.filters import (
    ConstantVelocityFilter,
    LipComFilter,
    SupportDetector,
)
from ismpc_core.types import Phase, Side
from ismpc_core.validation import finite_vector

GRAVITY = 9.80665  # [m/s^2], standard
# EstimatorConfig.accelerometer: the sign of the specific force each convention reports
ACCELEROMETER_SIGNS = {'sim': 1.0, 'lola': -1.0}
ACCELEROMETER_CONVENTIONS = ('auto', *ACCELEROMETER_SIGNS)
TILT_FUSIONS = ('kinematics', 'gyro')  # EstimatorConfig.tilt_fusion
STILL_RATE = 0.2  # [rad/s] a robot turning slower than this stands still (the convention check)
COM_HEIGHT_MARGIN = 0.02  # [m] above the model's straight-leg CoM height: max_com_height 0
# NAO FSR cell positions in the sole frames (x, y) [m]: the published positions in the ankle
# frames minus the sole centre's 0.02 m offset; FSR field order.
NAO_FSR_CELLS_IN_SOLE: tuple[tuple[float, float], ...] = (
    (0.05025, 0.0299), (0.05025, -0.0231), (-0.05025, 0.0299), (-0.04965, -0.0191),
    (0.05025, 0.0231), (0.05025, -0.0299), (-0.05025, 0.0191), (-0.04965, -0.0299),
)


class Kinematics(Protocol):
    """Forward kinematics relative to the torso."""

    def soles_and_com_in_torso(self, joint_positions: np.ndarray
                               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(T_left_sole_to_torso (4, 4), T_right_sole_to_torso (4, 4), com_in_torso (3,))."""


@dataclass(frozen=True)
class EstimatorConfig:
    """State estimator parameters.

    Attributes:
        yaw_source: 'kinematics' (support sole keeps its yaw) or 'gyro' (integrated rate).
        use_angle: use the IMU's roll/pitch (`angle`) when given; else the complementary filter.
        tilt_gain: complementary filter: fraction of the accelerometer tilt blended in per second
            [1/s] (the gyro integrates the rest).
        max_accel_deviation: accelerometer ignored when | |a| - g | exceeds this [m/s^2].
        com_acceleration_density: Kalman q of the CoM filter [m^2/s^3].
        com_measurement_std: Kalman measurement noise of the kinematic CoM [m].
        torso_acceleration_density: Kalman q of the torso position filter [m^2/s^3].
        contact_load: FSR load above which a foot is in contact [kg].
        switch_fraction: fraction of the total load needed to take over support, (0.5, 1].
        min_total_load: below this total load the robot is lifted: no support, estimate held [kg].
        ground_height: z of the ground in odom [m].
        initial_torso_xy: torso (x, y) in odom at the first update / reset [m].
        initial_yaw: torso yaw in odom at the first update / reset [rad].
        max_time_gap: a longer gap between updates, or a jump back in time longer than this,
            restarts the velocity filters [s].
        velocity_model: 'lip' (CoM filter with the LIP and the FSR centre of pressure as input,
            little lag) or 'constant_velocity' (model-free).
        gravity: [m/s^2].
        tilt_fusion: how the torso's roll and pitch are fused (`StateEstimator._fuse_tilt`):
            'kinematics' (the legs' kinematic tilt, support sole flat, plus the IMU - kinematic
            offset low-passed) or 'gyro' (the gyro's rates integrated, pulled toward the IMU
            angle: sees a sole rolling over its edge at once).
        tilt_fusion_time_constant: the time constant of either fusion [s]; 0 = IMU only.
        pivot_on_cop: the support sole turns about its centre of pressure (the FSR's, on that
            sole), not about its centre: the anchor follows (`StateEstimator._pivot_anchor`).
        rebase_tilt_offset: 'kinematics' fusion: at a support switch the IMU - kinematic
            offset is carried over to the new sole, so that the tilt stays continuous
            (`StateEstimator._rebase_tilt_offset`); False: kept as it is (the tilt steps).
        fsr_cells_in_sole: (x, y) of the 8 FSR cells in their sole frames [m], FSR field order
            (left front-left, front-right, back-left, back-right, then right).
        gyro_bias_time_constant: the gyro bias is the gyro low-passed with this time constant
            while the robot stands still [s]; 0 = no bias estimate (the gyro is taken as is).
        gyro_still_time: standing means both feet in contact for at least this long [s] (a
            walk's double support, 0.05 s, never is).
        gyro_still_rate: an axis whose bias-corrected rate exceeds this is moving, not biased
            (a standing robot swaying or pushed), and is not calibrated then [rad/s].
        accelerometer: the accelerometer's sign convention: 'sim' (+g on z upright), 'lola'
            (LoLA's raw sign, -g upright) or 'auto' (found while the robot stands still on both
            feet; no estimate is valid before); see the module docstring.
        gravity_angle_tolerance: standing still on both feet, the measured gravity (with the
            convention's sign) must be within this of the legs' kinematic vertical [rad].
        max_tilt: an estimate with |roll| or |pitch| above this is not valid [rad] (the
            simulated robot has fallen at a torso tilt of 0.5).
        min_com_height: an estimate with the CoM lower above the ground is not valid [m].
        max_com_height: ... higher [m]; 0: the model's CoM height with straight legs + 0.02.
        max_gravity_deviation: an estimate whose low-passed accelerometer magnitude is further
            than this from `gravity` is not valid [m/s^2].
        gravity_time_constant: time constant of that low-pass [s] (steps' impacts filtered:
            a one-cycle impact of 2 g adds 1.1 m/s^2).
        unseen_switch_gap: a support switch to a foot never seen on the ground, on the first
            sample after a gap longer than this (samples missed: a stall), is anchored at the
            planner's footstep (`StateEstimator.set_support_prior`), not at the kinematics
            through the lifted foot [s].
        unseen_switch_predict_gap: such a switch after a gap up to this long is anchored by
            the torso predicted through the gap and the kinematics from there
            (`StateEstimator._predicted_anchor`); after a longer one at the planner's
            footstep [s].
    """

    yaw_source: str = 'kinematics'
    velocity_model: str = 'lip'
    use_angle: bool = True
    tilt_gain: float = 2.0
    max_accel_deviation: float = 3.0
    com_acceleration_density: float = 1.0
    com_measurement_std: float = 0.001
    torso_acceleration_density: float = 10.0
    contact_load: float = 0.3
    switch_fraction: float = 0.6
    min_total_load: float = 1.0
    ground_height: float = 0.0
    initial_torso_xy: tuple[float, float] = (0.0, 0.0)
    initial_yaw: float = 0.0
    max_time_gap: float = 0.1
    gravity: float = GRAVITY
    tilt_fusion: str = 'kinematics'
    tilt_fusion_time_constant: float = 0.3
    pivot_on_cop: bool = True
    rebase_tilt_offset: bool = True
    fsr_cells_in_sole: tuple[tuple[float, float], ...] = NAO_FSR_CELLS_IN_SOLE
    gyro_bias_time_constant: float = 1.0
    gyro_still_time: float = 0.3
    gyro_still_rate: float = 0.03
    accelerometer: str = 'auto'
    gravity_angle_tolerance: float = 0.5
    max_tilt: float = 0.6
    min_com_height: float = 0.15
    max_com_height: float = 0.0
    max_gravity_deviation: float = 2.0
    gravity_time_constant: float = 0.2
    unseen_switch_gap: float = 0.05
    unseen_switch_predict_gap: float = 0.2

    def __post_init__(self):
        if self.velocity_model not in ('lip', 'constant_velocity'):
            raise ConfigError('velocity_model', f"must be 'lip' or 'constant_velocity', got "
                              f'{self.velocity_model!r}')
        cells = np.asarray(self.fsr_cells_in_sole, dtype=float)
        if cells.shape != (8, 2) or not np.all(np.isfinite(cells)):
            raise ConfigError('fsr_cells_in_sole', 'must be 8 finite (x, y) pairs')
        if self.tilt_fusion not in TILT_FUSIONS:
            raise ConfigError('tilt_fusion', f'must be one of {list(TILT_FUSIONS)}, got '
                              f'{self.tilt_fusion!r}')
        if not (math.isfinite(self.tilt_fusion_time_constant)
                and self.tilt_fusion_time_constant >= 0.0):
            raise ConfigError('tilt_fusion_time_constant', 'must be finite and >= 0')
        if not (math.isfinite(self.gravity) and self.gravity > 0.0):
            raise ConfigError('gravity', f'must be > 0, got {self.gravity}')
        if self.yaw_source not in ('kinematics', 'gyro'):
            raise ConfigError('yaw_source', f"must be 'kinematics' or 'gyro', got "
                              f'{self.yaw_source!r}')
        for name in ('tilt_gain', 'max_accel_deviation', 'com_acceleration_density',
                     'com_measurement_std', 'torso_acceleration_density', 'contact_load',
                     'min_total_load', 'max_time_gap'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
                raise ConfigError(name, f'must be a finite number > 0, got {value!r}')
        if not 0.5 < self.switch_fraction <= 1.0:
            raise ConfigError('switch_fraction', f'must be in (0.5, 1], got '
                              f'{self.switch_fraction}')
        if len(self.initial_torso_xy) != 2 or not all(
                math.isfinite(v) for v in self.initial_torso_xy):
            raise ConfigError('initial_torso_xy', 'must be two finite numbers')
        for name in ('ground_height', 'initial_yaw'):
            if not math.isfinite(getattr(self, name)):
                raise ConfigError(name, 'must be finite')
        for name in ('gyro_bias_time_constant', 'gyro_still_time', 'unseen_switch_predict_gap'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0.0):
                raise ConfigError(name, f'must be a finite number >= 0, got {value!r}')
        if self.accelerometer not in ACCELEROMETER_CONVENTIONS:
            raise ConfigError('accelerometer', f'must be one of {list(ACCELEROMETER_CONVENTIONS)}'
                              f', got {self.accelerometer!r}')
        for name in ('gravity_angle_tolerance', 'max_tilt', 'max_gravity_deviation'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
                raise ConfigError(name, f'must be a finite number > 0, got {value!r}')
        for name in ('min_com_height', 'max_com_height', 'gravity_time_constant'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0.0):
                raise ConfigError(name, f'must be a finite number >= 0, got {value!r}')
        if self.max_com_height and self.max_com_height <= self.min_com_height:
            raise ConfigError('max_com_height', f'must be above min_com_height '
                              f'{self.min_com_height}, got {self.max_com_height}')
        if not (isinstance(self.gyro_still_rate, (int, float))
                and math.isfinite(self.gyro_still_rate) and self.gyro_still_rate > 0.0):
            raise ConfigError('gyro_still_rate', f'must be a finite number > 0, got '
                              f'{self.gyro_still_rate!r}')


@dataclass(frozen=True)
class EstimatorInput:
    """One sample of the robot's own sensors.

    Attributes:
        joint_positions: 25 joints, LoLA order [rad].
        accelerometer: specific force in the torso (IMU) frame, +g on z standing [m/s^2].
        gyroscope: angular velocity in the torso frame [rad/s].
        fsr: 8 cell loads [kg]: left front-left, front-right, back-left, back-right, then right.
        angle: IMU (roll, pitch) [rad], or None.
    """

    joint_positions: np.ndarray
    accelerometer: np.ndarray
    gyroscope: np.ndarray
    fsr: np.ndarray
    angle: np.ndarray | None = None


@dataclass(frozen=True)
class EstimatorOutput:
    """State estimate in odom.

    Attributes:
        time: sample time [s].
        com_position: CoM (x, y, z) [m].
        com_velocity: CoM velocity [m/s].
        torso_position: torso frame origin [m].
        torso_orientation: torso quaternion (x, y, z, w) in odom.
        torso_linear_velocity: torso origin velocity, odom axes [m/s].
        torso_angular_velocity: torso angular velocity, torso axes (the gyro) [rad/s].
        support: support foot, None when the robot is lifted.
        phase: LEFT_STANCE / RIGHT_STANCE / DOUBLE_STANCE from the FSR contacts (None if lifted).
        left_load: left foot load [kg].
        right_load: right foot load [kg].
        valid: False when the input was unusable or the estimate implausible, and the
            previous valid estimate is repeated.
        message: why not valid (empty otherwise).
        config_error: not valid because a parameter disagrees with the sensors (the message
            names it): an error to fix, not bad data to wait out.
        left_sole: the left sole's centre and heading (x, y, yaw) in odom, flat on the ground
            (the support sole's is the anchor itself) [m, m, rad]; None before any.
        right_sole: the right sole's.
        left_contact: the left foot carries load (FSR `contact_load`).
        right_contact: the right foot carries load.
    """

    time: float
    com_position: np.ndarray
    com_velocity: np.ndarray
    torso_position: np.ndarray
    torso_orientation: np.ndarray
    torso_linear_velocity: np.ndarray
    torso_angular_velocity: np.ndarray
    support: Side | None
    phase: Phase | None
    left_load: float = 0.0
    right_load: float = 0.0
    valid: bool = True
    message: str = ''
    config_error: bool = False
    left_sole: np.ndarray | None = None
    right_sole: np.ndarray | None = None
    left_contact: bool = False
    right_contact: bool = False


def rotation_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll) [rad]."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr]])


def rpy_of(rotation: np.ndarray) -> tuple[float, float, float]:
    """(roll, pitch, yaw) of R = Rz(yaw) Ry(pitch) Rx(roll): from R's first column
    (cy cp, sy cp, -sp) and last row (-sp, cp sr, cp cr) [rad]."""
    return (math.atan2(rotation[2, 1], rotation[2, 2]),
            math.asin(max(-1.0, min(1.0, -rotation[2, 0]))),
            math.atan2(rotation[1, 0], rotation[0, 0]))


def _euler_step(roll: float, pitch: float, gyro, dt: float) -> tuple[float, float]:
    """Roll and pitch moved on over dt [s] by the body rates `gyro` (w_x, w_y, w_z) [rad/s]:
    the Z-Y-X Euler rates phi_dot = w_x + tan(theta) (sin(phi) w_y + cos(phi) w_z), theta_dot
    = cos(phi) w_y - sin(phi) w_z, one explicit Euler step [rad]."""
    s, c = math.sin(roll), math.cos(roll)
    return (roll + dt * (gyro[0] + math.tan(pitch) * (s * gyro[1] + c * gyro[2])),
            pitch + dt * (c * gyro[1] - s * gyro[2]))


def rotation_of_quaternion(xyzw) -> np.ndarray:
    """Rotation matrix of a unit quaternion (x, y, z, w), the inverse of `quaternion_of`."""
    if type(xyzw) is np.ndarray and xyzw.dtype == np.float64 and xyzw.shape == (4,):
        x, y, z, w = xyzw.tolist()  # (the same floats as below, without the generator)
    else:
        x, y, z, w = (float(v) for v in xyzw)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def quaternion_of(rotation: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w) of a rotation matrix (Shepperd's method, w >= 0)."""
    # a float64 matrix as nested lists of its floats: the same arithmetic, without numpy's
    # scalar indexing (another dtype keeps its own arithmetic)
    m = rotation.tolist() if type(rotation) is np.ndarray and rotation.dtype == np.float64 \
        else rotation
    trace = m[0][0] + m[1][1] + m[2][2]
    if trace > 0.0:
        s = 2.0 * math.sqrt(trace + 1.0)
        q = [(m[2][1] - m[1][2]) / s, (m[0][2] - m[2][0]) / s, (m[1][0] - m[0][1]) / s, s / 4]
    elif m[0][0] > m[1][1] and m[0][0] > m[2][2]:
        s = 2.0 * math.sqrt(1.0 + m[0][0] - m[1][1] - m[2][2])
        q = [s / 4, (m[0][1] + m[1][0]) / s, (m[0][2] + m[2][0]) / s, (m[2][1] - m[1][2]) / s]
    elif m[1][1] > m[2][2]:
        s = 2.0 * math.sqrt(1.0 + m[1][1] - m[0][0] - m[2][2])
        q = [(m[0][1] + m[1][0]) / s, s / 4, (m[1][2] + m[2][1]) / s, (m[0][2] - m[2][0]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + m[2][2] - m[0][0] - m[1][1])
        q = [(m[0][2] + m[2][0]) / s, (m[1][2] + m[2][1]) / s, s / 4, (m[1][0] - m[0][1]) / s]
    q = np.array(q)
    if q[3] < 0.0:
        q = -q
    return q / math.sqrt(q.dot(q))  # (np.linalg.norm's own sum for a real vector)


@dataclass
class _Anchor:
    side: Side
    position: np.ndarray  # sole centre in odom [m]
    yaw: float  # [rad]


class StateEstimator:
    """Kinematic-inertial estimator: `update(sample, time) -> EstimatorOutput`.

    Args:
        kinematics: forward kinematics relative to the torso (e.g. a RobotModel).
        config: parameters.
        num_joints: expected joint vector length (25 for the NAO).
    """

    def __init__(self, kinematics: Kinematics, config: EstimatorConfig | None = None,
                 num_joints: int = 25):
        self.kinematics = kinematics
        self.config = config or EstimatorConfig()
        self._num_joints = num_joints
        cfg = self.config
        self._support = SupportDetector(cfg.contact_load, cfg.switch_fraction,
                                        cfg.min_total_load)
        self._make_filters()
        self._cells = np.asarray(cfg.fsr_cells_in_sole, dtype=float)
        self._anchor: _Anchor | None = None
        self._roll = 0.0
        self._pitch = 0.0
        self._yaw = cfg.initial_yaw
        self._initial_xy = np.array(cfg.initial_torso_xy, dtype=float)
        self._time: float | None = None
        self._last: EstimatorOutput | None = None
        self._other_sum = np.zeros(3)  # running sum of the other sole's position [m]
        self._other_yaw_ref = 0.0  # [rad]
        self._other_yaw_sum = 0.0  # [rad]
        self._other_count = 0
        self._tilt_offset: np.ndarray | None = None  # IMU - kinematic (roll, pitch) [rad]
        self._fused_tilt: np.ndarray | None = None  # 'gyro' fusion's (roll, pitch) [rad]
        self._angle_given = False  # this sample came with the IMU's angle
        self._sole_world: np.ndarray | None = None  # support sole's odom rotation, last sample
        # the gyro's bias (a sensor property: kept across reset()) and how long the robot
        # has stood still
        self._gyro_bias = np.zeros(3)  # [rad/s]
        self._still_time = 0.0  # [s]
        # the accelerometer's sign (a sensor property: kept across reset()); None: not found yet
        self._accel_sign = ACCELEROMETER_SIGNS.get(self.config.accelerometer)
        self._convention_error = ''  # a mismatch seen standing: latched (a parameter is wrong)
        self._mismatch_time = 0.0  # [s] standing still with gravity off the vertical this long
        self._gravity_filter: np.ndarray | None = None  # low-passed specific force [m/s^2]
        self._com_range = (cfg.min_com_height, cfg.max_com_height or self._model_com_height())
        self._priors: dict = {}  # side -> (x, y, yaw) of `set_support_prior`

    def _model_com_height(self) -> float:
        """The model's CoM height above its soles with straight legs, + COM_HEIGHT_MARGIN."""
        try:
            left, _, com = self.kinematics.soles_and_com_in_torso(np.zeros(self._num_joints))
            height = float(com[2] - left[2, 3])
        except Exception:  # noqa: BLE001 - a kinematics without that pose: no upper bound
            return math.inf
        return height + COM_HEIGHT_MARGIN if math.isfinite(height) and height > 0 else math.inf

    @property
    def accelerometer_sign(self) -> float | None:
        """+1 ('sim'), -1 ('lola'), or None while `auto` has not found it."""
        return self._accel_sign

    @property
    def com_height_range(self) -> tuple[float, float]:
        """(lowest, highest) plausible CoM height above the ground [m]."""
        return self._com_range

    @property
    def gyro_bias(self) -> np.ndarray:
        """The gyro bias estimated while standing still, torso axes [rad/s] (a copy)."""
        return self._gyro_bias.copy()

    @property
    def output(self) -> EstimatorOutput | None:
        """The latest estimate (None before the first valid sample)."""
        return self._last

    def reset(self, torso_xy: tuple[float, float] | None = None, yaw: float | None = None
              ) -> None:
        """Restart: the next sample re-defines odom with the torso at `torso_xy`, `yaw`."""
        cfg = self.config
        self._initial_xy = np.array(cfg.initial_torso_xy if torso_xy is None else torso_xy,
                                    dtype=float)
        self._yaw = cfg.initial_yaw if yaw is None else float(yaw)
        self._anchor = None
        self._time = None
        self._last = None
        self._other_count = 0
        self._tilt_offset = None
        self._fused_tilt = None
        self._sole_world = None
        self._support.reset()
        self._make_filters()

    def set_support_prior(self, side: Side, x: float, y: float, yaw: float) -> None:
        """Where the foot `side` should stand now (the planner's latest footstep of it
        whose touchdown has passed), for a support switch the estimator did not see.

        The odometry carries the torso from one support sole to the next through the double
        support, where both are down (the new one's pose is the mean of its kinematic poses
        then). A switch to a foot that was never seen on the ground before (the samples of
        its landing were missed: the node stalled, the queues dropped them) cannot be carried
        so: the old support has lifted since. The new support sole is then anchored by the
        priors, when set (the planned step from the old support's prior to the new one's,
        from where the odometry has the old support: `_prior_anchor`), instead of at the
        kinematics through the lifted foot (which put the estimate a step behind the robot
        after a 0.3 s stall)."""
        if all(math.isfinite(float(v)) for v in (x, y, yaw)):
            self._priors[Side(side)] = (float(x), float(y), float(yaw))

    def _prior_anchor(self, side: Side) -> '_Anchor':
        """The new support sole `side` from its prior (`set_support_prior`), in the odometry.

        The priors are the planner's footsteps, in the plan's frame, which is not the
        odometry's: the feet land a little off the plan, step after step, and after 15 s the
        two were 95 mm apart under rclpy; anchored at the prior itself the estimate jumped
        those 95 mm and the robot fell. What the plan says is the step: with the old
        support's prior (p_o, psi_o) and estimated anchor (a, psi_a), the new sole is
            psi_n' = psi_a + (psi_n - psi_o),   p_n' = a + R(psi_a - psi_o) (p_n - p_o),
        the planned step carried from where the odometry has the old support (the frames'
        offset cancels; their yaw difference is the rotation). Without the old support's
        prior, the prior itself."""
        x, y, yaw = self._priors[side]
        ground = self.config.ground_height
        old = self._priors.get(self._anchor.side) if self._anchor is not None else None
        if old is None:
            return _Anchor(side, np.array([x, y, ground]), yaw)
        turn = self._anchor.yaw - old[2]
        c, s = math.cos(turn), math.sin(turn)
        dx, dy = x - old[0], y - old[1]
        a = self._anchor.position
        return _Anchor(side, np.array([a[0] + c * dx - s * dy, a[1] + s * dx + c * dy,
                                       ground]), yaw + turn)

    def _predictable(self, dt: float) -> bool:
        """Whether a gap of `dt` [s] is short enough (`unseen_switch_predict_gap`) to carry
        the torso through it from the last estimate (which must be finite)."""
        last = self._last
        return (dt <= self.config.unseen_switch_predict_gap and last is not None and
                all(map(math.isfinite, (*last.torso_position.tolist(),
                                        *last.torso_linear_velocity.tolist()))))

    def _predicted_anchor(self, side: Side, tilt, soles, gyro, dt: float) -> '_Anchor':
        """The new support sole `side` after a short gap of samples (its landing unseen),
        from the torso carried through the gap.

        Neither sole can carry the odometry across such a switch: the old support lifted
        during the gap (through it the estimate lands where that foot is now, up to a step
        behind), and the new one was never seen on the ground. The torso's last estimate
        (p, v) is predicted over the gap at constant velocity, p' = p + v dt (the torso
        filter's own model), and the new sole placed by the kinematics from there:
        s = p' + R s_torso, R the tilt with the yaw through the old sole. Its error is the
        prediction's, about a dt^2 / 2 with the sway's a ~ omega^2 y ~ 1.2 m/s^2 (13 mm at
        0.15 s), where the planner's step (`_prior_anchor`) is off by however far the foot
        landed from its plan (50 mm after many stalls of every node, benchmarks/jitter.py:
        the walks that fell with it walked with this). For longer gaps the prediction's
        error grows as dt^2 and the prior is used."""
        last = self._last
        rotation = self._rotation(tilt, soles[self._anchor.side], gyro, dt)
        torso = last.torso_position + last.torso_linear_velocity * dt
        return self._flat_anchor(side, torso, rotation, soles[side])

    def _make_filters(self) -> None:
        cfg = self.config
        variance = cfg.com_measurement_std ** 2
        self._com_filter = LipComFilter(cfg.com_acceleration_density, variance)
        self._torso_filter = ConstantVelocityFilter(cfg.torso_acceleration_density, variance)

    def update(self, sample: EstimatorInput, time: float) -> EstimatorOutput:
        """Fuse one sample. Never raises: unusable input repeats the last estimate, invalid.

        Args:
            sample: the sensors.
            time: sample time [s].

        Returns:
            The estimate.
        """
        try:
            return self._update(sample, time)
        except Exception as error:  # noqa: BLE001 - an estimator tick must never raise
            return self._invalid(time, f'{type(error).__name__}: {error}')

    # ---------------------------------------------------------------- internals
    def _invalid(self, time, message: str, config_error: bool = False) -> EstimatorOutput:
        last = self._last
        if last is None:
            nan = np.full(3, np.nan)
            return EstimatorOutput(time, nan, nan.copy(), nan.copy(), np.array([0, 0, 0, 1.0]),
                                   nan.copy(), nan.copy(), None, None, valid=False,
                                   message=message, config_error=config_error)
        return EstimatorOutput(time, last.com_position, last.com_velocity, last.torso_position,
                               last.torso_orientation, last.torso_linear_velocity,
                               last.torso_angular_velocity, last.support, last.phase,
                               last.left_load, last.right_load, False, message, config_error)

    def _check_convention(self, accel, gyro, support, sole_in_torso, angle=None,
                          dt: float = 0.0) -> tuple[str, bool]:
        """Find (`auto`) or check the accelerometer's sign while the robot stands still on both
        feet: gravity must lie along the legs' kinematic vertical (a mismatch is latched once
        it lasts `gyro_still_time`: `dt` is this sample's step [s]). `accel`: as measured
        (before the sign). ('', False) when fine, else (why, whether a parameter is to
        blame: the latched mismatch).

        A known sign is checked only while the feet carry the robot (not lifted: at least
        `min_total_load`) and, with the IMU's `angle`, the torso is upright (within
        `max_tilt`): a fallen robot lying still with its feet touching the ground (0.4 kg
        each, simulated) has gravity across its legs, no evidence against the sign (it
        latched an error until a restart)."""
        cfg = self.config
        norm = float(np.linalg.norm(accel))
        still = (support.left_contact and support.right_contact
                 and abs(norm - cfg.gravity) <= cfg.max_gravity_deviation
                 and float(np.abs(gyro).max()) < STILL_RATE)
        if self._convention_error:
            return self._convention_error, True
        if not still:
            self._mismatch_time = 0.0
            if self._accel_sign is None:
                return ('accelerometer convention not known yet (estimator.accelerometer auto): '
                        'waiting for the robot to stand still and upright on both feet'), False
            return '', False
        if self._accel_sign is not None and (
                support.support is None
                or angle is not None and float(np.abs(angle).max()) > cfg.max_tilt):
            return '', False  # lying, not standing: nothing to check (docstring)
        vertical = sole_in_torso[0:3, 2]  # the support sole's z axis in the torso frame
        cosine = float(accel @ vertical) / norm
        tolerance = math.cos(cfg.gravity_angle_tolerance)
        if self._accel_sign is None:
            if abs(cosine) < tolerance:
                angle = math.degrees(math.acos(min(1.0, abs(cosine))))
                return (f'accelerometer convention not found (estimator.accelerometer auto): '
                        f"gravity is {angle:.0f} deg off the legs' vertical either way (is the "
                        'robot standing flat on both feet?)'), False
            self._accel_sign = 1.0 if cosine > 0.0 else -1.0
            return '', False
        if self._accel_sign * cosine < tolerance:
            angle = math.degrees(math.acos(max(-1.0, min(1.0, self._accel_sign * cosine))))
            name = 'sim' if self._accel_sign > 0 else 'lola'
            other = 'lola' if self._accel_sign > 0 else 'sim'
            flipped = angle > 180.0 - math.degrees(cfg.gravity_angle_tolerance)
            hint = (f'set estimator.accelerometer to {other} (or auto)' if flipped
                    else 'is the accelerometer read in another frame?')
            # (the first mismatching sample counts: a robot standing so from the start)
            self._mismatch_time += dt if self._mismatch_time > 0.0 else 1e-9
            if self._mismatch_time < cfg.gyro_still_time:
                return (f"gravity {angle:.0f} deg off the legs' kinematic vertical, the robot "
                        f'still on both feet for {self._mismatch_time:.2f} s (a convention '
                        f'mismatch of estimator.accelerometer {name!r} once it lasts '
                        f'gyro_still_time {cfg.gyro_still_time} s: {hint})'), False
            self._convention_error = (
                f'accelerometer convention mismatch: estimator.accelerometer is {name!r} '
                f'({"+" if self._accel_sign > 0 else "-"}g on z upright), but the measured '
                f"gravity was {angle:.0f} deg off the legs' kinematic vertical while the robot "
                f'stood still on both feet: {hint}; no estimate is valid until a restart')
            return self._convention_error, True
        self._mismatch_time = 0.0
        return '', False

    def _implausible(self, roll: float, pitch: float, com: np.ndarray, accel, dt: float) -> str:
        """Why an estimate cannot be the robot's ('' when it is plausible)."""
        cfg = self.config
        alpha = 1.0 if self._gravity_filter is None or cfg.gravity_time_constant <= 0.0 else \
            dt / (cfg.gravity_time_constant + dt)
        self._gravity_filter = accel.copy() if self._gravity_filter is None else \
            self._gravity_filter + alpha * (accel - self._gravity_filter)
        if abs(roll) > cfg.max_tilt or abs(pitch) > cfg.max_tilt:
            return (f'implausible estimate: torso roll {math.degrees(roll):.0f} deg, pitch '
                    f'{math.degrees(pitch):.0f} deg (max_tilt {math.degrees(cfg.max_tilt):.0f} '
                    'deg)')
        height = float(com[2]) - cfg.ground_height
        low, high = self._com_range
        if not low <= height <= high:
            return (f'implausible estimate: CoM {height:.3f} m above the ground, outside the '
                    f"model's range [{low:.3f}, {high:.3f}] m")
        magnitude = float(np.linalg.norm(self._gravity_filter))
        if abs(magnitude - cfg.gravity) > cfg.max_gravity_deviation:
            return (f'implausible accelerometer: |a| = {magnitude:.2f} m/s^2 (low-passed), '
                    f'{cfg.gravity:.2f} expected within {cfg.max_gravity_deviation} (units? a '
                    'dead sensor?)')
        return ''

    def _update(self, sample: EstimatorInput, time: float) -> EstimatorOutput:
        cfg = self.config
        joints = finite_vector(sample.joint_positions, self._num_joints)
        accel = finite_vector(sample.accelerometer, 3)
        gyro = finite_vector(sample.gyroscope, 3)
        fsr = finite_vector(sample.fsr, 8)
        if joints is None or accel is None or gyro is None or fsr is None:
            return self._invalid(time, 'joint, IMU or FSR values missing, mis-shaped or NaN')
        if not math.isfinite(time):
            return self._invalid(time, 'time must be finite')
        angle = None
        if sample.angle is not None and cfg.use_angle:
            angle = finite_vector(sample.angle, 2)
        dt = 0.0 if self._time is None else time - self._time
        if self._time is not None and -cfg.max_time_gap <= dt <= 0.0:
            return self._invalid(time, f'time did not advance ({dt:.6f} s)')
        # a gap longer than max_time_gap either way restarts the filters: a clock that jumped
        # back (a restarted simulation, a looped bag) must not hold the estimate until it
        # catches up with the old time
        restart = self._time is None or abs(dt) > cfg.max_time_gap
        if dt < 0.0:
            dt = 0.0
        self._time = time

        raw_gyro = gyro
        gyro = raw_gyro - self._gyro_bias
        support = self._support.update(fsr)
        left_in_torso, right_in_torso, com_in_torso = self.kinematics.soles_and_com_in_torso(
            joints)
        soles = {Side.LEFT: left_in_torso, Side.RIGHT: right_in_torso}
        side = self._anchor.side if self._anchor is not None else (support.support or Side.LEFT)
        problem, config_error = self._check_convention(accel, gyro, support, soles[side],
                                                       angle, dt if not restart else 0.0)
        if self._accel_sign is None:
            self._calibrate_gyro(raw_gyro, support, dt if not restart else 0.0)
            return self._invalid(time, problem)
        accel = self._accel_sign * accel  # the specific force from here on
        self._update_tilt(accel, gyro, angle, dt if not restart else 0.0)
        self._calibrate_gyro(raw_gyro, support, dt if not restart else 0.0)
        roll, pitch = self._fuse_tilt(None if self._anchor is None else soles[self._anchor.side],
                                      dt, restart, gyro)
        tilt = rotation_rpy(roll, pitch, 0.0)

        if self._anchor is None:
            side = support.support or Side.LEFT
            rotation = rotation_rpy(roll, pitch, self._yaw)
            sole = soles[side]
            torso = np.array([self._initial_xy[0], self._initial_xy[1], 0.0])
            sole_world = torso + rotation @ sole[0:3, 3]
            torso[2] += cfg.ground_height - sole_world[2]
            self._anchor = self._flat_anchor(side, torso, rotation, sole)
        elif support.support is not None and support.support is not self._anchor.side:
            old_side = self._anchor.side
            # switch: the new support sole's pose from the kinematics, then fixed; the mean over
            # the double support (the sole was already down) when there is one, which averages
            # the joint noise out of the odometry's random walk
            if self._other_count > 0:
                position = self._other_sum / self._other_count
                self._anchor = _Anchor(support.support,
                                       np.array([position[0], position[1], cfg.ground_height]),
                                       self._other_yaw_ref + self._other_yaw_sum
                                       / self._other_count)
            elif dt > cfg.unseen_switch_gap and self._predictable(dt):
                # its landing unseen, a short gap: the torso carried through it
                self._anchor = self._predicted_anchor(support.support, tilt, soles, gyro, dt)
            elif support.support in self._priors and dt > cfg.unseen_switch_gap:
                # its landing unseen, a long gap: see set_support_prior
                self._anchor = self._prior_anchor(support.support)
            else:
                rotation = self._rotation(tilt, soles[self._anchor.side], gyro, dt)
                torso = self._anchor.position - rotation @ soles[self._anchor.side][0:3, 3]
                self._anchor = self._flat_anchor(support.support, torso, rotation,
                                                 soles[support.support])
            self._other_count = 0
            self._rebase_tilt_offset(soles[old_side], soles[support.support])
            self._sole_world = None

        sole = soles[self._anchor.side]
        if cfg.yaw_source == 'kinematics':
            # psi = psi_anchor - yaw(R_tilt R_sole): the sole keeps its anchored yaw
            relative = tilt @ sole[0:3, 0:3]
            self._yaw = self._anchor.yaw - math.atan2(relative[1, 0], relative[0, 0])
        elif not restart:
            self._yaw += dt * self._yaw_rate(gyro)
        rotation = rotation_rpy(roll, pitch, self._yaw)
        if cfg.pivot_on_cop:
            self._pivot_anchor(rotation @ sole[0:3, 0:3], fsr, restart)
        torso = self._anchor.position - rotation @ sole[0:3, 3]
        com = torso + rotation @ com_in_torso
        self._accumulate_other_sole(support, soles, torso, rotation)

        if restart:
            self._com_filter.reset(com)
            self._torso_filter.reset(torso)
        else:
            cop = None
            if cfg.velocity_model == 'lip':
                cop = self._centre_of_pressure(fsr, soles, torso, rotation)
            self._com_filter.update(com, dt, cop, cfg.gravity, cfg.ground_height)
            self._torso_filter.update(torso, dt)
        if support.support is None:
            phase = None
        elif support.left_contact and support.right_contact:
            phase = Phase.DOUBLE_STANCE
        else:
            phase = Phase.LEFT_STANCE if support.support is Side.LEFT else Phase.RIGHT_STANCE
        last = self._last
        feet = {side: self._flat_anchor(side, torso, rotation, soles[side]) for side in Side}
        self._last = EstimatorOutput(
            time=time, com_position=self._com_filter.position,
            com_velocity=self._com_filter.velocity, torso_position=self._torso_filter.position,
            torso_orientation=quaternion_of(rotation),
            torso_linear_velocity=self._torso_filter.velocity, torso_angular_velocity=gyro,
            support=support.support, phase=phase, left_load=support.left_load,
            right_load=support.right_load,
            left_sole=np.array([*feet[Side.LEFT].position[:2], feet[Side.LEFT].yaw]),
            right_sole=np.array([*feet[Side.RIGHT].position[:2], feet[Side.RIGHT].yaw]),
            left_contact=bool(support.left_contact), right_contact=bool(support.right_contact))
        implausible = self._implausible(roll, pitch, com, accel, dt)
        if problem or implausible:
            self._last = last  # the estimate goes on, but is not the robot's: never valid
            return self._invalid(time, problem or implausible, config_error and bool(problem))
        return self._last

    def _centre_of_pressure(self, fsr, soles, torso, rotation) -> np.ndarray | None:
        """CoP (x, y) in odom: load-weighted mean of the FSR cells' positions [m]."""
        loads = np.maximum(fsr, 0.0)
        total = float(loads.sum())  # (the methods: np.sum's and np.any's own reductions)
        if total < self.config.min_total_load:
            return None
        cop = np.zeros(2)
        for offset, side in ((0, Side.LEFT), (4, Side.RIGHT)):
            weight = loads[offset:offset + 4]
            if not (weight > 0.0).any():
                continue
            sole = soles[side]
            world_rotation = rotation @ sole[0:3, 0:3]
            origin = torso + rotation @ sole[0:3, 3]
            cells = self._cells[offset:offset + 4]
            points = origin[0:2] + cells @ world_rotation[0:2, 0:2].T
            cop += weight @ points
        return cop / total

    def _accumulate_other_sole(self, support, soles, torso, rotation) -> None:
        """Running mean of the non-support sole's pose while it is in contact (FSR)."""
        other = self._anchor.side.other()
        in_contact = support.left_contact if other is Side.LEFT else support.right_contact
        if not in_contact:
            self._other_count = 0
            return
        pose = self._flat_anchor(other, torso, rotation, soles[other])
        if self._other_count == 0:
            self._other_sum = np.zeros(3)
            self._other_yaw_ref = pose.yaw
            self._other_yaw_sum = 0.0
        self._other_sum = self._other_sum + pose.position
        # yaw averaged as offsets from the first sample (no wrap-around inside the mean)
        self._other_yaw_sum += math.remainder(pose.yaw - self._other_yaw_ref, 2.0 * math.pi)
        self._other_count += 1

    def _rotation(self, tilt, sole, gyro, dt) -> np.ndarray:
        """Current torso rotation with the yaw of the (old) anchor or the gyro."""
        if self.config.yaw_source == 'kinematics':
            relative = tilt @ sole[0:3, 0:3]
            yaw = self._anchor.yaw - math.atan2(relative[1, 0], relative[0, 0])
        else:
            yaw = self._yaw + dt * self._yaw_rate(gyro)
        return rotation_rpy(0.0, 0.0, yaw) @ tilt

    def _fuse_tilt(self, sole_in_torso: np.ndarray | None, dt: float, restart: bool,
                   gyro: np.ndarray | None = None) -> tuple[float, float]:
        """Torso roll and pitch (`tilt_fusion`) from the IMU's (`_update_tilt`: its angle, or
        the complementary filter without one) and the kinematics or the gyro.

        'kinematics': with the support sole flat on the ground, R_torso = Rz(psi_sole)
        R_sole_in_torso^T, whose roll and pitch do not depend on psi_sole (a left Rz leaves the
        last row alone): the kinematic tilt, as precise as the joint encoders. The IMU -
        kinematic difference is the support sole's own tilt (0 when flat): it is low-passed
        with time constant tau (alpha = dt / (tau + dt)) and added back, so the IMU's white
        noise is filtered out. A sole rolling over its edge is seen only after ~tau (the
        offset lags), and at a support switch the offset is carried to the new sole
        (`_rebase_tilt_offset`).

        'gyro': a complementary filter of the gyro and the IMU angle, theta_k = theta^-_k +
        alpha (theta_imu - theta^-_k), theta^- the last estimate moved on by the Z-Y-X Euler
        rates of the body rates over dt (`_euler_step`). Its error
        to the true tilt obeys e_dot = w_gyro - e / tau: the IMU's white noise enters
        low-passed (variance times alpha / (2 - alpha)), a gyro bias b as b tau, and a sole
        rolling over its edge (the torso turning with it) comes through at once: the gyro
        sees the torso turn whatever the feet do. The kinematics are not used: they cannot
        tell a rolling sole from a flat one. Without the IMU's angle `_update_tilt` is
        already such a filter (of the gyro and the accelerometer): it is used as is.
        """
        tau = self.config.tilt_fusion_time_constant
        measured = np.array([self._roll, self._pitch])
        if self.config.tilt_fusion == 'gyro':
            if restart or self._fused_tilt is None or tau <= 0.0 or gyro is None \
                    or not self._angle_given:
                self._fused_tilt = measured
                return self._roll, self._pitch
            predicted = np.array(_euler_step(*self._fused_tilt, gyro, dt))
            self._fused_tilt = predicted + dt / (tau + dt) * (measured - predicted)
            return float(self._fused_tilt[0]), float(self._fused_tilt[1])
        if sole_in_torso is None or tau <= 0.0:
            return self._roll, self._pitch
        kinematic = rpy_of(sole_in_torso[0:3, 0:3].T)
        offset = np.array([self._roll - kinematic[0], self._pitch - kinematic[1]])
        if restart or self._tilt_offset is None:
            self._tilt_offset = offset
        else:
            self._tilt_offset = self._tilt_offset + dt / (tau + dt) * (offset - self._tilt_offset)
        return kinematic[0] + self._tilt_offset[0], kinematic[1] + self._tilt_offset[1]

    def _rebase_tilt_offset(self, old_sole_in_torso: np.ndarray,
                            new_sole_in_torso: np.ndarray) -> None:
        """At a support switch ('kinematics' fusion): the fused tilt kin_old + o stays what it
        was, o' = o + kin_old - kin_new, kin_* the kinematic tilt through either sole now.

        The kinematic tilt comes from the new sole from the next sample on, while the offset o
        still holds the old sole's roll over its edge (a push: the old sole rolled, the new one
        lands flat or on its heel): kin_new + o stepped the tilt, and the estimated CoM moved
        16 mm in one sample (-0.75 m/s). Rebased, the tilt is continuous and the offset then
        relaxes to the new sole's IMU - kinematic difference with its time constant."""
        if self.config.tilt_fusion != 'kinematics' or self._tilt_offset is None or \
                not self.config.rebase_tilt_offset:
            return
        old = rpy_of(old_sole_in_torso[0:3, 0:3].T)
        new = rpy_of(new_sole_in_torso[0:3, 0:3].T)
        self._tilt_offset = self._tilt_offset + np.array([old[0] - new[0], old[1] - new[1]])

    def _pivot_anchor(self, sole_world: np.ndarray, fsr: np.ndarray, restart: bool) -> None:
        """Turn the support sole about its centre of pressure (`pivot_on_cop`).

        The anchor a is the support sole's centre, taken as fixed. A sole that turns while it
        carries the robot (rolling over its toe or outer edge, spinning on its toe: a push)
        turns about the points it stands on, not about its centre: the point of the sole at
        its centre of pressure q (sole frame, from that sole's FSR cells, on the sole plane
        z = 0) stays where it is, a + W_(k-1) q = a' + W_k q, W the sole's rotation in odom
        (R_torso R_sole_in_torso), so
            a' = a + (W_(k-1) - W_k) q.
        A sole spinning 0.22 rad on its toe 80 mm ahead of its centre moved that centre 18 mm
        sideways, which a fixed anchor put into the CoM estimate. Flat and still, W_k =
        W_(k-1) up to the sensors' noise, and while q holds the sum telescopes, a_k = a_0 +
        (W_0 - W_k) q: the noise (IMU and joints, ~1 mrad times |q| <= 0.1 m) stays ~0.1 mm
        instead of adding up (only q's changes, times it, do). A sole without load
        (< contact_load) has no centre of pressure: the anchor is held. The anchor may leave
        the ground plane (a sole on its toe); the next support sole is anchored on it again
        (`_flat_anchor`)."""
        previous, self._sole_world = self._sole_world, sole_world
        if previous is None or restart:
            return
        offset = 0 if self._anchor.side is Side.LEFT else 4
        loads = np.maximum(fsr[offset:offset + 4], 0.0)
        total = float(loads.sum())
        if total < self.config.contact_load:
            return
        cop = loads @ self._cells[offset:offset + 4] / total
        point = np.array([cop[0], cop[1], 0.0])
        self._anchor = _Anchor(self._anchor.side,
                               self._anchor.position + (previous - sole_world) @ point,
                               self._anchor.yaw)

    def _flat_anchor(self, side: Side, torso: np.ndarray, rotation: np.ndarray,
                     sole_in_torso: np.ndarray) -> _Anchor:
        """Sole pose in odom from the torso pose, flattened onto the ground plane."""
        position = torso + rotation @ sole_in_torso[0:3, 3]
        world = rotation @ sole_in_torso[0:3, 0:3]
        yaw = math.atan2(world[1, 0], world[0, 0])
        return _Anchor(side, np.array([position[0], position[1], self.config.ground_height]),
                       yaw)

    def _calibrate_gyro(self, raw_gyro: np.ndarray, support, dt: float) -> None:
        """Bias estimate while standing still (module docstring): b += a (w - b)."""
        cfg = self.config
        standing = support.left_contact and support.right_contact
        self._still_time = self._still_time + dt if standing else 0.0
        if cfg.gyro_bias_time_constant <= 0.0 or dt <= 0.0 \
                or self._still_time < cfg.gyro_still_time:
            return
        # per axis: a standing robot still sways in pitch and roll on its ankles, which
        # must not stop the yaw axis (that cannot turn on two feet without slipping)
        residual = raw_gyro - self._gyro_bias
        quiet = np.abs(residual) < cfg.gyro_still_rate
        alpha = dt / (cfg.gyro_bias_time_constant + dt)
        self._gyro_bias = self._gyro_bias + alpha * np.where(quiet, residual, 0.0)

    def _yaw_rate(self, gyro: np.ndarray) -> float:
        """Z-Y-X Euler yaw rate from body rates: psi_dot = (sin(phi) w_y + cos(phi) w_z)
        / cos(theta) [rad/s]."""
        return (math.sin(self._roll) * gyro[1] + math.cos(self._roll) * gyro[2]) / max(
            math.cos(self._pitch), 1e-3)

    def _update_tilt(self, accel, gyro, angle, dt) -> None:
        """Roll and pitch: the IMU angle, else gyro integration blended with the accel tilt.

        The gyro by the Z-Y-X Euler rates of the body rates (`_euler_step`). Accelerometer tilt
        (at rest the specific force is R^T (0, 0, g)): phi = atan2(a_y, a_z),
        theta = atan2(-a_x, sqrt(a_y^2 + a_z^2)).
        """
        self._angle_given = angle is not None
        if angle is not None:
            self._roll, self._pitch = float(angle[0]), float(angle[1])
            return
        norm = float(np.linalg.norm(accel))
        accel_ok = abs(norm - GRAVITY) <= self.config.max_accel_deviation
        roll_acc = math.atan2(accel[1], accel[2])
        pitch_acc = math.atan2(-accel[0], math.hypot(accel[1], accel[2]))
        if dt <= 0.0:
            if accel_ok:
                self._roll, self._pitch = roll_acc, pitch_acc
            return
        roll, pitch = _euler_step(self._roll, self._pitch, gyro, dt)
        if accel_ok:
            blend = min(1.0, self.config.tilt_gain * dt)
            roll += blend * (roll_acc - roll)
            pitch += blend * (pitch_acc - pitch)
        self._roll, self._pitch = roll, pitch
