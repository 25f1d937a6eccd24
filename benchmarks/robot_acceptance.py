"""The robot's acceptance on every shipped scenario, and its limits: one table per model change.

Each scenario of `config/scenarios/` is walked by the whole suite in the standalone runtime
(`ismpc walk`, the PyBullet NAO, deterministic), and the acceptance of docs/robot-results.md
is printed: fall, the mean velocity error over whole gait cycles after the transients (vx, vy
[mm/s], wz [mrad/s], `summary.json`'s `velocity_error`), the true CoP in the true support
polygon, the planner tick p99. With `--limits`, `benchmarks/robot_limits.py` follows: the
largest lateral push either way (mid left single support, the robot's feedback) and the fastest
forward command walkable for 10 s (its full tables: `python benchmarks/robot_limits.py`).

    python benchmarks/robot_acceptance.py [--limits] [--scenarios NAME ...] [--json FILE]

The simulator's parameters are those of `config/nao_sim_bridge.yaml`; to measure another
value, point ISMPC_CONFIG_DIR at a copy of config/ with it changed. Prints; no asserts.
"""

import argparse
import json
from pathlib import Path
import sys
import tempfile
import time

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this tree, not an installed copy

from ismpc_core.scenario import load_scenario
from ismpc_ros.runs.standalone import run_walk
from ismpc_ros.suite import config

SCENARIOS = Path(__file__).resolve().parent.parent / 'config' / 'scenarios'


def walk(path: Path) -> dict:
    """One scenario's acceptance numbers."""
    scenario = load_scenario(path)
    with tempfile.TemporaryDirectory() as out:
        summary = run_walk(scenario, out, plant='pybullet', plots=False)
    error = summary['velocity_error']
    return {
        'fell': summary['fell'], 'fall_time': summary['fall_time'],
        'vx_mm_s': None if error['vx'] is None else 1e3 * error['vx'],
        'vy_mm_s': None if error['vy'] is None else 1e3 * error['vy'],
        'wz_mrad_s': None if error['wz'] is None else 1e3 * error['wz'],
        'cop_in_support': summary['cop_in_support'],
        'tick_p99_ms': 1e3 * summary['mpc_tick_p99'],
        'real_time_factor': summary['real_time_factor'],
    }


def _cell(value, fmt):
    return 'n/a' if value is None else format(value, fmt)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--scenarios', nargs='+', help='scenario names (default: all)')
    parser.add_argument('--limits', action='store_true',
                        help='also the push limits and the fastest speed (robot_limits)')
    parser.add_argument('--speeds', type=float, nargs='+', default=[0.15, 0.18, 0.2])
    parser.add_argument('--json', help='write the results here')
    args = parser.parse_args()
    names = args.scenarios or sorted(p.stem for p in SCENARIOS.glob('*.yaml'))
    print(f'simulator parameters: {config.config_file("nao_sim_bridge.yaml")}')
    print('| scenario | fall | velocity error vx / vy [mm/s], wz [mrad/s] | CoP in support '
          '[%] | tick p99 [ms] | real-time factor |')
    print('|---|---|---|---|---|---|')
    result = {'scenarios': {}}
    start = time.perf_counter()
    for name in names:
        row = walk(SCENARIOS / f'{name}.yaml')
        result['scenarios'][name] = row
        fall = f'at {row["fall_time"]:.2f} s' if row['fell'] else 'no'
        print(f'| {name} | {fall} | {_cell(row["vx_mm_s"], ".1f")} / '
              f'{_cell(row["vy_mm_s"], ".1f")}, {_cell(row["wz_mrad_s"], ".1f")} | '
              f'{_cell(row["cop_in_support"] and 100 * row["cop_in_support"], ".1f")} | '
              f'{row["tick_p99_ms"]:.1f} | {_cell(row["real_time_factor"], ".2f")} |',
              flush=True)
    if args.limits:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        import robot_limits
        print('largest lateral pushes (0.1 s, mid left single support, 0.08 m/s):',
              flush=True)
        labels = {('away_from_swing', 'left_single', 'on'): 'away',
                  ('toward_swing', 'left_single', 'on'): 'towards'}
        for key, force in robot_limits.largest_pushes(list(labels)).items():
            result[f'push_{labels[key]}'] = force
            print(f'  -> {labels[key]} from the swing foot: {force:.1f} N', flush=True)
        fastest = None
        print('forward speed walkable for 10 s:', flush=True)
        for speed in args.speeds:
            row = robot_limits.speed_walkable(f'forward_{speed:.3f}', (speed, 0.0, 0.0))
            result[f'speed_{speed:.3f}'] = {'sustained': row['walkable'],
                                            'achieved': row['achieved']}
            if row['walkable']:
                fastest = speed
        result['fastest_sustained'] = fastest
        print(f'  -> fastest sustained: {fastest} m/s')
    print(f'wall time {time.perf_counter() - start:.0f} s')
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2) + '\n', encoding='utf-8')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
