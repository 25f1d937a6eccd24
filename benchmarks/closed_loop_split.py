"""Real-time factor of the whole closed loop and its time split per node (a benchmark).

Runs `ismpc walk --plant pybullet` (physics + scenario_player, nao_sim_bridge,
state_estimator, gait_planner, whole_body, walk_visualizer, robot_state + recording) on a
scenario and times every callback of every node with the process CPU clock (immune to other
processes' load) and the wall clock.
The physics runs in the bridge's child process (`physics_process`, the default) in parallel
with this process: its CPU time is printed on its own line, and the bridge's share here is
handing commands over, collecting the sample and building its messages (with
`--in-process` the bridge's share includes the physics stepping). Publishing (serialise,
record, enqueue) and delivery (deserialise) are the runtime's and are counted separately from
the runtime's own statistics. The real-time factor is printed for the whole `run_walk` call
(start-up, the loop, bag close and analysis) and for the closed loop alone (summary.json's
`real_time_factor`). CPU is given per process: this one (the nodes, the runtime, recording)
and the physics child, and their sum per simulated second; the per-node shares are of this
process's CPU. The load average before and after is printed with the numbers, since the
machine's other work slows the wall clock (not the CPU figures).

    python benchmarks/closed_loop_split.py [--scenario config/scenarios/straight.yaml]
        [--in-process] [--json FILE]

--json FILE writes the same numbers: {"scenario", "simulated_seconds", "wall_seconds",
"real_time_factor", "loop_real_time_factor", "cpu_seconds": {"this_process",
"physics_process", "total_per_sim_second", "this_process_in_loop"},
"this_process_loop_wait_fraction", "nodes": {name: {"cpu_seconds", "wall_seconds",
"cpu_ms_per_sim_second"}}, "runtime": {...}, "machine_speed", "load_average", "fell"}.
"""

import argparse
import collections
import functools
import json
import os
from pathlib import Path
import sys
import tempfile
import time

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this tree, not an installed copy

from ismpc_core.scenario import load_scenario

REPO = Path(__file__).resolve().parents[1]

NODES = {
    'nao_sim_bridge': ('ismpc_ros.nodes.nao_sim_bridge', 'NaoSimBridgeNode'),
    'state_estimator': ('ismpc_ros.nodes.state_estimator', 'StateEstimatorNode'),
    'gait_planner': ('ismpc_ros.nodes.gait_planner', 'GaitPlannerNode'),
    'whole_body': ('ismpc_ros.nodes.whole_body', 'WholeBodyNode'),
    'scenario_player': ('ismpc_ros.nodes.scenario_player', 'ScenarioPlayerNode'),
    # the viewer's nodes (issue 13), on timers of their own: before they were in 'other'
    'walk_visualizer': ('ismpc_ros.nodes.walk_visualizer', 'WalkVisualizerNode'),
    'robot_state': ('ismpc_ros.nodes.robot_state', 'RobotStateNode'),
}


def _instrument(totals):
    """Wrap every `_on_*`, `_tick`, `_cycle`, ... callback method of the node classes.

    A wrapped method called from another one of the same node (the bridge's `_tick` calls its
    `_cycle`) is counted once, in the outer call: before, the bridge's time was counted twice.
    """
    import importlib
    depth = collections.Counter()
    for node, (module, cls_name) in NODES.items():
        cls = getattr(importlib.import_module(module), cls_name)
        for name in list(vars(cls)):
            if not (name.startswith('_on_') or name in ('_tick', '_cycle', '_publish_command',
                                                        '_push_timer', '_publish')):
                continue
            method = getattr(cls, name)

            def timed(self, *args, _method=method, _node=node, **kwargs):
                if depth[_node]:
                    return _method(self, *args, **kwargs)
                depth[_node] += 1
                c0, w0 = time.process_time(), time.perf_counter()
                try:
                    return _method(self, *args, **kwargs)
                finally:
                    totals[_node][0] += time.process_time() - c0
                    totals[_node][1] += time.perf_counter() - w0
                    depth[_node] -= 1
            setattr(cls, name, functools.wraps(method)(timed))


def machine_speed() -> float:
    """Seconds a fixed pure-Python loop takes now. This VM's speed drifts by up to 1.7x for
    minutes at a time, so the real-time factor is printed next to it, to compare runs."""
    start = time.perf_counter()
    total = 0
    for i in range(10_000_000):
        total += i
    return time.perf_counter() - start


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--scenario', default=str(REPO / 'config/scenarios/straight.yaml'))
    parser.add_argument('--in-process', action='store_true',
                        help='the physics in this process (nao_sim_bridge physics_process false)')
    parser.add_argument('--json', metavar='FILE', help='also write the numbers as JSON')
    args = parser.parse_args()
    totals = collections.defaultdict(lambda: [0.0, 0.0])
    _instrument(totals)
    from ismpc_ros.runs import standalone
    from ismpc_ros.runtime import Runtime

    runtimes = []
    original_init = Runtime.__init__
    # the main process's CPU inside the loop alone (Runtime.run), without start-up and analysis
    loop_cpu = [0.0, 0.0]
    original_run = Runtime.run

    def timed_run(self, *a, **kw):
        c0, w0 = time.process_time(), time.perf_counter()
        try:
            return original_run(self, *a, **kw)
        finally:
            loop_cpu[0] += time.process_time() - c0
            loop_cpu[1] += time.perf_counter() - w0
    Runtime.run = timed_run
    from ismpc_ros.nodes.nao_sim_bridge import NaoSimBridgeNode
    worker_cpu = []
    original_close = NaoSimBridgeNode.close

    def close(self):
        worker_cpu.append(self.sim.worker_cpu_seconds())
        original_close(self)
    NaoSimBridgeNode.close = close

    def keep(self, *a, **kw):
        original_init(self, *a, **kw)
        runtimes.append(self)
    Runtime.__init__ = keep
    scenario = load_scenario(args.scenario)
    load_before = load_average()
    speed_before = machine_speed()
    with tempfile.TemporaryDirectory() as out:
        c0, w0 = time.process_time(), time.perf_counter()
        summary = standalone.run_walk(scenario, out, plant='pybullet', plots=False,
                                physics_process=not args.in_process)
        cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    sim = summary['duration']
    speed_after = machine_speed()
    load_after = load_average()
    physics = worker_cpu[-1] if worker_cpu and worker_cpu[-1] > 0.0 else 0.0
    print(f'load average before / after: {load_before} / {load_after}')
    print(f'machine speed: a reference Python loop took {speed_before:.2f} s before the run and '
          f'{speed_after:.2f} s after (lower is faster; compare runs by it)')
    stats = runtimes[-1].stats if runtimes else {}
    print(f'{args.scenario}: {sim:.1f} s simulated in {wall:.1f} s wall: real-time factor '
          f'{sim / wall:.2f}; fell: {summary["fell"]}')
    print(f'closed loop alone (summary.json: no start-up, bag close or analysis): '
          f'{summary["loop_seconds"]:.1f} s wall, real-time factor '
          f'{summary["real_time_factor"]:.2f}; start-up {summary["startup_seconds"]:.1f} s')
    print(f'CPU: this process {cpu:.1f} s ({1e3 * cpu / sim:.0f} ms per sim s), physics '
          f'process {physics:.1f} s ({1e3 * physics / sim:.0f} ms per sim s'
          + (', in parallel with this one)' if physics else ': in this process)')
          + f'; together {(cpu + physics) / sim:.2f} s per sim s')
    idle = 1.0 - loop_cpu[0] / loop_cpu[1] if loop_cpu[1] > 0.0 else float('nan')
    print(f'this process inside the loop: {1e3 * loop_cpu[0] / sim:.0f} ms CPU per sim s '
          f'({100 * idle:.0f} % of its loop time waiting: for the physics process, or for a core)')
    print(f'{"node":18s} {"CPU s":>7s} {"% of this process":>18s} {"ms per sim s":>13s}')
    accounted = 0.0
    nodes = {}
    for node, (c, w) in sorted(totals.items(), key=lambda kv: -kv[1][0]):
        accounted += c
        nodes[node] = {'cpu_seconds': c, 'wall_seconds': w, 'cpu_ms_per_sim_second': 1e3 * c / sim}
        print(f'{node:18s} {c:7.2f} {100 * c / cpu:17.1f}% {1e3 * c / sim:13.1f}')
    pub = stats.get('publish_seconds', 0.0)
    dlv = stats.get('deliver_seconds', 0.0)
    print(f'{"runtime publish":18s} {pub:7.2f} {100 * pub / cpu:17.1f}%  '
          f'(inside the callbacks above: serialise, record, enqueue)')
    print(f'{"runtime deliver":18s} {dlv:7.2f} {100 * dlv / cpu:17.1f}%  (deserialise)')
    rest = cpu - accounted - dlv
    print(f'{"other":18s} {rest:7.2f} {100 * rest / cpu:17.1f}%  '
          f'(scheduling, bag close, analysis, start-up)')
    if args.json:
        result = {
            'scenario': str(args.scenario), 'physics_in_process': bool(args.in_process),
            'simulated_seconds': sim, 'wall_seconds': wall, 'real_time_factor': sim / wall,
            'loop_seconds': summary['loop_seconds'],
            'loop_real_time_factor': summary['real_time_factor'],
            'startup_seconds': summary['startup_seconds'], 'fell': summary['fell'],
            'cpu_seconds': {'this_process': cpu, 'physics_process': physics,
                            'total_per_sim_second': (cpu + physics) / sim,
                            'this_process_in_loop': loop_cpu[0]},
            'this_process_loop_wait_fraction': idle,
            'nodes': nodes,
            'runtime': {'publish_seconds': pub, 'deliver_seconds': dlv, 'other_seconds': rest},
            'machine_speed': {'before_seconds': speed_before, 'after_seconds': speed_after},
            'load_average': {'before': load_before, 'after': load_after},
        }
        with open(args.json, 'w') as f:
            json.dump(result, f, indent=2)
        print(f'wrote {args.json}')
    return 0


def load_average() -> str:
    """The 1, 5 and 15 min load averages as text ('n/a' where the OS has none)."""
    try:
        return ' '.join(f'{v:.2f}' for v in os.getloadavg())
    except OSError:
        return 'n/a'


if __name__ == '__main__':
    raise SystemExit(main())
