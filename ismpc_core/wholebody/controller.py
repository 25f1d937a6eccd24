"""Kinematic whole-body controller: CoM, feet and torso tracking by prioritised pseudoinversion.

Paper Sect. V-B: "commands for the robot joints are computed by a simple kinematic control law
based on pure pseudoinversion that tracks the CoM trajectory produced by the MPC scheme, in
addition to the swing foot trajectory (which is exogenous)". Here, per cycle of period dt:

1. the footstep plan gives each sole a target at t + dt: fixed in contact, on the swing
   trajectory (:mod:`ismpc_core.wholebody.swing`) otherwise;
2. every task asks for a displacement over the cycle,
   Delta x = v_ff dt + g (x_ref(t + dt) - v_ff dt - x(q)),
   the feed-forward motion plus a fraction g (convergence_gain) of the remaining error; the task
   velocity is Delta x / dt;
3. the velocity u = (base twist, IK joint rates) solves, in priority order,
   (1) contact soles fixed (6 rows each), (2) CoM at the reference and swing sole on its
   trajectory, (3) torso orientation (roll, pitch upright, yaw = mean of the soles' yaws),
   (4) posture, each in the null space of the ones above (:mod:`ismpc_core.wholebody.hierarchy`),
   with joint position and velocity limits as bounds;
4. q_{k+1} = q_k (+) u dt (Pinocchio's integrate on the free-flyer), joints clipped to limits;
   the 25 joint targets are read off q_{k+1}.

The model's configuration is the controller's own (commanded) one; the base pose is virtual, in
the planner's `odom`, with the support sole where the plan put it. The coupled hip is one column:
v = S u where S maps the LHipYawPitch column to both hip yaw-pitch joints.

Safe behaviour: a non-finite or mis-shaped joint state, a missing, malformed or stale reference,
a footstep outside the reachable region, or any internal failure -> the last command (or the
measured posture before the first one) is returned with a status saying why; nothing raises.
"""

from dataclasses import dataclass, field
import enum
import math
import time as _time

import numpy as np
import pinocchio as pin

from ismpc_core.types import Phase, PlannedFootstep, PlannerOutput, Side
from ismpc_core.validation import finite_vector
from ismpc_core.wholebody.config import WholeBodyConfig
from ismpc_core.wholebody.hierarchy import solve_priorities
from ismpc_core.wholebody.model import RobotModel, rotation_yaw, rotation_z
from ismpc_core.wholebody.schedule import FootScheduler, FootTarget
from ismpc_core.wholebody.swing import wrap_angle


class WholeBodyStatus(enum.IntEnum):
    """Outcome of one control step. Values >= HOLD_NO_REFERENCE mean the posture was held."""

    OK = 0
    SATURATED = 1                # tracking, with joints at position or velocity limits
    TRACKING_ERROR = 2           # commanded, but a CoM/sole error exceeds tracking_tolerance
    HOLD_NO_REFERENCE = 10
    HOLD_STALE_REFERENCE = 11
    HOLD_INVALID_REFERENCE = 12  # NaN/shape, no support foot, both feet in the air
    HOLD_INVALID_JOINT_STATE = 13
    HOLD_UNREACHABLE_FOOTSTEP = 14
    HOLD_INTERNAL_ERROR = 15
    HOLD_FALLEN = 16             # the node's: the robot has fallen, low stiffness until reset

    @property
    def holding(self) -> bool:
        """True when the command is a held posture, not a tracking one."""
        return self >= WholeBodyStatus.HOLD_NO_REFERENCE


@dataclass(frozen=True)
class WholeBodyReference:
    """What the controller tracks (from the planner).

    Attributes:
        time: instant at which `com_position` holds, also the reference's age stamp [s].
        com_position: CoM (x, y, z) in odom [m].
        com_velocity: CoM velocity (x, y, z) in odom [m/s].
        footsteps: current support foot (both in double support), then the planned steps.
    """

    time: float
    com_position: np.ndarray
    com_velocity: np.ndarray
    footsteps: tuple[PlannedFootstep, ...]

    @classmethod
    def from_planner_output(cls, output: PlannerOutput, com_time: float | None = None
                            ) -> 'WholeBodyReference':
        """Reference from a planner tick.

        Args:
            output: the planner's output.
            com_time: instant of `output.com_position` (the planner's t_k + delta); default
                output.time.

        Returns:
            The reference.
        """
        return cls(time=output.time if com_time is None else com_time,
                   com_position=np.asarray(output.com_position, dtype=float),
                   com_velocity=np.asarray(output.com_velocity, dtype=float),
                   footsteps=tuple(output.footsteps))


@dataclass(frozen=True)
class WholeBodyCommand:
    """One control step's output.

    Attributes:
        joint_positions: 25 joint targets, LoLA order [rad] (within limits).
        status: what happened.
        message: detail for humans (empty when OK).
        phase: support phase used (None when holding before the first plan).
        com_position: model CoM after the step, odom [m] (nan before initialisation).
        com_error: |CoM reference(t + dt) - model CoM| after the step [m].
        sole_error: largest |sole target(t + dt) - model sole| after the step [m].
        saturated_joints: names of the IK joints held at a bound this step.
        compute_time: wall time of the step [s].
    """

    joint_positions: np.ndarray
    status: WholeBodyStatus
    message: str = ''
    phase: Phase | None = None
    com_position: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    com_error: float = math.nan
    sole_error: float = math.nan
    saturated_joints: tuple[str, ...] = ()
    compute_time: float = 0.0


def _valid_footstep(step) -> bool:
    if not isinstance(step, PlannedFootstep):
        return False
    position = step.position
    if type(position) is np.ndarray and position.dtype.char == 'd' and position.ndim == 1:
        # (a float vector, as the conversions make it: what finite_vector would conclude)
        values = position.tolist()
        valid_position = len(values) in (2, 3) and all(map(math.isfinite, values))
    else:
        xy = finite_vector(position, np.size(position))
        valid_position = xy is not None and xy.size in (2, 3)
    return (valid_position and math.isfinite(step.yaw)
            and not math.isnan(step.touchdown) and not math.isnan(step.liftoff)
            and step.touchdown <= step.liftoff and int(step.side) in (0, 1))


class WholeBodyController:
    """Prioritised kinematic controller; `step(joints, reference, time) -> WholeBodyCommand`.

    Args:
        model: the robot model (shared with nothing that runs concurrently).
        config: parameters.
    """

    def __init__(self, model: RobotModel, config: WholeBodyConfig | None = None):
        self.model = model
        self.config = config or WholeBodyConfig()
        cfg = self.config
        n = model.num_joints
        names = model.spec.joint_names
        missing = [j for j in cfg.ik_joints if model.v_index[model.index(j)] < 0]
        if missing:
            raise ValueError(f'ik_joints: {missing} are not joints of the URDF')
        self._ik = np.array([model.index(j) for j in cfg.ik_joints], dtype=int)
        self._other = np.array([i for i in range(n) if i not in set(self._ik)
                                and model.v_index[i] >= 0], dtype=int)
        posture = dict(cfg.posture)
        self._posture = model.clamp(np.array([posture.get(name, 0.0) for name in names]))
        self._nu = 6 + self._ik.size
        # v = S u: base twist, then one column per IK joint (the leader column also drives its
        # coupled follower, so the pair moves as one joint)
        selection = np.zeros((model.model.nv, self._nu))
        selection[0:6, 0:6] = np.eye(6)
        for column, joint in enumerate(self._ik):
            selection[model.v_index[joint], 6 + column] = 1.0
        for follower_v, leader in zip(model.follower_v_index, model.leader_of_follower):
            if leader in set(self._ik):
                selection[follower_v, 6 + int(np.flatnonzero(self._ik == leader)[0])] = 1.0
        self._selection = selection
        self._rate_limit = cfg.joint_velocity_scale * model.velocity_limit
        self._lower_inner = model.lower + cfg.joint_limit_margin
        self._upper_inner = model.upper - cfg.joint_limit_margin
        # the per-cycle constants of `_solve` (they follow the arrays above, set here only)
        ik = self._ik
        self._posture_ik = self._posture[ik]
        self._rate_ik, self._minus_rate_ik = self._rate_limit[ik], -self._rate_limit[ik]
        self._lower_inner_ik = self._lower_inner[ik]
        self._upper_inner_ik = self._upper_inner[ik]
        posture_jacobian = np.zeros((ik.size, self._nu))  # posture level: the IK joints
        posture_jacobian[:, 6:] = np.eye(ik.size)
        posture_jacobian.flags.writeable = False
        self._posture_jacobian = posture_jacobian
        other = self._other
        self._q_index_ik, self._q_index_other = model.q_index[ik], model.q_index[other]
        self._posture_other = self._posture[other]
        self._rate_other = self._rate_limit[other]
        self._minus_rate_other = -self._rate_limit[other]
        self._v_index_other = model.v_index[other]
        self._scheduler = FootScheduler(cfg.swing_apex_height, cfg.ground_height,
                                        cfg.min_swing_duration)
        self._q: np.ndarray | None = None
        # the last step refused a plan with a grounded foot elsewhere (see contacts)
        self.step_not_taken = False
        self._last_command: np.ndarray | None = None
        self._last_phase: Phase | None = None
        self._tilt = np.zeros(2)
        self._roll_rate: float | None = None
        self._roll_rate_ms = 0.0  # [rad^2/s^2] the low-passed squared roll rate (the damper's)
        # the roll damper's joints (a model without ankle rolls has none)
        self._ankle_roll = {side: names.index(name) for side, name in (
            (Side.LEFT, 'LAnkleRoll'), (Side.RIGHT, 'RAnkleRoll')) if name in names}

    # ---------------------------------------------------------------- public API
    @property
    def initialised(self) -> bool:
        """True once the internal configuration has been anchored to a plan."""
        return self._q is not None

    @property
    def configuration(self) -> np.ndarray | None:
        """The internal (commanded) Pinocchio configuration, or None before initialisation."""
        return None if self._q is None else self._q.copy()

    @property
    def posture(self) -> np.ndarray:
        """The nominal posture, 25 joints in LoLA order [rad]."""
        return self._posture.copy()

    @property
    def phase(self) -> Phase | None:
        """Support phase of the last tracking step (None before the first one)."""
        return self._last_phase

    def ground_feet(self) -> bool:
        """Take a sole that is in the air as down where it is: its pose in the internal
        configuration, flattened onto the ground (the next tracking steps lower it there).
        For a step not taken in single support (this controller stalled with a foot in the
        air while the plan went on): the foot lands where it is, and a plan re-made standing
        on both soles (`contacts`) fits. Returns whether the controller is anchored."""
        scheduler = self._scheduler
        if self._q is None or not scheduler.initialised:
            return False
        model = self.model
        pin.framesForwardKinematics(model.model, model.data, self._q)
        poses = {}
        for side, frame in ((Side.LEFT, model.left_sole), (Side.RIGHT, model.right_sole)):
            if scheduler.in_contact(side):
                poses[side] = scheduler.contact_pose(side)
                continue
            world = model.data.oMf[frame].homogeneous
            poses[side] = (np.array([world[0, 3], world[1, 3], self.config.ground_height]),
                           rotation_yaw(world[0:3, 0:3]))
        scheduler.reset(poses[Side.LEFT][0], poses[Side.LEFT][1], poses[Side.RIGHT][0],
                        poses[Side.RIGHT][1])
        return True

    def contacts(self) -> dict | None:
        """Where the controller has the soles, in the plan's frame: {side: (position (x, y, z)
        [m], yaw [rad], on the ground)}; None before it is anchored to a plan. A foot on the
        ground is where it last landed (or where the anchoring put it); one in the air is
        at its lift-off pose. What a planner needs to re-plan from the feet the controller
        actually stands on after it refused a plan (a step that was not taken)."""
        scheduler = self._scheduler
        if not scheduler.initialised:
            return None
        result = {}
        for side in (Side.LEFT, Side.RIGHT):
            position, yaw = scheduler.contact_pose(side)
            result[side] = (position, float(yaw), bool(scheduler.in_contact(side)))
        return result

    def hold_posture(self, joint_positions) -> None:
        """Set the posture held when the controller cannot track (until its next command).

        For activation: the posture held during the stiffness ramp stays the safe one if the
        first tracking steps must hold (the measured joints may have sagged meanwhile).

        Args:
            joint_positions: 25 joints, LoLA order [rad] (clamped to the limits).

        Raises:
            ValueError: not 25 finite values.
        """
        joints = finite_vector(joint_positions, self.model.num_joints)
        if joints is None:
            raise ValueError(f'hold posture must be {self.model.num_joints} finite values')
        self._last_command = self.model.clamp(joints)

    def reset(self) -> None:
        """Forget the internal state: the next valid step re-anchors to the measured joints."""
        self.step_not_taken = False
        self._q = None
        self._last_command = None
        self._last_phase = None
        self._roll_rate_ms = 0.0
        self._scheduler = FootScheduler(self.config.swing_apex_height, self.config.ground_height,
                                        self.config.min_swing_duration)

    def step(self, joint_positions: np.ndarray, reference: WholeBodyReference | None,
             time: float, torso_tilt=None, torso_rate=None) -> WholeBodyCommand:
        """One control cycle. Never raises: failures are reported in the returned status.

        Args:
            joint_positions: measured joints, LoLA order [rad].
            reference: the planner's latest reference, or None if none arrived yet.
            time: current time [s] (sim or robot clock, the reference's clock).
            torso_tilt: measured torso (roll, pitch) in odom [rad] (e.g. the IMU's `angle`),
                for config.tilt_compensation_gain; None (or non-finite) = no compensation.
            torso_rate: measured torso angular velocity (x, y, z) in the torso frame [rad/s]
                (the gyro), for config.ankle_roll_damping; None (or non-finite) = no damping.

        Returns:
            The joint targets and what happened.
        """
        start = _time.perf_counter()
        tilt = finite_vector(torso_tilt, 2) if torso_tilt is not None else None
        self._tilt = np.zeros(2) if tilt is None else tilt
        rate = finite_vector(torso_rate, 3) if torso_rate is not None else None
        self._roll_rate = None if rate is None else float(rate[0])
        try:
            command = self._step(joint_positions, reference, time)
        except Exception as error:  # noqa: BLE001 - the control step must never raise
            command = self._hold(None, WholeBodyStatus.HOLD_INTERNAL_ERROR,
                                 f'{type(error).__name__}: {error}')
        return _with_time(command, _time.perf_counter() - start)

    # ---------------------------------------------------------------- internals
    def _hold(self, measured: np.ndarray | None, status: WholeBodyStatus, message: str
              ) -> WholeBodyCommand:
        """Safe posture: the last command; before any, the measured joints; else the posture."""
        if self._last_command is not None:
            joints = self._last_command
        elif measured is not None:
            joints = self.model.clamp(measured)
        else:
            joints = self._posture
        com = np.full(3, np.nan)
        if self._q is not None:
            com = pin.centerOfMass(self.model.model, self.model.data, self._q, False).copy()
        return WholeBodyCommand(joints.copy(), status, message, self._last_phase, com)

    def _step(self, joint_positions, reference, time) -> WholeBodyCommand:
        cfg = self.config
        measured = finite_vector(joint_positions, self.model.num_joints)
        if measured is None:
            return self._hold(None, WholeBodyStatus.HOLD_INVALID_JOINT_STATE,
                              f'joint state must be {self.model.num_joints} finite values')
        if not isinstance(time, (int, float)) or not math.isfinite(time):
            return self._hold(measured, WholeBodyStatus.HOLD_INVALID_REFERENCE,
                              f'time must be finite, got {time!r}')
        if reference is None:
            return self._hold(measured, WholeBodyStatus.HOLD_NO_REFERENCE, 'no reference yet')
        problem = self._reference_problem(reference)
        if problem:
            return self._hold(measured, WholeBodyStatus.HOLD_INVALID_REFERENCE, problem)
        age = time - reference.time
        if age > cfg.max_reference_age:
            return self._hold(measured, WholeBodyStatus.HOLD_STALE_REFERENCE,
                              f'reference is {age * 1e3:.1f} ms old (limit '
                              f'{cfg.max_reference_age * 1e3:.0f} ms)')
        if not any(s.touchdown <= time < s.liftoff for s in reference.footsteps):
            return self._hold(measured, WholeBodyStatus.HOLD_INVALID_REFERENCE,
                              f'the plan has no foot in contact at t = {time:.3f} s')
        if self._q is None:
            problem = self._initialise(measured, reference, time)
            if problem:
                return self._hold(measured, WholeBodyStatus.HOLD_INVALID_REFERENCE, problem)
        elif cfg.reanchor_to_measured:
            self._reanchor(measured)

        dt = cfg.control_period
        target_time = time + dt
        problem = self._unreachable_step(reference.footsteps, target_time)
        mismatch = '' if problem else self._contact_mismatch(reference.footsteps, target_time)
        self.step_not_taken = bool(mismatch)
        if problem or mismatch:
            return self._hold(measured, WholeBodyStatus.HOLD_UNREACHABLE_FOOTSTEP,
                              problem or mismatch)
        targets, phase, message = self._scheduler.update(list(reference.footsteps), target_time)
        if phase is None:
            return self._hold(measured, WholeBodyStatus.HOLD_INVALID_REFERENCE, message)
        com_velocity = reference.com_velocity
        com_target = reference.com_position + com_velocity * (target_time - reference.time)

        q = self._q
        q_new, saturated = self._solve(q, targets, com_target, com_velocity, dt)
        joints = self.model.joint_positions(q_new, default=self._posture)
        joints = self.model.clamp(joints)
        self._q = self.model.configuration(joints, q_new[0:3], _rotation(q_new))
        joints = self._damp_ankle_roll(joints, targets)
        self._last_command = joints
        self._last_phase = phase

        com, sole_error = self._errors(self._q, targets)
        com_error = _norm(com_target - com)
        names = tuple(self.model.spec.joint_names[self._ik[i]]
                      for i in np.flatnonzero(saturated)) if saturated.any() else ()
        if max(com_error, sole_error) > cfg.tracking_tolerance:
            status = WholeBodyStatus.TRACKING_ERROR
            detail = f'CoM error {com_error:.4f} m, sole error {sole_error:.4f} m'
        elif names:
            status, detail = WholeBodyStatus.SATURATED, 'at limits: ' + ', '.join(names)
        else:
            status, detail = WholeBodyStatus.OK, ''
        return WholeBodyCommand(joints.copy(), status, detail, phase, com, com_error,
                                sole_error, names)

    def _damp_ankle_roll(self, joints: np.ndarray, targets: dict[Side, FootTarget]
                         ) -> np.ndarray:
        """The roll damper (config.ankle_roll_damping) on the command, not on the model.

        q_ankle_roll += g D w_x on each foot in contact, w_x the torso's roll rate (gyro). For a
        sole that stays on the ground, turning the foot by +D w_x relative to the shank turns
        the shank (and the body above it) by -D w_x relative to the ground: a rate feedback,
        u = -D w_x on the body's roll, that takes energy out of a rocking on the sole edges.

        g in [0, 1] scales it with how much the body rolls: m_k = m_{k-1} + a (w_x^2 -
        m_{k-1}), a = dt / (tau + dt) (a first-order low-pass of the squared rate, tau =
        config.ankle_roll_damping_window), and g = clip((sqrt(m_k) - onset) / (full -
        onset), 0, 1), or 1 when config.ankle_roll_damping_full is 0. A fast walk rolls the
        torso over flat soles, which the damper would fight (see the config).

        It is outside the IK: the internal configuration stays the IK's, so the damper never
        accumulates into the posture and vanishes when the body does not roll. A damped ankle
        stays within the IK's limits (config.joint_limit_margin inside the joint's), and a rate
        beyond +-MAX_GYRO_RATE (the NAO gyro's range is +-8.7 rad/s) counts as that bound.
        """
        cfg = self.config
        gain = cfg.ankle_roll_damping
        if gain == 0.0 or self._roll_rate is None:
            return joints
        rate = min(MAX_GYRO_RATE, max(-MAX_GYRO_RATE, self._roll_rate))
        alpha = cfg.control_period / (cfg.ankle_roll_damping_window + cfg.control_period)
        self._roll_rate_ms += alpha * (rate * rate - self._roll_rate_ms)
        if cfg.ankle_roll_damping_full > 0.0:
            onset = cfg.ankle_roll_damping_onset
            scale = (math.sqrt(self._roll_rate_ms) - onset) / (cfg.ankle_roll_damping_full
                                                               - onset)
            gain *= min(1.0, max(0.0, scale))
            if gain == 0.0:
                return joints
        damped = joints.copy()
        for side, target in targets.items():
            if target.in_contact and side in self._ankle_roll:
                i = self._ankle_roll[side]
                damped[i] = min(self._upper_inner[i], max(self._lower_inner[i],
                                                          damped[i] + gain * rate))
        return damped

    def _reference_problem(self, reference) -> str:
        if not isinstance(reference, WholeBodyReference):
            return f'reference must be a WholeBodyReference, got {type(reference).__name__}'
        if not (isinstance(reference.time, (int, float)) and math.isfinite(reference.time)):
            return 'reference time must be finite'
        if finite_vector(reference.com_position, 3) is None:
            return 'CoM position must be 3 finite values'
        if finite_vector(reference.com_velocity, 3) is None:
            return 'CoM velocity must be 3 finite values'
        if not reference.footsteps:
            return 'the footstep plan is empty'
        if not all(_valid_footstep(step) for step in reference.footsteps):
            return 'a footstep is malformed (NaN, wrong shape or touchdown after liftoff)'
        return ''

    def _initialise(self, measured, reference, time) -> str:
        """Anchor the model: the plan's support sole at its planned pose, flat on the ground."""
        support = next(s for s in reference.footsteps if s.touchdown <= time < s.liftoff)
        joints = self.model.clamp(measured)
        left, right, _ = self.model.soles_and_com_in_torso(joints)
        sole_in_torso = left if Side(support.side) is Side.LEFT else right
        anchor = np.eye(4)
        anchor[0:3, 0:3] = rotation_z(float(support.yaw))
        xy = np.asarray(support.position, dtype=float).reshape(-1)
        anchor[0:3, 3] = (xy[0], xy[1], self.config.ground_height)
        torso = anchor @ np.linalg.inv(sole_in_torso)
        q = self.model.configuration(joints, torso[0:3, 3], torso[0:3, 0:3])
        # the other sole: where the kinematics put it, flattened onto the ground (no jump)
        poses = {}
        for side, sole in ((Side.LEFT, left), (Side.RIGHT, right)):
            world = torso @ sole
            if side is Side(support.side):
                world = anchor
            position = np.array([world[0, 3], world[1, 3], self.config.ground_height])
            poses[side] = (position, rotation_yaw(world[0:3, 0:3]))
        self._scheduler.reset(poses[Side.LEFT][0], poses[Side.LEFT][1], poses[Side.RIGHT][0],
                              poses[Side.RIGHT][1])
        self._q = q
        return ''

    def _reanchor(self, measured) -> None:
        """Measured joints, base re-placed so the current support sole keeps its model pose."""
        model = self.model
        pin.framesForwardKinematics(model.model, model.data, self._q)
        frame = model.left_sole if self._last_phase is not Phase.RIGHT_STANCE else model.right_sole
        sole_world = model.data.oMf[frame].homogeneous
        joints = model.clamp(measured)
        left, right, _ = model.soles_and_com_in_torso(joints)
        sole_in_torso = left if frame == model.left_sole else right
        torso = sole_world @ np.linalg.inv(sole_in_torso)
        self._q = model.configuration(joints, torso[0:3, 3], torso[0:3, 0:3])

    def _unreachable_step(self, footsteps, time) -> str:
        """Check the next step of each side against the other sole (in sequence) [m, rad]."""
        if not self._scheduler.initialised:
            return ''
        bounds = self.config.step_bounds
        # a swinging foot counts where it lands (the next step is placed relative to that)
        scheduler = self._scheduler
        latest = {Side.LEFT: scheduler.landing_pose(Side.LEFT),
                  Side.RIGHT: scheduler.landing_pose(Side.RIGHT)}
        upcoming = sorted((s for s in footsteps if s.touchdown > time), key=lambda s: s.touchdown)
        seen = set()
        for step in upcoming:
            side = Side(step.side)
            if side in seen:
                continue
            seen.add(side)
            other_position, other_yaw = latest[side.other()]
            xy = np.asarray(step.position, dtype=float).reshape(-1)
            z = xy[2] if xy.size > 2 else self.config.ground_height
            point = np.array([xy[0], xy[1], z])
            forward, left, up = (rotation_z(other_yaw).T @ (point - other_position)).tolist()
            lateral = left if side is Side.LEFT else -left
            yaw = wrap_angle(float(step.yaw) - other_yaw)
            if not (-bounds.max_backward <= forward <= bounds.max_forward
                    and bounds.min_width <= lateral <= bounds.max_width
                    and abs(yaw) <= bounds.max_yaw and abs(up) <= bounds.max_height):
                return (f'{side.name.lower()} step at ({xy[0]:.3f}, {xy[1]:.3f}) is '
                        f'({forward:.3f}, {lateral:.3f}) m, {yaw:.2f} rad from the other sole: '
                        'outside the reachable region')
            latest[side] = (point, float(step.yaw))
            if len(seen) == 2:
                break
        return ''

    def _contact_mismatch(self, footsteps, time) -> str:
        """A plan placing a grounded foot elsewhere (a step never taken) [m]."""
        seen = set()
        for step in footsteps:
            side = Side(step.side)
            if side in seen or not step.touchdown <= time < step.liftoff:
                continue
            seen.add(side)
            if not self._scheduler.in_contact(side):
                continue
            position, _ = self._scheduler.contact_pose(side)
            xy = np.asarray(step.position, dtype=float).reshape(-1)[:2]
            if _norm(xy - position[:2]) > self.config.max_contact_mismatch:
                return (f'the plan has the {side.name.lower()} foot on the ground at '
                        f'({xy[0]:.3f}, {xy[1]:.3f}) but it stands at ({position[0]:.3f}, '
                        f'{position[1]:.3f}): a step that was not taken')
        return ''

    def _solve(self, q, targets: dict[Side, FootTarget], com_target, com_velocity, dt):
        """One prioritised IK step; returns (q_next, saturated mask over the IK joints)."""
        cfg = self.config
        model, data = self.model.model, self.model.data
        gain = cfg.convergence_gain
        selection = self._selection
        q_ik, q_other = q[self._q_index_ik], q[self._q_index_other]

        # (it leaves in data the joint placements and Jacobians computeJointJacobians would:
        # the frame placements and Jacobians below read them)
        com_jacobian_full = pin.jacobianCenterOfMass(model, data, q, False).copy()
        com = data.com[0]

        # joints outside the IK: rate-limited motion toward the posture, compensated in the CoM
        # (np.clip of bounds -r dt <= r dt: the same floats)
        v_other = np.zeros(model.nv)
        if self._other.size:
            step = np.minimum(np.maximum(self._posture_other - q_other,
                                         self._minus_rate_other * dt), self._rate_other * dt)
            v_other[self._v_index_other] = step / dt

        # the soles' tasks, in the order of `targets`: 6 rows each (linear, then angular)
        sides = tuple(targets.values())
        errors = np.empty(6 * len(sides))
        feedforward = np.zeros(6 * len(sides))
        sole_jacobians, yaws = [], []
        for i, target in enumerate(sides):
            frame = self.model.left_sole if target.side is Side.LEFT else self.model.right_sole
            placement = pin.updateFramePlacement(model, data, frame)
            sole_jacobians.append(pin.getFrameJacobian(model, data, frame,
                                                       pin.ReferenceFrame.LOCAL_WORLD_ALIGNED))
            rotation_ref = rotation_z(target.yaw)
            np.multiply(target.linear_velocity, dt, out=feedforward[6 * i:6 * i + 3])
            feedforward[6 * i + 5] = target.yaw_rate * dt
            np.subtract(target.position, placement.translation, out=errors[6 * i:6 * i + 3])
            errors[6 * i + 3:6 * i + 6] = pin.log3(rotation_ref @ placement.rotation.T)
            yaws.append(target.yaw)
        sole_tasks = (feedforward + gain * (errors - feedforward)) / dt

        com_feedforward = com_velocity * dt
        com_delta = com_feedforward + gain * (com_target - com_feedforward - com)
        com_task = (com_delta - com_jacobian_full @ v_other * dt) / dt

        torso = pin.updateFramePlacement(model, data, self.model.torso)
        mean_yaw = math.atan2(sum(map(math.sin, yaws)), sum(map(math.cos, yaws)))
        # tilt compensation: the torso reference leans as the real robot does (see config)
        # (np.clip of the two products, per element: the same floats)
        limit = cfg.max_tilt_compensation
        roll, pitch = (min(max(cfg.tilt_compensation_gain * v, -limit), limit)
                       for v in self._tilt.tolist())
        torso_ref = (rotation_z(mean_yaw) @ _rotation_y(cfg.torso_pitch + pitch)
                     @ _rotation_x(roll))
        torso_jacobian = pin.getFrameJacobian(model, data, self.model.torso,
                                              pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[3:6]
        torso_delta = gain * pin.log3(torso_ref @ torso.rotation.T)

        # the task rows, then one product with S for all: contact soles (6 each, in the
        # order of `targets`), CoM (3), swing sole (6), torso orientation (3). (Each entry
        # of J S is one entry of J, or the sum of the coupled pair's: exact in any product.)
        contact = [i for i, target in enumerate(sides) if target.in_contact]
        swing = [i for i, target in enumerate(sides) if not target.in_contact]
        rows = np.concatenate([sole_jacobians[i] for i in contact] + [com_jacobian_full]
                              + [sole_jacobians[i] for i in swing] + [torso_jacobian])
        rows = rows @ selection
        tasks = np.concatenate([sole_tasks[6 * i:6 * i + 6] for i in contact] + [com_task]
                               + [sole_tasks[6 * i:6 * i + 6] for i in swing])
        n_contact = 6 * len(contact)
        levels = []
        if contact:
            levels.append((rows[:n_contact], tasks[:n_contact]))
        levels.append((rows[n_contact:-3], tasks[n_contact:]))
        levels.append((rows[-3:], torso_delta / dt))
        posture_delta = cfg.posture_gain * (self._posture_ik - q_ik)
        levels.append((self._posture_jacobian, posture_delta / dt))

        # the base twist has no bounds; the IK joints' rates keep u = 0 feasible
        nu = self._nu
        lower, upper = np.empty(nu), np.empty(nu)
        lower[:6], upper[:6] = -math.inf, math.inf
        np.minimum(np.maximum(self._minus_rate_ik, (self._lower_inner_ik - q_ik) / dt), 0.0,
                   out=lower[6:])
        np.maximum(np.minimum(self._rate_ik, (self._upper_inner_ik - q_ik) / dt), 0.0,
                   out=upper[6:])
        solution = solve_priorities(levels, lower, upper, damping=cfg.damping)
        velocity = selection @ solution.u + v_other
        q_next = pin.integrate(model, q, velocity * dt)
        # an IK joint is saturated when fixed by the solver or left exactly at a bound
        at_bound = solution.saturated[6:] | (solution.u[6:] <= lower[6:]) | (
            solution.u[6:] >= upper[6:])
        return q_next, at_bound

    def _errors(self, q, targets: dict[Side, FootTarget]) -> tuple[np.ndarray, float]:
        model, data = self.model.model, self.model.data
        com = pin.centerOfMass(model, data, q, False).copy()
        worst = 0.0
        for side, target in targets.items():
            frame = self.model.left_sole if side is Side.LEFT else self.model.right_sole
            placement = pin.updateFramePlacement(model, data, frame)
            worst = max(worst, _norm(target.position - placement.translation))
        return com, worst


MAX_GYRO_RATE = 10.0  # [rad/s] the ankle roll damper's bound on the roll rate


def _norm(vector: np.ndarray) -> float:
    """float(np.linalg.norm(vector)) of a real vector, which is sqrt(v . v), without its
    wrapper."""
    return math.sqrt(vector.dot(vector))


def _rotation(q: np.ndarray) -> np.ndarray:
    return pin.Quaternion(q[6], q[3], q[4], q[5]).normalized().toRotationMatrix()


def _rotation_x(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array((1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)).reshape(3, 3)  # (as rotation_z's)


def _rotation_y(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array((c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)).reshape(3, 3)  # (as rotation_z's)


def _with_time(command: WholeBodyCommand, seconds: float) -> WholeBodyCommand:
    # (the command is a new one, made by `_step` for this call and seen by no one yet: its
    # time is set in place rather than by copying the other eight fields into another)
    object.__setattr__(command, 'compute_time', seconds)
    return command
