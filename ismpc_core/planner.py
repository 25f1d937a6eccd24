"""The gait planner: IS-MPC with automatic footstep placement from a velocity reference (Sect. V).

One QP per control step. Decision vector (stacking order, blocks of the layout):

    x = (Xdot_z [N], X_z [N], Ydot_z [N], Y_z [N], x_f [S], y_f [S], v_c,ave [2])
         'ux'        'zx'     'uy'        'zy'     'fx'     'fy'     'v'

with S = ceil(T_h / T_step) footstep slots (the paper's S = T_h / T_step when it divides).

    min  ||Xdot_z||^2 + ||Ydot_z||^2 + w ||v_c,ave - v_c,ref||^2                        (15)
         (+ optional beta ||f - candidates||^2, off by default)
    s.t. v_c,ave = a' s_k + g' Xdot_z per axis (the mean CoM velocity of (15) as two
         auxiliary variables, so that P stays diagonal: ismpc_core.constraints.velocity)
         X_z = p x_z + P Xdot_z, as its sparse recursion                                (7)
         ZMP in the support region of each sample: the landing foot's square in single
         support, a box sliding between the feet in double support (linear: the timing is
         fixed, so the box centre is (1 - a) f_(j-1) + a f_j with known a), a box between the
         feet when standing                                                      (6), (8)
         stability constraint, unchanged by the footsteps (or, with the anticipative tail,
         affine in the last footstep)                                                 (14)
         each footstep in a box relative to the previous one, in its frame          Sect. V-A
         (or, kinematic_frame 'midline', in the frame midway between the two feet)

Orientations are planned before the QP (ismpc_core.gait.plan_yaws) from the yaw-rate
reference, so they change values, never the sparsity pattern.

The gait: the planner starts standing (double support, feet side by side). A non-zero
reference starts walking (one foot becomes the support after `start_delay`); a zero reference
closes the gait: the next free footstep lands beside the other foot (|along| <= stop_tolerance)
and the ZMP settles in the box between the feet (if that QP is infeasible, e.g. just after a
push, the stop is put off by one step). A footstep within `freeze_time` of its touchdown is
frozen.

When the nominal QP is infeasible (a push): from standing, a recovery step (one step, then
stand); else, with `step_timing_adaptation`, the same QP with other durations of the current
step, the smallest change first (ismpc_core.timing; again with the wide regions below when
those fail too); else a recovery plan on the same pattern whose ZMP regions are the real
soles minus `recovery_margin`, with a ZMP-to-centre cost that brings the CoM back over the
nominal squares (status INACCURATE, the excess in the message). When that fails too, the
shifted previous plan (FALLBACK); after `max_fallbacks` consecutive failures the planner comes
to rest (STOPPED, latched until reset()). `step()` never raises: bad references are held or
saturated and reported in `PlannerOutput.message`.

Two additions to the paper's loop, both parameters: integral action per step on the velocity
error (`velocity_integral_gain`), and how the measured state enters (`feedback_mode` 'state',
the paper's, or 'disturbance', the robot's, with its gains, dead bands and delay); and a late
observation is first predicted to the tick (`delay_compensation`). All three, with their
derivations, are in ismpc_core.feedback (`VelocityIntegral`, `StateFeedback`), with the
yaw-rate correction towards the commanded heading (`HeadingFeedback`).
"""

import copy
import dataclasses
from dataclasses import dataclass, field, fields
import itertools
import math
import time as _time

import numpy as np

from ismpc_core.constraints import FootstepKinematics, ZmpIntegration, ZmpRegion
from ismpc_core.constraints.velocity import VelocityAverage
from ismpc_core.context import QpContextBuilder
from ismpc_core.costs import (
    FootstepRegularization,
    SquaredNorm,
    VelocityTargetCost,
    ZmpCentreCostWithFootsteps,
)
from ismpc_core.errors import ConfigError
from ismpc_core.feedback import NO_OFFSET, HeadingFeedback, StateFeedback, VelocityIntegral
from ismpc_core.gait import (
    GaitSchedule,
    SupportKind,
    rotation,
)
from ismpc_core.lip import GRAVITY, LipModel
from ismpc_core.mpc import prediction_matrices, steps_of
from ismpc_core.qp import QpAssembler, VariableLayout
from ismpc_core.solvers import (
    SOLVER_NAMES,
    OsqpSettings,
    OsqpSolver,
    SolveStatus,
    make_solver,
)
from ismpc_core.stability import AnticipativeTail, StabilityConstraint, lambda_of
from ismpc_core.timing import StepTiming, validate_timing
from ismpc_core.types import (
    Phase,
    PlannedFootstep,
    PlannerObservation,
    PlannerOutput,
    PlannerStatus,
    VelocityReference,
)

TAILS = ('periodic', 'truncated', 'anticipative')
FEEDBACK_MODES = ('state', 'disturbance')
KINEMATIC_FRAMES = ('previous', 'midline')
STAGGER_STOPS = ('urgent', 'all')  # which stops may take a staggered closing step
ANCHOR_NOTE = 0.01  # [m] a re-anchoring this large is reported (and the tick not OK)
ANCHOR_REPLAN = 0.02  # [m] a re-anchoring this large re-plans from the measured state


def _in_plan_frame(feet, offset):
    """The measured feet moved by -offset (x, y) [m]: from the estimator's odometry to the
    plan's frame (`StateFeedback.frame_offset`). None stays None."""
    if feet is None or not (offset[0] or offset[1]):
        return feet
    dx, dy = float(offset[0]), float(offset[1])
    try:
        (lx, ly, lyaw), (rx, ry, ryaw) = feet.left, feet.right
    except (TypeError, ValueError):
        return feet  # misshaped: anchor() refuses it as it is
    return dataclasses.replace(feet, left=(lx - dx, ly - dy, lyaw),
                               right=(rx - dx, ry - dy, ryaw))


def _param(default, description, minimum=None, maximum=None):
    return field(default=default, metadata={'description': description, 'minimum': minimum,
                                            'maximum': maximum})


@dataclass(frozen=True)
class GaitPlannerConfig:
    """Parameters of the gait planner (defaults: NAO, the paper's Sect. V-B).

    Every field is a ROS parameter `planner.<field>` of the gait_planner node.
    """

    sampling_period: float = _param(0.01, 'delta, the control period [s]', 0.001, 0.1)
    com_height: float = _param(0.26, 'h_CoM of the LIP [m]', 0.05, 2.0)
    gravity: float = _param(GRAVITY, 'gravity [m/s^2]', 0.1, 100.0)
    step_duration: float = _param(0.3, 'T_step, touchdown to touchdown [s]', 0.02, 5.0)
    double_support_duration: float = _param(0.1, 'T_ds, part of T_step [s]', 0.0, 5.0)
    horizon_duration: float = _param(0.6, 'T_h [s]', 0.01, 10.0)
    velocity_weight: float = _param(1e4, 'w of cost (15)', 0.0, 1e9)
    velocity_average_samples: int = _param(60, 'nu of cost (15) [samples]: one gait period '
                                           'by default (the paper: 5, see the docs)', 1, 1000)
    footstep_weight: float = _param(0.0, 'weight of the footstep-to-candidate term '
                                    "(0 = off, the paper's cost)", 0.0, 1e9)
    zmp_box_size: float = _param(0.02, 'side of the ZMP square inside each foot [m]',
                                 0.001, 0.5)
    foot_separation: float = _param(0.1, 'nominal lateral distance of the sole centres [m]',
                                    0.01, 1.0)
    lateral_distance_min: float = _param(0.095, 'minimum lateral distance of consecutive '
                                         "footsteps, in the previous foot's frame [m]",
                                         0.0, 1.0)
    lateral_distance_max: float = _param(0.16, 'maximum lateral distance [m]', 0.01, 1.0)
    step_length_forward: float = _param(0.05, 'step length bound forward [m]', 0.0, 1.0)
    step_length_backward: float = _param(0.05, 'step length bound backward [m]', 0.0, 1.0)
    max_rotation: float = _param(0.25, 'bound on the yaw between consecutive feet [rad]',
                                 0.0, 1.5)
    tail: str = _param('periodic', 'tail of the stability constraint: periodic, truncated '
                       'or anticipative')
    freeze_time: float = _param(0.05, 'a footstep this close to touchdown is frozen [s]',
                                0.0, 5.0)
    stop_tolerance: float = _param(0.01, 'closing step: |along| distance to the other foot [m]',
                                   0.0, 0.5)
    stop_stagger: float = _param(0.0, 'closing step when the side-by-side one is infeasible '
                                 '(a fast walk): |along| up to this, before the stop is put '
                                 'off by one step; 0 = never [m]', 0.0, 0.5)
    stagger_stops: str = _param('urgent', 'which stops may stagger their closing step '
                                '(stop_stagger): urgent (a step() called with urgent=True: '
                                'the cmd_vel timeout, a lost estimate) or all (a zero '
                                'command too)')
    start_delay: float = _param(0.1, 'from the first walk command to the first touchdown [s]',
                                0.0, 5.0)
    max_fallbacks: int = _param(10, 'consecutive QP failures before STOPPED', 0, 100000)
    max_forward_velocity: float = _param(0.15, 'saturation of vx forward [m/s]', 0.0, 10.0)
    max_backward_velocity: float = _param(0.15, 'saturation of -vx (walking backwards) [m/s]',
                                          0.0, 10.0)
    max_lateral_velocity: float = _param(0.08, 'saturation of |vy| [m/s]', 0.0, 10.0)
    max_yaw_rate: float = _param(0.6, 'saturation of |wz| [rad/s]', 0.0, 10.0)
    velocity_deadband: float = _param(1e-3, 'a reference below this (all components) means '
                                      'stop [m/s, rad/s]', 0.0, 1.0)
    solver: str = _param('osqp', 'QP solver: osqp (default), clarabel or piqp')
    kinematic_frame: str = _param('previous', "frame of a landing foot's kinematic box: "
                                  "previous (the previous foot's yaw) or midline (midway "
                                  "between the two feet's yaws: no staggered steps when "
                                  'turning, see GaitSchedule.kinematic_yaw)')
    zmp_centre_weight: float = _param(0.0, 'weight of the ZMP-to-region-centre term (0 = '
                                      "the paper's cost)", 0.0, 1e9)
    recovery_centre_weight: float = _param(1e2, 'ZMP-to-centre weight in recovery plans',
                                           0.0, 1e9)
    velocity_integral_gain: float = _param(0.5, 'integral action per step on the velocity '
                                           'error (0 = cost (15) alone)', 0.0, 2.0)
    state_feedback_position: float = _param(1.0, 'gain on the measured CoM position (1 = '
                                            'measured every tick, the paper; 0 = own LIP)',
                                            0.0, 1.0)
    state_feedback_velocity: float = _param(1.0, 'gain on the measured CoM velocity', 0.0, 1.0)
    feedback_mode: str = _param('state', 'what the gains act on: state (the measured state '
                                'against the prediction, the paper) or disturbance (against '
                                'the state planned feedback_delay earlier, see '
                                'StateFeedback.state)')
    feedback_delay: float = _param(0.02, 'disturbance mode: how far the measured CoM lags '
                                   "the planned one (the whole-body controller's tracking "
                                   'lag) [s]', 0.0, 0.5)
    feedback_deadband_position: float = _param(0.0, 'disturbance mode: CoM position '
                                               'deviations below this are noise [m]',
                                               0.0, 0.5)
    feedback_deadband_velocity: float = _param(0.0, 'disturbance mode: CoM velocity '
                                               'deviations below this are noise [m/s]',
                                               0.0, 5.0)
    state_feedback_dcm: float = _param(0.0, 'disturbance mode: gain on the deviation of the '
                                       'measured divergent component (DCM, x + xdot / omega) '
                                       'from the planned one, fed back into the DCM alone (the '
                                       'convergent component x - xdot / omega kept as planned)',
                                       0.0, 1.0)
    feedback_deadband_dcm: float = _param(0.0, 'disturbance mode: DCM deviations below this are '
                                          'noise [m]', 0.0, 0.5)
    heading_feedback_gain: float = _param(0.0, 'yaw-rate correction per radian of the '
                                          'measured heading behind the commanded one (0 = '
                                          'off; the observation must carry a heading) [1/s]',
                                          0.0, 10.0)
    heading_feedback_deadband: float = _param(0.0, "heading errors below this are the gait's "
                                              'own yaw sway: not corrected [rad]', 0.0, 1.0)
    feedback_bias_time_constant: float = _param(0.0, 'disturbance mode: the deviation is '
                                                'taken relative to its own low-passed mean '
                                                '(estimator drift, tracking bias) with this '
                                                'time constant (0 = no bias removal) [s]',
                                                0.0, 100.0)
    replan_divergence: float = _param(0.0, 'the measured CoM this far from the planned one '
                                      '(the deviation the feedback compares, bias removed) '
                                      'means the plan no longer describes the robot: plan '
                                      'from the measured state this tick (0 = never) [m]',
                                      0.0, 1.0)
    divergence_bound: float = _param(0.03, 'while the measured CoM is farther than this from '
                                     'the planned one (com_divergence) the tick is never '
                                     'OK: INACCURATE, saying so (0 = not checked) [m]',
                                     0.0, 1.0)
    anchor_distance: float = _param(0.0, 'with measured feet in the observation, the support '
                                    'is re-anchored on the measured foot when it is nearer '
                                    'than this to the planned one (farther: an estimator '
                                    'glitch, the plan keeps its own; 0 = never) [m]',
                                    0.0, 1.0)
    delay_compensation: bool = _param(True, 'predict an observation stamped before the tick '
                                      'to the tick time with the ZMP commanded since (False: '
                                      'use it as if measured at the tick)')
    recovery: bool = _param(True, 'when the nominal QP is infeasible (e.g. after a push), '
                            'plan with the ZMP allowed over the real sole')
    sole_length: float = _param(0.16, 'sole length, for the recovery plan [m]', 0.01, 1.0)
    sole_width: float = _param(0.088, 'sole width, for the recovery plan [m]', 0.01, 1.0)
    recovery_margin: float = _param(0.01, 'margin inside the sole edges in the recovery plan '
                                    '[m]', 0.0, 0.5)
    osqp_max_iter: int = _param(4000, 'OSQP iteration limit of the nominal QP', 10, 1000000)
    osqp_recovery_max_iter: int = _param(4000, 'OSQP iteration limit of the recovery QP (a '
                                         'push: the QPs are hard, a stop there is a fall)',
                                         10, 1000000)
    osqp_tolerance: float = _param(1e-4, 'OSQP eps_abs = eps_rel (1e-4: ZMP bounds met to '
                                   '~1e-5 m)', 1e-9, 1e-2)
    step_timing_adaptation: bool = _param(False, 'when the nominal QP is infeasible (a push), '
                                          'first try other durations of the current step, '
                                          'the smallest change first, before the recovery '
                                          'plan (ismpc_core.timing; False: the fixed timing)')
    single_support_min: float = _param(0.15, 'T_min: the shortest single support the timing '
                                       'adaptation may plan (lift-off to touchdown) [s]',
                                       0.0, 5.0)
    single_support_max: float = _param(0.4, 'T_max: the longest single support the timing '
                                       'adaptation may plan [s]', 0.0, 5.0)
    timing_resolution: float = _param(0.02, 'spacing of the durations the timing adaptation '
                                      'tries, from the planned one both ways (the bounds '
                                      'T_min and T_max are tried too) [s]', 0.0, 5.0)

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                continue
            if not math.isfinite(value):
                raise ConfigError(f.name, f'must be finite, got {value}')
            lo, hi = f.metadata.get('minimum'), f.metadata.get('maximum')
            if lo is not None and value < lo:
                raise ConfigError(f.name, f'must be >= {lo}, got {value}')
            if hi is not None and value > hi:
                raise ConfigError(f.name, f'must be <= {hi}, got {value}')
        if self.com_height <= 0.0 or self.sampling_period <= 0.0:
            raise ConfigError('com_height', 'com_height and sampling_period must be positive')
        dt = self.sampling_period
        n_step = steps_of(self.step_duration, dt, 'step_duration')
        if self.double_support_duration > 0.0:
            n_ds = steps_of(self.double_support_duration, dt, 'double_support_duration')
        else:
            n_ds = 0
        if n_ds >= n_step:
            raise ConfigError('double_support_duration',
                              f'must be shorter than step_duration {self.step_duration}, got '
                              f'{self.double_support_duration}')
        steps_of(self.horizon_duration, dt, 'horizon_duration')
        if self.horizon_duration < self.velocity_average_samples * dt:
            raise ConfigError('velocity_average_samples', 'the average must fit in the horizon')
        if self.tail not in TAILS:
            raise ConfigError('tail', f'unknown tail {self.tail!r}; use one of {TAILS}')
        if self.lateral_distance_min > self.lateral_distance_max:
            raise ConfigError('lateral_distance_min', 'must not exceed lateral_distance_max')
        if not (self.lateral_distance_min <= self.foot_separation
                <= self.lateral_distance_max):
            raise ConfigError('foot_separation', 'must lie in [lateral_distance_min, '
                                                 'lateral_distance_max]')
        if self.feedback_mode not in FEEDBACK_MODES:
            raise ConfigError('feedback_mode', f'unknown feedback mode {self.feedback_mode!r}; '
                                               f'use one of {FEEDBACK_MODES}')
        if self.kinematic_frame not in KINEMATIC_FRAMES:
            raise ConfigError('kinematic_frame', f'unknown frame {self.kinematic_frame!r}; use '
                                                 f'one of {KINEMATIC_FRAMES}')
        if self.stagger_stops not in STAGGER_STOPS:
            raise ConfigError('stagger_stops', f'unknown choice {self.stagger_stops!r}; use '
                                               f'one of {STAGGER_STOPS}')
        if self.solver not in SOLVER_NAMES:
            raise ConfigError('solver', f'unknown solver {self.solver!r}; use one of '
                                        f'{SOLVER_NAMES}')
        validate_timing(self)

    @classmethod
    def from_dict(cls, values: dict) -> 'GaitPlannerConfig':
        """Build from a mapping (YAML, ROS parameters); unknown keys are an error.

        Raises:
            ConfigError: an unknown key or a rejected value.
        """
        known = {f.name: f for f in fields(cls)}
        kwargs = {}
        for key, value in dict(values).items():
            if key not in known:
                raise ConfigError(key, f'unknown gait planner parameter; known: {sorted(known)}')
            default = known[key].default
            if isinstance(default, float) and isinstance(value, int) \
                    and not isinstance(value, bool):
                value = float(value)
            if type(value) is not type(default):
                raise ConfigError(key, f'must be a {type(default).__name__}, got {value!r}')
            kwargs[key] = value
        return cls(**kwargs)

    @property
    def horizon_steps(self) -> int:
        return steps_of(self.horizon_duration, self.sampling_period, 'horizon_duration')

    @property
    def step_samples(self) -> int:
        return steps_of(self.step_duration, self.sampling_period, 'step_duration')

    @property
    def double_support_samples(self) -> int:
        if self.double_support_duration <= 0.0:
            return 0
        return steps_of(self.double_support_duration, self.sampling_period,
                        'double_support_duration')

    @property
    def footstep_slots(self) -> int:
        """S: most touchdowns a horizon (t, t + T_h] can hold."""
        return int(math.ceil(self.horizon_steps / self.step_samples))


@dataclass
class _Plan:
    """What one tick decided (kept for freezing, fallback and output)."""

    k: int
    controls: np.ndarray          # (N, 2) ZMP velocities
    supports: list                # future supports with their planned positions
    zmp: np.ndarray               # (N, 2)


class GaitPlanner:
    """IS-MPC gait generation from a velocity reference (see the module docstring).

    Args:
        config: parameters.
        solver: QP solver with setup/update/solve (default: config.solver).
    """

    def __init__(self, config: GaitPlannerConfig | None = None, solver=None):
        self.config = config = config or GaitPlannerConfig()
        self.dt = dt = config.sampling_period
        self.model = LipModel(config.com_height, config.gravity)
        self.omega = self.model.omega
        self.N = N = config.horizon_steps
        self.S = S = config.footstep_slots
        self.n_step = config.step_samples
        self.n_ds = config.double_support_samples
        self.lam = lambda_of(self.omega, dt)
        self.n_tail = int(math.ceil(math.log(1e-6) / math.log(self.lam))) \
            if config.tail == 'anticipative' else 0
        self.gait = GaitSchedule(config, self.n_tail)
        self.timing = StepTiming(config) if config.step_timing_adaptation else None
        self.layout = VariableLayout([('ux', N), ('zx', N), ('uy', N), ('zy', N),
                                      ('fx', S), ('fy', S), ('v', 2)])
        self.stability = StabilityConstraint(self.omega, dt, N, AnticipativeTail(),
                                             f_blocks=('fx', 'fy'))
        phi, gamma = prediction_matrices(*self.model.transition(dt), N)
        self._phi, self._gamma = phi, gamma
        # the CoM rows, contiguous: com_(k+j) = phi_j[0] s_k + gamma_j[0] U
        self._com_phi = np.ascontiguousarray(phi[:, 0, :])
        self._com_gamma = np.ascontiguousarray(gamma[:, 0, :])
        self._prediction_offsets = dt * np.arange(1, N + 1)  # [s]
        nu = config.velocity_average_samples
        self._vel_g = gamma[:nu, 1, :].mean(axis=0)      # (N,)
        self.region = ZmpRegion(N, S, slot_period=self.n_step)
        # (n, 2) gathers of the solution: columns (x, y) of the ZMP velocities, the ZMP
        # samples and the footsteps
        L = self.layout
        self._u_columns = np.stack([L.index('ux'), L.index('uy')], axis=1)
        self._z_columns = np.stack([L.index('zx'), L.index('zy')], axis=1)
        self._f_columns = np.stack([L.index('fx'), L.index('fy')], axis=1)
        self.kinematics = FootstepKinematics(S)
        costs = [SquaredNorm(('ux', 'uy'), 1.0, 'zmp_velocity'),
                 VelocityTargetCost(config.velocity_weight)]
        if config.footstep_weight > 0.0:
            costs.append(FootstepRegularization(config.footstep_weight))
        # ZMP towards the region centres: zmp_centre_weight in nominal ticks (0 = the paper's
        # cost: the term is then left out of the pattern, its z-f cross terms cost ~20 % of a
        # tick), recovery_centre_weight in recovery plans (brings the CoM back over the
        # nominal squares, so that the nominal QP becomes feasible again). The recovery plans
        # have their own assembler (same constraints, this cost added) and solver.
        centre = ZmpCentreCostWithFootsteps(N, S)

        def make(extra_costs, qp_solver, max_iter):
            if qp_solver is None:
                if config.solver == 'osqp':
                    qp_solver = OsqpSolver(OsqpSettings(max_iter=max_iter,
                                                        eps_abs=config.osqp_tolerance,
                                                        eps_rel=config.osqp_tolerance))
                else:
                    qp_solver = make_solver(config.solver)
            return QpAssembler(self.layout, costs + extra_costs,
                               [ZmpIntegration(dt, N), self.region, self.stability,
                                self.kinematics, VelocityAverage(self._vel_g)],
                               qp_solver, variable_scale={'ux': 1.0 / dt, 'uy': 1.0 / dt},
                               shift_blocks=('ux', 'zx', 'uy', 'zy'))

        # an injected solver (tests) is copied for the recovery QP before either is set up
        recovery_solver = None if solver is None else copy.deepcopy(solver)
        self.qp = make([centre] if config.zmp_centre_weight > 0.0 else [], solver,
                       config.osqp_max_iter)
        self.recovery_qp = make([centre], recovery_solver, config.osqp_recovery_max_iter)
        self.contexts = QpContextBuilder(config, self.gait, self.region, self.lam, dt, N, S,
                                         self.n_tail, self.n_step, self.n_ds,
                                         phi[:nu, 1, :].mean(axis=0))
        self.feedback = StateFeedback(config, self.model)
        self.heading_feedback = HeadingFeedback(config)
        self.velocity_integral = VelocityIntegral(config)
        self.reset(0.0, np.zeros(2))

    # ------------------------------------------------------------------ state

    def reset(self, time: float, com_position_xy, yaw: float = 0.0, feet=None,
              keep_frame: bool = False, frame_offset=None) -> None:
        """Start standing at `time`: feet side by side around the CoM (or at `feet`).

        Args:
            time: the planner's time origin [s].
            com_position_xy: CoM (x, y) [m]; the ZMP starts under it.
            yaw: heading of both feet [rad].
            feet: optional ((left x, y), (right x, y)) sole centres [m].
            keep_frame: keep the feedback's offset of the measurement from the plan's
                frame (`StateFeedback.reset`): a restart from the feet whole_body stands on.
            frame_offset: that offset, (2, 2) rows (CoM position, velocity), when known.

        Raises:
            StateError: non-finite arguments.
        """
        com = np.asarray(com_position_xy, dtype=float).reshape(2)
        if not (np.all(np.isfinite(com)) and math.isfinite(yaw)):
            from ismpc_core.errors import StateError
            raise StateError(f'reset: non-finite CoM {com.tolist()} or yaw {yaw}')
        if feet is None:
            offset = rotation(yaw) @ np.array([0.0, self.config.foot_separation / 2.0])
            left, right = com + offset, com - offset
        else:
            left, right = (np.asarray(f, dtype=float).reshape(2) for f in feet)
        self.gait.reset(time, left, right, yaw)
        self.feedback.reset(com, keep_frame=keep_frame, frame_offset=frame_offset)
        self.heading_feedback.reset(yaw)
        self.velocity_integral.clear()
        self._plan: _Plan | None = None
        self._reference = VelocityReference()
        self._failures = 0
        self._stopped = False
        self._previous_slots = {}
        self._support_divergence = 0.0  # [m] at the last re-anchoring (GaitSchedule.anchor)
        self._staggered = None  # touchdown [samples] of the staggered closing step planned

    @property
    def stopped(self) -> bool:
        """True once the planner has given up walking (until reset)."""
        return self._stopped

    @property
    def heading(self) -> float:
        """Heading of the robot: the mean yaw of the two feet [rad]."""
        return self.gait.heading()

    @property
    def standing(self) -> bool:
        """True when the last support is a stand (at rest or coming to rest)."""
        return self.gait.committed[-1].kind is SupportKind.STAND

    def _k(self, time: float) -> int:
        return int(round((time - self.gait.t0) / self.dt))

    # -------------------------------------------------------------- references

    def _validate_reference(self, ref) -> tuple[VelocityReference, list[str]]:
        c = self.config
        if type(ref) is VelocityReference and type(ref.vx) is type(ref.vy) is \
                type(ref.wz) is float and -c.max_backward_velocity <= ref.vx <= \
                c.max_forward_velocity and -c.max_lateral_velocity <= ref.vy <= \
                c.max_lateral_velocity and -c.max_yaw_rate <= ref.wz <= c.max_yaw_rate:
            # a reference of floats within the bounds (NaN compares False, infinities are
            # beyond them): kept as it is, what the checks below conclude for it
            self._reference = ref
            return ref, []
        notes = []
        try:
            values = [float(ref.vx), float(ref.vy), float(ref.wz)]
        except (AttributeError, TypeError, ValueError):
            return self._reference, ['reference malformed: holding the last valid one']
        if not all(math.isfinite(v) for v in values):
            return self._reference, [f'reference not finite {values}: holding the last valid '
                                     f'one']
        lower = (-c.max_backward_velocity, -c.max_lateral_velocity, -c.max_yaw_rate)
        upper = (c.max_forward_velocity, c.max_lateral_velocity, c.max_yaw_rate)
        saturated = [min(max(v, lo), hi) for v, lo, hi in zip(values, lower, upper)]
        if saturated != values:
            notes.append(f'reference {values} saturated to {saturated}')
            result = VelocityReference(*saturated)
        elif type(ref) is VelocityReference and type(ref.vx) is type(ref.vy) is \
                type(ref.wz) is float:
            result = ref  # already a reference of floats within the bounds: kept as it is
        else:
            result = VelocityReference(*saturated)
        self._reference = result
        return result, notes

    # ------------------------------------------------------------------ a tick

    def step(self, observation: PlannerObservation, reference: VelocityReference,
             time: float, urgent: bool = False) -> PlannerOutput:
        """One control step at `time` [s]: plan and return the references. Never raises.

        Args:
            observation: the measured CoM (and optionally ZMP, stamp, heading and feet);
                None: nothing measured this tick, the plan goes on from its own prediction.
            reference: the velocity command (held when malformed, saturated to the limits).
            time: the tick's time t_k [s].
            urgent: the zero reference is a safety stop (the teleop went silent, the
                estimate was lost), not a command: with `stagger_stops` 'urgent' only such
                a stop may take a staggered closing step (`stop_stagger`), to stand sooner.
        """
        start = _time.perf_counter()
        try:
            return self._step(observation, reference, time, start, bool(urgent))
        except Exception as exc:  # noqa: BLE001 - the control loop must survive anything
            return self._emergency(time, start, f'planner error: {type(exc).__name__}: {exc}')

    def _step(self, observation, reference, time, start, urgent) -> PlannerOutput:
        k = self._k(time)
        ref, notes = self._validate_reference(reference)
        if self._stopped:
            ref = VelocityReference()
        walk = self.gait.walking(ref)
        planned = None if self._plan is None else self._plan.supports
        for steps in self.gait.commit(k, planned):
            self.velocity_integral.update(steps, ref, walk)
        # the support on the measured foot (in the plan's frame: minus the feedback's bias)
        # before the state: a foot that is not where the plan had it (a step not taken, a
        # step cut short) means the CoM is not where the plan had it either: re-planned
        # from the measured state this tick
        feet = getattr(observation, 'feet', None)  # (none measured: anchor() does nothing)
        anchored = None if feet is None else self.gait.anchor(
            k, _in_plan_frame(feet, self.feedback.frame_offset()[0]), self.config.anchor_distance)
        if anchored is not None:
            self._support_divergence = anchored[1]
            if anchored[1] > ANCHOR_NOTE:
                notes.append(f're-anchored the {anchored[0].name.lower()} support foot on the '
                             f'measured one, {anchored[1] * 1e3:.0f} mm from the plan')
            if anchored[1] > ANCHOR_REPLAN:
                self.feedback.request_replan(f'support foot {anchored[1] * 1e3:.0f} mm from '
                                             'the plan')
        state, state_notes = self.feedback.state(observation, time)
        notes += state_notes
        if not walk:
            self.velocity_integral.clear()
        command = ref
        ref = self.heading_feedback.correct(observation, ref, walk, notes)
        integral_x, integral_y = self.velocity_integral.value.tolist()
        if walk and (integral_x or integral_y):
            # the planner tracks command + I (see VelocityIntegral); walk/stop decisions
            # and the reported reference stay the command's
            ref = VelocityReference(ref.vx + integral_x, ref.vy + integral_y, ref.wz)
        # the nominal QP; when stopping and that fails, the stop one step later; then the
        # recovery QP, whose ZMP regions are the real soles minus recovery_margin instead of
        # the nominal central squares (same pattern: only values change)
        # (stop_delay, wide regions, recovery step side); the first that solves is used
        gait = self.gait
        last = gait.committed[-1]
        if not walk and last.kind is SupportKind.STAND and last.touchdown <= k:
            # standing: if the stance cannot hold the CoM, one step then stand again (a
            # recovery step, on the side the CoM goes), before allowing the wide regions
            dcm = state[0] + state[1] / self.omega
            lateral = float((rotation(gait.heading()).T @ (dcm - gait.stand_centre()))[1])
            attempts = [(0, False, None), (1, False, lateral)]
            if self.config.recovery:
                attempts += [(0, True, None), (1, True, lateral)]
        elif not walk:
            # closing: beside the other foot; else (a fast walk: the CoM's momentum does
            # not fit over a side-by-side stance) staggered along the heading by up to
            # stop_stagger, while the closing step is at least half a step from landing (a
            # swing foot's target moved later than that is not followed: straight.yaml's
            # stop took it 0.06 s before touchdown for one tick and the CoP left the sole);
            # only then one step later. Once planned, the staggered step stays the plan until
            # it lands (else the late rule put the stop off at the next tick, moving the
            # target back)
            closing = last.touchdown + gait.n_step + gait.shift_after(last)
            late = (closing - k) * self.dt < 0.5 * self.config.step_duration
            going_on = self._staggered == closing
            allowed = urgent or going_on or self.config.stagger_stops == 'all'
            stagger = self.config.stop_stagger > 0.0 and allowed and (going_on or not late)
            attempts = ([] if going_on else [(0, False, None)]) + \
                ([(0, False, None, True)] if stagger else []) + \
                [(1, False, None)] + ([(1, True, None)] if self.config.recovery else [])
            attempts = self._with_timing(attempts, k, last, 1)
        else:
            attempts = self._with_timing([(0, False, None)] + ([(0, True, None)] if
                                                               self.config.recovery else []),
                                         k, last, 0)
        committed = list(gait.committed)
        for i, (stop_delay, wide, towards, *extra) in enumerate(attempts):
            staggered = bool(extra and extra[0])
            shift = extra[1] if len(extra) > 1 else None  # a step timing candidate
            gait.committed = list(committed)  # a start is committed only by its own attempt
            supports, future, candidates = gait.schedule(k, ref, planned, stop_delay=stop_delay,
                                                         step_towards=towards,
                                                         staggered=staggered, timing=shift)
            ctx, used = self.contexts.build(k, state, ref, supports, future, candidates, wide)
            qp = self.recovery_qp if wide else self.qp
            sol = qp.solve(ctx, shift=self._slot_shift(future) if i == 0 else None)
            if sol.x is not None:
                break
        else:
            gait.committed = committed
        recovery = sol.x is not None and wide
        if sol.x is not None and towards is not None:
            notes.append('pushed beyond what standing holds: recovery step')
        elif sol.x is not None and stop_delay > 0:
            notes.append('stop put off by one step (closing step infeasible now)')
        elif sol.x is not None and staggered:
            notes.append('closing step staggered (side by side infeasible now)')
        if sol.x is not None and shift is not None:
            notes.append(self._adapt_timing(last, shift))
        # (staggered only in the closing branch above, which set `closing`)
        self._staggered = closing if sol.x is not None and staggered else None
        if recovery:
            zmp_excess = self._excess(ctx, sol.x)
            notes.append(f'nominal QP infeasible: recovery plan with the ZMP up to '
                         f'{zmp_excess * 1e3:.1f} mm outside the nominal square (inside the '
                         f'sole)')
        result = sol.result
        if sol.x is not None:
            self._failures = 0
            x = sol.x
            controls = x[self._u_columns]
            zmp_pred = x[self._z_columns] + ctx.origin
            f = x[self._f_columns] + ctx.origin
            for s in future:
                if s.foot_c0 is not None:
                    s.position = s.foot_c0 + f[s.foot_slot] if s.foot_slot >= 0 else \
                        s.foot_c0 + 0.0
            self._plan = _Plan(k, controls, future, zmp_pred)
            residual = self.stability.residual(ctx, x, self.layout)
            status = PlannerStatus.STOPPED if self._stopped else (
                PlannerStatus.OK if result.status is SolveStatus.SOLVED and not recovery
                else PlannerStatus.INACCURATE)
        else:
            self._failures += 1
            notes.append(f'QP {result.status.name.lower()}: {result.detail}')
            if self._failures > self.config.max_fallbacks and not self._stopped:
                self._stopped = True
                notes.append(f'{self._failures} consecutive QP failures: coming to rest')
            controls = self._fallback_controls(k, state, ctx)
            zmp_pred = state[2] + self.dt * np.cumsum(controls, axis=0)
            if self._plan is not None:
                future = self._plan.supports
            residual = float('nan')
            status = PlannerStatus.STOPPED if self._stopped else PlannerStatus.FALLBACK
        bound = self.config.divergence_bound
        if bound > 0.0 and self.feedback.divergence > bound:
            notes.append(f'the robot is {self.feedback.divergence * 1e3:.0f} mm from the plan '
                         f'(> divergence_bound {bound * 1e3:.0f} mm)')
        if status is PlannerStatus.OK and (self.feedback.replanned or (
                anchored is not None and anchored[1] > ANCHOR_NOTE) or (
                bound > 0.0 and self.feedback.divergence > bound)):
            # the plan departed from the robot this tick: never reported as all well
            status = PlannerStatus.INACCURATE
        return self._output(k, time, state, controls, zmp_pred, future, status, result,
                            residual, notes, command, start)

    def _with_timing(self, attempts, k, last, stop_delay):
        """The ladder `attempts` (nominal regions first, then, with `recovery`, the wide ones)
        with the step timing candidates (ismpc_core.timing) after each of its nominal and
        wide parts: (stop_delay, wide, None, False, shift) per shift. Unchanged with the
        adaptation off or from a stand; otherwise an iterator whose candidates are computed
        only when the ladder reaches them (never on a tick whose nominal QP solves)."""
        if self.timing is None or last.kind is SupportKind.STAND:
            return attempts
        nominal = [a for a in attempts if not a[1]]
        wide = [a for a in attempts if a[1]]

        def candidates(wide_regions):
            current = self.gait.shift_after(last)
            for d in self.timing.candidates(k, last.touchdown, current):
                yield (stop_delay, wide_regions, None, False, d)

        parts = [nominal, candidates(False)]
        if wide:
            parts += [wide, candidates(True)]
        return itertools.chain(*parts)

    def _adapt_timing(self, last, shift) -> str:
        """Make a solved timing candidate the plan; the note of walk/mpc_status."""
        before = self.gait.shift_after(last)
        self.gait.timing = (last.touchdown, shift)
        nominal = self.timing.single_support(0)
        return (f'step timing adapted: single support {self.timing.single_support(shift):.2f}'
                f' s (planned {self.timing.single_support(before):.2f}, nominal '
                f'{nominal:.2f}), touchdown at '
                f'{self.gait.time(last.touchdown + self.n_step + shift):.3f} s')

    def _excess(self, ctx, x) -> float:
        """Largest distance of the planned ZMP outside the nominal regions [m]."""
        reg = ctx.regions
        nominal = type(reg)(reg.centres, reg.weights, reg.yaws, reg.half_sizes)
        L = self.layout
        f = np.stack([x[L['fx']], x[L['fy']]], axis=1)
        z = np.stack([x[L['zx']], x[L['zy']]], axis=1)
        centres = nominal.evaluate(f)
        c, s = np.cos(reg.yaws), np.sin(reg.yaws)
        d = z - centres
        local = np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], axis=1)
        contexts = self.contexts
        half = np.where(reg.half_sizes > contexts.step_half + 1e-12,
                        reg.half_sizes - (contexts.wide_step_half - contexts.step_half),
                        reg.half_sizes)
        return float(max(0.0, np.max(np.abs(local) - half)))

    def _slot_shift(self, future):
        """Warm-start permutations that follow each footstep to its new slot.

        When a footstep freezes, the later ones move down one slot; without this the warm
        start would pair them with their predecessors' values (and multipliers).
        """
        slots = {s.touchdown: s.slot for s in future if s.slot >= 0}
        previous = self._previous_slots
        self._previous_slots = slots
        if slots == previous:  # (every footstep kept its slot: nothing moved)
            return None
        moved = {m: previous[t] for t, m in slots.items() if t in previous}
        if all(m == j for m, j in moved.items()):
            return None
        x_shift, y_shift = self.qp.warm_start_shift
        L = self.layout
        kin_rows = self.qp.rows[self.kinematics.name]
        for m, j in moved.items():
            for block in ('fx', 'fy'):
                x_shift[L.index(block, m)] = L.index(block, j)
            for r in (0, 1):
                y_shift[kin_rows.start + 2 * m + r] = kin_rows.start + 2 * j + r
        return x_shift, y_shift

    def _fallback_controls(self, k, state, ctx) -> np.ndarray:
        """The shifted previous plan; without one (or when stopped), a capture-point law."""
        N = self.N
        plan = self._plan
        if plan is not None and not self._stopped and 0 <= k - plan.k < N:
            shift = k - plan.k
            rest = plan.controls[shift:]
            return np.vstack([rest, np.repeat(rest[-1:] * 0.0, shift, axis=0)])
        # safe behaviour: move the ZMP towards the divergent component clamped into the
        # current support region, at most 1 m/s; the CoM then comes to rest over it
        dcm = state[0] + state[1] / self.omega
        reg = ctx.regions
        o = ctx.origin
        f = np.tile(o, (self.S, 1))
        if plan is not None:
            for s in plan.supports:
                if 0 <= s.slot < self.S:
                    f[s.slot] = s.position
        centre = reg.evaluate(f - o)[0] + o
        R = rotation(float(reg.yaws[0]))
        local = np.clip(R.T @ (dcm - centre), -reg.half_sizes[0], reg.half_sizes[0])
        target = centre + R @ local
        u = np.clip((target - state[2]) / self.dt, -1.0, 1.0)
        controls = np.zeros((N, 2))
        controls[0] = u
        return controls

    # ---------------------------------------------------------------- output

    def _output(self, k, time, state, controls, zmp_pred, future, status, result, residual,
                notes, ref, start) -> PlannerOutput:
        nxt = self.feedback.advance(time, state, controls[0], controls)
        # the CoM the controller is to follow (the reference minus the fed-back e_k, as
        # r_(k+1) = s_(k+1|k) - e_k): what a whole-body node plays through a planner stall,
        # and what the planner's own state follows through missed ticks (feedback.catch_up)
        com_pred = self._com_phi @ state + self._com_gamma @ controls
        if self.feedback.offset is not NO_OFFSET:  # (minus +0.0 changes no float)
            com_pred -= self.feedback.offset[0]
        h = self.config.com_height
        # the six entries as floats (the same IEEE operations as on the rows, fewer calls)
        (cx, cy), (vx, vy), (zx, zy) = nxt.tolist()
        w2 = self.omega ** 2
        footsteps = self.gait.footsteps(k, future)
        phase = self.gait.phase(k)
        return PlannerOutput(
            time=float(time),
            com_position=np.array([cx, cy, h]),
            com_velocity=np.array([vx, vy, 0.0]),
            com_acceleration=np.array([w2 * (cx - zx), w2 * (cy - zy), 0.0]),
            zmp=np.array([zx, zy]), phase=phase, footsteps=footsteps,
            prediction_times=time + self._prediction_offsets,
            com_prediction=com_pred, zmp_prediction=zmp_pred, status=status,
            solve_time=float(result.solve_time), tick_time=_time.perf_counter() - start,
            iterations=int(result.iterations),
            cost=float(result.objective) if result.objective is not None else float('nan'),
            stability_residual=float(residual), message='; '.join(notes), reference=ref,
            com_divergence=float(self.feedback.divergence),
            support_divergence=float(self._support_divergence))

    def _emergency(self, time, start, message) -> PlannerOutput:
        """Output after an unexpected internal error: hold the ZMP, report STOPPED."""
        self._stopped = True
        zmp = np.asarray(self.feedback.zmp, dtype=float)
        state = self.feedback.predicted_state()
        self.feedback.hold(time)
        N = self.N
        return PlannerOutput(
            time=float(time), com_position=np.array([state[0, 0], state[0, 1],
                                                     self.config.com_height]),
            com_velocity=np.array([state[1, 0], state[1, 1], 0.0]),
            com_acceleration=np.zeros(3), zmp=zmp.copy(), phase=Phase.DOUBLE_STANCE,
            footsteps=[PlannedFootstep(side, np.array(p), float(y), -math.inf, math.inf)
                       for side, (p, y) in self.gait.feet.items()],
            prediction_times=time + self.dt * np.arange(1, N + 1),
            com_prediction=np.tile(state[0], (N, 1)), zmp_prediction=np.tile(zmp, (N, 1)),
            status=PlannerStatus.STOPPED, solve_time=0.0,
            tick_time=_time.perf_counter() - start, iterations=0, cost=float('nan'),
            stability_residual=float('nan'), message=message, reference=VelocityReference())
