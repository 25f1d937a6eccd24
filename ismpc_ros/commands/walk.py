"""`ismpc walk [--plant pybullet|lip] --scenario FILE --out DIR`: walk a scenario, recorded."""

import logging
from pathlib import Path

NAME = 'walk'
HELP = ('walk a scenario: the gait planner node closed on a plant node in the standalone '
        'runtime, recorded to DIR (bag/, summary.json, plots)')


def add_arguments(parser) -> None:
    """Arguments of `ismpc walk`."""
    parser.add_argument('--plant', choices=['pybullet', 'lip'], default='pybullet',
                        help='what the planner walks: pybullet = the simulated NAO (bridge, '
                             'estimator, whole-body nodes; default), lip = the LIP plant node')
    parser.add_argument('--scenario', required=True, type=Path,
                        help='scenario file (config/scenarios/*.yaml)')
    parser.add_argument('--out', required=True, type=Path, help='run directory to write')
    parser.add_argument('--seed', type=int, default=0, help='seed of the plant noise')
    parser.add_argument('--overwrite', action='store_true',
                        help='replace a previous run in --out')
    parser.add_argument('--no-plots', action='store_true', help='skip the PNG plots')
    parser.add_argument('--physics-in-process', action='store_true',
                        help="step the physics in this process (nao_sim_bridge's "
                             'physics_process false: the same samples, slower)')
    parser.add_argument('--middleware', choices=['runtime', 'rclpy'], default='runtime',
                        help='runtime = the standalone runtime, deterministic, as fast as it '
                             'computes (default); rclpy = every node its own ROS 2 process over '
                             'DDS on the wall clock (needs `ismpc ros-build`)')
    parser.add_argument('--layout', choices=['processes', 'composed'], default='processes',
                        help='with --middleware rclpy: a process per node (default), or the '
                             "suite's nodes composed in one process (`ismpc suite`)")
    parser.add_argument('--domain-id', type=int, default=None,
                        help='with --middleware rclpy: ROS_DOMAIN_ID of the run (default: one '
                             'of its own, from the process id)')
    parser.add_argument('--verbose', action='store_true', help='print every node log line')


def run(args) -> int:
    """Run the walk and print the summary's headline numbers."""
    from ismpc_core.scenario import load_scenario
    from ismpc_ros.walk import run_walk

    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format='%(message)s')
    scenario = load_scenario(args.scenario)  # a malformed file fails before anything runs
    print(f'walking {args.scenario} ({scenario.duration:.1f} s simulated) on the '
          f'{args.plant} plant', flush=True)
    if args.middleware == 'rclpy':
        from ismpc_ros.ros_walk import run_walk_rclpy
        print(f'  middleware rclpy, layout {args.layout}: node logs in {args.out}/logs/',
              flush=True)
        summary = run_walk_rclpy(args.scenario, args.out, plant=args.plant,
                                 layout=args.layout, seed=args.seed, plots=not args.no_plots,
                                 overwrite=args.overwrite, domain_id=args.domain_id,
                                 progress=lambda line: print(line, flush=True))
    else:
        summary = run_walk(scenario, args.out, plant=args.plant, seed=args.seed,
                           plots=not args.no_plots, overwrite=args.overwrite,
                           physics_process=not args.physics_in_process,
                           progress=lambda line: print(line, flush=True))
    tick = summary['mpc_tick_p50']
    fall = f'FELL at {summary["fall_time"]:.2f} s' if summary['fell'] else 'no fall'
    print(f'{args.out}: {summary["duration"]:.2f} s simulated, {fall}, '
          f'distance {summary["distance"]:.3f} m (torso path; '
          f'{summary.get("displacement", 0.0):.3f} m start to end), '
          f'tick p50 {tick * 1e3 if tick is not None else float("nan"):.2f} ms, '
          f'fallbacks {summary["mpc_fallbacks"]}, '
          f'real-time factor {summary["real_time_factor"] or float("nan"):.1f} '
          f'(after {summary["startup_seconds"]:.1f} s of start-up)')
    err = summary.get('velocity_error') or {}
    if err.get('vx') is not None:
        print(f'  velocity error vx {err["vx"]:.4f} m/s, vy {err["vy"]:.4f} m/s, wz '
              f'{err["wz"]:.4f} rad/s; CoP in support {summary["cop_in_support"]}; tick p99 '
              f'{(summary["mpc_tick_p99"] or float("nan")) * 1e3:.2f} ms (max '
              f'{(summary["mpc_tick_max"] or float("nan")) * 1e3:.2f}) -> '
              f'{args.out}/summary.json')
    if summary.get('middleware') == 'rclpy':
        rate = summary.get('clock_rate') or float('nan')
        plant = summary.get('plant_rate') or float('nan')
        status = summary.get('mpc_status_rate') or float('nan')
        cpu = ', '.join(f'{k} {v:.1f} s' for k, v in (summary.get('cpu_seconds') or {}).items()
                        if v is not None)
        print(f'  per wall second: plant samples {plant:.1f} Hz, /clock {rate:.1f} Hz, '
              f'walk/mpc_status {status:.1f} Hz; CPU: {cpu}')
        if summary.get('leftover_processes'):
            print(f"  {summary['leftover_processes']} process(es) of the run were left behind "
                  'and killed', flush=True)
    if summary.get('interrupted'):
        print(f'{args.out}: interrupted; the bag and summary.json are kept')
        return 128 + int(summary.get('signal') or 2)
    return 1 if summary['fell'] else 0
