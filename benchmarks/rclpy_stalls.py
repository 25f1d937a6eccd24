"""Random 0.3 s stalls of the node processes under real rclpy: falls and deadlocks, a table.

    python benchmarks/rclpy_stalls.py [--runs 10] [--duration 30] [--stall 0.3]
        [--every 3.0] [--seed 1] [--nodes state_estimator gait_planner whole_body]
        [--load] [--out out/rclpy_stalls] [--json FILE]

Each run is `ismpc walk --middleware rclpy` (every node its own process, the PyBullet NAO,
real time) of a `--duration` s walk at 0.1 m/s from 1 s. From 3 s on, every `--every` s
of simulated time (the walk's /clock; jittered by up to half of it, seeded), one node process
drawn at random is stopped with SIGSTOP for `--stall` s (wall time) and continued with SIGCONT,
as the operating system would stall it.
`--load`: one busy loop per core beside the walk (a robot's loaded computer). Outcome per run:
`fell` (the bridge's fall detection), `deadlock` (not fallen, but the torso moved less than
40 % of the commanded distance over the last 4 s of walking), else `walks`. Prints the
stalls of each run and the outcomes, with the load average. Needs the pip route's ROS build
(`pip install -e '.[ros]' && ismpc ros-build`). No asserts: a benchmark.
"""

import argparse
import json
import os
from pathlib import Path
import random
import signal
import subprocess
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this tree, not an installed copy

REPO = Path(__file__).resolve().parents[1]
SPEED = 0.1  # [m/s]
START = 1.0  # [s] the command starts
WINDOW = 4.0  # [s] the deadlock test looks at the last seconds of walking
NODES = ('state_estimator', 'gait_planner', 'whole_body')


def _scenario(directory: Path, duration: float) -> Path:
    path = directory / 'stalls.yaml'
    path.write_text(f'description: {SPEED} m/s for {duration} s under random stalls\n'
                    f'duration: {duration}\ncommands:\n  - {{t: 0.0, vx: 0.0}}\n'
                    f'  - {{t: {START}, vx: {SPEED}}}\n', encoding='utf-8')
    return path


def _node_pids(root: int) -> dict[str, int]:
    """Node executable name -> pid among the descendants of `root` (from /proc)."""
    children: dict[int, list[int]] = {}
    for entry in os.listdir('/proc'):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f'/proc/{entry}/stat').read_text()
            ppid = int(stat.rsplit(')', 1)[1].split()[1])
        except (OSError, ValueError, IndexError):
            continue
        children.setdefault(ppid, []).append(int(entry))
    found, todo = {}, [root]
    while todo:
        pid = todo.pop()
        for child in children.get(pid, []):
            todo.append(child)
            try:
                argv = Path(f'/proc/{child}/cmdline').read_bytes().split(b'\0')
            except OSError:
                continue
            for arg in argv[1:3]:
                name = os.path.basename(arg.decode(errors='replace'))
                if name in NODES:
                    found[name] = child
    return found


class SimClock:
    """The walk's simulated time, from its /clock (a watcher node on the walk's domain, spun
    in a thread of its own): stalls are placed in sim time, since a loaded machine starts the
    walk late and runs it slower than the wall clock. Needs rclpy."""

    def __init__(self, domain_id: int):
        import threading

        import rclpy
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock
        self._rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=int(domain_id))
        self.node = rclpy.create_node('stall_clock', context=self.context)
        self.now = -1.0  # [s] the last /clock (-1: none yet)
        qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
        self.node.create_subscription(Clock, '/clock', self._on_clock, qos)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _on_clock(self, msg) -> None:
        self.now = msg.clock.sec + msg.clock.nanosec * 1e-9

    def _spin(self) -> None:
        try:
            while self.context.ok():
                self.executor.spin_once(timeout_sec=0.05)
        except Exception:  # noqa: BLE001 (the context shut down under the spin)
            pass

    def close(self) -> None:
        self._rclpy.try_shutdown(context=self.context)
        self._thread.join(timeout=2.0)
        self.node.destroy_node()


def _busy_loops() -> list[subprocess.Popen]:
    return [subprocess.Popen([sys.executable, '-c', 'while True: pass'])
            for _ in range(os.cpu_count() or 1)]


def run_one(index: int, args, out: Path) -> dict:
    rng = random.Random(args.seed * 1000 + index)
    directory = out / f'run{index:02d}'
    domain = 100 + (os.getpid() + index) % 100
    clock = SimClock(domain)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            scenario = _scenario(Path(tmp), args.duration)
            command = [sys.executable, '-m', 'ismpc_ros.cli', 'walk', '--middleware', 'rclpy',
                       '--plant', 'pybullet', '--scenario', str(scenario), '--out',
                       str(directory), '--overwrite', '--no-plots', '--domain-id', str(domain)]
            walk = subprocess.Popen(command, cwd=REPO, stdout=subprocess.PIPE,
                                    stderr=subprocess.STDOUT, text=True)
            stalls, pids = [], {}
            next_stall = 3.0 + rng.uniform(0.0, args.every)  # [s] sim time
            while walk.poll() is None:
                time.sleep(0.01)
                if len(pids) < len(args.nodes):
                    pids = {n: p for n, p in _node_pids(walk.pid).items() if n in args.nodes}
                    continue
                now = clock.now
                if now >= next_stall and now < args.duration - WINDOW:
                    node = rng.choice(list(args.nodes))
                    try:
                        os.kill(pids[node], signal.SIGSTOP)
                        time.sleep(args.stall)
                        os.kill(pids[node], signal.SIGCONT)
                    except ProcessLookupError:
                        break
                    stalls.append((round(now, 2), node))
                    next_stall = now + args.every * rng.uniform(0.5, 1.5)
            log = walk.stdout.read() if walk.stdout else ''
    finally:
        clock.close()
    summary_path = directory / 'summary.json'
    if not summary_path.is_file():
        return {'run': index, 'outcome': 'error', 'stalls': stalls, 'log': log[-1500:]}
    summary = json.loads(summary_path.read_text())
    from ismpc_ros.bags import reading
    data = reading.read_run(directory)
    series = data.true_yaw or data.true_com or data.com_state
    t = np.asarray(series.t)
    xy = np.asarray(series.values['position'])[:, :2]
    end = float(summary.get('duration') or t[-1])
    late = (t >= end - WINDOW) & (t <= end)
    moved = float(np.linalg.norm(xy[late][-1] - xy[late][0])) if late.sum() > 1 else 0.0
    outcome = 'fell' if summary.get('fell') else (
        'deadlock' if moved < 0.4 * SPEED * WINDOW else 'walks')
    return {'run': index, 'outcome': outcome, 'moved_last': moved,
            'fall_time': summary.get('fall_time'), 'stalls': stalls,
            'status_counts': summary.get('mpc_status_counts')}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--runs', type=int, default=10)
    parser.add_argument('--duration', type=float, default=30.0)
    parser.add_argument('--stall', type=float, default=0.3)
    parser.add_argument('--every', type=float, default=3.0)
    parser.add_argument('--seed', type=int, default=1)
    parser.add_argument('--nodes', nargs='+', default=list(NODES), choices=list(NODES))
    parser.add_argument('--load', action='store_true')
    parser.add_argument('--out', default='out/rclpy_stalls')
    parser.add_argument('--json', default=None)
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    loops = _busy_loops() if args.load else []
    results = []
    try:
        for i in range(args.runs):
            before = os.getloadavg()[0]
            r = run_one(i, args, out)
            r['load'] = (before, os.getloadavg()[0])
            results.append(r)
            stalled = ', '.join(f'{node} at {t:.1f} s' for t, node in r['stalls'])
            print(f'run {i:2d}: {r["outcome"]:8s} (load {before:.1f}-{r["load"][1]:.1f}) '
                  f'stalls: {stalled}', flush=True)
            if r['outcome'] == 'error':
                print(r['log'], file=sys.stderr)
    finally:
        for loop in loops:
            loop.kill()
    counts = {}
    for r in results:
        counts[r['outcome']] = counts.get(r['outcome'], 0) + 1
    print('outcomes:', counts, f'({len(results)} runs of {args.duration:.0f} s, stalls of '
          f'{args.stall} s{", loaded" if args.load else ""})')
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2) + '\n', encoding='utf-8')


if __name__ == '__main__':
    main()
