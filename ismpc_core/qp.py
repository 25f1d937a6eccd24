"""Problem -> QP with a fixed sparsity pattern, updated in place every tick.

The pieces:

* `VariableLayout`: named blocks of the decision vector (e.g. 'ux', 'zx', 'fx', ...), in order.
* `Constraint`: a small object that declares, once, the (row, col) positions of its non-zeros in
  the stacked A and its row count; and each tick returns the values at those positions with
  its lower and upper bounds. (This is `rows(state, t) -> (A_block, lower, upper)` split into a
  structure part and a value part, so that the pattern is computed once.)
* `CostTerm`: likewise for the upper triangle of P, plus a dense contribution to q.
* `QpAssembler`: stacks whatever constraints and costs it is given (adding one never edits the
  assembler), builds the CSC matrices once, maps every tick's values into OSQP's data arrays
  with a precomputed permutation (duplicates summed), and solves warm-started.
* `QpContext`: the one tick's data the constraints and costs read (`values(ctx)`), built by
  each controller (IsMpc, StandardMpc, GaitPlanner) with the fields its terms need.
"""

from collections.abc import Callable
from dataclasses import dataclass, fields
import time
from typing import Protocol

import numpy as np
import scipy.sparse as sp

from ismpc_core.errors import ConfigError, QpDataError
from ismpc_core.solvers import (
    OsqpSolver,
    SolverResult,
    SolveStatus,
    all_finite,
    all_true,
    any_nan,
)


class ZmpRegions(Protocol):
    """The ZMP regions of the N horizon samples as the terms read them (ZmpRegion, the centre
    costs): `ismpc_core.gait.Regions` (footsteps as variables) or `ismpc_core.mpc.Regions`
    (assigned footsteps). Sample j's box has centre c0_j + sum_m W_jm f_m, f_m the footstep
    slots."""

    centres: np.ndarray            # c0_j, (N, 2) [m]
    weights: np.ndarray | None     # W_jm on the footstep slots, (N, S); None: no slots
    yaws: np.ndarray               # box yaw theta_j, (N,) [rad]
    half_sizes: np.ndarray         # half sides along the box's own axes, (N, 2) [m]
    box_values: np.ndarray | None  # ismpc_core.constraints.zmp.box_rows of these samples,
    box_mid: np.ndarray | None     # computed beforehand, and their box centres (N, 2) [m]


@dataclass(frozen=True, slots=True)
class FootstepBoxes:
    """The relative box of each footstep slot m on its predecessor (FootstepKinematics):
    lower <= R(yaws[m])' (f_m - f_(m-1)) <= upper, with f_(-1) = anchor."""

    yaws: np.ndarray    # yaw of each slot's box frame, (S,) [rad]
    lower: np.ndarray   # (S, 2) (along, across) in that frame [m]
    upper: np.ndarray   # (S, 2) [m]
    anchor: np.ndarray  # slot 0's constant predecessor, the last committed foot, (2,) [m]

    @classmethod
    def of(cls, yaws, lower, upper, anchor) -> 'FootstepBoxes':
        """FootstepBoxes(yaws, lower, upper, anchor), field for field, written into its slots
        directly (the frozen dataclass's __init__ sets each through object.__setattr__)."""
        boxes = _new_object(cls)
        _BOX_SLOTS[0](boxes, yaws)
        _BOX_SLOTS[1](boxes, lower)
        _BOX_SLOTS[2](boxes, upper)
        _BOX_SLOTS[3](boxes, anchor)
        return boxes


@dataclass(frozen=True, slots=True)
class QpContext:
    """One tick's data for the constraints and cost terms: what `values(ctx)` reads.

    `state` and `regions` every controller gives; the other fields only the controllers whose
    terms read them, the rest keeping their defaults (None: not given; a term that needs a
    field its controller leaves at None is a wiring error, not a tick's data). Positions are
    in the frame the QP is written in: relative to `origin` when there is one.

    The stability constraint (14') per axis, with S = sum_i lambda^i u^(k+i) (see
    ismpc_core.stability): ((1 - lambda) / w) (w_tail' Xdot_z + s_beyond) = x_c + xdot_c / w
    - x_z. `stability_weights` is w_tail when the controller switches tails between ticks
    (else the constraint's own tail's), `tail_beyond(axis)` the beyond-horizon sum s_beyond =
    coeffs' f + constant of an anticipative tail.

    The velocity rows (ismpc_core.constraints.velocity) make the mean CoM velocity of cost (15)
    a variable, v = a' s_k + g' Xdot_z: `velocity_state_term` is a' s_k, and the cost
    w ||v - v_ref||^2 reads v_ref from `velocity_reference`.
    """

    # s_k, (3, 2): rows (CoM [m], CoM velocity [m/s], ZMP [m]); the cart-table MPC's third
    # row is the CoM acceleration [m/s^2]; columns (x, y)
    state: np.ndarray
    regions: ZmpRegions  # the ZMP regions at samples k+1 .. k+N
    # axis (0 x, 1 y) -> (coefficients on the axis's footstep slots (S,) [1/s] or None,
    # constant [m/s]) of s_beyond; None: no anticipative tail
    tail_beyond: Callable[[int], tuple[np.ndarray | None, float]] | None = None
    stability_weights: np.ndarray | None = None  # w_tail, (N,); None: the constraint's tail's
    kinematics: FootstepBoxes | None = None  # footsteps as variables only
    footstep_targets: np.ndarray | None = None  # candidate per footstep slot, (S, 2) [m]
    velocity_state_term: np.ndarray | None = None  # a' s_k per axis, (2,) [m/s]
    velocity_reference: np.ndarray | None = None  # v_c,ref in the world frame, (2,) [m/s]
    zmp_centre_weight: float = 0.0  # beta_t of the ZMP-to-centre term with footsteps (0: off)
    origin: np.ndarray | None = None  # o, (2,) [m]: the QP's positions are relative to it

    @classmethod
    def of(cls, state, regions, tail_beyond=None, stability_weights=None, kinematics=None,
           footstep_targets=None, velocity_state_term=None, velocity_reference=None,
           zmp_centre_weight=0.0, origin=None) -> 'QpContext':
        """QpContext(...) with the same arguments, field for field, written into its slots
        directly: the frozen dataclass's __init__ sets each field through
        object.__setattr__, about 2 us of a planner tick."""
        ctx = _new_object(cls)
        (set_state, set_regions, set_tail, set_weights, set_kinematics, set_targets,
         set_velocity_term, set_velocity_reference, set_centre_weight, set_origin) = \
            _CONTEXT_SLOTS
        set_state(ctx, state)
        set_regions(ctx, regions)
        set_tail(ctx, tail_beyond)
        set_weights(ctx, stability_weights)
        set_kinematics(ctx, kinematics)
        set_targets(ctx, footstep_targets)
        set_velocity_term(ctx, velocity_state_term)
        set_velocity_reference(ctx, velocity_reference)
        set_centre_weight(ctx, zmp_centre_weight)
        set_origin(ctx, origin)
        return ctx


_new_object = object.__new__
# the slots' descriptors in field order (`of` writes them as __init__ would)
_BOX_SLOTS = tuple(FootstepBoxes.__dict__[f.name].__set__ for f in fields(FootstepBoxes))
_CONTEXT_SLOTS = tuple(QpContext.__dict__[f.name].__set__ for f in fields(QpContext))


class VariableLayout:
    """Named contiguous blocks of the decision vector.

    Args:
        blocks: (name, size) pairs in stacking order.
    """

    def __init__(self, blocks):
        self._slices: dict[str, slice] = {}
        start = 0
        for name, size in blocks:
            if name in self._slices:
                raise ConfigError('layout', f'duplicate block {name!r}')
            if size < 0:
                raise ConfigError('layout', f'block {name!r} has negative size {size}')
            self._slices[name] = slice(start, start + int(size))
            start += int(size)
        self.size = start

    def __getitem__(self, name: str) -> slice:
        return self._slices[name]

    def __contains__(self, name: str) -> bool:
        return name in self._slices

    def index(self, name: str, i=None) -> np.ndarray:
        """Absolute indices of block `name` (all of it, or its element(s) i)."""
        s = self._slices[name]
        idx = np.arange(s.start, s.stop)
        return idx if i is None else idx[i]

    def block_size(self, name: str) -> int:
        s = self._slices[name]
        return s.stop - s.start

    def describe(self) -> str:
        return ', '.join(f'{n}[{s.start}:{s.stop}]' for n, s in self._slices.items())


class Constraint:
    """Base class of a constraint family producing rows  lower <= A_block x <= upper.

    A family whose matrix values never change (`constant_values = True`) has them written into
    the assembler's data array once; every tick only its bounds are taken from `values`.
    """

    name = 'constraint'
    constant_values = False

    def structure(self, layout: VariableLayout) -> tuple[np.ndarray, np.ndarray, int]:
        """Local row indices, absolute column indices of the non-zeros, and the row count."""
        raise NotImplementedError

    def values(self, ctx: QpContext) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Non-zero values (same order as structure), lower and upper bounds."""
        raise NotImplementedError

    def bounds(self, ctx: QpContext) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds alone: all the assembler reads of a family with
        `constant_values` after its first tick (override to skip computing the values)."""
        _, lower, upper = self.values(ctx)
        return lower, upper

    def row_shift(self, n_rows: int) -> np.ndarray:
        """Local row permutation that moves the multipliers one sample ahead (warm start).

        Row r of the next tick is warm-started from row row_shift[r] of this tick; the
        default keeps every row where it is.
        """
        return np.arange(n_rows)


def shifted(n: int, per_sample: int = 1) -> np.ndarray:
    """Index map advancing a time-indexed block by one sample (the last sample repeats)."""
    idx = np.arange(n) + per_sample
    return np.minimum(idx, n - per_sample + np.arange(n) % per_sample)


class CostTerm:
    """Base class of a cost term 1/2 x'P_t x + q_t'x (P_t given by its upper triangle).

    With `constant_values = True` the P values are taken once (only q is read every tick);
    when every term is constant, P is built once and never re-sent to the solver.
    """

    name = 'cost'
    constant_values = False
    # `linear` returns a float array (n,) the caller may keep as it is: a new one every call,
    # or a read-only one that nothing writes (the assembler copies any other)
    linear_kept = False

    def structure(self, layout: VariableLayout) -> tuple[np.ndarray, np.ndarray]:
        """Row and column indices (row <= col) of the P entries this term touches."""
        raise NotImplementedError

    def values(self, ctx: QpContext) -> tuple[np.ndarray, np.ndarray | None]:
        """P values at those entries, and the dense q contribution (None = zero)."""
        raise NotImplementedError

    def linear(self, ctx: QpContext) -> np.ndarray | None:
        """The dense q contribution alone (None = zero): all the assembler reads once P is
        cached (override to skip computing the P values)."""
        return self.values(ctx)[1]


@dataclass
class QpSolution:
    """A solved tick: the raw solver result plus the per-constraint row offsets."""

    result: SolverResult
    x: np.ndarray | None
    build_time: float
    rows: dict


def _pattern(rows: np.ndarray, cols: np.ndarray, shape):
    """CSC pattern of the given triplets, and the triplet -> data-slot map (duplicates shared)."""
    rows = np.asarray(rows, dtype=np.int64)
    cols = np.asarray(cols, dtype=np.int64)
    keys = cols * shape[0] + rows  # CSC order: by column, then by row
    unique, inverse = np.unique(keys, return_inverse=True)
    u_cols = unique // shape[0]
    u_rows = unique % shape[0]
    indptr = np.zeros(shape[1] + 1, dtype=np.int64)
    np.add.at(indptr, u_cols + 1, 1)
    indptr = np.cumsum(indptr)
    matrix = sp.csc_matrix((np.zeros(unique.size), u_rows, indptr), shape=shape)
    return matrix, inverse.ravel(), unique.size


class QpAssembler:
    """Stacks cost terms and constraints into one QP and solves it every tick.

    Args:
        layout: the decision-vector layout.
        costs: cost terms.
        constraints: constraint families, stacked in the given order.
        solver: a solver with setup/update/solve (OSQP by default).
        shift_blocks: blocks indexed by time sample (a name, or (name, values per sample));
            between ticks the warm start is moved one sample ahead in these (and in the
            constraint rows, see Constraint.row_shift), the MPC's natural next guess.
        variable_scale: optional map block name -> scale d_b; the solver then works on
            v = x / d (x = D v), i.e. P -> D P D, q -> D q, A -> A D. Used to give the ZMP
            velocities (whose effect per sample is delta u) the size of the ZMP samples,
            which ADMM needs to converge in few iterations.
    """

    def __init__(self, layout: VariableLayout, costs, constraints, solver=None,
                 variable_scale=None, shift_blocks=()):
        self.layout = layout
        self.costs = list(costs)
        self.constraints = list(constraints)
        self.solver = solver or OsqpSolver()
        n = layout.size
        # P pattern: the union of all cost terms' upper-triangular entries, plus the diagonal
        # (so OSQP always sees a well-formed P, even for variables with no cost).
        p_rows, p_cols = [np.arange(n)], [np.arange(n)]
        for term in self.costs:
            r, c = term.structure(layout)
            r = np.asarray(r, dtype=np.int64)
            c = np.asarray(c, dtype=np.int64)
            if np.any(r > c):
                raise ConfigError(term.name, 'cost structure must be upper-triangular')
            p_rows.append(r)
            p_cols.append(c)
        self._p_counts = [a.size for a in p_rows]
        self.P, self._p_map, self._p_nnz = _pattern(np.concatenate(p_rows),
                                                     np.concatenate(p_cols), (n, n))
        a_rows, a_cols = [], []
        self.rows: dict[str, slice] = {}
        offset = 0
        for con in self.constraints:
            r, c, m = con.structure(layout)
            a_rows.append(np.asarray(r, dtype=np.int64) + offset)
            a_cols.append(np.asarray(c, dtype=np.int64))
            self.rows[con.name] = slice(offset, offset + m)
            offset += m
        self.m = offset
        self._row_slices = [self.rows[con.name] for con in self.constraints]
        self.A, self._a_map, self._a_nnz = _pattern(np.concatenate(a_rows) if a_rows else [],
                                                     np.concatenate(a_cols) if a_cols else [],
                                                     (self.m, n))
        # invariant: A has no duplicate (row, col) (each row belongs to one constraint, which
        # lists a column once per row), so every constraint owns the data slots
        # _a_slots[i] and writes its values there directly (no bincount)
        self._a_unique = self._a_map.size == self._a_nnz
        self._a_slots, start = [], 0
        for rows_i in a_rows:
            self._a_slots.append(self._a_map[start:start + rows_i.size])
            start += rows_i.size
        self._p_constant = all(term.constant_values for term in self.costs)
        self._Px_cache = None
        self._Ax_base = None  # A data with the constant constraints' values in place
        d = np.ones(n)
        for block, scale in (variable_scale or {}).items():
            d[layout[block]] = float(scale)
        self.scale = d
        P_rows = self.P.indices
        P_cols = np.repeat(np.arange(n), np.diff(self.P.indptr))
        self._p_scale = d[P_rows] * d[P_cols]
        A_cols = np.repeat(np.arange(n), np.diff(self.A.indptr))
        self._a_scale = d[A_cols]
        self._x_shift = np.arange(n)
        for entry in shift_blocks:
            block, per_sample = (entry, 1) if isinstance(entry, str) else entry
            idx = layout.index(block)
            self._x_shift[idx] = idx[shifted(idx.size, per_sample)]
        y_shift = [np.zeros(0, dtype=np.int64)]
        for con in self.constraints:
            rows = self.rows[con.name]
            y_shift.append(rows.start + con.row_shift(rows.stop - rows.start))
        self._y_shift = np.concatenate(y_shift)
        self._ready = False
        self._shifts_warm_start = hasattr(self.solver, 'shift_warm_start')  # looked up once
        # solve() checks the (scaled) q and matrix values for finiteness itself: a solver
        # that can be told so does not check them again
        self._update_options = {'checked_finite': True} if getattr(
            self.solver, 'accepts_checked_finite', False) else {}
        # the scaled matrix values go to the solver fresh every tick and are never written
        # afterwards: a solver that can be told so keeps them instead of a copy
        if getattr(self.solver, 'accepts_kept_values', False):
            self._update_options['kept_values'] = True
        self._scaled_q = (None, None)  # (q, q scaled) of the last accepted update
        self._sent_Px = None
        self._sent_Ax = None
        self.last_Px = None
        self.last_Ax = None
        self.last_q = None
        self.last_l = None
        self.last_u = None

    def build(self, ctx: QpContext):
        """Evaluate every term at ctx: (Px, q, Ax, l, u) in the fixed pattern.

        Px is the sum over the terms' triplets mapped to P's data slots (duplicates summed);
        with constant terms only it is computed on the first call and reused (then only each
        term's q is read, `CostTerm.linear`). A's values go straight into each constraint's
        own data slots (see `_a_unique`); those of constant constraints are written once and
        afterwards only their bounds are read (`Constraint.bounds`). The bounds are written
        into the rows of l and u each constraint owns.
        """
        n = self.layout.size
        if self._p_constant and self._Px_cache is not None:
            q = None
            for term in self.costs:
                qt = term.linear(ctx)
                if qt is not None:
                    if q is None:  # (see CostTerm.linear_kept)
                        q = qt if term.linear_kept else np.array(qt, dtype=float)
                    else:
                        q = q + qt
            q = np.zeros(n) if q is None else q
            Px = self._Px_cache
        else:
            q = np.zeros(n)
            p_vals = [np.zeros(n)]
            for term in self.costs:
                v, qt = term.values(ctx)
                p_vals.append(np.asarray(v, dtype=float))
                if qt is not None:
                    q += qt
            Px = np.bincount(self._p_map, weights=np.concatenate(p_vals),
                             minlength=self._p_nnz)
            if self._p_constant:
                self._Px_cache = Px
        if not self.constraints:
            return Px, q, np.zeros(0), np.zeros(0), np.zeros(0)
        if self._a_unique and self._Ax_base is not None:
            # the steady tick: the bounds stacked in two calls (not two slice writes per
            # constraint); bounds of another length take the slice writes below, which
            # refuse them as before
            Ax = self._Ax_base.copy()
            lows, ups = [], []
            for con, slots in zip(self.constraints, self._a_slots):
                if con.constant_values:
                    lo, up = con.bounds(ctx)
                else:
                    v, lo, up = con.values(ctx)
                    Ax[slots] = v
                lows.append(lo)
                ups.append(up)
            try:
                lower, upper = np.concatenate(lows, dtype=float), np.concatenate(ups, dtype=float)
            except ValueError:
                lower = upper = None
            if lower is not None and lower.shape == upper.shape == (self.m,):
                return Px, q, Ax, lower, upper
        lower, upper = np.empty(self.m), np.empty(self.m)
        if self._a_unique:
            first = self._Ax_base is None
            Ax = np.zeros(self._a_nnz) if first else self._Ax_base.copy()
            for con, slots, rows in zip(self.constraints, self._a_slots, self._row_slices):
                if first or not con.constant_values:
                    v, lower[rows], upper[rows] = con.values(ctx)
                    Ax[slots] = v
                else:
                    lower[rows], upper[rows] = con.bounds(ctx)
            if first:
                self._Ax_base = Ax.copy()
        else:
            a_vals = []
            for con, rows in zip(self.constraints, self._row_slices):
                v, lower[rows], upper[rows] = con.values(ctx)
                a_vals.append(np.asarray(v, dtype=float))
            Ax = np.bincount(self._a_map, weights=np.concatenate(a_vals),
                             minlength=self._a_nnz)
        return Px, q, Ax, lower, upper

    @property
    def warm_start_shift(self) -> tuple[np.ndarray, np.ndarray]:
        """Copies of the default (primal, dual) warm-start permutations (see shift_blocks)."""
        return self._x_shift.copy(), self._y_shift.copy()

    def solve(self, ctx: QpContext, shift=None) -> QpSolution:
        """Build at ctx, update the solver in place, solve warm-started.

        Args:
            ctx: the tick's data for the constraints and costs.
            shift: optional (primal, dual) warm-start permutations for this tick instead of
                the default one-sample shift (e.g. when footstep slots move forward).
        """
        start = time.perf_counter()
        Px, q, Ax, lo, up = self.build(ctx)
        cached_P = Px is self._Px_cache and self._sent_Px is not None
        # a cached (constant) P was scaled, checked and sent before: the same array goes again
        sPx = self._sent_Px if cached_P else Px * self._p_scale
        # a q that cannot have changed (the same read-only array that owns its data, e.g. a
        # velocity cost's kept q) was scaled and checked before: the same scaled one again
        same_q = q is self._scaled_q[0] and not q.flags.writeable and q.base is None
        sq, sAx = self._scaled_q[1] if same_q else q * self.scale, Ax * self._a_scale
        # lo <= up + 1e-12 everywhere also says that no bound is NaN (NaN compares False);
        # the values are checked as the solver gets them, scaled (finite unscaled values
        # below ~1e300 stay finite), so that the solver need not check them again
        bounds_ok = all_true(lo <= up) or all_true(lo <= up + 1e-12)  # (exact: one call less)
        if not ((cached_P or all_finite(sPx)) and (same_q or all_finite(sq)) and all_finite(sAx)
                and (bounds_ok or not (any_nan(lo) or any_nan(up)))):
            build_time = time.perf_counter() - start
            result = SolverResult(None, SolveStatus.REJECTED, 0, 0.0, float('nan'),
                                  'non-finite QP data')
            return QpSolution(result, None, build_time, self.rows)
        if not bounds_ok:
            build_time = time.perf_counter() - start
            result = SolverResult(None, SolveStatus.INFEASIBLE, 0, 0.0, float('nan'),
                                  'lower bound above upper bound')
            return QpSolution(result, None, build_time, self.rows)
        self.last_Px, self.last_q, self.last_Ax, self.last_l, self.last_u = Px, q, Ax, lo, up
        try:
            if not self._ready:
                P = self.P.copy()
                P.data = sPx
                A = self.A.copy()
                A.data = sAx
                self.solver.setup(P, sq, A, lo, up)
                self._ready = True
            else:
                # matrices are re-sent only when their values changed: a matrix update makes
                # OSQP refactor its KKT system, a vector update does not
                # (same pattern, so the same shapes: an entrywise comparison)
                same_P = cached_P or (self._sent_Px is not None
                                      and all_true(sPx == self._sent_Px))
                same_A = self._sent_Ax is not None and all_true(sAx == self._sent_Ax)
                self.solver.update(q=sq, lower=lo, upper=up, Px=None if same_P else sPx,
                                   Ax=None if same_A else sAx, **self._update_options)
        except QpDataError as exc:
            # refused data is never solved, and the previous solution is not returned: the
            # tick reports REJECTED; the next tick re-sends everything
            self._sent_Px = self._sent_Ax = None
            self._scaled_q = (None, None)
            build_time = time.perf_counter() - start
            result = SolverResult(None, SolveStatus.REJECTED, 0, 0.0, float('nan'), str(exc))
            return QpSolution(result, None, build_time, self.rows)
        self._sent_Px, self._sent_Ax = sPx, sAx
        self._scaled_q = (q, sq)  # (q kept with it: its id cannot be reused meanwhile)
        if self._shifts_warm_start:
            x_shift, y_shift = (self._x_shift, self._y_shift) if shift is None else shift
            self.solver.shift_warm_start(x_shift, y_shift)
        build_time = time.perf_counter() - start
        result = self.solver.solve()
        x = None if result.x is None else result.x * self.scale
        return QpSolution(result, x, build_time, self.rows)

    def matrices(self, scaled: bool = False):
        """(P, q, A, l, u) of the last build as scipy matrices (for tests and benchmarks).

        Args:
            scaled: the problem in the solver's variables v = x / d (what the solver was
                given: P -> D P D, q -> D q, A -> A D), instead of the problem in x.
        """
        P = self.P.copy()
        A = self.A.copy()
        if scaled:
            P.data = self.last_Px * self._p_scale
            A.data = self.last_Ax * self._a_scale
            return P, self.last_q * self.scale, A, self.last_l.copy(), self.last_u.copy()
        P.data = np.array(self.last_Px)
        A.data = np.array(self.last_Ax)
        return P, self.last_q, A, self.last_l, self.last_u
