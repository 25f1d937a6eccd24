"""Cost terms (see ismpc_core.qp.CostTerm). OSQP minimises 1/2 x'Px + q'x, hence the 2s.

Each term reads its tick's data from the typed fields of `ismpc_core.qp.QpContext`.
"""

import numpy as np

from ismpc_core.qp import CostTerm, QpContext, VariableLayout


class SquaredNorm(CostTerm):
    """weight * ||x_block||^2 summed over the given blocks (the paper's ||Xdot_z||^2 terms).

    Args:
        blocks: layout block names.
        weight: scalar weight.
        name: term name.
    """

    constant_values = True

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

    def linear(self, ctx):
        return None


class ZmpCentreCost(CostTerm):
    """weight * sum_j ||z_j - c_j||^2: ZMP towards the region centre (the paper's smoother ZMP).

    For assigned footsteps (region centres known). Reads ctx.regions.centres (N, 2).

    Args:
        weight: scalar weight [1/m^2 relative to the velocity cost].
        z_blocks: ZMP sample blocks (x, y).
    """

    name = 'zmp_centre'
    constant_values = True

    def __init__(self, weight: float, z_blocks=('zx', 'zy')):
        self.weight = float(weight)
        self.z_blocks = z_blocks

    def structure(self, layout: VariableLayout):
        self._layout = layout
        idx = np.concatenate([layout.index(b) for b in self.z_blocks])
        self._idx = idx
        return idx, idx

    def values(self, ctx: QpContext):
        q = np.zeros(self._layout.size)
        centres = ctx.regions.centres
        for axis, b in enumerate(self.z_blocks):
            q[self._layout[b]] = -2.0 * self.weight * centres[:, axis]
        return np.full(self._idx.size, 2.0 * self.weight), q


class FootstepRegularization(CostTerm):
    """weight * sum_m ||f_m - candidate_m||^2 over the footstep slots (optional).

    Not in the paper's cost (15): it decides the placement in directions (15) leaves free
    (e.g. where to put the feet while turning in place) without pulling against it.

    Reads ctx.footstep_targets (S, 2) [m].
    """

    name = 'footstep_regularization'
    constant_values = True

    def __init__(self, weight: float, f_blocks=('fx', 'fy')):
        self.weight = float(weight)
        self.f_blocks = f_blocks

    def structure(self, layout: VariableLayout):
        self._layout = layout
        idx = np.concatenate([layout.index(b) for b in self.f_blocks])
        self._n = idx.size
        return idx, idx

    def values(self, ctx: QpContext):
        q = np.zeros(self._layout.size)
        for axis, b in enumerate(self.f_blocks):
            q[self._layout[b]] = -2.0 * self.weight * ctx.footstep_targets[:, axis]
        return np.full(self._n, 2.0 * self.weight), q


class VelocityTargetCost(CostTerm):
    """w ||v - v_ref||^2 of cost (15) on the mean CoM velocity block v (the auxiliary
    variables of ismpc_core.constraints.velocity); v_ref read from ctx.velocity_reference
    (2,) [m/s].

    Args:
        weight: w.
        block: layout block of v.
        name: term name.
    """

    constant_values = True
    linear_kept = True  # (q is read-only, kept per v_ref: see linear)

    def __init__(self, weight: float, block: str = 'v', name: str = 'velocity'):
        self.block = block
        self.weight = float(weight)
        self.name = name

    def structure(self, layout: VariableLayout):
        self._layout = layout
        self._slice = layout[self.block]
        self._last = None  # (v_ref's bytes and the weight, q) of linear()
        idx = layout.index(self.block)
        self._n = idx.size
        return idx, idx

    def values(self, ctx: QpContext):
        return np.full(self._n, 2.0 * self.weight), self.linear(ctx)

    def linear(self, ctx: QpContext):
        # -2 w v_ref on v; the reference changes at touchdowns and command changes only: q
        # (read-only) is kept while the same v_ref, bit for bit, and weight come back
        v_ref = np.asarray(ctx.velocity_reference, dtype=float)
        key = (v_ref.tobytes(), self.weight)
        if self._last is None or self._last[0] != key:
            q = np.zeros(self._layout.size)
            q[self._slice] = -2.0 * self.weight * v_ref
            q.flags.writeable = False
            self._last = (key, q)
        return self._last[1]


class ZmpCentreCostWithFootsteps(CostTerm):
    """beta_t * sum_j ||z_j - c_j||^2 with region centres c_j = c0_j + sum_m W_jm f_m.

    The ZMP-to-centre term of ZmpCentreCost when the centres depend on footstep variables:
    expanding (z_j - c0_j - W_j f)^2 per axis gives, in OSQP's 1/2 x'Px + q'x form,
        P_zz = 2 beta I,  P_zf = -2 beta W,  P_ff = 2 beta W'W,
        q_z = -2 beta c0,  q_f = 2 beta W'c0.
    The weight beta_t is read each tick from ctx.zmp_centre_weight (0 switches the term off
    without changing the pattern).

    Reads ctx.regions (centres c0 (N, 2), weights W (N, S)) and ctx.zmp_centre_weight.
    """

    name = 'zmp_centre_footsteps'

    def __init__(self, horizon_steps: int, n_slots: int, z_blocks=('zx', 'zy'),
                 f_blocks=('fx', 'fy')):
        self.N = int(horizon_steps)
        self.S = int(n_slots)
        self.z_blocks = z_blocks
        self.f_blocks = f_blocks

    def structure(self, layout: VariableLayout):
        self._layout = layout
        rows, cols = [], []
        iu, ju = np.triu_indices(self.S)
        self._iu, self._ju = iu, ju
        for zb, fb in zip(self.z_blocks, self.f_blocks):
            z, f = layout.index(zb), layout.index(fb)
            rows += [z, np.repeat(z, self.S), f[iu]]
            cols += [z, np.tile(f, self.N), f[ju]]
        return np.concatenate(rows), np.concatenate(cols)

    def values(self, ctx: QpContext):
        beta = float(ctx.zmp_centre_weight)
        W = ctx.regions.weights.reshape(self.N, self.S)
        c0 = ctx.regions.centres
        WtW = W.T @ W
        vals = []
        q = np.zeros(self._layout.size)
        for axis, (zb, fb) in enumerate(zip(self.z_blocks, self.f_blocks)):
            vals += [np.full(self.N, 2.0 * beta), (-2.0 * beta * W).reshape(-1),
                     2.0 * beta * WtW[self._iu, self._ju]]
            q[self._layout[zb]] = -2.0 * beta * c0[:, axis]
            q[self._layout[fb]] = 2.0 * beta * (W.T @ c0[:, axis])
        return np.concatenate(vals), q
