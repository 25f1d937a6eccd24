"""`ismpc bench [--json FILE]`: per-tick time of the MPC schemes (a benchmark, not a test).

A tick is build + solve + extract for both axes, i.e. everything `IsMpc.step` does, on the
closed-loop LIP walking the Sect. IV footsteps ('planner': GaitPlanner.step, footsteps and
orientation, walking and turning). Each case runs --rounds times and the round with the lowest
p50 is kept. Prints wall-clock p50/p99 per scheme and horizon, the same percentiles of the
process CPU time of each tick (`cpu`), which are what a busy machine does not inflate, the
solver's own time and the ratio tick p50 / solve p50 (both from the same round), and per scheme
the slope of tick p50 over N (least squares) with the ratio of the longest to the shortest
horizon's tick against the ratio of the horizons (linear cost: equal).

`--backends` compares QP formulations and solvers on the same problems: the planner's QPs of
one closed loop per horizon are recorded (as given to the solver) and replayed through
`ismpc_core.solvers` on sparse OSQP (the planner's settings, and at eps 1e-6, for an accuracy
comparable with PIQP's), sparse PIQP, and OSQP on the condensed
(dense) formulation, in which the ZMP samples and the mean velocity are eliminated through
their equalities (x = T y + t; Hessian T'PT, constraints A T, dense). Each replay is timed per
QP (update + solve, plus the condensing for the dense one) and its ZMP samples are
compared with Clarabel at tolerance 1e-9 on the same QP (`err` [m]; the footsteps are left out
of it: at the default footstep_weight 0 they are not unique at the optimum).

`--parts` times each piece of a steady walking planner tick (ismpc_ros.commands.bench_parts).

The solve time is the wall clock around OSQP's compiled solve call alone (not OSQP's own
info.solve_time, and not the update before it, whose matrix part refactors the KKT system);
the tick is everything `step()` does, that update included. Beside them, `osqp upd p50` is
the wall clock of OSQP's own update calls in the tick (`OsqpSolver.update_time`: the vectors,
and when matrix values changed, as the planner's A does every tick, the KKT refactorisation):
compiled solver work that tick/solve counts as tick, not solve.

--json writes {"ticks": [{"scheme", "horizon_steps", "p50", "p99", "cpu_p50", "cpu_p99",
"solve_p50", "tick_over_solve", "osqp_update_p50", ...}, ...], "slopes": [...], "backends": [...],
"parts": [...]}.
"""

import json
import os
from pathlib import Path
import platform
import time

import numpy as np
import scipy.sparse as sp

from ismpc_core.baselines.standard import StandardMpc
from ismpc_core.errors import IsmpcError
from ismpc_core.footsteps import evenly_spaced_plan
from ismpc_core.mpc import IsMpc, IsMpcConfig
from ismpc_core.types import PlannerObservation
from ismpc_ros.commands import integer
from ismpc_ros.commands.bench_parts import planner_reference, print_parts
from ismpc_ros.runs.directory import Output

MAX_HORIZON = 2000  # [samples] 20 s of horizon: the QP grows with it (100 is 1 s)
PLANNER_MAX_HORIZON = 1000  # [samples] the gait planner's longest (its horizon_duration 10 s)

NAME = 'bench'
HELP = 'per-tick time of the MPC schemes (p50/p99) for several horizons'


def add_arguments(parser):
    parser.add_argument('--json', metavar='FILE', type=Path,
                        help='also write the numbers as JSON')
    parser.add_argument('--overwrite', action='store_true',
                        help='replace a --json FILE that a previous bench wrote')
    parser.add_argument('--horizons', type=integer(1, MAX_HORIZON, ' samples'), nargs='+',
                        default=[60, 100, 150, 200],
                        help='horizon lengths in samples')
    parser.add_argument('--ticks', type=integer(1, 10**6), default=600,
                        help='measured ticks per case')
    parser.add_argument('--warmup', type=integer(0, 10**6), default=100,
                        help='ticks before measuring')
    parser.add_argument('--rounds', type=integer(1, 1000), default=3,
                        help='repeat each case and keep the round with the lowest p50 (this '
                             'shared VM runs up to ~1.7x slower for minutes at a time)')
    parser.add_argument('--schemes', nargs='*', default=['ismpc', 'planner'],
                        choices=['ismpc', 'standard', 'planner'],
                        help='ismpc = assigned footsteps (Sect. III); planner = gait planner '
                             'with footsteps and orientation (Sect. V); standard = jerk MPC '
                             '(none: only --backends)')
    parser.add_argument('--backends', action='store_true',
                        help="also replay the planner's QPs on sparse OSQP, sparse PIQP and "
                             'condensed (dense) OSQP, against Clarabel at 1e-9')
    parser.add_argument('--replay-ticks', type=integer(1, 10**5), default=150,
                        help='QPs replayed per horizon and backend (with --backends)')
    parser.add_argument('--parts', action='store_true',
                        help='also time each piece of a planner tick (min over repeats: '
                             'where the non-solve time goes)')


def assigned_plan(ticks: int, warmup: int, horizon_steps: int = 0):
    """The footsteps the IS-MPC loop walks: evenly spaced (Sect. IV), enough for every tick
    and the horizon beyond the last (0.3 s steps)."""
    return evenly_spaced_plan(int((ticks + warmup + horizon_steps) * 0.01 / 0.3) + 10,
                              start_time=0.3)


def _bench_assigned(scheme, horizon_steps, ticks, warmup):
    config = IsMpcConfig(horizon_duration=horizon_steps * 0.01)
    plan = assigned_plan(ticks, warmup, horizon_steps)
    mpc = (IsMpc if scheme == 'ismpc' else StandardMpc)(config, plan)
    state = np.zeros((3, 2))
    tick, solve, iters, cpu, update = [], [], [], [], []
    for k in range(ticks + warmup):
        start, cpu_start = time.perf_counter(), time.process_time()
        step = mpc.step(state, k * 0.01)
        elapsed = time.perf_counter() - start
        cpu_elapsed = time.process_time() - cpu_start
        if step.control is None:
            # the scheme failed (the standard MPC at short horizons): time what ran until then
            print(f'  {scheme} N={horizon_steps}: QP failed at tick {k} ({step.status.name}); '
                  f'timing the ticks before it')
            break
        state = mpc.advance(state, step.control)
        if k >= warmup:
            tick.append(elapsed)
            cpu.append(cpu_elapsed)
            solve.append(step.solve_time)
            iters.append(step.iterations)
            update.append(_update_time(mpc.qp.solver))
    return tick, solve, iters, cpu, update


def planner_config(horizon_steps: int):
    """The benchmarks' gait planner at a horizon: the defaults (the paper's timing), with the
    velocity average (nu of cost (15), one 60-sample gait period) cut to the horizon below 60
    samples, as the robot's 50-sample horizon has it (config/gait_planner.yaml)."""
    from ismpc_core.planner import GaitPlannerConfig  # noqa: PLC0415

    return GaitPlannerConfig(horizon_duration=horizon_steps * 0.01,
                             velocity_average_samples=min(60, horizon_steps))


def _bench_planner(horizon_steps, ticks, warmup):
    from ismpc_core.planner import GaitPlanner  # noqa: PLC0415

    config = planner_config(horizon_steps)
    planner = GaitPlanner(config)
    planner.reset(0.0, np.zeros(2))
    tick, solve, iters, cpu, update = [], [], [], [], []
    com, vel = np.zeros(2), np.zeros(2)
    for k in range(ticks + warmup):
        t = k * 0.01
        ref = planner_reference(k)
        start, cpu_start = time.perf_counter(), time.process_time()
        out = planner.step(PlannerObservation(com, vel), ref, t)
        elapsed = time.perf_counter() - start
        cpu_elapsed = time.process_time() - cpu_start
        com, vel = out.com_position[:2], out.com_velocity[:2]
        if k >= warmup:
            tick.append(elapsed)
            cpu.append(cpu_elapsed)
            solve.append(out.solve_time)
            iters.append(out.iterations)
            update.append(_update_time(planner.qp.solver))
    return tick, solve, iters, cpu, update


def _update_time(solver) -> float:
    """OSQP's own update calls of the last tick [s] (vectors, and the refactorisation when
    matrix values changed); nan for solvers that do not report it."""
    return float(getattr(solver, 'update_time', float('nan')))


def _planner_qps(horizon_steps, ticks):
    """The nominal QPs of a planner closed loop, as given to the solver, and the planner."""
    from ismpc_core.planner import GaitPlanner  # noqa: PLC0415

    planner = GaitPlanner(planner_config(horizon_steps))
    planner.reset(0.0, np.zeros(2))
    com, vel = np.zeros(2), np.zeros(2)
    qps = []
    for k in range(ticks + 60):
        out = planner.step(PlannerObservation(com, vel), planner_reference(k), k * 0.01)
        com, vel = out.com_position[:2], out.com_velocity[:2]
        if k >= 60 and out.status.name == 'OK':
            qps.append(planner.qp.matrices(scaled=True))
    return qps, planner


class _Condensed:
    """The condensed (dense) form of the planner's QP: the equality-defined variables out.

    The rows of `eliminate` (ZMP integration, mean velocity) define the columns `dependent`
    (ZMP samples, v) from the others y (ZMP velocities, footsteps): A_ee x_e + A_ey y = b, so
    x = T y + t with T = [I; -A_ee^-1 A_ey] (constant: those rows have constant values) and
    t = [0; A_ee^-1 b]. The QP in y: P_c = T'PT, q_c = T'(P t + q), rows A_r T with bounds
    shifted by A_r t, for the remaining rows A_r. P_c and A_r T are dense.
    """

    def __init__(self, qp, P, A):
        layout = qp.layout
        dep = np.concatenate([layout.index(b) for b in ('zx', 'zy', 'v')])
        keep = np.setdiff1d(np.arange(layout.size), dep)
        eq_rows = np.concatenate([np.arange(qp.rows[name].start, qp.rows[name].stop)
                                  for name in ('zmp_integration', 'velocity_average')])
        self.rest = np.setdiff1d(np.arange(A.shape[0]), eq_rows)
        Ad = A.toarray()
        self.eq_rows, self.dep, self.keep = eq_rows, dep, keep
        self.inv_ee = np.linalg.inv(Ad[np.ix_(eq_rows, dep)])
        T = np.zeros((layout.size, keep.size))
        T[keep, np.arange(keep.size)] = 1.0
        T[dep] = -self.inv_ee @ Ad[np.ix_(eq_rows, keep)]
        self.T = T
        self.n = layout.size
        self.upper_mask = np.triu(np.ones((keep.size, keep.size), dtype=bool))
        self._P_data = None

    def form(self, P, q, A, lower, upper):
        """(P_c's upper triangle by columns, q_c, A_c by columns, l_c, u_c, t) of one QP.

        P_c is recomputed only when P's values change (the planner's P is constant).
        """
        t = np.zeros(self.n)
        t[self.dep] = self.inv_ee @ upper[self.eq_rows]
        if self._P_data is None or not np.array_equal(P.data, self._P_data):
            self._P_data = P.data.copy()
            self._Pfull = P + P.T - sp.diags(P.diagonal())
            Pc = self.T.T @ (self._Pfull @ self.T)
            self._Pc_upper = Pc.T[self.upper_mask.T]  # column-major upper triangle
        qc = self.T.T @ (self._Pfull @ t + q)
        Ar = A[self.rest]
        Ac = Ar @ self.T
        shift = Ar @ t
        return (self._Pc_upper, qc, Ac.T.reshape(-1), lower[self.rest] - shift,
                upper[self.rest] - shift, t)

    def pattern(self, m_rows: int):
        """The dense CSC patterns of P_c (upper triangle) and A_c, every entry kept."""
        k = self.keep.size
        P = sp.csc_matrix(np.triu(np.ones((k, k))))
        A = sp.csc_matrix(np.ones((m_rows, k)))
        return P, A


def _replay(name, qps, planner, reference):
    """Time (update + solve [+ condensing]) per QP and the error against the reference."""
    from ismpc_core.solvers import OsqpSettings, OsqpSolver, make_solver  # noqa: PLC0415

    config = planner.config
    dense = name == 'osqp-dense'
    if name.startswith('osqp'):
        # the planner's settings; 'osqp-1e-6' at a tolerance near PIQP's accuracy
        eps = 1e-6 if name == 'osqp-1e-6' else config.osqp_tolerance
        solver = OsqpSolver(OsqpSettings(max_iter=config.osqp_max_iter, eps_abs=eps,
                                         eps_rel=eps))
    else:
        solver = make_solver(name)
    layout = planner.layout
    # the ZMP samples: unique at the optimum (the footsteps are not: with the default cost (15)
    # they may move inside their boxes at equal cost, and solvers pick different points)
    cols = np.concatenate([layout.index(b) for b in ('zx', 'zy')])
    condensed = _Condensed(planner.qp, qps[0][0], qps[0][2]) if dense else None
    x_shift, y_shift = planner.qp.warm_start_shift
    times, solves, errors = [], [], []
    for i, (P, q, A, lower, upper) in enumerate(qps):
        start = time.perf_counter()
        if dense:
            Pc, qc, Ac, lc, uc, t = condensed.form(P, q, A, lower, upper)
            if i == 0:
                Pp, Ap = condensed.pattern(lc.size)
                Pp.data, Ap.data = Pc.copy(), Ac.copy()
                solver.setup(Pp, qc, Ap, lc, uc)
            else:
                solver.update(qc, lc, uc, Px=Pc, Ax=Ac)
        elif i == 0:
            solver.setup(P, q, A, lower, upper)
        else:
            solver.update(q, lower, upper, Px=P.data, Ax=A.data)
        if not dense and hasattr(solver, 'shift_warm_start') and i > 0:
            solver.shift_warm_start(x_shift, y_shift)
        result = solver.solve()
        elapsed = time.perf_counter() - start
        if result.x is None:
            return {'backend': name, 'failed_at': i, 'status': result.status.name}
        x = condensed.T @ result.x + t if dense else result.x
        x = x * planner.qp.scale
        times.append(elapsed)
        solves.append(result.solve_time)
        if reference is not None:
            errors.append(float(np.max(np.abs(x[cols] - reference[i][cols]))))
    return {'backend': name, 'p50': float(np.percentile(times, 50)),
            'p99': float(np.percentile(times, 99)),
            'solve_p50': float(np.percentile(solves, 50)),
            'max_error': float(max(errors)) if errors else float('nan'), 'qps': len(times)}


def _backends(horizons, ticks):
    from ismpc_core.solvers import available_solvers, make_solver  # noqa: PLC0415

    have = available_solvers()
    names = ['osqp', 'osqp-1e-6', 'osqp-dense'] + [n for n in ('piqp',) if n in have]
    print(f"\nbackends on the same QPs (the planner's, {ticks} ticks per horizon; time = update "
          f'+ solve [+ condensing]; err = max |ZMP - Clarabel 1e-9| [m])')
    print(f'{"backend":11s} {"N":>4s} {"time p50":>9s} {"time p99":>9s} {"solve p50":>10s} '
          f'{"err":>9s}')
    rows = []
    for N in horizons:
        qps, planner = _planner_qps(N, ticks)
        reference = None
        if 'clarabel' in have:
            reference = []
            for P, q, A, lower, upper in qps:
                ref = make_solver('clarabel', tol=1e-9)
                ref.setup(P, q, A, lower, upper)
                res = ref.solve()
                reference.append(None if res.x is None else res.x * planner.qp.scale)
            if any(r is None for r in reference):
                reference = None
        for name in names:
            row = _replay(name, qps, planner, reference)
            row['horizon_steps'] = N
            rows.append(row)
            if 'p50' not in row:
                print(f'{name:11s} {N:4d} failed at QP {row["failed_at"]} ({row["status"]})')
                continue
            print(f'{name:11s} {N:4d} {row["p50"] * 1e3:7.3f}ms {row["p99"] * 1e3:7.3f}ms '
                  f'{row["solve_p50"] * 1e3:8.3f}ms {row["max_error"]:9.1e}')
    for name in names:
        _print_slope(name, [(r['horizon_steps'], r['p50']) for r in rows
                            if r['backend'] == name and 'p50' in r])
    return rows


def _print_slope(label, points):
    """Least-squares slope of time over N, and growth from the shortest to the longest N."""
    if len(points) < 2:
        return None
    n = np.array([p[0] for p in points], dtype=float)
    t = np.array([p[1] for p in points], dtype=float)
    slope, intercept = np.polyfit(n, t, 1)
    growth = t[np.argmax(n)] / t[np.argmin(n)]
    print(f'{label}: slope {slope * 1e6:.2f} us per horizon sample (intercept '
          f'{intercept * 1e3:.3f} ms); N {n.min():.0f} -> {n.max():.0f}: time x{growth:.2f} '
          f'for N x{n.max() / n.min():.2f}')
    return {'scheme': label, 'slope_per_sample': float(slope), 'intercept': float(intercept),
            'growth': float(growth), 'horizon_ratio': float(n.max() / n.min())}


def run(args) -> int:
    """Run the benchmark; with --json FILE, FILE's directory is locked for the run, shared,
    with its manifest (`runs.directory`): checked before the first tick, and FILE replaced
    only when a previous bench wrote it and --overwrite is given, never a file no run
    wrote."""
    planner_horizons = args.backends or args.parts or 'planner' in args.schemes
    if planner_horizons and max(args.horizons) > PLANNER_MAX_HORIZON:
        raise IsmpcError(f'--horizons {max(args.horizons)}: the gait planner (--schemes planner, '
                         f'--backends, --parts) plans at most {PLANNER_MAX_HORIZON} samples '
                         f'(10 s); the assigned-footstep schemes go to {MAX_HORIZON}')
    if not args.json:
        return _bench(args, None)
    from ismpc_ros.runs.directory import run_directory
    if not args.json.name or args.json.name in ('.', '..') or args.json.is_dir():
        raise IsmpcError(f'--json {args.json}: names a directory, not a file')
    output = Output(args.json.name)
    with run_directory(args.json.parent, (output,), overwrite=args.overwrite,
                       command='ismpc bench', shared=True, option='--json') as run_dir:
        return _bench(args, lambda: run_dir.will_write(output))


def _bench(args, json_path) -> int:
    rows = []
    print(f'machine: {platform.machine()}, python {platform.python_version()}, load average '
          f'{_load()}')
    if args.schemes:
        print(f'{"scheme":10s} {"N":>4s} {"tick p50":>9s} {"tick p99":>9s} {"cpu p50":>9s} '
              f'{"cpu p99":>9s} {"solve p50":>10s} {"tick/solve":>10s} {"iters p50":>9s} '
              f'{"osqp upd p50":>12s}')
    for scheme in args.schemes:
        for N in args.horizons:
            best = None
            for _ in range(max(1, args.rounds)):
                if scheme == 'planner':
                    trial = _bench_planner(N, args.ticks, args.warmup)
                else:
                    trial = _bench_assigned(scheme, N, args.ticks, args.warmup)
                if len(trial[0]) >= 2 and (best is None or
                                           np.percentile(trial[0], 50) <
                                           np.percentile(best[0], 50)):
                    best = trial
                if scheme == 'standard':
                    break  # slow and failing at short horizons: one round is enough
            if best is None:
                continue
            tick, solve, iters, cpu, update = best
            row = {'scheme': scheme, 'horizon_steps': N,
                   'p50': float(np.percentile(tick, 50)), 'p99': float(np.percentile(tick, 99)),
                   'cpu_p50': float(np.percentile(cpu, 50)),
                   'cpu_p99': float(np.percentile(cpu, 99)),
                   'solve_p50': float(np.percentile(solve, 50)),
                   'solve_p99': float(np.percentile(solve, 99)),
                   'iterations_p50': float(np.percentile(iters, 50)), 'ticks': len(tick),
                   'osqp_update_p50': float(np.percentile(update, 50))}
            row['tick_over_solve'] = row['p50'] / row['solve_p50']
            rows.append(row)
            print(f'{scheme:10s} {N:4d} {row["p50"] * 1e3:7.3f}ms {row["p99"] * 1e3:7.3f}ms '
                  f'{row["cpu_p50"] * 1e3:7.3f}ms {row["cpu_p99"] * 1e3:7.3f}ms '
                  f'{row["solve_p50"] * 1e3:8.3f}ms {row["tick_over_solve"]:10.2f} '
                  f'{row["iterations_p50"]:9.0f} {row["osqp_update_p50"] * 1e3:10.3f}ms')
    slopes = []
    for scheme in args.schemes:
        fit = _print_slope(scheme, [(r['horizon_steps'], r['p50']) for r in rows
                                    if r['scheme'] == scheme])
        if fit:
            slopes.append(fit)
    backends = _backends(args.horizons, args.replay_ticks) if args.backends else []
    parts = print_parts(args.horizons) if args.parts else []
    print(f'load average after the run: {_load()}')
    if json_path is not None:
        path = json_path()
        with open(path, 'w', encoding='utf-8') as f:
            json.dump({'ticks': rows, 'slopes': slopes, 'backends': backends, 'parts': parts,
                       'load_average': _load()}, f, indent=2)
        print(f'wrote {path}')
    return 0


def _load() -> str:
    try:
        return ' '.join(f'{v:.2f}' for v in os.getloadavg())
    except OSError:
        return 'n/a'
