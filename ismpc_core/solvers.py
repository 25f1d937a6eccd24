"""QP solvers behind one small interface (OSQP is the default and the only required one).

A solver solves  min 1/2 x'Px + q'x  s.t.  l <= Ax <= u  with P upper-triangular CSC. It is set up
once with the sparsity pattern and then updated in place (values only) every tick.
"""

import copy
from dataclasses import dataclass
import enum
import time
import types

import numpy as np
import scipy.sparse as sp

from ismpc_core.errors import ConfigError, QpDataError


class SolveStatus(enum.IntEnum):
    """Solver-independent outcome of one solve."""

    SOLVED = 0
    INACCURATE = 1
    INFEASIBLE = 2
    FAILED = 3
    REJECTED = 4   # the solver refused the data (setup or update): nothing was solved


@dataclass
class SolverResult:
    """Outcome of one solve.

    Attributes:
        x: primal solution (None unless SOLVED or INACCURATE).
        status: outcome.
        iterations: solver iterations.
        solve_time: solver time, setup/update excluded [s].
        objective: 1/2 x'Px + q'x (nan when no solution).
        detail: the solver's own status text.
    """

    x: np.ndarray | None
    status: SolveStatus
    iterations: int
    solve_time: float
    objective: float
    detail: str = ''


class _CopiedBeforeSetup:
    """deepcopy for the solvers that keep their solver's module (and, once set up, its
    compiled solver): the copy shares the module and deep-copies the rest.

    `GaitPlanner(solver=...)` copies the solver it is given for its recovery QP before either
    is set up; without this, copying the module raised TypeError ("cannot pickle 'module'
    object"), so none of these solvers could be given to the planner. A solver that is set up
    holds compiled state that cannot be copied: that is refused with a TypeError that says so.
    """

    _compiled = ('_solver',)   # attributes that hold compiled state once set up

    def __deepcopy__(self, memo):
        held = [name for name in self._compiled if getattr(self, name, None) is not None]
        if held:
            raise TypeError(f'{type(self).__name__} is set up (its compiled solver cannot be '
                            f'copied): copy it before its setup')
        clone = object.__new__(type(self))
        memo[id(self)] = clone
        for key, value in self.__dict__.items():
            clone.__dict__[key] = value if isinstance(value, types.ModuleType) else \
                copy.deepcopy(value, memo)
        return clone


@dataclass(frozen=True)
class OsqpSettings:
    """OSQP settings used by ismpc (see the OSQP docs for their meaning)."""

    eps_abs: float = 1e-5
    eps_rel: float = 1e-5
    max_iter: int = 4000
    polish: bool = False
    adaptive_rho: bool = True
    check_termination: int = 5
    warm_start: bool = True
    scaling: int = 0
    rho: float = 0.1

    def __post_init__(self):
        for name in ('eps_abs', 'eps_rel'):
            value = getattr(self, name)
            if not (0.0 < value < 1.0):
                raise ConfigError(f'osqp.{name}', f'must be in (0, 1), got {value}')
        if self.max_iter < 1:
            raise ConfigError('osqp.max_iter', f'must be >= 1, got {self.max_iter}')


class OsqpSolver(_CopiedBeforeSetup):
    """OSQP with a fixed sparsity pattern, in-place updates and warm starts.

    Data OSQP would refuse is refused here first, with `QpDataError`, and OSQP's own exit code
    of every update is checked (the Python wrapper of OSQP 1.x drops it, and a refused update
    leaves the previous problem in place: solving it would return the previous tick's solution
    as if it were this one's). After a refusal, `solve` returns `SolveStatus.REJECTED` until a
    later update is accepted, and that update sets the problem up afresh (the refused call may
    have changed part of OSQP's data).
    """

    name = 'osqp'
    _compiled = ('_solver', '_core')

    def __init__(self, settings: OsqpSettings | None = None):
        import osqp  # noqa: PLC0415 (kept local so the module imports without osqp)

        self._osqp = osqp
        self._v1 = int(str(osqp.__version__).split('.')[0]) >= 1
        self.settings = settings or OsqpSettings()
        self._solver = None
        self._core = None      # OSQP 1.x's compiled solver, called directly (return codes)
        self._x = None
        self._y = None
        self._P = None         # the pattern and last accepted values (to set up afresh)
        self._A = None
        self._rejected = None  # why the last setup/update was refused (None: accepted)
        # wall clock of OSQP's own update calls in the last update() [s] (vectors, and with
        # matrix values the KKT refactorisation), for benchmarks; nan when none ran
        self.update_time = float('nan')
        self._infinity = 1e30  # OSQP_INFTY: OSQP clips the bounds to +-this

    def _options(self) -> dict:
        s = self.settings
        options = dict(eps_abs=s.eps_abs, eps_rel=s.eps_rel, max_iter=s.max_iter,
                       adaptive_rho=s.adaptive_rho,
                       check_termination=s.check_termination, scaling=s.scaling, rho=s.rho,
                       verbose=False)
        # OSQP 1.x renamed warm_start/polish -> warm_starting/polishing; 0.6 knows the old ones
        options['warm_starting' if self._v1 else 'warm_start'] = s.warm_start
        options['polishing' if self._v1 else 'polish'] = s.polish
        return options

    def _reject(self, code: int, detail: str):
        """Record a refusal: no solution until an accepted update (which sets up afresh)."""
        self._rejected = detail
        self._solver = self._core = None
        self._x = self._y = None
        raise QpDataError(self.name, code, detail)

    def _bounds(self, q, lower, upper, Px, Ax, checked_finite=False):
        """The bounds clipped to +-OSQP_INFTY as OSQP does, after checking what it would refuse.

        With `checked_finite` the caller has checked q and the matrix values: only the bounds
        are checked.

        Raises:
            QpDataError: non-finite q or matrix values, NaN bounds, or lower > upper after the
                clipping (a bound beyond 1e30 on the wrong side, e.g. a state of 1e295 m).
        """
        lo = np.maximum(lower, -self._infinity)
        up = np.minimum(upper, self._infinity)
        try:
            if checked_finite:
                check_bounds(self.name, lo, up)
            else:
                check_data(self.name, q, lo, up, Px, Ax)
        except QpDataError as exc:
            self._reject(0, f'{exc.detail} (OSQP clips the bounds to +-{self._infinity:g})')
        return lo, up

    def setup(self, P: sp.csc_matrix, q, A: sp.csc_matrix, lower, upper) -> None:
        """Set the problem up once; P upper-triangular CSC, explicit zeros kept.

        Raises:
            QpDataError: data OSQP refuses (see `_bounds`; OSQP's own refusals too).
        """
        q = np.asarray(q, float)
        lo, up = self._bounds(q, np.asarray(lower, float), np.asarray(upper, float),
                              P.data, A.data)
        self._P, self._A = P.copy(), A.copy()
        solver = self._osqp.OSQP()
        try:
            solver.setup(P=P, q=q, A=A, l=lo, u=up, **self._options())
        except Exception as exc:  # noqa: BLE001 - OSQP raises ValueError or OSQPException(code)
            code = exc.args[0] if exc.args and isinstance(exc.args[0], int) else 0
            self._reject(code, f'setup refused: {type(exc).__name__}: {exc}')
        self._solver = solver
        self._core = getattr(solver, '_solver', None) if self._v1 else None
        if self._core is not None and not hasattr(self._core, 'update_data_vec'):
            self._core = None
        self._rejected = None

    # update() takes checked_finite and kept_values (QpAssembler passes them when the solver
    # says so here)
    accepts_checked_finite = True
    accepts_kept_values = True

    def update(self, q, lower, upper, Px=None, Ax=None, checked_finite=False,
               kept_values=False) -> None:
        """Update vectors and (optionally) matrix values, keeping the pattern.

        Args:
            q, lower, upper: the vectors.
            Px, Ax: new matrix values (None: unchanged).
            checked_finite: the caller has already checked that q, Px and Ax are finite (the
                assembler does, every tick): only the bounds are checked again.
            kept_values: Px and Ax are float arrays the caller never writes again: kept as
                they are (for a later setup afresh) instead of copied.

        Raises:
            QpDataError: the data is refused (by the checks of `_bounds` or by OSQP's exit
                code); the solver then reports REJECTED until an update is accepted.
        """
        self.update_time = float('nan')
        q = np.asarray(q, float)
        lo, up = self._bounds(q, np.asarray(lower, float), np.asarray(upper, float), Px, Ax,
                              checked_finite)
        if Px is not None:
            self._P.data = Px if kept_values else np.array(Px, dtype=float)
        if Ax is not None:
            self._A.data = Ax if kept_values else np.array(Ax, dtype=float)
        if self._solver is None:
            # after a refusal: set up afresh from the pattern and the last accepted values
            self.setup(self._P, q, self._A, lo, up)
            return
        if self._core is None:  # OSQP 0.6: its update raises on bad data
            kwargs = {'q': q, 'l': lo, 'u': up}
            if Px is not None:
                kwargs['Px'] = Px
            if Ax is not None:
                kwargs['Ax'] = Ax
            start = time.perf_counter()
            try:
                self._solver.update(**kwargs)
            except (ValueError, RuntimeError) as exc:
                self._reject(0, f'update refused: {exc}')
            self.update_time = time.perf_counter() - start
            return
        start = time.perf_counter()
        code = self._core.update_data_vec(q=q, l=lo, u=up)
        if code:
            self._reject(int(code), 'update of q, l, u refused')
        if Px is not None or Ax is not None:
            code = self._core.update_data_mat(P_x=Px, P_i=None, A_x=Ax, A_i=None)
            if code:
                self._reject(int(code), 'update of the matrix values refused (KKT matrix '
                                        'not quasi-definite: P not convex?)')
        self.update_time = time.perf_counter() - start

    def solve(self) -> SolverResult:
        """Solve, warm-started from the previous solution when there is one.

        Returns REJECTED (no solution) when the last setup or update was refused.
        """
        if self._solver is None:
            detail = self._rejected or 'not set up'
            return SolverResult(None, SolveStatus.REJECTED, 0, 0.0, float('nan'), detail)
        if self._x is not None and self.settings.warm_start:
            (self._core or self._solver).warm_start(self._x, self._y)
        start = time.perf_counter()
        if self._core is not None:
            # the compiled solver directly: the wrapper's result namespace costs ~10 us a tick
            self._core.solve()
            elapsed = time.perf_counter() - start
            info = self._core.info
            solution = self._core.solution
            res_x, res_y = solution.x, solution.y
        else:
            res = self._solver.solve(raise_error=False) if self._v1 else self._solver.solve()
            elapsed = time.perf_counter() - start
            info, res_x, res_y = res.info, res.x, res.y
        status_val = int(info.status_val)
        detail = str(info.status)
        # OSQP codes (0.6 and 1.x agree): 1 solved, 2 solved inaccurate, 3/4 primal infeasible,
        # 5/6 dual infeasible, -2 (0.6) / 7 (1.x) max iterations, others: failure.
        finite = res_x is not None and all_finite(res_x)
        solved = status_val == 1 and finite
        # Reaching max_iter counts as a (reduced-accuracy) solution only when the iterate is
        # nearly primal feasible (residual under 1 mm); otherwise it is a failure.
        inaccurate = not solved and finite and (status_val == 2 or (
            'max' in detail.lower()
            and float(getattr(info, 'prim_res', getattr(info, 'pri_res', np.inf))) <= 1e-3))
        if solved or inaccurate:
            # OSQP 1.x hands out fresh arrays (they own their data); 0.6 views its own
            x = res_x if self._core is not None else np.array(res_x)
            self._x = x
            self._y = res_y if self._core is not None else np.array(res_y)
            status = SolveStatus.SOLVED if solved else SolveStatus.INACCURATE
            objective = float(info.obj_val)
        else:
            x = None
            self._x = None
            self._y = None
            infeasible = 'infeasible' in detail.lower()
            status = SolveStatus.INFEASIBLE if infeasible else SolveStatus.FAILED
            objective = float('nan')
        return SolverResult(x, status, int(info.iter), elapsed, objective, detail)

    def shift_warm_start(self, x_index: np.ndarray, y_index: np.ndarray) -> None:
        """Permute the stored warm start (primal by x_index, dual by y_index)."""
        if self._x is not None:
            self._x = self._x[x_index]
            self._y = self._y[y_index]

    def forget_warm_start(self) -> None:
        """Drop the stored warm start (after a jump in the problem, e.g. a reset)."""
        self._x = None
        self._y = None


class ClarabelSolver(_CopiedBeforeSetup):
    """Clarabel (interior point), optional: a cross-check for OSQP, like the paper's quadprog.

    Clarabel solves min 1/2 x'Px + q'x s.t. Ax + s = b, s in K. Rows with l == u become the
    zero cone; the others become A x <= u and -A x <= -l in the non-negative cone (infinite
    sides dropped). The problem is rebuilt every solve (no warm start): it is the reference,
    not the fast path.
    """

    name = 'clarabel'

    def __init__(self, tol: float = 1e-9):
        import clarabel  # noqa: PLC0415 (optional dependency)

        self._clarabel = clarabel
        self.tol = tol
        self._P = self._A = None
        self._rejected = None

    def setup(self, P, q, A, lower, upper) -> None:
        """Keep the problem (Clarabel is set up at every solve).

        Raises:
            QpDataError: unusable data (see `check_data`).
        """
        self._P, self._A = P.copy(), A.copy()
        self.update(q, lower, upper, Px=P.data, Ax=A.data)

    def update(self, q, lower, upper, Px=None, Ax=None) -> None:
        """Replace vectors and (optionally) matrix values.

        Raises:
            QpDataError: unusable data; `solve` then reports REJECTED until an update is
                accepted.
        """
        q, lower, upper = (np.asarray(v, dtype=float) for v in (q, lower, upper))
        self._rejected = None
        try:
            check_data(self.name, q, lower, upper, Px, Ax)
        except QpDataError as exc:
            self._rejected = exc.detail
            raise
        if Px is not None:
            self._P.data = np.array(Px, dtype=float)
        if Ax is not None:
            self._A.data = np.array(Ax, dtype=float)
        self._q, self._l, self._u = q, lower, upper

    def solve(self) -> SolverResult:
        """Solve from scratch (REJECTED, no solution, after a refused update)."""
        if self._rejected is not None or self._P is None:
            return SolverResult(None, SolveStatus.REJECTED, 0, 0.0, float('nan'),
                                self._rejected or 'not set up')
        cl = self._clarabel
        A = self._A.tocsr()
        eq = np.isclose(self._l, self._u, rtol=0.0, atol=1e-12)
        up = ~eq & np.isfinite(self._u) & (self._u < 1e19)
        lo = ~eq & np.isfinite(self._l) & (self._l > -1e19)
        blocks = [A[eq], A[up], -A[lo]]
        b = np.concatenate([self._u[eq], self._u[up], -self._l[lo]])
        A_all = sp.vstack(blocks, format='csc')
        cones = [cl.ZeroConeT(int(eq.sum())), cl.NonnegativeConeT(int(up.sum() + lo.sum()))]
        settings = cl.DefaultSettings()
        settings.verbose = False
        settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = self.tol
        start = time.perf_counter()
        sol = cl.DefaultSolver(sp.triu(self._P, format='csc'), self._q, A_all, b, cones,
                               settings).solve()
        elapsed = time.perf_counter() - start
        text = str(sol.status)
        if text.endswith('Solved') or text.endswith('AlmostSolved'):
            status = SolveStatus.SOLVED if text.endswith('.Solved') or text == 'Solved' \
                else SolveStatus.INACCURATE
            return SolverResult(np.array(sol.x), status, int(sol.iterations), elapsed,
                                float(sol.obj_val), text)
        status = SolveStatus.INFEASIBLE if 'Infeasible' in text else SolveStatus.FAILED
        return SolverResult(None, status, int(sol.iterations), elapsed, float('nan'), text)


def all_finite(values) -> bool:
    """True when every entry of a float array is finite."""
    # (count_nonzero: the same answer as .all(), at half the cost on the tick's arrays)
    finite = np.isfinite(values)
    return np.count_nonzero(finite) == finite.size


def all_true(flags) -> bool:
    """True when every entry of a boolean array is True (`.all()`, at half the cost)."""
    return np.count_nonzero(flags) == flags.size


def any_nan(values) -> bool:
    """True when an entry of a float array is NaN."""
    return np.count_nonzero(np.isnan(values)) > 0


def check_data(name: str, q, lower, upper, Px=None, Ax=None) -> None:
    """Refuse QP data no solver can use: non-finite q or matrix values, NaN or crossed bounds.

    Raises:
        QpDataError: names the first bad entry.
    """
    if not all_finite(q):
        raise QpDataError(name, 0, 'q is not finite')
    for label, values in (('P', Px), ('A', Ax)):
        if values is not None and not all_finite(values):
            raise QpDataError(name, 0, f'the values of {label} are not finite')
    check_bounds(name, lower, upper)


def check_bounds(name: str, lower, upper) -> None:
    """Refuse NaN or crossed bounds.

    Raises:
        QpDataError: names the first bad row.
    """
    if all_true(lower <= upper):  # NaN compares False
        return
    bad = ~(lower <= upper)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise QpDataError(name, 0, f'bounds of row {i} are [{lower[i]:.4g}, {upper[i]:.4g}]')


class PiqpSolver(_CopiedBeforeSetup):
    """PIQP (proximal interior point), optional: the solver of the paper's lab's IS-MPC code.

    PIQP solves  min 1/2 x'Px + c'x  s.t.  Ax = b,  h_l <= Gx <= h_u.  The rows of our
    l <= Ax <= u with l == u are its equalities, the others its G. That split is made at setup
    with index maps into A's data (built once), so an update only gathers values; when a row
    changes kind (a footstep slot falls out of use: its bounds become 0 = 0) the problem is set
    up afresh. An interior-point method has no use for a warm start; it does not take one.

    Args:
        eps_abs: absolute tolerance (PIQP's eps_abs).
        eps_rel: relative tolerance (PIQP's eps_rel).
        max_iter: iteration limit.
    """

    name = 'piqp'

    def __init__(self, eps_abs: float = 1e-6, eps_rel: float = 1e-6, max_iter: int = 250):
        import piqp  # noqa: PLC0415 (optional dependency: pip install 'ismpc[solvers]')

        for field_name, value in (('eps_abs', eps_abs), ('eps_rel', eps_rel)):
            if not (0.0 < value < 1.0):
                raise ConfigError(f'piqp.{field_name}', f'must be in (0, 1), got {value}')
        if max_iter < 1:
            raise ConfigError('piqp.max_iter', f'must be >= 1, got {max_iter}')
        self._piqp = piqp
        self.eps_abs, self.eps_rel, self.max_iter = eps_abs, eps_rel, int(max_iter)
        self._solver = None
        self._P = self._A = None
        self._eq = None
        self._rejected = None

    def _split(self, A: sp.csc_matrix, eq: np.ndarray):
        """A[eq] and A[~eq] with the maps from A's data slots to theirs."""
        marker = A.copy()
        marker.data = np.arange(1, A.nnz + 1, dtype=float)  # +1: no explicit zero is dropped
        parts = []
        for rows in (eq, ~eq):
            block = marker[np.flatnonzero(rows)].tocsc()
            block.sort_indices()
            slots = block.data.astype(np.int64) - 1
            block.data = A.data[slots]
            parts.append((block, slots))
        return parts

    def _setup(self, q, lower, upper) -> None:
        piqp = self._piqp
        eq = lower == upper
        (self._A_eq, self._eq_slots), (self._G, self._in_slots) = self._split(self._A, eq)
        self._eq = eq
        solver = piqp.SparseSolver()
        settings = solver.settings
        settings.eps_abs, settings.eps_rel = self.eps_abs, self.eps_rel
        settings.max_iter = self.max_iter
        settings.verbose = False
        try:
            solver.setup(self._P, q, self._A_eq, upper[eq], self._G, lower[~eq], upper[~eq])
        except Exception as exc:  # noqa: BLE001 - PIQP raises ValueError/RuntimeError
            self._solver = None
            self._rejected = f'setup refused: {type(exc).__name__}: {exc}'
            raise QpDataError(self.name, 0, self._rejected) from exc
        self._solver = solver
        self._rejected = None

    def setup(self, P, q, A, lower, upper) -> None:
        """Set the problem up; P upper-triangular CSC, explicit zeros kept.

        Raises:
            QpDataError: unusable data (see `check_data`).
        """
        q, lower, upper = (np.asarray(v, dtype=float) for v in (q, lower, upper))
        self._P, self._A = P.copy(), A.copy()
        self._guard(q, lower, upper, P.data, A.data)
        self._setup(q, lower, upper)

    def _guard(self, q, lower, upper, Px, Ax):
        try:
            check_data(self.name, q, lower, upper, Px, Ax)
        except QpDataError as exc:
            self._solver = None
            self._rejected = exc.detail
            raise

    def update(self, q, lower, upper, Px=None, Ax=None) -> None:
        """Update vectors and matrix values (same pattern).

        Raises:
            QpDataError: unusable data; `solve` then reports REJECTED until an update is
                accepted.
        """
        q, lower, upper = (np.asarray(v, dtype=float) for v in (q, lower, upper))
        self._guard(q, lower, upper, Px, Ax)
        if Px is not None:
            self._P.data = np.array(Px, dtype=float)
        if Ax is not None:
            self._A.data = np.array(Ax, dtype=float)
        eq = lower == upper
        if self._solver is None or not np.array_equal(eq, self._eq):
            self._setup(q, lower, upper)
            return
        kwargs = {'c': q, 'b': upper[eq], 'h_l': lower[~eq], 'h_u': upper[~eq]}
        if Px is not None:
            kwargs['P'] = self._P
        if Ax is not None:
            self._A_eq.data = self._A.data[self._eq_slots]
            self._G.data = self._A.data[self._in_slots]
            kwargs['A'], kwargs['G'] = self._A_eq, self._G
        try:
            self._solver.update(**kwargs)
        except Exception as exc:  # noqa: BLE001
            self._solver = None
            self._rejected = f'update refused: {type(exc).__name__}: {exc}'
            raise QpDataError(self.name, 0, self._rejected) from exc

    def solve(self) -> SolverResult:
        """Solve (REJECTED, no solution, when the last setup or update was refused)."""
        if self._solver is None:
            return SolverResult(None, SolveStatus.REJECTED, 0, 0.0, float('nan'),
                                self._rejected or 'not set up')
        piqp = self._piqp
        start = time.perf_counter()
        status = self._solver.solve()
        elapsed = time.perf_counter() - start
        info = self._solver.result.info
        text = str(status)
        if status == piqp.PIQP_SOLVED:
            x = np.array(self._solver.result.x)
            if np.isfinite(x).all():
                return SolverResult(x, SolveStatus.SOLVED, int(info.iter), elapsed,
                                    float(info.primal_obj), text)
        infeasible = status in (piqp.PIQP_PRIMAL_INFEASIBLE, piqp.PIQP_DUAL_INFEASIBLE)
        return SolverResult(None, SolveStatus.INFEASIBLE if infeasible else SolveStatus.FAILED,
                            int(info.iter), elapsed, float('nan'), text)


SOLVER_NAMES = ('osqp', 'clarabel', 'piqp')


def available_solvers() -> list[str]:
    """Names of the solvers importable here."""
    names = []
    for name in SOLVER_NAMES:
        try:
            make_solver(name)
        except ImportError:
            continue
        names.append(name)
    return names


def make_solver(name: str = 'osqp', **settings):
    """Solver factory: 'osqp' (default), 'clarabel' or 'piqp' (optional imports).

    Raises:
        ConfigError: unknown name.
        ImportError: the solver's package is not installed.
    """
    if name == 'osqp':
        return OsqpSolver(OsqpSettings(**settings))
    if name == 'clarabel':
        return ClarabelSolver(**settings)
    if name == 'piqp':
        return PiqpSolver(**settings)
    raise ConfigError('solver', f'unknown QP solver {name!r}; use one of {SOLVER_NAMES}')
