"""Push margins of the gait planner on the LIP with and without step timing adaptation (issue 29).

The planner closed on the exactly integrated LIP (ismpc_core.sim.lip_walk, a push is a CoM
velocity jump of F * 0.1 s / m, m = 5.3 kg) with the robot's timing (0.25 s steps, 0.05 s
double support, T_h 0.5 s, N = 50, h 0.25 m, as test/core/test_iteration_cap.py), walking 0.08
m/s; a 0.1 s push from `--time` (3.95 s: mid left single support, the right foot landing at
4.1 s; 4.2: mid right single support). A walk survives when the LIP does not fall (|CoM -
ZMP| < 0.1 m) and no tick is FALLBACK or STOPPED. The largest surviving force per direction,
by bisection in [0, 80] N to 1.25 N (the lower end of the last bracket), with
`step_timing_adaptation` off and on (its other parameters: GaitPlannerConfig's defaults, or
`--set key=value`).

    python benchmarks/step_timing.py [--time 3.95] [--directions away toward forward backward]
        [--set single_support_min=0.15 ...] [--cost toward=20 away=15]

About 3.5 min for the four directions (two bisections of 6 walks each). `--cost` walks the
given pushes once with the adaptation on instead and prints what it costs: the ticks that
solved more than one QP, the QPs and OSQP iterations of the worst tick (counted, not timed).
Prints; no asserts.
"""

import argparse
from pathlib import Path
import sys

import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from ismpc_core.planner import GaitPlannerConfig  # noqa: E402
from ismpc_core.scenario import Command, Push, Scenario  # noqa: E402
from ismpc_core.sim.lip_walk import run_lip_walk  # noqa: E402
from ismpc_core.types import PlannerStatus, VelocityReference  # noqa: E402

ROBOT_TIMING = dict(step_duration=0.25, double_support_duration=0.05, horizon_duration=0.5,
                    velocity_average_samples=50, com_height=0.25)
# in left single support the right foot swings: away from it is +y
DIRECTIONS = {'away': (0.0, 1.0), 'toward': (0.0, -1.0), 'forward': (1.0, 0.0),
              'backward': (-1.0, 0.0)}


def survives(force: float, direction, start: float, adapt: bool, overrides: dict) -> bool:
    sign = 1.0 if start < 4.075 else -1.0   # in right single support the left foot swings
    fx, fy = direction
    scenario = Scenario(duration=8.0, commands=(
        Command(0.0, VelocityReference()), Command(0.5, VelocityReference(0.08, 0.0, 0.0))),
        pushes=(Push(start, (force * fx, sign * force * fy, 0.0), 0.1),))
    config = GaitPlannerConfig(**ROBOT_TIMING, **dict(overrides, step_timing_adaptation=adapt))
    log = run_lip_walk(scenario, config, snapshot_every=0)
    statuses = set(log.status.tolist())
    fell = float(np.max(np.linalg.norm(log.com - log.zmp, axis=1))) > 0.1
    return not fell and PlannerStatus.FALLBACK not in statuses and \
        PlannerStatus.STOPPED not in statuses


def largest(direction, start: float, adapt: bool, overrides: dict) -> float:
    low, high = 0.0, 80.0
    while high - low > 1.25 + 1e-9:
        mid = 0.5 * (low + high)
        if survives(mid, direction, start, adapt, overrides):
            low = mid
        else:
            high = mid
    return low


def cost(direction, force: float, start: float, overrides: dict) -> str:
    """QPs and OSQP iterations per tick of one adapted walk (OsqpSolver.solve counted)."""
    from ismpc_core import planner as planner_module
    from ismpc_core.solvers import OsqpSolver
    counts, iterations = [], []
    solve, step = OsqpSolver.solve, planner_module.GaitPlanner.step

    def counted_solve(self):
        result = solve(self)
        counts[-1] += 1
        iterations[-1] += result.iterations
        return result

    def counted_step(self, *args, **kwargs):
        counts.append(0)
        iterations.append(0)
        return step(self, *args, **kwargs)
    OsqpSolver.solve, planner_module.GaitPlanner.step = counted_solve, counted_step
    try:
        ok = survives(force, direction, start, True, overrides)
    finally:
        OsqpSolver.solve, planner_module.GaitPlanner.step = solve, step
    c, it = np.array(counts), np.array(iterations)
    many = c > 1
    return (f'{"survived" if ok else "fell or FALLBACK/STOPPED"}; {int(many.sum())} ticks '
            f'solved more than one QP (median {np.median(c[many]) if many.any() else 0:.0f}, '
            f'at most {int(c.max())}); at most {int(it.max())} OSQP iterations in a tick '
            f'(median tick {np.median(it):.0f})')


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--time', type=float, default=3.95, help='push start [s]')
    parser.add_argument('--directions', nargs='+', choices=sorted(DIRECTIONS),
                        default=list(DIRECTIONS))
    parser.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                        help='a planner parameter (YAML value), both columns')
    parser.add_argument('--cost', nargs='+', metavar='DIRECTION=FORCE',
                        help='instead: the QPs per tick of these adapted walks')
    args = parser.parse_args()
    overrides = {}
    for item in args.set:
        key, _, value = item.partition('=')
        overrides[key.strip()] = yaml.safe_load(value)
    if args.cost:
        for item in args.cost:
            name, _, force = item.partition('=')
            print(f'{name} {float(force):.1f} N from {args.time} s, adapted: '
                  f'{cost(DIRECTIONS[name], float(force), args.time, overrides)}', flush=True)
        return 0
    print(f'LIP push margins [N], 0.1 s from {args.time} s, walking 0.08 m/s, robot timing'
          f'{", " + str(overrides) if overrides else ""}:')
    print('| direction | fixed timing | adapted |')
    print('|---|---|---|')
    for name in args.directions:
        fixed = largest(DIRECTIONS[name], args.time, False, overrides)
        adapted = largest(DIRECTIONS[name], args.time, True, overrides)
        print(f'| {name} | {fixed:.1f} | {adapted:.1f} |', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
