"""The stability constraint, eqs. (9)-(14), and its tails.

Derivation (x axis; y is identical). With the ZMP piecewise linear, eq. (5), the stable
initialisation (3) becomes eq. (10):

    x_u* = sum_{j>=k} lambda^(j-k) (alpha x_z^j + beta u^j),
    alpha = 1 - lambda,  beta = (1 - lambda) / w - lambda delta,  lambda = exp(-w delta).

Substitute x_z^j = x_z^k + delta sum_{i=k}^{j-1} u^i and swap the sums:

    sum_{j>=k} lambda^(j-k) alpha x_z^j
        = x_z^k + alpha delta sum_{i>=k} u^i sum_{j>i} lambda^(j-k)
        = x_z^k + delta sum_{i>=k} lambda^(i-k+1) u^i,

so that, since delta lambda + beta = (1 - lambda) / w,

    x_u* = x_z^k + ((1 - lambda) / w) * S,    S = sum_{i>=0} lambda^i u^(k+i).        (*)

(*) is (3) integrated by parts, x_u* = x_z + int_0^inf exp(-w s) xdot_z(t_k + s) ds, sampled.
Eq. (9), x_c + xdot_c / w = x_u*, then reads

    ((1 - lambda) / w) * S = x_c^k + xdot_c^k / w - x_z^k.                            (14')

S splits as in (11) into the N horizon samples and the tail i >= N. A tail is a conjecture on
u^(k+i), i >= N; each gives S = w_tail' Xdot_z + s_beyond:

* truncated: u = 0 after the horizon: w_i = lambda^i, s_beyond = 0.
* periodic (the paper's): the last P samples of the horizon (P = gait period in samples)
  repeat forever, u^(k+N+rP+m) = u^(k+N-P+m), r >= 0, 0 <= m < P. Then
      sum_{i>=N} lambda^i u^(k+i) = sum_r lambda^(N+rP) sum_m lambda^m u^(k+N-P+m)
                                  = lambda^P / (1 - lambda^P) * sum_{i=N-P}^{N-1} lambda^i u^(k+i),
  so w_i = lambda^i for i < N - P and w_i = lambda^i / (1 - lambda^P) for i >= N - P.
  With P = N this is exactly eq. (14): ((1-lambda)/w) / (1 - lambda^N) b' Xdot_z = rhs, with
  b = (1, lambda, ..., lambda^(N-1)). When the horizon is shorter than the period (P > N) the
  last period is not inside the horizon; we then repeat the whole horizon (P := N), which is
  the paper's formula (14) again, and say so in `PeriodicTail.effective_period`.
* anticipative: the tail velocities are conjectured from the footstep plan beyond the horizon
  (the ZMP follows the foot centres, sliding in double support); their sum enters as
  s_beyond, a known constant (or, with footsteps as decision variables, linear in them).
"""

import math

import numpy as np

from ismpc_core.errors import ConfigError
from ismpc_core.qp import Constraint, QpContext, VariableLayout


def lambda_of(omega: float, dt: float) -> float:
    """lambda = exp(-w delta), the per-sample decay in eq. (10)."""
    return math.exp(-omega * dt)


class Tail:
    """Conjecture on the ZMP velocities after the horizon."""

    name = 'tail'

    def horizon_weights(self, horizon_steps: int, lam: float) -> np.ndarray:
        """w such that S = w' Xdot_z + s_beyond (see the module docstring)."""
        return lam ** np.arange(horizon_steps)

    def beyond(self, ctx: QpContext, axis: int) -> tuple[np.ndarray | None, float]:
        """(coefficients on the axis's footstep variables or None, constant) of s_beyond."""
        return None, 0.0


class TruncatedTail(Tail):
    """ZMP velocity zero after the horizon (the ZMP stops where the horizon ends)."""

    name = 'truncated'


class PeriodicTail(Tail):
    """Infinite replication of the last gait period of the horizon (the paper's tail).

    Args:
        period_steps: gait period P in samples (two steps), >= 1.
    """

    name = 'periodic'

    def __init__(self, period_steps: int):
        if int(period_steps) < 1:
            raise ConfigError('tail_period', f'must be >= 1 sample, got {period_steps}')
        self.period_steps = int(period_steps)

    def effective_period(self, horizon_steps: int) -> int:
        """P actually used: the gait period, or the horizon if it is shorter."""
        return min(self.period_steps, horizon_steps)

    def horizon_weights(self, horizon_steps: int, lam: float) -> np.ndarray:
        P = self.effective_period(horizon_steps)
        w = lam ** np.arange(horizon_steps)
        w[horizon_steps - P:] /= 1.0 - lam ** P
        return w


class AnticipativeTail(Tail):
    """Tail velocities conjectured from the plan beyond the horizon.

    The controller gives ctx.tail_beyond (axis -> (coeffs, constant)) computed from its
    footstep plan; see `ismpc_core.footsteps.anticipative_tail_terms`.
    """

    name = 'anticipative'

    def beyond(self, ctx: QpContext, axis: int):
        return ctx.tail_beyond(axis)


def make_tail(kind: str, period_steps: int) -> Tail:
    """Tail factory: 'periodic', 'truncated' or 'anticipative'."""
    if kind == 'periodic':
        return PeriodicTail(period_steps)
    if kind == 'truncated':
        return TruncatedTail()
    if kind == 'anticipative':
        return AnticipativeTail()
    raise ConfigError('tail', f'unknown tail {kind!r}; use periodic, truncated or anticipative')


class StabilityConstraint(Constraint):
    """Eq. (14') on both axes: two equality rows over the ZMP velocities (and footsteps).

    Reads ctx.state, shape (3, 2): rows (CoM position, CoM velocity, ZMP), columns (x, y).

    Args:
        omega: LIP frequency [1/s].
        dt: sampling period delta [s].
        horizon_steps: N.
        tail: the tail conjecture.
        u_blocks: layout blocks of the ZMP velocities, per axis.
        f_blocks: layout blocks of the footstep positions per axis (for tails that depend on
            them), or None.
    """

    name = 'stability'

    def __init__(self, omega, dt, horizon_steps, tail: Tail, u_blocks=('ux', 'uy'),
                 f_blocks=None):
        self.omega = float(omega)
        self.lam = lambda_of(omega, dt)
        self.gain = (1.0 - self.lam) / self.omega  # (1 - lambda) / w in (14')
        self.N = int(horizon_steps)
        self.tail = tail
        self.u_blocks = u_blocks
        self.f_blocks = f_blocks
        self.weights = tail.horizon_weights(self.N, self.lam)
        self._last_values = None  # ((weights, coeffs x, coeffs y), values) of values()

    def structure(self, layout: VariableLayout):
        rows, cols = [], []
        self._nf = 0
        for axis, ub in enumerate(self.u_blocks):
            idx = layout.index(ub)
            if idx.size != self.N:
                raise ConfigError('horizon_steps', f'block {ub} has {idx.size} != {self.N}')
            rows.append(np.full(self.N, axis))
            cols.append(idx)
            if self.f_blocks is not None:
                fidx = layout.index(self.f_blocks[axis])
                self._nf = fidx.size
                rows.append(np.full(fidx.size, axis))
                cols.append(fidx)
        return np.concatenate(rows), np.concatenate(cols), 2

    def rhs(self, state) -> np.ndarray:
        """x_c + xdot_c / w - x_z per axis, the right-hand side of (14') [m]."""
        s = np.asarray(state)
        return s[0] + s[1] / self.omega - s[2]

    def _rhs_list(self, state) -> list:
        """rhs() as a list: in Python floats for a float (3, 2) state (the same IEEE
        operations in the same order, a tenth of the calls)."""
        s = np.asarray(state)
        if s.shape != (3, 2) or s.dtype != np.float64:
            return self.rhs(s).tolist()
        (cx, cy), (vx, vy), (zx, zy) = s.tolist()
        w = self.omega
        return [cx + vx / w - zx, cy + vy / w - zy]

    def weights_at(self, ctx: QpContext) -> np.ndarray:
        """Horizon weights w of this tick: ctx.stability_weights when the controller switches
        tails between ticks (a change of values only), else the tail's."""
        weights = ctx.stability_weights
        return self.weights if weights is None else weights

    def values(self, ctx: QpContext):
        rhs = self._rhs_list(ctx.state)
        weights = self.weights_at(ctx)
        beyond = (self.tail.beyond(ctx, 0), self.tail.beyond(ctx, 1))
        for axis in range(2):
            constant = beyond[axis][1]
            if constant != 0.0 or math.copysign(1.0, constant) < 0.0:  # x - (+0.0) is x
                rhs[axis] -= self.gain * constant
        bound = np.array(rhs, dtype=float)
        # the values change only with the weights and footstep coefficients (the same arrays
        # from tick to tick, unless a tail that depends on the footsteps changes them): kept
        # while the very same arrays come back
        sources = (weights, beyond[0][0], beyond[1][0])
        last = self._last_values
        if last is None or sources[0] is not last[0][0] or sources[1] is not last[0][1] \
                or sources[2] is not last[0][2]:
            vals = []
            gw = self.gain * weights
            for axis in range(2):
                vals.append(gw)
                coeffs = beyond[axis][0]
                if self.f_blocks is not None:
                    vals.append(np.zeros(self._nf) if coeffs is None else self.gain * coeffs)
            # (the sources are kept with the values: their ids cannot be reused meanwhile)
            last = self._last_values = (sources, np.concatenate(vals))
        return last[1].copy(), bound, bound.copy()

    def residual(self, ctx: QpContext, x: np.ndarray, layout: VariableLayout) -> float:
        """Worst-axis |lhs - rhs| of (14') for the solution x [m]."""
        worst = 0.0
        # in Python floats past the dot products: the same IEEE operations, fewer calls
        bound = self._rhs_list(ctx.state)
        weights = self.weights_at(ctx)
        for axis, ub in enumerate(self.u_blocks):
            coeffs, constant = self.tail.beyond(ctx, axis)
            # (ndarray.dot: the BLAS dot product that @ calls on two vectors, fewer layers)
            lhs = self.gain * (float(np.asarray(weights).dot(x[layout[ub]])) + constant)
            if self.f_blocks is not None and coeffs is not None:
                lhs += self.gain * float(np.asarray(coeffs).dot(x[layout[self.f_blocks[axis]]]))
            worst = max(worst, abs(lhs - bound[axis]))
        return worst


def stable_divergent_component(zmp_start: float, zmp_velocities, dt: float, omega: float,
                               tail_velocities=()) -> float:
    """x_u* of eq. (14') from explicit ZMP velocities (horizon then tail) [m].

    Args:
        zmp_start: x_z^k [m].
        zmp_velocities: u^k ... u^(k+N-1) [m/s].
        dt: delta [s].
        omega: w [1/s].
        tail_velocities: u^(k+N) ... (finite; zero after) [m/s].
    """
    lam = lambda_of(omega, dt)
    u = np.concatenate([np.asarray(zmp_velocities, float), np.asarray(tail_velocities, float)])
    return zmp_start + (1.0 - lam) / omega * float(lam ** np.arange(u.size) @ u)
