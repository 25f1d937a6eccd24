"""`ismpc bench [--json FILE]`: per-tick time of the MPC schemes (a benchmark, not a test).

A tick is build + solve + extract for both axes, i.e. everything `IsMpc.step` does, on the
closed-loop LIP walking the Sect. IV footsteps ('planner': GaitPlanner.step, footsteps and
orientation, walking and turning). Each case runs --rounds times and the round with the lowest
p50 is kept. Prints wall-clock p50/p99 per scheme and horizon and the
same percentiles of the process CPU time of each tick (`cpu`), which are what a busy machine
does not inflate; --json writes {"ticks": [{"scheme", "horizon_steps", "p50", "p99",
"cpu_p50", "cpu_p99", ...}, ...]}.
"""

import json
import platform
import time

import numpy as np

from ismpc_core.baselines.standard import StandardMpc
from ismpc_core.footsteps import evenly_spaced_plan
from ismpc_core.mpc import IsMpc, IsMpcConfig

NAME = 'bench'
HELP = 'per-tick time of the MPC schemes (p50/p99) for several horizons'


def add_arguments(parser):
    parser.add_argument('--json', metavar='FILE', help='also write the numbers as JSON')
    parser.add_argument('--horizons', type=int, nargs='+', default=[60, 100, 150],
                        help='horizon lengths in samples')
    parser.add_argument('--ticks', type=int, default=600, help='measured ticks per case')
    parser.add_argument('--warmup', type=int, default=100, help='ticks before measuring')
    parser.add_argument('--rounds', type=int, default=3,
                        help='repeat each case and keep the round with the lowest p50 (this '
                             'shared VM runs up to ~1.7x slower for minutes at a time)')
    parser.add_argument('--schemes', nargs='+', default=['ismpc', 'planner'],
                        choices=['ismpc', 'standard', 'planner'],
                        help='ismpc = assigned footsteps (Sect. III); planner = gait planner '
                             'with footsteps and orientation (Sect. V); standard = jerk MPC')


def _bench_assigned(scheme, horizon_steps, ticks, warmup):
    config = IsMpcConfig(horizon_duration=horizon_steps * 0.01)
    plan = evenly_spaced_plan(int((ticks + warmup) * 0.01 / 0.3) + 10, start_time=0.3)
    mpc = (IsMpc if scheme == 'ismpc' else StandardMpc)(config, plan)
    state = np.zeros((3, 2))
    tick, solve, iters, cpu = [], [], [], []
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
    return tick, solve, iters, cpu


def _bench_planner(horizon_steps, ticks, warmup):
    from ismpc_core.planner import GaitPlanner, GaitPlannerConfig  # noqa: PLC0415
    from ismpc_core.types import PlannerObservation, VelocityReference  # noqa: PLC0415

    config = GaitPlannerConfig(horizon_duration=horizon_steps * 0.01)
    planner = GaitPlanner(config)
    planner.reset(0.0, np.zeros(2))
    tick, solve, iters, cpu = [], [], [], []
    com, vel = np.zeros(2), np.zeros(2)
    for k in range(ticks + warmup):
        t = k * 0.01
        ref = VelocityReference(0.1, 0.0, 0.2) if k > 50 else VelocityReference()
        start, cpu_start = time.perf_counter(), time.process_time()
        out = planner.step(PlannerObservation(com, vel, ref), t)
        elapsed = time.perf_counter() - start
        cpu_elapsed = time.process_time() - cpu_start
        com, vel = out.com_position[:2], out.com_velocity[:2]
        if k >= warmup:
            tick.append(elapsed)
            cpu.append(cpu_elapsed)
            solve.append(out.solve_time)
            iters.append(out.iterations)
    return tick, solve, iters, cpu


def run(args) -> int:
    rows = []
    print(f'machine: {platform.machine()}, python {platform.python_version()}')
    print(f'{"scheme":10s} {"N":>4s} {"tick p50":>9s} {"tick p99":>9s} {"cpu p50":>9s} '
          f'{"cpu p99":>9s} {"solve p50":>10s} {"iters p50":>9s}')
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
            tick, solve, iters, cpu = best
            row = {'scheme': scheme, 'horizon_steps': N,
                   'p50': float(np.percentile(tick, 50)), 'p99': float(np.percentile(tick, 99)),
                   'cpu_p50': float(np.percentile(cpu, 50)),
                   'cpu_p99': float(np.percentile(cpu, 99)),
                   'solve_p50': float(np.percentile(solve, 50)),
                   'solve_p99': float(np.percentile(solve, 99)),
                   'iterations_p50': float(np.percentile(iters, 50)), 'ticks': len(tick)}
            rows.append(row)
            print(f'{scheme:10s} {N:4d} {row["p50"] * 1e3:7.3f}ms {row["p99"] * 1e3:7.3f}ms '
                  f'{row["cpu_p50"] * 1e3:7.3f}ms {row["cpu_p99"] * 1e3:7.3f}ms '
                  f'{row["solve_p50"] * 1e3:8.3f}ms {row["iterations_p50"]:9.0f}')
    if args.json:
        with open(args.json, 'w') as f:
            json.dump({'ticks': rows}, f, indent=2)
        print(f'wrote {args.json}')
    return 0
