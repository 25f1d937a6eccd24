"""How long after a push the robot walks the commanded velocity again, in the world frame.

Issue 10, item 4: after a push the robot returns to the commanded velocity in the world frame
within 3 s, vx, vy and wz each within 20 % or 0.02 (m/s, rad/s). Each push (0.1 s on the
torso at 4.0 s, in the left foot's single support, while walking at 0.08 m/s; the directions
in the robot's frame at the start: +y is towards the support foot, away from the swing foot)
is walked by the whole suite (`ismpc walk`, the PyBullet NAO, deterministic) with the heading
feedback as configured and, with `--compare`, off (`heading_feedback_gain: 0`). From the bag:
the true CoM's velocity and the true torso's yaw rate over windows of one gait cycle (0.5 s,
two steps: the gait's sway averages out) every 0.25 s, against the command rotated by the
commanded heading (the integral of the commanded yaw rate from the start). Printed per push:
the time after the push from which every later window is within the bounds ("never" if the
walk ends first), the heading error at the end, the worst window of the last 1.5 s, and the
torso's roll over the last 1.5 s, peak to peak (0.013 rad walking unpushed; the rocking gait
of docs/push-recovery.md is 0.1-0.25).

    python benchmarks/push_recovery.py [--compare] [--jobs 2] [--duration 10] [--times 4.0 ...]

`--times` pushes at other instants as well: the push starts then and lasts 0.1 s (4.0 s: the
second half of the left foot's single support, 3.9-4.1 s; 4.075 s: centred on the double
support to the right foot, 4.1-4.15 s; 4.2 s: centred on the right foot's single support, as
robot_limits' phases). The configuration is the
installed one, or the directory in ISMPC_CONFIG_DIR (e.g. a copy with
`ankle_roll_damping: 0.0` in whole_body.yaml).

Prints; no asserts. The walks are deterministic: the numbers do not depend on the load.
"""

import argparse
from concurrent.futures import ProcessPoolExecutor
import math
from pathlib import Path
import sys
import tempfile

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this tree, not an installed copy

from ismpc_core.scenario import Command, Push, Scenario
from ismpc_core.types import VelocityReference
from ismpc_ros.bags import reading
from ismpc_ros.runs.standalone import run_walk

WALK = (0.08, 0.0, 0.0)  # [m/s, m/s, rad/s]
PUSH_TIME = 4.0  # [s] the left foot's single support (touchdown 3.85 s, 0.05 s DS)
WINDOW = 0.5  # [s] one gait cycle
BOUND = (0.2, 0.02)  # relative, absolute
PUSHES = {  # name: force [N] in the world (= the robot's start frame)
    'lateral 18 N, away from the swing foot': (0.0, 18.0, 0.0),
    'lateral 14 N, away from the swing foot': (0.0, 14.0, 0.0),
    'lateral 18 N, toward the swing foot': (0.0, -18.0, 0.0),
    'forward 15 N': (15.0, 0.0, 0.0),
    'backward 15 N': (-15.0, 0.0, 0.0),
    'diagonal 18 N (+x, +y)': (12.73, 12.73, 0.0),
    'diagonal 18 N (+x, -y)': (12.73, -12.73, 0.0),
    'diagonal 18 N (-x, +y)': (-12.73, 12.73, 0.0),
}


def _within(measured: float, commanded: float) -> bool:
    return abs(measured - commanded) <= max(BOUND[0] * abs(commanded), BOUND[1])


def recovery(run, push_time: float) -> dict:
    """Settling time and final errors of one walk's bag (see the module docstring)."""
    headings = np.unwrap(run.true_yaw.values['yaw'])
    command_times = run.cmd_vel.t
    commands = run.cmd_vel.values['command']

    def command_at(t):
        return commands[max(int(np.searchsorted(command_times, t, side='right')) - 1, 0)]

    def commanded_heading(t, step=0.01):
        # the integral of the commanded yaw rate (piecewise constant), from the start's yaw
        return headings[0] + step * sum(command_at(g)[2] for g in np.arange(0.0, t, step))

    windows = []
    for t0, vx, vy, wz in reading.world_velocity_windows(run, push_time, WINDOW, WINDOW / 2):
        c = command_at(t0)
        h = commanded_heading(t0 + WINDOW / 2)
        world = (math.cos(h) * c[0] - math.sin(h) * c[1], math.sin(h) * c[0] + math.cos(h) * c[1])
        ok = _within(vx, world[0]) and _within(vy, world[1]) and _within(wz, c[2])
        windows.append((t0 - push_time, ok, (vx - world[0], vy - world[1], wz - c[2])))
    settled = next((w[0] for k, w in enumerate(windows) if all(x[1] for x in windows[k:])), None)
    last = [w for w in windows if w[0] >= windows[-1][0] - 1.5]
    worst = tuple(max((abs(w[2][n]) for w in last), default=math.nan) for n in range(3))
    return {'settled_after': settled, 'final_heading_error': float(
        headings[-1] - commanded_heading(run.true_yaw.t[-1])), 'worst_last_errors': worst,
        'late_roll': reading.late_roll_range(run, 1.5)}


def walk(job) -> dict:
    name, force, duration, heading_gain, push_time = job
    planner = {} if heading_gain is None else {'heading_feedback_gain': heading_gain}
    scenario = Scenario(duration=duration, commands=(
        Command(0.0, VelocityReference()), Command(0.5, VelocityReference(*WALK))),
        pushes=(Push(push_time, force, 0.1),), planner=planner, name='push_recovery')
    with tempfile.TemporaryDirectory() as out:
        summary = run_walk(scenario, out, plant='pybullet', plots=False)
        result = recovery(reading.read_run(f'{out}/bag'), push_time)
    result.update(name=name, fell=summary['fell'], heading_gain=heading_gain,
                  push_time=push_time)
    return result


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--compare', action='store_true',
                        help='also every push with the heading feedback off')
    parser.add_argument('--jobs', type=int, default=2, help='walks in parallel')
    parser.add_argument('--duration', type=float, default=10.0, help='walk length [s]')
    parser.add_argument('--times', type=float, nargs='+', default=[PUSH_TIME],
                        help='push instants [s] (each push at each)')
    args = parser.parse_args()
    gains = (None, 0.0) if args.compare else (None,)
    jobs = [(name, force, args.duration, gain, t) for t in args.times
            for name, force in PUSHES.items() for gain in gains]
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        results = list(pool.map(walk, jobs))
    times = ', '.join(f'{t}' for t in args.times)
    print(f'0.1 s pushes at {times} s walking {WALK[0]} m/s; windows of {WINDOW} s; bounds '
          f'{BOUND[0]:.0%} or {BOUND[1]} (m/s, rad/s)')
    print('| push | at [s] | heading feedback | fall | back within the bounds after [s] | heading '
          'error at the end [rad] | worst error of the last 1.5 s: vx, vy [m/s], wz [rad/s] | '
          'torso roll of the last 1.5 s, peak to peak [rad] |')
    print('|---|---|---|---|---|---|---|---|')
    for r in results:
        settled = 'never' if r['settled_after'] is None else f'{r["settled_after"]:.2f}'
        worst = ', '.join(f'{e:.3f}' for e in r['worst_last_errors'])
        gain = 'as configured' if r['heading_gain'] is None else 'off'
        print(f'| {r["name"]} | {r["push_time"]} | {gain} | {"yes" if r["fell"] else "no"} | '
              f'{settled} | {r["final_heading_error"]:+.3f} | {worst} | {r["late_roll"]:.3f} |',
              flush=True)
    settled = [r['settled_after'] for r in results]
    back = [x for x in settled if x is not None]
    print(f'back within the bounds: {len(back)} of {len(results)} walks; within 3 s: '
          f'{sum(x <= 3.0 for x in back)}; slowest: '
          f'{max(back) if back else math.nan:.2f} s; falls: {sum(r["fell"] for r in results)}; '
          f'rocking at the end (torso roll over 0.05 rad peak to peak): '
          f'{sum(r["late_roll"] > 0.05 for r in results)}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
