"""Pure conversions between the suite's messages and `ismpc_core.types` (no I/O, no node).

Messages come from `ismpc_ros.msgs`, so these work with rclpy's classes and the runtime's alike.
Times are float seconds in the core and builtin_interfaces/Time in messages; a time that never
comes (a footstep that does not lift off within the plan, `inf` in the core) is `TIME_NEVER`.
"""

import math

import numpy as np

from ismpc_core.errors import StateError
from ismpc_core.types import (
    PlannedFootstep,
    PlannerObservation,
    PlannerOutput,
    PlannerStatus,
    Side,
    VelocityReference,
)
from ismpc_ros import msgs

_NS = 1_000_000_000
TIME_NEVER = (2 ** 31 - 1, _NS - 1)  # (sec, nanosec) standing for +inf


# --- time ------------------------------------------------------------------------------------
def time_to_msg(t: float):
    """builtin_interfaces/Time of `t` [s]; +inf -> TIME_NEVER, negative -> 0.

    Raises:
        StateError: NaN.
    """
    msg = msgs.get('builtin_interfaces/msg/Time')()
    if math.isnan(t):
        raise StateError('time is NaN')
    if math.isinf(t) and t > 0:
        sec, nanosec = TIME_NEVER
    else:
        sec, nanosec = divmod(max(0, int(round(t * _NS))), _NS)
        if sec > TIME_NEVER[0]:
            sec, nanosec = TIME_NEVER
    msg.sec = sec
    msg.nanosec = nanosec
    return msg


def time_from_msg(msg) -> float:
    """Seconds of a builtin_interfaces/Time (TIME_NEVER -> +inf)."""
    if (msg.sec, msg.nanosec) == TIME_NEVER:
        return math.inf
    return msg.sec + msg.nanosec * 1e-9


def header(t: float, frame_id: str):
    """std_msgs/Header stamped `t` [s] in `frame_id`."""
    return msgs.get('std_msgs/msg/Header')(stamp=time_to_msg(t), frame_id=frame_id)


def _finite(values, what: str) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(array)):
        raise StateError(f'{what} is not finite: {array.tolist()}')
    return array


def _xyz(values) -> tuple[float, float, float]:
    v = np.asarray(values, dtype=float).ravel()
    z = float(v[2]) if v.shape[0] > 2 else 0.0
    return float(v[0]), float(v[1]), z


def yaw_to_quaternion(yaw: float):
    """geometry_msgs/Quaternion of a rotation by `yaw` [rad] about z."""
    return msgs.get('geometry_msgs/msg/Quaternion')(
        x=0.0, y=0.0, z=math.sin(yaw / 2.0), w=math.cos(yaw / 2.0))


def quaternion_to_yaw(q) -> float:
    """Yaw [rad] of a geometry_msgs/Quaternion (rotation about z of its heading)."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


# --- inputs: messages -> core -----------------------------------------------------------------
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


def observation_from_com_state(msg, reference: VelocityReference | None = None,
                               zmp=None) -> PlannerObservation:
    """The planner's observation from a state estimate (horizontal components).

    Raises:
        StateError: the position or velocity is not finite.
    """
    position, velocity, _ = com_state_arrays(msg)
    return PlannerObservation(
        com_position=_finite(position[:2], 'walk/com_state position'),
        com_velocity=_finite(velocity[:2], 'walk/com_state velocity'),
        reference=VelocityReference() if reference is None else reference,
        zmp=None if zmp is None else _finite(zmp, 'ZMP')[:2])


# --- outputs: core -> messages ----------------------------------------------------------------
def com_state_msg(t: float, frame_id: str, position, velocity, acceleration=(0.0, 0.0, 0.0)):
    """ismpc/CoMState from (x, y[, z]) arrays [m, m/s, m/s^2]."""
    msg = msgs.get('ismpc/msg/CoMState')()
    msg.header = header(t, frame_id)
    msg.position.x, msg.position.y, msg.position.z = _xyz(position)
    msg.velocity.x, msg.velocity.y, msg.velocity.z = _xyz(velocity)
    msg.acceleration.x, msg.acceleration.y, msg.acceleration.z = _xyz(acceleration)
    return msg


def com_ref_msg(output: PlannerOutput, frame_id: str):
    """walk/com_ref (ismpc/CoMState) of a planner tick, stamped at its control instant."""
    return com_state_msg(output.time, frame_id, output.com_position, output.com_velocity,
                         output.com_acceleration)


def point_stamped_msg(t: float, frame_id: str, point):
    """geometry_msgs/PointStamped of (x, y[, z])."""
    msg = msgs.get('geometry_msgs/msg/PointStamped')()
    msg.header = header(t, frame_id)
    msg.point.x, msg.point.y, msg.point.z = _xyz(point)
    return msg


def zmp_ref_msg(output: PlannerOutput, frame_id: str):
    """walk/zmp_ref (geometry_msgs/PointStamped, z = 0 on the ground) of a planner tick."""
    return point_stamped_msg(output.time, frame_id, output.zmp)


def footstep_msg(step: PlannedFootstep):
    """ismpc/Footstep of a planned footstep (sole on the ground, z = 0)."""
    msg = msgs.get('ismpc/msg/Footstep')()
    msg.side = int(step.side)
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = _xyz(step.position)
    msg.pose.orientation = yaw_to_quaternion(float(step.yaw))
    msg.touchdown = time_to_msg(float(step.touchdown))
    msg.liftoff = time_to_msg(float(step.liftoff))
    return msg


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
    msg = msgs.get('ismpc/msg/FootstepPlan')()
    msg.header = header(output.time, frame_id)
    msg.phase = int(output.phase)
    msg.steps = [footstep_msg(step) for step in output.footsteps]
    return msg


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
    path_cls = msgs.get('nav_msgs/msg/Path')
    pose_cls = msgs.get('geometry_msgs/msg/PoseStamped')
    path = path_cls()
    path.header = header(t, frame_id)
    times = np.asarray(times, dtype=float)
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    indexes = list(range(0, points.shape[0], max(1, int(stride))))
    if points.shape[0] and indexes[-1] != points.shape[0] - 1:
        indexes.append(points.shape[0] - 1)
    poses = []
    for i in indexes:
        pose = pose_cls()
        stamp = pose.header.stamp
        stamp.sec, stamp.nanosec = divmod(max(0, int(round(float(times[i]) * _NS))), _NS)
        pose.header.frame_id = frame_id
        position = pose.pose.position
        position.x = float(points[i, 0])
        position.y = float(points[i, 1])
        position.z = float(z)
        pose.pose.orientation.w = 1.0
        poses.append(pose)
    path.poses = poses
    return path


def com_prediction_msg(output: PlannerOutput, frame_id: str, stride: int = 1):
    """walk/com_prediction (nav_msgs/Path at the CoM height) of a planner tick."""
    z = float(np.asarray(output.com_position).ravel()[2]) if np.size(output.com_position) > 2 \
        else 0.0
    return path_msg(output.time, frame_id, output.prediction_times, output.com_prediction, z,
                    stride)


def zmp_prediction_msg(output: PlannerOutput, frame_id: str, stride: int = 1):
    """walk/zmp_prediction (nav_msgs/Path on the ground) of a planner tick."""
    return path_msg(output.time, frame_id, output.prediction_times, output.zmp_prediction, 0.0,
                    stride)


def _safe_float(value) -> float:
    value = float(value)
    return value if math.isfinite(value) else math.nan


def mpc_status_msg(output: PlannerOutput, frame_id: str, tick_time: float | None = None):
    """walk/mpc_status (ismpc/MpcStatus) of a planner tick.

    Args:
        output: the tick's result.
        frame_id: header frame.
        tick_time: the whole tick as the node measured it [s] (None: the planner's own).
    """
    msg = msgs.get('ismpc/msg/MpcStatus')()
    msg.header = header(output.time, frame_id)
    msg.status = int(PlannerStatus(output.status))
    msg.solve_time = _safe_float(output.solve_time)
    msg.tick_time = _safe_float(output.tick_time if tick_time is None else tick_time)
    msg.iterations = int(output.iterations)
    msg.cost = _safe_float(output.cost)
    msg.stability_residual = _safe_float(output.stability_residual)
    msg.message = str(output.message)
    return msg


def hold_status_msg(t: float, frame_id: str, message: str, tick_time: float = 0.0):
    """walk/mpc_status while the planner holds for want of a state estimate (NO_STATE)."""
    msg = msgs.get('ismpc/msg/MpcStatus')()
    msg.header = header(t, frame_id)
    msg.status = int(msg.NO_STATE)
    msg.tick_time = float(tick_time)
    msg.solve_time = 0.0
    msg.cost = math.nan
    msg.stability_residual = math.nan
    msg.message = message
    return msg


def push_msg(t: float, force, duration: float, link: str = '', frame_id: str = 'odom'):
    """ismpc/Push of a force [N] (odom) on a link ('' = torso) for a duration [s]."""
    msg = msgs.get('ismpc/msg/Push')()
    msg.header = header(t, frame_id)
    msg.link = str(link)
    msg.force.x, msg.force.y, msg.force.z = _xyz(force)
    msg.duration = float(duration)
    return msg
