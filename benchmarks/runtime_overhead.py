"""Overhead of the standalone runtime: per published message, and per planner tick.

    python benchmarks/runtime_overhead.py [--duration 5] [--fake]

1. Per message: wall time of `publish` for small and large messages, with no subscriber, with
   one subscriber (serialise + deserialise) and with recording to a bag.
2. Per tick: the planner node closed on the LIP plant in the runtime (recording, as `ismpc walk`)
   against the bare planner closed on the same LIP in a plain loop. Prints p50/p99 of the
   node's whole tick, of `planner.step` inside it, and of the bare planner's step, and the
   share the node + runtime add to a tick (the target: under 20 %).

Uses ismpc_core.planner when it exists; `--fake` (or its absence) uses the test suite's fake
planner, which measures the runtime's overhead against a near-zero planner cost.
"""

import argparse
from pathlib import Path
import sys
import tempfile
import time

import numpy as np

from ismpc_core.lip import LipModel
from ismpc_core.types import PlannerObservation, VelocityReference
from ismpc_ros import conversions, msgs
from ismpc_ros.nodes.gait_planner import GaitPlannerNode
from ismpc_ros.nodes.lip_plant import LipPlantNode
from ismpc_ros.runtime import Runtime

REPO = Path(__file__).resolve().parents[1]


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


def bench_messages(count: int, workdir: Path) -> None:
    """Print the per-message publish cost for a few message sizes and graph shapes."""
    samples = {
        'Twist': msgs.get('geometry_msgs/msg/Twist')(),
        'MpcStatus': msgs.get('ismpc/msg/MpcStatus')(message='ok'),
        'Path(100 poses)': _path_message(100),
    }
    print(f'\n== per published message ({count} each) [us] ==')
    print(f'{"message":18s} {"no subscriber":>14s} {"1 subscriber":>14s} {"recorded":>14s}')
    for label, message in samples.items():
        row = []
        for mode in ('none', 'sub', 'record'):
            bag = workdir / f'bag_{label[:4]}_{mode}' if mode == 'record' else None
            runtime = Runtime(record=bag)
            node = runtime.create_node('bench')
            publisher = node.create_publisher(type(message), 'topic', 10)
            if mode == 'sub':
                node.create_subscription(type(message), 'topic', lambda m: None, 10)
            start = time.perf_counter()
            for _ in range(count):
                publisher.publish(message)
                runtime._deliver()
            row.append((time.perf_counter() - start) / count * 1e6)
            runtime.close()
        print(f'{label:18s} {row[0]:14.1f} {row[1]:14.1f} {row[2]:14.1f}')


def _percentiles(values) -> str:
    values = np.asarray(values) * 1e3
    return f'p50 {np.percentile(values, 50):7.3f} ms   p99 {np.percentile(values, 99):7.3f} ms'


def bench_ticks(duration: float, fake: bool, workdir: Path) -> None:
    """Print planner tick statistics inside the runtime and bare."""
    config_cls, planner_cls, label = planner_classes(fake)
    config = config_cls.from_dict({})
    reference = VelocityReference(vx=0.05)

    # Inside the runtime, recorded, as `ismpc walk` runs it.
    runtime = Runtime(record=workdir / 'bag_walk')
    LipPlantNode(runtime.create_node('lip_plant', parameter_overrides={
        'com_height': float(config.com_height),
        'reference_period': float(config.sampling_period),
        'integration_period': float(config.sampling_period)}))
    node = GaitPlannerNode(runtime.create_node('gait_planner'), config_cls=config_cls,
                           planner_cls=planner_cls)
    teleop = runtime.create_node('teleop')
    cmd = teleop.create_publisher(msgs.get('geometry_msgs/msg/Twist'), 'cmd_vel', 10)
    cmd.publish(conversions.twist_from_velocity_reference(reference))
    tick_times, step_times = [], []
    original_tick, original_step = node._tick, node.planner.step

    def timed_step(observation, t):
        start = time.perf_counter()
        output = original_step(observation, t)
        step_times.append(time.perf_counter() - start)
        return output

    def timed_tick():
        start = time.perf_counter()
        original_tick()
        tick_times.append(time.perf_counter() - start)

    node.planner.step = timed_step
    node._timer.callback = timed_tick
    wall = time.perf_counter()
    runtime.run(until=duration)
    wall = time.perf_counter() - wall
    runtime.close()

    # Bare: the same planner on the same LIP, in a plain loop.
    bare = planner_cls(config)
    model = LipModel(config.com_height)
    state = np.zeros((3, 2))
    dt = float(config.sampling_period)
    bare_times = []
    t = dt
    bare.reset(t, state[0].copy())
    zmp_velocity = np.zeros(2)
    for _ in range(int(round(duration / dt))):
        state = model.integrate(state, zmp_velocity, dt)
        observation = PlannerObservation(com_position=state[0].copy(),
                                         com_velocity=state[1].copy(), reference=reference)
        start = time.perf_counter()
        output = bare.step(observation, t)
        bare_times.append(time.perf_counter() - start)
        zmp_velocity = (np.asarray(output.zmp)[:2] - state[2]) / dt
        t += dt

    skip = min(10, len(step_times) // 10)  # first ticks warm caches up
    node_ticks, steps, bare_steps = tick_times[skip:], step_times[skip:], bare_times[skip:]
    print(f'\n== planner tick, {label}, {duration} s simulated ({len(tick_times)} ticks) ==')
    print(f'bare planner.step           {_percentiles(bare_steps)}')
    print(f'planner.step in the node    {_percentiles(steps)}')
    print(f'whole node tick (runtime)   {_percentiles(node_ticks)}')
    added = np.percentile(node_ticks, 50) - np.percentile(bare_steps, 50)
    share = added / np.percentile(bare_steps, 50) * 100.0
    print(f'added by node + runtime     p50 {added * 1e3:7.3f} ms '
          f'({share:.1f} % of the bare step; target < 20 %)')
    callbacks = sum(tick_times)
    print(f'run: {wall:.2f} s wall for {duration} s simulated (real-time factor '
          f'{duration / wall:.1f}); planner node callbacks {callbacks:.2f} s')


def main(argv=None) -> int:
    """Run both benchmarks and print their tables."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=5.0, help='simulated seconds')
    parser.add_argument('--messages', type=int, default=2000, help='messages per case')
    parser.add_argument('--fake', action='store_true', help='use the fake planner')
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as workdir:
        bench_messages(args.messages, Path(workdir))
        bench_ticks(args.duration, args.fake, Path(workdir))
    return 0


if __name__ == '__main__':
    sys.exit(main())
