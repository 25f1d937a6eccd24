"""The standard MPC of the comparison (Wieber 2006, ref. [3]): cart-table, CoM jerk as control.

Per axis the state is s = (x_c, xdot_c, xddot_c) and the input the CoM jerk; the ZMP is the
cart-table output x_z = x_c - xddot_c / w^2 (eq. (1) solved for x_z). Exact discretisation of
the triple integrator for a piecewise-constant jerk over delta:

    A = [[1, d, d^2/2], [0, 1, d], [0, 0, 1]],   B = (d^3/6, d^2/2, d).

QP per tick, sparse form. Decision vector (stacking order), per axis a in (x, y):

    (J_a [N], S_a [3N] = s_(k+1) ... s_(k+N) row-major, Z_a [N])
    blocks 'ja', 'sa', 'za' = 'jx', 'sx', 'zx', 'jy', 'sy', 'zy'

    min  ||J_x||^2 + ||J_y||^2                        (jerk, the cost of [3])
    s.t. s_(j+1) = A s_j + B J_j                        (dynamics; s_k known)
         z_j = x_c,j - xddot_c,j / w^2                  (ZMP output)
         z_j in the support region, j = k+1..k+N        (same ZmpRegion as IS-MPC)

No stability constraint: that is the point of the comparison.
"""

import time

import numpy as np

from ismpc_core.constraints import ZmpRegion
from ismpc_core.costs import SquaredNorm
from ismpc_core.footsteps import SupportSequence
from ismpc_core.lip import lip_omega
from ismpc_core.mpc import IsMpcConfig, MpcStep, Regions, check_state
from ismpc_core.qp import Constraint, QpAssembler, QpContext, VariableLayout, shifted
from ismpc_core.solvers import OsqpSolver


def jerk_transition(dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of the triple integrator for a constant jerk over dt (module docstring)."""
    A = np.array([[1.0, dt, dt * dt / 2.0], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    B = np.array([dt ** 3 / 6.0, dt * dt / 2.0, dt])
    return A, B


class CartTableDynamics(Constraint):
    """s_(j+1) - A s_j - B u_j = 0 and z_j - x_c,j + xddot_c,j / w^2 = 0, both axes.

    Reads ctx.state, shape (3, 2): rows (CoM, CoM velocity, CoM acceleration), columns x, y.
    """

    name = 'cart_table'

    def __init__(self, dt, horizon_steps, omega, axes=('x', 'y')):
        self.A, self.B = jerk_transition(dt)
        self.N = int(horizon_steps)
        self.inv_w2 = 1.0 / omega ** 2
        self.axes = axes

    def structure(self, layout: VariableLayout):
        N = self.N
        rows, cols, vals = [], [], []
        per_axis = 4 * N  # 3N dynamics rows + N output rows
        for a, name in enumerate(self.axes):
            r0 = a * per_axis
            J = layout.index(f'j{name}')
            S = layout.index(f's{name}').reshape(N, 3)
            Z = layout.index(f'z{name}')
            for j in range(N):
                for i in range(3):
                    r = r0 + 3 * j + i
                    rows.append(r)
                    cols.append(S[j, i])
                    vals.append(1.0)
                    if j > 0:
                        for c in range(3):
                            rows.append(r)
                            cols.append(S[j - 1, c])
                            vals.append(-self.A[i, c])
                    rows.append(r)
                    cols.append(J[j])
                    vals.append(-self.B[i])
                r = r0 + 3 * N + j
                rows += [r, r, r]
                cols += [Z[j], S[j, 0], S[j, 2]]
                vals += [1.0, -1.0, self.inv_w2]
        self._vals = np.array(vals)
        return np.array(rows), np.array(cols), len(self.axes) * per_axis

    def values(self, ctx: QpContext):
        N = self.N
        bound = np.zeros(len(self.axes) * 4 * N)
        for a in range(len(self.axes)):
            bound[a * 4 * N:a * 4 * N + 3] = self.A @ ctx.state[:, a]
        return self._vals, bound, bound.copy()

    def row_shift(self, n_rows):
        N = self.N
        one = np.concatenate([shifted(3 * N, per_sample=3), 3 * N + shifted(N)])
        return np.concatenate([a * 4 * N + one for a in range(len(self.axes))])


class StandardMpc:
    """Jerk-based MPC with the same ZMP constraints and solver as IS-MPC (no stability).

    Args:
        config: shared parameters (the tail settings are unused).
        plan: assigned footsteps with timing.
        solver: QP solver (OSQP by default).
    """

    def __init__(self, config: IsMpcConfig, plan: SupportSequence, solver=None):
        self.config = config
        self.plan = plan
        self.dt = config.sampling_period
        self.N = config.horizon_steps
        self.omega = lip_omega(config.com_height, config.gravity)
        N = self.N
        self.layout = VariableLayout([('jx', N), ('sx', 3 * N), ('zx', N),
                                      ('jy', N), ('sy', 3 * N), ('zy', N)])
        self.region = ZmpRegion(N)
        dt = self.dt
        self.qp = QpAssembler(
            self.layout, [SquaredNorm(('jx', 'jy'), 1.0, 'jerk')],
            [CartTableDynamics(dt, N, self.omega), self.region],
            solver or OsqpSolver(config.osqp),
            # jerk acts on the acceleration as delta * j: give it the size of an acceleration
            # step, and the velocity/acceleration states the size of position changes.
            variable_scale={'jx': 1.0 / dt ** 2, 'jy': 1.0 / dt ** 2},
            shift_blocks=('jx', ('sx', 3), 'zx', 'jy', ('sy', 3), 'zy'))
        self._A, self._B = jerk_transition(dt)
        self._half = np.full((N, 2), config.zmp_box_size / 2.0)

    def regions_at(self, t: float) -> Regions:
        times = t + self.dt * np.arange(1, self.N + 1)
        centres, yaws = self.plan.regions(times)
        return Regions(centres=centres, yaws=yaws, half_sizes=self._half)

    def step(self, state, t: float) -> MpcStep:
        """Solve at time t from the cart-table state (3, 2)."""
        start = time.perf_counter()
        s = check_state(state)
        self.plan.check_covers(t + self.N * self.dt)
        sol = self.qp.solve(QpContext(state=s, regions=self.regions_at(t)))
        res = sol.result
        if sol.x is None:
            return MpcStep(None, res.status, res.solve_time, sol.build_time, res.iterations,
                           res.objective, float('nan'), None, None, res.detail)
        x = sol.x
        L = self.layout
        controls = np.stack([x[L['jx']], x[L['jy']]], axis=1)
        control = controls[0].copy()
        zmp_pred = np.stack([x[L['zx']], x[L['zy']]], axis=1)
        com_pred = np.stack([x[L['sx']].reshape(self.N, 3)[:, 0],
                             x[L['sy']].reshape(self.N, 3)[:, 0]], axis=1)
        build_time = time.perf_counter() - start - res.solve_time
        return MpcStep(control, res.status, res.solve_time, build_time, res.iterations,
                       res.objective, float('nan'), zmp_pred, com_pred, res.detail, controls)

    def advance(self, state, control) -> np.ndarray:
        """The plant: exact cart-table integration over one delta."""
        return self._A @ np.asarray(state) + np.outer(self._B, control)

    def com(self, state) -> np.ndarray:
        return np.asarray(state)[0]

    def zmp(self, state) -> np.ndarray:
        s = np.asarray(state)
        return s[0] - s[2] / self.omega ** 2
