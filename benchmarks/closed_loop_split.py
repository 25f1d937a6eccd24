"""Real-time factor of the whole closed loop and its time split per node (a benchmark).

Runs `ismpc walk --plant pybullet` (physics + scenario_player, nao_sim_bridge,
state_estimator, gait_planner, whole_body + recording) on a scenario and times every callback
of every node with the process CPU clock (immune to other processes' load) and the wall clock.
The physics runs in the bridge's child process (`physics_process`, the default) in parallel
with this process: its CPU time is printed on its own line, and the bridge's share here is
handing commands over, collecting the sample and building its messages (with
`--in-process` the bridge's share includes the physics stepping). Publishing (serialise,
record, enqueue) and delivery (deserialise) are the runtime's and are counted separately from
the runtime's own statistics. The real-time factor is printed for the whole `run_walk` call
(start-up, the loop, bag close and analysis) and for the closed loop alone.

    python benchmarks/closed_loop_split.py [--scenario config/scenarios/straight.yaml]
        [--in-process]
"""

import argparse
import collections
import functools
from pathlib import Path
import tempfile
import time

from ismpc_core.scenario import load_scenario

REPO = Path(__file__).resolve().parents[1]

NODES = {
    'nao_sim_bridge': ('ismpc_ros.nodes.nao_sim_bridge', 'NaoSimBridgeNode'),
    'state_estimator': ('ismpc_ros.nodes.state_estimator', 'StateEstimatorNode'),
    'gait_planner': ('ismpc_ros.nodes.gait_planner', 'GaitPlannerNode'),
    'whole_body': ('ismpc_ros.nodes.whole_body', 'WholeBodyNode'),
    'scenario_player': ('ismpc_ros.nodes.scenario_player', 'ScenarioPlayerNode'),
}


def _instrument(totals):
    """Wrap every `_on_*`, `_tick`, `_cycle`, ... callback method of the node classes."""
    import importlib
    for node, (module, cls_name) in NODES.items():
        cls = getattr(importlib.import_module(module), cls_name)
        for name in list(vars(cls)):
            if not (name.startswith('_on_') or name in ('_tick', '_cycle', '_publish_command',
                                                        '_push_timer')):
                continue
            method = getattr(cls, name)

            def timed(self, *args, _method=method, _node=node, **kwargs):
                c0, w0 = time.process_time(), time.perf_counter()
                try:
                    return _method(self, *args, **kwargs)
                finally:
                    totals[_node][0] += time.process_time() - c0
                    totals[_node][1] += time.perf_counter() - w0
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
    args = parser.parse_args()
    totals = collections.defaultdict(lambda: [0.0, 0.0])
    _instrument(totals)
    from ismpc_ros import walk
    from ismpc_ros.runtime import Runtime

    runtimes = []
    original_init = Runtime.__init__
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
    speed_before = machine_speed()
    with tempfile.TemporaryDirectory() as out:
        c0, w0 = time.process_time(), time.perf_counter()
        summary = walk.run_walk(scenario, out, plant='pybullet', plots=False,
                                physics_process=not args.in_process)
        cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    sim = summary['duration']
    speed_after = machine_speed()
    print(f'machine speed: a reference Python loop took {speed_before:.2f} s before the run and '
          f'{speed_after:.2f} s after (lower is faster; compare runs by it)')
    stats = runtimes[-1].stats if runtimes else {}
    print(f'{args.scenario}: {sim:.1f} s simulated in {wall:.1f} s wall ({cpu:.1f} s CPU): '
          f'real-time factor {sim / wall:.2f} (wall), {sim / cpu:.2f} (CPU); '
          f'fell: {summary["fell"]}')
    print(f'closed loop alone (summary.json: no start-up, bag close or analysis): '
          f'{summary["loop_seconds"]:.1f} s wall, real-time factor '
          f'{summary["real_time_factor"]:.2f}; start-up {summary["startup_seconds"]:.1f} s')
    if worker_cpu and worker_cpu[-1] > 0.0:
        print(f'physics process: {worker_cpu[-1]:.1f} s CPU ({1e3 * worker_cpu[-1] / sim:.1f} ms '
              'per sim s: stepping, contacts, sensors), in parallel with this process')
    print(f'{"node":18s} {"CPU s":>7s} {"% CPU":>6s} {"ms per sim s":>13s}')
    accounted = 0.0
    for node, (c, _) in sorted(totals.items(), key=lambda kv: -kv[1][0]):
        accounted += c
        print(f'{node:18s} {c:7.2f} {100 * c / cpu:5.1f}% {1e3 * c / sim:13.1f}')
    pub = stats.get('publish_seconds', 0.0)
    dlv = stats.get('deliver_seconds', 0.0)
    print(f'{"runtime publish":18s} {pub:7.2f} {100 * pub / cpu:5.1f}%  '
          f'(inside the callbacks above: serialise, record, enqueue)')
    print(f'{"runtime deliver":18s} {dlv:7.2f} {100 * dlv / cpu:5.1f}%  (deserialise)')
    rest = cpu - accounted - dlv
    print(f'{"other":18s} {rest:7.2f} {100 * rest / cpu:5.1f}%  '
          f'(scheduling, bag close, analysis, start-up)')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
