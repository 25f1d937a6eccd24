"""The worst planner tick of a 60 s robot walk at the shipped horizon (N = 50), and its p99.9.

Issue 28's first target: the largest gait-planner tick of a 60 s walk of the simulated NAO
within 2.5 ms on a quiet machine here (about 10 ms on the robot's Atom E3845, 4x slower per
core). Printed, never asserted.

    python benchmarks/worst_tick.py [--record FILE] [--rounds 5] [--max-iter N] [--json FILE]

The walk (`SCENARIO` below: 60 s of forward, diagonal, turning, backward and sideways walking
with stops between, at the shipped parameters, config/gait_planner.yaml: N = 50) runs once on
the PyBullet robot in the standalone runtime, which records every call its planner gets
(`planner_replay.record`; `--record FILE` keeps the recording, and reuses it when it exists).
The recorded ticks are then replayed in a fresh planner `--rounds` times. Per tick it takes the
wall clock (`time.perf_counter`) and the thread's CPU time around `step()`, and prints:

* per round: the largest tick, p99.9, p99 and p50 (wall clock), and where the largest fell
  (tick, time, OSQP iterations, status);
* over the rounds: each tick's smallest time over the rounds, and the largest and p99.9 of
  those. A tick preempted by another process in one round is not in every round, so this is
  the planner's own worst work, what the target is about; a single round's largest includes
  whatever the machine did meanwhile;
* the ticks whose smallest time is the largest, with their iterations: whether they are
  OSQP's (iterations) or the planner's (a rebuilt window, a recovery plan).

`--max-iter N` replays the recording with another `osqp_max_iter` (the robot's configuration
stops OSQP's nominal QP at 200; a recording made before that, replayed with 200, shows the cap
alone on the same observations). The replay freezes the collector's generations first, as the
node processes do after their start-up: otherwise a full collection over the recording's
objects lands in some tick.

With the load average before and after: this VM's speed drifts and other users share it.
"""

import argparse
import gc
import json
import os
from pathlib import Path
import sys
import tempfile
import time

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / 'benchmarks'))

import planner_replay  # noqa: E402

SCENARIO = """description: 60 s of walking for benchmarks/worst_tick.py
duration: 60.0
commands:
  - {t: 0.0, vx: 0.0}
  - {t: 1.0, vx: 0.08}
  - {t: 12.0, vx: 0.0566, vy: 0.0566}
  - {t: 20.0, vx: 0.0}
  - {t: 22.0, vx: 0.06, wz: 0.3}
  - {t: 32.0, vx: 0.0}
  - {t: 34.0, vx: -0.05}
  - {t: 40.0, vx: 0.0, vy: 0.05}
  - {t: 46.0, vx: 0.0, wz: -0.4}
  - {t: 52.0, vx: 0.12}
  - {t: 58.0, vx: 0.0}
"""


def _load() -> str:
    return ' '.join(f'{x:.2f}' for x in os.getloadavg())


def _replay(calls, max_iter=None, outputs=None):
    """One replay: per tick (wall s, CPU s, iterations, status, time) of each `step`; with
    `max_iter`, the planner's `osqp_max_iter` replaced; `outputs` (a list) gets each output."""
    import dataclasses  # noqa: PLC0415

    from ismpc_core.planner import GaitPlanner  # noqa: PLC0415

    planner, ticks = None, []
    clock, cpu = time.perf_counter, time.thread_time
    # as the node processes do after their start-up (ros.adapter.run_nodes): the recording's
    # objects out of the collector's way, or a full collection over them lands in some tick
    gc.collect()
    gc.freeze()
    for name, args, kwargs in calls:
        if name == '__init__':
            if max_iter is not None:
                args = (dataclasses.replace(args[0], osqp_max_iter=max_iter), *args[1:])
            planner = GaitPlanner(*args, **kwargs)
        elif name == 'reset':
            planner.reset(*args, **kwargs)
        else:
            wall0, cpu0 = clock(), cpu()
            out = planner.step(*args, **kwargs)
            wall, used = clock() - wall0, cpu() - cpu0
            ticks.append((wall, used, out.iterations, int(out.status), out.time))
            if outputs is not None:
                outputs.append(out)
    return planner, ticks


def _quantile(values, q: float) -> float:
    return float(np.quantile(np.asarray(values), q))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--record', help='keep the recorded planner calls here (reused if there)')
    parser.add_argument('--rounds', type=int, default=5)
    parser.add_argument('--max-iter', type=int,
                        help="replay with this osqp_max_iter instead of the recorded config's")
    parser.add_argument('--json', help='also write the numbers as JSON')
    args = parser.parse_args()
    load_before = _load()
    with tempfile.TemporaryDirectory() as tmp:
        record = Path(args.record) if args.record else Path(tmp) / 'calls.pkl'
        if not record.is_file():
            scenario = Path(tmp) / 'walk60.yaml'
            scenario.write_text(SCENARIO, encoding='utf-8')
            if planner_replay.record(str(scenario), str(record)) != 0:
                return 1
        import pickle  # noqa: PLC0415
        with open(record, 'rb') as f:
            calls = pickle.load(f)['calls']
    horizon = None
    rounds = []
    for _ in range(max(1, args.rounds)):
        planner, ticks = _replay(calls, args.max_iter)
        horizon = planner.config.horizon_steps
        rounds.append(ticks)
    wall = np.array([[t[0] for t in ticks] for ticks in rounds])  # rounds x ticks
    used = np.array([[t[1] for t in ticks] for ticks in rounds])
    info = rounds[0]
    print(f'load average {load_before}; {wall.shape[1]} planner ticks of a 60 s robot walk, '
          f'N = {horizon}, {wall.shape[0]} rounds; milliseconds')
    print('round   max  p99.9    p99    p50 | CPU max  p99.9 | at tick (t [s], iterations, '
          'status)')
    for r in range(wall.shape[0]):
        k = int(np.argmax(wall[r]))
        print(f'{r:5d} {1e3 * wall[r].max():5.2f} {1e3 * _quantile(wall[r], 0.999):6.2f} '
              f'{1e3 * _quantile(wall[r], 0.99):6.2f} {1e3 * np.median(wall[r]):6.3f} | '
              f'{1e3 * used[r].max():7.2f} {1e3 * _quantile(used[r], 0.999):6.2f} | '
              f'{k} ({info[k][4]:.2f}, {info[k][2]}, {info[k][3]})')
    least = wall.min(axis=0)  # each tick's own work, without what preempted it in a round
    least_cpu = used.min(axis=0)
    worst = np.argsort(least)[::-1][:8]
    print(f'each tick at its smallest over the rounds: max {1e3 * least.max():.2f}, p99.9 '
          f'{1e3 * _quantile(least, 0.999):.2f}, p99 {1e3 * _quantile(least, 0.99):.2f}, '
          f'p50 {1e3 * np.median(least):.3f}  (target: max <= 2.5); CPU time: max '
          f'{1e3 * least_cpu.max():.2f}, p99.9 {1e3 * _quantile(least_cpu, 0.999):.2f}')
    print('  the largest: ' + ', '.join(
        f'#{k} {1e3 * least[k]:.2f} ms ({info[k][2]} it, status {info[k][3]})' for k in worst))
    iterations = np.array([t[2] for t in info])
    print(f'  OSQP iterations p50 {np.median(iterations):.0f}, p99 '
          f'{_quantile(iterations, 0.99):.0f}, max {iterations.max()}')
    print(f'load average after: {_load()}')
    if args.json:
        Path(args.json).write_text(json.dumps({
            'load_before': load_before, 'load_after': _load(), 'horizon': horizon,
            'round_max_ms': (1e3 * wall.max(axis=1)).tolist(),
            'round_p999_ms': [1e3 * _quantile(w, 0.999) for w in wall],
            'least_max_ms': 1e3 * least.max(), 'least_p999_ms': 1e3 * _quantile(least, 0.999),
            'least_p50_ms': 1e3 * float(np.median(least)),
            'least_cpu_max_ms': 1e3 * least_cpu.max(),
            'least_cpu_p999_ms': 1e3 * _quantile(least_cpu, 0.999),
            'iterations_max': int(iterations.max())}, indent=2), encoding='utf-8')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
