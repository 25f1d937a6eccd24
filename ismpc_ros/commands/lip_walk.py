"""`ismpc lip-walk --scenario FILE --out DIR`: the gait planner on the LIP (paper Sect. V).

Runs each scenario (docs/scenarios.md; pushes act as CoM-velocity jumps of
force * duration / mass) and writes, per scenario, DIR/<name>/metrics.json and plots
(top view with the landed footsteps, CoM and ZMP; x, y, heading and velocity over time).
`--max-push` instead finds by bisection the largest lateral impulse (0.1 s push, mid single
support, walking at 0.08 m/s) the planner recovers from, in both directions, and prints it.
"""

import json
from pathlib import Path

from ismpc_core.errors import IsmpcError
from ismpc_core.scenario import Command, Push, Scenario, load_scenario
from ismpc_core.sim.lip_walk import DEFAULT_MASS, run_lip_walk, walk_metrics
from ismpc_core.types import PlannerStatus, VelocityReference
from ismpc_ros.commands import output_directory, positive_float
from ismpc_ros.runs.directory import Output

NAME = 'lip-walk'
HELP = 'gait planner (automatic footsteps, turning, stopping, pushes) on the LIP (Sect. V)'
EXIT_FELL = 'a scenario ended STOPPED (the planner gave up)'


def add_arguments(parser):
    parser.add_argument('--scenario', nargs='+', help='scenario file(s) (config/scenarios/)')
    parser.add_argument('--out', type=output_directory, help='output directory')
    parser.add_argument('--mass', type=positive_float(' [kg]'), default=DEFAULT_MASS,
                        help='robot mass [kg]')
    parser.add_argument('--max-push', action='store_true',
                        help='find the largest recovered lateral push by bisection')
    parser.add_argument('--push-duration', type=positive_float(' [s]'), default=0.1,
                        help='push duration [s]')
    parser.add_argument('--no-plots', action='store_true', help='metrics only')
    parser.add_argument('--overwrite', action='store_true',
                        help='replace what a previous lip-walk wrote in --out')


def recovered(metrics: dict, reference: float = 0.08) -> bool:
    """Recovered: never STOPPED, CoM bounded, walking on at the commanded speed afterwards."""
    err = metrics['velocity_error']
    return (metrics['status_counts']['STOPPED'] == 0 and err['vx'] is not None
            and err['vx'] < 0.2 * reference and err['vy'] < 0.2 * reference)


def push_scenario(impulse: float, duration: float) -> Scenario:
    """Walk at 0.08 m/s; a lateral push of `impulse` [N s] at 4.1 s (mid left single support)."""
    return Scenario(duration=9.0,
                    commands=(Command(0.0, VelocityReference()),
                              Command(0.5, VelocityReference(0.08))),
                    pushes=(Push(4.1, (0.0, impulse / duration, 0.0), duration),),
                    name=f'push_{impulse:+.3f}')


def max_push(sign: float, duration: float, mass: float, high: float = 3.0, iters: int = 12):
    """Largest |impulse| [N s] recovered in direction sign (bisection; monotone assumed)."""
    lo, hi = 0.0, high
    if recovered(walk_metrics(run_lip_walk(push_scenario(sign * hi, duration), mass=mass))):
        return hi
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        ok = recovered(walk_metrics(run_lip_walk(push_scenario(sign * mid, duration),
                                                 mass=mass)))
        lo, hi = (mid, hi) if ok else (lo, mid)
    return lo


def run(args) -> int:
    """The LIP walks (or the push bisection) into --out, a directory locked for the run with
    its manifest (`runs.directory`: a previous run's files replaced only with --overwrite, a
    file no run wrote never)."""
    from ismpc_ros.runs.directory import ERROR_LOG, run_directory
    if args.max_push:
        if not args.out:
            return _max_push(args, None)
        with run_directory(args.out, (Output(MAX_PUSH), Output(ERROR_LOG)),
                           overwrite=args.overwrite, command='ismpc lip-walk --max-push'
                           ) as run_dir:
            return _max_push(args, run_dir)
    if not args.scenario or not args.out:
        raise IsmpcError('give --scenario FILE... and --out DIR (or --max-push)')
    scenarios = {}  # every file is read (and refused) before the directory is touched
    for path in args.scenario:
        name = Path(path).stem
        if name in scenarios:
            raise IsmpcError(f'{path}: a second scenario named {name!r} (its directory in '
                             '--out): give each scenario once, under names of their own')
        scenarios[name] = (path, load_scenario(path))
    outputs = [Output(name, SCENARIO_FILES) for name in scenarios] + [Output(ERROR_LOG)]
    with run_directory(args.out, outputs, overwrite=args.overwrite,
                       command='ismpc lip-walk') as run_dir:
        return _walks(args, run_dir, scenarios)


MAX_PUSH = 'max_push.json'
SCENARIO_FILES = ('metrics.json', 'top_view.png', 'time_series.png')  # in DIR/<scenario>/


def _max_push(args, run_dir) -> int:
    """The bisection of `max_push` both ways; max_push.json in run_dir (if any)."""
    d = args.push_duration
    results = {}
    for label, sign in (('towards_swing_foot (-y, left stance)', -1.0),
                        ('away_from_swing_foot (+y, left stance)', 1.0)):
        impulse = max_push(sign, d, args.mass)
        results[label] = impulse
        print(f'largest recovered lateral push {label}: {impulse:.3f} N s '
              f'({impulse / d:.1f} N for {d} s; CoM velocity jump '
              f'{impulse / args.mass:.3f} m/s)')
    if run_dir is not None:
        run_dir.will_write(Output(MAX_PUSH)).write_text(json.dumps(
            {'duration': d, 'mass': args.mass, 'impulse': results}, indent=2))
    return 0


def _walks(args, run_dir, scenarios: dict) -> int:
    failed = 0
    for name, (path, scenario) in scenarios.items():
        log = run_lip_walk(scenario, mass=args.mass)
        metrics = walk_metrics(log)
        metrics['scenario'] = str(path)
        d = run_dir.will_write(Output(name, SCENARIO_FILES))
        d.mkdir(exist_ok=True)
        (d / 'metrics.json').write_text(json.dumps(metrics, indent=2))
        if not args.no_plots:
            from ismpc_ros.plots.lip_walk import plot_walk
            plot_walk(d, log, scenario.description or name)
        stopped = metrics['status_counts'][PlannerStatus.STOPPED.name]
        failed += stopped > 0
        err = metrics['velocity_error']
        fmt = ' '.join(f'{k}={v:.4f}' if v is not None else f'{k}=n/a' for k, v in err.items())
        print(f'{name}: velocity error {fmt}, zmp violation {metrics["zmp_violation_max"]:.2e} m, '
              f'statuses {metrics["status_counts"]}, tick p50/p99 '
              f'{metrics["tick_p50"] * 1e3:.2f}/{metrics["tick_p99"] * 1e3:.2f} ms, at rest '
              f'{metrics["ended_at_rest"]} -> {d}')
    return 1 if failed else 0


