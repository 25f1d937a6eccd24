"""CPU per node process of the robot walk under real rclpy: the suite's share of one core.

Issue 28's third target: the state estimator, the gait planner and the whole-body controller
(each its own process, as on the robot) within 0.20 of one core together at 100 Hz, on a
20 s walk of the simulated NAO under `ismpc walk --middleware rclpy`. Printed, never asserted.

    python benchmarks/node_cpu.py [--runs 1] [--layout processes|composed] [--tree DIR]
        [--callbacks] [--json FILE]
    python benchmarks/node_cpu.py --standalone [--tree DIR]
    python benchmarks/node_cpu.py --receive PAIRS

Run it with the ROS venv's python (`ismpc ros-build`). Each run walks `SCENARIO` (0.08 m/s
from t = 1 s to 20 s) on the wall clock and reads, per process, the CPU seconds over the closed
loop (`/proc`, summary.json's `loop_cpu_per_sim_second`) and the process's own CPU report
(DIR/logs/<process>.cpu.json, `ros.adapter.CpuAccounts`): its nodes' callbacks, rclpy's /clock
time source, the rest (`other`: the executor's dispatch and the DDS threads); inside the
callbacks, what the cdr transport spent writing CDR bytes, in rclpy's publish and reading
received bytes (and the publish's CPU per message); Python's collections in the loop (count,
CPU); with `--callbacks`, each callback's calls and CPU per simulated second and its CPU per
call (timers by their method, subscriptions by their topic). Per simulated second (what 100 Hz
costs, whatever the
pace of the run) and per wall second (the share of a core the run took), the sum of the three
suite processes beside the 0.20 of the target, the real-time factor the run reached, the load
average before and after (this VM is shared: a busy machine slows every process, and a run
below real time spends more CPU per simulated second on waiting and catching up).
"""

import argparse
import json
import os
from pathlib import Path
import subprocess
import sys
import tempfile

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this tree, not an installed copy

REPO = Path(__file__).resolve().parents[1]
SUITE = ('state_estimator', 'gait_planner', 'whole_body')
SCENARIO = """description: 0.08 m/s straight for benchmarks/node_cpu.py
duration: 20.0
commands:
  - {t: 0.0, vx: 0.0}
  - {t: 1.0, vx: 0.08}
"""


def _load() -> str:
    return ' '.join(f'{x:.2f}' for x in os.getloadavg())


def run(layout: str, out: Path, tree: Path = REPO) -> dict:
    """One rclpy walk; its summary and the processes' CPU reports."""
    scenario = out / 'walk20.yaml'
    scenario.write_text(SCENARIO, encoding='utf-8')
    directory = out / f'{layout}_run'
    command = [sys.executable, '-m', 'ismpc_ros.cli', 'walk', '--middleware', 'rclpy',
               '--layout', layout, '--scenario', str(scenario), '--out', str(directory),
               '--overwrite', '--no-plots']
    load_before = _load()
    env = {**os.environ, 'PYTHONPATH': str(tree)}
    result = subprocess.run(command, capture_output=True, text=True, cwd=tree, env=env,
                            check=False)
    summary_path = directory / 'summary.json'
    if not summary_path.is_file():
        print(result.stdout[-2000:], result.stderr[-2000:], file=sys.stderr)
        return {}
    summary = json.loads(summary_path.read_text(encoding='utf-8'))
    reports = {}
    for path in sorted((directory / 'logs').glob('*.cpu.json')):
        reports[path.name[:-len('.cpu.json')]] = json.loads(path.read_text(encoding='utf-8'))
    return {'summary': summary, 'reports': reports, 'load_before': load_before,
            'load_after': _load()}


def show_callbacks(r: dict) -> None:
    """Per callback of the suite's processes: calls and CPU per simulated second, CPU a call
    (the thread's, its reading of the bytes and its publishing included)."""
    sim = r['summary'].get('duration') or float('nan')
    print('process: node       callback                           calls/sim s  ms/sim s  '
          'us a call')
    for name, rep in r['reports'].items():
        if name not in SUITE and r['summary'].get('layout') != 'composed':
            continue
        for node, callbacks in (rep.get('callbacks') or {}).items():
            for label, v in sorted(callbacks.items(), key=lambda kv: -kv[1]['cpu_seconds']):
                where = name if node == name else f'{name}: {node}'
                print(f"{where:19.19s} {label:34.34s} {v['calls'] / sim:11.1f} "
                      f"{1e3 * v['cpu_seconds'] / sim:9.1f} "
                      f"{1e6 * v['cpu_seconds'] / max(v['calls'], 1):10.1f}")


def show(r: dict, per_callback: bool = False) -> dict:
    s = r['summary']
    loop = s.get('loop_cpu_per_sim_second') or {}
    rtf = s.get('real_time_factor') or float('nan')
    sim = s.get('duration') or float('nan')
    print(f"load average {r['load_before']} -> {r['load_after']}; {sim:.1f} s simulated, "
          f"real-time factor {rtf:.2f}, fell: {s.get('fell')}, layout {s.get('layout')}")
    print('process            CPU s/sim s  CPU s/wall s | callbacks  /clock   other | '
          'write publish   read | us a publish | gc collections, CPU ms')
    total_sim = 0.0
    for name, per_sim in loop.items():
        if per_sim is None:
            continue
        rep = r['reports'].get(name, {})
        nodes = rep.get('nodes', {})
        callbacks = sum(v['cpu_seconds'] for k, v in nodes.items() if k != '/clock')
        clock = nodes.get('/clock', {}).get('cpu_seconds', 0.0)
        other = rep.get('other_cpu_seconds')
        parts = (f'{callbacks / sim:9.3f} {clock / sim:7.3f} {other / sim:7.3f}'
                 if other is not None else ' ' * 25)
        gc_text = (f"{rep.get('gc_collections')}, {1e3 * rep.get('gc_cpu_seconds', 0.0):.1f}"
                   if 'gc_collections' in rep else '')
        if rep.get('publishes') is not None:  # the cdr transport's share of the callbacks
            count = max(rep['publishes'], 1)
            wire = (f"{rep['serialise_cpu_seconds'] / sim:5.3f} "
                    f"{rep['publish_cpu_seconds'] / sim:7.3f} "
                    f"{rep['deserialise_cpu_seconds'] / sim:6.3f} | "
                    f"{1e6 * rep['publish_cpu_seconds'] / count:12.1f}")
        else:
            wire = ' ' * 20 + ' | ' + ' ' * 12
        print(f'{name:18s} {per_sim:11.3f} {per_sim * rtf:12.3f} | {parts} | {wire} | '
              f'{gc_text}')
        if name in SUITE:
            total_sim += per_sim
    if s.get('layout') == 'composed':  # one process: its share is the suite's (and more)
        total_sim = sum(v for k, v in loop.items() if k not in ('recorder', 'walk',
                                                                'nao_sim_bridge') and v)
    if per_callback:
        show_callbacks(r)
    print(f'suite ({" + ".join(SUITE)}): {total_sim:.3f} CPU s per simulated second, '
          f'{total_sim * rtf:.3f} of a core at this real-time factor (target: 0.20 of a core '
          'at 100 Hz, real time)')
    return {'suite_cpu_per_sim_second': total_sim, 'real_time_factor': rtf,
            'load_before': r['load_before'], 'load_after': r['load_after'],
            'loop_cpu_per_sim_second': loop}


STANDALONE_NODES = {
    'state_estimator': ('ismpc_ros.nodes.state_estimator', 'StateEstimatorNode'),
    'gait_planner': ('ismpc_ros.nodes.gait_planner', 'GaitPlannerNode'),
    'whole_body': ('ismpc_ros.nodes.whole_body', 'WholeBodyNode'),
}
READ_TOPICS = ('/joint_states', '/walk/com_prediction', '/walk/footsteps', '/imu')


def _evict(buffer, objects) -> None:
    """What the other processes do to this one's caches between two of its callbacks, here in
    one thread: a sweep over `buffer` (more than the 2 MB L2 of a core, most of the 32 MB L3)
    and over Python objects (the interpreter's data of another program)."""
    buffer.sum()
    total = 0
    for item in objects[::3]:
        total += item['k']


def standalone(out: Path, tree: Path) -> int:
    """The same walk in the standalone runtime (one process, the nodes back to back): each
    callback's calls and thread CPU (the node's method; the runtime's reading of the bytes not
    included), then the same work warm and cold: the planner's recorded ticks replayed in a
    fresh planner, and received messages read back from the run's bag, each once back to back
    and once with `_evict` between two calls (no other process involved)."""
    import collections
    import functools
    import gc
    import importlib
    import time

    import numpy as np

    sys.path.insert(0, str(tree))
    from ismpc_core import planner as planner_module
    from ismpc_core.scenario import load_scenario
    from ismpc_ros.runs import standalone as runs

    totals = collections.defaultdict(lambda: [0, 0])
    depth = collections.Counter()
    for node, (module, class_name) in STANDALONE_NODES.items():
        cls = getattr(importlib.import_module(module), class_name)
        for name in list(vars(cls)):
            if not (name.startswith('_on_') or name in ('_tick', '_check_driver')):
                continue
            method = getattr(cls, name)

            def timed(self, *args, _method=method, _key=(node, name), **kwargs):
                if depth[_key[0]]:  # a callback calling another: counted once, outside
                    return _method(self, *args, **kwargs)
                depth[_key[0]] += 1
                start = time.thread_time_ns()
                try:
                    return _method(self, *args, **kwargs)
                finally:
                    totals[_key][0] += time.thread_time_ns() - start
                    totals[_key][1] += 1
                    depth[_key[0]] -= 1
            setattr(cls, name, functools.wraps(method)(timed))
    calls = []
    original = {name: getattr(planner_module.GaitPlanner, name) for name in ('__init__', 'step')}

    def recorded(name):
        def wrapper(self, *args, **kwargs):
            calls.append((name, args, kwargs))
            return original[name](self, *args, **kwargs)
        return wrapper
    for name in original:
        setattr(planner_module.GaitPlanner, name, recorded(name))
    scenario = out / 'walk20.yaml'
    scenario.write_text(SCENARIO, encoding='utf-8')
    load_before = _load()
    summary = runs.run_walk(load_scenario(scenario), out / 'standalone_run', plots=False,
                            overwrite=True)
    for name, method in original.items():
        setattr(planner_module.GaitPlanner, name, method)
    sim = summary['duration']
    print(f"load average {load_before} -> {_load()}; standalone, {sim:.1f} s simulated, "
          f"real-time factor {summary['real_time_factor']:.2f}, fell: {summary['fell']}")
    print('node               callback                 calls/sim s  ms/sim s  us a call')
    per_node = collections.Counter()
    for (node, name), (cpu, count) in sorted(totals.items(), key=lambda kv: -kv[1][0]):
        per_node[node] += cpu
        print(f'{node:18s} {name:24s} {count / sim:11.1f} {1e-6 * cpu / sim:9.1f} '
              f'{1e-3 * cpu / max(count, 1):10.1f}')
    print('callbacks per node, CPU s per sim s: ' + ', '.join(
        f'{n} {1e-9 * c / sim:.3f}' for n, c in per_node.items())
        + f'; together {1e-9 * sum(per_node.values()) / sim:.3f}')

    buffer = np.ones(3 * 1024 * 1024)  # 24 MB
    objects = [{'k': i, 'v': [i] * 8} for i in range(60000)]
    gc.collect()
    gc.freeze()
    for mode in ('warm', 'cold', 'warm', 'cold'):
        ticks = []
        for name, args, kwargs in calls:
            if name == '__init__':  # (the class's own methods are back)
                planner = planner_module.GaitPlanner(*args, **kwargs)
                continue
            if mode == 'cold':
                _evict(buffer, objects)
            start = time.thread_time_ns()
            planner.step(*args, **kwargs)
            ticks.append(time.thread_time_ns() - start)
        ticks.sort()
        print(f'planner ticks replayed {mode}: mean {1e-3 * sum(ticks) / len(ticks):7.1f} us, '
              f'p50 {1e-3 * ticks[len(ticks) // 2]:7.1f} us ({len(ticks)} ticks)')
    from rosbags.rosbag2 import Reader

    from ismpc_ros.wire import msgs
    data = collections.defaultdict(list)
    with Reader(out / 'standalone_run' / 'bag') as reader:
        for connection, _, raw in reader.messages():
            if connection.topic in READ_TOPICS and len(data[connection.topic]) < 200:
                data[connection.topic].append((connection.msgtype, bytes(raw)))
    for topic, items in data.items():
        read = msgs.deserializer(msgs.get(items[0][0]))
        spent = {}
        for mode in ('warm', 'cold'):
            spent[mode] = 0
            for _, raw in items:
                if mode == 'cold':
                    _evict(buffer, objects)
                start = time.thread_time_ns()
                read(raw)
                spent[mode] += time.thread_time_ns() - start
        print(f'reading {topic:22s} warm {1e-3 * spent["warm"] / len(items):6.1f} us, '
              f'cold {1e-3 * spent["cold"] / len(items):6.1f} us a message')
    return 0


PUBLISHER = """
import sys, time, rclpy
from rclpy.qos import QoSProfile
from rclpy.serialization import serialize_message
from std_msgs.msg import Header
rclpy.init()
node = rclpy.create_node('node_cpu_publisher')
publishers = [node.create_publisher(Header, f'node_cpu/t{i}', QoSProfile(depth=10))
              for i in range(4)]
data = serialize_message(Header(frame_id='x' * 40))
rate, seconds = float(sys.argv[1]), float(sys.argv[2])
start, k = time.perf_counter(), 0
while time.perf_counter() - start < seconds:
    for publisher in publishers:
        publisher.publish(data)
    k += 1
    time.sleep(max(0.0, start + k / rate - time.perf_counter()))
"""


def _spin_turn(executor, period: float):
    """One turn of a spin loop run in C++: the callbacks that fall within the next `period`
    (the candidate `receive` measures against the node processes' `spin_once` loop).

    rclpy's EventsExecutor (C++) has no `spin(timeout)` in Jazzy, and its `spin_once` runs one
    callback and comes back to Python: a loop of it pays a return to Python, a stop check and a
    new `spin_once` for every message and timer. Its `spin_until_future_complete(future,
    timeout_sec)` runs every callback of that period in C++: with a future that is never done
    it is `spin` for one period. Measured, it saves a few us of the executor thread's CPU a
    message and nothing visible in the walk (docs/performance.md), so `ros.adapter`'s loop
    keeps `spin_once`."""
    from rclpy.task import Future
    return lambda: executor.spin_until_future_complete(Future(), timeout_sec=period)


def receive(pairs: int, seconds: float = 6.0) -> int:
    """What a received message costs a node process under rclpy, in isolation, per spin loop:
    another process publishes 4 topics at 100 Hz (raw std_msgs/Header bytes); this one
    subscribes them raw on the EventsExecutor and spins with `spin_once` (one callback a turn,
    the node processes' loop) and with `_spin_turn` (a turn of 50 ms in C++),
    alternated `pairs` times; the executor thread's and the process's CPU a message."""
    import time

    import rclpy
    from rclpy.qos import QoSProfile
    from std_msgs.msg import Header

    from ismpc_ros.ros import adapter
    print(f'load average {_load()}')
    for _ in range(pairs):
        for loop in ('spin_once', '_spin_turn'):
            context = rclpy.Context()
            rclpy.init(context=context)
            node = rclpy.create_node('node_cpu_subscriber', context=context)
            count = [0]

            def count_one(data, count=count):
                count[0] += 1
            for i in range(4):
                node.create_subscription(Header, f'node_cpu/t{i}', count_one,
                                         QoSProfile(depth=10), raw=True)
            executor = adapter.make_executor(context)
            executor.add_node(node)
            publisher = subprocess.Popen([sys.executable, '-c', PUBLISHER, '100',
                                          str(seconds + 4.0)])
            while count[0] == 0:  # matched and flowing
                executor.spin_once(timeout_sec=0.05)
            turn = (_spin_turn(executor, 0.05) if loop == '_spin_turn' else
                    lambda executor=executor: executor.spin_once(timeout_sec=0.05))
            thread, process, first = time.thread_time(), time.process_time(), count[0]
            start = time.perf_counter()
            while time.perf_counter() - start < seconds:
                turn()
            messages = count[0] - first
            thread, process = time.thread_time() - thread, time.process_time() - process
            publisher.wait()
            executor.shutdown(timeout_sec=1.0)
            node.destroy_node()
            rclpy.try_shutdown(context=context)
            print(f'{loop:10s}: {messages} messages, {1e6 * thread / messages:6.1f} us of the '
                  f'executor thread, {1e6 * process / messages:6.1f} us of the process a message')
    print(f'load average {_load()}')
    return 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--runs', type=int, default=1)
    parser.add_argument('--layout', choices=('processes', 'composed'), default='processes')
    parser.add_argument('--tree', type=Path, default=REPO,
                        help='the ismpc checkout to run (default: this one), to compare trees')
    parser.add_argument('--callbacks', action='store_true',
                        help="also print each callback's calls and CPU (the suite's processes)")
    parser.add_argument('--standalone', action='store_true',
                        help='the same walk in the standalone runtime, per callback, and the '
                        'same work warm and cold (any python)')
    parser.add_argument('--receive', type=int, metavar='PAIRS', default=0,
                        help='what a received message costs, spin_once against the spin '
                        "loop's turn, PAIRS alternated pairs (ROS venv)")
    parser.add_argument('--json', help='also write the numbers as JSON')
    args = parser.parse_args()
    if args.receive:
        from ismpc_ros.wire import ros_env
        if not ros_env.activate():
            print("the suite's ROS messages are not built: run `ismpc ros-build`",
                  file=sys.stderr)
            return 2
        return receive(args.receive)
    if args.standalone:
        with tempfile.TemporaryDirectory() as tmp:
            return standalone(Path(tmp), args.tree.resolve())
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(max(1, args.runs)):
            r = run(args.layout, Path(tmp), args.tree.resolve())
            if not r:
                return 1
            results.append(show(r, args.callbacks))
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2), encoding='utf-8')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
