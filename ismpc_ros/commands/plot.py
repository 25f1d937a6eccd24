"""`ismpc plot DIR`: top-view and time-series PNGs of a suite bag (and, when it was pushed,
the plan before and after each push: push_response.png)."""

from pathlib import Path

from ismpc_ros.commands import output_directory

NAME = 'plot'
HELP = 'plot a bag the suite recorded (top view, time series) as PNG files'


def add_arguments(parser) -> None:
    """Arguments of `ismpc plot`."""
    parser.add_argument('bag', type=Path, help='bag directory, or a run directory with bag/')
    parser.add_argument('--out', type=output_directory, default=None,
                        help='where to write the PNGs (default: the run directory)')
    parser.add_argument('--overwrite', action='store_true',
                        help='replace the PNGs a previous run wrote there (a walk, a plot)')


def run(args) -> int:
    """Write the plots and print their paths.

    The output directory is locked and its manifest says what was written
    (`runs.directory`, shared: a walk's bag and summary.json beside the PNGs stay as they
    are); PNGs a previous run wrote there are replaced only with --overwrite, a file of that
    name no run wrote never.
    """
    from ismpc_ros.bags.reading import read_run
    from ismpc_ros.plots.push import plot_push_response
    from ismpc_ros.plots.walk import run_trace, write_plots
    from ismpc_ros.runs.directory import run_directory
    from ismpc_ros.runs.standalone import PUSH_PLOT, plot_outputs

    run_data = read_run(args.bag)
    if run_data.recovered:
        print(f'{args.bag}: {run_data.recovered}')
    for note in run_data.notes:
        print(f'{args.bag}: {note}')
    trace = run_trace(run_data)  # a bag with nothing to plot is refused before the directory
    out = args.out
    if out is None:
        out = args.bag if (args.bag / 'bag').is_dir() else args.bag.parent
    outputs = plot_outputs(run_data)
    with run_directory(out, outputs, overwrite=args.overwrite, command='ismpc plot',
                       shared=True) as run_dir:
        for output in outputs:
            run_dir.will_write(output)
        paths = write_plots(trace, run_dir.path)
        if run_data.pushes:  # the plan before and after each push (the paper's Fig. 7)
            pushed = plot_push_response(run_data, args.bag, run_dir.path / PUSH_PLOT.name)
            paths += [pushed] if pushed is not None else []
    for path in paths:
        print(path)
    return 0
