"""`gait_planner` node: the IS-MPC gait planner behind the suite's topics.

Subscribes `cmd_vel` (geometry_msgs/Twist), `walk/com_state` (ismpc/CoMState), `walk/feet`
(ismpc/FootstepPlan, the estimator's measured feet: with `planner.anchor_distance` the support
is re-anchored on them, `ismpc_core.gait.GaitSchedule.anchor`), `walk/contacts`
(ismpc/FootstepPlan, whole_body's soles while it refuses a plan: re-planned standing on them,
`_replan_from_contacts`), `odom` (nav_msgs/Odometry, the
estimator's torso pose) and `sensors/angle` (nao_lola_sensor_msgs/Angle, the IMU's torso roll
and pitch); a timer of
`planner.sampling_period` on the node clock runs one planner step and publishes `walk/com_ref`,
`walk/zmp_ref`, `walk/footsteps`, `walk/com_prediction`, `walk/zmp_prediction` and
`walk/mpc_status`, every tick. Without a fresh state estimate (none yet, older than
`state_timeout`, stamped more than `future_stamp_tolerance` after the node's clock, not
finite, or beyond any physical bound: faster than `max_com_speed` or farther than
`max_com_distance` from the CoM it planned last) it does not plan blindly: it publishes only
`walk/mpc_status` with status NO_STATE, and warns at most once per second (during its first
second, before any estimate has arrived, it only logs once at INFO that it is waiting: the
estimator starts after it). Once it has planned, an estimate that is only late (older than
`state_timeout`, not older than `prediction_timeout`: a stalled estimator) is planned through:
the QP runs from the planner's own prediction, status INACCURATE ("predicting"), so the
controller keeps a plan; beyond `prediction_timeout` it stops in place (a zero command, the
normal stop, status STOPPED) until estimates return (docs/stalls.md). Both that stop and the
cmd_vel timeout's are urgent (`GaitPlanner.step(..., urgent=True)`): their closing step may
land staggered (`planner.stop_stagger`, `planner.stagger_stops`) to stand a step sooner.

The command (docs/commands-and-recovery.md): `cmd_vel` is saturated by the planner's limits
(`planner.max_*_velocity`, `planner.max_yaw_rate`) jointly (`velocity_limit_exponent`: the
corners of the per-axis box are not walkable), and the reference of each tick moves towards
it within `max_linear_acceleration`, `max_angular_acceleration` (speeding up) and
`max_linear_deceleration`, `max_angular_deceleration` (slowing down; 0 = no limit). After
`cmd_vel_timeout` without a valid cmd_vel (a silent or crashed teleop) the command is zero:
the planner's stop (an urgent one, above). A cmd_vel with a NaN or infinite component is
ignored (it does not count as a command). `ismpc_core.command.CommandShaper` does all this.

The heading the planner corrects towards the command (`planner.heading_feedback_gain`) is the
torso yaw of the estimator's `odom` (nav_msgs/Odometry), when one no older than `state_timeout`
has arrived; without it the planner plans without the correction.

After a fall: when the torso tilt of the IMU's `sensors/angle` (the angle of the torso z axis
from vertical, acos(cos(roll) cos(pitch)); no older than `state_timeout`) exceeds `fall_tilt`,
the planner stops planning: it publishes only `walk/mpc_status` with status FALLEN, every
tick, until `~/reset`; the fall is logged once. (The estimator's `odom` tilt is not used: it
glitches by 0.25 rad for a few samples at a support switch when the robot rocks, where the
IMU's angle follows the true torso within 0.01 rad; the simulator's own fall detection is the
true tilt beyond 0.5 rad.) A tick whose output is
not finite is never published either (status STOPPED, warned at most once per second): no
reference built from a fallen robot's state reaches the controller.

`~/reset` (std_srvs/Trigger): re-synchronise with the measured robot without a restart. At
the first tick with a fresh estimate of a robot standing still (CoM speed at most
`reset_max_speed`: the estimate of a robot put back on its feet jumps and its velocity takes
0.15 s to settle; until then the status is NO_STATE, saying so) the plan restarts standing,
the feet side by side around the measured CoM at the measured heading (the fresh `odom` yaw;
without one, the last plan's heading), as at the first start; the command reference restarts
from rest (it ramps to the teleop's command again if that is still being sent) and a FALLEN
latch is cleared (if the robot still lies, the next tick detects the fall again). Nothing is
published until then but the status.

Start-up (`wait_for_ready`, true by default: on the robot): until the whole-body node says
on `walk/ready` (std_msgs/Bool, latched) that the robot stands (its stiffness ramp and the
CoM height blend done, tracking the plan), the planner plans standing: the command is held at
zero (`ismpc_core.command.ReadyGate`, `CommandShaper.hold`: cmd_vel is received but not
walked on, and on readiness the reference ramps up at the acceleration limits), the status is
STANDING_UP (an INACCURATE, FALLBACK or STOPPED stays so; the message says it), and the wait
is logged once, its end too. The LIP plant has no whole-body node: its planner file sets
`wait_for_ready` false.

A fresh estimate is planned from at its stamp: the planner predicts it to the tick time with
the ZMP it commanded since (`planner.delay_compensation`), so the loop delay of a middleware
(one or two samples under rclpy) is not mistaken for the state of now.

Parameters: the node's own (`GaitPlannerNodeParameters`, changeable live) and the planner's as
`planner.<field>` of `GaitPlannerConfig` (read-only: they shape the QP, restart to change them).
"""

import collections
import dataclasses
from dataclasses import dataclass
import math
import time

import numpy as np

from ismpc_core.command import CommandLimits, CommandShaper, ReadyGate
from ismpc_core.errors import StateError
from ismpc_core.types import PlannerStatus, VelocityReference
from ismpc_ros.nodes import QOS_DEPTH, latched_qos
from ismpc_ros.params.declaration import (
    declare_config_parameters,
    declare_parameters,
    parameter,
    watch_parameters,
)
from ismpc_ros.wire import conversions, msgs

NODE_NAME = 'gait_planner'
STATE_BUFFER = 4  # walk/com_state messages kept (see _select_state)
EARLY_ARRIVAL = 1.5  # [samples] a newer state up to this far ahead arrived before its /clock
PLANNER_PREFIX = 'planner.'
FALLEN = 5  # ismpc/MpcStatus.FALLEN (a literal: an older build of the messages lacks it)
STOPPED = 3  # ismpc/MpcStatus.STOPPED
INACCURATE = 1  # ismpc/MpcStatus.INACCURATE
CONTACTS_REPEAT = 0.5  # [s] walk/contacts with the same feet this soon after a re-plan: ignored
STANDING_UP = 6  # ismpc/MpcStatus.STANDING_UP


@dataclass(frozen=True)
class GaitPlannerNodeParameters:
    """The node's own parameters (the planner's are `planner.*`)."""

    frame_id: str = parameter('odom', 'fixed frame of the references and plans',
                              read_only=True)
    state_timeout: float = parameter(
        0.05, 'a walk/com_state older than this is stale: hold, do not plan [s]',
        minimum=0.001, maximum=10.0)
    future_stamp_tolerance: float = parameter(
        0.001, 'a walk/com_state stamped later than the clock by more than this is not fresh: '
        'hold, do not plan [s]', minimum=0.0, maximum=1.0)
    max_com_speed: float = parameter(
        10.0, 'a walk/com_state velocity faster than this is beyond any physical bound: hold, '
        'do not plan [m/s]', minimum=0.01, maximum=1000.0)
    max_com_distance: float = parameter(
        10.0, 'a walk/com_state farther than this from the planned CoM is beyond any physical '
        'bound: hold, do not plan [m]', minimum=0.01, maximum=1000.0)
    prediction_stride: int = parameter(
        5, 'publish every n-th predicted sample on walk/*_prediction (and the last)',
        minimum=1, maximum=1000)
    initial_yaw: float = parameter(0.0, 'heading of the feet at the first plan [rad]',
                                   minimum=-3.1416, maximum=3.1416, read_only=True)
    prediction_timeout: float = parameter(
        0.5, 'a walk/com_state older than state_timeout but not this: plan on from the own '
        'prediction (a stalled estimator); older: stop in place until estimates return (0: '
        'hold, NO_STATE, as soon as it is stale) [s]',
        minimum=0.0, maximum=10.0)
    cmd_vel_timeout: float = parameter(
        0.5, 'no valid cmd_vel for this long: the command is zero and the planner stops, as '
        "for a silent teleop (diff_drive_controller's cmd_vel_timeout; 0: never) [s]",
        minimum=0.0, maximum=60.0)
    max_linear_acceleration: float = parameter(
        0.5, 'how fast the vx and vy references may grow towards cmd_vel (0: no limit, a step) '
        '[m/s^2]', minimum=0.0, maximum=100.0)
    max_linear_deceleration: float = parameter(
        1.0, 'how fast the vx and vy references may shrink, a stop or a reversal (0: no limit) '
        '[m/s^2]', minimum=0.0, maximum=100.0)
    max_angular_acceleration: float = parameter(
        1.5, 'how fast the wz reference may grow towards cmd_vel (0: no limit) [rad/s^2]',
        minimum=0.0, maximum=100.0)
    max_angular_deceleration: float = parameter(
        3.0, 'how fast the wz reference may shrink (0: no limit) [rad/s^2]', minimum=0.0,
        maximum=100.0)
    velocity_limit_exponent: float = parameter(
        6.0, 'p of the joint saturation of cmd_vel: normalised by the planner limits '
        '(max_*_velocity, max_yaw_rate), a command whose p-norm exceeds 1 is scaled onto it '
        '(the corners of the per-axis box are not walkable); 0: each component clipped alone',
        minimum=0.0, maximum=100.0)
    fall_tilt: float = parameter(
        0.5, 'torso tilt of the IMU (sensors/angle: the torso z axis from vertical) beyond '
        'which the robot has fallen: status FALLEN, no plan, until ~/reset [rad]',
        minimum=0.05, maximum=3.1416)
    reset_max_speed: float = parameter(
        0.1, 'after ~/reset, plan anew from the first fresh walk/com_state this slow (an '
        'estimate settles within 0.15 s of the robot being put back) [m/s]', minimum=0.001,
        maximum=10.0)
    wait_for_ready: bool = parameter(
        True, 'walk on cmd_vel only once whole_body says the robot stands (walk/ready); until '
        'then plan standing, status STANDING_UP (false: no whole-body node, as on the LIP '
        'plant)')

    def __post_init__(self):
        if 0.0 < self.velocity_limit_exponent < 1.0:
            raise ValueError('velocity_limit_exponent must be 0 (off) or at least 1 (a norm), '
                             f'got {self.velocity_limit_exponent}')


def _default_planner_classes():
    from ismpc_core.planner import GaitPlanner, GaitPlannerConfig
    return GaitPlannerConfig, GaitPlanner


class GaitPlannerNode:
    """The node's logic on a node handle (rclpy's Node or the runtime's)."""

    def __init__(self, node, *, config_cls=None, planner_cls=None):
        """Declare parameters, build the planner, create the topics and the timer.

        Args:
            node: rclpy Node or ismpc_ros.runtime Node.
            config_cls: planner configuration class (default ismpc_core.planner's).
            planner_cls: planner class (default ismpc_core.planner.GaitPlanner).

        Raises:
            ParameterError: a parameter is out of range or inconsistent.
        """
        if config_cls is None or planner_cls is None:
            default_config, default_planner = _default_planner_classes()
            config_cls = config_cls or default_config
            planner_cls = planner_cls or default_planner
        self.node = node
        self.params = declare_parameters(node, GaitPlannerNodeParameters)
        self.config = declare_config_parameters(node, config_cls, PLANNER_PREFIX)
        self.planner = planner_cls(self.config)
        watch_parameters(node, GaitPlannerNodeParameters, lambda: self.params, self._apply)

        self._log = node.get_logger()
        self._clock = node.get_clock()
        self.shaper = CommandShaper(self._command_limits(self.params),
                                    self.params.cmd_vel_timeout)
        self._silent = False      # the cmd_vel timeout is on, after a command (see _shape)
        self._commanded = False   # a cmd_vel was accepted once
        self._fallen = ''         # why the robot is taken as fallen ('' = it is not)
        self._reset_requested = False
        self._state = None
        self._states = collections.deque(maxlen=STATE_BUFFER)  # the latest walk/com_state
        self._started = False
        self._holding = False
        self._first_tick = None
        self._start_yaw = None  # the heading of a re-synchronised start (None: initial_yaw)
        self.last_output = None

        com_state = msgs.get('ismpc/msg/CoMState')
        self._pub_com_ref = node.create_publisher(com_state, 'walk/com_ref', QOS_DEPTH)
        self._pub_zmp_ref = node.create_publisher(msgs.get('geometry_msgs/msg/PointStamped'),
                                                  'walk/zmp_ref', QOS_DEPTH)
        self._pub_footsteps = node.create_publisher(msgs.get('ismpc/msg/FootstepPlan'),
                                                    'walk/footsteps', QOS_DEPTH)
        path = msgs.get('nav_msgs/msg/Path')
        self._pub_com_prediction = node.create_publisher(path, 'walk/com_prediction',
                                                         QOS_DEPTH)
        self._pub_zmp_prediction = node.create_publisher(path, 'walk/zmp_prediction',
                                                         QOS_DEPTH)
        self._pub_status = node.create_publisher(msgs.get('ismpc/msg/MpcStatus'),
                                                 'walk/mpc_status', QOS_DEPTH)
        node.create_subscription(msgs.get('geometry_msgs/msg/Twist'), 'cmd_vel',
                                 self._on_cmd_vel, QOS_DEPTH)
        node.create_subscription(com_state, 'walk/com_state', self._on_com_state, QOS_DEPTH)
        self._feet = None  # the latest walk/feet (the estimator's measured feet)
        if getattr(self.config, 'anchor_distance', 0.0) > 0.0:  # (read only then: no cost)
            node.create_subscription(msgs.get('ismpc/msg/FootstepPlan'), 'walk/feet',
                                     self._on_feet, QOS_DEPTH)
        # whole_body's walk/contacts: the soles it stands on while it refuses the plan (a
        # step not taken); re-planned from at the next tick (`_replan_from_contacts`)
        self._contacts = None
        self._contacts_used = -math.inf  # [s] stamp of the last walk/contacts re-planned from
        self._replanned_on = None  # (node time [s], (left, right) soles) of the last re-plan
        node.create_subscription(msgs.get('ismpc/msg/FootstepPlan'), 'walk/contacts',
                                 self._on_contacts, QOS_DEPTH)
        self._contacts_com = None  # (stamp [s], CoM (x, y)) of whole_body's walk/contacts_com
        node.create_subscription(com_state, 'walk/contacts_com', self._on_contacts_com,
                                 QOS_DEPTH)
        self._odom = None  # (stamp [ns], yaw [rad]) of the latest odom
        node.create_subscription(msgs.get('nav_msgs/msg/Odometry'), 'odom', self._on_odom,
                                 QOS_DEPTH)
        self._tilt = None  # (arrival [ns], torso tilt [rad]) of the latest sensors/angle
        node.create_subscription(msgs.get('nao_lola_sensor_msgs/msg/Angle'), 'sensors/angle',
                                 self._on_angle, QOS_DEPTH)
        self._reset_service = node.create_service(msgs.service('std_srvs/srv/Trigger'),
                                                  '~/reset', self._on_reset)
        # publish the plan's CDR bytes, built without message objects (`conversions.*_cdr`),
        # where the messages are the runtime's (the standalone runtime, rclpy's 'cdr'
        # transport); on rclpy's own classes (the 'rosidl' transport), message objects
        self._cdr = msgs.packs_cdr()
        self.ready = ReadyGate(self.params.wait_for_ready)  # walk/ready: the robot stands
        node.create_subscription(msgs.get('std_msgs/msg/Bool'), 'walk/ready',
                                 lambda msg: self.ready.receive(msg.data), latched_qos(node))
        self._timer = node.create_timer(float(self.config.sampling_period), self._tick)

    def _command_limits(self, params: GaitPlannerNodeParameters) -> CommandLimits:
        def rate(value):  # 0: no limit
            return value if value > 0.0 else math.inf
        return CommandLimits.from_planner(
            self.config, exponent=params.velocity_limit_exponent,
            linear_acceleration=rate(params.max_linear_acceleration),
            linear_deceleration=rate(params.max_linear_deceleration),
            angular_acceleration=rate(params.max_angular_acceleration),
            angular_deceleration=rate(params.max_angular_deceleration))

    def _apply(self, params: GaitPlannerNodeParameters) -> None:
        self.params = params
        self.ready.wait = params.wait_for_ready
        self.shaper.configure(self._command_limits(params), params.cmd_vel_timeout)

    def _warn_throttled(self, text: str) -> None:
        self._log.warning(text, throttle_duration_sec=1.0,
                          throttle_time_source_type=self._clock)

    def _on_cmd_vel(self, msg) -> None:
        try:
            command = conversions.velocity_reference_from_twist(msg)
        except StateError as exc:
            self._warn_throttled(f'ignoring cmd_vel: {exc}')
            return
        problem = self.shaper.receive(command, self._clock.now().nanoseconds * 1e-9)
        if problem:
            self._warn_throttled(f'ignoring cmd_vel: {problem}')
        else:
            self._commanded = True

    def _shape(self, now: float):
        """The command reference of this tick (`CommandShaper`); a timeout is said once (and
        once when the commands return), never more than once a second."""
        silent = self.shaper.timed_out(now)
        if self._commanded and silent != self._silent:
            if silent:
                self._log.warning(
                    f'no cmd_vel for {self.params.cmd_vel_timeout:.2f} s (cmd_vel_timeout): '
                    'the command is zero, stopping', throttle_duration_sec=1.0,
                    throttle_time_source_type=self._clock)
            else:
                self._log.info('cmd_vel again', throttle_duration_sec=1.0,
                               throttle_time_source_type=self._clock)
            self._silent = silent
        return self.shaper.update(now)

    def _on_reset(self, request, response):
        """`~/reset`: re-synchronise with the measured robot at the next tick (module
        docstring)."""
        del request
        self._reset_requested = True
        self._log.info('reset requested: the plan restarts standing on the next fresh '
                       'walk/com_state')
        response.success = True
        response.message = ('the plan restarts standing from the next fresh walk/com_state '
                            '(the measured CoM and heading)')
        return response

    def _on_com_state(self, msg) -> None:
        self._states.append(msg)
        self._state = msg

    def _on_feet(self, msg) -> None:
        try:
            self._feet = conversions.measured_feet_from_msg(msg)
        except (StateError, AttributeError, TypeError, ValueError) as exc:
            self._feet = None
            self._warn_throttled(f'ignoring walk/feet: {exc}')

    def _on_contacts(self, msg) -> None:
        try:
            self._contacts = conversions.measured_feet_from_msg(msg)
        except (StateError, AttributeError, TypeError, ValueError) as exc:
            self._warn_throttled(f'ignoring walk/contacts: {exc}')

    def _on_contacts_com(self, msg) -> None:
        try:
            stamp = conversions.time_from_msg(msg.header.stamp)
            xy = conversions.com_state_arrays(msg)[0][:2].astype(float)
        except (AttributeError, TypeError, ValueError) as exc:
            self._warn_throttled(f'ignoring walk/contacts_com: {exc}')
            return
        if math.isfinite(stamp) and np.all(np.isfinite(xy)):
            self._contacts_com = (stamp, xy)

    def _replan_from_contacts(self, now: float, observation) -> bool:
        """A step the robot did not take: re-plan standing from the feet it stands on.

        whole_body publishes `walk/contacts` (both soles where it has them, in the plan's
        frame) while it refuses a plan whose grounded foot is elsewhere: the plan went on
        while the robot did not (whole_body stalled in double support, a step held). The
        plan then restarts standing on those soles, the CoM where the robot has it in the
        plan's frame (the estimate minus the feedback's bias, `StateFeedback.frame_offset`;
        without a fresh estimate, the planner's own), as at a start: the walk resumes with
        the gait's first step if the command still asks for it. At most once per message.
        """
        contacts = self._contacts
        if contacts is None or not self._started or contacts.stamp <= self._contacts_used or \
                abs(now - contacts.stamp) > self.params.state_timeout or \
                not (contacts.left_contact and contacts.right_contact):
            return False
        self._contacts_used = contacts.stamp
        feet = (contacts.left[:2], contacts.right[:2])
        last = self._replanned_on
        if last is not None and now - last[0] <= CONTACTS_REPEAT and max(
                math.hypot(a[0] - b[0], a[1] - b[1]) for a, b in zip(feet, last[1])) <= 0.005:
            # whole_body goes on publishing until the re-made plan reaches it (a few cycles
            # of middleware latency): the same feet are re-planned once, not every message
            return False
        feedback = self.planner.feedback
        held = self._contacts_com
        offset = None
        if held is not None and abs(held[0] - contacts.stamp) <= self.params.state_timeout:
            # whole_body's CoM, in the plan's frame: exact; the estimate's offset from it is
            # the frame offset of now (the learnt one has followed the plan that ran on
            # while the robot stood). Its velocity row stays the learnt one (two frames do
            # not move apart): whole_body's posture is at rest, the robot need not be (a
            # freeze mid-sway leaves it rocking), and the plan starts from the measured
            # velocity. Taken as offset too, the robot's momentum was planned as rest and it
            # fell 0.9 s after the re-plan (under rclpy)
            com = held[1]
            if observation is not None:
                offset = feedback.frame_offset()
                offset[0] = np.asarray(observation.com_position, dtype=float)[:2] - com
        elif observation is not None:
            com = np.asarray(observation.com_position, dtype=float)[:2] - \
                feedback.frame_offset()[0]
        else:
            com = feedback.predicted_state()[0]
        try:
            self.planner.reset(now, com, yaw=float(self.planner.heading), feet=feet,
                               keep_frame=True, frame_offset=offset)
        except StateError as exc:
            self._warn_throttled(f'ignoring walk/contacts: {exc}')
            return False
        self._replanned_on = (now, feet)
        self._log.warning(
            f'whole_body stands on feet the plan does not have (a step not taken): '
            f're-planned standing on left ({feet[0][0]:.3f}, {feet[0][1]:.3f}), right '
            f'({feet[1][0]:.3f}, {feet[1][1]:.3f})')
        return True

    def _measured_feet(self, now_ns: int):
        """The latest walk/feet if it is fresh (state_timeout), else None."""
        feet = self._feet
        if feet is None or abs(now_ns * 1e-9 - feet.stamp) > self.params.state_timeout:
            return None
        return feet

    def _on_odom(self, msg) -> None:
        try:
            yaw = conversions.quaternion_to_yaw(msg.pose.pose.orientation)
            stamp_ns = conversions.stamp_ns(msg.header)
        except (AttributeError, TypeError, ValueError) as exc:
            self._warn_throttled(f'ignoring odom: {exc}')
            return
        if math.isfinite(yaw):
            self._odom = (stamp_ns, yaw)

    def _on_angle(self, msg) -> None:
        # no header on sensors/*: the arrival time stamps it (as in whole_body)
        tilt = conversions.tilt_of_roll_pitch(msg.x, msg.y)
        if math.isfinite(tilt):
            self._tilt = (self._clock.now().nanoseconds, tilt)

    def _heading(self, now_ns: int) -> float | None:
        """The latest odom yaw if it is fresh (state_timeout), else None."""
        if self._odom is None:
            return None
        stamp_ns, yaw = self._odom
        if abs(now_ns - stamp_ns) > round(self.params.state_timeout * 1e9):
            return None
        return yaw

    def _fresh_tilt(self, now_ns: int) -> float | None:
        """The latest IMU tilt if it is fresh (state_timeout), else None."""
        if self._tilt is None or now_ns - self._tilt[0] > round(self.params.state_timeout * 1e9):
            return None
        return self._tilt[1]

    def _select_state(self, now_ns: int) -> None:
        """Plan from the newest walk/com_state that is not ahead of the node clock.

        Under ROS the estimate of the next instant can arrive before the /clock message of
        that instant (two topics, no order between them): when the newest state is ahead by
        less than `EARLY_ARRIVAL` samples, it is kept for a later tick and the previous one, a
        sample older, is used now (predicted forward by the planner). A newest state further
        ahead means the clocks disagree: it is reported (NO_STATE), never planned from.
        """
        tolerance = round(self.params.future_stamp_tolerance * 1e9)
        if self._states:
            ahead = conversions.stamp_ns(self._states[-1].header) - now_ns
            if ahead > round(EARLY_ARRIVAL * self.config.sampling_period * 1e9) + tolerance:
                self._state = self._states[-1]
                return
        for msg in reversed(self._states):
            if conversions.stamp_ns(msg.header) - now_ns <= tolerance:
                self._state = msg
                return
        # all of them are ahead: the newest, which _state_problem reports as such
        self._state = self._states[-1] if self._states else None

    def _state_problem(self, now_ns: int) -> str:
        self._select_state(now_ns)
        if self._state is None:
            return 'no walk/com_state received yet'
        age_ns = now_ns - conversions.stamp_ns(self._state.header)  # integers: no rounding
        if age_ns > round(self.params.state_timeout * 1e9):
            return (f'walk/com_state is stale ({age_ns * 1e-9:.3f} s old > state_timeout '
                    f'{self.params.state_timeout} s)')
        if -age_ns > round(self.params.future_stamp_tolerance * 1e9):
            # not a measurement of this tick: the stamp's clock runs ahead of ours (a /clock
            # message not yet received, a publisher on another clock)
            return (f'walk/com_state is stamped {-age_ns * 1e-9:.3f} s in the future (> '
                    f'future_stamp_tolerance {self.params.future_stamp_tolerance} s): clocks '
                    f'disagree')
        return ''

    def _predicting(self, now_ns: int) -> str:
        """Why the planner plans on from its own prediction although the estimate is not
        fresh ('' = it does not: it holds). A started planner whose latest walk/com_state is
        older than `state_timeout` (a stalled or late estimator) plans without it (the QP
        from its own state, no feedback) for up to `prediction_timeout`, so the controller
        keeps a plan to follow; beyond that it stops in place (a zero command: the normal
        stop) until estimates come again. Never before the first estimate, and never for an
        estimate that is unusable for another reason (a future stamp, a non-finite value)."""
        if not self._started or self._state is None or self.params.prediction_timeout <= 0.0:
            return ''
        age = (now_ns - conversions.stamp_ns(self._state.header)) * 1e-9
        if not age > self.params.state_timeout:
            return ''
        if age <= self.params.prediction_timeout:
            return (f'predicting: walk/com_state is {age:.3f} s old (> state_timeout '
                    f'{self.params.state_timeout} s): planning from the own prediction')
        return (f'stopping in place: walk/com_state is {age:.3f} s old (> prediction_timeout '
                f'{self.params.prediction_timeout} s)')

    def _implausible(self, observation) -> str:
        """Why a finite state is still not one to plan from ('' = it is): faster than
        `max_com_speed`, or farther than `max_com_distance` from the CoM the planner planned
        last (a glitch, a blown-up plant; a QP on such data reports nothing useful)."""
        speed = math.hypot(*observation.com_velocity)  # (no overflow warning at 1e300)
        if speed > self.params.max_com_speed:
            return (f'walk/com_state velocity {speed:.3g} m/s is above max_com_speed '
                    f'{self.params.max_com_speed} m/s')
        if self.last_output is not None:
            # in Python floats: the same differences, and an overflow is inf without numpy's
            # warning (or its errstate's cost)
            planned = np.asarray(self.last_output.com_position, dtype=float)[:2].tolist()
            x, y = np.asarray(observation.com_position, dtype=float)[:2].tolist()
            distance = math.hypot(x - planned[0], y - planned[1])
            if not distance <= self.params.max_com_distance:
                return (f'walk/com_state is {distance:.3g} m from the planned CoM (> '
                        f'max_com_distance {self.params.max_com_distance} m)')
        return ''

    def _tick(self) -> None:
        start = time.perf_counter()
        now_ns = self._clock.now().nanoseconds
        now = now_ns * 1e-9
        if self._first_tick is None:
            self._first_tick = now
        if self._reset_requested:
            self._resync()
        standing = self.ready.reason()  # '' once the robot stands: walk on cmd_vel
        if self.ready.change() is not None:
            self._log.info(standing or 'whole_body stands (walk/ready): walking on cmd_vel')
        self.shaper.hold(bool(standing))
        reference = self._shape(now)
        frame = self.params.frame_id
        tilt = self._fresh_tilt(now_ns)
        if not self._fallen and tilt is not None and tilt > self.params.fall_tilt:
            self._fallen = f'torso tilt {tilt:.2f} rad > fall_tilt {self.params.fall_tilt:.2f} rad'
            self._log.error(f'the robot has fallen ({self._fallen}): not planning until '
                            '~/reset')
        if self._fallen:
            self._pub_status.publish(conversions.hold_status_msg(
                now, frame, f'fallen: {self._fallen}; call ~/reset once it stands',
                time.perf_counter() - start, status=FALLEN))
            return
        problem = self._state_problem(now_ns)
        observation = None
        if not problem:
            try:
                observation = conversions.observation_from_com_state(
                    self._state, heading=self._heading(now_ns),
                    feet=self._measured_feet(now_ns))
            except StateError as exc:
                problem = str(exc)
            else:
                problem = self._implausible(observation)
        predicting = self._predicting(now_ns) if problem else ''
        if predicting:
            problem = ''  # planned from the planner's own prediction below
        if problem:
            self._holding = True
            if self._state is None and not self._started and now - self._first_tick < 1.0:
                # the estimator starts after us: waiting for its first message is normal
                self._log.info(f'waiting for walk/com_state: {problem}', once=True)
            else:
                self._warn_throttled(f'holding, not planning: {problem}')
            self._pub_status.publish(conversions.hold_status_msg(
                now, frame, f'holding: {problem}', time.perf_counter() - start))
            return
        if self._holding:
            self._log.info('fresh walk/com_state: planning again')
            self._holding = False
        if not self._started and self._start_yaw is not None and observation is not None:
            # a re-synchronised start (~/reset): only from a robot that stands still
            speed = math.hypot(*observation.com_velocity)
            if not speed <= self.params.reset_max_speed:
                self._log.info(f'reset: waiting for the robot to stand still (CoM speed '
                               f'{speed:.2f} m/s > reset_max_speed '
                               f'{self.params.reset_max_speed} m/s)', throttle_duration_sec=1.0,
                               throttle_time_source_type=self._clock)
                self._pub_status.publish(conversions.hold_status_msg(
                    now, frame, f'reset: waiting for the robot to stand still (CoM speed '
                    f'{speed:.3f} m/s)', time.perf_counter() - start))
                return
        if not self._started:
            yaw = self.params.initial_yaw if self._start_yaw is None else self._start_yaw
            self.planner.reset(now, observation.com_position, yaw=yaw)
            self._started = True
            if self._start_yaw is not None:
                self._log.info(f'reset: planning anew, standing at heading {yaw:.3f} rad')
        urgent = self._silent  # a silent teleop (this tick's _shape)
        if predicting.startswith('stopping'):
            reference = VelocityReference()  # no estimate for long: a stop, in place
            urgent = True
        replanned = self._replan_from_contacts(now, observation)
        output = self.planner.step(observation, reference, now, urgent=urgent)
        if replanned:
            output = dataclasses.replace(
                output, status=PlannerStatus(max(int(output.status), INACCURATE)),
                message='; '.join(m for m in ('re-planned standing from walk/contacts (a step '
                                              'not taken)', output.message) if m))
        if predicting:
            self._warn_throttled(predicting)
            output = dataclasses.replace(
                output, status=PlannerStatus(max(int(output.status), STOPPED if
                                                 predicting.startswith('stopping') else
                                                 INACCURATE)),
                message='; '.join(m for m in (predicting, output.message) if m))
        bad = conversions.non_finite_output(output)
        if bad:
            # nothing built from a diverged plan reaches the controller (it holds on a stale
            # reference); the next tick plans again
            self._warn_throttled(f'planner output not finite ({bad}): not published')
            self._pub_status.publish(conversions.hold_status_msg(
                now, frame, f'planner output not finite ({bad}): references withheld',
                time.perf_counter() - start, status=STOPPED))
            return
        self.last_output = output
        status = None  # (the output's)
        if standing:
            status = STANDING_UP if int(output.status) == 0 else None  # (else: worse)
            output = dataclasses.replace(output, message='; '.join(
                m for m in ('standing up: ' + standing, output.message) if m))
        stride = self.params.prediction_stride
        cdr = self._cdr  # packed bytes or message objects (see __init__)
        self._pub_com_ref.publish(conversions.com_ref_cdr(output, frame) if cdr else
                                  conversions.com_ref_msg(output, frame))
        self._pub_zmp_ref.publish(conversions.zmp_ref_cdr(output, frame) if cdr else
                                  conversions.zmp_ref_msg(output, frame))
        self._pub_footsteps.publish(conversions.footstep_plan_cdr(output, frame) if cdr else
                                    conversions.footstep_plan_msg(output, frame))
        com_prediction, zmp_prediction = (conversions.prediction_cdr if cdr else
                                          conversions.prediction_msgs)(output, frame, stride)
        self._pub_com_prediction.publish(com_prediction)
        self._pub_zmp_prediction.publish(zmp_prediction)
        if output.message and int(output.status) != 0:
            self._warn_throttled(f'planner status {int(output.status)}: {output.message}')
        self._pub_status.publish((conversions.mpc_status_cdr if cdr else
                                  conversions.mpc_status_msg)(output, frame,
                                                              time.perf_counter() - start,
                                                              status=status))


    def _resync(self) -> None:
        """`~/reset` at a tick: plan anew from the next fresh estimate (module docstring)."""
        self._reset_requested = False
        heading = self._heading(self._clock.now().nanoseconds)
        self._start_yaw = heading if heading is not None else float(
            getattr(self.planner, 'heading', self.params.initial_yaw))
        self._started = False
        self.last_output = None  # (no distance check against the old plan)
        if self._fallen:
            self._log.info(f'reset: clearing the fall ({self._fallen})')
        self._fallen = ''
        self.shaper.reset()


def main(args=None) -> int:
    """`ros2 run ismpc gait_planner`."""
    from ismpc_ros.ros.adapter import run_node
    return run_node(GaitPlannerNode, NODE_NAME, args)
