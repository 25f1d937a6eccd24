"""`ismpc bag-info DIR`: topics, types, counts and rates of a suite bag, and planner statistics."""

from pathlib import Path

NAME = 'bag-info'
HELP = 'summarise a bag the suite recorded (standalone runtime or ros2 bag record)'


def add_arguments(parser) -> None:
    """Arguments of `ismpc bag-info`."""
    parser.add_argument('bag', type=Path, help='bag directory, or a run directory with bag/ '
                        '(a bag cut short, without metadata.yaml or MCAP footer, is recovered '
                        'by streaming what was written)')


def run(args) -> int:
    """Print one line per topic, then the walk/mpc_status statistics when present."""
    import numpy as np

    from ismpc_ros.bags.reading import HOLDS, read_run

    run_data = read_run(args.bag)
    if run_data.recovered:
        print(f'{args.bag}: {run_data.recovered}')
    for note in run_data.notes:
        print(f'{args.bag}: {note}')
    # columns as wide as the longest name (namespaced topics, long type names)
    topic_width = max([len('topic')] + [len(t.name) for t in run_data.topics])
    type_width = max([len('type')] + [len(t.msgtype) for t in run_data.topics])
    print(f'{"topic":{topic_width}s}  {"type":{type_width}s} {"count":>7s} {"rate [Hz]":>10s} '
          f'{"first [s]":>10s} {"last [s]":>10s}')
    for t in run_data.topics:
        rate = f'{t.rate:10.2f}' if t.rate else f'{"-":>10s}'
        first = f'{t.first:10.3f}' if t.first is not None else f'{"-":>10s}'
        last = f'{t.last:10.3f}' if t.last is not None else f'{"-":>10s}'
        print(f'{t.name:{topic_width}s}  {t.msgtype:{type_width}s} {t.count:7d} {rate} {first} '
              f'{last}')
    if run_data.status is not None:
        status = run_data.status.values['status'].astype(int)
        ticks = run_data.status.values['tick_time'][~np.isin(status, HOLDS)]
        names = {0: 'OK', 1: 'INACCURATE', 2: 'FALLBACK', 3: 'STOPPED', 4: 'NO_STATE',
                 5: 'FALLEN', 6: 'STANDING_UP'}
        counts = ', '.join(f'{names.get(int(k), k)} {int(n)}'
                           for k, n in zip(*np.unique(status, return_counts=True)))
        print(f'mpc_status: {counts}')
        if ticks.size:
            print(f'tick time: p50 {np.percentile(ticks, 50) * 1e3:.2f} ms, '
                  f'p99 {np.percentile(ticks, 99) * 1e3:.2f} ms, '
                  f'max {np.max(ticks) * 1e3:.2f} ms')
    return 0
