"""The state estimator's DCM after a push, against the simulator's truth: a benchmark.

The whole suite walks in the standalone runtime (the PyBullet NAO, deterministic) at 0.08 m/s
with the push margin benchmark's 0.1 s torso pushes (`benchmarks/robot_limits.py`: its
phases, from 3.95 s mid left single support, from 4.075 s over the double support to the
right foot, from 4.2 s mid right single support; its four directions), each at a force near
the margin with the feedback as shipped (`PUSH_FORCES`, 18-27 N), the whole configuration as
shipped (config/: the planner's feedback runs on the estimate measured). Compared
are the estimate `walk/com_state` and the truth `sim/ground_truth/com`, sample by sample (both
stamped with the same joint state's time), through the divergent component of motion
    xi = x + xdot / omega,   omega = sqrt(g / h),  h = config/gait_planner.yaml's com_height,
horizontal (x, y): per push, the error |xi_est - xi_true| in the 0.6 s from the push's start
(`WINDOW`), rms and peak, beside the same window of the same walk unpushed; then the unpushed
walks' whole-run errors of the CoM position, velocity and DCM (config/scenarios/straight.yaml,
20 s at 0.08 m/s, and the push walk without the push). A walk that falls is marked (its fall
comes after the window in every walk measured: docs/push-recovery.md).

    python benchmarks/dcm_estimate.py [--workers N] [--json FILE] [--bags DIR]

13 walks plus straight.yaml (about 3 min on two free cores). Prints; no asserts.
"""

import argparse
from concurrent.futures import ProcessPoolExecutor
import json
import math
import multiprocessing
from pathlib import Path
import sys
import tempfile

import numpy as np
import yaml

# this tree's packages first (an installed checkout elsewhere must not be the one measured)
sys.path[0:0] = [str(Path(__file__).resolve().parents[1]), str(Path(__file__).resolve().parent)]
import robot_limits  # noqa: E402  (the margin benchmark's cells)

from ismpc_core.scenario import load_scenario  # noqa: E402
from ismpc_ros.bags import reading  # noqa: E402
from ismpc_ros.runs.standalone import run_walk  # noqa: E402
from ismpc_ros.suite import config  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
WINDOW = 0.6  # [s] from the push's start
GRAVITY = 9.80665
# per cell, the largest force survived with the feedback as shipped (docs/push-recovery.md's
# margin table, "on"), or one or two bisection steps (2.25 N) below it where that walk fell on
# 4b86b4c (survival is not monotone in the force near the limit): every one survived there [N]
PUSH_FORCES = {
    ('left_single', 'away_from_swing'): 20.25, ('left_single', 'toward_swing'): 20.25,
    ('left_single', 'forward'): 18.0, ('left_single', 'backward'): 20.25,
    ('double', 'away_from_swing'): 27.0, ('double', 'toward_swing'): 24.75,
    ('double', 'forward'): 18.0, ('double', 'backward'): 22.5,
    ('right_single', 'away_from_swing'): 18.0, ('right_single', 'toward_swing'): 24.75,
    ('right_single', 'forward'): 18.0, ('right_single', 'backward'): 18.0,
}
UNPUSHED_PHASE = 'right_single'  # the latest push start: its walk covers every window


def omega() -> float:
    """sqrt(g / h) of the planner's com_height (gait_planner.yaml of the suite's config
    folder, `ismpc_ros.suite.config.config_dir`) [1/s]."""
    data = yaml.safe_load((config.config_dir() / 'gait_planner.yaml').read_text())
    height = next(iter(data.values()))['ros__parameters']['planner']['com_height']
    return math.sqrt(GRAVITY / float(height))


def errors(run, w: float) -> dict:
    """Per sample (t, CoM position error, velocity error, DCM error), horizontal [m, m/s, m]:
    the estimate and the truth at the same stamps."""
    est, true = run.com_state, run.true_com
    index = {round(t, 6): i for i, t in enumerate(true.t)}
    rows = [(i, index[round(t, 6)]) for i, t in enumerate(est.t) if round(t, 6) in index]
    i, j = np.array(rows).T
    dp = est.values['position'][i, :2] - true.values['position'][j, :2]
    dv = est.values['velocity'][i, :2] - true.values['velocity'][j, :2]
    return {'t': est.t[i], 'position': np.linalg.norm(dp, axis=1),
            'velocity': np.linalg.norm(dv, axis=1),
            'dcm': np.linalg.norm(dp + dv / w, axis=1)}


def _rms(x) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if len(x) else math.nan


def _window(e: dict, start: float) -> tuple[float, float]:
    mask = (e['t'] >= start - 1e-9) & (e['t'] <= start + WINDOW + 1e-9)
    return _rms(e['dcm'][mask]), float(e['dcm'][mask].max()) if mask.any() else math.nan


def _walk(job) -> dict:
    """One walk's per-sample errors (and its fall) from a scenario."""
    name, scenario, keep = job
    if isinstance(scenario, str):
        scenario = load_scenario(scenario)
    with tempfile.TemporaryDirectory() as scratch:
        out = scratch if keep is None else str(Path(keep) / name.replace('/', '-'))
        summary = run_walk(scenario, out, plant='pybullet', plots=False, overwrite=True)
        run = reading.read_run(f'{out}/bag')
    e = errors(run, omega())
    return {'name': name, 'fell': summary['fell'], 'fall_time': summary['fall_time'],
            'errors': e}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--workers', type=int, default=2, help='parallel walks (default 2)')
    parser.add_argument('--json', help='write the results here')
    parser.add_argument('--bags', metavar='DIR', help='keep the walks (run directories) here')
    args = parser.parse_args()
    w = omega()
    jobs = [(f'{phase}/{direction}', robot_limits.push_scenario(direction, phase, force, {}),
             args.bags) for (phase, direction), force in PUSH_FORCES.items()]
    jobs.append(('unpushed', robot_limits.push_scenario('forward', UNPUSHED_PHASE, 0.0, {}),
                 args.bags))
    jobs.append(('straight', str(ROOT / 'config' / 'scenarios' / 'straight.yaml'), args.bags))
    context = multiprocessing.get_context('spawn')
    with ProcessPoolExecutor(max_workers=args.workers, mp_context=context) as pool:
        walks = {r['name']: r for r in pool.map(_walk, jobs)}
    unpushed = walks['unpushed']['errors']
    print(f'DCM error |xi_est - xi_true| (x + xdot / omega, omega {w:.3f} 1/s), horizontal, '
          f'in the {WINDOW} s from the push start [mm]:')
    print('| phase | direction | force [N] | rms | peak | unpushed walk, same window: rms | '
          'peak | fell |')
    print('|---|---|---|---|---|---|---|---|')
    result = {'omega': w, 'pushes': {}, 'unpushed': {}}
    for (phase, direction), force in PUSH_FORCES.items():
        walk = walks[f'{phase}/{direction}']
        start = robot_limits.PHASES[phase][0]
        rms, peak = _window(walk['errors'], start)
        base_rms, base_peak = _window(unpushed, start)
        fell = f'{walk["fall_time"]:.2f} s' if walk['fell'] else 'no'
        print(f'| {phase} | {direction} | {force:.1f} | {rms * 1e3:.1f} | {peak * 1e3:.1f} | '
              f'{base_rms * 1e3:.1f} | {base_peak * 1e3:.1f} | {fell} |')
        result['pushes'][f'{phase}/{direction}'] = {
            'force': force, 'rms': rms, 'peak': peak, 'unpushed_rms': base_rms,
            'unpushed_peak': base_peak, 'fell': walk['fell'], 'fall_time': walk['fall_time']}
    rms_all = [v['rms'] for v in result['pushes'].values()]
    peak_all = [v['peak'] for v in result['pushes'].values()]
    print(f'all pushes: rms {min(rms_all) * 1e3:.1f}-{max(rms_all) * 1e3:.1f} mm (mean '
          f'{np.mean(rms_all) * 1e3:.1f}), peak {min(peak_all) * 1e3:.1f}-'
          f'{max(peak_all) * 1e3:.1f} mm')
    print('\nunpushed walks, whole run (horizontal): CoM position error rms / max [mm], velocity '
          'error rms / max [mm/s], DCM error rms / max [mm]:')
    for name in ('straight', 'unpushed'):
        e, walk = walks[name]['errors'], walks[name]
        row = {key: (_rms(e[key]), float(e[key].max())) for key in ('position', 'velocity', 'dcm')}
        result['unpushed'][name] = {**{f'{k}_rms': v[0] for k, v in row.items()},
                                    **{f'{k}_max': v[1] for k, v in row.items()},
                                    'fell': walk['fell']}
        label = 'straight.yaml' if name == 'straight' else 'push walk unpushed'
        print(f'  {label:20s} position {row["position"][0] * 1e3:.1f} / '
              f'{row["position"][1] * 1e3:.1f}, velocity {row["velocity"][0] * 1e3:.1f} / '
              f'{row["velocity"][1] * 1e3:.1f}, DCM {row["dcm"][0] * 1e3:.1f} / '
              f'{row["dcm"][1] * 1e3:.1f}{", FELL" if walk["fell"] else ""}')
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
