"""The mean CoM velocity of cost (15) as two auxiliary variables (keeps P sparse).

Cost (15) penalises w ||v_c,ave - v_c,ref||^2. With the LIP prediction
xdot_c^(k+j) = phi_j' s_k + gamma_j' Xdot_z (row 2 of the state recursion, s_k = (x_c, xdot_c,
x_z) at t_k), the mean over the first nu samples is v_c,ave = a' s_k + g' Xdot_z with
a = mean_j phi_j and g = mean_j gamma_j, j = 1..nu (g is zero after its first nu entries).
Written directly, the term puts the dense block
w g g' into P (nu x nu per axis), and with nu = one gait period that block fills the KKT
system OSQP factorises. Instead we add v = (v_x, v_y) to the decision vector with the
equalities

    v_axis - g' Xdot_z,axis = a' s_k,axis                                      (two rows)

and the diagonal cost w ||v - v_ref||^2 (ismpc_core.costs.VelocityTargetCost): the same optimum, a
diagonal P and two dense rows in A, which a fill-reducing ordering handles at O(N).
"""

import numpy as np

from ismpc_core.qp import Constraint, QpContext, VariableLayout


class VelocityAverage(Constraint):
    """Rows v_axis - g' U_axis = ctx.velocity_state_term[axis], axis = x, y.

    Reads ctx.velocity_state_term: a' s_k per axis, shape (2,) [m/s].

    Args:
        g: the averaging row (N,) [s] (non-zero in its first nu entries).
        u_blocks: ZMP velocity blocks (x, y).
        v_block: the auxiliary block (2 entries).
    """

    name = 'velocity_average'
    constant_values = True

    def __init__(self, g, u_blocks=('ux', 'uy'), v_block='v'):
        g = np.asarray(g, dtype=float)
        self.nu = int(np.max(np.nonzero(g)[0])) + 1 if np.any(g) else 0
        self.g = g[:self.nu]
        self.u_blocks = u_blocks
        self.v_block = v_block

    def structure(self, layout: VariableLayout):
        v = layout.index(self.v_block)
        rows, cols = [], []
        for axis, b in enumerate(self.u_blocks):
            rows += [np.array([axis]), np.full(self.nu, axis)]
            cols += [v[axis:axis + 1], layout.index(b)[:self.nu]]
        return np.concatenate(rows), np.concatenate(cols), 2

    def values(self, ctx: QpContext):
        one_axis = np.concatenate([[1.0], -self.g])
        lower, upper = self.bounds(ctx)
        return np.concatenate([one_axis, one_axis]), lower.copy(), upper.copy()

    def bounds(self, ctx: QpContext):
        bound = np.asarray(ctx.velocity_state_term, dtype=float)
        return bound, bound
