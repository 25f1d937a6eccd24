"""Limits of the walking robot in the whole suite (`ismpc walk --plant pybullet`): a benchmark.

1. The largest lateral push (force for 0.1 s, applied mid single support) the robot survives
   while walking at 0.08 m/s, by bisection on the force, both directions. The push is at
   4.1 s: the walk starts at 0.5 s, the first touchdown is 0.1 s later and a step lasts 0.3 s
   (0.1 s double support), so 4.1 s is the middle of the left foot's single support; +y pushes
   away from the swing foot, -y towards it.
2. The fastest forward speed sustained for 10 s: the command ramps up in 4 steps of 1 s and
   holds for 10 s; sustained = no fall, the true speed over the last 10 s within 20 % of the
   command and the true CoP in the true support polygon in at least 95 % of the samples (the
   acceptance of `ismpc walk`).

    python benchmarks/robot_limits.py [--push-only | --speed-only] [--json FILE]

Prints every run; no asserts.
"""

import argparse
import json
import math
import tempfile

import numpy as np

from ismpc_core.scenario import Command, Push, Scenario
from ismpc_core.types import VelocityReference
from ismpc_ros import analysis
from ismpc_ros.walk import run_walk


def _run(scenario):
    with tempfile.TemporaryDirectory() as out:
        summary = run_walk(scenario, out, plant='pybullet', plots=False)
        run = analysis.read_run(f'{out}/bag')
    return summary, run


def push_survived(force: float, duration: float = 0.1) -> bool:
    scenario = Scenario(duration=8.0, commands=(Command(0.0, VelocityReference()),
                                                Command(0.5, VelocityReference(0.08))),
                        pushes=(Push(4.1, (0.0, force, 0.0), duration),), name='push')
    summary, _ = _run(scenario)
    outcome = f'FELL at {summary["fall_time"]:.2f} s' if summary['fell'] else 'survived'
    print(f'  push {force:+6.1f} N x {duration} s: {outcome}', flush=True)
    return not summary['fell']


def largest_push(sign: float, high: float = 60.0, tolerance: float = 1.0) -> float:
    lo, hi = 0.0, high
    if push_survived(sign * hi):
        return hi
    while hi - lo > tolerance:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if push_survived(sign * mid) else (lo, mid)
    return lo


def speed_sustained(speed: float) -> tuple[bool, float]:
    ramp = [Command(0.0, VelocityReference())] + [
        Command(0.5 + i, VelocityReference(speed * (i + 1) / 4)) for i in range(4)]
    scenario = Scenario(duration=14.5, commands=tuple(ramp), name='speed')
    summary, run = _run(scenario)
    com = run.true_com
    if summary['fell'] or com is None:
        print(f'  {speed:.3f} m/s: FELL at {summary["fall_time"]:.2f} s', flush=True)
        return False, math.nan
    i, j = np.searchsorted(com.t, [4.5, 14.4])
    achieved = float(np.linalg.norm(com.values['position'][j, :2] - com.values['position'][i, :2])
                     / (com.t[j] - com.t[i]))
    ok = abs(achieved - speed) <= 0.2 * speed and (summary['cop_in_support'] or 0.0) >= 0.95
    print(f'  {speed:.3f} m/s: achieved {achieved:.3f} m/s over 10 s, CoP in support '
          f'{summary["cop_in_support"]:.3f} -> {"sustained" if ok else "not sustained"}',
          flush=True)
    return ok, achieved


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--push-only', action='store_true')
    parser.add_argument('--speed-only', action='store_true')
    parser.add_argument('--speeds', type=float, nargs='+',
                        default=[0.10, 0.12, 0.13, 0.14, 0.15])
    parser.add_argument('--json', help='write the results here')
    args = parser.parse_args()
    result = {}
    if not args.speed_only:
        for label, sign in (('away_from_swing_foot (+y)', 1.0),
                            ('towards_swing_foot (-y)', -1.0)):
            print(f'largest lateral push {label}, 0.1 s, mid left single support, 0.08 m/s:')
            result[f'push_{label.split()[0]}'] = force = largest_push(sign)
            print(f'  -> {force:.1f} N ({force * 0.1:.2f} N s)')
    if not args.push_only:
        print('forward speed sustained for 10 s:')
        fastest = None
        for speed in args.speeds:
            ok, achieved = speed_sustained(speed)
            result[f'speed_{speed:.3f}'] = {'sustained': ok, 'achieved': achieved}
            if ok:
                fastest = speed
        result['fastest_sustained'] = fastest
        print(f'  -> fastest sustained: {fastest} m/s')
    if args.json:
        with open(args.json, 'w') as f:
            json.dump(result, f, indent=2)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
