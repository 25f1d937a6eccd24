"""`ismpc bench --parts`: where a planner tick's time goes, piece by piece (a benchmark).

The planner walks the bench's closed loop (0.1 m/s and 0.2 rad/s after half a second) to a
steady walking tick; then each piece of a tick is called again and again on that tick's data
and timed as the minimum over many short repeats (what the piece costs when nothing else
runs, so the figures hold on a busy machine too; a tick in the loop costs more, see the tick
table). The pieces are those of `GaitPlanner._step`: the reference check, the state (with the
feedback), the schedule, the QP data (`_context`, then the assembler's `build` with each
constraint's values), OSQP's vector and matrix updates (the matrix one refactors the KKT
system) and its solve, the residual and the output. The solve here starts from a warm start
shifted from the same QP's own solution, so it is not the loop's solve time.

Beside each minimum, `loop p50` is the same piece timed inside the closed loop (the median over
the bench's ticks, each piece's method wrapped with a clock on the planner: ~0.3 us of the
wrapper in each), with the tick itself and what of it the pieces do not cover (`rest`: the
QP assembler's checks, scaling, comparison and warm-start shift, `_commit`, `_slot_shift`,
the solution's gathers). In the loop each piece runs once per tick, after everything else
the tick did (the solve included), not many times in a row: that is why it costs more there.
"""

import collections
import time
import timeit

import numpy as np


def planner_reference(k: int):
    """The reference of `ismpc bench`'s planner loops at tick k: standing, then walking at
    0.1 m/s and turning at 0.2 rad/s from tick 51 (the bench, its parts, tick_floor)."""
    from ismpc_core.types import VelocityReference  # noqa: PLC0415

    return VelocityReference(0.1, 0.0, 0.2) if k > 50 else VelocityReference()


def _time(fn, calls: int = 10, repeats: int = 200) -> float:
    """Minimum over `repeats` of the mean time of `calls` calls [s]."""
    return min(timeit.repeat(fn, number=calls, repeat=repeats)) / calls


def planner_parts(horizon_steps: int, ticks: int = 215) -> list[tuple[str, float]]:
    """(piece, time [s]) of a steady walking tick of the planner at this horizon."""
    from ismpc_core.planner import GaitPlanner  # noqa: PLC0415
    from ismpc_core.solvers import SolverResult, SolveStatus  # noqa: PLC0415
    from ismpc_core.types import PlannerObservation, VelocityReference  # noqa: PLC0415
    from ismpc_ros.commands.bench import planner_config  # noqa: PLC0415

    planner = GaitPlanner(planner_config(horizon_steps))
    planner.reset(0.0, np.zeros(2))
    captured = {}
    solve = planner.qp.solve

    def capture(ctx, shift=None):
        captured['ctx'] = ctx
        return solve(ctx, shift)

    planner.qp.solve = capture
    com, vel = np.zeros(2), np.zeros(2)
    ref = VelocityReference()
    for k in range(ticks):
        ref = planner_reference(k)
        out = planner.step(PlannerObservation(com, vel), ref, k * 0.01)
        com, vel = out.com_position[:2], out.com_velocity[:2]
    planner.qp.solve = solve
    ctx = captured['ctx']
    k, t = ticks, ticks * 0.01
    obs = PlannerObservation(com, vel)
    state, _ = planner.feedback.state(obs, t)
    planned = planner._plan.supports
    supports, future, candidates = planner.gait.schedule(k, ref, planned, 0)
    qp = planner.qp
    parts = [('reference check', lambda: planner._validate_reference(ref)),
             ('state (feedback.state)', lambda: planner.feedback.state(obs, t)),
             ('schedule (gait.schedule)', lambda: planner.gait.schedule(k, ref, planned, 0)),
             ('QP data (contexts.build)', lambda: planner.contexts.build(
                 k, state, ref, supports, future, candidates)),
             ('QP values and bounds (build)', lambda: qp.build(ctx))]
    for con in qp.constraints:
        if not con.constant_values:
            parts.append((f'  {con.name} values', lambda con=con: con.values(ctx)))
    Px, q, Ax, lower, upper = qp.build(ctx)
    solver = qp.solver
    sq, sAx = q * qp.scale, Ax * qp._a_scale
    parts += [('OSQP update of q, l, u', lambda: solver.update(sq, lower, upper)),
              ('OSQP update of q, l, u and A (refactors)',
               lambda: solver.update(sq, lower, upper, Ax=sAx)),
              ('OSQP solve (wrapper, shifted own warm start)', solver.solve)]
    x = qp.solve(ctx).x
    L = planner.layout
    controls = np.stack([x[L['ux']], x[L['uy']]], axis=1)
    zmp = np.stack([x[L['zx']], x[L['zy']]], axis=1)
    result = SolverResult(x, SolveStatus.SOLVED, 1, 0.0, 0.0)
    parts += [('stability residual', lambda: planner.stability.residual(ctx, x,
                                                                        planner.layout)),
              ('output (_output)', lambda: planner._output(k, t, state, controls, zmp, future,
                                                           out.status, result, 0.0, [], ref,
                                                           0.0)),
              ('  footsteps (gait.footsteps)', lambda: planner.gait.footsteps(k, future))]
    return [(name, _time(fn)) for name, fn in parts]


# the pieces timed in the loop: (row of planner_parts, object path, method); top-level ones
# (called by the tick itself, not inside another piece) are summed for `rest`
_LOOP_PIECES = [('reference check', '', '_validate_reference', True),
                ('state (feedback.state)', 'feedback', 'state', True),
                ('schedule (gait.schedule)', 'gait', 'schedule', True),
                ('QP data (contexts.build)', 'contexts', 'build', True),
                ('QP values and bounds (build)', 'qp', 'build', True),
                ('OSQP update of q, l, u and A (refactors)', 'qp.solver', 'update', True),
                ('OSQP solve (wrapper, shifted own warm start)', 'qp.solver', 'solve', True),
                ('stability residual', 'stability', 'residual', True),
                ('output (_output)', '', '_output', True),
                ('  footsteps (gait.footsteps)', 'gait', 'footsteps', False)]


def loop_parts(horizon_steps: int, ticks: int = 600, warmup: int = 100) -> dict[str, float]:
    """Median time per tick [s] of each piece inside the bench's closed loop, the tick's, and
    the rest of the tick (what the top-level pieces do not cover)."""
    from ismpc_core.planner import GaitPlanner  # noqa: PLC0415
    from ismpc_core.types import PlannerObservation  # noqa: PLC0415
    from ismpc_ros.commands.bench import planner_config  # noqa: PLC0415

    planner = GaitPlanner(planner_config(horizon_steps))
    planner.reset(0.0, np.zeros(2))
    spent = collections.defaultdict(float)
    clock = time.perf_counter

    def timed(name, method):
        def wrapper(*args, **kwargs):
            start = clock()
            try:
                return method(*args, **kwargs)
            finally:
                spent[name] += clock() - start
        return wrapper

    for name, path, attribute, _ in _LOOP_PIECES:
        owner = planner
        for part in filter(None, path.split('.')):
            owner = getattr(owner, part)
        setattr(owner, attribute, timed(name, getattr(owner, attribute)))
    samples = collections.defaultdict(list)
    com, vel = np.zeros(2), np.zeros(2)
    for k in range(ticks + warmup):
        ref = planner_reference(k)
        spent.clear()
        start = clock()
        out = planner.step(PlannerObservation(com, vel), ref, k * 0.01)
        elapsed = clock() - start
        com, vel = out.com_position[:2], out.com_velocity[:2]
        if k >= warmup:
            samples['tick'].append(elapsed)
            samples['rest of the tick'].append(
                elapsed - sum(spent[name] for name, _, _, top in _LOOP_PIECES if top))
            for name, _, _, _ in _LOOP_PIECES:
                samples[name].append(spent[name])
    return {name: float(np.median(values)) for name, values in samples.items()}


def print_parts(horizons) -> list[dict]:
    rows = []
    print('\nplanner tick by piece (us; a steady walking tick): min over repeats, and the '
          'median in the closed loop')
    table = {N: dict(planner_parts(N)) for N in horizons}
    loop = {N: loop_parts(N) for N in horizons}
    names = list(next(iter(table.values())))
    names += [n for n in ('rest of the tick', 'tick') if n not in names]
    print(f'{"piece":46s} ' + ' '.join(f'{"N=" + str(N):>8s}' for N in horizons) + '  ' +
          ' '.join(f'{"loop " + str(N):>8s}' for N in horizons))
    for name in names:
        mins = ' '.join(f'{table[N][name] * 1e6:8.1f}' if name in table[N] else f'{"":8s}'
                        for N in horizons)
        medians = ' '.join(f'{loop[N][name] * 1e6:8.1f}' if name in loop[N] else f'{"":8s}'
                           for N in horizons)
        print(f'{name:46s} {mins}  {medians}')
        row = {'piece': name, **{str(N): table[N][name] for N in horizons if name in table[N]}}
        row.update({f'loop_p50_{N}': loop[N][name] for N in horizons if name in loop[N]})
        rows.append(row)
    return rows
