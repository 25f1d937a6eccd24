"""`state_estimator` node: CoM and torso state in `odom` from the robot's own sensors.

Wraps :class:`ismpc_core.estimation.StateEstimator` (kinematic odometry anchored at the FSR
support foot, Kalman-filtered velocities). Inputs, and only these (docs/interface.md section 3):
`joint_states` (sensor_msgs/JointState, joints matched by name), `imu` (sensor_msgs/Imu: specific
force, angular rate, and roll and pitch of the orientation unless its covariance says it is
absent), `sensors/fsr` (nao_lola_sensor_msgs/FSR, which has no header) and, for an `imu` without
orientation (the real driver's: nao_lola_client sets `orientation_covariance[0]` = -1),
`sensors/angle` (nao_lola_sensor_msgs/Angle: LoLA's own torso roll and pitch; no header: used
while no older than `input_timeout`; subscribed at the first `imu` without orientation, so a
simulated `imu` with one costs nothing more; without either, the estimator's complementary
filter of gyro and accelerometer, about 10 mm less exact on the CoM standing). Each `joint_states`
sample runs one update with the latest IMU and FSR samples, stamped with the joint state's time,
and publishes `walk/com_state` (ismpc/CoMState; acceleration 0: not estimated), `odom`
(nav_msgs/Odometry: torso pose in `odom`, twist in `base_link`) and the TF `odom -> base_link` on
`/tf` (tf2_msgs/TFMessage).

Bad input (a NaN or missing joint, a malformed or non-finite IMU or FSR message, an IMU sample
older than `input_timeout`, a time that does not advance, a joint state stamped more than
`future_stamp_tolerance` after the node clock, an IMU frozen for `frozen_imu_samples`) is
reported (throttled warning) and the estimate is held: nothing is published for that sample,
so consumers see the estimate go stale rather than a wrong one. No exception leaves a callback.

Errors a user must act on are logged as errors (throttled), not warnings, and say what to do:

- the driver: no `joint_states` or no `imu` within `driver_timeout` of the start (on the node's
  clock): nao_lola_client publishes both only from release 1.2.0 (older ones only
  `sensors/*`, and Humble's and Iron's packages have other type names), so the error names
  nao_lola >= 1.2.0 and the missing topics, again every `driver_timeout` until they come
  (`missing_driver_topics`);
- a clock offset: a joint state stamped more than `future_stamp_tolerance` after the node
  clock comes from a clock that is ahead of this computer's (the robot's, off-board without
  time synchronisation): the error says to synchronise the clocks. On sim time a stamp up to
  `STALE_CLOCK_LIMIT_NS` (1 s) ahead is this node's clock lagging after a stall of its
  process, not an offset: the sample is used;
- the accelerometer convention (`estimator.accelerometer`) disagreeing with the legs'
  kinematics while the robot stands still (`ismpc_core.estimation`'s module docstring).
Implausible estimates (roll, pitch, CoM height, gravity) are held like bad input.

`use_ground_truth` (debugging only, never by default) republishes the simulator's
`sim/ground_truth/com` and `sim/ground_truth/odom` instead: controllers must not need them.

Parameters: the node's own (`StateEstimatorParameters`) and the estimator's as `estimator.<field>`
of `EstimatorConfig` (read-only).
"""

from dataclasses import dataclass
import math

import numpy as np

from ismpc_core.estimation import (
    EstimatorConfig,
    EstimatorInput,
    StateEstimator,
    rotation_of_quaternion,
    rpy_of,
)
from ismpc_core.types import Side
from ismpc_ros.nodes import QOS_DEPTH, clock_lags
from ismpc_ros.params.declaration import (
    declare_config_parameters,
    declare_parameters,
    parameter,
    watch_parameters,
)
from ismpc_ros.wire import conversions, fast_cdr, msgs
from ismpc_ros.wire.conversions import (
    header_ns,
    point_msg,
    quaternion_msg,
    stamp_ns,
    vector3_msg,
    xyz_floats,
    xyzw_floats,
)

NODE_NAME = 'state_estimator'
ESTIMATOR_PREFIX = 'estimator.'
TF_TOPIC = '/tf'
_NS = 1_000_000_000
FSR_FIELDS = ('l_foot_front_left', 'l_foot_front_right', 'l_foot_back_left',
              'l_foot_back_right', 'r_foot_front_left', 'r_foot_front_right',
              'r_foot_back_left', 'r_foot_back_right')  # nao_lola_sensor_msgs/FSR order


class InputError(ValueError):
    """A sensor message cannot be used (says which and why)."""


class ClockOffsetError(InputError):
    """A message stamped ahead of the node clock: the clocks disagree (logged as an error)."""


# the first nao_lola_client release that publishes joint_states and imu
DRIVER_RELEASE = 'nao_lola >= 1.2.0'


@dataclass(frozen=True)
class StateEstimatorParameters:
    """The node's own parameters (the estimator's are `estimator.*`)."""

    use_ground_truth: bool = parameter(
        False, 'DEBUGGING ONLY: republish sim/ground_truth/{com,odom} as the estimate',
        read_only=True)
    frame_id: str = parameter('odom', 'fixed frame of the estimate', read_only=True)
    base_frame_id: str = parameter('base_link', 'torso frame (TF child of odom)',
                                   read_only=True)
    publish_tf: bool = parameter(True, 'publish the TF odom -> base_link on /tf')
    input_timeout: float = parameter(
        0.05, 'an imu or sensors/fsr sample older than this, relative to the joint state, is '
        'stale: hold [s]', minimum=0.001, maximum=10.0)
    future_stamp_tolerance: float = parameter(
        0.1, 'a joint state stamped later than the node clock by more than this is from '
        'another clock: hold, do not estimate from it [s]', minimum=0.0, maximum=10.0)
    frozen_imu_samples: int = parameter(
        10, 'this many consecutive imu samples with bit-identical specific force and angular '
        'rate mean a frozen sensor (a real one is never that still): hold; 0 = never',
        minimum=0, maximum=100000)
    urdf: str = parameter('', 'robot URDF for the kinematics (empty: the NAO model of '
                          'ismpc_sim_bridge.model)', read_only=True)
    driver_timeout: float = parameter(
        3.0, 'no joint_states or imu this long after the start (node clock) is an error naming '
        'the driver release that publishes them (nao_lola >= 1.2.0), repeated every as long; '
        '0: no check [s]', minimum=0.0, maximum=600.0, read_only=True)


def _default_kinematics(urdf: str):
    from ismpc_core.wholebody import RobotModel
    if not urdf:
        from ismpc_sim_bridge import model
        urdf = model.urdf_path()
    return RobotModel.from_urdf(urdf)


# --- pure conversions: messages -> estimator inputs -------------------------------------------
def _finite_vector(values, size: int, what: str) -> np.ndarray:
    try:
        array = np.asarray(values, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise InputError(f'{what}: {exc}') from exc
    if array.shape != (size,):
        raise InputError(f'{what}: expected {size} values, got {array.shape[0]}')
    if not np.isfinite(array).all():
        raise InputError(f'{what} is not finite: {array.tolist()}')
    return array


class JointOrder:
    """Maps a JointState's names to the estimator's joint order (cached per name list)."""

    def __init__(self, joint_names):
        self.joint_names = tuple(joint_names)
        self._cache: tuple[tuple[str, ...], np.ndarray] | None = None

    def positions(self, msg) -> np.ndarray:
        """Joint positions in the estimator's order [rad].

        Raises:
            InputError: names and positions differ in length, a joint is missing, or a
                position is not finite.
        """
        names = tuple(msg.name)
        position = np.asarray(msg.position, dtype=float).reshape(-1)
        if position.shape[0] != len(names):
            raise InputError(f'joint_states: {len(names)} names but {position.shape[0]} '
                             'positions')
        if self._cache is None or self._cache[0] != names:
            where = {name: i for i, name in enumerate(names)}
            missing = [n for n in self.joint_names if n not in where]
            if missing:
                raise InputError(f'joint_states lacks {missing}')
            self._cache = (names, np.array([where[n] for n in self.joint_names]))
        joints = position[self._cache[1]]
        if not np.isfinite(joints).all():
            bad = [n for n, v in zip(self.joint_names, joints) if not math.isfinite(v)]
            raise InputError(f'joint_states: {bad} not finite')
        return joints


def imu_sample(msg) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(specific force [m/s^2], angular rate [rad/s], (roll, pitch) [rad] or None) of an Imu.

    The orientation counts as absent when `orientation_covariance[0]` is -1 (REP-145); its
    yaw is never used (an IMU without magnetometer does not observe it).

    Raises:
        InputError: a used field is not finite, or the orientation is not a unit quaternion.
    """
    accel = _finite_vector([msg.linear_acceleration.x, msg.linear_acceleration.y,
                            msg.linear_acceleration.z], 3, 'imu linear_acceleration')
    gyro = _finite_vector([msg.angular_velocity.x, msg.angular_velocity.y,
                           msg.angular_velocity.z], 3, 'imu angular_velocity')
    if float(msg.orientation_covariance[0]) == -1.0:
        return accel, gyro, None
    q = _finite_vector([msg.orientation.x, msg.orientation.y, msg.orientation.z,
                        msg.orientation.w], 4, 'imu orientation')
    norm = math.sqrt(q.dot(q))  # (= np.linalg.norm(q) for a real vector)
    if abs(norm - 1.0) > 1e-3:
        raise InputError(f'imu orientation is not a unit quaternion (norm {norm:.4f})')
    roll, pitch, _ = rpy_of(rotation_of_quaternion(q / norm))
    return accel, gyro, np.array([roll, pitch])


def fsr_sample(msg) -> np.ndarray:
    """The 8 FSR loads [kg] of a nao_lola_sensor_msgs/FSR, in the estimator's order.

    Raises:
        InputError: a field is missing or not finite.
    """
    try:
        values = [getattr(msg, name) for name in FSR_FIELDS]
    except AttributeError as exc:
        raise InputError(f'sensors/fsr: {exc}') from exc
    return _finite_vector(values, 8, 'sensors/fsr')


# --- pure conversions: estimate -> messages ----------------------------------------------------
# (built with msgs.constructor, positional in .msg order, once per joint state)
def odometry_from_estimate(t_ns: int, frame_id: str, child_frame_id: str, estimate):
    """nav_msgs/Odometry of an EstimatorOutput: pose in odom, twist in the torso frame."""
    new = msgs.constructor
    rotation = rotation_of_quaternion(estimate.torso_orientation)
    pose = new('geometry_msgs/msg/Pose')(point_msg(estimate.torso_position),
                                         quaternion_msg(estimate.torso_orientation))
    twist = new('geometry_msgs/msg/Twist')(
        vector3_msg(rotation.T @ np.asarray(estimate.torso_linear_velocity)),
        vector3_msg(estimate.torso_angular_velocity))  # gyro: torso axes
    return new('nav_msgs/msg/Odometry')(
        header_ns(t_ns, frame_id), str(child_frame_id),
        new('geometry_msgs/msg/PoseWithCovariance')(pose, np.zeros(36)),
        new('geometry_msgs/msg/TwistWithCovariance')(twist, np.zeros(36)))


def transform_from_odometry(odometry):
    """tf2_msgs/TFMessage holding the transform header.frame_id -> child_frame_id of an Odometry.
    """
    new = msgs.constructor
    position = odometry.pose.pose.position
    translation = new('geometry_msgs/msg/Vector3')(float(position.x), float(position.y),
                                                   float(position.z))
    transform = new('geometry_msgs/msg/TransformStamped')(
        odometry.header, str(odometry.child_frame_id),
        new('geometry_msgs/msg/Transform')(translation, odometry.pose.pose.orientation))
    return new('tf2_msgs/msg/TFMessage')([transform])


# --- the same estimate messages as CDR bytes, packed from the values ---------------------------
# Three messages per joint state (83 Hz), built as message objects and then serialised: 62 us CPU a
# joint state in the closed loop, 37 us packed as below. These give the bytes of `msgs.serialize`
# of `conversions.com_state_msg`, `odometry_from_estimate` and `transform_from_odometry` of it
# (tested against them), each packed in one `struct` call from the values with the Struct the
# fast_cdr writer would use (`fast_cdr.Codecs.packer`), so the bytes are rosbags'. For the rosbags
# backend; under rclpy's classes the node publishes the message objects.
def estimate_cdr(t_ns: int, frame_id: str, child_frame_id: str, estimate
                 ) -> tuple[bytes, bytes]:
    """The CDR of (`odometry_from_estimate(t_ns, frame_id, child_frame_id, estimate)`, the
    `transform_from_odometry` of that odometry): the TF's translation and rotation are the
    odometry's pose, its header and child frame the odometry's."""
    rotation = rotation_of_quaternion(estimate.torso_orientation)
    odometry = conversions.odometry_cdr(
        t_ns, frame_id, child_frame_id, estimate.torso_position, estimate.torso_orientation,
        rotation.T @ np.asarray(estimate.torso_linear_velocity),
        estimate.torso_angular_velocity)  # gyro: torso axes
    sec, nanosec = divmod(int(t_ns), _NS)
    frame, child = str(frame_id).encode(), str(child_frame_id).encode()
    transform = msgs.packer('tf2_msgs/msg/TFMessage', (1, len(frame), len(child))).pack(
        fast_cdr.CDR_LE_HEADER, 1, sec, nanosec, len(frame) + 1, frame, len(child) + 1, child,
        *xyz_floats(estimate.torso_position), *xyzw_floats(estimate.torso_orientation))
    return odometry, transform


class StateEstimatorNode:
    """The estimator's logic on a node handle (rclpy's Node or the runtime's)."""

    def __init__(self, node, *, kinematics=None):
        """Declare parameters, build the estimator, create the topics.

        Args:
            node: rclpy Node or ismpc_ros.runtime Node.
            kinematics: forward kinematics (default: RobotModel of the `urdf` parameter).

        Raises:
            ParameterError: a parameter is out of range or inconsistent.
        """
        self.node = node
        self.params = declare_parameters(node, StateEstimatorParameters)
        self.config = declare_config_parameters(node, EstimatorConfig, ESTIMATOR_PREFIX)
        watch_parameters(node, StateEstimatorParameters, lambda: self.params, self._apply)
        self._log = node.get_logger()
        self._clock = node.get_clock()
        self.last_output = None
        self.held = 0  # joint states that gave no estimate (reported, estimate held)
        self.bad_inputs = 0  # imu / sensors/fsr messages that could not be used (reported)
        self._imu = None  # (stamp [ns], accel, gyro, angle)
        self._imu_repeats = 0  # consecutive imu samples identical to the one before
        self._fsr = None  # (received [ns, node clock], loads)
        self._angle = None  # (received [ns, node clock], (roll, pitch)) of sensors/angle
        self._angle_subscription = None  # made at the first imu without orientation
        self._angle_wait_ns = 0  # [ns, node clock] until when to wait for its first message
        self._packed = msgs.packs_cdr()  # publish the estimate's CDR bytes (see _publish)
        self._heard = set()  # the driver topics that have delivered a message
        self.missing_driver_topics: list[str] = []  # as the last driver check found them
        self._driver_timer = None

        p = self.params
        self._pub_state = node.create_publisher(msgs.get('ismpc/msg/CoMState'),
                                                'walk/com_state', QOS_DEPTH)
        self._pub_odom = node.create_publisher(msgs.get('nav_msgs/msg/Odometry'), 'odom',
                                               QOS_DEPTH)
        self._pub_tf = node.create_publisher(msgs.get('tf2_msgs/msg/TFMessage'), TF_TOPIC,
                                             QOS_DEPTH)
        self._pub_feet = node.create_publisher(msgs.get('ismpc/msg/FootstepPlan'), 'walk/feet',
                                               QOS_DEPTH)
        self._since = {side: (0.0, math.inf) for side in Side}  # (touchdown, liftoff) [s]
        if p.use_ground_truth:
            self.estimator = None
            self._log.warning('use_ground_truth: republishing the simulator ground truth '
                              'as the estimate (debugging only)')
            node.create_subscription(msgs.get('ismpc/msg/CoMState'), 'sim/ground_truth/com',
                                     self._on_true_com, QOS_DEPTH)
            node.create_subscription(msgs.get('nav_msgs/msg/Odometry'), 'sim/ground_truth/odom',
                                     self._on_true_odom, QOS_DEPTH)
            return
        if kinematics is None:
            kinematics = _default_kinematics(p.urdf)
        self.estimator = StateEstimator(kinematics, self.config)
        self._joints = JointOrder(kinematics.spec.joint_names if hasattr(kinematics, 'spec')
                                  else _lola_joint_names())
        node.create_subscription(msgs.get('sensor_msgs/msg/Imu'), 'imu', self._on_imu,
                                 QOS_DEPTH)
        node.create_subscription(msgs.get('nao_lola_sensor_msgs/msg/FSR'), 'sensors/fsr',
                                 self._on_fsr, QOS_DEPTH)
        node.create_subscription(msgs.get('sensor_msgs/msg/JointState'), 'joint_states',
                                 self._on_joint_states, QOS_DEPTH)
        node.create_subscription(msgs.get('ismpc/msg/FootstepPlan'), 'walk/footsteps',
                                 self._on_footsteps, QOS_DEPTH)
        if p.driver_timeout > 0.0:
            self._driver_timer = node.create_timer(p.driver_timeout, self._check_driver)
        self._reset_service = node.create_service(msgs.service('std_srvs/srv/Trigger'),
                                                  '~/reset', self._on_reset)

    def _on_reset(self, request, response):
        """`~/reset` (std_srvs/Trigger): restart the filters from the next joint state, odom
        kept where the last estimate had the torso (position and heading), as the estimator
        starts. After a fall its anchors, tilt and velocity filters are whatever the fall left
        (a robot put back on its feet was estimated 9 cm and 5 cm off and drifting sideways);
        call it with the planner's and whole_body's `~/reset` once the robot stands."""
        last = self.last_output
        xy, yaw = None, None
        if last is not None:
            position = np.asarray(last.torso_position, dtype=float)
            rotation = rotation_of_quaternion(last.torso_orientation)
            heading = math.atan2(rotation[1, 0], rotation[0, 0])
            if np.all(np.isfinite(position)) and math.isfinite(heading):
                xy, yaw = (float(position[0]), float(position[1])), heading
        self.estimator.reset(xy, yaw)
        self.last_output = None
        self._since = {side: (0.0, math.inf) for side in Side}
        self._log.info('reset: the estimate restarts from the next joint state')
        response.success = True
        response.message = 'the estimate restarts from the next joint state'
        return response

    def _topic(self, name: str) -> str:
        """A relative topic as the node resolves it (its namespace)."""
        namespace = self.node.get_namespace().rstrip('/')
        return f'{namespace}/{name}'

    def _check_driver(self) -> None:
        """The driver check (module docstring): once both topics have delivered, it stops."""
        missing = [self._topic(t) for t in ('joint_states', 'imu') if t not in self._heard]
        self.missing_driver_topics = missing
        if not missing:
            self._driver_timer.cancel()
            return
        self._log.error(
            f'no {" and no ".join(missing)} from the robot driver within '
            f'{self.params.driver_timeout:g} s: nao_lola_client publishes joint_states and imu '
            f'only from {DRIVER_RELEASE} (older releases publish sensors/* alone; Humble and '
            "Iron packages have other type names): build it from source (docs/real-nao-v6.md), "
            'check that it runs (ros2 topic hz joint_states) and that its namespace is the '
            "suite's")

    def _on_footsteps(self, msg) -> None:
        """The plan's current support feet: the prior of a support switch the estimator does
        not see (`StateEstimator.set_support_prior`)."""
        try:
            now = conversions.time_from_msg(msg.header.stamp)
            seen = set()
            for step in msg.steps:
                foot = conversions.footstep_from_msg(step)
                if foot.side in seen or not foot.touchdown <= now:
                    continue
                seen.add(foot.side)
                self.estimator.set_support_prior(foot.side, *foot.position[:2], foot.yaw)
        except (AttributeError, TypeError, ValueError) as exc:
            self._report(f'bad walk/footsteps: {exc}')

    def _apply(self, params: StateEstimatorParameters) -> None:
        self.params = params

    def _report(self, text: str) -> None:
        self._log.warning(f'holding the estimate: {text}', throttle_duration_sec=1.0,
                          throttle_time_source_type=self._clock)

    # --- inputs ------------------------------------------------------------------------------
    def _on_imu(self, msg) -> None:
        self._heard.add('imu')
        try:
            accel, gyro, angle = imu_sample(msg)
            previous = self._imu
            # (np.array_equal of two 3-vectors: element-wise equality everywhere)
            same = (previous is not None and bool((previous[1] == accel).all())
                    and bool((previous[2] == gyro).all()))
            self._imu_repeats = self._imu_repeats + 1 if same else 0
            self._imu = (stamp_ns(msg.header), accel, gyro, angle)
            if angle is None and self._angle_subscription is None:
                # the real driver's imu: LoLA's angle instead (no cost where imu has one)
                self._angle_subscription = self.node.create_subscription(
                    msgs.get('nao_lola_sensor_msgs/msg/Angle'), 'sensors/angle',
                    self._on_angle, QOS_DEPTH)
                self._angle_wait_ns = self._clock.now().nanoseconds + 2 * int(round(
                    self.params.input_timeout * _NS))
        except (InputError, AttributeError, TypeError, ValueError) as exc:
            self._imu = None
            self.bad_inputs += 1
            self._report(f'bad imu: {exc}')

    def _on_fsr(self, msg) -> None:
        try:
            self._fsr = (self._clock.now().nanoseconds, fsr_sample(msg))
        except (InputError, TypeError, ValueError) as exc:
            self._fsr = None
            self.bad_inputs += 1
            self._report(f'bad sensors/fsr: {exc}')

    def _on_angle(self, msg) -> None:
        try:
            angle = _finite_vector([msg.x, msg.y], 2, 'sensors/angle')
        except (InputError, AttributeError, TypeError, ValueError) as exc:
            self._angle = None
            self.bad_inputs += 1
            self._report(f'bad sensors/angle: {exc}')
            return
        self._angle = (self._clock.now().nanoseconds, angle)

    def _inputs(self, msg) -> tuple[int, EstimatorInput]:
        t_ns = stamp_ns(msg.header)
        now_ns = self._clock.now().nanoseconds
        ahead_ns = t_ns - now_ns
        # (a node clock at 0 has not received /clock yet: nothing to compare with. On sim
        # time a stamp up to STALE_CLOCK_LIMIT_NS ahead is this node's stale clock, not an
        # offset: after a stall of this process the joint states (reliable) come before the
        # next /clock (best effort, depth 1), and the clock reads the time the stall began;
        # each such sample was dropped, the estimate held and the planner predicted on)
        if now_ns > 0 and ahead_ns > round(self.params.future_stamp_tolerance * _NS) and \
                not clock_lags(self._clock, ahead_ns):
            # estimating from it would move the estimator's time ahead and hold every later
            # sample until the clock caught up
            raise ClockOffsetError(
                f"joint_states stamped {ahead_ns * 1e-9:.3f} s after this node's clock (> "
                f"future_stamp_tolerance {self.params.future_stamp_tolerance} s): the driver's "
                "clock is ahead of this computer's. Synchronise them (time sync: chrony or NTP "
                'between the robot and this computer) or run the suite on the robot; every '
                'sample is dropped until then')
        joints = self._joints.positions(msg)
        timeout_ns = int(round(self.params.input_timeout * _NS))
        if self._imu is None:
            raise InputError('no usable imu sample')
        frozen = self.params.frozen_imu_samples
        if frozen and self._imu_repeats + 1 >= frozen:
            raise InputError(f'imu frozen: {self._imu_repeats + 1} identical samples in a row '
                             f'(frozen_imu_samples {frozen})')
        if abs(t_ns - self._imu[0]) > timeout_ns:
            raise InputError(f'imu is {(t_ns - self._imu[0]) * 1e-9:.3f} s off the joint state')
        if self._fsr is None:
            raise InputError('no usable sensors/fsr sample')
        fsr_age = self._clock.now().nanoseconds - self._fsr[0]
        if fsr_age > timeout_ns:
            raise InputError(f'sensors/fsr is stale ({fsr_age * 1e-9:.3f} s old)')
        _, accel, gyro, angle = self._imu
        if angle is None:  # the imu has none (the real driver's): LoLA's angle
            now_ns = self._clock.now().nanoseconds
            if self._angle is not None and now_ns - self._angle[0] <= timeout_ns:
                angle = self._angle[1]
            elif self._angle is None and now_ns < self._angle_wait_ns:
                # its first message is on its way: an estimate anchored on the filter's
                # tilt meanwhile would keep that tilt's error in the odometry
                raise InputError('the imu has no orientation: waiting for sensors/angle')
        return t_ns, EstimatorInput(joints, accel, gyro, self._fsr[1], angle)

    def _error(self, text: str) -> None:
        self._log.error(f'holding the estimate: {text}', throttle_duration_sec=2.0,
                        throttle_time_source_type=self._clock)

    def _on_joint_states(self, msg) -> None:
        self._heard.add('joint_states')
        try:
            t_ns, sample = self._inputs(msg)
        except ClockOffsetError as exc:
            self.held += 1
            self._error(str(exc))
            return
        except (InputError, AttributeError, TypeError, ValueError) as exc:
            self.held += 1
            self._report(str(exc))
            return
        estimate = self.estimator.update(sample, t_ns * 1e-9)  # never raises
        if not estimate.valid:
            self.held += 1
            (self._error if estimate.config_error else self._report)(estimate.message)
            return
        self.last_output = estimate
        self._publish(t_ns, estimate)
        self._publish_feet(t_ns * 1e-9, estimate)

    def _publish_feet(self, t: float, estimate) -> None:
        """walk/feet: where the feet are and which carry load, with the time of each foot's
        last touchdown (load came) or liftoff (load went), detected here from the FSR, not
        from any schedule."""
        if estimate.phase is None or estimate.left_sole is None:
            return  # lifted: no foot on the ground, nothing to anchor on
        for side, contact in ((Side.LEFT, estimate.left_contact),
                              (Side.RIGHT, estimate.right_contact)):
            touchdown, liftoff = self._since[side]
            if contact and liftoff <= t:
                self._since[side] = (t, math.inf)  # a touchdown
            elif not contact and not liftoff <= t:
                self._since[side] = (0.0, t)  # a liftoff
        if self._pub_feet.get_subscription_count() == 0:
            # nothing listens by default (the planner subscribes only with anchor_distance >
            # 0): the message is 30-70 us of building and DDS a cycle on the robot's CPU; the
            # touchdowns and liftoffs above are tracked all the same
            return
        soles = {Side.LEFT: estimate.left_sole, Side.RIGHT: estimate.right_sole}
        self._pub_feet.publish(conversions.feet_msg(t, self.params.frame_id, int(estimate.phase),
                                                    soles, self._since))

    # --- outputs -----------------------------------------------------------------------------
    def _publish(self, t_ns: int, estimate) -> None:
        """Publish walk/com_state, odom and (`publish_tf`) /tf of an estimate: their CDR bytes
        where the messages are the runtime's (`msgs.packs_cdr`: publishers take them as
        rclpy's `publish` does), the message objects on rclpy's own classes."""
        p = self.params
        if self._packed:
            com_state = conversions.com_state_cdr(
                t_ns * 1e-9, p.frame_id, estimate.com_position, estimate.com_velocity)
            odometry, transform = estimate_cdr(t_ns, p.frame_id, p.base_frame_id, estimate)
            self._pub_state.publish(com_state)
            self._pub_odom.publish(odometry)
            if p.publish_tf:
                self._pub_tf.publish(transform)
            return
        self._pub_state.publish(conversions.com_state_msg(
            t_ns * 1e-9, p.frame_id, estimate.com_position, estimate.com_velocity))
        odometry = odometry_from_estimate(t_ns, p.frame_id, p.base_frame_id, estimate)
        self._pub_odom.publish(odometry)
        if p.publish_tf:
            self._pub_tf.publish(transform_from_odometry(odometry))

    def _on_true_com(self, msg) -> None:
        msg.header.frame_id = self.params.frame_id
        self._pub_state.publish(msg)

    def _on_true_odom(self, msg) -> None:
        msg.header.frame_id = self.params.frame_id
        msg.child_frame_id = self.params.base_frame_id
        self._pub_odom.publish(msg)
        if self.params.publish_tf:
            self._pub_tf.publish(transform_from_odometry(msg))


def _lola_joint_names() -> tuple[str, ...]:
    from ismpc_core.wholebody.joints import LOLA_JOINT_NAMES
    return LOLA_JOINT_NAMES


def main(args=None) -> int:
    """`ros2 run ismpc state_estimator`."""
    from ismpc_ros.ros.adapter import run_node
    return run_node(StateEstimatorNode, NODE_NAME, args)
