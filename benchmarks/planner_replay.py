"""The gait planner of a robot walk, replayed alone: its time per tick and a hash of its outputs.

In the closed loop the planner's tick costs about twice what `ismpc bench` measures for a steady
LIP walk: the heading and velocity feedback change its reference every tick (so the footstep
chain and the ZMP regions are rebuilt every tick), the delay compensation propagates each late
state, and the other nodes evict its data from the caches between ticks. This benchmark
records every call the planner gets in a robot walk (its construction, `reset`, and each
`step` with its observation and time) and replays them in a fresh planner, without the
physics or the other nodes:

    python benchmarks/planner_replay.py record [--scenario config/scenarios/straight.yaml]
        [--out planner_calls.pkl]
    python benchmarks/planner_replay.py replay [planner_calls.pkl] [--rounds 3] [--pieces]

`replay` prints the step's process CPU time (mean, p50, p99 over the ticks, best round) and a
hash of every output (references, predictions, footsteps, status, iterations, cost, message;
not the timings): a change that leaves the planner bit-identical prints the same hash, so a
recording made with one tree checks another (the planner's inputs do not depend on its own
speed). `--pieces` adds the CPU time per tick of the tick's parts (inclusive: `gait.schedule`
contains `gait.chain`, `_context` contains `_regions`, `solve` contains `build` and OSQP).
The planner's outputs only feed the replay's hash here: the recorded observations are those
of the original walk, so a planner that plans differently is replayed open loop.
"""

import argparse
import collections
import functools
import hashlib
from pathlib import Path
import pickle
import statistics
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this tree, not an installed copy

REPO = Path(__file__).resolve().parents[1]
OUTPUT_FIELDS = ('time', 'com_position', 'com_velocity', 'com_acceleration', 'zmp', 'phase',
                 'prediction_times', 'com_prediction', 'zmp_prediction', 'status', 'iterations',
                 'cost', 'stability_residual', 'message')
# the planner's own methods, and those of its parts (planner.feedback, planner.gait, ...)
PIECES = ('feedback.state', 'heading_feedback.correct', 'gait.schedule', 'gait.chain',
          '_context', '_regions', '_output', 'gait.footsteps')


def record(scenario_file: str, out: str) -> int:
    """Walk the scenario on the PyBullet robot, keeping every call made to its planner."""
    from ismpc_core import planner as planner_module  # noqa: PLC0415
    from ismpc_core.scenario import load_scenario  # noqa: PLC0415
    from ismpc_ros.runs import standalone  # noqa: PLC0415

    calls = []
    cls = planner_module.GaitPlanner
    originals = {name: getattr(cls, name) for name in ('__init__', 'reset', 'step')}

    def recorded(name):
        method = originals[name]

        @functools.wraps(method)
        def wrapper(self, *args, **kwargs):
            calls.append((name, args, kwargs))
            return method(self, *args, **kwargs)
        return wrapper

    for name in originals:
        setattr(cls, name, recorded(name))
    try:
        with tempfile.TemporaryDirectory() as run_dir:
            summary = standalone.run_walk(load_scenario(scenario_file), run_dir, plant='pybullet',
                                    plots=False)
    finally:
        for name, method in originals.items():
            setattr(cls, name, method)
    if sum(1 for c in calls if c[0] == '__init__') != 1:
        print(f'expected one planner, got {sum(1 for c in calls if c[0] == "__init__")}',
              file=sys.stderr)
        return 1
    with open(out, 'wb') as f:
        pickle.dump({'scenario': str(scenario_file), 'calls': calls}, f)
    steps = sum(1 for c in calls if c[0] == 'step')
    print(f'{scenario_file}: {steps} planner ticks recorded to {out} (fell: {summary["fell"]})')
    return 0


def _digest(h, out) -> None:
    for name in OUTPUT_FIELDS:
        value = getattr(out, name)
        h.update(value.encode() if isinstance(value, str) else np.asarray(value).tobytes())
    for step in out.footsteps:
        h.update(repr((int(step.side), step.position.tobytes(), step.yaw, step.touchdown,
                       step.liftoff)).encode())


def _replay_once(calls, pieces: dict | None):
    from ismpc_core.planner import GaitPlanner  # noqa: PLC0415

    h = hashlib.sha256()
    times = []
    planner = None
    for name, args, kwargs in calls:
        if name == '__init__':
            planner = GaitPlanner(*args, **kwargs)
            if pieces is not None:
                _time_pieces(planner, pieces)
        elif name == 'reset':
            planner.reset(*args, **kwargs)
        else:
            if len(args) == 2 and hasattr(args[0], 'reference'):
                # recorded by a tree whose step(observation, time) read the reference from
                # the observation: the same call in step(observation, reference, time)
                args = (args[0], args[0].reference, args[1])
            start = time.process_time()
            out = planner.step(*args, **kwargs)
            times.append(time.process_time() - start)
            _digest(h, out)
    return h.hexdigest()[:16], times


def _time_pieces(planner, pieces: dict) -> None:
    """Wrap the planner's pieces (on this instance) and its QP's solve with CPU timers."""
    def timed(key, method):
        @functools.wraps(method)
        def wrapper(*args, **kwargs):
            start = time.process_time()
            try:
                return method(*args, **kwargs)
            finally:
                pieces[key] += time.process_time() - start
        return wrapper

    for name in PIECES:
        *path, attribute = name.split('.')
        owner = functools.reduce(getattr, path, planner)
        setattr(owner, attribute, timed(name, getattr(owner, attribute)))
    for label, qp in (('solve', planner.qp), ('recovery solve', planner.recovery_qp)):
        qp.solve = timed(label, qp.solve)
        qp.build = timed(f'{label}: build', qp.build)
        qp.solver.solve = timed(f'{label}: OSQP', qp.solver.solve)


def replay(file: str, rounds: int, with_pieces: bool) -> int:
    with open(file, 'rb') as f:
        recording = pickle.load(f)
    calls = recording['calls']
    best = None
    for _ in range(rounds):
        pieces = collections.defaultdict(float) if with_pieces else None
        digest, times = _replay_once(calls, pieces)
        mean = sum(times) / len(times)
        if best is None or mean < best[1]:
            best = (digest, mean, times, pieces)
    digest, mean, times, pieces = best
    ordered = sorted(times)
    print(f'{recording["scenario"]}: {len(times)} ticks, outputs hash {digest}; planner step '
          f'CPU mean {1e6 * mean:.1f} us, p50 {1e6 * statistics.median(times):.1f}, p99 '
          f'{1e6 * ordered[int(0.99 * (len(ordered) - 1))]:.1f} (best of {rounds} rounds)')
    if pieces:
        for key, seconds in sorted(pieces.items(), key=lambda kv: -kv[1]):
            print(f'  {key:24s} {1e6 * seconds / len(times):7.1f} us per tick')
    return 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest='command', required=True)
    rec = commands.add_parser('record', help='walk a scenario and record its planner calls')
    rec.add_argument('--scenario', default=str(REPO / 'config/scenarios/straight.yaml'))
    rec.add_argument('--out', default='planner_calls.pkl')
    rep = commands.add_parser('replay', help='replay recorded calls in this tree')
    rep.add_argument('file', nargs='?', default='planner_calls.pkl')
    rep.add_argument('--rounds', type=int, default=3)
    rep.add_argument('--pieces', action='store_true', help="CPU time of the tick's parts")
    args = parser.parse_args()
    if args.command == 'record':
        return record(args.scenario, args.out)
    return replay(args.file, max(1, args.rounds), args.pieces)


if __name__ == '__main__':
    raise SystemExit(main())
