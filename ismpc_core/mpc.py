"""Intrinsically Stable MPC with assigned footsteps (Sect. III).

Per tick k, the QP of Sect. III-B, in sparse form. Decision vector (stacking order):

    x = (Xdot_z^k [N], X_z^(k+1) [N], Ydot_z^k [N], Y_z^(k+1) [N])
        blocks 'ux', 'zx', 'uy', 'zy'

    min  ||Xdot_z||^2 + ||Ydot_z||^2 (+ beta ||Z - centres||^2, off by default)
    s.t. X_z^(k+1) = p x_z^k + P Xdot_z^k        (7), as its recursion (ZmpIntegration)
         ZMP in the support region at k+1..k+N   (6), (8) (ZmpRegion)
         stability constraint                    (14) with the chosen tail (StabilityConstraint)

and likewise for y. The first ZMP velocities are applied to the LIP (Sect. III-C).
"""

from dataclasses import dataclass, field
import math
import time

import numpy as np

from ismpc_core.constraints import ZmpIntegration, ZmpRegion
from ismpc_core.costs import SquaredNorm, ZmpCentreCost
from ismpc_core.errors import ConfigError, StateError
from ismpc_core.footsteps import SupportSequence, anticipative_tail_constant
from ismpc_core.lip import GRAVITY, LipModel, lip_omega
from ismpc_core.qp import QpAssembler, QpContext, VariableLayout
from ismpc_core.solvers import OsqpSettings, OsqpSolver, SolveStatus, all_finite
from ismpc_core.stability import StabilityConstraint, make_tail


def steps_of(duration: float, dt: float, field_name: str) -> int:
    """duration / dt as an integer number of samples.

    Raises:
        ConfigError: if duration is shorter than dt or not a multiple of it.
    """
    if not (math.isfinite(duration) and duration >= dt - 1e-12):
        raise ConfigError(field_name, f'must be at least one sampling period ({dt} s), '
                                      f'got {duration}')
    n = round(duration / dt)
    if abs(n * dt - duration) > 1e-6:
        raise ConfigError(field_name, f'must be a multiple of the sampling period {dt} s, '
                                      f'got {duration}')
    return int(n)


@dataclass(frozen=True)
class IsMpcConfig:
    """Parameters of the assigned-footstep IS-MPC (defaults: the paper's Sect. IV).

    Attributes:
        com_height: h_CoM [m].
        sampling_period: delta [s].
        horizon_duration: T_h [s], a multiple of delta.
        tail: 'periodic' (paper), 'truncated' or 'anticipative'.
        tail_period: gait period replicated by the periodic tail [s] (two steps).
        zmp_box_size: side of the square ZMP region inside each foot [m].
        zmp_centre_weight: weight of the optional ZMP-to-centre cost (0 = off, the paper's).
        gravity: [m/s^2].
        osqp: solver settings.
    """

    com_height: float = 0.26
    sampling_period: float = 0.01
    horizon_duration: float = 0.6
    tail: str = 'periodic'
    tail_period: float = 0.6
    zmp_box_size: float = 0.02
    zmp_centre_weight: float = 0.0
    gravity: float = GRAVITY
    # eps 1e-4: ZMP bounds met to ~1e-5 m, the results of Sect. IV unchanged (lip-compare:
    # same boundedness and asymmetry as with 1e-5) at about 2/3 of the iterations
    osqp: OsqpSettings = field(default_factory=lambda: OsqpSettings(eps_abs=1e-4, eps_rel=1e-4))

    def __post_init__(self):
        lip_omega(self.com_height, self.gravity)  # validates both
        if not (math.isfinite(self.sampling_period) and self.sampling_period > 0.0):
            raise ConfigError('sampling_period', f'must be positive, got {self.sampling_period}')
        steps_of(self.horizon_duration, self.sampling_period, 'horizon_duration')
        steps_of(self.tail_period, self.sampling_period, 'tail_period')
        make_tail(self.tail, 1)
        if not (math.isfinite(self.zmp_box_size) and self.zmp_box_size > 0.0):
            raise ConfigError('zmp_box_size', f'must be positive, got {self.zmp_box_size}')
        if not (math.isfinite(self.zmp_centre_weight) and self.zmp_centre_weight >= 0.0):
            raise ConfigError('zmp_centre_weight', f'must be >= 0, got {self.zmp_centre_weight}')

    @property
    def horizon_steps(self) -> int:
        return steps_of(self.horizon_duration, self.sampling_period, 'horizon_duration')

    @property
    def tail_period_steps(self) -> int:
        return steps_of(self.tail_period, self.sampling_period, 'tail_period')


@dataclass
class Regions:
    """ZMP boxes over the horizon of an assigned plan (ismpc_core.qp.ZmpRegions, ZmpRegion)."""

    centres: np.ndarray                    # (N, 2) [m]
    yaws: np.ndarray                       # (N,) [rad]
    half_sizes: np.ndarray                 # (N, 2) [m]
    weights: np.ndarray | None = None      # no footstep slots
    box_values: np.ndarray | None = None   # not computed beforehand
    box_mid: np.ndarray | None = None


@dataclass
class MpcStep:
    """One solved tick of a LIP MPC.

    Attributes:
        control: first control per axis (ZMP velocity [m/s] or CoM jerk [m/s^3]).
        status: solver outcome.
        solve_time: solver time [s].
        build_time: QP build + update time [s].
        iterations: solver iterations.
        cost: objective value.
        stability_residual: |lhs - rhs| of (14) [m] (nan for schemes without it).
        zmp_prediction: predicted ZMP (N, 2) [m] (None on failure).
        com_prediction: predicted CoM (N, 2) [m] (None on failure).
        detail: solver message.
        control_sequence: the whole planned control (N, 2) (None on failure).
    """

    control: np.ndarray | None
    status: SolveStatus
    solve_time: float
    build_time: float
    iterations: int
    cost: float
    stability_residual: float
    zmp_prediction: np.ndarray | None
    com_prediction: np.ndarray | None
    detail: str = ''
    control_sequence: np.ndarray | None = None


def prediction_matrices(A: np.ndarray, B: np.ndarray, horizon_steps: int):
    """Phi (N, n, n) and Gamma (N, n, N) with s_(k+j) = Phi_(j-1) s_k + Gamma_(j-1) U, j=1..N.

    From s_(j+1) = A s_j + B u_j:  s_j = A^j s_0 + sum_(i<j) A^(j-1-i) B u_i.
    """
    n = A.shape[0]
    N = horizon_steps
    phi = np.empty((N, n, n))
    gamma = np.zeros((N, n, N))
    powers = [np.eye(n)]
    for _ in range(N):
        powers.append(A @ powers[-1])
    for j in range(1, N + 1):
        phi[j - 1] = powers[j]
        for i in range(j):
            gamma[j - 1, :, i] = powers[j - 1 - i] @ B
    return phi, gamma


def check_state(state) -> np.ndarray:
    """A (3, 2) finite state array.

    Raises:
        StateError: wrong shape or non-finite entries.
    """
    s = np.asarray(state, dtype=float)
    if s.shape != (3, 2):
        raise StateError(f'state must have shape (3, 2) (rows CoM, CoM velocity, ZMP; '
                         f'columns x, y), got {s.shape}')
    if not all_finite(s):
        raise StateError(f'state is not finite: {s.tolist()}')
    return s


class IsMpc:
    """Intrinsically Stable MPC tracking an assigned footstep plan (Sect. III).

    Args:
        config: parameters.
        plan: the assigned footsteps with timing.
        solver: QP solver (OSQP with config.osqp by default).
    """

    def __init__(self, config: IsMpcConfig, plan: SupportSequence, solver=None):
        self.config = config
        self.plan = plan
        self.model = LipModel(config.com_height, config.gravity)
        self.omega = self.model.omega
        self.dt = config.sampling_period
        self.N = config.horizon_steps
        N = self.N
        self.layout = VariableLayout([('ux', N), ('zx', N), ('uy', N), ('zy', N)])
        self.tail = make_tail(config.tail, config.tail_period_steps)
        self.stability = StabilityConstraint(self.omega, self.dt, N, self.tail)
        self.region = ZmpRegion(N)
        costs = [SquaredNorm(('ux', 'uy'), 1.0, 'zmp_velocity')]
        if config.zmp_centre_weight > 0.0:
            costs.append(ZmpCentreCost(config.zmp_centre_weight))
        self.qp = QpAssembler(self.layout, costs,
                              [ZmpIntegration(self.dt, N), self.region, self.stability],
                              solver or OsqpSolver(config.osqp),
                              variable_scale={'ux': 1.0 / self.dt, 'uy': 1.0 / self.dt},
                              shift_blocks=('ux', 'zx', 'uy', 'zy'))
        self._half = np.full((N, 2), config.zmp_box_size / 2.0)
        self._phi, self._gamma = prediction_matrices(*self.model.transition(self.dt), N)
        # the CoM rows, contiguous: com_(k+j) = phi_j[0] s_k + gamma_j[0] U
        self._com_phi = np.ascontiguousarray(self._phi[:, 0, :])
        self._com_gamma = np.ascontiguousarray(self._gamma[:, 0, :])
        self._sample_offsets = self.dt * np.arange(1, N + 1)  # [s] of the horizon samples
        # (N, 2) gathers of the solution: ZMP velocities and ZMP samples, columns (x, y)
        L = self.layout
        self._u_columns = np.stack([L.index('ux'), L.index('uy')], axis=1)
        self._z_columns = np.stack([L.index('zx'), L.index('zy')], axis=1)

    def regions_at(self, t: float) -> Regions:
        """Boxes at the horizon samples t + delta, ..., t + N delta."""
        times = t + self._sample_offsets
        centres, yaws = self.plan.regions(times)
        return Regions(centres=centres, yaws=yaws, half_sizes=self._half)

    def step(self, state, t: float) -> MpcStep:
        """Solve the QP at time t from state (3, 2).

        Raises:
            StateError: non-finite or misshaped state.
            PlanError: the plan ends inside the horizon.
        """
        start = time.perf_counter()
        s = check_state(state)
        self.plan.check_covers(t + self.N * self.dt)
        tail_beyond = None
        if self.config.tail == 'anticipative':
            beyond = anticipative_tail_constant(self.plan, t + self.N * self.dt, self.dt,
                                                self.omega, self.N)

            def tail_beyond(axis):
                return None, float(beyond[axis])
        ctx = QpContext(state=s, regions=self.regions_at(t), tail_beyond=tail_beyond)
        sol = self.qp.solve(ctx)
        res = sol.result
        if sol.x is None:
            return MpcStep(None, res.status, res.solve_time, sol.build_time, res.iterations,
                           res.objective, float('nan'), None, None, res.detail)
        x = sol.x
        controls = x[self._u_columns]
        control = controls[0].copy()
        zmp_pred = x[self._z_columns]
        com_pred = self._com_prediction(s, controls)
        residual = self.stability.residual(ctx, x, self.layout)
        build_time = time.perf_counter() - start - res.solve_time
        return MpcStep(control, res.status, res.solve_time, build_time, res.iterations,
                       res.objective, residual, zmp_pred, com_pred, res.detail, controls)

    def _com_prediction(self, state, controls) -> np.ndarray:
        return self._com_phi @ state + self._com_gamma @ controls

    def advance(self, state, control) -> np.ndarray:
        """The plant: exact LIP integration over one delta (Sect. III-C, step 3)."""
        return self.model.integrate(state, control, self.dt)

    @staticmethod
    def com(state) -> np.ndarray:
        return np.asarray(state)[0]

    @staticmethod
    def zmp(state) -> np.ndarray:
        return np.asarray(state)[2]
