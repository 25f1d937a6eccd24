"""`ismpc walk [--plant pybullet|lip] --scenario FILE --out DIR`: walk a scenario, recorded."""

import logging
from pathlib import Path
import signal
import sys

from ismpc_ros.commands import integer, output_directory, seed

NAME = 'walk'
HELP = ('walk a scenario: the gait planner node closed on a plant node in the standalone '
        'runtime, recorded to DIR (bag/, summary.json, plots)')
EXIT_FELL = 'the robot fell'


def add_arguments(parser) -> None:
    """Arguments of `ismpc walk`."""
    parser.add_argument('--plant', choices=['pybullet', 'lip'], default='pybullet',
                        help='what the planner walks: pybullet = the simulated NAO (bridge, '
                             'estimator, whole-body nodes), lip = the LIP plant node')
    parser.add_argument('--scenario', required=True, type=Path,
                        help='scenario file (config/scenarios/*.yaml)')
    parser.add_argument('--out', required=True, type=output_directory,
                        help='run directory to write')
    parser.add_argument('--seed', type=seed, default=0, help='seed of the plant noise')
    parser.add_argument('--overwrite', action='store_true',
                        help='replace a previous run in --out')
    parser.add_argument('--no-plots', action='store_true', help='skip the PNG plots')
    parser.add_argument('--physics-in-process', action='store_true',
                        help="step the physics in this process (nao_sim_bridge's "
                             'physics_process false: the same samples, slower)')
    parser.add_argument('--middleware', choices=['runtime', 'rclpy'], default='runtime',
                        help='runtime = the standalone runtime, deterministic, as fast as it '
                             'computes; rclpy = every node its own ROS 2 process over '
                             'DDS on the wall clock (needs `ismpc ros-build`)')
    parser.add_argument('--layout', choices=['processes', 'composed'], default='processes',
                        help='with --middleware rclpy: a process per node, or the '
                             "suite's nodes composed in one process (`ismpc suite`)")
    parser.add_argument('--domain-id', type=integer(0, 232), default=None,
                        help='with --middleware rclpy: ROS_DOMAIN_ID of the run (default: one '
                             'no one else is on, from the process id on)')
    parser.add_argument('--verbose', action='store_true', help='print every node log line')


def run(args) -> int:
    """Run the walk and print the summary's headline numbers."""
    from ismpc_core.scenario import load_scenario
    from ismpc_ros.runs.standalone import run_walk

    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format='%(message)s')
    scenario = load_scenario(args.scenario)  # a malformed file fails before anything runs
    say(f'walking {args.scenario} ({scenario.duration:.1f} s simulated) on the '
        f'{args.plant} plant')
    if args.middleware == 'rclpy':
        from ismpc_ros.runs.processes import run_walk_rclpy
        say(f'  middleware rclpy, layout {args.layout}: node logs in {args.out}/logs/')
        summary = run_walk_rclpy(args.scenario, args.out, plant=args.plant,
                                 layout=args.layout, seed=args.seed, plots=not args.no_plots,
                                 overwrite=args.overwrite, domain_id=args.domain_id,
                                 progress=say)
    else:
        summary = run_walk(scenario, args.out, plant=args.plant, seed=args.seed,
                           plots=not args.no_plots, overwrite=args.overwrite,
                           physics_process=not args.physics_in_process, progress=say)
    # the run is on disk: what follows only tells (a closed terminal does not change the code)
    for line in headline(summary, args.out):
        say(line)
    if summary.get('middleware') == 'rclpy':
        rate = summary.get('clock_rate') or float('nan')
        plant = summary.get('plant_rate') or float('nan')
        status = summary.get('mpc_status_rate') or float('nan')
        cpu = ', '.join(f'{k} {v:.1f} s' for k, v in (summary.get('cpu_seconds') or {}).items()
                        if v is not None)
        say(f'  per wall second: plant samples {plant:.1f} Hz, /clock {rate:.1f} Hz, '
            f'walk/mpc_status {status:.1f} Hz; CPU: {cpu}')
        for line in cpu_split_lines(summary):
            say(line)
        if summary.get('leftover_processes'):
            say(f"  {summary['leftover_processes']} process(es) of the run were left behind "
                'and killed')
    if summary.get('interrupted'):
        number = int(summary.get('signal') or signal.SIGINT)
        skipped = ' (a second signal: no metrics, no plots)' if summary.get('metrics') else ''
        say(f'{args.out}: interrupted by {signal.Signals(number).name} at '
            f'{summary["duration"]:.1f} s: the bag {Path(args.out) / "bag"} is closed and '
            f'complete up to there, summary.json says interrupted{skipped}', sys.stderr)
        return 128 + number
    return 1 if summary['fell'] else 0


def say(line: str, stream=None) -> None:
    """Print a line at once; nothing when the terminal is gone (SIGHUP: the walk goes on to
    close its bag and summary, which do not need it)."""
    try:
        print(line, file=stream or sys.stdout, flush=True)
    except (OSError, ValueError):
        pass


def cpu_split_lines(summary: dict) -> list[str]:
    """The rclpy walk's CPU over the closed loop, per node process and node, and the idle
    shares, as printed after the walk (summary.json's keys, docs/outputs.md)."""
    lines = []
    idle = summary.get('executor_idle_fraction') or {}
    for process, nodes in (summary.get('node_cpu_per_sim_second') or {}).items():
        parts = ', '.join(f'{name} {value:.3f}' for name, value in nodes.items()
                          if value is not None)
        share = idle.get(process)
        lines.append(f'  {process}, CPU s per sim s: {parts}; executor idle '
                     f'{f"{share * 100:.0f} %" if share is not None else "n/a"}')
    free, machine = summary.get('idle_fraction'), summary.get('machine_idle_fraction')
    if free is not None:
        machine = 'n/a' if machine is None else f'{machine * 100:.0f} %'
        lines.append(f'  the run left {free * 100:.0f} % of the {summary.get("cpu_cores")} '
                     f'cores free over the loop (machine idle, other users included: '
                     f'{machine})')
    return lines


def _ms(seconds) -> str:
    return f'{seconds * 1e3:.2f} ms' if seconds is not None else 'n/a'


def headline(summary: dict, out) -> list[str]:
    """The summary's numbers as printed after a walk: rounded, each with its unit ('n/a'
    where the summary has none: a walk stopped by a second signal)."""
    fall_time = summary.get('fall_time')
    fall = (f'FELL at {fall_time:.2f} s' if fall_time is not None else 'FELL') \
        if summary.get('fell') else 'no fall'

    def metres(key):
        value = summary.get(key)
        return f'{value:.2f} m' if value is not None else 'n/a'
    rtf = summary.get('real_time_factor')
    fallbacks = summary.get('mpc_fallbacks')
    startup = summary.get('startup_seconds') or 0.0
    lines = [f'{out}: {summary["duration"]:.2f} s simulated, {fall}, walked '
             f'{metres("displacement")} start to end (torso path {metres("distance")} with the '
             f'sway), planner tick p50 {_ms(summary.get("mpc_tick_p50"))}, fallbacks '
             f'{fallbacks if fallbacks is not None else "n/a"}, real-time factor '
             f'{f"{rtf:.1f}x" if rtf is not None else "n/a"} (after '
             f'{startup:.1f} s of start-up)']
    err = summary.get('velocity_error') or {}
    if err.get('vx') is not None:
        cop = summary.get('cop_in_support')
        lines.append(f'  velocity error vx {err["vx"]:.3f} m/s, vy {err["vy"]:.3f} m/s, wz '
                     f'{err["wz"]:.3f} rad/s; CoP in support '
                     f'{f"{cop * 100:.1f} %" if cop is not None else "n/a"}; tick p99 '
                     f'{_ms(summary["mpc_tick_p99"])} (max {_ms(summary["mpc_tick_max"])}) -> '
                     f'{out}/summary.json')
    if summary.get('non_finite'):
        lines.append(f'  non-finite values (null in summary.json): '
                     f'{", ".join(summary["non_finite"][:6])}')
    if summary.get('plot_error'):
        lines.append(f'  no plots: {summary["plot_error"]}')
    return lines
