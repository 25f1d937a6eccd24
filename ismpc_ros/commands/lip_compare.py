"""`ismpc lip-compare --out DIR`: IS-MPC vs standard MPC on the LIP (paper Sect. IV, Figs. 2-4).

Both schemes track the same evenly spaced footsteps (0.3 s steps: 0.1 s double + 0.2 s single
support, 0.02 m ZMP square, h_CoM 0.26 m, delta 0.01 s) with horizons 0.9, 0.65 and 0.6 s, and
the same solver. Writes one PNG per horizon and metrics.json:
{"runs": [{"scheme", "horizon", "bounded", "com_y_min", "com_y_max", "asymmetry",
"zmp_violation_max", "solve_p50", "solve_p99", ...}], "tail_study": [...], "setup": {...}}.
"""

import json

from ismpc_core.baselines.standard import StandardMpc
from ismpc_core.errors import IsmpcError
from ismpc_core.footsteps import evenly_spaced_plan
from ismpc_core.mpc import IsMpc, IsMpcConfig
from ismpc_core.sim.closed_loop import run_closed_loop, run_metrics
from ismpc_core.solvers import make_solver
from ismpc_ros.commands import output_directory, positive_float
from ismpc_ros.runs.directory import Output

NAME = 'lip-compare'
HELP = 'IS-MPC vs standard (jerk) MPC on the LIP with assigned footsteps (paper Sect. IV)'


def add_arguments(parser):
    parser.add_argument('--out', required=True, type=output_directory, help='output directory')
    parser.add_argument('--duration', type=positive_float(' [s]', 3600.0), default=8.0,
                        help='simulated time [s]')
    parser.add_argument('--horizons', type=positive_float(' [s]', 20.0), nargs='+',
                        default=[0.9, 0.65, 0.6],
                        help='prediction horizons T_h [s]')
    parser.add_argument('--stride', type=positive_float(' [m]'), default=0.1,
                        help='forward distance between footsteps [m]')
    parser.add_argument('--width', type=positive_float(' [m]'), default=0.1,
                        help='lateral distance between the feet [m]')
    parser.add_argument('--transient', type=float, default=2.0,
                        help='start transient left out of the lateral statistics [s]')
    parser.add_argument('--solver', default='osqp', help='QP solver: osqp or clarabel')
    parser.add_argument('--no-tail-study', action='store_true',
                        help='skip the IS-MPC runs with the truncated and anticipative tails')
    parser.add_argument('--no-plots', action='store_true', help='metrics only')
    parser.add_argument('--overwrite', action='store_true',
                        help='replace what a previous lip-compare wrote in --out')


def _plan(args):
    n_steps = int(args.duration / 0.3) + 8  # the plan must outlast every horizon
    return evenly_spaced_plan(n_steps, stride=args.stride, width=args.width,
                              step_duration=0.3, double_support_duration=0.1, start_time=0.3)


def _run(scheme, tail, horizon, args):
    config = IsMpcConfig(com_height=0.26, sampling_period=0.01, horizon_duration=horizon,
                         tail=tail, tail_period=0.6, zmp_box_size=0.02)
    plan = _plan(args)
    cls = IsMpc if scheme == 'ismpc' else StandardMpc
    controller = cls(config, plan, solver=make_solver(args.solver))
    log = run_closed_loop(controller, args.duration)
    metrics = {'scheme': scheme, 'horizon': horizon, 'tail': tail if scheme == 'ismpc' else None}
    metrics.update(run_metrics(log, transient=args.transient))
    return metrics, log, plan


def _png_name(horizon: float) -> str:
    return f'lip_compare_Th{int(round(horizon * 100)):03d}.png'


def run(args) -> int:
    """Run the comparison into --out, a directory locked for the run with its manifest
    (`runs.directory`: a previous run's files replaced only with --overwrite, a file no run
    wrote never)."""
    from ismpc_ros.runs.directory import ERROR_LOG, run_directory
    if not 0.0 <= args.transient < args.duration:
        raise IsmpcError(f'--transient {args.transient} s must be in [0, --duration '
                         f'{args.duration} s)')
    try:  # an unknown or missing solver is refused before the directory is touched
        make_solver(args.solver)
    except ImportError as exc:
        raise IsmpcError(f'--solver {args.solver}: its package is not installed ({exc})'
                         ) from exc
    outputs = [Output('metrics.json'), Output(ERROR_LOG)]
    if not args.no_plots:
        outputs += [Output(_png_name(h)) for h in args.horizons]
    with run_directory(args.out, outputs, overwrite=args.overwrite,
                       command='ismpc lip-compare') as run_dir:
        return _compare(args, run_dir)


def _compare(args, run_dir) -> int:
    out = run_dir.path
    runs, study = [], []
    for horizon in args.horizons:
        pair = []
        for scheme in ('ismpc', 'standard'):
            metrics, log, plan = _run(scheme, 'periodic', horizon, args)
            runs.append(metrics)
            label = 'IS-MPC (periodic tail)' if scheme == 'ismpc' else 'standard MPC (jerk)'
            pair.append((label, log, plan, 0.02))
            print(f'T_h={horizon:.2f} s {scheme:8s}: bounded={metrics["bounded"]} '
                  f'y=[{metrics["com_y_min"]:+.4f}, {metrics["com_y_max"]:+.4f}] m '
                  f'asymmetry={metrics["asymmetry"]:.3f} '
                  f'zmp_violation_max={metrics["zmp_violation_max"]:.1e} m '
                  f'solve p50/p99={metrics["solve_p50"] * 1e3:.2f}/'
                  f'{metrics["solve_p99"] * 1e3:.2f} ms')
        if not args.no_tail_study:
            for tail in ('truncated', 'anticipative'):
                metrics, _, _ = _run('ismpc', tail, horizon, args)
                study.append(metrics)
                print(f'T_h={horizon:.2f} s ismpc/{tail}: bounded={metrics["bounded"]} '
                      f'asymmetry={metrics["asymmetry"]:.3f} failures={metrics["qp_failures"]}')
        if not args.no_plots:
            from ismpc_ros.plots.lip import plot_lip_pair  # noqa: PLC0415 (matplotlib is slow)

            path = run_dir.will_write(Output(_png_name(horizon)))
            plot_lip_pair(path, pair, f'T_h = {horizon} s: IS-MPC (top) vs standard '
                                            f'MPC (bottom)')
    setup = {'com_height': 0.26, 'sampling_period': 0.01, 'step_duration': 0.3,
             'double_support_duration': 0.1, 'zmp_box_size': 0.02, 'stride': args.stride,
             'width': args.width, 'duration': args.duration, 'transient': args.transient,
             'solver': args.solver}
    run_dir.will_write(Output('metrics.json')).write_text(json.dumps(
        {'runs': runs, 'tail_study': study, 'setup': setup}, indent=2))
    print(f'wrote {out / "metrics.json"}')
    return 0
