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
"""

import timeit

import numpy as np


def _time(fn, calls: int = 10, repeats: int = 200) -> float:
    """Minimum over `repeats` of the mean time of `calls` calls [s]."""
    return min(timeit.repeat(fn, number=calls, repeat=repeats)) / calls


def planner_parts(horizon_steps: int, ticks: int = 215) -> list[tuple[str, float]]:
    """(piece, time [s]) of a steady walking tick of the planner at this horizon."""
    from ismpc_core.planner import GaitPlanner, GaitPlannerConfig  # noqa: PLC0415
    from ismpc_core.solvers import SolverResult, SolveStatus  # noqa: PLC0415
    from ismpc_core.types import PlannerObservation, VelocityReference  # noqa: PLC0415

    planner = GaitPlanner(GaitPlannerConfig(horizon_duration=horizon_steps * 0.01))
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
        ref = VelocityReference(0.1, 0.0, 0.2) if k > 50 else VelocityReference()
        out = planner.step(PlannerObservation(com, vel, ref), k * 0.01)
        com, vel = out.com_position[:2], out.com_velocity[:2]
    planner.qp.solve = solve
    ctx = captured['ctx']
    k, t = ticks, ticks * 0.01
    obs = PlannerObservation(com, vel, ref)
    state, _ = planner._state(obs, t)
    supports, future, candidates = planner._schedule(k, ref, 0)
    qp = planner.qp
    parts = [('reference check', lambda: planner._validate_reference(ref)),
             ('state (_state)', lambda: planner._state(obs, t)),
             ('schedule (_schedule)', lambda: planner._schedule(k, ref, 0)),
             ('QP data (_context)', lambda: planner._context(k, state, ref, supports, future,
                                                            candidates)),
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
              ('  footsteps (_footsteps)', lambda: planner._footsteps(k, future))]
    return [(name, _time(fn)) for name, fn in parts]


def print_parts(horizons) -> list[dict]:
    rows = []
    print('\nplanner tick by piece (min over repeats, us; a steady walking tick):')
    table = {N: dict(planner_parts(N)) for N in horizons}
    names = list(next(iter(table.values())))
    print(f'{"piece":46s} ' + ' '.join(f'{"N=" + str(N):>8s}' for N in horizons))
    for name in names:
        print(f'{name:46s} ' + ' '.join(f'{table[N][name] * 1e6:8.1f}' for N in horizons))
        rows.append({'piece': name, **{str(N): table[N][name] for N in horizons}})
    return rows
