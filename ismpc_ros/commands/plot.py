"""`ismpc plot DIR`: top-view and time-series PNGs of a suite bag."""

from pathlib import Path

from ismpc_ros.commands import output_directory

NAME = 'plot'
HELP = 'plot a bag the suite recorded (top view, time series) as PNG files'


def add_arguments(parser) -> None:
    """Arguments of `ismpc plot`."""
    parser.add_argument('bag', type=Path, help='bag directory, or a run directory with bag/')
    parser.add_argument('--out', type=output_directory, default=None,
                        help='where to write the PNGs (default: the run directory)')


def run(args) -> int:
    """Write the plots and print their paths."""
    from ismpc_ros.bags.reading import read_run
    from ismpc_ros.plots.walk import plot_run

    run_data = read_run(args.bag)
    if run_data.recovered:
        print(f'{args.bag}: {run_data.recovered}')
    for note in run_data.notes:
        print(f'{args.bag}: {note}')
    out = args.out
    if out is None:
        out = args.bag if (args.bag / 'bag').is_dir() else args.bag.parent
    for path in plot_run(run_data, out):
        print(path)
    return 0
