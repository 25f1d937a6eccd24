"""Many short stalls, as a loaded 2-core machine deals them out: walk on or fall? A benchmark.

Under rclpy on two cores the walk uses most of both (docs/stalls.md), and when the machine is
slow the nodes' callbacks come late by one to a few ticks, all the time: the planner logs "3
ticks missed", whole_body "walk/com_ref is 0.050 s old". This reproduces that in the
standalone runtime, deterministically and faster than real time: each of the chosen nodes is
stalled (`Runtime.stall`: its timers do not fire, nothing is delivered to it) for a length
drawn uniformly from [--min, --max] s, at the times of a Poisson process of --rate stalls per
second, from 2 s to the end; the stalls of one node do not overlap. The robot
(`ismpc walk --plant pybullet`'s graph) walks --speed m/s for --duration s.

Outcome per (nodes, seed): `fell` (the bridge's fall detection) or `walks`, with the fall
time, the planner's largest reported plan-robot divergence and how many stalls were dealt.
Printed, no asserts:

    python benchmarks/jitter.py [--nodes all gait_planner ...] [--seeds 8] [--rate 5]
        [--min 0.01] [--max 0.04] [--speed 0.1] [--duration 12] [--workers 2] [--json FILE]

`--nodes all` stalls the three control nodes independently at once (the loaded machine);
a node name stalls that node only (which one the walk is sensitive to).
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

NODES = ('state_estimator', 'gait_planner', 'whole_body')
START = 1.0  # [s] the command starts (the walk starts once whole_body stands the robot)
FIRST_STALL = 2.0  # [s]


def stall_times(rng, rate: float, lo: float, hi: float, t0: float, t1: float):
    """(start, length) pairs of one node's stalls: Poisson starts, uniform lengths, none
    overlapping (a start inside the previous stall moves to its end plus 1 ms)."""
    out, t = [], t0
    while True:
        t += rng.exponential(1.0 / rate)
        if t >= t1:
            return out
        length = float(rng.uniform(lo, hi))
        out.append((round(t, 4), round(length, 4)))
        t += length + 1e-3


def run_one(nodes: tuple, seed: int, rate: float, lo: float, hi: float, speed: float,
            duration: float) -> dict:
    from ismpc_core.scenario import Command, Scenario
    from ismpc_core.types import VelocityReference
    from ismpc_ros.bags import reading
    from ismpc_ros.runs.standalone import run_walk
    rng = np.random.default_rng(seed)
    plan = {n: stall_times(rng, rate, lo, hi, FIRST_STALL, duration - 0.1) for n in nodes}
    scenario = Scenario(duration=duration, name='jitter', commands=(
        Command(0.0, VelocityReference()), Command(START, VelocityReference(speed))))

    def inject(runtime, _nodes):
        for node, stalls in plan.items():
            for start, length in stalls:
                runtime.stall(node, start, length)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / 'run'
        summary = run_walk(scenario, out, plots=False, on_start=inject)
        divergence = _max_divergence(out)
        run = reading.read_run(out)
    series = run.true_yaw or run.true_com or run.com_state
    xy = np.asarray(series.values['position'])[:, :2]
    return {'nodes': list(nodes), 'seed': seed, 'outcome': 'fell' if summary['fell'] else
            'walks', 'fall_time': summary['fall_time'], 'stalls': sum(map(len, plan.values())),
            'walked': float(np.linalg.norm(xy[-1] - xy[0])), 'max_divergence': divergence}


def _max_divergence(out: Path) -> float | None:
    """The largest com_divergence walk/mpc_status reported before any fall [m]."""
    from rosbags.highlevel import AnyReader

    from ismpc_ros.wire import msgs
    worst = None
    with AnyReader([out / 'bag'], default_typestore=msgs.typestore()) as reader:
        conns = [c for c in reader.connections if c.topic == '/walk/mpc_status']
        for c, _t, raw in reader.messages(connections=conns):
            value = float(reader.deserialize(raw, c.msgtype).com_divergence)
            if np.isfinite(value):
                worst = value if worst is None else max(worst, value)
    return worst


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--nodes', nargs='+', default=['all'], choices=['all', *NODES])
    parser.add_argument('--seeds', type=int, default=8)
    parser.add_argument('--rate', type=float, default=5.0, help='stalls per second per node')
    parser.add_argument('--min', type=float, default=0.01, help='shortest stall [s]')
    parser.add_argument('--max', type=float, default=0.04, help='longest stall [s]')
    parser.add_argument('--speed', type=float, default=0.1, help='[m/s]')
    parser.add_argument('--duration', type=float, default=12.0, help='[s]')
    parser.add_argument('--workers', type=int, default=min(2, os.cpu_count() or 1))
    parser.add_argument('--json', default=None)
    args = parser.parse_args()
    groups = [NODES if n == 'all' else (n,) for n in args.nodes]
    cases = [(g, s) for g in groups for s in range(args.seeds)]
    with ProcessPoolExecutor(args.workers) as pool:
        results = list(pool.map(run_one, *zip(*cases), *[[v] * len(cases) for v in (
            args.rate, args.min, args.max, args.speed, args.duration)]))
    print(f'{"nodes":16s} {"seed":>4s} {"stalls":>6s} {"outcome":7s} {"fall at":>7s} '
          f'{"walked":>7s} {"max div":>8s}')
    for r in results:
        name = 'all' if len(r['nodes']) > 1 else r['nodes'][0]
        fall = f'{r["fall_time"]:.2f}' if r['fall_time'] is not None else '-'
        div = f'{r["max_divergence"] * 1e3:.0f} mm' if r['max_divergence'] is not None else '-'
        print(f'{name:16s} {r["seed"]:4d} {r["stalls"]:6d} {r["outcome"]:7s} {fall:>7s} '
              f'{r["walked"]:6.2f}m {div:>8s}')
    for g in groups:
        name = 'all' if len(g) > 1 else g[0]
        mine = [r for r in results if tuple(r['nodes']) == tuple(g)]
        print(f'{name}: {sum(r["outcome"] == "walks" for r in mine)} of {len(mine)} walk')
    print(f'(rate {args.rate}/s per node, {args.min}-{args.max} s; load average '
          f'{os.getloadavg()[0]:.1f})')
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2) + '\n', encoding='utf-8')


if __name__ == '__main__':
    main()
