"""The QP's data of a tick (ismpc_core.qp.QpContext) from the gait's supports: the planner's
translation of a schedule into ZMP regions, the stability tail, footstep boxes and the velocity
reference.

`GaitPlanner` builds one per QP it solves (`QpContextBuilder.build`): the data of the ZMP
constraint (8) over the support regions (Sect. III, their double-support blend: Sect. V), of
the stability constraint (14) with its tail (the anticipative one's sum beyond the horizon,
ismpc_core.stability), of the kinematic footstep constraint of Sect. V-A and of the velocity
term of cost (15). It is evaluated relative to an origin and cached by what it depends on, so
that a steady tick reads slices of what an earlier tick evaluated: bit for bit the direct
evaluation (test/core/test_tick_fast_paths.py).
"""

import numpy as np

from ismpc_core.constraints import ZmpRegion
from ismpc_core.constraints.zmp import box_rows
from ismpc_core.gait import (
    GaitSchedule,
    RegionBlend,
    Regions,
    SupportKind,
    rotation,
    support_table,
)
from ismpc_core.qp import FootstepBoxes, QpContext
from ismpc_core.stability import PeriodicTail


class QpContextBuilder:
    """The QP data of the planner's ticks, with the caches that make a steady tick cheap.

    Args:
        config: the planner's GaitPlannerConfig.
        gait: its GaitSchedule (supports, footstep assignment, heading).
        region: its ZmpRegion constraint (whose row pattern the regions are checked against).
        lam: lambda = exp(-omega delta) [-]; dt: delta [s]; N: horizon samples; S: footstep
            slots; n_tail: anticipative tail samples beyond the horizon; n_step, n_ds: step
            and double support [samples].
        velocity_state: the velocity average's row on the state (x_c, xdot_c, x_z): the
            term of the average CoM velocity that the state gives [1/s, -, 1/s].
    """

    def __init__(self, config, gait: GaitSchedule, region: ZmpRegion, lam: float, dt: float,
                 N: int, S: int, n_tail: int, n_step: int, n_ds: int,
                 velocity_state: np.ndarray):
        self.config, self.gait, self.region = config, gait, region
        self.lam, self.dt, self.N, self.S = lam, dt, N, S
        self.n_tail, self.n_step = n_tail, n_step
        self._vel_a = velocity_state
        self._truncated_weights = lam ** np.arange(N)
        self._periodic_weights = PeriodicTail(2 * n_step).horizon_weights(N, lam)
        half = config.zmp_box_size / 2.0
        self.step_half = np.array([half, half])
        self.stand_half = np.array([half, half + config.lateral_distance_min / 2.0])
        wide = np.array([config.sole_length / 2.0, config.sole_width / 2.0]) - \
            config.recovery_margin
        self.wide_step_half = np.maximum(wide, self.step_half)
        self.wide_stand_half = np.array([self.wide_step_half[0], self.wide_step_half[1] +
                                         config.lateral_distance_min / 2.0])
        self._no_tail_constants = [0.0, 0.0]  # s_beyond = 0: its constant per axis (build)
        self.blend = RegionBlend(n_ds, S)
        self.windows = {}        # wide -> the region window of `regions`
        self._position_rows = np.array([[1.0], [0.0], [1.0]])  # rows of a state that are positions
        # (bytes, o, o on the position rows, anchor - o) of build
        self._origin = (None, None, None, None)
        self._v_ref = (None, None)  # ((heading, vx, vy), v_ref in the world frame) of build

    def build(self, k, state, ref, supports, future, candidates, wide=False):
        """The QP's data at tick k (ismpc_core.qp.QpContext), and the number of slots used.

        Positions relative to the origin o, the last committed footstep (see `regions`). The
        anticipative tail's s_beyond = sum_(i>=N) lambda^i u^(k+i) (ismpc_core.stability)
        takes the ZMP velocities u^(k+i) = (c_(k+i+1) - c_(k+i)) / delta of the region
        centres c = c0 + W f beyond the horizon (n_tail terms, until lambda^i < 1e-6): linear
        in f, coefficients and a constant.
        """
        (yaws, lower, upper, anchor), targets, used = self.gait.assign(
            k, future, candidates, with_targets=self.config.footstep_weight > 0.0)
        # o (read-only) and its rows of the state, kept while the same position comes back
        position = np.asarray(self.gait.committed[-1].position, dtype=float)
        if self._origin[0] != position.tobytes():
            o = np.array(position)
            o.flags.writeable = False
            zero = o - o  # the kinematic anchor relative to o (anchor is this position)
            zero.flags.writeable = False
            self._origin = (o.tobytes(), o, self._position_rows * o, zero)
        _, o, o_rows, anchor_o = self._origin
        regions, horizon = self.regions(k, supports, future, o, wide)
        state = state - o_rows  # CoM and ZMP relative to o, not the velocity
        N = self.N
        stands = False  # a stand inside the horizon
        for s in supports:
            if s.touchdown <= k + N and s.kind is SupportKind.STAND:
                stands = True
                break
        # s_beyond = 0 without the anticipative tail: no coefficients (the stability rows'
        # values are then zeros on the footsteps, as gain * 0 gives), a zero constant
        coeffs, constants = None, self._no_tail_constants
        if self.config.tail == 'anticipative':
            weights = self._truncated_weights
            w = self.lam ** (N + np.arange(self.n_tail)) / self.dt
            dW = np.diff(regions.weights[N - 1:], axis=0)      # u^(k+i), i >= N
            dC = np.diff(regions.centres[N - 1:], axis=0)
            coeffs = w @ dW
            constants = np.asarray(w @ dC, dtype=float).tolist()  # read four times a tick
        elif self.config.tail == 'truncated' or stands:
            weights = self._truncated_weights
        else:
            weights = self._periodic_weights
        heading = self.gait.heading()
        if self.gait.walking(ref):
            key = (heading, ref.vx, ref.vy)
            if self._v_ref[0] != key:   # the heading changes at touchdowns only
                v_ref = rotation(heading) @ np.array([ref.vx, ref.vy])
                v_ref.flags.writeable = False
                self._v_ref = (key, v_ref)
            v_ref = self._v_ref[1]
        else:
            v_ref = np.zeros(2)
        ctx = QpContext.of(
            state=state, regions=horizon, tail_beyond=lambda axis: (coeffs, constants[axis]),
            stability_weights=weights,
            kinematics=FootstepBoxes.of(yaws, lower, upper, anchor_o),
            # (the candidates only a footstep cost reads)
            footstep_targets=None if targets is None else targets - o,
            velocity_state_term=self._vel_a @ state,
            velocity_reference=v_ref,
            zmp_centre_weight=self.config.recovery_centre_weight if wide else
            self.config.zmp_centre_weight, origin=o)
        return ctx, used

    def regions(self, k, supports, future, origin, wide):
        """ZMP regions of samples k+1 .. k+N+n_tail relative to the origin, and of the horizon.

        The QP works relative to an origin o (the last landed/frozen footstep): positions stay
        small far from the odom origin, so OSQP's relative tolerance keeps meaning
        millimetres. With f = f' + o a centre c0 + W f becomes c0 + (sum(W) - 1) o + W f'.

        The region of a sample depends only on the supports that shape it (the timing is
        fixed): the committed ones (by identity: their positions are final), the chain the
        future ones come from (`GaitSchedule._chain`, kept per argument set) and the slots
        they take. So the regions, and their rows of the ZMP constraint (box_rows), are
        evaluated once for a window of samples reaching a step past the horizon, and every
        tick with the same supports reads its slice of the window: bit for bit what
        evaluating them at that tick gives, at the cost of a few views.

        Returns:
            (regions of the N + n_tail samples, regions of the N horizon samples).
        """
        n = self.N + self.n_tail
        key = (wide, tuple([id(s) for s in supports if s.committed]),
               id(self.gait.last_chain), tuple([s.slot for s in future]))
        window = self.windows.get(wide)
        if window is None or window[0] != key or not \
                (window[1] <= k + 1 and k + 1 + n <= window[1] + window[2].yaws.shape[0]):
            step_half, stand_half = (self.wide_step_half, self.wide_stand_half) if wide \
                else (self.step_half, self.stand_half)
            table = support_table(supports, self.S, step_half, stand_half)
            reg = self.blend.regions(supports, table, k + 1, n + self.n_step)
            reg.centres += (reg.weights.sum(axis=1) - 1.0)[:, None] * origin
            reg.box_values, reg.box_mid = box_rows(reg.centres, reg.weights, reg.yaws)
            # the rows' bounds (ZmpRegion.values: box_mid -+ half sizes), once per window
            reg.box_bounds = (reg.box_mid - reg.half_sizes, reg.box_mid + reg.half_sizes)
            for a in (reg.centres, reg.yaws, reg.box_values, reg.box_mid, *reg.box_bounds):
                a.flags.writeable = False   # slices go out every tick: never written
            # per horizon start, whether its weights lie in the ZMP rows' pattern (checked
            # here once, not by ZmpRegion.values every tick)
            inside = np.logical_not(self.region.outside_band(
                reg.weights, reg.yaws.shape[0] - self.N + 1)).tolist()
            # (the supports and chain are kept so that the ids in the key stay theirs)
            window = (key, k + 1, reg, list(supports), self.gait.last_chain, inside)
            self.windows[wide] = window
        reg = window[2]
        start = k + 1 - window[1]

        def cut(stop, inside=False):
            lower, upper = reg.box_bounds
            return Regions(reg.centres[start:stop], reg.weights[start:stop],
                           reg.yaws[start:stop], reg.half_sizes[start:stop],
                           reg.box_values[start:stop], reg.box_mid[start:stop], inside,
                           (lower[start:stop], upper[start:stop]))

        if self.n_tail == 0:
            regions = cut(start + n, window[5][start])
            return regions, regions
        return cut(start + n), cut(start + self.N, window[5][start])
