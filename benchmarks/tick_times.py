"""Planner tick times in the closed loop: wall clock against the thread's CPU time (a benchmark).

Runs `ismpc walk --plant pybullet` on a scenario several times and times every gait_planner
tick twice: wall clock (what walk/mpc_status and `mpc_tick_max` report) and the planner
thread's CPU time (`time.thread_time`). The runs are deterministic (bit-identical bags), so the
planner does the same work at each tick of every run: a tick that is slow in one run only, or
slow in wall time only, was slowed by the machine (preemption, a stall), not by its work.

    python benchmarks/tick_times.py [--scenario config/scenarios/straight.yaml] [--runs 3]
        [--physics-in-process]

Prints, per run, the slowest ticks by wall and by CPU time, and across runs the slowest tick of
the per-tick median CPU time; no asserts.
"""

import argparse
from pathlib import Path
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this tree, not an installed copy

from ismpc_core.scenario import load_scenario

REPO = Path(__file__).resolve().parents[1]
BUDGET = 0.010  # [s] the planner's sampling period


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--scenario', default=str(REPO / 'config/scenarios/straight.yaml'))
    parser.add_argument('--runs', type=int, default=3)
    parser.add_argument('--physics-in-process', action='store_true',
                        help="nao_sim_bridge's physics_process false")
    args = parser.parse_args()
    from ismpc_ros.nodes.gait_planner import GaitPlannerNode
    from ismpc_ros.runs import standalone

    original = GaitPlannerNode._tick
    record = []

    def timed(self):
        wall, cpu = time.perf_counter(), time.thread_time()
        original(self)
        record.append((time.perf_counter() - wall, time.thread_time() - cpu))
    GaitPlannerNode._tick = timed
    scenario = load_scenario(args.scenario)
    runs = []
    for k in range(args.runs):
        record.clear()
        with tempfile.TemporaryDirectory() as out:
            standalone.run_walk(scenario, out, plant='pybullet', plots=False,
                          physics_process=not args.physics_in_process)
        ticks = np.array(record)
        runs.append(ticks)
        wall, cpu = ticks[:, 0], ticks[:, 1]
        slow_wall = np.argsort(wall)[-3:][::-1]
        slow_cpu = np.argsort(cpu)[-3:][::-1]
        print(f'run {k + 1}: {len(ticks)} ticks; slowest by wall '
              + ', '.join(f'#{i} {1e3 * wall[i]:.1f} ms (CPU {1e3 * cpu[i]:.1f})'
                          for i in slow_wall)
              + '; slowest by CPU '
              + ', '.join(f'#{i} {1e3 * cpu[i]:.1f} ms' for i in slow_cpu)
              + f'; over {1e3 * BUDGET:.0f} ms: {int(np.sum(wall > BUDGET))} by wall, '
              f'{int(np.sum(cpu > BUDGET))} by CPU')
    length = min(len(r) for r in runs)
    median_cpu = np.median(np.array([r[:length, 1] for r in runs]), axis=0)
    i = int(np.argmax(median_cpu))
    print(f'per-tick median CPU time over the runs: slowest tick #{i}, {1e3 * median_cpu[i]:.2f} '
          f'ms; p99 {1e3 * np.percentile(median_cpu, 99):.2f} ms')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
