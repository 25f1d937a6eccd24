"""ZMP constraints: the integrator that ties ZMP samples to ZMP velocities, and the regions.

The decision vector keeps the ZMP samples X_z^(k+1) = (x_z^(k+1) ... x_z^(k+N)) next to the
velocities (sparse form of eq. (7)): instead of the dense X_z^(k+1) = p x_z^k + P Xdot_z^k we
impose its recursion x_z^(k+j+1) - x_z^(k+j) - delta u^(k+j) = 0, which has O(N) non-zeros,
so the QP grows linearly with the horizon.
"""

import numpy as np

from ismpc_core.errors import PlanError
from ismpc_core.qp import Constraint, QpContext, VariableLayout, shifted


class ZmpIntegration(Constraint):
    """Equalities x_z^(j+1) = x_z^j + delta u^j, j = 0..N-1, both axes (eqs. (5), (7)).

    Reads ctx.state[2] (the current ZMP x_z^k, y_z^k).

    Args:
        dt: delta [s].
        horizon_steps: N.
        blocks: ((u block, z block) for x, (u block, z block) for y).
    """

    name = 'zmp_integration'
    constant_values = True

    def __init__(self, dt, horizon_steps, blocks=(('ux', 'zx'), ('uy', 'zy'))):
        self.dt = float(dt)
        self.N = int(horizon_steps)
        self.blocks = blocks

    def structure(self, layout: VariableLayout):
        N = self.N
        rows, cols = [], []
        for axis, (ub, zb) in enumerate(self.blocks):
            r0 = axis * N
            u = layout.index(ub)
            z = layout.index(zb)
            # row j: z_(j+1) - z_j - delta u_j  (z_0 is the known current ZMP, on the rhs)
            rows += [r0 + np.arange(N), r0 + np.arange(N), r0 + np.arange(1, N)]
            cols += [z, u, z[:-1]]
        return np.concatenate(rows), np.concatenate(cols), 2 * N

    def values(self, ctx: QpContext):
        N = self.N
        one_axis = np.concatenate([np.ones(N), np.full(N, -self.dt), -np.ones(N - 1)])
        vals = np.concatenate([one_axis, one_axis])
        lower, upper = self.bounds(ctx)
        return vals, lower, upper.copy()

    def bounds(self, ctx: QpContext):
        bound = np.zeros(2 * self.N)
        bound[0] = ctx.state[2, 0]
        bound[self.N] = ctx.state[2, 1]
        return bound, bound

    def row_shift(self, n_rows):
        N = self.N
        return np.concatenate([shifted(N), N + shifted(N)])


def box_rows(centres, weights, yaws) -> tuple[np.ndarray, np.ndarray]:
    """The region rows of eq. (6)/(8) per sample, in ZmpRegion's full per-row layout.

    Args:
        centres: c0 (n, 2) [m].
        weights: W (n, S), or None (no footstep variables).
        yaws: box yaws (n,) [rad].

    Returns:
        values (n, 2, 2 + 2 S): per sample the rows of e1 = (c, s) and e2 = (-s, c) with
        entries [e on (z_x, z_y), -W e_x on f_x (S), -W e_y on f_y (S)]; and mid (n, 2) =
        (e1'c0, e2'c0), the box centre in its own axes.
    """
    c, s = np.cos(yaws), np.sin(yaws)
    S = 0 if weights is None else weights.shape[1]
    values = np.empty((c.shape[0], 2, 2 + 2 * S))
    values[:, 0, 0], values[:, 0, 1], values[:, 1, 0], values[:, 1, 1] = c, s, -s, c
    if S:
        minus_w = -weights
        values[:, 0, 2:2 + S] = minus_w * c[:, None]
        values[:, 0, 2 + S:] = minus_w * s[:, None]
        values[:, 1, 2:2 + S] = weights * s[:, None]
        values[:, 1, 2 + S:] = minus_w * c[:, None]
    cx, cy = centres[:, 0], centres[:, 1]
    mid = np.empty((c.shape[0], 2))
    mid[:, 0] = c * cx + s * cy
    mid[:, 1] = c * cy - s * cx
    return values, mid


class ZmpRegion(Constraint):
    """ZMP inside a (possibly rotated, possibly moving) box at every sample, eqs. (6), (8).

    At sample j the box has yaw theta_j and centre c_j = c0_j + sum_m W_jm f_m, where f_m are
    footstep decision variables (none for assigned footsteps). With R_j the box frame, the two
    rows per sample are  -h <= R_j' (z_j - c_j) <= h, i.e. for the box axis e = (cos, sin) and
    e = (-sin, cos):  e'z_j - sum_m W_jm e'f_m in [e'c0_j - h_e, e'c0_j + h_e].

    Reads ctx.regions (ismpc_core.qp.ZmpRegions): `centres` (N, 2), `yaws` (N,), `weights`
    (N, S) or None, `half_sizes` (N, 2) (box half sides along its own x and y) [m], and
    `box_values`/`box_mid`, the `box_rows` of those samples computed beforehand (a caller
    that evaluates them once for a run of ticks, see GaitPlanner), or None; with footstep
    variables (S > 0: ismpc_core.gait.Regions) also `box_bounds`, the bounds box_mid -+
    half_sizes computed beforehand, or None, and `inside_band`.

    Sparsity: row j couples z_j with every slot m that can carry sample j's region. Slot m
    lands at the earliest at sample 1 + m P (P = `slot_period`, the samples per step: slot 0 is
    the first touchdown after t_k, later ones follow every P samples), and sample j's region
    is a blend of the supports landed by then, so W_jm = 0 for m > (j - 1) // P (j = 1..N).
    With slot_period given only those slots are in the pattern: about half of the N S
    entries of the full pattern, which at long horizons is most of the QP's non-zeros. A
    weight outside it is refused (it would silently be dropped).

    Args:
        horizon_steps: N.
        n_footsteps: S, number of footstep variables per axis (0 for assigned plans).
        z_blocks: ZMP sample blocks (x, y).
        f_blocks: footstep blocks (x, y) when S > 0.
        slot_period: P [samples] (None: every slot in every row).
    """

    name = 'zmp_region'

    def __init__(self, horizon_steps, n_footsteps=0, z_blocks=('zx', 'zy'),
                 f_blocks=('fx', 'fy'), slot_period=None):
        self.N = int(horizon_steps)
        self.S = int(n_footsteps)
        self.z_blocks = z_blocks
        self.f_blocks = f_blocks
        N, S = self.N, self.S
        # band[i, m]: slot m may weigh on sample i + 1 (i = 0..N-1)
        self._period = None if slot_period is None else int(slot_period)
        if slot_period is None:
            self._band = np.ones((N, S), dtype=bool)
        else:
            self._band = np.arange(S)[None, :] <= (np.arange(N) // int(slot_period))[:, None]
        self._full_band = bool(self._band.all())
        # kept entries of the full per-row layout [z_x, z_y, f_x(0..S-1), f_y(0..S-1)]
        keep = np.ones((N, 2, 2 + 2 * S), dtype=bool)
        keep[:, :, 2:2 + S] = self._band[:, None, :]
        keep[:, :, 2 + S:] = self._band[:, None, :]
        self._keep = np.flatnonzero(keep.reshape(-1))
        self._outside = ~self._band
        # without precomputed rows: where each kept non-zero comes from in values()' source
        # vector [c (N), s (N), -s (N), -W c (N S), -W s (N S), W s (N S)] (box_rows' entries,
        # gathered straight into the kept layout)
        n = np.arange(N)[:, None]
        m = np.arange(S)[None, :]
        wc, ws, wsp = 3 * N + n * S + m, 3 * N + N * S + n * S + m, 3 * N + 2 * N * S + n * S + m
        source = np.empty((N, 2, 2 + 2 * S), dtype=np.int64)
        source[:, 0, 0], source[:, 0, 1] = n[:, 0], N + n[:, 0]
        source[:, 1, 0], source[:, 1, 1] = 2 * N + n[:, 0], n[:, 0]
        source[:, 0, 2:2 + S], source[:, 0, 2 + S:] = wc, ws
        source[:, 1, 2:2 + S], source[:, 1, 2 + S:] = wsp, wc
        self._source = source.reshape(-1)[self._keep]
        self._last = None  # (yaws' and weights' bytes, cos, sin, values) of values()

    def structure(self, layout: VariableLayout):
        N, S = self.N, self.S
        zx, zy = (layout.index(b) for b in self.z_blocks)
        per_row = 2 + 2 * S
        rows = np.repeat(np.arange(2 * N), per_row)
        cols = np.empty((N, 2, per_row), dtype=np.int64)
        cols[:, :, 0] = zx[:, None]
        cols[:, :, 1] = zy[:, None]
        if S:
            fx, fy = (layout.index(b) for b in self.f_blocks)
            cols[:, :, 2:2 + S] = fx[None, None, :]
            cols[:, :, 2 + S:] = fy[None, None, :]
        return rows[self._keep], cols.reshape(-1)[self._keep], 2 * N

    def values(self, ctx: QpContext):
        """Non-zeros in the order of structure(), and the bounds.

        Raises:
            PlanError: a region weight outside the band of the pattern (see the class).
        """
        reg = ctx.regions
        full = reg.box_values
        if full is not None:
            if self.S and not self._full_band and not reg.inside_band and \
                    np.count_nonzero(reg.weights[self._outside]):
                raise PlanError('ZMP region weight on a footstep slot that cannot have landed '
                                'by its sample (outside the sparsity pattern)')
            # (the bounds computed beforehand too: gait.Regions, footsteps as variables)
            bounds = reg.box_bounds if self.S else None
            if bounds is not None:
                return full.reshape(-1)[self._keep], bounds[0].reshape(-1), \
                    bounds[1].reshape(-1)
            mid = reg.box_mid
            return full.reshape(-1)[self._keep], (mid - reg.half_sizes).reshape(-1), \
                (mid + reg.half_sizes).reshape(-1)
        yaws = np.asarray(reg.yaws, dtype=float)
        W = reg.weights if self.S else None
        if W is not None and not self._full_band and np.count_nonzero(W[self._outside]):
            raise PlanError('ZMP region weight on a footstep slot that cannot have landed '
                            'by its sample (outside the sparsity pattern)')
        # the values depend on the yaws (and weights) alone: kept (read-only) while the same
        # ones, bit for bit, come back (an assigned straight walk: every tick)
        key = yaws.tobytes() + (b'' if W is None else np.asarray(W, dtype=float).tobytes())
        if self._last is None or self._last[0] != key:
            c, s = np.cos(yaws), np.sin(yaws)
            minus_s = -s
            # box axes per sample: e1 = (c, s), e2 = (-s, c); the row of e on sample j has e
            # on z_j and -W_jm e on f_m: gathered (`_source`) from c, s, -s and the products
            if W is not None:
                minus_w = -W
                source = np.concatenate([c, s, minus_s, (minus_w * c[:, None]).reshape(-1),
                                         (minus_w * s[:, None]).reshape(-1),
                                         (W * s[:, None]).reshape(-1)])
            else:
                source = np.concatenate([c, s, minus_s])
            vals = source[self._source]
            for a in (c, s, vals):
                a.flags.writeable = False
            self._last = (key, c, s, vals)
        _, c, s, vals = self._last
        # e'c0 per sample and row
        cx, cy = reg.centres[:, 0], reg.centres[:, 1]
        mid = np.empty((self.N, 2))
        mid[:, 0] = c * cx + s * cy
        mid[:, 1] = c * cy - s * cx
        lower = mid - reg.half_sizes
        upper = mid + reg.half_sizes
        return vals, lower.reshape(-1), upper.reshape(-1)

    def outside_band(self, weights, starts: int) -> np.ndarray:
        """Per start s = 0 .. starts - 1, whether the horizon weights[s:s + N] put a weight
        outside the band of the pattern (what values() refuses), for a caller that cuts its
        horizons from one longer run of samples (GaitPlanner's region window).

        Row i of a horizon may weigh slot m when m <= i // P, i.e. i >= m P (the class); so
        start s is outside iff a row r in [s, s + L_m), L_m = min(m P, N), has W_rm != 0 for
        some m: with C[r, m] the number of such rows before r, iff C[s + L_m, m] > C[s, m].

        Args:
            weights: W of the run of samples (R, S), R >= starts - 1 + N.
            starts: the number of horizon starts.

        Returns:
            shape (starts,) bool.
        """
        if not self.S or self._full_band:
            return np.zeros(starts, dtype=bool)
        W = np.asarray(weights, dtype=float).reshape(-1, self.S)
        if W.shape[0] < starts - 1 + self.N:
            raise ValueError(f'{W.shape[0]} rows hold no {starts} horizons of {self.N}')
        counts = np.zeros((W.shape[0] + 1, self.S), dtype=np.int64)
        np.cumsum(W != 0.0, axis=0, out=counts[1:])  # (NaN != 0: counted, as count_nonzero)
        m = np.arange(self.S)[None, :]
        s = np.arange(starts)[:, None]
        lengths = np.minimum(m * self._period, self.N)
        return np.count_nonzero(counts[s + lengths, m] > counts[s, m], axis=1) > 0

    def row_shift(self, n_rows):
        return shifted(n_rows, per_sample=2)

    def violation(self, ctx: QpContext, x: np.ndarray, layout: VariableLayout) -> float:
        """Largest distance outside the boxes over the horizon for solution x [m]."""
        vals, lo, up = self.values(ctx)
        r, cidx, m = self.structure(layout)
        Ax = np.zeros(m)
        np.add.at(Ax, r, vals * x[cidx])
        return float(max(0.0, np.max(lo - Ax), np.max(Ax - up)))
