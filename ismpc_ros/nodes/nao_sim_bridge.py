"""`nao_sim_bridge` node: the PyBullet NAO behind the real robot's topics (nao_lola_client).

Wraps :class:`ismpc_sim_bridge.physics.NaoSim` (headless unless `gui`; fixed physics step
`sim.physics_dt`, LoLA cycle `sim.lola_cycle`) in a
:class:`ismpc_sim_bridge.pipeline.PipelinedSim`. A timer of one LoLA cycle on the node clock
publishes, every cycle, the state at the cycle boundary (docs/interface.md sections 1-2, all
stamped with it), after handing the commands retained by then to the physics of the next cycle:

- `sensors/joint_positions`, `sensors/joint_stiffnesses`, `sensors/fsr`, `sensors/accelerometer`,
  `sensors/gyroscope`, `sensors/angle` (nao_lola_sensor_msgs, with the simulator's seeded noise),
- `imu` (sensor_msgs/Imu in `ImuTorsoAccelerometer_frame`; orientation from the LoLA angle with
  yaw 0, which the IMU cannot observe) and `joint_states` (the 25 LoLA joints, with velocity and
  effort), published last so that a node triggered by `joint_states` has this cycle's IMU and FSR,
- with `accelerometer` lola, the accelerometer as the real driver forwards it: LoLA's raw sign
  (the specific force negated, z about -9.81 standing upright; what HULKs' and B-Human's
  readers imply by negating it) on `sensors/accelerometer` and `imu`, and `imu` without an
  orientation (`orientation_covariance[0]` = -1, the identity quaternion), as nao_lola_client
  1.2.0's `toImu` makes it; `sim` (default) gives the specific force (+9.81 upright) and the
  orientation,
- `sim/ground_truth/odom` (torso pose in `odom`, twist in `base_link` as nav_msgs says),
  `sim/ground_truth/com`, `sim/ground_truth/cop` (only while in contact) and
  `sim/ground_truth/feet` ([left sole, right sole]).

Command timing is nao_lola_client's. Its loop publishes a sensor packet and right away sends the
commands it retained before that publish. So a command that answers the sample stamped t acts
over the cycle starting at t + 12 ms, one LoLA cycle later, on the robot as here. That leaves
the next cycle's physics independent of the nodes' replies: with `physics_process` (default)
it runs in a child process while the other nodes work.

Start-up (`startup`): `standing` (default) resets the robot standing at `sim.initial_stiffness`;
`limp` as nao_lola_client starts it, whose command arrays are sent every cycle from the first
one, before any command: stiffness 0 on every joint until a command sets one, the joints where
gravity leaves them. A limp NAO that nobody holds falls flat, so a hand holds the torso upright
(as a person holds the real robot while its driver starts, docs/real-nao-v6.md) and lets it sink
a little (`sim.hold_sag`), and lets go once every leg joint is commanded stiff
(`sim.hold_release_stiffness`; `NaoSim.reset` with ``hold``). A `sim/reset` starts the same way.

Subscribes `effectors/joint_positions` and `effectors/joint_stiffnesses` (reliable, depth 1) with
the LoLA semantics of :mod:`ismpc_sim_bridge.lola` (merge per index, retain, clamp, LHipYawPitch
drives both hips; a message whose arrays differ in length is rejected with a logged error and
nothing of it is applied), `sim/push` (ismpc/Push) and `sim/reset` (std_msgs/Empty: the standalone
runtime has no services; the reset happens at the start of the next cycle). A push, like a
command, starts at the next cycle boundary.

Clock: the physics and the clock never drift apart. Under the standalone runtime
(`publish_clock` false) the runtime's clock is the sim clock and the cycle timer advances the
physics by exactly the time that passed. Under ROS, as a Gazebo or MuJoCo bridge, run it with
`publish_clock` true and use_sim_time false: it paces itself on a wall-clock timer
(`real_time_factor`), keeps simulated time itself and publishes `/clock` once per cycle, before
the cycle's sensor messages; every other node runs with use_sim_time.

The messages of a cycle are made as CDR bytes (`CycleMessages`), by default in this process;
with `physics_process` and `messages_in_physics_process` in the child process instead, as the
PipelinedSim's encoder, which sends them with the sample, so that this process only publishes
those bytes (rclpy publishes serialized data as it is, the standalone runtime records and
hands them on). The same bytes either way. The child's way costs more CPU in all, so it pays
only while this process is clearly the slower of the two; since session 8 the two are about as
fast (0.24-0.26 CPU s per simulated second each on the straight walk), and 9 alternating runs of
`benchmarks/closed_loop_split.py` gave the loop 3.40x real time on average by default against
3.30x with the child's messages. Since session 9 the messages are packed from the sample's
values (about 120 us a cycle here in the loop, 200 before): 5 alternating runs each gave 7 ms per
simulated second less for the bridge here with the child's messages and 25 ms more in the
physics process (a loaded machine: the real-time factors are not comparable).
"""

import dataclasses
from dataclasses import dataclass
import math

import numpy as np

from ismpc_core.estimation import quaternion_of, rotation_of_quaternion, rotation_rpy
from ismpc_ros.nodes import QOS_DEPTH, WallClockPacer
from ismpc_ros.params.declaration import (
    ParameterError,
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
    time_msg_ns,
    vector3_msg,
    xyz_floats,
    xyzw_floats,
)
from ismpc_sim_bridge import model
from ismpc_sim_bridge.errors import LolaCommandError
from ismpc_sim_bridge.pipeline import PipelinedSim

NODE_NAME = 'nao_sim_bridge'
SIM_PREFIX = 'sim.'
COMMAND_QOS_DEPTH = 1  # docs/interface.md section 1: the bridge subscribes reliable, depth 1
_NS = 1_000_000_000
LARGE_VARIANCE = 1e6  # [rad^2] covariance of an unobservable orientation component (yaw)
STARTUPS = ('standing', 'limp')  # the `startup` parameter's (and a scenario's bridge: section)
ACCELEROMETER_CONVENTIONS = ('sim', 'lola')  # the `accelerometer` parameter's
NO_ORIENTATION = -1.0  # orientation_covariance[0] of an Imu without orientation (REP-145)


@dataclass(frozen=True)
class NaoSimBridgeParameters:
    """The node's own parameters (the simulator's are `sim.*`, NaoSimConfig's fields)."""

    gui: bool = parameter(False, 'open a PyBullet window (default headless, DIRECT)',
                          read_only=True)
    seed: int = parameter(0, 'seed of the sensor noise (also re-seeds it on sim/reset)',
                          minimum=0, read_only=True)
    publish_clock: bool = parameter(
        False, 'be the clock: keep sim time, publish /clock, pace on the wall clock (ROS; '
        'needs use_sim_time false)', read_only=True)
    real_time_factor: float = parameter(
        1.0, 'with publish_clock: simulated seconds per wall second the timer aims at',
        minimum=0.01, maximum=100.0, read_only=True)
    clock_steps: int = parameter(
        6, 'with publish_clock: /clock messages per LoLA cycle (sim time advances in steps of '
        "lola_cycle / clock_steps; 6 = 2 ms, on which both the 12 ms cycle and the planner's "
        '10 ms timer fall, so that timers on sim time fire on time)', minimum=1, maximum=120,
        read_only=True)
    clock_timer_period: float = parameter(
        0.01, 'with publish_clock: /clock is published at each LoLA cycle and at the steps on '
        "which this period falls (the nodes' timers on sim time: the planner's 10 ms, the "
        "scenario player's 10 and 50 ms), not at the steps between: 167 instead of 500 "
        'messages a second, each of which every node on sim time receives; 0 = every step',
        minimum=0.0, maximum=10.0, read_only=True)
    wait_for_clock_subscribers: int = parameter(
        0, 'with publish_clock: hold sim time at 0 and publish nothing until /clock has this '
        'many subscribers (the nodes on sim time), so that none misses the first samples',
        minimum=0, maximum=1000, read_only=True)
    initial_x: float = parameter(0.0, 'torso x in odom after a reset [m]', minimum=-100.0,
                                 maximum=100.0)
    initial_y: float = parameter(0.0, 'torso y in odom after a reset [m]', minimum=-100.0,
                                 maximum=100.0)
    initial_yaw: float = parameter(0.0, 'torso yaw in odom after a reset [rad]',
                                   minimum=-3.1416, maximum=3.1416)
    frame_id: str = parameter('odom', 'fixed world frame of the ground truth', read_only=True)
    base_frame_id: str = parameter('base_link', 'torso frame (child of the ground-truth odom)',
                                   read_only=True)
    imu_frame_id: str = parameter(model.IMU_FRAME, 'frame of the imu message', read_only=True)
    publish_ground_truth: bool = parameter(True, 'publish sim/ground_truth/*')
    physics_process: bool = parameter(
        True, 'step the physics in a child process, in parallel with the other nodes (the same '
        'samples as in this process, bit for bit)', read_only=True)
    startup: str = parameter(
        'standing', 'how a reset leaves the robot: standing (at sim.initial_stiffness) or limp '
        '(stiffness 0 until a command, held upright by a hand until its legs are stiff, as '
        'nao_lola_client starts the real NAO)', read_only=True, choices=STARTUPS)
    accelerometer: str = parameter(
        'sim', 'accelerometer convention on sensors/accelerometer and imu: sim (specific force, '
        '+9.81 on z upright; imu with orientation) or lola (LoLA raw sign, -9.81 on z upright; '
        'imu without orientation, as nao_lola_client)', read_only=True,
        choices=ACCELEROMETER_CONVENTIONS)
    messages_in_physics_process: bool = parameter(
        False, "with physics_process: make each cycle's messages (their CDR bytes) in the "
        'physics process, so that this one only publishes them (the same bytes; more CPU in '
        'all: worth it only while this process is the slower one); false: here',
        read_only=True)


def _default_sim_classes():
    from ismpc_sim_bridge.physics import NaoSim, NaoSimConfig
    return NaoSimConfig, NaoSim


# --- pure conversions: simulator sample -> messages --------------------------------------------
# Twelve messages a LoLA cycle: built with msgs.constructor (positional, in .msg order, the
# values converted to the field types here), not field by field through the checked setters.
def _float32_array(values) -> np.ndarray:
    return np.asarray(values, dtype=np.float32)


def _floats(values) -> list[float]:
    """`values` flattened as Python floats (what rosidl wants)."""
    if type(values) is np.ndarray and values.dtype == np.float64 and values.ndim == 1:
        return values.tolist()  # (what the conversion below gives, without it: the usual case)
    return np.asarray(values, dtype=float).ravel().tolist()


def lola_sensor_msgs(sensors) -> dict:
    """The six nao_lola_sensor_msgs of one cycle of `LolaSensors`, keyed by topic."""
    new = msgs.constructor
    gx, gy, gz = _floats(sensors.gyroscope)
    return {'sensors/joint_positions': new('nao_lola_sensor_msgs/msg/JointPositions')(
                _float32_array(sensors.joint_positions)),
            'sensors/joint_stiffnesses': new('nao_lola_sensor_msgs/msg/JointStiffnesses')(
                _float32_array(sensors.joint_stiffnesses)),
            # (model.FSR_FIELD_NAMES is the .msg's field order, tested)
            'sensors/fsr': new('nao_lola_sensor_msgs/msg/FSR')(*_floats(sensors.fsr)),
            'sensors/accelerometer': new('nao_lola_sensor_msgs/msg/Accelerometer')(
                *_floats(sensors.accelerometer)),
            'sensors/gyroscope': new('nao_lola_sensor_msgs/msg/Gyroscope')(gx, gy, gz),
            'sensors/angle': new('nao_lola_sensor_msgs/msg/Angle')(
                float(sensors.angle[0]), float(sensors.angle[1]))}


def joint_state_msg(t_ns: int, sensors):
    """sensor_msgs/JointState of the 25 LoLA joints (measured position, velocity, effort)."""
    sequence = msgs.float64_sequence  # (each backend's type for the float64[] fields)
    return msgs.constructor('sensor_msgs/msg/JointState')(
        header_ns(t_ns, ''), list(model.LOLA_JOINT_NAMES), sequence(sensors.joint_positions),
        sequence(sensors.joint_velocities), sequence(sensors.joint_efforts))


def imu_covariances(angle_std: float, gyro_std: float, accel_std: float,
                    orientation: bool = True):
    """(orientation, angular velocity, linear acceleration) row-major 3x3 covariances of `imu`.

    The orientation's yaw gets a huge variance: it is not observed (REP-145 has no "unknown" for
    one component). Without `orientation` (the real driver's imu) its covariance is -1 and
    zeros, as nao_lola_client sets it.
    """
    if orientation:
        rotation = np.diag([angle_std ** 2, angle_std ** 2, LARGE_VARIANCE]).ravel()
    else:
        rotation = np.zeros(9)
        rotation[0] = NO_ORIENTATION
    return (rotation, (np.eye(3) * gyro_std ** 2).ravel(), (np.eye(3) * accel_std ** 2).ravel())


def _imu_quaternion(sensors, covariances) -> np.ndarray:
    """The imu's orientation: from the LoLA angle (yaw 0), or the identity when the
    covariances say it is absent (as nao_lola_client leaves it)."""
    if float(covariances[0][0]) == NO_ORIENTATION:
        return np.array([0.0, 0.0, 0.0, 1.0])
    return quaternion_of(rotation_rpy(float(sensors.angle[0]), float(sensors.angle[1]), 0.0))


def imu_msg(t_ns: int, frame_id: str, sensors, covariances):
    """sensor_msgs/Imu: orientation from the LoLA angle (yaw 0, unobservable), gyro, accel.

    Args:
        t_ns: stamp [ns].
        frame_id: the IMU frame.
        sensors: one cycle's `LolaSensors`.
        covariances: what `imu_covariances` returns (an orientation covariance of -1: no
            orientation, the identity quaternion).
    """
    orientation, angular_velocity, linear_acceleration = (
        np.asarray(c, dtype=float) for c in covariances)
    return msgs.constructor('sensor_msgs/msg/Imu')(
        header_ns(t_ns, frame_id), quaternion_msg(_imu_quaternion(sensors, covariances)),
        orientation, vector3_msg(sensors.gyroscope), angular_velocity,
        vector3_msg(sensors.accelerometer), linear_acceleration)


def odometry_msg(t_ns: int, frame_id: str, child_frame_id: str, position, orientation,
                 linear_velocity_in_world, angular_velocity_in_world):
    """nav_msgs/Odometry: pose in `frame_id`, twist in `child_frame_id` (nav_msgs convention)."""
    new = msgs.constructor
    rotation = rotation_of_quaternion(orientation)
    pose = new('geometry_msgs/msg/Pose')(point_msg(position), quaternion_msg(orientation))
    twist = new('geometry_msgs/msg/Twist')(
        vector3_msg(rotation.T @ np.asarray(linear_velocity_in_world)),
        vector3_msg(rotation.T @ np.asarray(angular_velocity_in_world)))
    return new('nav_msgs/msg/Odometry')(
        header_ns(t_ns, frame_id), str(child_frame_id),
        new('geometry_msgs/msg/PoseWithCovariance')(pose, np.zeros(36)),
        new('geometry_msgs/msg/TwistWithCovariance')(twist, np.zeros(36)))


def feet_msg(t_ns: int, frame_id: str, truth):
    """geometry_msgs/PoseArray [left sole, right sole] in `frame_id`."""
    new_pose = msgs.constructor('geometry_msgs/msg/Pose')
    return msgs.constructor('geometry_msgs/msg/PoseArray')(header_ns(t_ns, frame_id), [
        new_pose(point_msg(position), quaternion_msg(orientation))
        for position, orientation in ((truth.left_sole_position, truth.left_sole_orientation),
                                      (truth.right_sole_position, truth.right_sole_orientation))])


# --- the same messages as CDR bytes, packed from the values ------------------------------------
# Building a cycle's twelve messages (about sixty objects with their nested vectors and headers)
# and then serialising them was about half of the bridge's CPU in its process (200 us of 400 a
# cycle in the closed loop; packed: 120 us). The functions below give the bytes of
# `msgs.serialize(<the function above>(...))` (tested against it), each message in one `struct`
# pack from the values: the Struct is `fast_cdr.Codecs.packer`'s, the layout that the writer would
# pack the message object with, so the bytes are rosbags'. The values are converted as the
# functions above convert them and the primitive arrays checked as the writer checks them, so that
# what those functions cannot serialise raises here too (`FastPathError` or the same conversion
# error). They are for the rosbags backend (`CycleMessages` uses them there); under rclpy's classes
# the messages are rclpy's to serialise.
_U8 = np.uint8


def _array_cdr(array: np.ndarray, count: int, size: int) -> bytes:
    """The bytes of a fixed-size primitive array field, with the writer's checks."""
    data = array.view(_U8).tobytes()
    if len(array) != count or len(data) != count * size:
        raise fast_cdr.FastPathError('array length')
    return data


def _stamp_frame(t_ns: int, frame_id: str) -> tuple[int, int, int, bytes]:
    """(sec, nanosec, length of the frame id, the frame id's bytes) of `header_ns`."""
    sec, nanosec = divmod(int(t_ns), _NS)
    frame = str(frame_id).encode()
    return sec, nanosec, len(frame), frame


def lola_sensor_cdr(sensors) -> list[tuple[str, bytes]]:
    """The CDR of `lola_sensor_msgs(sensors)`, (topic, bytes) in its order."""
    header = fast_cdr.CDR_LE_HEADER
    gx, gy, gz = _floats(sensors.gyroscope)
    return [('sensors/joint_positions', msgs.packer(
                'nao_lola_sensor_msgs/msg/JointPositions').pack(header, _array_cdr(
                    _float32_array(sensors.joint_positions), model.NUM_LOLA_JOINTS, 4))),
            ('sensors/joint_stiffnesses', msgs.packer(
                'nao_lola_sensor_msgs/msg/JointStiffnesses').pack(header, _array_cdr(
                    _float32_array(sensors.joint_stiffnesses), model.NUM_LOLA_JOINTS, 4))),
            ('sensors/fsr', msgs.packer('nao_lola_sensor_msgs/msg/FSR').pack(
                header, *_floats(sensors.fsr))),
            ('sensors/accelerometer', msgs.packer('nao_lola_sensor_msgs/msg/Accelerometer').pack(
                header, *_floats(sensors.accelerometer))),
            ('sensors/gyroscope', msgs.packer('nao_lola_sensor_msgs/msg/Gyroscope').pack(
                header, gx, gy, gz)),
            ('sensors/angle', msgs.packer('nao_lola_sensor_msgs/msg/Angle').pack(
                header, float(sensors.angle[0]), float(sensors.angle[1])))]


def imu_covariance_cdr(covariances) -> tuple[bytes, bytes, bytes, bool]:
    """The bytes of the three float64[9] covariance fields of `imu_msg` (`imu_covariances`'
    value), what `imu_cdr` takes: they are the same every cycle; and whether they give an
    orientation (not `NO_ORIENTATION`)."""
    return (*(_array_cdr(np.asarray(c, dtype=float), 9, 8) for c in covariances),
            float(np.asarray(covariances[0], dtype=float)[0]) != NO_ORIENTATION)


def imu_cdr(t_ns: int, frame_id: str, sensors, covariance_cdr) -> bytes:
    """The CDR of `imu_msg(t_ns, frame_id, sensors, covariances)`, given
    `imu_covariance_cdr(covariances)`."""
    sec, nanosec, length, frame = _stamp_frame(t_ns, frame_id)
    orientation, angular_velocity, linear_acceleration, oriented = covariance_cdr
    if oriented:
        roll, pitch = float(sensors.angle[0]), float(sensors.angle[1])
        quaternion = xyzw_floats(quaternion_of(rotation_rpy(roll, pitch, 0.0)))
    else:
        quaternion = (0.0, 0.0, 0.0, 1.0)
    return msgs.packer('sensor_msgs/msg/Imu', (length,)).pack(
        fast_cdr.CDR_LE_HEADER, sec, nanosec, length + 1, frame, *quaternion, orientation,
        *xyz_floats(sensors.gyroscope), angular_velocity, *xyz_floats(sensors.accelerometer),
        linear_acceleration)


def odometry_cdr(t_ns: int, frame_id: str, child_frame_id: str, position, orientation,
                 linear_velocity_in_world, angular_velocity_in_world) -> bytes:
    """The CDR of `odometry_msg(...)` of the same arguments (`conversions.odometry_cdr` with
    the twist rotated into the torso frame)."""
    rotation = rotation_of_quaternion(orientation)
    return conversions.odometry_cdr(
        t_ns, frame_id, child_frame_id, position, orientation,
        rotation.T @ np.asarray(linear_velocity_in_world),
        rotation.T @ np.asarray(angular_velocity_in_world))


def feet_cdr(t_ns: int, frame_id: str, truth) -> bytes:
    """The CDR of `feet_msg(t_ns, frame_id, truth)`."""
    sec, nanosec, length, frame = _stamp_frame(t_ns, frame_id)
    return msgs.packer('geometry_msgs/msg/PoseArray', (length, 2)).pack(
        fast_cdr.CDR_LE_HEADER, sec, nanosec, length + 1, frame, 2,
        *xyz_floats(truth.left_sole_position), *xyzw_floats(truth.left_sole_orientation),
        *xyz_floats(truth.right_sole_position), *xyzw_floats(truth.right_sole_orientation))


_JOINT_NAMES: tuple | None = None  # (packer lengths of the header and names, their leaves)


def _joint_names_cdr() -> tuple[tuple, tuple]:
    """The JointState's constant part: the lengths of its empty frame id and of the 25 names,
    and the names' leaves (count, then length + 1 and bytes of each)."""
    global _JOINT_NAMES
    if _JOINT_NAMES is None:
        names = [name.encode() for name in model.LOLA_JOINT_NAMES]
        _JOINT_NAMES = ((0, len(names), *(len(name) for name in names)),
                        (len(names), *(v for name in names for v in (len(name) + 1, name))))
    return _JOINT_NAMES


def _sequence(values) -> np.ndarray:
    """`values` as `msgs.float64_sequence` makes them on the rosbags backend (the same
    float64s; no copy when they are a float64 array already)."""
    return np.asarray(values, dtype=np.float64).reshape(-1)


def joint_state_cdr(t_ns: int, sensors) -> bytes:
    """The CDR of `joint_state_msg(t_ns, sensors)` (the rosbags backend's)."""
    sec, nanosec = divmod(int(t_ns), _NS)
    name_lengths, names = _joint_names_cdr()
    position, velocity, effort = (_sequence(sensors.joint_positions),
                                  _sequence(sensors.joint_velocities),
                                  _sequence(sensors.joint_efforts))
    return msgs.packer('sensor_msgs/msg/JointState',
                   (*name_lengths, len(position), len(velocity), len(effort))).pack(
        fast_cdr.CDR_LE_HEADER, sec, nanosec, 1, b'', *names, len(position), position.tobytes(),
        len(velocity), velocity.tobytes(), len(effort), effort.tobytes())


GROUND_TRUTH = 'sim/ground_truth/'  # the topics `publish_ground_truth` switches
_CYCLE_TYPES = ('nao_lola_sensor_msgs/msg/JointPositions',
                'nao_lola_sensor_msgs/msg/JointStiffnesses', 'nao_lola_sensor_msgs/msg/FSR',
                'nao_lola_sensor_msgs/msg/Accelerometer', 'nao_lola_sensor_msgs/msg/Gyroscope',
                'nao_lola_sensor_msgs/msg/Angle', 'sensor_msgs/msg/Imu', 'nav_msgs/msg/Odometry',
                'ismpc/msg/CoMState', 'geometry_msgs/msg/PointStamped',
                'geometry_msgs/msg/PoseArray', 'sensor_msgs/msg/JointState')


@dataclass(frozen=True)
class CycleMessages:
    """The CDR bytes of a cycle's messages, (relative topic, bytes) in publication order:
    the six sensors, imu, the ground truth (odom, com, cop while in contact, feet; only with
    `ground_truth`) and joint_states last. The bridge's `PipelinedSim` runs it as its encoder
    in the physics process (`messages_in_physics_process`), so that the node's own process only
    publishes the bytes (`encoder_context`: the stamps' offset [ns], as `NaoSimBridgeNode`
    keeps it), or the node runs it itself. The bytes are those of the pure functions' messages
    serialised as the runtime would: on the rosbags backend packed from the sample's values by
    the `*_cdr` functions above (`packed`), under rclpy's classes the messages serialised by
    rclpy (`serialized`).
    """

    frame_id: str
    base_frame_id: str
    imu_frame_id: str
    imu_covariances: tuple
    backend: str  # the node process's message backend (`msgs.inherit_backend`)
    ground_truth: bool = True  # make sim/ground_truth/* too (`publish_ground_truth`)
    accelerometer: str = 'sim'  # 'lola': the accelerometer negated (the bridge's parameter)

    def __post_init__(self):
        # the covariances' bytes, the same every cycle (None: not float64[9] arrays, which
        # `serialized` then reports as rosbags does)
        try:
            covariance_cdr = imu_covariance_cdr(self.imu_covariances)
        except (fast_cdr.FastPathError, TypeError, ValueError):
            covariance_cdr = None
        object.__setattr__(self, '_imu_covariance_cdr', covariance_cdr)

    def prepare(self) -> None:
        """Take the backend and compile the writers (the physics process does it at start)."""
        msgs.inherit_backend(self.backend)
        for name in _CYCLE_TYPES:
            msgs.serializer(name)
            msgs.get(name)

    def __call__(self, sample, time_offset_ns: int) -> list[tuple[str, bytes]]:
        """The messages of `sample`, stamped `time_offset_ns` + its time."""
        t_ns = time_offset_ns + int(round(sample.time * _NS))
        if msgs.inherit_backend(self.backend) == 'rosbags':
            try:
                return self.packed(sample, t_ns)
            except fast_cdr.FastPathError:
                pass  # (a big-endian host, or arrays the writer does not take either)
        return self.serialized(sample, t_ns)

    def packed(self, sample, t_ns: int) -> list[tuple[str, bytes]]:
        """The bytes of `sample` stamped `t_ns`, packed from its values (rosbags backend).

        Raises:
            FastPathError: the host is big-endian or an array is not of its field's size.
        """
        if self.accelerometer == 'lola':
            sample = lola_accelerometer(sample)
        sensors, truth = sample.sensors, sample.ground_truth
        covariance_cdr = self._imu_covariance_cdr
        if covariance_cdr is None:
            raise fast_cdr.FastPathError('the imu covariances are not float64[9] arrays')
        out = lola_sensor_cdr(sensors)
        out.append(('imu', imu_cdr(t_ns, self.imu_frame_id, sensors, covariance_cdr)))
        if self.ground_truth:
            frame_id = self.frame_id
            t = t_ns * 1e-9
            out.append((GROUND_TRUTH + 'odom', odometry_cdr(
                t_ns, frame_id, self.base_frame_id, truth.torso_position,
                truth.torso_orientation, truth.torso_linear_velocity,
                truth.torso_angular_velocity)))
            out.append((GROUND_TRUTH + 'com', conversions.com_state_cdr(
                t, frame_id, truth.com_position, truth.com_velocity, truth.com_acceleration)))
            if _has_cop(truth):
                out.append((GROUND_TRUTH + 'cop', conversions.point_stamped_cdr(
                    t, frame_id, truth.cop)))
            out.append((GROUND_TRUTH + 'feet', feet_cdr(t_ns, frame_id, truth)))
        out.append(('joint_states', joint_state_cdr(t_ns, sensors)))
        return out

    def serialized(self, sample, t_ns: int) -> list[tuple[str, bytes]]:
        """The bytes of `sample` stamped `t_ns`: the pure functions' messages, serialised by
        `msgs.serializer` (either backend)."""
        cdr = msgs.serializer
        if self.accelerometer == 'lola':
            sample = lola_accelerometer(sample)
        sensors, truth = sample.sensors, sample.ground_truth
        out = [(topic, bytes(cdr(msgs.type_name(msg))(msg)))
               for topic, msg in lola_sensor_msgs(sensors).items()]
        out.append(('imu', bytes(cdr('sensor_msgs/msg/Imu')(
            imu_msg(t_ns, self.imu_frame_id, sensors, self.imu_covariances)))))
        if self.ground_truth:
            out += self._ground_truth(truth, t_ns)
        out.append(('joint_states', bytes(cdr('sensor_msgs/msg/JointState')(
            joint_state_msg(t_ns, sensors)))))
        return out

    def _ground_truth(self, truth, t_ns: int) -> list[tuple[str, bytes]]:
        """sim/ground_truth/* of the cycle: odom, com, cop (while in contact), feet."""
        cdr = msgs.serializer
        out = []
        t = t_ns * 1e-9
        out.append((GROUND_TRUTH + 'odom', bytes(cdr('nav_msgs/msg/Odometry')(odometry_msg(
            t_ns, self.frame_id, self.base_frame_id, truth.torso_position,
            truth.torso_orientation, truth.torso_linear_velocity,
            truth.torso_angular_velocity)))))
        out.append((GROUND_TRUTH + 'com', bytes(cdr('ismpc/msg/CoMState')(
            conversions.com_state_msg(t, self.frame_id, truth.com_position, truth.com_velocity,
                                      truth.com_acceleration)))))
        if _has_cop(truth):
            out.append((GROUND_TRUTH + 'cop', bytes(cdr('geometry_msgs/msg/PointStamped')(
                conversions.point_stamped_msg(t, self.frame_id, truth.cop)))))
        out.append((GROUND_TRUTH + 'feet', bytes(cdr('geometry_msgs/msg/PoseArray')(
            feet_msg(t_ns, self.frame_id, truth)))))
        return out


def lola_accelerometer(sample):
    """The sample with its accelerometer in LoLA's raw sign: the specific force negated (z
    about -9.81 standing upright), as nao_lola_client forwards it."""
    sensors = dataclasses.replace(sample.sensors, accelerometer=-np.asarray(
        sample.sensors.accelerometer, dtype=float))
    return dataclasses.replace(sample, sensors=sensors)


def _has_cop(truth) -> bool:
    """Whether the cycle has a centre of pressure to publish (in contact, finite)."""
    return truth.cop is not None and all(math.isfinite(v) for v in truth.cop)


class NaoSimBridgeNode:
    """The bridge's logic on a node handle (rclpy's Node or the runtime's)."""

    def __init__(self, node, *, config_cls=None, sim_cls=None):
        """Declare parameters, start the simulator, create the topics and the cycle timer.

        Args:
            node: rclpy Node or ismpc_ros.runtime Node.
            config_cls: simulator configuration class (default NaoSimConfig).
            sim_cls: simulator class (default ismpc_sim_bridge.physics.NaoSim).

        Raises:
            ParameterError: a parameter is out of range, or publish_clock is set on a node that
                runs on sim time.
        """
        if config_cls is None or sim_cls is None:
            default_config, default_sim = _default_sim_classes()
            config_cls = config_cls or default_config
            sim_cls = sim_cls or default_sim
        self.node = node
        self.params = declare_parameters(node, NaoSimBridgeParameters)
        self.config = declare_config_parameters(node, config_cls, SIM_PREFIX)
        watch_parameters(node, NaoSimBridgeParameters, lambda: self.params, self._apply)
        p = self.params
        where = node.get_fully_qualified_name()
        if p.publish_clock and node.get_parameter('use_sim_time').value:
            raise ParameterError(f'{where}: publish_clock needs use_sim_time false (the bridge '
                                 'is the clock; its timer cannot wait on its own /clock)')
        self._log = node.get_logger()
        self._clock = node.get_clock()
        self._cycle_ns = int(round(self.config.lola_cycle * _NS))
        lola = p.accelerometer == 'lola'
        self._imu_covariances = imu_covariances(self.config.angle_noise,
                                                self.config.gyroscope_noise,
                                                self.config.accelerometer_noise,
                                                orientation=not lola)
        encoder = CycleMessages(p.frame_id, p.base_frame_id, p.imu_frame_id,
                                self._imu_covariances, msgs.backend(),
                                p.publish_ground_truth, p.accelerometer)
        in_child = p.physics_process and p.messages_in_physics_process
        self._encoder = None if in_child else encoder  # None: the physics process encodes
        self.sim = PipelinedSim(sim_cls, seed=p.seed, gui=p.gui, config=self.config,
                                process=p.physics_process, encoder=encoder if in_child else None)
        self._reset_requested = False
        self.fallen = False
        self.fall_time = None  # [s] node-clock time of the fall
        self.fall_reason = ''
        self.rejected_commands = 0  # effectors/* messages rejected (LoLA semantics)
        self.last_sample = None  # the SimSample of the last cycle (or of the last reset)
        # invariant: stamp of the sample = self._time_offset_ns + round(sample.time * 1e9)
        self._sim_time_ns = 0  # with publish_clock: the simulated time this node keeps
        self._time_offset_ns = 0
        self._reset_sim(self._now_ns())

        sensor_types = {
            'sensors/joint_positions': 'nao_lola_sensor_msgs/msg/JointPositions',
            'sensors/joint_stiffnesses': 'nao_lola_sensor_msgs/msg/JointStiffnesses',
            'sensors/fsr': 'nao_lola_sensor_msgs/msg/FSR',
            'sensors/accelerometer': 'nao_lola_sensor_msgs/msg/Accelerometer',
            'sensors/gyroscope': 'nao_lola_sensor_msgs/msg/Gyroscope',
            'sensors/angle': 'nao_lola_sensor_msgs/msg/Angle',
        }
        self._pub_clock = (node.create_publisher(msgs.get('rosgraph_msgs/msg/Clock'), '/clock',
                                                 QOS_DEPTH) if p.publish_clock else None)
        self._pub_sensors = {topic: node.create_publisher(msgs.get(type_name), topic, QOS_DEPTH)
                             for topic, type_name in sensor_types.items()}
        self._pub_imu = node.create_publisher(msgs.get('sensor_msgs/msg/Imu'), 'imu', QOS_DEPTH)
        self._pub_joint_states = node.create_publisher(msgs.get('sensor_msgs/msg/JointState'),
                                                       'joint_states', QOS_DEPTH)
        self._pub_true_odom = node.create_publisher(msgs.get('nav_msgs/msg/Odometry'),
                                                    'sim/ground_truth/odom', QOS_DEPTH)
        self._pub_true_com = node.create_publisher(msgs.get('ismpc/msg/CoMState'),
                                                   'sim/ground_truth/com', QOS_DEPTH)
        self._pub_true_cop = node.create_publisher(msgs.get('geometry_msgs/msg/PointStamped'),
                                                   'sim/ground_truth/cop', QOS_DEPTH)
        self._pub_true_feet = node.create_publisher(msgs.get('geometry_msgs/msg/PoseArray'),
                                                    'sim/ground_truth/feet', QOS_DEPTH)
        self._publishers = {**self._pub_sensors, 'imu': self._pub_imu,
                            'joint_states': self._pub_joint_states,
                            GROUND_TRUTH + 'odom': self._pub_true_odom,
                            GROUND_TRUTH + 'com': self._pub_true_com,
                            GROUND_TRUTH + 'cop': self._pub_true_cop,
                            GROUND_TRUTH + 'feet': self._pub_true_feet}
        node.create_subscription(msgs.get('nao_lola_command_msgs/msg/JointPositions'),
                                 'effectors/joint_positions', self._on_joint_positions,
                                 COMMAND_QOS_DEPTH)
        node.create_subscription(msgs.get('nao_lola_command_msgs/msg/JointStiffnesses'),
                                 'effectors/joint_stiffnesses', self._on_joint_stiffnesses,
                                 COMMAND_QOS_DEPTH)
        node.create_subscription(msgs.get('ismpc/msg/Push'), 'sim/push', self._on_push,
                                 QOS_DEPTH)
        node.create_subscription(msgs.get('std_msgs/msg/Empty'), 'sim/reset', self._on_reset,
                                 QOS_DEPTH)
        steps = p.clock_steps if p.publish_clock else 1
        self._clock_step_ns = self._cycle_ns // steps
        if self._clock_step_ns * steps != self._cycle_ns:
            raise ParameterError(f'{where}: clock_steps {steps} does not divide the LoLA cycle '
                                 f'({self._cycle_ns} ns) into whole nanoseconds')
        self._clock_step = 0  # with publish_clock: /clock steps since the last cycle
        # with publish_clock: /clock only on the steps where a cycle or a timer falls
        self._clock_timer_ns = int(round(p.clock_timer_period * _NS)) if p.publish_clock else 0
        if self._clock_timer_ns and self._clock_timer_ns % self._clock_step_ns:
            raise ParameterError(f'{where}: clock_timer_period {p.clock_timer_period} is not a '
                                 f'multiple of the clock step ({self._clock_step_ns} ns)')
        period = self.config.lola_cycle / steps / (p.real_time_factor if p.publish_clock
                                                   else 1.0)
        self._pacer = (WallClockPacer(self._pub_clock, p.wait_for_clock_subscribers, self._log,
                                      self._clock_step_ns * 1e-9, p.real_time_factor,
                                      lambda: self._clock.now().nanoseconds * 1e-9,
                                      max_burst=2 * steps) if p.publish_clock else None)
        self._timer = node.create_timer(period, self._tick)
        self._log.info(f'NAO simulation ready: physics step {self.config.physics_dt * 1e3:g} ms, '
                       f'LoLA cycle {self.config.lola_cycle * 1e3:g} ms, '
                       f'{"GUI" if p.gui else "headless"}, startup {p.startup}, accelerometer '
                       f'{p.accelerometer}')

    def _apply(self, params: NaoSimBridgeParameters) -> None:
        self.params = params

    def close(self) -> None:
        """Disconnect the physics (the node publishes nothing afterwards)."""
        self._timer.cancel()
        self.sim.close()

    def _now_ns(self) -> int:
        if self.params.publish_clock:
            return self._sim_time_ns
        return self._clock.now().nanoseconds

    # --- subscriptions ---------------------------------------------------------------------
    def _on_joint_positions(self, msg) -> None:
        self._command(self.sim.apply_joint_positions, msg.indexes, msg.positions,
                      'effectors/joint_positions')

    def _on_joint_stiffnesses(self, msg) -> None:
        self._command(self.sim.apply_joint_stiffnesses, msg.indexes, msg.stiffnesses,
                      'effectors/joint_stiffnesses')

    def _command(self, apply, indexes, values, topic: str) -> None:
        try:
            apply(np.asarray(indexes, dtype=int), np.asarray(values, dtype=float))
        except (LolaCommandError, TypeError, ValueError) as exc:
            self.rejected_commands += 1
            self._log.error(f'rejected {topic} (nothing applied): {exc}')

    def _on_push(self, msg) -> None:
        frame = msg.header.frame_id
        if frame not in ('', self.params.frame_id):
            self._log.error(f'rejected sim/push: force in frame {frame!r}, expected '
                            f'{self.params.frame_id!r}')
            return
        force = (msg.force.x, msg.force.y, msg.force.z)
        try:
            self.sim.push(force, float(msg.duration), msg.link)
        except ValueError as exc:
            self._log.error(f'rejected sim/push: {exc}')
            return
        self._log.info(f'push {[round(f, 3) for f in force]} N for {msg.duration} s on '
                       f'{msg.link or "torso"}')

    def _on_reset(self, _msg) -> None:
        self._reset_requested = True  # at the start of the next cycle: physics and clock agree

    # --- the LoLA cycle --------------------------------------------------------------------
    def _reset_sim(self, sample_time_ns: int) -> None:
        """Reset the world so that its time 0 is `sample_time_ns` on the node clock."""
        p = self.params
        limp = p.startup == 'limp'
        self.last_sample = self.sim.reset(
            position_xy=(p.initial_x, p.initial_y), yaw=p.initial_yaw,
            stiffness=0.0 if limp else self.config.initial_stiffness, seed=p.seed, hold=limp)
        self._time_offset_ns = sample_time_ns
        self.sim.encoder_context = sample_time_ns  # the stamps of the cycles started from now
        self.fallen = False
        self.fall_time = None
        self.fall_reason = ''

    def _tick(self) -> None:
        """The timer: one LoLA cycle on the runtime's clock; with publish_clock, the clock
        steps that the wall clock asks for (`WallClockPacer`), a cycle at every
        `clock_steps`-th."""
        if not self.params.publish_clock:
            self._cycle()
            return
        timer_ns = self._clock_timer_ns
        for _ in range(self._pacer.steps()):
            self._sim_time_ns += self._clock_step_ns
            self._clock_step += 1
            cycle = self._clock_step == self.params.clock_steps
            if cycle or not timer_ns or self._sim_time_ns % timer_ns == 0:
                # the steps between would wake every node on sim time for nothing: no timer
                # is due there, and the sensors come with the cycles
                clock = msgs.get('rosgraph_msgs/msg/Clock')()
                clock.clock = time_msg_ns(self._sim_time_ns)
                self._pub_clock.publish(clock)
            if cycle:
                self._clock_step = 0
                self._cycle()

    def _cycle(self) -> None:
        now_ns = self._now_ns()
        if self._reset_requested:
            self._reset_requested = False
            self._reset_sim(now_ns - self._cycle_ns)
            self._log.info('sim/reset: the robot stands at the initial pose again')
        sample = self.sim.step_cycle()
        stamp_ns = self._time_offset_ns + int(round(sample.time * _NS))
        if stamp_ns != now_ns:
            # a late wall-clock timer (ROS without publish_clock): stamp with physics time
            self._log.warning(f'the physics is {(now_ns - stamp_ns) * 1e-9:.3f} s behind the '
                              'node clock', throttle_duration_sec=5.0,
                              throttle_time_source_type=self._clock)
        self.last_sample = sample
        if sample.fall.fell and not self.fallen:
            self.fallen = True
            self.fall_time = (self._time_offset_ns + int(round(sample.fall.fall_time * _NS))
                              ) * 1e-9
            self.fall_reason = sample.fall.reason
            self._log.error(f'the robot fell at t = {self.fall_time:.3f} s ({self.fall_reason})')
        self._publish(sample)

    def _publish(self, sample) -> None:
        """Publish the cycle's messages, the bytes `CycleMessages` made of its sample."""
        encoded = (self.sim.encoded if self._encoder is None
                   else self._encoder(sample, self._time_offset_ns))
        publishers = self._publishers
        for topic, data in encoded:
            publishers[topic].publish(data)


def main(args=None) -> int:
    """`ros2 run ismpc nao_sim_bridge --ros-args -p publish_clock:=true -p use_sim_time:=false`."""
    from ismpc_ros.ros.adapter import run_node
    return run_node(NaoSimBridgeNode, NODE_NAME, args)
