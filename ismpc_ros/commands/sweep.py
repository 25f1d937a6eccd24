"""`ismpc sweep SPEC --out DIR`: many walks of one scenario, one table (and push maps)."""

from pathlib import Path

from ismpc_ros.commands import integer, output_directory

NAME = 'sweep'
HELP = ('run a sweep spec (config/sweeps/*.yaml): one `ismpc walk` per point on a local pool '
        'or Ray, results in DIR/results.csv; a push_map spec bisects the largest survivable '
        'push and draws DIR/push_map.png')


# what exit code 1 means (the CLI's exit-code table in --help); a fall is a result, not 1
EXIT_FELL = 'a point errored or timed out (falls are results: 0)'


def add_arguments(parser) -> None:
    """Arguments of `ismpc sweep`."""
    parser.add_argument('spec', type=Path, help='sweep spec file (config/sweeps/*.yaml)')
    parser.add_argument('--out', required=True, type=output_directory,
                        help='output directory; rerun into it to resume an interrupted sweep')
    parser.add_argument('--executor', choices=['local', 'ray'], default='local',
                        help='local = a process per point, one per core (default); ray = Ray '
                             "tasks (pip install 'ismpc[cluster]')")
    parser.add_argument('--address', default=None,
                        help="with --executor ray: a cluster's address, or 'auto' (default: "
                             'a local Ray instance)')
    parser.add_argument('--workers', type=integer(1, 4096), default=None,
                        help='points at once (default: one per core; with a Ray cluster, its '
                             'CPUs)')
    parser.add_argument('--limit', type=integer(1, 10**6), default=None,
                        help='run only the first N points of a grid or random sweep')
    parser.add_argument('--keep-bags', action='store_true',
                        help="keep every point's bag (default: only failed points')")
    parser.add_argument('--overwrite', action='store_true',
                        help='discard a previous sweep in --out instead of resuming it')
    parser.add_argument('--push-map', action='store_true',
                        help='require the spec to be a push map (a push_map section)')
    parser.add_argument('--no-plot', action='store_true', help='skip push_map.png')


def _print(line: str) -> None:
    try:
        print(line, flush=True)
    except (OSError, ValueError):  # a closed terminal: the sweep goes on without its lines
        pass


def run(args) -> int:
    """Run the sweep; exit 0 when every point ran (falls included), 1 if any errored."""
    from ismpc_ros.sweeps.executors import make_executor
    from ismpc_ros.sweeps.push_map import run_push_map
    from ismpc_ros.sweeps.run import run_sweep
    from ismpc_ros.sweeps.spec import SweepError, load_spec

    spec = load_spec(args.spec)  # a malformed spec fails before anything runs
    if args.push_map and spec.push_map is None:
        raise SweepError(f'{args.spec}: --push-map needs a push_map section')
    if args.limit is not None and spec.push_map is not None:
        raise SweepError('--limit is for grid and random sweeps, not push maps')
    executor = make_executor(args.executor, workers=args.workers, address=args.address)
    try:
        if spec.push_map is not None:
            limits = run_push_map(spec, args.out, executor=executor, keep_bags=args.keep_bags,
                                  overwrite=args.overwrite, progress=_print,
                                  plot=not args.no_plot)
            for lim in limits:
                c = lim.cell
                bound = '>=' if lim.censored else ''
                _print(f'  {c.variant + " " if c.variant else ""}direction {c.direction:5.1f} '
                       f'deg, phase {c.phase:.3f}: {bound}{lim.force:.1f} N '
                       f'({bound}{lim.impulse:.2f} N s), {lim.walks} walks')
            if not args.no_plot:
                _print(f'{args.out / "push_map.png"}, {args.out / "push_map.csv"}')
            rows = list(_rows(args.out))
        else:
            rows = run_sweep(spec, args.out, executor=executor, limit=args.limit,
                             keep_bags=args.keep_bags, overwrite=args.overwrite,
                             progress=_print)
    except KeyboardInterrupt as exc:
        from ismpc_ros.runtime.interrupt import exit_code
        from ismpc_ros.sweeps.run import SweepInterrupted
        why = f' ({exc})' if isinstance(exc, SweepInterrupted) else ''
        executor.close()  # no new walk; the running ones close their bags (SIGTERM) and stop
        _print(f'\nismpc sweep: interrupted{why}; finished points are in '
               f'{args.out}/results.csv: run the same command again to resume')
        return exit_code(exc)  # 130 (SIGINT), 143 (SIGTERM), 129 (SIGHUP)
    finally:
        executor.close()
    counts = {s: sum(r['status'] == s for r in rows) for s in ('ok', 'fell', 'error', 'timeout')}
    _print(f'{args.out}/results.csv: {len(rows)} points: ' +
           ', '.join(f'{v} {k}' for k, v in counts.items()))
    return 1 if counts['error'] or counts['timeout'] else 0


def _rows(out: Path):
    import csv
    with open(out / 'results.csv', newline='', encoding='utf-8') as f:
        yield from csv.DictReader(f)
