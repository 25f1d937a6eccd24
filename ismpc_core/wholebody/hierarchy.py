"""Task-priority damped least squares with saturation of bounded variables (numpy, LAPACK).

Each priority level k asks J_k u = e_k. Level k is solved in the null space of the levels above
(Siciliano-Slotine recursion):

    u_k = u_{k-1} + (J_k N_{k-1})^#_lambda (e_k - J_k u_{k-1}),
    N_k = N_{k-1} - V_r V_r^T,

where (A)^#_lambda = V diag(s / (s^2 + lambda^2)) U^T is the damped pseudoinverse of
A = U diag(s) V^T (singular values <= rank_tolerance dropped) and V_r are the right singular
vectors with s > rank_tolerance. Because the rows
of J_k N_{k-1} lie in the range of the projector N_{k-1}, N_k is the projector onto
range(N_{k-1}) intersected with null(J_k N_{k-1}): lower levels never disturb higher ones beyond
the damping. Damping keeps u bounded near singularities (a stretched knee).

Bounds lower <= u <= upper (joint position and velocity limits) are enforced level by level as
in "Saturation in the Null Space" (Flacco, De Luca, Khatib 2012), simplified: while a variable
violates its bound, fix the worst one at that bound (its contribution moves to the right-hand
sides) and re-solve, unless that would degrade a higher level, in which case the current level is
scaled down instead. A final clip guarantees feasibility.
"""

from dataclasses import dataclass, field
import functools
import math

import numpy as np
from scipy.linalg import lapack


@dataclass(frozen=True)
class PrioritySolution:
    """Result of :func:`solve_priorities`.

    Attributes:
        u: the solution, within [lower, upper].
        saturated: boolean mask of variables fixed at a bound.
        levels: the levels it solves (what `residuals` is computed from).
    """

    u: np.ndarray
    saturated: np.ndarray
    levels: tuple = field(default=(), repr=False, compare=False)

    @property
    def residuals(self) -> tuple[float, ...]:
        """Per level, ||J_k u - e_k||: computed when asked (the controller never asks)."""
        return tuple(_residuals(self.levels, self.u))


def _level_step(jacobian, target, free, u_fixed, u_free, projector, damping, rank_tolerance):
    """Add one level to a partial solution over the free variables.

    Returns (u_free, kept): the projector of the next level is `projector - kept.T @ kept`,
    left to the caller, which needs it only if a level follows. `free` None means no variable
    is fixed (u_fixed is zero): jacobian @ u_fixed is then +0.0 everywhere and subtracting it
    changes no bit, so it is skipped.
    """
    if free is None:
        # the copy a column selection makes, in its (Fortran) order: the products below round
        # by the memory order of their operands
        jf = jacobian.copy(order='F')
        residual = target - jf @ u_free
    else:
        jf = jacobian[:, free]
        residual = target - jacobian @ u_fixed - jf @ u_free
    projected = jf @ projector
    # A level the ones above leave no freedom (the controller's posture level: the soles, CoM
    # and torso take all 17 columns) adds nothing, and the SVD below would say so: no
    # singular value exceeds the Frobenius norm (LAPACK's are backward stable, to a few ulps),
    # so below half the tolerance none is significant, every gain is 0 and u_free gains
    # exact zeros. Unless the residual is not finite (0 * inf is NaN) or u_free has an exact
    # zero (-0.0 added to 0.0 flips its sign), both left to the full step.
    flat = projected.reshape(-1)
    if (flat.dot(flat) <= 0.25 * rank_tolerance * rank_tolerance
            and math.isfinite(residual.dot(residual)) and u_free.all()):
        return u_free, projected[:0]
    left, singular, right_t = _svd(projected)
    # directions at or below the rank tolerance are numerical noise of the projection:
    # they get no gain (else a tiny damping would amplify them into the higher levels)
    gains = singular / (singular * singular + damping * damping)
    # the usual case, all significant (np.where would copy the same values): the smallest
    # decides for all (a NaN one too: min returns it, and it compares false); none, for a
    # level without rows, is all significant too
    if not singular.size or singular.min() > rank_tolerance:
        return u_free + right_t.T @ (gains * (left.T @ residual)), right_t
    significant = singular > rank_tolerance
    gains = np.where(significant, gains, 0.0)
    u_free = u_free + right_t.T @ (gains * (left.T @ residual))
    return u_free, right_t[significant]


class _Partial:
    """Solution of the first `depth` levels for one saturation set (reused across levels)."""

    def __init__(self, saturated, u_fixed, any_saturated: bool | None = None):
        self.saturated = saturated
        # (`any_saturated`: what saturated.any() is, when the caller knows it)
        self.any_saturated = bool(saturated.any()) if any_saturated is None else any_saturated
        self.free = ~saturated
        self.u_fixed = u_fixed
        n_free = int(np.count_nonzero(self.free)) if self.any_saturated else saturated.size
        self.u_free = np.zeros(n_free)
        self.projector = _identity(n_free)
        self._kept = None  # right singular vectors of the last level, not yet projected out
        self.depth = 0

    def extend(self, levels, depth, damping, rank_tolerance) -> np.ndarray:
        """Solve up to `depth` levels (one level step per missing level); full-size u."""
        free = self.free if self.any_saturated else None
        while self.depth < depth:
            jacobian, target = levels[self.depth]
            if self.u_free.size:
                if self._kept is not None:  # N_k = N_(k-1) - V_r V_r^T
                    self.projector = self.projector - self._kept.T @ self._kept
                self.u_free, self._kept = _level_step(
                    jacobian, target, free, self.u_fixed, self.u_free, self.projector,
                    damping, rank_tolerance)
            self.depth += 1
        if free is None:
            return self.u_free  # (never changed in place: each level step makes a new one)
        u = self.u_fixed.copy()
        u[self.free] = self.u_free
        return u


def _svd(matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """np.linalg.svd(matrix, full_matrices=False): LAPACK's dgesdd, as numpy calls it, but
    called directly, with its workspace sized once per shape (numpy's wrapper and workspace
    query cost a quarter of a level's SVD). It is scipy's OpenBLAS, not numpy's: the factors
    were numpy's to the bit on each of the straight walk's 6069 level SVDs (and the walks
    bit-identical).

    Raises:
        np.linalg.LinAlgError: dgesdd did not converge (as np.linalg.svd raises).
    """
    rows, columns = matrix.shape
    if not rows or not columns:
        return np.linalg.svd(matrix, full_matrices=False)
    left, singular, right_t, info = lapack.dgesdd(
        matrix, compute_uv=1, full_matrices=0, lwork=_svd_workspace(rows, columns))
    if info:
        raise np.linalg.LinAlgError('SVD did not converge')
    # numpy's factors are C arrays; LAPACK's are Fortran ones, and the products that use them
    # round by the memory order of their operands
    return np.ascontiguousarray(left), singular, np.ascontiguousarray(right_t)


@functools.cache
def _svd_workspace(rows: int, columns: int) -> int:
    """dgesdd's optimal workspace size for a (rows, columns) matrix (its own query)."""
    return int(lapack.dgesdd_lwork(rows, columns, compute_uv=1, full_matrices=0)[0])


@functools.cache
def _identity(n: int) -> np.ndarray:
    """np.eye(n), made once per size and read-only: a projector is replaced, never changed
    in place."""
    identity = np.eye(n)
    identity.flags.writeable = False
    return identity


def _residuals(levels, u) -> list[float]:
    # = float(np.linalg.norm(r)), which for a real vector is sqrt(r . r)
    residuals = []
    for jacobian, target in levels:
        r = jacobian @ u - target
        residuals.append(math.sqrt(r.dot(r)))
    return residuals


def solve_priorities(levels: list[tuple[np.ndarray, np.ndarray]], lower: np.ndarray,
                     upper: np.ndarray, damping: float = 1e-3, rank_tolerance: float = 1e-6,
                     residual_tolerance: float = 1e-5) -> PrioritySolution:
    """Solve the prioritised least-squares problem with box bounds.

    Levels are added one at a time. For level k, the levels 1..k are re-solved with the current
    set of saturated variables; while the result violates a bound, the worst variable is fixed at
    that bound, provided this does not worsen any higher level by more than
    `residual_tolerance`. When it would, level k is scaled instead: u = u_{k-1} + alpha
    (u_k - u_{k-1}) with the largest alpha in [0, 1] that keeps the bounds (u_{k-1} is feasible
    and both satisfy the higher levels, so their blend does too), and the levels below it are
    left out this cycle. Saturation never sacrifices a higher-priority task for a lower one.

    Args:
        levels: [(J_k (m_k, n), e_k (m_k,))], highest priority first.
        lower: (n,) lower bounds (-inf for free variables); must satisfy lower <= 0 <= upper so
            that u = 0 is feasible.
        upper: (n,) upper bounds (+inf for free variables).
        damping: lambda of the damped pseudoinverse (units of the singular values).
        rank_tolerance: singular values at or below it are treated as zero.
        residual_tolerance: allowed increase of a higher level's residual norm when saturating
            (units of e).

    Returns:
        The solution with the saturation mask and per-level residual norms.
    """
    n = lower.shape[0]
    partial = _Partial(np.zeros(n, dtype=bool), np.zeros(n), any_saturated=False)
    # The usual case first, no level saturating: the unsaturated solutions of levels 1..k for
    # every k (what the loop below computes level by level until one violates a bound), checked
    # against the bounds at once, as the loop checks each; the loop starts at the first level
    # that violates them, with the solutions above it accepted.
    candidates = [partial.extend(levels, k + 1, damping, rank_tolerance)
                  for k in range(len(levels))]
    first = len(levels)
    if candidates:
        stacked = np.array(candidates)
        # per level max(over.max(), under.max()) (NaN included) of the loop's test
        within = np.maximum(stacked - upper, lower - stacked).max(axis=1) <= 1e-12
        if not within.all():
            first = int(within.argmin())
    u = candidates[first - 1] if first else np.zeros(n)  # feasible solution of those accepted
    scaled = False
    for k in range(first, len(levels)):
        if scaled:
            break  # a scaled level used the last freedom the bounds leave: lower levels wait
        before = None  # the higher levels' residuals at u, needed only to judge a saturation
        candidate = candidates[k] if k == first else None  # (the partial is deeper already)
        while True:
            if candidate is None:
                candidate = partial.extend(levels, k + 1, damping, rank_tolerance)
            saturated = partial.saturated
            if partial.any_saturated:
                over = np.where(saturated, 0.0, candidate - upper)
                under = np.where(saturated, 0.0, lower - candidate)
            else:  # (np.where with an all-false mask: the same values)
                over, under = candidate - upper, lower - candidate
                # within the bounds (and no NaN): what the test below concludes, in two calls
                if over.max() <= 1e-12 and under.max() <= 1e-12:
                    u = candidate
                    break
            j_over, j_under = int(over.argmax()), int(under.argmax())
            if max(over[j_over], under[j_under]) <= 1e-12:
                u = candidate
                break
            worst, bound = (j_over, upper[j_over]) if over[j_over] >= under[j_under] else (
                j_under, lower[j_under])
            trial_saturated = saturated.copy()
            trial_saturated[worst] = True
            trial_fixed = partial.u_fixed.copy()
            trial_fixed[worst] = bound
            trial = _Partial(trial_saturated, trial_fixed)
            after = _residuals(levels[:k], trial.extend(levels, k + 1, damping, rank_tolerance))
            if before is None:
                before = _residuals(levels[:k], u)
            if all(a <= b + residual_tolerance for a, b in zip(after, before)):
                partial, candidate = trial, None
                continue
            u = u + _max_step(u, candidate - u, lower, upper) * (candidate - u)
            scaled = True
            break
    u = np.clip(u, lower, upper)
    return PrioritySolution(u, partial.saturated.copy(), tuple(levels))


def _max_step(u: np.ndarray, direction: np.ndarray, lower: np.ndarray, upper: np.ndarray
              ) -> float:
    """Largest alpha in [0, 1] with lower <= u + alpha direction <= upper (u feasible)."""
    alpha = 1.0
    with np.errstate(divide='ignore', invalid='ignore'):
        up = np.where(direction > 0.0, (upper - u) / direction, np.inf)
        down = np.where(direction < 0.0, (lower - u) / direction, np.inf)
    alpha = min(alpha, float(np.min(up)), float(np.min(down)))
    return max(alpha, 0.0)
