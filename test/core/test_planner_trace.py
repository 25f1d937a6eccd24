"""The planners' outputs against a stored trace (issue 12: faster, but the same results).

The trace (`test/core/data/planner_trace.npz`) was written by this file's `main()` from the
code before the QP assembly was made faster. It holds, tick by tick, the closed loop of

* IS-MPC with assigned footsteps (Sect. IV: the evenly spaced footsteps of `lip-compare`,
  periodic and anticipative tails, horizons 0.6 and 0.9 s), 4 s each: CoM and ZMP after the
  tick, the first ZMP velocity, the solver status;
* the gait planner on the LIP (Sect. V: the `straight`, `direction_change`, `walk_and_stop`,
  `turn_in_place` scenarios; `lateral_push` with 15 N, which needs the recovery plans, and
  with 25 N, which ends in FALLBACK and STOPPED): CoM, ZMP, planner status per tick and the
  landed footsteps.

Positions are compared to 1e-4 m and statuses exactly. That holds changes that keep the
solver's path: a refactor that keeps the QP data bit-identical reproduces the trace exactly;
one that changes the sparsity pattern (OSQP then orders its factorisation differently) moves
the last digits. It is tighter than one solve's distance from the exact optimum (OSQP at the
schemes' eps_abs = eps_rel = 1e-4: 2.6-3.3e-4 m in the ZMP against Clarabel at 1e-9, `ismpc
bench --backends`), and a change of the solver's path fails it on the planner: its footsteps
are not unique at the optimum, and another warm start or rho schedule moves its CoM and
footsteps by 0.1-1.1 mm (`benchmarks/tick_floor.py --solver-paths`; IS-MPC's CoM by at most
5e-5 m). It catches a tolerance of 1e-3 instead of 1e-4, or a ZMP square 1 % smaller: both
move the straight walk by more than 1e-4 m.
After the 25 N push the LIP, no longer controlled, diverges exponentially and so does any such
difference: there positions are compared while the stored CoM is within 0.5 m of the ZMP.

    PYTHONPATH=. python test/core/test_planner_trace.py    # rewrite the trace (only on purpose)
"""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from ismpc_core.footsteps import evenly_spaced_plan
from ismpc_core.mpc import IsMpc, IsMpcConfig
from ismpc_core.scenario import load_scenario
from ismpc_core.sim.closed_loop import run_closed_loop
from ismpc_core.sim.lip_walk import run_lip_walk

REPO = Path(__file__).resolve().parents[2]
TRACE = Path(__file__).resolve().parent / 'data' / 'planner_trace.npz'
POSITION_TOLERANCE = 1e-4   # [m]
DIVERGED = 0.5              # [m] CoM-ZMP distance: the pendulum has fallen (as closed_loop's)

ASSIGNED_CASES = [('periodic', 0.6), ('periodic', 0.9), ('anticipative', 0.6)]
PLANNER_SCENARIOS = ['straight', 'direction_change', 'walk_and_stop', 'turn_in_place',
                     'lateral_push', 'lateral_push_fallback']
PUSH_FORCES = {'lateral_push': 15.0, 'lateral_push_fallback': 25.0}  # [N] for 0.1 s


def assigned_trace(tail: str, horizon: float) -> dict:
    """Closed loop of IS-MPC on the Sect. IV footsteps (lip-compare's plan)."""
    plan = evenly_spaced_plan(30, stride=0.1, width=0.1, start_time=0.3)
    mpc = IsMpc(IsMpcConfig(horizon_duration=horizon, tail=tail), plan)
    log = run_closed_loop(mpc, 4.0)
    return {'com': log.com, 'zmp': log.zmp, 'status': log.status}


def planner_trace(name: str) -> dict:
    """Closed loop of the gait planner on the LIP for a scenario of config/scenarios/."""
    force = PUSH_FORCES.get(name)
    file = 'lateral_push' if force is not None else name
    scenario = load_scenario(REPO / 'config' / 'scenarios' / f'{file}.yaml')
    if force is not None:
        # towards the swing foot, as the scenario's 10 N; 15 N needs the recovery plans
        scenario = replace(scenario, pushes=tuple(replace(p, force=(0.0, -force, 0.0))
                                                  for p in scenario.pushes))
    log = run_lip_walk(scenario, snapshot_every=0)
    landed = np.array([row[1:4] for row in log.landed]).reshape(-1, 3)
    return {'com': log.com, 'zmp': log.zmp, 'status': log.status, 'landed': landed}


def all_traces() -> dict:
    out = {}
    for tail, horizon in ASSIGNED_CASES:
        for key, value in assigned_trace(tail, horizon).items():
            out[f'ismpc/{tail}/{horizon}/{key}'] = value
    for name in PLANNER_SCENARIOS:
        for key, value in planner_trace(name).items():
            out[f'planner/{name}/{key}'] = value
    return out


@pytest.fixture(scope='module')
def stored():
    with np.load(TRACE) as data:
        return dict(data)


def _bounded_ticks(stored, prefix) -> int:
    """Ticks before the stored CoM gets DIVERGED from the ZMP (after STOPPED the LIP diverges
    exponentially, and so does any last-digit difference: positions are compared up to there,
    the statuses over the whole run)."""
    com, zmp = stored[f'{prefix}/com'], stored[f'{prefix}/zmp']
    far = np.flatnonzero(np.linalg.norm(com - zmp, axis=1) > DIVERGED)
    return int(far[0]) if far.size else com.shape[0]


def _compare(stored, prefix, now):
    bounded = _bounded_ticks(stored, prefix)
    for key, value in now.items():
        ref = stored[f'{prefix}/{key}']
        assert value.shape == ref.shape, f'{prefix}/{key}: shape {value.shape} != {ref.shape}'
        if key in ('com', 'zmp'):
            value, ref = value[:bounded], ref[:bounded]
        if key == 'status':
            mismatch = np.flatnonzero(value != ref)
            assert mismatch.size == 0, (f'{prefix}: status differs from tick {mismatch[0]} '
                                        f'({ref[mismatch[0]]} -> {value[mismatch[0]]})')
        else:
            error = float(np.max(np.abs(value - ref))) if value.size else 0.0
            assert error <= POSITION_TOLERANCE, f'{prefix}/{key}: max difference {error:.2e} m'


@pytest.mark.parametrize('tail, horizon', ASSIGNED_CASES)
def test_ismpc_equals_stored_trace(stored, tail, horizon):
    _compare(stored, f'ismpc/{tail}/{horizon}', assigned_trace(tail, horizon))


@pytest.mark.parametrize('name', PLANNER_SCENARIOS)
def test_gait_planner_equals_stored_trace(stored, name):
    _compare(stored, f'planner/{name}', planner_trace(name))


def test_push_traces_cover_recovery_and_fallback(stored):
    # the pushes cover the recovery plans (INACCURATE = 1) and the failure path (FALLBACK =
    # 2, STOPPED = 3), else the trace would test less than it claims
    assert np.any(stored['planner/lateral_push/status'] == 1)
    assert np.all(stored['planner/lateral_push/status'] <= 1)
    fallback = stored['planner/lateral_push_fallback/status']
    assert np.any(fallback == 2) and np.any(fallback == 3)
    # positions are compared in the fallback run up to its divergence, well after STOPPED
    assert _bounded_ticks(stored, 'planner/lateral_push_fallback') > np.argmax(fallback == 3)
    for name in PLANNER_SCENARIOS[:-1]:
        assert _bounded_ticks(stored, f'planner/{name}') == stored[f'planner/{name}/com'].shape[0]


def main() -> int:
    TRACE.parent.mkdir(exist_ok=True)
    np.savez_compressed(TRACE, **all_traces())
    print(f'wrote {TRACE}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
