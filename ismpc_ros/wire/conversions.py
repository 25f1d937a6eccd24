"""Pure conversions between the suite's messages and `ismpc_core.types` (no I/O, no node).

Messages come from `wire.msgs`, so these work with rclpy's classes and the runtime's alike.
Times are float seconds in the core and builtin_interfaces/Time in messages; a time that never
comes (a footstep that does not lift off within the plan, `inf` in the core) is `TIME_NEVER`.
"""

import math

import numpy as np

from ismpc_core.errors import StateError
from ismpc_core.types import (
    MeasuredFeet,
    PlannedFootstep,
    PlannerObservation,
    PlannerOutput,
    PlannerStatus,
    Side,
    VelocityReference,
)
from ismpc_ros.wire import fast_cdr, msgs

_NS = 1_000_000_000
TIME_NEVER = (2 ** 31 - 1, _NS - 1)  # (sec, nanosec) standing for +inf


# --- time ------------------------------------------------------------------------------------
def _sec_nanosec(t: float) -> tuple[int, int]:
    if math.isnan(t):
        raise StateError('time is NaN')
    if math.isinf(t) and t > 0:
        return TIME_NEVER
    if t <= 0.0:  # -inf: the planner's "on the ground since before the plan began"
        return 0, 0
    sec, nanosec = divmod(int(round(t * _NS)), _NS)
    return TIME_NEVER if sec > TIME_NEVER[0] else (sec, nanosec)


def time_parts(t: float) -> tuple[int, int]:
    """(sec, nanosec) of `time_to_msg(t)`, for code that packs CDR itself.

    Raises:
        StateError: NaN.
    """
    return _sec_nanosec(float(t))


def time_to_msg(t: float):
    """builtin_interfaces/Time of `t` [s]; +inf -> TIME_NEVER, negative (-inf too) -> 0.

    Raises:
        StateError: NaN.
    """
    return msgs.constructor('builtin_interfaces/msg/Time')(*_sec_nanosec(float(t)))


def time_from_msg(msg) -> float:
    """Seconds of a builtin_interfaces/Time (TIME_NEVER -> +inf)."""
    if (msg.sec, msg.nanosec) == TIME_NEVER:
        return math.inf
    return msg.sec + msg.nanosec * 1e-9


def stamp_ns(header) -> int:
    """Integer nanoseconds of a std_msgs/Header's stamp (exact: no float seconds)."""
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def time_msg_ns(t_ns: int):
    """builtin_interfaces/Time of an integer time [ns] (exact: no float seconds)."""
    return msgs.constructor('builtin_interfaces/msg/Time')(*divmod(int(t_ns), 1_000_000_000))


def header_ns(t_ns: int, frame_id: str):
    """std_msgs/Header stamped at an integer time [ns] in `frame_id`."""
    return msgs.constructor('std_msgs/msg/Header')(time_msg_ns(t_ns), str(frame_id))


def set_xyz(target, values) -> None:
    """Set the x, y, z fields of a Vector3/Point-like message from 3 values."""
    target.x, target.y, target.z = (float(v) for v in values)


def set_quaternion(target, xyzw) -> None:
    """Set a geometry_msgs/Quaternion from (x, y, z, w)."""
    target.x, target.y, target.z, target.w = (float(v) for v in xyzw)


def header(t: float, frame_id: str):
    """std_msgs/Header stamped `t` [s] in `frame_id`.

    Raises:
        StateError: `t` is NaN.
    """
    return msgs.constructor('std_msgs/msg/Header')(time_to_msg(t), str(frame_id))


def _finite(values, what: str) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    if not np.isfinite(array).all():
        raise StateError(f'{what} is not finite: {array.tolist()}')
    return array


def xyz_floats(values) -> tuple[float, float, float]:
    """(x, y, z) of 2 or 3 values as Python floats (z = 0 for two), as the Vector3 and Point
    builders here take them; for code that packs CDR itself."""
    if type(values) is np.ndarray and values.dtype == np.float64 and values.ndim == 1:
        v = values.tolist()  # (what the conversion below gives, without it: the usual case)
    else:
        v = np.asarray(values, dtype=float).ravel().tolist()  # Python floats, as rosidl wants
    return v[0], v[1], v[2] if len(v) > 2 else 0.0


def xyzw_floats(values) -> tuple[float, float, float, float]:
    """(x, y, z, w) of `quaternion_msg(values)` as Python floats (exactly four values, else
    ValueError); for code that packs CDR itself."""
    if type(values) is np.ndarray and values.dtype == np.float64 and values.ndim == 1:
        x, y, z, w = values.tolist()  # (what the conversion below gives: the usual case)
    else:
        x, y, z, w = np.asarray(values, dtype=float).ravel().tolist()
    return x, y, z, w


def vector3_msg(values):
    """geometry_msgs/Vector3 of (x, y[, z])."""
    return msgs.constructor('geometry_msgs/msg/Vector3')(*xyz_floats(values))


def point_msg(values):
    """geometry_msgs/Point of (x, y[, z])."""
    return msgs.constructor('geometry_msgs/msg/Point')(*xyz_floats(values))


def quaternion_msg(xyzw):
    """geometry_msgs/Quaternion of (x, y, z, w)."""
    x, y, z, w = np.asarray(xyzw, dtype=float).ravel().tolist()
    return msgs.constructor('geometry_msgs/msg/Quaternion')(x, y, z, w)


def yaw_to_quaternion(yaw: float):
    """geometry_msgs/Quaternion of a rotation by `yaw` [rad] about z."""
    return msgs.constructor('geometry_msgs/msg/Quaternion')(
        0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0))


def quaternion_to_yaw(q) -> float:
    """Yaw [rad] of a geometry_msgs/Quaternion (rotation about z of its heading)."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def quaternion_to_roll(q) -> float:
    """Roll [rad] of a geometry_msgs/Quaternion (about x, after yaw and pitch: ZYX angles)."""
    return math.atan2(2.0 * (q.w * q.x + q.y * q.z), 1.0 - 2.0 * (q.x * q.x + q.y * q.y))


# --- inputs: messages -> core -----------------------------------------------------------------
def tilt_of_roll_pitch(roll: float, pitch: float) -> float:
    """The angle of the torso z axis from vertical [rad] for a torso rolled and pitched
    (R = Ry(pitch) Rx(roll) of any yaw: R_zz = cos(pitch) cos(roll)); NaN for a non-finite
    input."""
    try:
        roll, pitch = float(roll), float(pitch)
    except (TypeError, ValueError):
        return math.nan
    if not (math.isfinite(roll) and math.isfinite(pitch)):
        return math.nan
    return math.acos(min(1.0, max(-1.0, math.cos(roll) * math.cos(pitch))))


def velocity_reference_from_twist(msg) -> VelocityReference:
    """The walking command of a geometry_msgs/Twist (linear.x, linear.y, angular.z).

    Raises:
        StateError: one of the three used components is NaN or infinite.
    """
    values = {'linear.x': msg.linear.x, 'linear.y': msg.linear.y, 'angular.z': msg.angular.z}
    bad = [name for name, value in values.items() if not math.isfinite(value)]
    if bad:
        raise StateError(f'cmd_vel {", ".join(bad)} not finite: {values}')
    return VelocityReference(vx=float(msg.linear.x), vy=float(msg.linear.y),
                             wz=float(msg.angular.z))


def twist_from_velocity_reference(reference: VelocityReference):
    """geometry_msgs/Twist of a walking command."""
    twist = msgs.get('geometry_msgs/msg/Twist')()
    twist.linear.x = float(reference.vx)
    twist.linear.y = float(reference.vy)
    twist.angular.z = float(reference.wz)
    return twist


def com_state_arrays(msg) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(position, velocity, acceleration), each shape (3,), of an ismpc/CoMState."""
    return (np.array([msg.position.x, msg.position.y, msg.position.z]),
            np.array([msg.velocity.x, msg.velocity.y, msg.velocity.z]),
            np.array([msg.acceleration.x, msg.acceleration.y, msg.acceleration.z]))


def measured_feet_from_msg(msg) -> MeasuredFeet:
    """The planner's measured feet from the estimator's walk/feet (ismpc/FootstepPlan: one
    step per foot, on the ground when its touchdown has passed and its liftoff has not).

    Raises:
        StateError: not one finite step per foot.
    """
    stamp = time_from_msg(msg.header.stamp)
    soles, contacts, touchdowns = {}, {}, {}
    for step in msg.steps:
        foot = footstep_from_msg(step)
        soles[foot.side] = _finite(np.array([*foot.position[:2], foot.yaw]), 'walk/feet sole')
        contacts[foot.side] = bool(foot.touchdown <= stamp < foot.liftoff)
        # a foot on the ground carries the time it came down (0: not seen, e.g. since start)
        touchdowns[foot.side] = float(foot.touchdown) if contacts[foot.side] and \
            foot.touchdown > 0.0 else math.nan
    if len(soles) != 2:
        raise StateError(f'walk/feet has {len(msg.steps)} steps, not one per foot')
    return MeasuredFeet(tuple(soles[Side.LEFT].tolist()), tuple(soles[Side.RIGHT].tolist()),
                        contacts[Side.LEFT], contacts[Side.RIGHT], stamp=stamp,
                        left_touchdown=touchdowns[Side.LEFT],
                        right_touchdown=touchdowns[Side.RIGHT])


def feet_msg(t: float, frame_id: str, phase: int, soles: dict, since: dict):
    """walk/feet (ismpc/FootstepPlan) of measured feet: `phase` the measured contact phase,
    one step per foot, left first: its sole (x, y, yaw) of `soles`, and `since[side]` =
    (touchdown, liftoff) [s]: on the ground (its last touchdown, +inf); in the air (0, the
    time it lifted)."""
    steps = [footstep_msg(PlannedFootstep(side, np.array(soles[side][:2]), float(soles[side][2]),
                                          *since[side])) for side in (Side.LEFT, Side.RIGHT)]
    return msgs.constructor('ismpc/msg/FootstepPlan')(header(t, frame_id), int(phase), steps)


def observation_from_com_state(msg, *, zmp=None, feet: MeasuredFeet | None = None,
                               heading: float | None = None) -> PlannerObservation:
    """The planner's observation from a state estimate (horizontal components).

    The observation's stamp is the message's header stamp [s]: the planner predicts a late
    state forward to its tick time. `heading`: the measured torso yaw [rad], if any.

    Raises:
        StateError: the position or velocity is not finite.
    """
    position, velocity = msg.position, msg.velocity  # (the horizontal components only)
    return PlannerObservation(
        com_position=_finite(np.array([position.x, position.y]), 'walk/com_state position'),
        com_velocity=_finite(np.array([velocity.x, velocity.y]), 'walk/com_state velocity'),
        zmp=None if zmp is None else _finite(zmp, 'ZMP')[:2],
        stamp=time_from_msg(msg.header.stamp), heading=heading, feet=feet)


# --- outputs: core -> messages ----------------------------------------------------------------
def com_state_msg(t: float, frame_id: str, position, velocity, acceleration=(0.0, 0.0, 0.0)):
    """ismpc/CoMState from (x, y[, z]) arrays [m, m/s, m/s^2]."""
    new_vector = msgs.constructor('geometry_msgs/msg/Vector3')
    return msgs.constructor('ismpc/msg/CoMState')(
        header(t, frame_id), msgs.constructor('geometry_msgs/msg/Point')(*xyz_floats(position)),
        new_vector(*xyz_floats(velocity)), new_vector(*xyz_floats(acceleration)))


def com_ref_msg(output: PlannerOutput, frame_id: str):
    """walk/com_ref (ismpc/CoMState) of a planner tick, stamped at its control instant."""
    return com_state_msg(output.time, frame_id, output.com_position, output.com_velocity,
                         output.com_acceleration)


def point_stamped_msg(t: float, frame_id: str, point):
    """geometry_msgs/PointStamped of (x, y[, z])."""
    return msgs.constructor('geometry_msgs/msg/PointStamped')(
        header(t, frame_id), msgs.constructor('geometry_msgs/msg/Point')(*xyz_floats(point)))


def zmp_ref_msg(output: PlannerOutput, frame_id: str):
    """walk/zmp_ref (geometry_msgs/PointStamped, z = 0 on the ground) of a planner tick."""
    return point_stamped_msg(output.time, frame_id, output.zmp)


def footstep_msg(step: PlannedFootstep):
    """ismpc/Footstep of a planned footstep (sole on the ground, z = 0)."""
    pose = msgs.constructor('geometry_msgs/msg/Pose')(
        msgs.constructor('geometry_msgs/msg/Point')(*xyz_floats(step.position)),
        yaw_to_quaternion(float(step.yaw)))
    return msgs.constructor('ismpc/msg/Footstep')(
        int(step.side), pose, time_to_msg(float(step.touchdown)),
        time_to_msg(float(step.liftoff)))


def footstep_from_msg(msg) -> PlannedFootstep:
    """The core footstep of an ismpc/Footstep."""
    return PlannedFootstep(
        side=Side(msg.side),
        position=np.array([msg.pose.position.x, msg.pose.position.y]),
        yaw=quaternion_to_yaw(msg.pose.orientation),
        touchdown=time_from_msg(msg.touchdown),
        liftoff=time_from_msg(msg.liftoff))


def footstep_plan_msg(output: PlannerOutput, frame_id: str):
    """walk/footsteps (ismpc/FootstepPlan): phase, then support foot first, then the plan."""
    return msgs.constructor('ismpc/msg/FootstepPlan')(
        header(output.time, frame_id), int(output.phase),
        [footstep_msg(step) for step in output.footsteps])


def path_msg(t: float, frame_id: str, times, points, z: float = 0.0, stride: int = 1):
    """nav_msgs/Path of predicted (x, y) points, each pose stamped with its own time.

    Args:
        t: the path's header stamp [s].
        frame_id: frame of the points.
        times: sample times [s], shape (N,).
        points: (x, y) samples, shape (N, 2).
        z: height of every point [m].
        stride: keep every stride-th sample (the last one is always kept).
    """
    return _path(t, frame_id, times, points, z, stride)[0]


_KEPT_SAMPLES: dict[tuple[int, int], np.ndarray] = {}  # (samples, stride) -> their indexes


def _kept_samples(count: int, stride: int) -> np.ndarray:
    """Indexes of the samples a path of `count` samples keeps: every stride-th and the last
    (kept per (count, stride): a planner's paths have one length)."""
    indexes = _KEPT_SAMPLES.get((count, stride))
    if indexes is None:
        kept = list(range(0, count, stride))
        if count and kept[-1] != count - 1:
            kept.append(count - 1)
        if len(_KEPT_SAMPLES) >= 64:
            _KEPT_SAMPLES.clear()
        indexes = _KEPT_SAMPLES[(count, stride)] = np.array(kept, dtype=np.intp)
        indexes.flags.writeable = False
    return indexes


def _path(t: float, frame_id: str, times, points, z: float, stride: int, headers=None):
    """(`path_msg`, the poses' headers); `headers`: those of a path of the same times and
    number of points, shared instead of built again."""
    # One PoseStamped per sample, a hundred per tick: built with msgs.constructor (positional,
    # in .msg order), the values converted to the field types here.
    new_point = msgs.constructor('geometry_msgs/msg/Point')
    new_pose = msgs.constructor('geometry_msgs/msg/Pose')
    new_pose_stamped = msgs.constructor('geometry_msgs/msg/PoseStamped')
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    indexes = _kept_samples(points.shape[0], max(1, int(stride)))
    frame_id = str(frame_id)
    if headers is None:
        new_time = msgs.constructor('builtin_interfaces/msg/Time')
        new_header = msgs.constructor('std_msgs/msg/Header')
        stamps = np.maximum(0, np.round(np.asarray(times, dtype=float)[indexes] * _NS)
                            ).astype(np.int64)
        headers = [new_header(new_time(*divmod(stamp, _NS)), frame_id)
                   for stamp in stamps.tolist()]
    z = float(z)
    # every pose's orientation is the identity: one Quaternion for all of them
    identity = msgs.constructor('geometry_msgs/msg/Quaternion')(0.0, 0.0, 0.0, 1.0)
    poses = [new_pose_stamped(stamp, new_pose(new_point(x, y, z), identity))
             for stamp, (x, y) in zip(headers, points[indexes].tolist())]
    return msgs.constructor('nav_msgs/msg/Path')(header(t, frame_id), poses), headers


def _com_height(output: PlannerOutput) -> float:
    return float(np.asarray(output.com_position).ravel()[2]) if np.size(output.com_position) > 2 \
        else 0.0


def com_prediction_msg(output: PlannerOutput, frame_id: str, stride: int = 1):
    """walk/com_prediction (nav_msgs/Path at the CoM height) of a planner tick."""
    return path_msg(output.time, frame_id, output.prediction_times, output.com_prediction,
                    _com_height(output), stride)


def zmp_prediction_msg(output: PlannerOutput, frame_id: str, stride: int = 1):
    """walk/zmp_prediction (nav_msgs/Path on the ground) of a planner tick."""
    return path_msg(output.time, frame_id, output.prediction_times, output.zmp_prediction, 0.0,
                    stride)


def prediction_msgs(output: PlannerOutput, frame_id: str, stride: int = 1):
    """(`com_prediction_msg`, `zmp_prediction_msg`) of a planner tick, built together: the
    two paths' poses share their stamps' Header objects (and each path one identity
    orientation), so publish them as they are rather than edit them."""
    com, headers = _path(output.time, frame_id, output.prediction_times, output.com_prediction,
                         _com_height(output), stride)
    same_samples = np.shape(output.zmp_prediction) == np.shape(output.com_prediction)
    zmp, _ = _path(output.time, frame_id, output.prediction_times, output.zmp_prediction, 0.0,
                   stride, headers if same_samples else None)
    return com, zmp


def path_samples(msg) -> tuple[float, np.ndarray, np.ndarray]:
    """(header stamp [s], pose stamps (n,) [s], xy (n, 2) [m]) of a nav_msgs/Path such as
    walk/com_prediction.

    Raises:
        ValueError: fewer than two poses, a non-finite value, or stamps that do not increase.
    """
    poses = msg.poses
    if len(poses) < 2:
        raise ValueError('a path of fewer than two poses')
    times = np.array([time_from_msg(p.header.stamp) for p in poses])
    xy = np.array([(p.pose.position.x, p.pose.position.y) for p in poses], dtype=float)
    if not (np.all(np.isfinite(times)) and np.all(np.isfinite(xy))) or \
            not np.all(np.diff(times) > 0.0):
        raise ValueError('a path with non-finite values or stamps that do not increase')
    return time_from_msg(msg.header.stamp), times, xy


def _safe_float(value) -> float:
    value = float(value)
    return value if math.isfinite(value) else math.nan


def mpc_status_msg(output: PlannerOutput, frame_id: str, tick_time: float | None = None,
                   status: int | None = None):
    """walk/mpc_status (ismpc/MpcStatus) of a planner tick.

    Args:
        output: the tick's result.
        frame_id: header frame.
        tick_time: the whole tick as the node measured it [s] (None: the planner's own).
        status: the node's status instead of the planner's (STANDING_UP; None: the
            output's).
    """
    return msgs.constructor('ismpc/msg/MpcStatus')(
        header(output.time, frame_id),
        int(PlannerStatus(output.status)) if status is None else int(status),
        _safe_float(output.solve_time),
        _safe_float(output.tick_time if tick_time is None else tick_time),
        int(output.iterations), _safe_float(output.cost),
        _safe_float(output.stability_residual), str(output.message),
        _safe_float(output.com_divergence), _safe_float(output.support_divergence))


def hold_status_msg(t: float, frame_id: str, message: str, tick_time: float = 0.0,
                    status: int | None = None):
    """walk/mpc_status of a tick that published no plan: NO_STATE (no fresh state estimate,
    the default), FALLEN or STOPPED (an output that was not finite). Cost and stability
    residual are NaN: not computed."""
    msg = msgs.get('ismpc/msg/MpcStatus')()
    msg.header = header(t, frame_id)
    msg.status = int(msg.NO_STATE) if status is None else int(status)
    msg.tick_time = float(tick_time)
    msg.solve_time = 0.0
    msg.cost = math.nan
    msg.stability_residual = math.nan
    msg.message = message
    msg.com_divergence = math.nan
    msg.support_divergence = math.nan
    return msg


def non_finite_output(output: PlannerOutput) -> str:
    """The fields of a planner output that hold a NaN or an infinity, comma-separated ('' =
    none): what the node must not publish. Footstep touchdown and liftoff may be infinite
    (a foot that does not leave within the plan) and are not checked."""
    bad = []
    for name in ('com_position', 'com_velocity', 'com_acceleration', 'zmp', 'com_prediction',
                 'zmp_prediction', 'prediction_times'):
        try:
            finite = bool(np.isfinite(np.asarray(getattr(output, name), dtype=float)).all())
        except (TypeError, ValueError):
            finite = False
        if not finite:
            bad.append(name)
    try:
        steps = all(np.isfinite(np.asarray(s.position, dtype=float)).all()
                    and math.isfinite(float(s.yaw)) for s in output.footsteps)
    except (TypeError, ValueError, AttributeError):
        steps = False
    if not steps:
        bad.append('footsteps')
    if not math.isfinite(float(output.time)):
        bad.append('time')
    return ', '.join(bad)


def push_msg(t: float, force, duration: float, link: str = '', frame_id: str = 'odom'):
    """ismpc/Push of a force [N] (odom) on a link ('' = torso) for a duration [s]."""
    msg = msgs.get('ismpc/msg/Push')()
    msg.header = header(t, frame_id)
    msg.link = str(link)
    msg.force.x, msg.force.y, msg.force.z = xyz_floats(force)
    msg.duration = float(duration)
    return msg


# --- outputs as CDR bytes, without message objects --------------------------------------------
# A planner tick publishes six messages, two of them paths of a pose per kept sample: building
# them as message objects and serialising those cost about a third of the gait planner node's
# CPU in the robot's loop. The functions below give the same bytes as
# `msgs.serialize(<the object function above>(...))` (tested for each), packed in one
# `struct` call from the values (`fast_cdr.Codecs.packer`: the writer's own layout, so the
# bytes are rosbags'). They take the same arguments and raise what those functions raise (a
# NaN time: StateError); publishers publish the bytes as rclpy's `publish` takes them.

def _frame(frame_id: str) -> tuple[int, bytes]:
    encoded = str(frame_id).encode()
    return len(encoded), encoded


def com_state_cdr(t: float, frame_id: str, position, velocity,
                  acceleration=(0.0, 0.0, 0.0)) -> bytes:
    """The CDR of `com_state_msg(t, frame_id, position, velocity, acceleration)`."""
    sec, nanosec = _sec_nanosec(float(t))
    length, frame = _frame(frame_id)
    return msgs.packer('ismpc/msg/CoMState', (length,)).pack(
        fast_cdr.CDR_LE_HEADER, sec, nanosec, length + 1, frame, *xyz_floats(position),
        *xyz_floats(velocity), *xyz_floats(acceleration))


def com_ref_cdr(output: PlannerOutput, frame_id: str) -> bytes:
    """The CDR of `com_ref_msg(output, frame_id)`."""
    return com_state_cdr(output.time, frame_id, output.com_position, output.com_velocity,
                         output.com_acceleration)


def point_stamped_cdr(t: float, frame_id: str, point) -> bytes:
    """The CDR of `point_stamped_msg(t, frame_id, point)`."""
    sec, nanosec = _sec_nanosec(float(t))
    length, frame = _frame(frame_id)
    return msgs.packer('geometry_msgs/msg/PointStamped', (length,)).pack(
        fast_cdr.CDR_LE_HEADER, sec, nanosec, length + 1, frame, *xyz_floats(point))


def zmp_ref_cdr(output: PlannerOutput, frame_id: str) -> bytes:
    """The CDR of `zmp_ref_msg(output, frame_id)`."""
    return point_stamped_cdr(output.time, frame_id, output.zmp)


def footstep_plan_cdr(output: PlannerOutput, frame_id: str) -> bytes:
    """The CDR of `footstep_plan_msg(output, frame_id)`: per step its side, the pose (z = 0
    unless given, the yaw's quaternion as `yaw_to_quaternion`), touchdown and liftoff as
    `time_to_msg`."""
    sec, nanosec = _sec_nanosec(float(output.time))
    length, frame = _frame(frame_id)
    steps = output.footsteps
    values = [fast_cdr.CDR_LE_HEADER, sec, nanosec, length + 1, frame, int(output.phase),
              len(steps)]
    for step in steps:
        yaw = float(step.yaw)
        values += (int(step.side), *xyz_floats(step.position), 0.0, 0.0, math.sin(yaw / 2.0),
                   math.cos(yaw / 2.0), *_sec_nanosec(float(step.touchdown)),
                   *_sec_nanosec(float(step.liftoff)))
    return msgs.packer('ismpc/msg/FootstepPlan', (length, len(steps))).pack(*values)


_PATH_LENGTHS: dict[tuple[int, int], tuple] = {}  # (frame length, poses) -> packer lengths


def _path_cdr(t: float, frame: tuple[int, bytes], stamps: list, points, z: float) -> bytes:
    """The CDR of a nav_msgs/Path: each pose's stamp (sec, nanosec) of `stamps`, (x, y) of
    `points` (a list of pairs) at height z, the identity orientation."""
    sec, nanosec = _sec_nanosec(float(t))
    length, encoded = frame
    count = len(stamps)
    lengths = _PATH_LENGTHS.get((length, count))
    if lengths is None:
        if len(_PATH_LENGTHS) >= 64:
            _PATH_LENGTHS.clear()
        lengths = _PATH_LENGTHS[(length, count)] = (length, count) + (length,) * count
    values = [fast_cdr.CDR_LE_HEADER, sec, nanosec, length + 1, encoded, count]
    for (pose_sec, pose_nanosec), (x, y) in zip(stamps, points):
        values += (pose_sec, pose_nanosec, length + 1, encoded, x, y, z, 0.0, 0.0, 0.0, 1.0)
    return msgs.packer('nav_msgs/msg/Path', lengths).pack(*values)


def _path_stamps(times, indexes) -> list[tuple[int, int]]:
    """(sec, nanosec) of the kept samples' times, as `_path` stamps them (clipped at 0)."""
    stamps = np.maximum(0, np.round(np.asarray(times, dtype=float)[indexes] * _NS)
                        ).astype(np.int64)
    return [divmod(stamp, _NS) for stamp in stamps.tolist()]


def path_cdr(t: float, frame_id: str, times, points, z: float = 0.0, stride: int = 1) -> bytes:
    """The CDR of `path_msg(t, frame_id, times, points, z, stride)`."""
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    indexes = _kept_samples(points.shape[0], max(1, int(stride)))
    return _path_cdr(t, _frame(frame_id), _path_stamps(times, indexes),
                     points[indexes].tolist(), float(z))


def prediction_cdr(output: PlannerOutput, frame_id: str, stride: int = 1) -> tuple[bytes, bytes]:
    """The CDR of (`com_prediction_msg`, `zmp_prediction_msg`) of a planner tick (as
    `prediction_msgs`: the poses' stamps computed once when the two have the same shape)."""
    frame = _frame(frame_id)
    stride = max(1, int(stride))
    com = np.asarray(output.com_prediction, dtype=float).reshape(-1, 2)
    zmp = np.asarray(output.zmp_prediction, dtype=float).reshape(-1, 2)
    indexes = _kept_samples(com.shape[0], stride)
    stamps = _path_stamps(output.prediction_times, indexes)
    com_cdr = _path_cdr(output.time, frame, stamps, com[indexes].tolist(),
                        _com_height(output))
    if np.shape(output.zmp_prediction) != np.shape(output.com_prediction):
        indexes = _kept_samples(zmp.shape[0], stride)
        stamps = _path_stamps(output.prediction_times, indexes)
    return com_cdr, _path_cdr(output.time, frame, stamps, zmp[indexes].tolist(), 0.0)


ZERO_COVARIANCE_CDR = bytes(36 * 8)  # a float64[36] of zeros (0.0 is all zero bits)


def odometry_cdr(t_ns: int, frame_id: str, child_frame_id: str, position, orientation, linear,
                 angular) -> bytes:
    """The CDR of a nav_msgs/Odometry stamped `t_ns` [ns] (`header_ns`) in `frame_id`: the
    pose (position, orientation (x, y, z, w)), the twist (linear, angular: already in
    `child_frame_id`, the nav_msgs convention) and zero covariances. The bridge's ground truth
    and the estimator's odometry are this message (their `*_cdr` functions rotate the twist
    as their object functions do)."""
    sec, nanosec = divmod(int(t_ns), _NS)
    frame, child = str(frame_id).encode(), str(child_frame_id).encode()
    return msgs.packer('nav_msgs/msg/Odometry', (len(frame), len(child))).pack(
        fast_cdr.CDR_LE_HEADER, sec, nanosec, len(frame) + 1, frame, len(child) + 1, child,
        *xyz_floats(position), *xyzw_floats(orientation), ZERO_COVARIANCE_CDR,
        *xyz_floats(linear), *xyz_floats(angular), ZERO_COVARIANCE_CDR)


def mpc_status_cdr(output: PlannerOutput, frame_id: str, tick_time: float | None = None,
                   status: int | None = None) -> bytes:
    """The CDR of `mpc_status_msg(output, frame_id, tick_time, status)`."""
    sec, nanosec = _sec_nanosec(float(output.time))
    length, frame = _frame(frame_id)
    message = str(output.message).encode()
    return msgs.packer('ismpc/msg/MpcStatus', (length, len(message))).pack(
        fast_cdr.CDR_LE_HEADER, sec, nanosec, length + 1, frame,
        int(PlannerStatus(output.status)) if status is None else int(status),
        _safe_float(output.solve_time),
        _safe_float(output.tick_time if tick_time is None else tick_time),
        int(output.iterations), _safe_float(output.cost),
        _safe_float(output.stability_residual), len(message) + 1, message,
        _safe_float(output.com_divergence), _safe_float(output.support_divergence))
