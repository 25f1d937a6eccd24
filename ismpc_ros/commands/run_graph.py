"""`ismpc run-graph FILE`: start a node set from a launch-like description in the runtime."""

import logging
from pathlib import Path

from ismpc_ros.commands import MAX_DURATION, output_directory, positive_float, seed

NAME = 'run-graph'
HELP = 'run a node set described in a graph YAML (launch/*.graph.yaml) in the standalone runtime'


def add_arguments(parser) -> None:
    """Arguments of `ismpc run-graph`."""
    parser.add_argument('graph', type=Path, help='graph file (see ismpc_ros.suite.graph)')
    parser.add_argument('--duration', type=positive_float(' [s]', MAX_DURATION), default=None,
                        help="simulated seconds to run (default: the file's duration)")
    parser.add_argument('--record', type=output_directory, default=None,
                        help='record every topic but /clock to this new bag directory')
    parser.add_argument('--seed', type=seed, default=0, help='runtime seed')
    parser.add_argument('--quiet', action='store_true', help='only warnings and errors')


def run(args) -> int:
    """Build the graph, run it, print the topics and their message counts."""
    from ismpc_core.errors import IsmpcError
    from ismpc_ros.runs.limits import check_memory
    from ismpc_ros.runtime import Runtime
    from ismpc_ros.suite.graph import build_graph, load_graph

    logging.basicConfig(level=logging.WARNING if args.quiet else logging.INFO,
                        format='%(message)s')
    spec = load_graph(args.graph)
    duration = spec.duration if args.duration is None else args.duration
    if not duration > 0:
        raise IsmpcError(f'{args.graph}: duration must be positive, got {duration}')
    # the robot's nodes (PyBullet, the whole-body SVD) under a memory limit they cannot meet
    # spin in OpenBLAS's allocator where no signal reaches them: refused first, as a walk
    robot = any(n.executable in ('nao_sim_bridge', 'whole_body') for n in spec.nodes)
    check_memory('pybullet' if robot else 'lip',
                 f"the graph's nodes ({'the robot' if robot else 'no robot'})")
    with Runtime(seed=args.seed, record=args.record) as runtime:
        nodes = {}
        try:
            nodes = build_graph(runtime, spec)
            runtime.run(until=duration)
        finally:
            for logic in nodes.values():
                if hasattr(logic, 'close'):
                    logic.close()  # the bridge's physics process
        counts = runtime.topic_message_counts()
        for name, types in runtime.topic_names_and_types():
            print(f'{name:40s} {types[0]:40s} {counts[name]:8d} msgs')
    if args.record is not None:
        print(f'recorded {args.record}')
    return 0
