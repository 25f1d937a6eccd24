"""The least a Python tick can cost around its OSQP solve: the tick/solve floor.

Issue 12 asks for a planner tick of at most 1.5x its OSQP solve (IS-MPC with assigned
footsteps: 1.3x) at N = 60 and 100, with the tick's p99 at most 3x its p50. This benchmark
measures how much of that budget OSQP's own interface takes, so that what is left for the
planner's computations is a number rather than a guess.

It runs the loop of `ismpc bench` (the same references, horizons and warm-up) once with
OSQP's compiled solver wrapped, recording every call the tick makes to it: the vectors q, l,
u, the matrix values when they changed, the warm-start permutations. It then replays that
data, tick by tick, into a fresh OSQP set up with the same settings and matrices, doing only
what no tick can avoid:

* update q, l, u, and A when its values changed (OSQP then refactors its KKT system);
* shift the last solution by the recorded permutations and warm-start from it;
* solve, and read the solution, the status and the iterations;
* undo the variable scaling, gather the ZMP velocities, the ZMP samples and (planner) the
  footsteps, integrate the LIP one sample, predict the CoM over the horizon, and fill the
  output (`PlannerOutput` with its footsteps, or `MpcStep`).

Everything the planner computes itself (the state feedback, the footstep schedule, the ZMP
regions, the QP's values and bounds, the data checks) is free in the replay. Since the
replay sends OSQP the same data in the same order, it takes the same iterations; the
benchmark checks that and prints the ticks where it did not (0 expected).

Per scheme and horizon it prints, best of --rounds (lowest p50), all in microseconds:

* `solve`: the solve call's p50 (the wall clock around OSQP's compiled solve, as in
  `ismpc bench`);
* `floor tick`, `floor/solve`: the replayed tick's p50 and its ratio to its own solve;
* `bench tick`, `bench/solve`: `ismpc bench`'s real tick in the same run;
* `allowed`: what the target ratio leaves beside the solve, (target - 1) x solve p50;
* `interface`: what the floor tick spends beside its solve (OSQP's updates and refactoring,
  the warm start, the output), the p50 of tick - solve;
* `left`: allowed - interface, the budget for everything the planner computes itself;
* `planner`: what the real tick spends on that now, bench (tick - solve) p50 - interface;
* `planner (tick min)`: the same from the minimum over the rounds of each tick's tick - solve
  (the real loop's and the replay's): both loops are deterministic, so tick i does the same
  work in every round, and its least disturbed round is the figure a busy machine (other
  jobs preempting the run) moves least; the p50 over the ticks of those minima;
* `solve p99/p50` and `best p99/p50`: the solve's own spread, and the smallest tick p99/p50
  a tick at exactly the target ratio can have. A tick contains its solve, so its p99 is at
  least the solve's p99: a tick of target x solve p50 has p99/p50 >= solve p99 / (target x
  solve p50). Above 3, the two targets exclude each other with the solver's present path.

`--solver-paths` adds the same loops on other solver paths: without the one-sample shift of the
warm start, cold-started, and with OSQP's rho adapted every 10 or 25 iterations (tolerance 5,
OSQP's default, or 2). Per path it prints the iterations' p50 and p99 and the largest
differences from the default path's results over the loop: the CoM after every tick, and
(planner) the landed footsteps.

    python benchmarks/tick_floor.py [--horizons 60 100] [--ticks 600] [--warmup 100]
        [--rounds 3] [--solver-paths] [--json FILE]
"""

import argparse
import json
import os
from pathlib import Path
import sys
import time

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from ismpc_core.mpc import IsMpc, IsMpcConfig, MpcStep  # noqa: E402
from ismpc_core.planner import GaitPlanner  # noqa: E402
from ismpc_core.solvers import OsqpSettings, OsqpSolver, SolveStatus  # noqa: E402
from ismpc_core.types import (  # noqa: E402
    Phase,
    PlannerObservation,
    PlannerOutput,
    PlannerStatus,
    Side,
    VelocityReference,
    planned_footstep,
)
from ismpc_ros.commands import bench  # noqa: E402

TARGETS = {'planner': 1.5, 'ismpc': 1.3}  # issue 12's tick / solve


class _Recording:
    """Stands in for OSQP's compiled solver and logs what a tick hands it, per solve."""

    def __init__(self, core, ticks):
        self._core = core
        self._ticks = ticks
        self._tick = {}

    def update_data_vec(self, q, l, u):  # noqa: E741 (OSQP's names)
        self._tick['q'], self._tick['l'], self._tick['u'] = q.copy(), l.copy(), u.copy()
        return self._core.update_data_vec(q=q, l=l, u=u)

    def update_data_mat(self, P_x, P_i, A_x, A_i):  # noqa: N803 (OSQP's names)
        if P_x is not None:
            raise RuntimeError('P changed: this replay assumes a constant P')
        self._tick['Ax'] = None if A_x is None else A_x.copy()
        return self._core.update_data_mat(P_x=P_x, P_i=P_i, A_x=A_x, A_i=A_i)

    def warm_start(self, x, y):
        self._tick['warm'] = (x.copy(), y.copy())
        return self._core.warm_start(x, y)

    def solve(self):
        result = self._core.solve()
        self._tick['iterations'] = int(self._core.info.iter)
        self._ticks.append(self._tick)
        self._tick = {}
        return result

    def __getattr__(self, name):
        return getattr(self._core, name)


def _record(solver: OsqpSolver, ticks: list) -> dict:
    """Make `solver` log its setup, warm-start shifts and every call to OSQP (see _Recording)."""
    setup, shift = solver.setup, solver.shift_warm_start
    problem = {}

    def recording_setup(P, q, A, lower, upper):
        problem.update(P=P.copy(), q=np.array(q, float), A=A.copy(),
                       l=np.array(lower, float), u=np.array(upper, float))
        setup(P, q, A, lower, upper)
        solver._core = _Recording(solver._core, ticks)

    def recording_shift(x_index, y_index):
        if solver._x is not None:
            solver._core._tick['shift'] = (np.array(x_index), np.array(y_index))
        shift(x_index, y_index)

    solver.setup, solver.shift_warm_start = recording_setup, recording_shift
    return problem


def _loop(scheme, N, ticks, warmup, solver=None, on_solver=None, warm=None):
    """`ismpc bench`'s loop of `scheme` (its references or footsteps, its horizon).

    Args:
        solver: the QP solver to give the scheme (None: its own).
        on_solver: called with the (nominal) solver before the loop starts.
        warm: None, 'noshift' (the warm start not shifted a sample) or 'cold' (none).

    Returns:
        (the planner or IsMpc, the iterations from `warmup` on, the CoM (x, y) after every
        tick, the landed footsteps (planner; (0, 2) for IS-MPC) in touchdown order).
    """
    if scheme == 'planner':
        owner = GaitPlanner(bench.planner_config(N), solver=solver)
        owner.reset(0.0, np.zeros(2))
    else:
        config = IsMpcConfig(horizon_duration=N * 0.01)
        owner = IsMpc(config, bench.assigned_plan(ticks, warmup), solver=solver)
        state = np.zeros((3, 2))
    if on_solver:
        on_solver(owner.qp.solver)
    if warm == 'noshift':
        owner.qp._shifts_warm_start = False
    iterations, com, landed = [], [], {}
    c, v = np.zeros(2), np.zeros(2)
    for k in range(ticks + warmup):
        if warm == 'cold':
            owner.qp.solver.forget_warm_start()
        if scheme == 'planner':
            out = owner.step(PlannerObservation(c, v), bench.planner_reference(k), k * 0.01)
            c, v = out.com_position[:2], out.com_velocity[:2]
            count = out.iterations
            for s in owner.gait.committed:
                landed[s.touchdown] = np.array(s.position, dtype=float)
        else:
            step = owner.step(state, k * 0.01)
            state = owner.advance(state, step.control)
            c, count = state[0], step.iterations
        com.append(np.array(c, dtype=float))
        if k >= warmup:
            iterations.append(count)
    steps = np.array([landed[t] for t in sorted(landed)]) if landed else np.zeros((0, 2))
    return owner, iterations, np.array(com), steps


def _replay(scheme, owner, problem, recorded, warmup):
    """Replay the recorded ticks with only the unavoidable work: (tick, solve) per tick [s]
    from `warmup` on, the number of ticks whose iterations differ from the recording, and the
    last solution (in the solver's variables)."""
    qp = owner.qp
    solver = OsqpSolver(qp.solver.settings)
    solver.setup(problem['P'], problem['q'], problem['A'], problem['l'], problem['u'])
    core = solver._core
    scale = qp.scale
    L = owner.layout
    u_cols = np.stack([L.index('ux'), L.index('uy')], axis=1)
    z_cols = np.stack([L.index('zx'), L.index('zy')], axis=1)
    planner = scheme == 'planner'
    if planner:
        f_cols = np.stack([L.index('fx'), L.index('fy')], axis=1)
        S = owner.S
        offsets = owner._prediction_offsets
    else:
        offsets = owner._sample_offsets
    com_phi, com_gamma = owner._com_phi, owner._com_gamma
    model, dt, h = owner.model, owner.dt, getattr(getattr(owner, 'config', None),
                                                 'com_height', 0.26)
    origin = np.zeros(2)
    state = np.zeros((3, 2))
    com, vel, zmp = np.zeros(2), np.zeros(2), np.zeros(2)
    clock = time.perf_counter
    x = y = None
    ticks, solves, mismatches = [], [], 0
    for k, data in enumerate(recorded):
        start = clock()
        state[0], state[1], state[2] = com, vel, zmp
        if 'q' in data:  # (the first solve is of the setup's data)
            core.update_data_vec(q=data['q'], l=data['l'], u=data['u'])
        if data.get('Ax') is not None:
            core.update_data_mat(P_x=None, P_i=None, A_x=data['Ax'], A_i=None)
        if 'warm' in data:
            if 'shift' in data:
                x_shift, y_shift = data['shift']
                x, y = x[x_shift], y[y_shift]
            core.warm_start(x, y)
        solve_start = clock()
        core.solve()
        solve_time = clock() - solve_start
        info, solution = core.info, core.solution
        x, y = solution.x, solution.y
        status, iterations, objective = int(info.status_val), int(info.iter), float(info.obj_val)
        v = x * scale
        controls = v[u_cols]
        zmp_pred = v[z_cols] + origin
        nxt = model.integrate(state, controls[0], dt)
        com_pred = com_phi @ state + com_gamma @ controls
        if planner:
            f = v[f_cols] + origin
            # (as the planner builds its footsteps: ismpc_core.types.planned_footstep)
            footsteps = [planned_footstep(Side(j % 2), f[j].copy(), 0.0, k * dt, k * dt + 0.25)
                         for j in range(min(S, 4))]
            (cx, cy), (vx, vy), (zx, zy) = nxt.tolist()
            w2 = owner.omega ** 2
            out = PlannerOutput(
                time=k * dt, com_position=np.array([cx, cy, h]),
                com_velocity=np.array([vx, vy, 0.0]),
                com_acceleration=np.array([w2 * (cx - zx), w2 * (cy - zy), 0.0]),
                zmp=np.array([zx, zy]), phase=Phase.DOUBLE_STANCE, footsteps=footsteps,
                prediction_times=k * dt + offsets, com_prediction=com_pred,
                zmp_prediction=zmp_pred,
                status=PlannerStatus.OK if status == 1 else PlannerStatus.INACCURATE,
                solve_time=solve_time, tick_time=0.0, iterations=iterations, cost=objective,
                stability_residual=0.0, message='', reference=VelocityReference())
        else:
            out = MpcStep(controls[0].copy(), SolveStatus.SOLVED if status == 1 else
                          SolveStatus.INACCURATE, solve_time, 0.0, iterations, objective, 0.0,
                          zmp_pred, com_pred, '', controls)
        elapsed = clock() - start
        del out
        # the replay's own state follows the recorded plan only loosely (it does not matter:
        # the QP data is the recording's); keep it finite and moving like a walk
        com, vel, zmp = nxt[0], nxt[1], nxt[2]
        if iterations != data['iterations']:
            mismatches += 1
        if k >= warmup:
            ticks.append(elapsed)
            solves.append(solve_time)
    return ticks, solves, mismatches, x


def recorded_loop(scheme, N, ticks, warmup):
    """Run `ismpc bench`'s loop of `scheme` recording its solver: (owner, problem, ticks)."""
    recorded = []
    box = {}

    def hook(solver):
        box['problem'] = _record(solver, recorded)  # filled in at the solver's setup

    owner = _loop(scheme, N, ticks, warmup, on_solver=hook)[0]
    if len(recorded) != ticks + warmup:
        raise RuntimeError(f'{scheme} N={N}: {len(recorded)} nominal solves in '
                           f'{ticks + warmup} ticks (a recovery or failed tick): no replay')
    return owner, box['problem'], recorded


def _case(scheme, N, ticks, warmup, rounds):
    owner, problem, recorded = recorded_loop(scheme, N, ticks, warmup)
    floor = None
    floor_own = []  # per round, tick - solve of every tick
    for _ in range(rounds):
        trial = _replay(scheme, owner, problem, recorded, warmup)
        floor_own.append(np.array(trial[0]) - np.array(trial[1]))
        if floor is None or np.median(trial[0]) < np.median(floor[0]):
            floor = trial[:3]
    real = None
    real_own = []
    for _ in range(rounds):
        trial = bench._bench_planner(N, ticks, warmup) if scheme == 'planner' else \
            bench._bench_assigned('ismpc', N, ticks, warmup)
        real_own.append(np.array(trial[0]) - np.array(trial[1]))
        if real is None or np.median(trial[0]) < np.median(real[0]):
            real = trial
    f_tick, f_solve, mismatches = (np.array(floor[0]), np.array(floor[1]), floor[2])
    r_tick, r_solve = np.array(real[0]), np.array(real[1])
    target = TARGETS[scheme]
    solve_p50 = float(np.median(f_solve))
    interface = float(np.median(f_tick - f_solve))
    allowed = (target - 1.0) * solve_p50
    return {
        'scheme': scheme, 'horizon_steps': N, 'target': target,
        'solve_p50': solve_p50, 'solve_p99': float(np.percentile(f_solve, 99)),
        'floor_tick_p50': float(np.median(f_tick)),
        'floor_tick_p99': float(np.percentile(f_tick, 99)),
        'floor_over_solve': float(np.median(f_tick)) / solve_p50,
        'bench_tick_p50': float(np.median(r_tick)),
        'bench_solve_p50': float(np.median(r_solve)),
        'bench_over_solve': float(np.median(r_tick) / np.median(r_solve)),
        'allowed': allowed, 'interface': interface, 'left': allowed - interface,
        'planner': float(np.median(r_tick - r_solve)) - interface,
        # the same from each tick's least disturbed round (the loops are deterministic: tick
        # i of every round does the same work), a figure that a busy machine moves less
        'interface_tick_min': float(np.median(np.min(floor_own, axis=0))),
        'planner_tick_min': float(np.median(np.min(real_own, axis=0))
                                  - np.median(np.min(floor_own, axis=0))),
        'solve_p99_over_p50': float(np.percentile(f_solve, 99)) / solve_p50,
        'best_p99_over_p50': float(np.percentile(f_solve, 99)) / (target * solve_p50),
        'iteration_mismatches': mismatches,
    }


class _OsqpWith(OsqpSolver):
    """OsqpSolver with extra OSQP settings (`extra`), for --solver-paths."""

    def __init__(self, settings, extra):
        super().__init__(settings)
        self.extra = dict(extra)

    def _options(self) -> dict:
        return {**super()._options(), **self.extra}


SOLVER_PATHS = (('default', None, {}), ('no warm-start shift', 'noshift', {}),
                ('cold start', 'cold', {}),
                ('adaptive rho every 10', None, {'adaptive_rho_interval': 10}),
                ('adaptive rho every 25', None, {'adaptive_rho_interval': 25}),
                ('every 25, tolerance 2', None, {'adaptive_rho_interval': 25,
                                                 'adaptive_rho_tolerance': 2}))


def _path_loop(scheme, N, ticks, warmup, warm, extra):
    """`_loop` on one solver path (OSQP with the scheme's settings and `extra`): (iterations,
    CoM, landed footsteps)."""
    if scheme == 'planner':
        config = bench.planner_config(N)
        settings = OsqpSettings(max_iter=config.osqp_max_iter, eps_abs=config.osqp_tolerance,
                                eps_rel=config.osqp_tolerance)
    else:
        settings = IsMpcConfig(horizon_duration=N * 0.01).osqp
    return _loop(scheme, N, ticks, warmup, solver=_OsqpWith(settings, extra), warm=warm)[1:]


def solver_paths(scheme, N, ticks, warmup) -> list[dict]:
    """Iterations and results of `scheme` on each of SOLVER_PATHS in `ismpc bench`'s loop."""
    rows = []
    reference = None
    for name, warm, extra in SOLVER_PATHS:
        iterations, com, steps = _path_loop(scheme, N, ticks, warmup, warm, extra)
        if reference is None:
            reference = (com, steps)
        n = min(len(steps), len(reference[1]))
        rows.append({'scheme': scheme, 'path': name, 'horizon_steps': N,
                     'iterations_p50': float(np.median(iterations)),
                     'iterations_p99': float(np.percentile(iterations, 99)),
                     'largest_com_difference': float(np.abs(com - reference[0]).max()),
                     'largest_footstep_difference': float(np.abs(
                         steps[:n] - reference[1][:n]).max()) if n else 0.0})
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--horizons', type=int, nargs='+', default=[60, 100])
    parser.add_argument('--ticks', type=int, default=600)
    parser.add_argument('--warmup', type=int, default=100)
    parser.add_argument('--rounds', type=int, default=3)
    parser.add_argument('--solver-paths', action='store_true',
                        help="IS-MPC's iterations on other solver paths (see the docstring)")
    parser.add_argument('--json', metavar='FILE')
    args = parser.parse_args(argv)
    print(f'load average {" ".join(f"{v:.2f}" for v in os.getloadavg())}; microseconds, p50 '
          f'unless named')
    header = (f'{"scheme":8s} {"N":>4s} {"solve":>6s} {"floor tick":>10s} {"floor/solve":>11s} '
              f'{"bench tick":>10s} {"bench/solve":>11s} {"allowed":>7s} {"interface":>9s} '
              f'{"left":>6s} {"planner":>7s} {"solve p99/p50":>13s} {"best p99/p50":>12s} '
              f'{"iter mismatch":>13s} {"planner (tick min)":>18s}')
    print(header)
    rows = []
    for scheme in ('ismpc', 'planner'):
        for N in args.horizons:
            r = _case(scheme, N, args.ticks, args.warmup, args.rounds)
            rows.append(r)
            print(f'{scheme:8s} {N:4d} {r["solve_p50"] * 1e6:6.0f} '
                  f'{r["floor_tick_p50"] * 1e6:10.0f} {r["floor_over_solve"]:11.2f} '
                  f'{r["bench_tick_p50"] * 1e6:10.0f} {r["bench_over_solve"]:11.2f} '
                  f'{r["allowed"] * 1e6:7.0f} {r["interface"] * 1e6:9.0f} '
                  f'{r["left"] * 1e6:6.0f} {r["planner"] * 1e6:7.0f} '
                  f'{r["solve_p99_over_p50"]:13.2f} {r["best_p99_over_p50"]:12.2f} '
                  f'{r["iteration_mismatches"]:13d} {r["planner_tick_min"] * 1e6:18.0f}')
    paths = []
    if args.solver_paths:
        print(f'\nother solver paths (largest differences from the default path over the '
              f'loop [m])\n{"scheme":8s} {"path":22s} {"N":>4s} {"iters p50":>9s} '
              f'{"iters p99":>9s} {"p99/p50":>7s} {"CoM":>8s} {"footsteps":>9s}')
        for scheme in ('ismpc', 'planner'):
            for N in args.horizons:
                for r in solver_paths(scheme, N, args.ticks, args.warmup):
                    paths.append(r)
                    print(f'{scheme:8s} {r["path"]:22s} {N:4d} {r["iterations_p50"]:9.0f} '
                          f'{r["iterations_p99"]:9.0f} '
                          f'{r["iterations_p99"] / r["iterations_p50"]:7.2f} '
                          f'{r["largest_com_difference"]:8.1e} '
                          f'{r["largest_footstep_difference"]:9.1e}')
    print(f'load average after the run {" ".join(f"{v:.2f}" for v in os.getloadavg())}')
    if args.json:
        with open(args.json, 'w') as f:
            json.dump({'cases': rows, 'solver_paths': paths, 'load_average': os.getloadavg()},
                      f, indent=2)
        print(f'wrote {args.json}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
