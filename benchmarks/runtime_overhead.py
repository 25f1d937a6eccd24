"""Overhead of the standalone runtime: per published message, and per planner tick.

    python benchmarks/runtime_overhead.py [--duration 6] [--messages 2000] [--fake]

1. Per message: wall time of `publish` + delivery for the suite's message shapes, with no
   subscriber, with one subscriber (serialise + deserialise) and recorded to a bag as well.
2. Per tick: the `ismpc walk` graph (scenario_player, lip_plant, gait_planner, recorded) in the
   runtime, stepped one planner period at a time, against the bare planner closed on the same
   LIP in a plain loop with the same commands. Per tick it measures the bare `planner.step`, the
   same call inside the node, the node's whole tick callback (conversions, step, publishing) and
   the whole runtime cycle (every callback of the period, scheduling, delivery, recording).
   What the node and the runtime add = cycle - step inside the node.

   The runtime's own cost, the figure of the target (under 20 % of the mean bare step), is
   everything between the clock reads of `Runtime._publish` and of the delivery in
   `Runtime._deliver` (`Runtime.stats`): the type check, serialising each message once,
   appending it to the MCAP bag, queueing it per subscriber, deserialising a copy per delivery,
   and those clock reads. Reported next to it, and not hidden: the scheduling around the
   callbacks (timer heap, clock advance and /clock, dispatch: the cycle minus the time in node
   callbacks, the runtime's publish time inside them given back), and closing the bag (chunk
   index, summary, metadata.yaml), once per run.

Uses ismpc_core.planner when it exists; `--fake` (or its absence) uses the test suite's fake
planner, which measures the runtime's overhead against a near-zero planner cost.
"""

import argparse
from pathlib import Path
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this tree, not an installed copy

from ismpc_core.lip import LipModel
from ismpc_core.scenario import parse_scenario
from ismpc_core.types import PlannerObservation
from ismpc_ros.nodes.gait_planner import GaitPlannerNode
from ismpc_ros.nodes.lip_plant import LipPlantNode
from ismpc_ros.nodes.scenario_player import ScenarioPlayerNode
from ismpc_ros.runtime import Runtime
from ismpc_ros.wire import conversions, msgs

REPO = Path(__file__).resolve().parents[1]
CLOCK = time.perf_counter  # --cpu: time.thread_time (immune to other processes' load)
SCENARIO = {'duration': 6.0, 'commands': [{'t': 0.0}, {'t': 0.5, 'vx': 0.05},
                                          {'t': 4.0, 'vx': 0.0}]}


def planner_classes(fake: bool):
    """(config class, planner class, label)."""
    if not fake:
        try:
            from ismpc_core.planner import GaitPlanner, GaitPlannerConfig
            return GaitPlannerConfig, GaitPlanner, 'ismpc_core.planner'
        except ImportError:
            print('ismpc_core.planner not available: using the fake planner')
    sys.path.insert(0, str(REPO / 'test' / 'ros'))
    from fake_planner import FakeConfig, FakePlanner
    return FakeConfig, FakePlanner, 'fake planner'


def _path_message(n: int):
    times = np.arange(n) * 0.01
    points = np.column_stack([times, np.zeros(n)])
    return conversions.path_msg(0.0, 'odom', times, points)


def _footstep_plan(n: int):
    plan = msgs.get('ismpc/msg/FootstepPlan')()
    plan.steps = [msgs.get('ismpc/msg/Footstep')() for _ in range(n)]
    return plan


def bench_messages(count: int, workdir: Path) -> None:
    """Print the per-message cost for the suite's message shapes and graph shapes."""
    samples = {
        'Twist': msgs.get('geometry_msgs/msg/Twist')(),
        'MpcStatus': msgs.get('ismpc/msg/MpcStatus')(message='ok'),
        'FootstepPlan(5)': _footstep_plan(5),
        'Path(60 poses)': _path_message(60),
    }
    print(f'\n== per published message, best of 5 x {count} [us] ==')
    print(f'{"message":18s} {"no subscriber":>14s} {"1 subscriber":>14s} {"1 sub + bag":>14s}')
    for label, message in samples.items():
        row = []
        for mode in ('none', 'sub', 'record'):
            best = float('inf')
            for repeat in range(5):
                bag = workdir / f'bag_{label[:4]}_{mode}_{repeat}' if mode == 'record' else None
                runtime = Runtime(record=bag)
                node = runtime.create_node('bench')
                publisher = node.create_publisher(type(message), 'topic', 10)
                if mode != 'none':
                    node.create_subscription(type(message), 'topic', lambda m: None, 10)
                start = CLOCK()
                for _ in range(count):
                    publisher.publish(message)
                    runtime._deliver()
                best = min(best, (CLOCK() - start) / count * 1e6)
                runtime.close()
            row.append(best)
        print(f'{label:18s} {row[0]:14.1f} {row[1]:14.1f} {row[2]:14.1f}')


def _in_runtime(config_cls, planner_cls, config, scenario, workdir: Path, stride: int):
    """Per-tick (step, node tick, runtime cycle) wall times of the recorded walk graph."""
    dt = float(config.sampling_period)
    runtime = Runtime(record=workdir / 'bag_walk', stats_clock=CLOCK)
    ScenarioPlayerNode(runtime.create_node('scenario_player'), scenario=scenario)
    LipPlantNode(runtime.create_node('lip_plant', parameter_overrides={
        'com_height': float(config.com_height), 'reference_period': dt,
        'integration_period': dt}))
    node = GaitPlannerNode(runtime.create_node('gait_planner', parameter_overrides={
        'prediction_stride': stride, 'wait_for_ready': False}),  # (no whole_body on the LIP)
        config_cls=config_cls, planner_cls=planner_cls)
    step_times, tick_times, statuses = [], [], []
    original_tick, original_step = node._tick, node.planner.step

    def timed_step(observation, reference, t, **kwargs):
        start = CLOCK()
        output = original_step(observation, reference, t, **kwargs)
        step_times.append(CLOCK() - start)
        statuses.append(int(output.status))
        return output

    def timed_tick():
        start = CLOCK()
        original_tick()
        tick_times.append(CLOCK() - start)

    node.planner.step = timed_step
    node._timer.callback = timed_tick
    in_nodes = [0.0]  # time in node callbacks, minus the runtime's publish time inside them

    def timed(callback):
        def call(*args):
            publish_before = runtime.stats['publish_seconds']
            start = CLOCK()
            callback(*args)
            elapsed = CLOCK() - start
            in_nodes[0] += elapsed - (runtime.stats['publish_seconds'] - publish_before)
        return call

    for each in runtime.nodes:
        for entity in each._timers + each._subscriptions:
            entity.callback = timed(entity.callback)
    cycles = []
    ticks = int(round(scenario.duration / dt))
    for i in range(1, ticks + 1):
        start = CLOCK()
        runtime.run(until=i * dt)
        cycles.append(CLOCK() - start)
    stats = dict(runtime.stats)
    stats['node_seconds'] = in_nodes[0]
    start = CLOCK()
    runtime.close()
    stats['close_seconds'] = CLOCK() - start
    return np.array(step_times), np.array(tick_times), np.array(cycles), statuses, stats


def _bare(planner_cls, config, scenario):
    """Per-tick wall times of planner.step closed on an exact LIP in a plain loop."""
    planner = planner_cls(config)
    model = LipModel(config.com_height, getattr(config, 'gravity', 9.81))
    dt = float(config.sampling_period)
    state = np.zeros((3, 2))
    times = []
    ticks = int(round(scenario.duration / dt))
    planner.reset(dt, state[0].copy())
    for i in range(1, ticks + 1):
        t = i * dt
        observation = PlannerObservation(com_position=state[0].copy(),
                                         com_velocity=state[1].copy())
        reference = scenario.reference_at(t)
        start = CLOCK()
        output = planner.step(observation, reference, t)
        times.append(CLOCK() - start)
        zmp_velocity = (np.asarray(output.zmp)[:2] - state[2]) / dt
        state = model.integrate(state, zmp_velocity, dt)
    return np.array(times)


def _round(config_cls, planner_cls, config, scenario, workdir: Path, stride: int,
           index: int) -> dict:
    """One bare run and one runtime run: per-tick samples [s] and the runtime's stats."""
    bare = _bare(planner_cls, config, scenario)
    steps, ticks, cycles, statuses, stats = _in_runtime(
        config_cls, planner_cls, config, scenario, workdir / f'round_{index}', stride)
    skip = 10  # the first ticks warm caches up
    n = min(len(steps), len(cycles)) - skip
    total = len(cycles)
    return {
        'bare planner.step': bare[skip:],
        'planner.step in the node': steps[-n:],
        'node tick callback': ticks[-n:],
        'runtime cycle (all nodes, bag)': cycles[-n:],
        # the planner node ticks once per cycle: the rest of the cycle is overhead
        'added by nodes + runtime per tick': cycles[-n:] - steps[-n:],
        '  of which the planner node': ticks[-n:] - steps[-n:],
        'runtime': (stats['publish_seconds'] + stats['deliver_seconds']) / total,
        # the rest of the cycles: neither node code nor publish/delivery
        'scheduling': (float(np.sum(cycles)) - stats['node_seconds'] - stats['publish_seconds']
                       - stats['deliver_seconds']) / total,
        'close': stats['close_seconds'],
        'published': stats['published'] / total, 'delivered': stats['delivered'] / total,
        'statuses': statuses,
        'real_time_factor': scenario.duration / float(np.sum(cycles)),
    }


def bench_ticks(fake: bool, workdir: Path, duration: float, stride: int, rounds: int) -> None:
    """Print planner tick statistics inside the runtime and bare, best of `rounds`.

    The machine may be shared: each figure is the smallest over the rounds (other processes
    only ever add time), each round running the bare planner and the runtime back to back.
    """
    config_cls, planner_cls, label = planner_classes(fake)
    config = config_cls.from_dict({})
    scenario = parse_scenario({**SCENARIO, 'duration': duration}, 'benchmark')
    results = [_round(config_cls, planner_cls, config, scenario, workdir, stride, i)
               for i in range(rounds)]
    statuses = results[0]['statuses']
    counts = {s: statuses.count(s) for s in sorted(set(statuses))}
    print(f'\n== planner tick, {label}, {duration} s simulated, prediction_stride {stride}, '
          f'best of {rounds} rounds (status counts {counts}) ==')
    best = {}
    for key in results[0]:
        if key in ('runtime', 'scheduling', 'close', 'published', 'delivered', 'statuses',
                   'real_time_factor'):
            continue
        p50 = min(np.percentile(r[key], 50) for r in results)
        p99 = min(np.percentile(r[key], 99) for r in results)
        mean = min(np.mean(r[key]) for r in results)
        best[key] = (p50, mean)
        print(f'{key:34s} p50 {p50 * 1e3:7.3f} ms   p99 {p99 * 1e3:7.3f} ms   '
              f'mean {mean * 1e3:7.3f} ms')
    bare_p50, bare_mean = best['bare planner.step']
    added_p50, added_mean = best['added by nodes + runtime per tick']
    node_p50, node_mean = best['  of which the planner node']
    runtime = min(r['runtime'] for r in results)
    scheduling = min(r['scheduling'] for r in results)
    close = min(r['close'] for r in results)
    ticks = len(results[0]['statuses'])
    print(f'nodes + runtime add {added_p50 / bare_p50 * 100.0:.1f} % (p50; mean '
          f'{added_mean / bare_mean * 100.0:.1f} %) to the bare step, of which the planner '
          f"node's conversions and publishing {node_p50 / bare_p50 * 100.0:.1f} %")
    print(f'the runtime itself ({results[0]["published"]:.1f} messages published and '
          f'{results[0]["delivered"]:.1f} delivered a tick: type check, serialise once, append '
          f'to the MCAP bag, queue, deserialise a copy per delivery, the timing clock reads) '
          f'{runtime * 1e3:.3f} ms a tick = {runtime / bare_mean * 100.0:.1f} % of the mean bare '
          f'step (target < 20 %)')
    print(f'  not in that figure: scheduling (timer heap, clock and /clock, dispatch) '
          f'{scheduling * 1e3:.3f} ms a tick = {scheduling / bare_mean * 100.0:.1f} %, so all '
          f'runtime work {(runtime + scheduling) / bare_mean * 100.0:.1f} %; closing the bag '
          f'{close * 1e3:.1f} ms once = {close / ticks * 1e3:.3f} ms a tick over this run')
    print(f'real-time factor in the runtime: {max(r["real_time_factor"] for r in results):.1f}')


def main(argv=None) -> int:
    """Run both benchmarks and print their tables."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=6.0, help='simulated seconds')
    parser.add_argument('--messages', type=int, default=2000, help='messages per case')
    parser.add_argument('--fake', action='store_true', help='use the fake planner')
    parser.add_argument('--cpu', action='store_true',
                        help='time with the thread CPU clock instead of the wall clock (use on a '
                             'loaded machine)')
    parser.add_argument('--rounds', type=int, default=3,
                        help='repeat the tick benchmark, keep the best (a shared machine)')
    parser.add_argument('--prediction-stride', type=int, default=5,
                        help="the gait_planner's prediction_stride parameter")
    args = parser.parse_args(argv)
    global CLOCK
    CLOCK = time.thread_time if args.cpu else time.perf_counter
    print(f'clock: {CLOCK.__name__}')
    with tempfile.TemporaryDirectory() as workdir:
        bench_messages(args.messages, Path(workdir))
        bench_ticks(args.fake, Path(workdir), args.duration, args.prediction_stride,
                    args.rounds)
    return 0


if __name__ == '__main__':
    sys.exit(main())
