"""Walk the NAO in PyBullet driven by the IS-MPC, closed loop and ROS-free (paper Sect. V-B).

Per 12 ms LoLA cycle:

    NaoSim (physics, sensors) -> StateEstimator (joints + IMU + FSR; or --ground-truth)
        -> IS-MPC (CoM/ZMP/footsteps on its LIP, optionally corrected towards the observation)
        -> WholeBodyController (CoM + swing foot + torso, pseudoinverse IK, tilt compensation
           from the IMU angle) -> joint targets

The gait generator is the assigned-footstep IS-MPC of ismpc_core.mpc on an evenly spaced plan
(stride = speed x step duration) by default, or, with --planner velocity, the velocity-driven
gait planner of ismpc_core.planner (run at the 12 ms control period).

Feedback into the MPC (off by default: --feedback-position / --feedback-velocity = 0, the MPC
runs on its own LIP, as the paper's plots suggest): each tick the LIP state is moved towards the
observed CoM, s <- s + k (observed - s_(t - delay)), with the observation re-anchored on the
planned support foot (--feedback-frame support; in odom the offset between the robot's and the
plan's feet makes an integrator with the kinematic controller and the robot walks away) and
compared with the state commanded `delay` ticks ago (the servo lag). A corrected state with no
feasible QP is dropped for the tick; a failed QP uses the shifted previous plan.

Reported (no asserts: a benchmark): fall (docs/outputs.md), velocity over 3 s windows
after the start transient and before the stop, fraction of contact samples whose true CoP lies in
the true support polygon (and with a 5 mm margin), torso tilt, CoM tracking, estimator error,
per-cycle times of MPC, whole-body controller and estimator, real-time factor.

Measured on this machine (2 shared cores; the p99 times vary 1-6 ms with the load):

    python benchmarks/pybullet_walk.py --duration 20                 # 0.08 m/s: no fall,
        v = 0.079-0.080 m/s (error <= 1.5 %), CoP in support 100 %, tilt <= 0.012 rad
    python benchmarks/pybullet_walk.py --planner velocity --duration 20     # 0.082 m/s, 100 %
    python benchmarks/pybullet_walk.py --speed 0.13 --ramp-steps 4 --duration 10
        # fastest meeting all criteria: 0.130 m/s, CoP 99.5 %; 0.14: 0.125 m/s, CoP 88 %;
        # 0.15 falls
    python benchmarks/pybullet_walk.py --duration 8 --push-force 24 [--push-time 6.3]
        # +-24 N for 0.1 s mid single support (either foot) survived, +-27 N falls;
        # --tilt-gain 0: <= 15 N, rocking on the sole edges (CoP in support ~84 %)

    python benchmarks/pybullet_walk.py [--speed 0.08] [--duration 15] [--ground-truth]
        [--push-force 10 --push-time 6] [--planner assigned|velocity] [--gui] [--json FILE]
"""

import argparse
import collections
from dataclasses import dataclass
import importlib.util
import json
import math
from pathlib import Path
import sys
import time

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this tree, not an installed copy

from ismpc_core.estimation import (
    EstimatorConfig,
    EstimatorInput,
    StateEstimator,
    rotation_of_quaternion,
    rpy_of,
)
from ismpc_core.footsteps import SupportSequence
from ismpc_core.mpc import IsMpc, IsMpcConfig
from ismpc_core.types import PlannedFootstep, PlannerObservation, Side, VelocityReference
from ismpc_core.wholebody import (
    HeightBlend,
    RobotModel,
    StiffnessRamp,
    WholeBodyConfig,
    WholeBodyController,
    WholeBodyReference,
)
from ismpc_sim_bridge import model as nao
from ismpc_sim_bridge.physics import NaoSim


def straight_plan(n_steps: int, stride: float, width: float, step_duration: float,
                  double_support_duration: float, start_time: float,
                  first_support: Side = Side.RIGHT, ramp_steps: int = 0) -> SupportSequence:
    """Evenly spaced straight walk that ends with the feet side by side, then stands.

    Support 0: standing between the feet at (0, +-width/2); support 1: `first_support` where it
    stands (x = 0); support i: x = (i - 1) stride, alternating sides; the last step lands beside
    the previous one (same x) and a final standing support centred between them follows.

    Args:
        n_steps: walking supports (>= 2).
        stride: x distance between consecutive footsteps [m].
        width: lateral sole-centre distance [m].
        step_duration: T_step [s].
        double_support_duration: T_ds [s].
        start_time: touchdown of support 1 (end of standing) [s].
        first_support: foot supporting the first swing.
        ramp_steps: the stride ramps linearly up over this many first steps and down over as
            many last ones (0 = full stride at once).

    Returns:
        The plan (covers all time).
    """
    centres, sides = [(0.0, 0.0)], [-1]
    side = first_support
    x = 0.0
    for i in range(n_steps):
        # the stride grows over the first `ramp_steps` steps and shrinks over the last ones
        if 0 < i < n_steps - 1:
            x += stride * min(1.0, i / ramp_steps, (n_steps - 1 - i) / ramp_steps) \
                if ramp_steps > 0 else stride
        centres.append((x, width / 2 if side is Side.LEFT else -width / 2))
        sides.append(int(side))
        side = side.other()
    centres.append((centres[-1][0], 0.0))
    sides.append(-1)
    touchdowns = [start_time + i * step_duration for i in range(n_steps + 1)]
    return SupportSequence(centres=np.array(centres), yaws=np.zeros(len(centres)),
                           sides=np.array(sides), touchdowns=np.array(touchdowns),
                           double_support_duration=double_support_duration, end_time=math.inf)


def plan_footsteps(plan: SupportSequence, origin: np.ndarray, width: float
                   ) -> list[PlannedFootstep]:
    """The plan's supports as timed footsteps in odom for the whole-body controller.

    Support i (i >= 1) lands at t_i and its foot lifts at t_(i+2) + T_ds (when the step after
    the next begins its swing); the two initial feet are on the ground since -inf.
    """
    ds = plan.double_support_duration
    supports = [(Side(int(plan.sides[i])), origin + plan.centres[i], plan.touchdowns[i - 1])
                for i in range(1, len(plan.centres)) if plan.sides[i] >= 0]
    first = supports[0][0]
    other = first.other()
    other_y = width / 2 if other is Side.LEFT else -width / 2
    steps = [PlannedFootstep(other, origin + np.array([0.0, other_y]), 0.0, -math.inf,
                             supports[0][2] + ds)]
    for i, (side, centre, touchdown) in enumerate(supports):
        liftoff = supports[i + 1][2] + ds if i + 1 < len(supports) else math.inf
        # the foot of the second-to-last support stays: the last step lands beside it
        if i == len(supports) - 2:
            liftoff = math.inf
        steps.append(PlannedFootstep(side, centre, 0.0, -math.inf if i == 0 else touchdown,
                                     liftoff))
    return sorted(steps, key=lambda s: s.touchdown)


@dataclass
class PlannerTick:
    """What the gait generator gives the loop each cycle."""

    reference: WholeBodyReference
    zmp: np.ndarray
    ok: bool
    tick_time: float
    message: str = ''


class AssignedFootstepGait:
    """IS-MPC with assigned footsteps (ismpc_core.mpc), ticked every control cycle.

    The MPC predicts on its own sampling (delta = 0.01 s) but is solved every control period and
    its first ZMP velocity is applied over that period (exact LIP integration), so its LIP state
    is always at the control instant.

    Args:
        plan: footstep plan in the plan frame (origin at the initial feet midpoint).
        origin: plan frame origin in odom (x, y) [m].
        width: lateral foot distance [m].
        config: MPC parameters.
        com_xy: initial CoM (x, y) in odom [m].
        com_z_start: initial CoM height [m]; blended to config.com_height over `rise_duration`.
        start_time: time of the first tick [s].
        control_period: [s].
        feedback_position, feedback_velocity: state-feedback gains in [0, 1].
        feedback_delay: the observation at t is compared with the state commanded this many
            ticks before (the servo and measurement lag) [ticks].
        rise_duration: CoM height blend duration [s].
    """

    def __init__(self, plan, origin, width, config: IsMpcConfig, com_xy, com_z_start,
                 start_time, control_period, feedback_position=0.0, feedback_velocity=0.0,
                 feedback_delay=2, rise_duration=1.0):
        self.mpc = IsMpc(config, plan)
        self.plan = plan
        self.origin = np.asarray(origin, dtype=float)
        self.footsteps = plan_footsteps(plan, self.origin, width)
        xy = np.asarray(com_xy, dtype=float) - self.origin
        self.state = np.array([xy, np.zeros(2), xy])
        self.control_period = control_period
        self.kp, self.kv = feedback_position, feedback_velocity
        self._height = _height_blend(start_time, com_z_start, config.com_height, rise_duration)
        self._sequence = np.zeros((1, 2))
        self._since = 0.0
        self._history = collections.deque(maxlen=max(1, feedback_delay))

    def step(self, t: float, com_xy=None, com_velocity_xy=None) -> PlannerTick:
        start = time.perf_counter()
        predicted = self.state.copy()
        history = [old.copy() for old in self._history]
        # the robot follows the reference with a lag: compare the observation with the state
        # commanded `delay` ticks ago, so only disturbances (not the lag) are fed back
        past = self._history[0] if len(self._history) == self._history.maxlen else self.state
        for row, observed, gain in ((0, com_xy, self.kp), (1, com_velocity_xy, self.kv)):
            if observed is None or gain == 0.0:
                continue
            offset = self.origin if row == 0 else 0.0
            error = gain * (np.asarray(observed) - offset - past[row])
            self.state[row] += error
            for old in self._history:
                old[row] += error
        result = self.mpc.step(self.state, t)
        message = ''
        if result.control is None and not np.array_equal(self.state, predicted):
            # the corrected state has no stable, feasible plan within the ZMP boxes (the
            # footsteps are assigned, they cannot adapt): drop this tick's correction
            self.state = predicted
            self._history = collections.deque(history, maxlen=self._history.maxlen)
            message = 'feedback dropped (infeasible)'
            result = self.mpc.step(self.state, t)
        ok = result.control is not None
        if ok:
            self._sequence, self._since = result.control_sequence, 0.0
            control = result.control
        else:
            # the shifted previous plan (MpcStatus FALLBACK)
            self._since += self.control_period
            k = min(int(self._since / self.mpc.dt), self._sequence.shape[0] - 1)
            control = self._sequence[k]
            message = f'fallback: {result.detail}'
        self.state = self.mpc.model.integrate(self.state, control, self.control_period)
        self._history.append(self.state.copy())
        t_next = t + self.control_period
        z, vz = self._height(t_next)
        plan = tuple(s for s in self.footsteps if s.liftoff > t)
        contact = tuple(s for s in plan if s.touchdown <= t)
        future = tuple(s for s in plan if s.touchdown > t)
        reference = WholeBodyReference(
            t_next, np.array([*(self.state[0] + self.origin), z]),
            np.array([*self.state[1], vz]), contact + future)
        return PlannerTick(reference, self.state[2] + self.origin, ok,
                           time.perf_counter() - start, message)


class VelocityGait:
    """The velocity-driven gait planner (ismpc_core.planner), ticked every control cycle.

    The planner runs at the control period (12 ms: T_step = 25 samples, T_ds rounded to whole
    samples) and is given, as its observation, its own predicted CoM state corrected towards
    the measurement as AssignedFootstepGait does (gains 1 and delay 0 = the raw measurement).

    Args:
        args: command-line options (speed, timing, gains).
        com_xy: initial CoM (x, y) [m].
        yaw: initial heading [rad].
        feet: ((left x, y), (right x, y)) initial sole centres [m].
        com_z_start: initial CoM height [m].
        start_time: time of the first tick [s].
        control_period: [s].
    """

    def __init__(self, args, com_xy, yaw, feet, com_z_start, start_time, control_period):
        from ismpc_core import planner as gp

        dt = control_period
        self.config = gp.GaitPlannerConfig(
            sampling_period=dt, com_height=args.com_height,
            step_duration=round(args.step_duration / dt) * dt,
            double_support_duration=round(args.double_support_duration / dt) * dt,
            horizon_duration=round(args.horizon / dt) * dt,
            velocity_average_samples=int(round(2 * args.step_duration / dt)),
            zmp_box_size=args.zmp_box, tail=args.tail,
            foot_separation=float(np.linalg.norm(np.subtract(feet[0], feet[1]))))
        self.planner = gp.GaitPlanner(self.config)
        self.planner.reset(start_time, np.asarray(com_xy, dtype=float), yaw, feet=feet)
        self.args = args
        self.walk_start = start_time + args.settle
        self.walk_end = self.walk_start + args.duration
        self.control_period = dt
        self.state = np.array([np.asarray(com_xy, dtype=float), np.zeros(2)])
        self.kp, self.kv = args.feedback_position, args.feedback_velocity
        self._history = collections.deque(maxlen=max(1, args.feedback_delay))
        # until the first tick: both feet down where they are
        self.footsteps = [PlannedFootstep(side, np.asarray(xy, dtype=float), yaw, -math.inf,
                                          math.inf) for side, xy in zip(Side, feet)]
        self._height = _height_blend(start_time, com_z_start, args.com_height)

    def step(self, t, com_xy=None, com_velocity_xy=None) -> PlannerTick:
        start = time.perf_counter()
        past = self._history[0] if len(self._history) == self._history.maxlen else self.state
        for row, observed, gain in ((0, com_xy, self.kp), (1, com_velocity_xy, self.kv)):
            if observed is None or gain == 0.0:
                continue
            error = gain * (np.asarray(observed) - past[row])
            self.state[row] += error
            for old in self._history:
                old[row] += error
        vx = self.args.speed if self.walk_start <= t < self.walk_end else 0.0
        out = self.planner.step(PlannerObservation(self.state[0].copy(), self.state[1].copy()),
                                VelocityReference(vx, 0.0, 0.0), t)
        self.state = np.array([out.com_position[:2], out.com_velocity[:2]])
        self._history.append(self.state.copy())
        self.footsteps = list(out.footsteps)
        t_next = t + self.control_period
        z, vz = self._height(t_next)
        reference = WholeBodyReference(t_next, np.array([*out.com_position[:2], z]),
                                       np.array([*out.com_velocity[:2], vz]),
                                       tuple(out.footsteps))
        ok = int(out.status) in (0, 1)
        return PlannerTick(reference, np.asarray(out.zmp), ok, time.perf_counter() - start,
                           out.message)


def _height_blend(start_time: float, start_height: float, height: float, duration=1.0):
    """t -> (CoM z, z rate): the measured height blended into the walking one (quintic)."""
    blend = HeightBlend(duration)
    blend.start(start_time, start_height)

    def height_at(t):
        position, velocity = blend.apply(t, np.array([0.0, 0.0, height]), np.zeros(3))
        return position[2], velocity[2]

    return height_at


def support_relative_com(robot, gait, sensors, estimate, truth, t, ground_truth):
    """Observed CoM (x, y) in odom, re-anchored on the planned support foot (feet).

    The kinematic controller places the CoM relative to the planned feet, so feeding back an
    odom CoM that is offset (slipped feet, odometry drift) makes an integrator: the MPC shifts
    by the offset, the controller moves the robot by it, and so on. Relative to the support
    foot the observation is drift-free: planned support sole + (CoM - sole) measured, from the
    joints and the torso orientation (estimate) or from the simulator (ground truth); in double
    support the mean over both feet.
    """
    contact = [s for s in gait.footsteps if s.touchdown <= t < s.liftoff]
    if not contact:
        return estimate.com_position[:2]
    if ground_truth:
        soles = {Side.LEFT: truth.left_sole_position, Side.RIGHT: truth.right_sole_position}
        com = truth.com_position
        offsets = [(com - soles[Side(s.side)])[:2] for s in contact]
    else:
        left, right, com_in_torso = robot.soles_and_com_in_torso(sensors.joint_positions)
        rotation = rotation_of_quaternion(estimate.torso_orientation)
        soles = {Side.LEFT: left, Side.RIGHT: right}
        offsets = [(rotation @ (com_in_torso - soles[Side(s.side)][0:3, 3]))[:2]
                   for s in contact]
    planned = [np.asarray(s.position, dtype=float)[:2] for s in contact]
    return np.mean(planned, axis=0) + np.mean(offsets, axis=0)


def support_polygon_contains(point_xy, feet, margin: float = 0.0) -> bool:
    """Whether a point lies in the convex hull of the soles in `feet`, shrunk by `margin`.

    Args:
        point_xy: (2,) [m].
        feet: list of (sole position (3,), sole quaternion (4,)) of the feet in contact.
        margin: inward distance [m].
    """
    corners = []
    for position, quaternion in feet:
        rotation = rotation_of_quaternion(quaternion)
        corners.extend((position + rotation @ c)[:2] for c in nao.SOLE_CORNERS_IN_SOLE)
    hull = _convex_hull(np.array(corners))
    p = np.asarray(point_xy, dtype=float)
    for a, b in zip(hull, np.roll(hull, -1, axis=0)):
        edge = b - a
        # counter-clockwise hull: inside = left of every edge by at least the margin
        cross = edge[0] * (p[1] - a[1]) - edge[1] * (p[0] - a[0])
        if cross / max(np.linalg.norm(edge), 1e-12) < margin - 1e-9:
            return False
    return True


def _convex_hull(points: np.ndarray) -> np.ndarray:
    """Monotone chain, counter-clockwise, no repeated end point."""
    pts = sorted(map(tuple, points))

    def half(sequence):
        out = []
        for p in sequence:
            while len(out) >= 2 and ((out[-1][0] - out[-2][0]) * (p[1] - out[-2][1])
                                     - (out[-1][1] - out[-2][1]) * (p[0] - out[-2][0])) <= 0:
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(reversed(pts))
    return np.array(lower[:-1] + upper[:-1])


def run(args) -> dict:
    sim = NaoSim(seed=args.seed, gui=args.gui)
    sample = sim.reset(stiffness=args.initial_stiffness)
    truth = sample.ground_truth
    dt = sim.config.lola_cycle
    robot = RobotModel.from_urdf(nao.urdf_path())
    controller = WholeBodyController(robot, WholeBodyConfig(
        swing_apex_height=args.apex_height, control_period=dt,
        convergence_gain=args.convergence_gain, tilt_compensation_gain=args.tilt_gain))
    torso_yaw = rpy_of(rotation_of_quaternion(truth.torso_orientation))[2]
    estimator = StateEstimator(robot, EstimatorConfig(
        initial_torso_xy=(float(truth.torso_position[0]), float(truth.torso_position[1])),
        initial_yaw=torso_yaw, gravity=sim.config.gravity))
    ramp = StiffnessRamp(duration=args.ramp_duration)
    ramp.start(sample.time, initial=args.initial_stiffness)

    left, right = truth.left_sole_position[:2], truth.right_sole_position[:2]
    origin = 0.5 * (left + right)
    width = float(np.linalg.norm(left - right))
    gait_start = args.ramp_duration
    walk_start = gait_start + args.settle
    stride = args.speed * args.step_duration
    n_steps = max(2, int(round(args.duration / args.step_duration)))
    mpc_config = IsMpcConfig(com_height=args.com_height, horizon_duration=args.horizon,
                             tail=args.tail, zmp_box_size=args.zmp_box)
    if args.planner == 'velocity':
        gait = VelocityGait(args, truth.com_position[:2], torso_yaw, (left, right),
                            truth.com_position[2], gait_start, dt)
    else:
        plan = straight_plan(n_steps, stride, width, args.step_duration,
                             args.double_support_duration, walk_start,
                             ramp_steps=args.ramp_steps)
        gait = AssignedFootstepGait(plan, origin, width, mpc_config, truth.com_position[:2],
                                    truth.com_position[2], gait_start, dt,
                                    args.feedback_position, args.feedback_velocity,
                                    args.feedback_delay)
    walk_end = walk_start + n_steps * args.step_duration
    end_time = walk_end + args.tail_time
    push_time = None
    if args.push_force:
        # the push starts so that its 0.1 s (by default) is centred in a single support
        k = max(0, int(math.floor((args.push_time - walk_start) / args.step_duration)))
        single = args.step_duration - args.double_support_duration
        push_time = (walk_start + k * args.step_duration + args.double_support_duration
                     + 0.5 * (single - args.push_duration))

    hold = sample.sensors.joint_positions.copy()
    indexes = list(range(nao.NUM_LOLA_JOINTS))
    log = {key: [] for key in ('t', 'com_true', 'vel_true', 'com_est', 'com_ref', 'torso',
                               'cop_in', 'cop_margin', 'mpc_time', 'wbc_time', 'est_time',
                               'zmp_ref', 'cop', 'tilt')}
    statuses: dict[str, int] = {}
    mpc_failures = 0
    feedback_dropped = 0
    first_failure = None
    pushed = False
    wall_start = time.perf_counter()
    while sample.time < end_time - 1e-9 and not sample.fall.fell:
        t = sample.time
        sensors = sample.sensors
        truth = sample.ground_truth
        begin = time.perf_counter()
        estimate = estimator.update(EstimatorInput(sensors.joint_positions, sensors.accelerometer,
                                                   sensors.gyroscope, sensors.fsr, sensors.angle),
                                    t)
        log['est_time'].append(time.perf_counter() - begin)
        if args.ground_truth:
            com_xy, com_v = truth.com_position[:2], truth.com_velocity[:2]
        else:
            com_xy, com_v = estimate.com_position[:2], estimate.com_velocity[:2]
        if args.feedback_frame == 'support':
            com_xy = support_relative_com(robot, gait, sensors, estimate, truth, t,
                                          args.ground_truth)
        if not ramp.done(t):
            sim.apply_joint_stiffnesses(indexes, [ramp.value(t)] * len(indexes))
            sim.apply_joint_positions(indexes, hold.tolist())
        else:
            if not np.all(sensors.joint_stiffnesses >= ramp.target - 1e-6):
                sim.apply_joint_stiffnesses(indexes, [ramp.target] * len(indexes))
            tick = gait.step(t, com_xy, com_v)
            feedback_dropped += tick.message.startswith('feedback dropped')
            if not tick.ok:
                mpc_failures += 1
                first_failure = t if first_failure is None else first_failure
            log['mpc_time'].append(tick.tick_time)
            command = controller.step(sensors.joint_positions, tick.reference, t,
                                      torso_tilt=sensors.angle)
            statuses[command.status.name] = statuses.get(command.status.name, 0) + 1
            log['wbc_time'].append(command.compute_time)
            sim.apply_joint_positions(indexes, command.joint_positions.tolist())
            log['com_ref'].append(tick.reference.com_position)
            log['zmp_ref'].append(tick.zmp)
        if push_time is not None and not pushed and t >= push_time - 1e-9:
            sim.push((0.0, args.push_force, 0.0), args.push_duration, '')
            pushed = True
        log['t'].append(t)
        log['com_true'].append(truth.com_position)
        log['vel_true'].append(truth.com_velocity)
        log['com_est'].append(estimate.com_position)
        log['torso'].append(truth.torso_position)
        torso_z = rotation_of_quaternion(truth.torso_orientation)[2, 2]
        log['tilt'].append(math.acos(min(1.0, torso_z)))
        if truth.cop is not None:
            feet = []
            if truth.left_normal_force > 0.0:
                feet.append((truth.left_sole_position, truth.left_sole_orientation))
            if truth.right_normal_force > 0.0:
                feet.append((truth.right_sole_position, truth.right_sole_orientation))
            if feet:
                log['cop_in'].append(support_polygon_contains(truth.cop[:2], feet))
                log['cop_margin'].append(support_polygon_contains(truth.cop[:2], feet, 0.005))
                log['cop'].append(truth.cop[:2])
        sample = sim.step_cycle()
    wall = time.perf_counter() - wall_start
    final_time = sample.time
    sim.close()

    t = np.array(log['t'])
    torso = np.array(log['torso'])
    com_true, com_est = np.array(log['com_true']), np.array(log['com_est'])
    # velocity: torso x displacement over 3 s windows, from 1.5 s after the walk starts to the
    # last full window before the walk slows down (the transients excluded)
    windows = []
    w0 = walk_start + args.transient
    steady_end = walk_end - (args.ramp_steps + 1) * args.step_duration  # before slowing down
    while w0 + args.window <= min(steady_end, final_time) + 1e-9:
        i0, i1 = np.searchsorted(t, [w0, w0 + args.window])
        i1 = min(i1, len(t) - 1)
        windows.append(float((torso[i1, 0] - torso[i0, 0]) / (t[i1] - t[i0])))
        w0 += args.window
    windows = np.array(windows)
    command = args.speed
    velocity_errors = np.abs(windows - command) if windows.size else np.array([np.nan])
    n_ref = len(log['com_ref'])
    com_ref = np.array(log['com_ref'])
    tracking = np.linalg.norm(com_true[-n_ref + 1:] - com_ref[:-1], axis=1) if n_ref > 1 \
        else np.zeros(1)
    est_error = np.linalg.norm(com_est - com_true, axis=1)
    ms = {name: np.array(log[name]) * 1e3 for name in ('mpc_time', 'wbc_time', 'est_time')}
    return {
        'fell': bool(sample.fall.fell), 'fall_time': sample.fall.fall_time,
        'fall_reason': sample.fall.reason, 'sim_time': float(final_time),
        'planner': args.planner, 'speed_command': command, 'stride': stride,
        'steps': n_steps, 'feedback': 'ground truth' if args.ground_truth else 'estimator',
        'walk_window_velocities': windows.tolist(),
        'velocity_error_mean': float(np.mean(velocity_errors)),
        'velocity_error_max': float(np.max(velocity_errors)),
        'velocity_error_relative_max': float(np.max(velocity_errors) / command)
        if command else math.nan,
        'distance_x': float(torso[-1, 0] - torso[0, 0]),
        'cop_in_support': float(np.mean(log['cop_in'])) if log['cop_in'] else math.nan,
        'cop_in_support_5mm_margin': float(np.mean(log['cop_margin']))
        if log['cop_margin'] else math.nan,
        'contact_samples': len(log['cop_in']),
        'torso_tilt_max': float(np.max(log['tilt'])),
        'com_tracking_error_max': float(tracking.max()),
        'com_tracking_error_rms': float(np.sqrt(np.mean(tracking ** 2))),
        'estimator_com_error_max': float(est_error.max()),
        'estimator_com_error_rms': float(np.sqrt(np.mean(est_error ** 2))),
        'mpc_fallbacks': mpc_failures, 'mpc_first_fallback_time': first_failure,
        'mpc_feedback_dropped': feedback_dropped,
        'controller_status_counts': statuses,
        'push_force': args.push_force, 'push_time': push_time,
        **{f'{name[:-5]}_ms_{q}': float(np.percentile(v, int(q[1:]))) if v.size else math.nan
           for name, v in ms.items() for q in ('p50', 'p99')},
        'real_time_factor': float(final_time / wall),
    }


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--gui', action='store_true')
    parser.add_argument('--planner', choices=('assigned', 'velocity'), default='assigned',
                        help="'velocity' needs ismpc_core/planner.py")
    parser.add_argument('--speed', type=float, default=0.08, help='[m/s] forward')
    parser.add_argument('--duration', type=float, default=15.0, help='[s] of walking')
    parser.add_argument('--settle', type=float, default=1.0,
                        help='[s] standing under the MPC before the first step')
    parser.add_argument('--tail-time', type=float, default=1.5,
                        help='[s] standing after the last step')
    parser.add_argument('--ramp-steps', type=int, default=0,
                        help='stride ramps up (and down at the end) over this many steps')
    parser.add_argument('--step-duration', type=float, default=0.3, help='[s]')
    parser.add_argument('--double-support-duration', type=float, default=0.1, help='[s]')
    parser.add_argument('--com-height', type=float, default=0.25, help='[m]')
    parser.add_argument('--horizon', type=float, default=0.6, help='[s]')
    parser.add_argument('--tail', default='periodic',
                        choices=('periodic', 'truncated', 'anticipative'))
    parser.add_argument('--zmp-box', type=float, default=0.02, help='[m] ZMP square side')
    parser.add_argument('--apex-height', type=float, default=0.015, help='[m] swing apex')
    parser.add_argument('--convergence-gain', type=float, default=0.5)
    parser.add_argument('--tilt-gain', type=float, default=0.75,
                        help='whole-body tilt compensation gain (IMU roll/pitch), [0, 1]')
    parser.add_argument('--ground-truth', action='store_true',
                        help='feed the MPC the true CoM instead of the estimate')
    parser.add_argument('--feedback-position', type=float, default=0.0,
                        help='MPC CoM position correction gain per tick, [0, 1]')
    parser.add_argument('--feedback-velocity', type=float, default=0.0,
                        help='MPC CoM velocity correction gain per tick, [0, 1]')
    parser.add_argument('--feedback-frame', choices=('support', 'odom'), default='support',
                        help='CoM position fed back relative to the support foot or in odom')
    parser.add_argument('--feedback-delay', type=int, default=2,
                        help='[ticks] lag between a commanded and an observed CoM')
    parser.add_argument('--push-force', type=float, default=0.0, help='[N] lateral (+y)')
    parser.add_argument('--push-time', type=float, default=6.0,
                        help='[s] the push goes in the single support after this time')
    parser.add_argument('--push-duration', type=float, default=0.1, help='[s]')
    parser.add_argument('--transient', type=float, default=1.5, help='[s] excluded at start')
    parser.add_argument('--window', type=float, default=3.0, help='[s] velocity window')
    parser.add_argument('--initial-stiffness', type=float, default=0.3)
    parser.add_argument('--ramp-duration', type=float, default=0.5, help='[s]')
    parser.add_argument('--json', help='also write the results to this file')
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    if args.planner == 'velocity' and importlib.util.find_spec('ismpc_core.planner') is None:
        print('ismpc_core.planner is not in this checkout: use --planner assigned')
        return 2
    results = run(args)
    for key, value in results.items():
        text = f'{value:.4f}' if isinstance(value, float) else str(value)
        print(f'{key:32s} {text}')
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as handle:
            json.dump(results, handle, indent=2)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
