"""Cost terms (see ismpc_core.qp.CostTerm). OSQP minimises 1/2 x'Px + q'x, hence the 2s."""

import numpy as np

from ismpc_core.qp import CostTerm, VariableLayout


class SquaredNorm(CostTerm):
    """weight * ||x_block||^2 summed over the given blocks (the paper's ||Xdot_z||^2 terms).

    Args:
        blocks: layout block names.
        weight: scalar weight.
        name: term name.
    """

    def __init__(self, blocks, weight: float = 1.0, name: str = 'squared_norm'):
        self.blocks = tuple(blocks)
        self.weight = float(weight)
        self.name = name

    def structure(self, layout: VariableLayout):
        idx = np.concatenate([layout.index(b) for b in self.blocks])
        self._n = idx.size
        return idx, idx

    def values(self, ctx):
        return np.full(self._n, 2.0 * self.weight), None


class ZmpCentreCost(CostTerm):
    """weight * sum_j ||z_j - c_j||^2: ZMP towards the region centre (the paper's smoother ZMP).

    For assigned footsteps (region centres known). Reads ctx.regions.centres (N, 2).

    Args:
        weight: scalar weight [1/m^2 relative to the velocity cost].
        z_blocks: ZMP sample blocks (x, y).
    """

    name = 'zmp_centre'

    def __init__(self, weight: float, z_blocks=('zx', 'zy')):
        self.weight = float(weight)
        self.z_blocks = z_blocks

    def structure(self, layout: VariableLayout):
        self._layout = layout
        idx = np.concatenate([layout.index(b) for b in self.z_blocks])
        self._idx = idx
        return idx, idx

    def values(self, ctx):
        q = np.zeros(self._layout.size)
        centres = ctx.regions.centres
        for axis, b in enumerate(self.z_blocks):
            q[self._layout[b]] = -2.0 * self.weight * centres[:, axis]
        return np.full(self._idx.size, 2.0 * self.weight), q


class VelocityTracking(CostTerm):
    """w * ||v_c,ave - v_c,ref||^2 of eq. (15), per axis, in the ZMP velocities.

    With the LIP prediction xdot_c^(k+j) = phi_j' s_k + gamma_j' Xdot_z (row 2 of the state
    recursion), the mean over the first nu samples is v_ave = a' s_k + g' Xdot_z with
    a = mean_j phi_j, g = mean_j gamma_j (j = 1..nu); g has non-zeros in its first nu entries
    only. Then w (g'U + a's - v)^2 = U' (w g g') U + 2 w (a's - v) g'U + const, i.e. in OSQP's
    1/2 U'PU + q'U form P = 2 w g g' and q = 2 w (a's - v) g.

    Reads ctx.velocity_offset: (a' s_k - v_ref) per axis, shape (2,) [m/s].

    Args:
        g: the averaging row (N,) [s].
        weight: w.
        u_blocks: ZMP velocity blocks (x, y).
    """

    name = 'velocity_tracking'

    def __init__(self, g, weight: float, u_blocks=('ux', 'uy')):
        g = np.asarray(g, dtype=float)
        self.nu = int(np.max(np.nonzero(g)[0])) + 1 if np.any(g) else 0
        self.g = g
        self.weight = float(weight)
        self.u_blocks = u_blocks

    def structure(self, layout: VariableLayout):
        self._layout = layout
        iu, ju = np.triu_indices(self.nu)
        rows, cols = [], []
        for b in self.u_blocks:
            idx = layout.index(b)
            rows.append(idx[iu])
            cols.append(idx[ju])
        self._iu, self._ju = iu, ju
        return np.concatenate(rows), np.concatenate(cols)

    def values(self, ctx):
        g = self.g[:self.nu]
        block = 2.0 * self.weight * g[self._iu] * g[self._ju]
        q = np.zeros(self._layout.size)
        for axis, b in enumerate(self.u_blocks):
            q[self._layout[b]] = 2.0 * self.weight * ctx.velocity_offset[axis] * self.g
        return np.concatenate([block] * len(self.u_blocks)), q


class FootstepRegularization(CostTerm):
    """weight * sum_m ||f_m - candidate_m||^2 over the footstep slots (optional).

    Not in the paper's cost (15): it decides the placement in directions (15) leaves free
    (e.g. where to put the feet while turning in place) without pulling against it.

    Reads ctx.footstep_targets (S, 2) [m].
    """

    name = 'footstep_regularization'

    def __init__(self, weight: float, f_blocks=('fx', 'fy')):
        self.weight = float(weight)
        self.f_blocks = f_blocks

    def structure(self, layout: VariableLayout):
        self._layout = layout
        idx = np.concatenate([layout.index(b) for b in self.f_blocks])
        self._n = idx.size
        return idx, idx

    def values(self, ctx):
        q = np.zeros(self._layout.size)
        for axis, b in enumerate(self.f_blocks):
            q[self._layout[b]] = -2.0 * self.weight * ctx.footstep_targets[:, axis]
        return np.full(self._n, 2.0 * self.weight), q
