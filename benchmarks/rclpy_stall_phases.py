"""One SIGSTOP of a node process at chosen moments of an rclpy walk, for one or more trees
alternated: falls per tree. A benchmark (docs/stalls.md, "A whole_body stall in single support
under rclpy").

    python benchmarks/rclpy_stall_phases.py [--node whole_body] [--stall 0.5]
        [--at 4.0 4.05 ...] [--trees TREE ...] [--load] [--out out/rclpy_stall_phases]

Each run is `ismpc walk --middleware rclpy` of the test's walk (8 s, 0.1 m/s from 1 s; every
node its own process, the PyBullet NAO, real time) started in a tree (its own packages: the
walk runs with the tree as its working directory); once the walk's /clock reaches an `--at`
time, `--node`'s process is stopped for `--stall` s of wall time. For every `--at` time the
trees run one after the other, so that the machine's drift falls on all of them alike. A fall
under rclpy after a single 0.3 s stall is rare (3 in 34 runs of the CI test), too rare to tell
two trees apart in an afternoon; 0.5 s stalls fall in about one run in five, which an A/B of
ten or twenty moments per tree can resolve. Prints each run and the falls per tree, with the
load average; no asserts. Needs the pip route's ROS build (`ismpc ros-build`), run in its venv.
"""

import argparse
import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this tree, not an installed copy
sys.path.insert(0, str(Path(__file__).resolve().parent))

import rclpy_stalls  # the SimClock and process lookup of the random-stall benchmark

REPO = Path(__file__).resolve().parents[1]
DURATION = 8.0  # [s] as test/ros/test_ros_stalls_rclpy.py
SPEED = 0.1  # [m/s] from 1 s


def run_one(tree: Path, at: float, args, directory: Path, index: int = 0) -> dict:
    """One walk in `tree` with `args.node` stopped at sim time `at`; its summary's outcome."""
    directory.mkdir(parents=True, exist_ok=True)
    scenario = directory / 'walk.yaml'
    scenario.write_text(f'duration: {DURATION}\ncommands:\n  - {{t: 0.0, vx: 0.0}}\n'
                        f'  - {{t: 1.0, vx: {SPEED}}}\n', encoding='utf-8')
    domain = 100 + (os.getpid() + index) % 100  # a domain per run: no talk with a late exit
    clock = rclpy_stalls.SimClock(domain)
    try:
        walk = subprocess.Popen([sys.executable, '-m', 'ismpc_ros.cli', 'walk', '--middleware',
                                 'rclpy', '--scenario', str(scenario), '--out',
                                 str(directory / 'run'), '--overwrite', '--no-plots',
                                 '--domain-id', str(domain)], cwd=tree,
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        pid, stopped = None, None
        while walk.poll() is None and pid is None:
            pid = rclpy_stalls._node_pids(walk.pid).get(args.node)
            time.sleep(0.05)
        while walk.poll() is None and clock.now < at:
            time.sleep(0.005)
        if walk.poll() is None and pid is not None:
            stopped = clock.now
            os.kill(pid, signal.SIGSTOP)
            time.sleep(args.stall)
            os.kill(pid, signal.SIGCONT)
        walk.communicate(timeout=300)
    finally:
        clock.close()
    summary = json.loads((directory / 'run' / 'summary.json').read_text())
    return {'tree': str(tree), 'at': at, 'stopped_at': stopped, 'fell': summary['fell'],
            'fall_time': summary['fall_time'], 'cop_in_support': summary['cop_in_support'],
            'real_time_factor': summary['real_time_factor'], 'load': os.getloadavg()[0]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--node', default='whole_body', choices=rclpy_stalls.NODES)
    parser.add_argument('--stall', type=float, default=0.5, help='[s] of wall time')
    parser.add_argument('--at', nargs='+', type=float,
                        default=[4.0 + 0.05 * i for i in range(10)],
                        help="[s] of the walk's sim time (default: 4.0 to 4.45, a gait cycle)")
    parser.add_argument('--trees', nargs='+', default=[str(REPO)],
                        help='source trees to compare (default: this one)')
    parser.add_argument('--load', action='store_true', help='one busy loop per core beside')
    parser.add_argument('--out', default='out/rclpy_stall_phases')
    parser.add_argument('--json', default=None)
    args = parser.parse_args()
    trees = [Path(t).resolve() for t in args.trees]
    out = Path(args.out)
    loops = rclpy_stalls._busy_loops() if args.load else []
    results = []
    try:
        for i, at in enumerate(args.at):
            for k, tree in enumerate(trees):
                r = run_one(tree, at, args, out / f'tree{k}' / f'{i:02d}_{at:.2f}',
                            i * len(trees) + k)
                results.append(r)
                outcome = f'FELL at {r["fall_time"]:.2f} s' if r['fell'] else 'walks'
                print(f'{tree.name:16s} stop at {at:5.2f} s ({r["stopped_at"] or 0.0:.3f}): '
                      f'{outcome}, CoP in '
                      f'support {r["cop_in_support"]:.3f}, real-time factor '
                      f'{r["real_time_factor"]:.2f}, load {r["load"]:.1f}', flush=True)
    finally:
        for loop in loops:
            loop.kill()
    for tree in trees:
        mine = [r for r in results if r['tree'] == str(tree)]
        print(f'{tree}: {sum(r["fell"] for r in mine)} of {len(mine)} fell '
              f'({args.node} stopped {args.stall} s)')
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2) + '\n', encoding='utf-8')


if __name__ == '__main__':
    main()
