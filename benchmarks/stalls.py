"""A node that stalls mid-walk (`Runtime.stall`): fall, deadlock or walk on? A benchmark.

The robot (`ismpc walk --plant pybullet`'s graph, the standalone runtime) is commanded
0.1 m/s from 0.5 s and walks once whole_body stands it (walk/ready at 1.03 s: its CoM height
blend); its first touchdown is at 1.14 s and a step lasts 0.25 s (0.05 s double support,
config/gait_planner.yaml), so touchdowns are at 1.14 + 0.25 k s. One node stalls for D s
(its timers do not fire and it receives nothing, while the physics and every other node go
on; its queues keep what their QoS depth keeps) from a gait phase of the step that starts at
3.64 s, the 11th touchdown (before the planner waited for walk/ready the walk started at
0.5 s, first touchdown 0.61 s, and this step was the one at 3.11 s: the same step of the
walk, the same phases):

- `double`: 3.665 s, mid double support;
- `early_single`: 3.72 s, 0.03 s into single support (the swing foot has just lifted);
- `late_single`: 3.86 s, 0.03 s before the planned touchdown.

The walk goes on for 3 s after the stall ends. Outcome: `fell` (the bridge's fall detection),
`deadlock` (not fallen, but the torso moved less than 40 % of the commanded 0.1 m/s over the
last 2 s), else `walks`. Printed per node, stall length and phase, with the distance walked
in the last 2 s; no asserts.

    python benchmarks/stalls.py [--nodes ...] [--lengths 0.1 0.3 0.5 1.0] [--phases ...]
        [--planner KEY=VALUE ...] [--workers 2] [--json FILE]
"""

import argparse
from concurrent.futures import ProcessPoolExecutor
import json
import os
from pathlib import Path
import sys
import tempfile

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this tree, not an installed copy

SPEED = 0.1  # [m/s]
START = 0.5  # [s] the command starts
TOUCHDOWN = 3.64  # [s] the step the stalls start in: the 11th touchdown, 1.14 + 0.25 k s
PHASES = {'double': TOUCHDOWN + 0.025, 'early_single': TOUCHDOWN + 0.08,
          'late_single': TOUCHDOWN + 0.22}
NODES = ('state_estimator', 'gait_planner', 'whole_body')
LENGTHS = (0.1, 0.3, 0.5, 1.0)
AFTER = 3.0  # [s] walked after the stall
WINDOW = 2.0  # [s] the last seconds the deadlock test looks at


def _scenario(duration: float, planner: dict | None = None):
    from ismpc_core.scenario import Command, Scenario
    from ismpc_core.types import VelocityReference
    return Scenario(duration=duration, commands=(Command(0.0, VelocityReference()),
                                                 Command(START, VelocityReference(SPEED))),
                    name='stall', planner=dict(planner or {}))


def run_one(node: str | None, length: float, phase: str, planner: dict | None = None) -> dict:
    """One walk with one stall (node None: no stall, the reference); `planner`: overrides of
    the planner's parameters (a scenario's planner section)."""
    from ismpc_ros.bags import reading
    from ismpc_ros.runs.standalone import run_walk
    start = PHASES[phase]
    duration = start + length + AFTER

    def inject(runtime, _nodes):
        if node is not None:
            runtime.stall(node, start, length)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / 'run'
        summary = run_walk(_scenario(duration, planner), out, plots=False,
                           on_start=inject)
        run = reading.read_run(out)
    series = run.true_yaw or run.true_com or run.com_state
    t = np.asarray(series.t)
    xy = np.asarray(series.values['position'])[:, :2]
    end = summary['duration']
    late = t >= end - WINDOW
    moved = float(np.linalg.norm(xy[late][-1] - xy[late][0])) if late.sum() > 1 else 0.0
    if summary['fell']:
        outcome = 'fell'
    elif moved < 0.4 * SPEED * WINDOW:
        outcome = 'deadlock'
    else:
        outcome = 'walks'
    return {'node': node, 'length': length, 'phase': phase, 'outcome': outcome,
            'moved_last_2s': moved, 'fall_time': summary['fall_time'],
            'status_counts': summary.get('mpc_status_counts')}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--nodes', nargs='+', default=list(NODES))
    parser.add_argument('--lengths', nargs='+', type=float, default=list(LENGTHS))
    parser.add_argument('--phases', nargs='+', default=list(PHASES), choices=list(PHASES))
    parser.add_argument('--workers', type=int, default=min(2, os.cpu_count() or 1))
    parser.add_argument('--planner', nargs='*', default=[], metavar='KEY=VALUE',
                        help='planner overrides, e.g. replan_divergence=0')
    parser.add_argument('--json', default=None)
    args = parser.parse_args()
    planner = {k: float(v) for k, v in (item.split('=', 1) for item in args.planner)}
    cases = [(None, 0.1, 'double')] + [(n, d, p) for n in args.nodes for d in args.lengths
                                       for p in args.phases]
    with ProcessPoolExecutor(args.workers) as pool:
        results = list(pool.map(run_one, *zip(*cases), [planner] * len(cases)))
    print(f'{"node":16s} {"stall":>6s} {"phase":13s} {"outcome":9s} {"last 2 s":>8s}')
    for r in results:
        print(f'{r["node"] or "(none)":16s} {r["length"]:6.2f} {r["phase"]:13s} '
              f'{r["outcome"]:9s} {r["moved_last_2s"]:7.3f}m')
    counts = {}
    for r in results[1:]:
        counts[r['outcome']] = counts.get(r['outcome'], 0) + 1
    print('outcomes:', counts, f'(load average {os.getloadavg()[0]:.1f})')
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2) + '\n', encoding='utf-8')


if __name__ == '__main__':
    main()
