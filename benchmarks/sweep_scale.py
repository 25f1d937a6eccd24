"""Scale of `ismpc sweep`: the same 32-point sweep sequentially, on the local pool and on Ray.

The points are short robot walks (`--duration` s of the straight scenario, 0.08 m/s from
1 s, physics in the walk's process as sweeps run it), one per seed. Prints, per executor:
the sweep's wall time, its speed-up over sequential, the mean wall and CPU time per point, and for
Ray its start-up time and its overhead per point against the local pool with as many
workers; then the peak resident memory of one point's process tree, also with the physics
in a child process (`physics_in_process: false`). Prints the load average before and after.

    python benchmarks/sweep_scale.py [--points 32] [--duration 3.0] [--workers 2] [--no-ray]

No asserts: the numbers go in docs/sweeps.md.
"""

import argparse
import os
from pathlib import Path
import statistics
import sys
import tempfile
import time

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this tree, not an installed copy

from ismpc_ros.sweeps.executors import LocalExecutor, RayExecutor, default_workers
from ismpc_ros.sweeps.run import run_sweep
from ismpc_ros.sweeps.spec import parse_spec

REPO = Path(__file__).resolve().parents[1]


def _spec(points: int, duration: float, physics_in_process: bool = True):
    return parse_spec({
        'scenario': str(REPO / 'config' / 'scenarios' / 'straight.yaml'),
        'duration': duration, 'axes': {'seed': {'values': list(range(points))}},
        'metrics': ['fell', 'distance'], 'timeout': 600,
        'physics_in_process': physics_in_process}, 'sweep_scale')


def _timed(spec, executor, out):
    start = time.perf_counter()
    rows = run_sweep(spec, out, executor=executor)
    wall = time.perf_counter() - start
    bad = [r for r in rows if r['status'] != 'ok']
    if bad:
        print(f'  {len(bad)} point(s) not ok: {bad[0]["status"]} {bad[0]["message"]}')
    return wall, rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--points', type=int, default=32)
    parser.add_argument('--duration', type=float, default=3.0, help='[s] simulated per walk')
    parser.add_argument('--workers', type=int, default=default_workers())
    parser.add_argument('--no-ray', action='store_true')
    args = parser.parse_args()
    print(f'load average before: {os.getloadavg()}')
    print(f'{args.points} walks of {args.duration} s (straight, robot), '
          f'{args.workers} workers')
    spec = _spec(args.points, args.duration)
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for label, workers in (('sequential', 1), ('local pool', args.workers)):
            executor = LocalExecutor(workers)
            try:
                results[label] = _timed(spec, executor, Path(tmp) / label.replace(' ', '_'))
            finally:
                executor.close()
        if not args.no_ray:
            start = time.perf_counter()
            executor = RayExecutor(workers=args.workers)
            ray_start = time.perf_counter() - start
            try:
                results['ray (local)'] = _timed(spec, executor, Path(tmp) / 'ray')
            finally:
                executor.close()
        sequential = results['sequential'][0]
        for label, (wall, rows) in results.items():
            per_point = statistics.mean(r['seconds'] for r in rows)
            cpu = statistics.mean(r['cpu_seconds'] or 0.0 for r in rows)
            print(f'{label:12s}: {wall:7.1f} s, speed-up {sequential / wall:4.2f}, '
                  f'{per_point:5.2f} s per point (its own wall time), {cpu:4.2f} s of CPU')
        if 'ray (local)' in results:
            overhead = (results['ray (local)'][0] - results['local pool'][0]) / args.points
            print(f'ray start-up {ray_start:.1f} s (not in its sweep time); overhead per '
                  f'point against the local pool: {overhead * 1e3:+.0f} ms')
        rss = [r['peak_rss_mb'] for r in results['local pool'][1]]
        print(f'peak memory of a point (walk process, physics in it): mean '
              f'{statistics.mean(rss):.0f} MB, max {max(rss):.0f} MB')
        executor = LocalExecutor(1)
        try:
            _, rows = _timed(_spec(2, args.duration, physics_in_process=False), executor,
                             Path(tmp) / 'physics_child')
        finally:
            executor.close()
        print(f'peak memory of a point with the physics in a child process: '
              f'{max(r["peak_rss_mb"] for r in rows):.0f} MB (both processes)')
    print(f'load average after: {os.getloadavg()}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
