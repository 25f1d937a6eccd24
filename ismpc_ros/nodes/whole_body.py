"""`whole_body` node: the kinematic whole-body controller between the planner and the robot.

Subscribes the joint state (`joint_states`, sensor_msgs/JointState by name, or
`sensors/joint_positions`, nao_lola_sensor_msgs/JointPositions in LoLA order: parameter
`joint_input`), the planner's `walk/com_ref` (ismpc/CoMState) and `walk/footsteps`
(ismpc/FootstepPlan), and `sensors/joint_stiffnesses` (only to start the ramp from what the robot
has), `sensors/angle` and `sensors/gyroscope`. On each incoming joint state it runs one step of
:class:`ismpc_core.wholebody.WholeBodyController` and publishes `effectors/joint_positions` and
`effectors/joint_stiffnesses` (nao_lola_command_msgs, reliable), all 25 LoLA indexes. The
IMU's `sensors/angle` (torso roll, pitch) feeds the controller's tilt compensation
(`controller.tilt_compensation_gain`) and the gyro's `sensors/gyroscope` (torso rates) its
ankle roll damper (`controller.ankle_roll_damping`); each is ignored when older than
`max_reference_age`.

Activation (when `autostart` is true: as soon as the robot is measured; or on `activate()`):
the node never commands before it has measured the robot. The stiffness ramp starts only once a
valid joint state has arrived on a running clock, and, when `sensors/joint_stiffnesses` has
arrived too, from the stiffness it reports (waiting up to `stiffness_timeout` after the first
joint state for it, then from `initial_stiffness`, with a warning): a robot standing stiff is
never dropped to a limp start value. The measured posture is held during the ramp; only then
does the controller command motion, the CoM height going from the measured one to the
planner's over `height_settle_duration`. Under ROS (`ros2 run ismpc whole_body`) it is a
managed (lifecycle) node, see `ismpc_ros.ros.adapter.run_lifecycle_node`: configure builds it,
activate arms the ramp (started as above), deactivate stops commanding; with `autostart` true
it configures itself and takes the activate transition when the robot is measured.

Readiness: `walk/ready` (std_msgs/Bool, reliable, transient local: a late subscriber gets the
last value) is true once the start-up is done (the ramp, then the height blend over, and a
tracking step that does not hold), false before, after a fall and after `~/reset`,
deactivate or activate until the robot stands again; published on each change (false at
start). The gait planner walks on cmd_vel only while it is true (its `wait_for_ready`).

`~/reset` (std_srvs/Trigger) re-synchronises the node with the measured robot without a
restart: any hold and the fall latch are dropped, the controller forgets its internal
configuration and foot schedule (the next tracking step re-anchors to the measured joints and
the plan's support), and an active node ramps again as on activation: from the stiffness the
robot reports, holding the posture measured then, then the CoM height from the measured one.
The lifecycle transitions do the same: activate re-synchronises, deactivate stops commanding
and forgets (a later activate starts from the measured robot).

After a fall: when the IMU's `sensors/angle` tilts the torso z axis from vertical by more than
`fall_tilt` (acos(cos(roll) cos(pitch))), the node commands `fall_stiffness` on every joint
(and the measured joints as positions, so that nothing jumps when the stiffness returns) instead
of tracking, until `~/reset` (or a re-activation); the fall is logged once and `last_status`
is `WholeBodyStatus.HOLD_FALLEN`.

Bad input never raises: a NaN or malformed joint state, no reference yet, a reference older than
`max_reference_age` or stamped more than `future_stamp_tolerance` after the node clock
(walk/com_ref or walk/footsteps stamp), a finite but absurd reference (a CoM velocity above
`max_com_speed`, a CoM farther than `max_com_distance` from the support footstep), a malformed
plan or a footstep outside the reachable region -> the safe posture (the last command; before
any, the measured joints) is published and the reason logged, each reason kind at most once per
second (sim time; a cause the node finds in the reference is not reported again as the
controller's hold).

A step not taken: a plan that puts a foot the controller has on the ground elsewhere (the plan
went on while this node stalled in double support) is refused (HOLD_UNREACHABLE_FOOTSTEP); while
it is, the node publishes `walk/contacts` (ismpc/FootstepPlan: both soles where it has them, in
the plan's frame; a foot in the air is put down where it is) and `walk/contacts_com` (the held
posture's CoM there, at rest), from which the planner restarts standing; the next plan fits.

Timing: `walk/com_ref` carries the CoM for stamp + `reference_lead` (the planner's t_k + delta);
the controller extrapolates it with its velocity to each control instant.

A late controller (its process stalled or starved; the joint states came on): the joint state
that triggers a control cycle is subscribed with depth 1 (`JOINT_QOS_DEPTH`), so the node
commands once from the newest measurement. With the suite's depth 10 it ran a control cycle,
an IK solve of ~2 ms each, for every queued one, each aimed at the same instant, and came later
still.

Through a stall of the planner (or of the estimator it plans from) the node follows the last
plan: when `walk/com_ref` is older than `max_reference_age` but the planner's
`walk/com_prediction` (nav_msgs/Path, the CoM over its horizon, 0.5 s) published with it
reaches the control instant, the CoM reference is that prediction there (linear between its
samples, the velocity their slope) and the footsteps are the last plan's, whose swing timing is
absolute. The walk goes on as planned for up to the horizon; a fresh plan takes over without a
jump (it starts from the same prediction when the robot followed it). Beyond the horizon it
holds the posture (HOLD_STALE_REFERENCE), as before. `follow_prediction` false: hold at once.
"""

from dataclasses import dataclass
import math

import numpy as np

from ismpc_core.types import Phase
from ismpc_core.wholebody import (
    LOLA_JOINT_NAMES,
    HeightBlend,
    RobotModel,
    StiffnessRamp,
    WholeBodyConfig,
    WholeBodyController,
    WholeBodyReference,
    WholeBodyStatus,
)
from ismpc_ros.nodes import QOS_DEPTH, clock_lags, latched_qos
from ismpc_ros.params.declaration import (
    declare_config_parameters,
    declare_parameters,
    parameter,
    watch_parameters,
)
from ismpc_ros.wire import conversions, msgs

NODE_NAME = 'whole_body'
CONTROLLER_PREFIX = 'controller.'
NUM_JOINTS = len(LOLA_JOINT_NAMES)
REPORT_PERIOD = 1.0  # [s] repeated hold reasons are logged at most this often
JOINT_QOS_DEPTH = 1  # the joint state that triggers a cycle: the newest only (docstring)
_INDEXES = np.arange(NUM_JOINTS, dtype=np.uint8)
_LOLA_NAMES = list(LOLA_JOINT_NAMES)
_LOLA_INDEX = {name: k for k, name in enumerate(LOLA_JOINT_NAMES)}


@dataclass(frozen=True)
class WholeBodyNodeParameters:
    """The node's own parameters (the controller's are `controller.*`)."""

    joint_input: str = parameter(
        'joint_states', 'joint state topic: joint_states (by name) or sensors/joint_positions '
        '(LoLA order)', choices=('joint_states', 'sensors/joint_positions'), read_only=True)
    max_reference_age: float = parameter(
        0.05, 'a walk/com_ref or walk/footsteps older than this is stale: hold [s]',
        minimum=0.001, maximum=10.0)
    reference_lead: float = parameter(
        0.01, 'walk/com_ref holds the CoM for its stamp plus this (planner delta) [s]',
        minimum=0.0, maximum=0.1)
    future_stamp_tolerance: float = parameter(
        0.1, 'a walk/com_ref or walk/footsteps stamped later than the node clock by more than '
        'this is from another clock: hold [s]', minimum=0.0, maximum=1.0)
    max_com_speed: float = parameter(
        10.0, 'a walk/com_ref velocity faster than this is not a plan: hold [m/s]',
        minimum=0.01, maximum=1000.0)
    max_com_distance: float = parameter(
        10.0, 'a walk/com_ref farther than this from the support footstep is not a plan: '
        'hold [m]', minimum=0.01, maximum=1000.0)
    stiffness: float = parameter(1.0, 'joint stiffness while walking', minimum=0.0,
                                 maximum=1.0, read_only=True)
    initial_stiffness: float = parameter(
        0.0, 'ramp start when sensors/joint_stiffnesses was not received', minimum=0.0,
        maximum=1.0, read_only=True)
    ramp_duration: float = parameter(
        1.0, 'duration of a full (0 to 1) stiffness ramp on activation; a smaller change takes '
        'proportionally less, none when the robot has the walking stiffness already [s]',
        minimum=0.01, maximum=10.0, read_only=True)
    height_settle_duration: float = parameter(
        1.0, 'after the ramp, the CoM height goes from the measured to the planned one over '
        'this [s]', minimum=0.01, maximum=10.0, read_only=True)
    stiffness_timeout: float = parameter(
        0.1, 'after the first valid joint state, wait this long for sensors/joint_stiffnesses '
        'before ramping from initial_stiffness [s]', minimum=0.0, maximum=10.0, read_only=True)
    autostart: bool = parameter(True, 'activate as soon as the robot is measured',
                                read_only=True)
    follow_prediction: bool = parameter(
        True, 'a stale walk/com_ref: follow the last walk/com_prediction while it reaches '
        '(a planner or estimator stall), instead of holding the posture at once')
    fall_tilt: float = parameter(
        0.5, 'torso tilt of the IMU (sensors/angle: the torso z axis from vertical) beyond '
        'which the robot has fallen: command fall_stiffness until ~/reset [rad]',
        minimum=0.05, maximum=3.1416)
    fall_stiffness: float = parameter(
        0.0, 'joint stiffness commanded after a fall (until ~/reset)', minimum=0.0,
        maximum=1.0)
    urdf: str = parameter('', "robot URDF (empty: the suite's NAO model)", read_only=True)


# --- pure conversions (message <-> arrays) ------------------------------------------------------
def joint_positions_from_joint_state(msg) -> np.ndarray:
    """25 joint positions in LoLA order from a sensor_msgs/JointState (by name).

    Missing joints, a name/position length mismatch or non-finite values give NaN entries (the
    controller then holds); extra names (e.g. RHipYawPitch) are ignored.
    """
    names, positions = list(msg.name), np.asarray(msg.position, dtype=float).reshape(-1)
    if len(names) == positions.size and names == _LOLA_NAMES:
        return positions.copy()  # the bridge's order: the names are the indexes
    out = np.full(NUM_JOINTS, np.nan)
    if len(names) != positions.size:
        return out
    for name, value in zip(names, positions):
        k = _LOLA_INDEX.get(name)
        if k is not None:
            out[k] = value
    return out


def joint_positions_from_lola(msg) -> np.ndarray:
    """25 joint positions from nao_lola_sensor_msgs/JointPositions (NaN if misshaped)."""
    values = np.asarray(msg.positions, dtype=float).reshape(-1)
    return values if values.size == NUM_JOINTS else np.full(NUM_JOINTS, np.nan)


def lola_positions_msg(positions) -> object:
    """nao_lola_command_msgs/JointPositions for all 25 indexes [rad]."""
    return msgs.constructor('nao_lola_command_msgs/msg/JointPositions')(
        _INDEXES.copy(), np.asarray(positions, dtype=np.float32).reshape(-1))


def lola_stiffnesses_msg(stiffness: float) -> object:
    """nao_lola_command_msgs/JointStiffnesses: the same stiffness on all 25 indexes."""
    return msgs.constructor('nao_lola_command_msgs/msg/JointStiffnesses')(
        _INDEXES.copy(), np.full(NUM_JOINTS, stiffness, dtype=np.float32))


def reference_from_msgs(com_ref, footsteps, reference_lead: float,
                        com_state=None) -> WholeBodyReference:
    """The controller's reference from the latest walk/com_ref and walk/footsteps.

    Its time is the older of the two stamps (that is the age the staleness check sees); the CoM
    is moved back along its velocity from stamp + reference_lead to that time. `com_state`:
    `conversions.com_state_arrays(com_ref)` when the caller has it already.

    Raises:
        StateError: a footstep time is NaN (from the conversions).
    """
    com_time = conversions.time_from_msg(com_ref.header.stamp)
    plan_time = conversions.time_from_msg(footsteps.header.stamp)
    position, velocity = com_state[:2] if com_state is not None else \
        conversions.com_state_arrays(com_ref)[:2]
    time = min(com_time, plan_time)
    position = position - velocity * (com_time + reference_lead - time)
    steps = tuple(conversions.footstep_from_msg(step) for step in footsteps.steps)
    return WholeBodyReference(time, position, velocity, steps)


class WholeBodyNode:
    """The node's logic on a node handle (rclpy's Node or the runtime's)."""

    def __init__(self, node, *, model: RobotModel | None = None):
        """Declare parameters, load the model, build the controller, create the topics.

        Args:
            node: rclpy Node or ismpc_ros.runtime Node.
            model: robot model (default: from the `urdf` parameter or the suite's NAO).

        Raises:
            ParameterError: a parameter is out of range or inconsistent.
        """
        self.node = node
        self.params = declare_parameters(node, WholeBodyNodeParameters)
        self.config = declare_config_parameters(node, WholeBodyConfig, CONTROLLER_PREFIX)
        watch_parameters(node, WholeBodyNodeParameters, lambda: self.params, self._apply)
        if model is None:
            path = self.params.urdf
            if not path:
                from ismpc_sim_bridge import model as nao
                path = nao.urdf_path()
            model = RobotModel.from_urdf(path)
        self.controller = WholeBodyController(model, self._controller_config())
        self.ramp = StiffnessRamp(duration=self.params.ramp_duration,
                                  target=self.params.stiffness)
        self.height = HeightBlend(self.params.height_settle_duration)
        self._log = node.get_logger()
        self._clock = node.get_clock()
        self._com_ref = None
        self._footsteps = None
        self._prediction = None  # (stamp [s], times (n,), xy (n, 2)) of walk/com_prediction
        self._last_control = -math.inf  # [s] node time of the last tracking step
        self._measured_stiffness = None
        self._stiffness_msg = None      # (stiffness, its message) of `_walking_stiffnesses`
        self._angle = None
        self._gyro = None
        self._hold_posture = None
        self._ramp_started = False
        self._ramp_finished = False
        self._first_measured = None     # [s] node time of the first valid joint state
        self._sample_ns = 0             # the last joint_states stamp [ns] (see _now)
        self.activation_request = None  # lifecycle: called instead of activate() (autostart)
        self._holding_kind = None
        self._reported = {}             # reason kind -> [s] node time it was last logged
        self._reference_reported = False  # this cycle's reference problem was reported
        self.fallen = ''                # why the robot is taken as fallen ('' = it is not)
        self.active = False
        self.last_command = None
        self.last_status = None

        self._pub_positions = node.create_publisher(
            msgs.get('nao_lola_command_msgs/msg/JointPositions'), 'effectors/joint_positions',
            QOS_DEPTH)
        self._pub_stiffnesses = node.create_publisher(
            msgs.get('nao_lola_command_msgs/msg/JointStiffnesses'),
            'effectors/joint_stiffnesses', QOS_DEPTH)
        if self.params.joint_input == 'joint_states':
            node.create_subscription(msgs.get('sensor_msgs/msg/JointState'), 'joint_states',
                                     self._on_joint_state, JOINT_QOS_DEPTH)
        else:
            node.create_subscription(msgs.get('nao_lola_sensor_msgs/msg/JointPositions'),
                                     'sensors/joint_positions', self._on_lola_positions,
                                     JOINT_QOS_DEPTH)
        node.create_subscription(msgs.get('nao_lola_sensor_msgs/msg/JointStiffnesses'),
                                 'sensors/joint_stiffnesses', self._on_stiffnesses, QOS_DEPTH)
        node.create_subscription(msgs.get('nao_lola_sensor_msgs/msg/Angle'), 'sensors/angle',
                                 self._on_angle, QOS_DEPTH)
        node.create_subscription(msgs.get('nao_lola_sensor_msgs/msg/Gyroscope'),
                                 'sensors/gyroscope', self._on_gyro, QOS_DEPTH)
        com_state = msgs.get('ismpc/msg/CoMState')
        node.create_subscription(com_state, 'walk/com_ref', self._on_com_ref, QOS_DEPTH)
        node.create_subscription(msgs.get('ismpc/msg/FootstepPlan'), 'walk/footsteps',
                                 self._on_footsteps, QOS_DEPTH)
        node.create_subscription(msgs.get('nav_msgs/msg/Path'), 'walk/com_prediction',
                                 self._on_com_prediction, QOS_DEPTH)
        self._reset_service = node.create_service(msgs.service('std_srvs/srv/Trigger'),
                                                  '~/reset', self._on_reset)
        # the soles where the controller stands, published only while it refuses a plan
        # that has a grounded foot elsewhere (module docstring: a step not taken)
        self._pub_contacts = node.create_publisher(msgs.get('ismpc/msg/FootstepPlan'),
                                                   'walk/contacts', QOS_DEPTH)
        # and the CoM of the posture it holds there, in the same frame
        self._pub_contacts_com = node.create_publisher(msgs.get('ismpc/msg/CoMState'),
                                                       'walk/contacts_com', QOS_DEPTH)
        self._ready_msg = msgs.get('std_msgs/msg/Bool')
        self._pub_ready = node.create_publisher(self._ready_msg, 'walk/ready', latched_qos(node))
        self.ready = None
        self._set_ready(False)

    def _set_ready(self, ready: bool) -> None:
        """walk/ready on a change (module docstring)."""
        if ready == self.ready:
            return
        self.ready = ready
        self._pub_ready.publish(self._ready_msg(data=ready))
        if ready:
            self._log.info('standing at the walking height, tracking the plan: ready to walk '
                           '(walk/ready true)')

    def _controller_config(self) -> WholeBodyConfig:
        # the node checks the age itself (reference time = the older stamp), same limit
        return WholeBodyConfig(**{**self.config.__dict__,
                                  'max_reference_age': self.params.max_reference_age})

    def _apply(self, params: WholeBodyNodeParameters) -> None:
        self.params = params
        self.controller.config = self._controller_config()

    # --- inputs ----------------------------------------------------------------------------------
    def _on_com_ref(self, msg) -> None:
        self._com_ref = msg

    def _on_footsteps(self, msg) -> None:
        self._footsteps = msg

    def _on_com_prediction(self, msg) -> None:
        try:
            self._prediction = conversions.path_samples(msg)
        except (AttributeError, TypeError, ValueError):
            self._prediction = None  # a malformed path is no plan to follow

    def _on_stiffnesses(self, msg) -> None:
        values = np.asarray(msg.stiffnesses, dtype=float)
        if values.size and np.isfinite(values).all():
            # (np.clip's float, without its wrapper: on every message of a LoLA cycle)
            self._measured_stiffness = min(1.0, max(0.0, float(values.min())))

    def _on_angle(self, msg) -> None:
        # no header on sensors/*: the arrival time stamps it
        self._angle = (np.array([msg.x, msg.y], dtype=float), self._now())

    def _on_gyro(self, msg) -> None:
        self._gyro = (np.array([msg.x, msg.y, msg.z], dtype=float), self._now())

    def _tilt(self, now: float):
        """Torso (roll, pitch) for the tilt compensation, None when missing or old."""
        return self._fresh(self._angle, now)

    def _rate(self, now: float):
        """Torso angular velocity for the ankle roll damper, None when missing or old."""
        return self._fresh(self._gyro, now)

    def _fresh(self, sample, now: float):
        if sample is None or now - sample[1] > self.params.max_reference_age:
            return None
        return sample[0]

    def _on_joint_state(self, msg) -> None:
        try:
            self._sample_ns = conversions.stamp_ns(msg.header)
        except (AttributeError, TypeError, ValueError, OverflowError):
            pass  # (a malformed stamp: the joints' own check reports the message)
        self._control(joint_positions_from_joint_state(msg))

    def _on_lola_positions(self, msg) -> None:
        self._control(joint_positions_from_lola(msg))

    # --- activation ------------------------------------------------------------------------------
    def manual_activation(self) -> None:
        """From now on only activate() starts the ramp (a lifecycle node drives it)."""
        import dataclasses
        self.params = dataclasses.replace(self.params, autostart=False)

    def deactivate(self) -> None:
        """Stop commanding (LoLA keeps the last posture) and forget (`reset`); activate()
        ramps again from the measured robot."""
        self.active = False
        self._resynchronise()
        self._log.info('deactivated: no more commands, the robot keeps the last posture')

    def activate(self) -> None:
        """Re-synchronise (`reset`) and arm the stiffness ramp: it starts on the next joint
        state that measures the robot (see the module docstring), holding the posture
        measured then."""
        self._resynchronise()
        self.active = True
        self._log.info('activated: the stiffness ramp starts once the robot is measured')

    def reset(self) -> None:
        """`~/reset`: re-synchronise with the measured robot (module docstring); an active
        node ramps again from the measured stiffness and posture, an inactive one stays so."""
        was_fallen = self.fallen
        self._resynchronise()
        if was_fallen:
            self._log.info(f'reset: clearing the fall ({was_fallen})')
        self._log.info('reset: re-reading the measured robot' + (
            ', ramping again once it is measured' if self.active else ' (inactive)'))

    def _resynchronise(self) -> None:
        self.controller.reset()
        self.height = HeightBlend(self.params.height_settle_duration)
        self._hold_posture = None      # hold the posture measured at the next ramp
        self._ramp_started = False
        self._ramp_finished = False
        self._holding_kind = None
        self._reported.clear()
        self.fallen = ''
        self._prediction = None  # a plan from before the reset is not followed
        self._set_ready(False)

    def _on_reset(self, request, response):
        del request
        self.reset()
        response.success = True
        response.message = ('re-synchronised: ramping from the measured stiffness and posture '
                            'once the robot is measured' if self.active else
                            're-synchronised; inactive: nothing is commanded until activate')
        return response

    def _measured_enough(self, now: float) -> float | None:
        """The ramp's start stiffness once the robot is measured well enough, else None."""
        if self._measured_stiffness is not None:
            return self._measured_stiffness
        if now - self._first_measured < self.params.stiffness_timeout - 1e-9:
            return None
        self._report('no_stiffness', 'no sensors/joint_stiffnesses within '
                     f'{self.params.stiffness_timeout:.2f} s of the first joint state: ramping '
                     f'from initial_stiffness {self.params.initial_stiffness:.2f}')
        return self.params.initial_stiffness

    def _start_ramp(self, now: float, initial: float, measured: np.ndarray) -> None:
        self.ramp.start(now, initial=initial)
        self._hold_posture = self.controller.model.clamp(measured)
        self._ramp_started = True
        self._log.info(f'ramping: stiffness {initial:.2f} -> {self.params.stiffness:.2f} '
                       f'over {self.params.ramp_duration:.2f} s, holding the measured posture')

    def _now(self) -> float:
        """The node's time [s]. On sim time, at least the last joint state's stamp: after a
        stall of this process the joint states (reliable) are delivered before the next
        /clock (best effort, depth 1: those sent meanwhile are lost), and the clock still
        read the time the stall began (0.3 s old): the controller aimed at a past instant
        and took the fresh plan for one from the future (`future_stamp_tolerance`: held).
        The plant stamps each joint state with the sim time it was measured at, so the
        stamp is never ahead of sim time; one more than `STALE_CLOCK_LIMIT_NS` ahead is not this
        (a simulation restarted from 0 s). On the wall clock (the robot) the clock alone."""
        now = self._clock.now().nanoseconds
        if clock_lags(self._clock, self._sample_ns - now):
            now = self._sample_ns
        return now * 1e-9

    # --- control ---------------------------------------------------------------------------------
    def _control(self, measured: np.ndarray) -> None:
        now = self._now()
        valid = measured.shape == (NUM_JOINTS,) and bool(np.isfinite(measured).all())
        if not self._ramp_started:
            # nothing is commanded before the robot is measured: a valid joint state on a
            # running clock (under rclpy, sim time reads 0 until /clock arrives) and its
            # stiffness
            if not valid or (now <= 0.0 and getattr(self._clock, 'ros_time_is_active', False)):
                if not valid:
                    self._report('invalid_joints', 'not activating: the joint state is not '
                                 f'{NUM_JOINTS} finite values')
                return
            if self._first_measured is None:
                self._first_measured = now
            initial = self._measured_enough(now)
            if initial is None:
                return
            if not self.active:
                if not self.params.autostart:
                    return
                if self.activation_request is not None:
                    self.activation_request()  # the lifecycle transition calls activate()
                else:
                    self.activate()
                if not self.active:
                    return
            self._start_ramp(now, initial, measured)
        if not self.active:
            return
        if self.fallen or self._falling(now):
            self._command_fallen(measured if valid else None)
            return
        if not self.ramp.done(now):
            self._pub_stiffnesses.publish(lola_stiffnesses_msg(self.ramp.value(now)))
            self._pub_positions.publish(lola_positions_msg(self._hold_posture))
            self.last_command = self._hold_posture.copy()
            return
        self._reference_reported = False
        reference = self._reference(now)
        self._last_control = now
        if not self._ramp_finished:
            # a hold before the first tracking step keeps the ramp's posture
            self._ramp_finished = True
            if self._hold_posture is not None:
                self.controller.hold_posture(self._hold_posture)
        if valid and not self.height.started:
            left, right, com = self.controller.model.soles_and_com_in_torso(measured)
            self.height.start(now, com[2] - min(left[2, 3], right[2, 3]))
        command = self.controller.step(measured, reference, now, torso_tilt=self._tilt(now),
                                       torso_rate=self._rate(now))
        joints = command.joint_positions
        self.last_status = command.status
        self.last_command = np.asarray(joints, dtype=float).copy()
        self._pub_stiffnesses.publish(self._walking_stiffnesses())
        self._pub_positions.publish(lola_positions_msg(joints))
        if command.status is WholeBodyStatus.HOLD_UNREACHABLE_FOOTSTEP and \
                self.controller.step_not_taken:
            self._publish_contacts(now, command.com_position)
        if command.status.holding:
            if not self._reference_reported:  # (a reference problem is said once, above)
                self._report(command.status.name, f'holding the posture '
                             f'({command.status.name}): {command.message}')
        else:
            if self._holding_kind is not None:
                self._log.info('tracking the planner again')
                self._holding_kind = None
            if not self.ready and self.height.done(reference.time):
                self._set_ready(True)
            if command.status is WholeBodyStatus.TRACKING_ERROR:
                self._log.warning(command.message, throttle_duration_sec=1.0,
                                  throttle_time_source_type=self._clock)

    def _publish_contacts(self, now: float, com) -> None:
        """walk/contacts: the soles where the controller has them (the plan's frame), both on
        the ground, so that the planner re-plans from them (gait_planner: a step that was
        not taken). A foot in the air (this node stalled mid-swing while the plan went on)
        is put down where it is first (`WholeBodyController.ground_feet`)."""
        contacts = self.controller.contacts()
        if contacts is not None and not all(grounded for _, _, grounded in contacts.values()):
            self.controller.ground_feet()
            contacts = self.controller.contacts()
        if contacts is None:
            return
        soles = {side: (float(p[0]), float(p[1]), yaw) for side, (p, yaw, _) in contacts.items()}
        since = {side: (now, math.inf) for side in contacts}
        plan = self._footsteps  # (in the plan's frame: its frame id)
        frame = getattr(getattr(plan, 'header', None), 'frame_id', '') or 'odom'
        self._pub_contacts.publish(conversions.feet_msg(now, frame, int(Phase.DOUBLE_STANCE),
                                                        soles, since))
        com = np.asarray(com, dtype=float).reshape(-1)
        if com.size == 3 and np.all(np.isfinite(com)):  # the held posture's CoM, at rest
            self._pub_contacts_com.publish(conversions.com_state_msg(now, frame, com,
                                                                     [0.0, 0.0, 0.0]))

    def _falling(self, now: float) -> bool:
        """Whether the IMU says the robot has fallen now (and latch it)."""
        angle = self._tilt(now)
        if angle is None:
            return False
        tilt = conversions.tilt_of_roll_pitch(angle[0], angle[1])
        if not tilt > self.params.fall_tilt:  # (NaN: no)
            return False
        self.fallen = f'torso tilt {tilt:.2f} rad > fall_tilt {self.params.fall_tilt:.2f} rad'
        self._log.error(f'the robot has fallen ({self.fallen}): stiffness '
                        f'{self.params.fall_stiffness:.2f} until ~/reset')
        self._set_ready(False)
        return True

    def _command_fallen(self, measured) -> None:
        """After a fall: the fall stiffness, and the measured joints as positions (the last
        command when the joint state is not valid)."""
        if measured is not None:
            joints = self.controller.model.clamp(measured)
        elif self.last_command is not None:
            joints = self.last_command
        else:
            return  # nothing measured, nothing commanded: nothing to hold
        self.last_status = WholeBodyStatus.HOLD_FALLEN
        self._pub_stiffnesses.publish(lola_stiffnesses_msg(self.params.fall_stiffness))
        self._pub_positions.publish(lola_positions_msg(joints))
        self.last_command = np.asarray(joints, dtype=float).copy()

    def _walking_stiffnesses(self):
        """The effectors/joint_stiffnesses message of `stiffness`, built once: publishing
        serialises it (under rclpy and the runtime alike), so the same one serves each cycle."""
        stiffness = self.params.stiffness
        if self._stiffness_msg is None or self._stiffness_msg[0] != stiffness:
            self._stiffness_msg = (stiffness, lola_stiffnesses_msg(stiffness))
        return self._stiffness_msg[1]

    def _reference(self, now: float) -> WholeBodyReference | None:
        if self._com_ref is None or self._footsteps is None:
            return None
        try:
            com_state = conversions.com_state_arrays(self._com_ref)
            problem = self._implausible(now, com_state)
            if problem:
                self._report('implausible_reference', f'holding the posture: {problem}')
                self._reference_reported = True
                return _invalid_reference(now)
            reference = reference_from_msgs(self._com_ref, self._footsteps,
                                            self.params.reference_lead, com_state)
            if now - reference.time > self.params.max_reference_age and \
                    self.params.follow_prediction and \
                    now - self._last_control <= self.params.max_reference_age:
                # (only when this node ran on while the plan stopped coming: after a stall of
                # its own, the plan's messages are queued behind the joint states, not late)
                reference = self._predicted(now, reference)
            position, velocity = self.height.apply(reference.time, reference.com_position,
                                                   reference.com_velocity)
            return WholeBodyReference(reference.time, position, velocity, reference.footsteps)
        except Exception as exc:  # noqa: BLE001 - a bad message must not stop the controller
            self._report('bad_reference', f'cannot read the planner reference: {exc}')
            self._reference_reported = True
            return _invalid_reference(now)

    def _predicted(self, now: float, reference: WholeBodyReference) -> WholeBodyReference:
        """The stale `reference` replaced by the last plan's CoM prediction at `now`, when
        that prediction was published with the latest walk/com_ref and reaches `now` (see
        the module docstring); else `reference` as it is (the controller then holds)."""
        prediction = self._prediction
        if prediction is None:
            return reference
        stamp, times, xy = prediction
        if abs(stamp - conversions.time_from_msg(self._com_ref.header.stamp)) > 1e-6 or \
                not times[0] - 1e-9 <= now <= times[-1]:
            return reference
        i = int(np.clip(np.searchsorted(times, now), 1, times.size - 1))
        span = times[i] - times[i - 1]
        slope = (xy[i] - xy[i - 1]) / span
        position = xy[i - 1] + slope * (now - times[i - 1])
        z = float(reference.com_position[2])
        self._log.warning(f'following the last plan: walk/com_ref is {now - reference.time:.3f}'
                          f' s old (its prediction reaches {times[-1] - now:.2f} s further)',
                          throttle_duration_sec=REPORT_PERIOD,
                          throttle_time_source_type=self._clock)
        return WholeBodyReference(now, np.array([position[0], position[1], z]),
                                  np.array([slope[0], slope[1], 0.0]), reference.footsteps)

    def _implausible(self, now: float, com_state) -> str:
        """Why the latest reference is not one to track ('' = it is): a stamp from the
        future, a non-finite value anywhere in it, or a finite but physically absurd CoM.
        `com_state`: `conversions.com_state_arrays` of the latest walk/com_ref."""
        p = self.params
        for name, msg in (('walk/com_ref', self._com_ref), ('walk/footsteps', self._footsteps)):
            ahead = conversions.time_from_msg(msg.header.stamp) - now
            if now > 0.0 and ahead > p.future_stamp_tolerance:  # (0: no /clock yet)
                return (f'{name} is stamped {ahead:.3f} s after the node clock (> '
                        f'future_stamp_tolerance {p.future_stamp_tolerance} s): clocks disagree')
        position, velocity, _ = com_state
        if not all(math.isfinite(x) for v in com_state for x in v.tolist()):
            return 'walk/com_ref has non-finite values'
        isfinite = math.isfinite
        for i, step in enumerate(self._footsteps.steps):
            pose = step.pose
            values = (pose.position.x, pose.position.y, pose.position.z, pose.orientation.x,
                      pose.orientation.y, pose.orientation.z, pose.orientation.w)
            if not all(map(isfinite, values)):
                return f'walk/footsteps step {i} has non-finite values'
        speed = math.hypot(*velocity)  # (no overflow warning at 1e300)
        if speed > p.max_com_speed:  # NaN compares false: the controller rejects it
            return (f'walk/com_ref velocity {speed:.3g} m/s is above max_com_speed '
                    f'{p.max_com_speed} m/s')
        if self._footsteps.steps:
            foot = self._footsteps.steps[0].pose.position
            distance = math.hypot(position[0] - foot.x, position[1] - foot.y)
            if distance > p.max_com_distance:
                return (f'walk/com_ref is {distance:.3g} m from the support footstep (> '
                        f'max_com_distance {p.max_com_distance} m)')
        return ''

    def _report(self, kind: str, text: str) -> None:
        """Warn at most once per `REPORT_PERIOD` per reason kind (sim time): two causes that
        alternate cycle by cycle are each said once a second, not every cycle."""
        now = self._now()
        self._holding_kind = kind
        last = self._reported.get(kind)
        if last is not None and 0.0 <= now - last < REPORT_PERIOD:
            return
        self._reported[kind] = now
        self._log.warning(text)

    @property
    def phase(self) -> Phase | None:
        """Support phase of the last tracking step (None before)."""
        return self.controller.phase


def _invalid_reference(now: float) -> WholeBodyReference:
    """A reference the controller rejects as malformed (so it holds and says why)."""
    return WholeBodyReference(now, np.full(3, math.nan), np.zeros(3), ())


def main(args=None) -> int:
    """`ros2 run ismpc whole_body`."""
    from ismpc_ros.ros.adapter import run_lifecycle_node
    return run_lifecycle_node(WholeBodyNode, NODE_NAME, args)
