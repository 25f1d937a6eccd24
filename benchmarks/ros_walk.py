"""The suite on real ROS 2: `ismpc walk --middleware rclpy` over scenarios and layouts, a table.

    python benchmarks/ros_walk.py [--scenarios straight lateral_push ...]
        [--layouts processes composed] [--plant pybullet|lip] [--out out/ros_walk]

Needs the pip route's ROS build (`pip install -e '.[ros]' && ismpc ros-build`). Each run is
real time on the wall clock (a 24 s scenario takes about 30 s). Prints, per run: fall, the
velocity error, CoP in support, the rates per wall second of the plant's samples (the LoLA
cycle, 83.3 Hz; the LIP, 100 Hz), of /clock and of walk/mpc_status (100 Hz), the planner's
ticks per simulated second, the tick p50/p99, the CPU seconds of every process per
simulated second over the closed loop (from /proc: the bridge's with its physics process), the
share of the cores the run left free, the machine's idle share (other users included) and the
load average at the run's end;
then a second table: per node process, the CPU of each node's callbacks, of rclpy's /clock
time sources and the rest (`other`: executor, DDS), and its executor thread's idle share
(docs/outputs.md, "The rclpy route's keys"). With the load average before and after, since
this VM's speed drifts and other users' processes share its cores.
"""

import argparse
import json
import os
from pathlib import Path
import subprocess
import sys

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this tree, not an installed copy

REPO = Path(__file__).resolve().parents[1]
ROBOT_SCENARIOS = ('straight', 'direction_change', 'speed_ramp', 'lateral_push',
                   'turn_in_place', 'circle', 'walk_and_stop', 'backwards_sideways')


def run(scenario: str, layout: str, plant: str, out: Path) -> dict:
    directory = out / f'{plant}_{layout}_{scenario}'
    command = [sys.executable, '-m', 'ismpc_ros.cli', 'walk', '--middleware', 'rclpy',
               '--layout', layout, '--plant', plant, '--scenario',
               str(REPO / 'config' / 'scenarios' / f'{scenario}.yaml'), '--out',
               str(directory), '--overwrite', '--no-plots']
    result = subprocess.run(command, capture_output=True, text=True, cwd=REPO, check=False)
    path = directory / 'summary.json'
    if not path.is_file():
        print(result.stdout[-2000:], result.stderr[-2000:], file=sys.stderr)
        return {}
    return json.loads(path.read_text())


def _f(value, scale=1.0, digits=1):
    return '-' if value is None else f'{value * scale:.{digits}f}'


def row(scenario: str, layout: str, s: dict) -> str:
    if not s:
        return f'| {scenario} | {layout} | failed to run | {os.getloadavg()[0]:.1f} |'
    err = s.get('velocity_error') or {}
    worst = max((abs(err[k]) for k in ('vx', 'vy') if err.get(k) is not None), default=None)
    loop = s.get('loop_cpu_per_sim_second') or {}
    cpu = ', '.join(f'{k} {v:.2f}' for k, v in loop.items() if v is not None)
    fell = f"fell {s['fall_time']:.2f} s" if s['fell'] else 'no'
    return (f"| {scenario} | {layout} | {fell} | {_f(worst, 1e3)} | "
            f"{_f(s['cop_in_support'], 100)} | {_f(s['plant_rate'])} | "
            f"{_f(s['clock_rate'])} | {_f(s['mpc_status_rate'])} | "
            f"{_f(s['mpc_status_per_sim_second'])} | {_f(s['mpc_tick_p50'], 1e3, 2)} / "
            f"{_f(s['mpc_tick_p99'], 1e3, 2)} | {_f(s['real_time_factor'], 1, 2)} | {cpu} | "
            f"{_f(s.get('idle_fraction'), 100, 0)} / "
            f"{_f(s.get('machine_idle_fraction'), 100, 0)} | {os.getloadavg()[0]:.1f} |")


def split_rows(scenario: str, layout: str, s: dict) -> list[str]:
    """The second table's rows of a run: one per node process."""
    idle = s.get('executor_idle_fraction') or {}
    rows = []
    for process, nodes in (s.get('node_cpu_per_sim_second') or {}).items():
        named = ', '.join(f'{k} {v:.3f}' for k, v in nodes.items()
                          if k not in ('/clock', 'other') and v is not None)
        rows.append(f'| {scenario} | {layout} | {process} | {named} | '
                    f"{_f(nodes.get('/clock'), 1, 3)} | {_f(nodes.get('other'), 1, 3)} | "
                    f'{_f(sum(v for v in nodes.values() if v is not None), 1, 3)} | '
                    f'{_f(idle.get(process), 100, 0)} |')
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--scenarios', nargs='+', default=None)
    parser.add_argument('--layouts', nargs='+', default=['processes', 'composed'],
                        choices=['processes', 'composed'])
    parser.add_argument('--plant', default='pybullet', choices=['pybullet', 'lip'])
    parser.add_argument('--out', type=Path, default=REPO / 'out' / 'ros_walk')
    args = parser.parse_args()
    scenarios = args.scenarios or (ROBOT_SCENARIOS if args.plant == 'pybullet'
                                   else ('walk_and_stop', 'straight'))
    print(f'load average before: {os.getloadavg()}')
    print('| scenario | layout | fall | max velocity error vx/vy [mm/s] | CoP in support [%] | '
          'plant samples [Hz wall] | /clock [Hz wall] | mpc_status [Hz wall] | '
          'ticks per sim s | tick p50 / p99 [ms] | real-time factor | '
          'CPU s per sim s over the loop | cores left free / machine idle [%] | '
          'load average (1 min) after |')
    print('|' + '---|' * 14)
    splits = []
    for scenario in scenarios:
        for layout in args.layouts:
            summary = run(scenario, layout, args.plant, args.out)
            print(row(scenario, layout, summary), flush=True)
            splits += split_rows(scenario, layout, summary)
    print()
    print('| scenario | layout | process | its nodes, CPU s per sim s | /clock | other | '
          'process | executor idle [%] |')
    print('|' + '---|' * 8)
    for line in splits:
        print(line)
    print(f'load average after: {os.getloadavg()}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
