"""Staggered footsteps in a turning walk: which settings show them, and the QP's cost there.

With any non-zero yaw-rate reference the gait planner's steps alternate long and short
(docs/limitations.md). This script prints the facts that narrow it down, on the
LIP (the planner's own output fed back, as `ismpc bench` does; 0.08 m/s forward, 10 s):

1. the last six landed steps, each in the previous foot's frame (side, along, across [mm]),
   for a set of cases: straight, turning at +-0.002 and 0.02 rad/s, a straight walk along a
   rotated heading (the whole problem rotated: no turn between consecutive feet), other
   lateral_distance_min, the optional footstep_weight and zmp_centre_weight, and
   kinematic_frame midline;
2. for the straight and the turning walk at a few ticks, the exact QP's (Clarabel at 1e-10)
   optimal cost when the first footstep slot's x is held at its optimum plus -3 .. +3 mm, less
   the optimum: a flat row (|increase| about 1e-11) says the step length is not unique there;
3. at one tick of each (and of the turn at lateral_distance_min 0.07), the active
   inequality rows of the QP solved by OSQP at 1e-10 with polishing, and their multipliers:
   the ZMP rows across and along each box (samples counted from k+1), and the footstep
   kinematics. Walking straight nothing bounds the ZMP along the walk; turning, rows along
   the walk are active, one with the lateral kinematic bound's multiplier times
   sin(wz T_step);
4. turning, how the plan of a step (its length in the frame of the foot before it) moves
   from the tick that foot is frozen to the tick before the step itself is frozen
   (freeze_time before its touchdown), for two consecutive steps, at lateral_distance_min
   0.095 (staggers) and 0.07 (does not).

Each case also prints the chain's candidates for the same steps (the geometry of the
reference: on a turn the outer foot's step is longer by about the foot distance times
sin(wz T_step)).

`--robot [SCENARIO ...]` walks the simulated NAO (the standalone runtime, as `ismpc walk`)
through scenarios with `kinematic_frame` previous and midline, and prints per run whether it
fell, the CoP in support, the torso's xy path length with its sway (summary.json's
`distance`) and its displacement, the last six landed steps' lengths in the
previous foot's frame and their alternation (the mean |length_i - length_(i-1)| / 2 after
the first four steps). The slow turn (0.08 m/s, 0.002 rad/s, 12 s) is built in as `slow_turn`;
the default list is it and config/scenarios/*.yaml.

    python benchmarks/footstep_stagger.py [--ticks 1000] [--robot [SCENARIO ...]]

Clarabel is optional (pip install -e '.[solvers]'); without it part 2 is skipped.
"""

import argparse
from pathlib import Path
import sys

import numpy as np
import scipy.sparse as sp

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from ismpc_core.gait import rotation  # noqa: E402
from ismpc_core.planner import GaitPlanner, GaitPlannerConfig  # noqa: E402
from ismpc_core.types import PlannerObservation, VelocityReference  # noqa: E402

CASES = (
    ('straight', 0.0, 0.0, {}),
    ('turning left at 0.002 rad/s', 0.002, 0.0, {}),
    ('turning right at 0.002 rad/s', -0.002, 0.0, {}),
    ('turning left at 0.02 rad/s', 0.02, 0.0, {}),
    ('straight, heading 0.3 rad', 0.0, 0.3, {}),
    ('straight, heading 1.0 rad', 0.0, 1.0, {}),
    ('0.002 rad/s, lateral_distance_min 0.07', 0.002, 0.0, {'lateral_distance_min': 0.07}),
    ('0.002 rad/s, lateral_distance_min 0.05', 0.002, 0.0, {'lateral_distance_min': 0.05}),
    ('0.002 rad/s, footstep_weight 10', 0.002, 0.0, {'footstep_weight': 10.0}),
    ('0.002 rad/s, footstep_weight 100', 0.002, 0.0, {'footstep_weight': 100.0}),
    ('0.002 rad/s, zmp_centre_weight 10', 0.002, 0.0, {'zmp_centre_weight': 10.0}),
    ('0.002 rad/s, zmp_centre_weight 100', 0.002, 0.0, {'zmp_centre_weight': 100.0}),
    ('0.002 rad/s, kinematic_frame midline', 0.002, 0.0, {'kinematic_frame': 'midline'}),
    ('0.05 rad/s', 0.05, 0.0, {}),
    ('0.05 rad/s, kinematic_frame midline', 0.05, 0.0, {'kinematic_frame': 'midline'}),
    ('0.2 rad/s', 0.2, 0.0, {}),
    ('0.2 rad/s, kinematic_frame midline', 0.2, 0.0, {'kinematic_frame': 'midline'}),
)


def _walking(wz, overrides, yaw=0.0):
    """The planner on the LIP at 0.08 m/s and yaw rate wz from heading `yaw` (its own output
    fed back), yielded after each tick: (tick, planner), without end."""
    planner = GaitPlanner(GaitPlannerConfig(**overrides))
    planner.reset(0.0, np.zeros(2), yaw=yaw)
    com, vel = np.zeros(2), np.zeros(2)
    k = 0
    while True:
        out = planner.step(PlannerObservation(com, vel), VelocityReference(0.08, 0.0, wz),
                           k * 0.01)
        com, vel = out.com_position[:2], out.com_velocity[:2]
        yield k, planner
        k += 1


def _in_frame(origin, yaw: float, point) -> tuple[float, float]:
    """(along, across) of `point` relative to `origin`, in the frame of heading `yaw` [m]."""
    along, across = rotation(yaw).T @ (np.asarray(point, dtype=float) -
                                       np.asarray(origin, dtype=float))
    return float(along), float(across)


def walk(wz, yaw, ticks, overrides):
    """The planner after `ticks` ticks of 0.08 m/s and yaw rate wz from heading `yaw`, and its
    landed steps [(side, along, across)] in the previous foot's frame [m]."""
    landed = {}
    for k, planner in _walking(wz, overrides, yaw):
        for s in planner.gait.committed:
            landed[s.touchdown] = (np.array(s.position, dtype=float), s.yaw, s.side)
        if k >= ticks - 1:
            break
    feet = [landed[t] for t in sorted(landed)]
    steps = [(side.name[0], *_in_frame(p0, yaw0, p1))
             for (p0, yaw0, _), (p1, _, side) in zip(feet, feet[1:])]
    return planner, steps


def candidates(planner):
    """(side, along) of the planner's candidate chain, each in the previous one's frame [m]."""
    last = planner.gait.committed[-1]
    previous, previous_yaw = np.array(last.position, dtype=float), last.yaw
    result = []
    for _, side, _, yaw, cand in planner.gait.last_chain or ():
        result.append((side.name[0], _in_frame(previous, previous_yaw, cand)[0]))
        previous, previous_yaw = cand, yaw
    return result


def slow_turn():
    """The built-in robot scenario: 0.08 m/s and 0.002 rad/s from 0.5 s, 12 s."""
    from ismpc_core.scenario import Command, Scenario  # noqa: PLC0415

    return Scenario(duration=12.0, commands=(
        Command(0.0, VelocityReference()), Command(0.5, VelocityReference(0.08, 0.0, 0.002))),
        description='slow turn (vx 0.08 m/s, wz 0.002 rad/s)', name='slow_turn')


def robot_runs(names) -> list[dict]:
    """The robot walks of --robot: per scenario and kinematic_frame, the run's figures."""
    import dataclasses  # noqa: PLC0415
    import tempfile  # noqa: PLC0415

    from ismpc_core.scenario import load_scenario  # noqa: PLC0415
    from ismpc_ros.bags.reading import landed_footsteps, read_run  # noqa: PLC0415
    from ismpc_ros.runs import standalone as robot_walk  # noqa: PLC0415

    rows = []
    for name in names:
        scenario = slow_turn() if name == 'slow_turn' else load_scenario(name)
        for frame in ('previous', 'midline'):
            run_scenario = dataclasses.replace(
                scenario, planner={**scenario.planner, 'kinematic_frame': frame})
            with tempfile.TemporaryDirectory() as out:
                summary = robot_walk.run_walk(run_scenario, out, plant='pybullet', plots=False)
                feet = landed_footsteps(read_run(out))
            lengths = [_in_frame(a[1:3], a[3], b[1:3])[0] for a, b in zip(feet, feet[1:])][4:]
            sides = ''.join('LR'[f[0]] for f in feet[5:])
            rows.append({'scenario': Path(name).stem, 'frame': frame, 'fell': summary['fell'],
                         'cop_in_support': summary['cop_in_support'],
                         'distance': summary['distance'],
                         'displacement': summary['displacement'], 'sides': sides[-6:],
                         'lengths': lengths[-6:],
                         'alternation': float(np.mean(np.abs(np.diff(lengths))) / 2.0)
                         if len(lengths) > 2 else float('nan')})
    return rows


def cost_profile(planner, offsets):
    """Optimal cost of the planner's last QP with slot 0's x held at the optimum + offset,
    less the free optimum, per offset (None: infeasible); and the free optimum's slot 0."""
    from ismpc_core.solvers import ClarabelSolver  # noqa: PLC0415 (optional)

    P, q, A, lo, up = planner.qp.matrices()
    column = planner.layout.index('fx')[0]

    def solve(A_, lo_, up_):
        solver = ClarabelSolver(1e-10)
        solver.setup(P, q, A_, lo_, up_)
        return solver.solve()

    free = solve(A, lo, up)
    row = sp.csc_matrix((np.ones(1), ([0], [column])), shape=(1, A.shape[1]))
    A_held = sp.vstack([A, row]).tocsc()
    increases = []
    for d in offsets:
        value = free.x[column] + d
        held = solve(A_held, np.append(lo, value), np.append(up, value))
        increases.append(None if held.x is None else held.objective - free.objective)
    fy = planner.layout.index('fy')[0]
    return increases, (free.x[column], free.x[fy])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--ticks', type=int, default=1000)
    parser.add_argument('--robot', nargs='*', metavar='SCENARIO',
                        help='robot walks with both kinematic frames (default: slow_turn and '
                             'config/scenarios/*.yaml)')
    args = parser.parse_args(argv)
    if args.robot is not None:
        names = args.robot or ['slow_turn'] + sorted(
            str(p) for p in (Path(__file__).resolve().parents[1] / 'config' /
                             'scenarios').glob('*.yaml'))
        print('robot walks: scenario, kinematic_frame, fell, CoP in support, path and '
              'displacement [m], alternation [mm], the last six steps [mm]')
        for r in robot_runs(names):
            text = ' '.join(f'{s}{a * 1e3:.1f}' for s, a in zip(r['sides'], r['lengths']))
            print(f'  {r["scenario"]:20s} {r["frame"]:9s} {str(r["fell"]):5s} '
                  f'{r["cop_in_support"]:6.3f} {r["distance"]:6.3f} {r["displacement"]:6.3f} '
                  f'{r["alternation"] * 1e3:6.2f}  {text}')
        return 0
    print("last six landed steps: side along/across [mm] in the previous foot's frame")
    for name, wz, yaw, overrides in CASES:
        planner, steps = walk(wz, yaw, args.ticks, overrides)
        text = ' '.join(f'{s}{a * 1e3:5.1f}/{c * 1e3:6.1f}' for s, a, c in steps[-6:])
        cands = ' '.join(f'{s}{a * 1e3:5.1f}' for s, a in candidates(planner)[:2])
        print(f'  {name:42s} {text}  (candidates {cands})')
    try:
        import clarabel  # noqa: F401, PLC0415
    except ImportError:
        print('clarabel not installed: no cost profile')
        return 0
    offsets = (-3e-3, -1.5e-3, 1.5e-3, 3e-3)
    print("\nthe exact QP (Clarabel 1e-10): cost increase with slot 0's x held at the optimum "
          '+ (-3, -1.5, +1.5, +3) mm')
    for wz in (0.0, 0.002):
        for ticks in (600, 610, 620):
            planner, _ = walk(wz, 0.0, ticks, {})
            increases, (fx, fy) = cost_profile(planner, offsets)
            text = ' '.join(f'{v:9.1e}' if v is not None else f'{"infeas.":>9s}'
                            for v in increases)
            print(f'  wz {wz:5.3f} tick {ticks}: slot 0 at ({fx * 1e3:6.2f}, {fy * 1e3:6.2f}) '
                  f'mm, increases {text}')
    print('\nactive rows of the QP (OSQP 1e-10, polished): (constraint, sample or row, side, '
          'multiplier)')
    for wz, lateral in ((0.0, 0.095), (0.002, 0.095), (0.002, 0.07)):
        planner, _ = walk(wz, 0.0, 610, {'lateral_distance_min': lateral})
        groups = []  # runs of consecutive rows of one kind and side: [name, first, last, side, ys]
        for name, index, side, y in active_rows(planner):
            if groups and groups[-1][0] == name and groups[-1][3] == side and \
                    groups[-1][2] == index - 1:
                groups[-1][2] = index
                groups[-1][4].append(y)
            else:
                groups.append([name, index, index, side, [y]])
        text = '; '.join(
            f'{n} {a} {side} {ys[0]:.3g}' if a == b else
            f'{n} {a}-{b} {side} {min(ys, key=abs):.3g} .. {max(ys, key=abs):.3g}'
            for n, a, b, side, ys in sorted(groups, key=lambda g: (g[0], g[1])))
        print(f'  wz {wz:5.3f} lateral_distance_min {lateral} tick 610: {text}')
    print("\nturning at 0.002 rad/s: a step's planned length [mm], from its predecessor's "
          'freeze to its own')
    for lateral in (0.095, 0.07):
        text = '; '.join(f'{side} {first * 1e3:.1f} -> {last * 1e3:.1f}'
                         for side, first, last in plan_drift(0.002, lateral, 640, 2))
        print(f'  lateral_distance_min {lateral}: {text}')
    return 0


def plan_drift(wz, lateral, start, steps):
    """(side, first, last) planned length of `steps` consecutive steps after tick `start`:
    a step's length in the frame of the committed foot before it, at the first tick after
    that foot was committed (frozen) and at the last tick before the step itself is [m]."""
    spans = {}   # touchdown of the last committed foot -> (side of the next, first, last)
    for k, planner in _walking(wz, {'lateral_distance_min': lateral}):
        if len(spans) >= steps + 2:   # the first span starts mid-way, the last is unfinished
            break
        if k >= start and planner._plan is not None:
            last = planner.gait.committed[-1]
            planned = [s for s in planner._plan.supports if not s.committed]
            if planned:
                along = _in_frame(last.position, last.yaw, planned[0].position)[0]
                side, first, _ = spans.get(last.touchdown, (planned[0].side.name[0], along,
                                                            along))
                spans[last.touchdown] = (side, first, along)
    return [spans[t] for t in sorted(spans)][1:steps + 1]


def active_rows(planner, threshold=1e-6):
    """(constraint, index, side, multiplier) of the inequality rows active at the optimum of
    the planner's last QP; ZMP rows as 'zmp across'/'zmp along' with their sample (0 = k+1)."""
    import osqp  # noqa: PLC0415

    P, q, A, lo, up = planner.qp.matrices()
    solver = osqp.OSQP()
    solver.setup(P=sp.triu(P).tocsc(), q=q, A=A, l=lo, u=up, eps_abs=1e-10, eps_rel=1e-10,
                 max_iter=200000, polishing=True, scaling=10, verbose=False)
    result = solver.solve()
    Ax = A @ result.x
    rows = []
    for name, block in planner.qp.rows.items():
        for i in range(block.start, block.stop):
            if lo[i] == up[i] or abs(result.y[i]) <= threshold:
                continue
            local = i - block.start
            side = 'lower' if abs(Ax[i] - lo[i]) < abs(Ax[i] - up[i]) else 'upper'
            if name == 'zmp_region':
                label, index = ('zmp along' if local % 2 == 0 else 'zmp across'), local // 2
            else:
                label, index = name, local
            rows.append((label, index, side, float(result.y[i])))
    return rows


if __name__ == '__main__':
    sys.exit(main())
