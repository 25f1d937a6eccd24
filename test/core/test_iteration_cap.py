"""The gait planner with OSQP's iteration cap of the robot (config/gait_planner.yaml).

The robot's planner stops OSQP after `osqp_max_iter` = 200 iterations on its nominal QP (issue
28: the worst tick of a 60 s walk needed 575). A stopped solve is used when its iterate is
nearly primal feasible (residual <= 1 mm: status INACCURATE); otherwise the planner goes down
its ladder as for any failed solve: the recovery QP, whose own limit
(`osqp_recovery_max_iter`) stays at 4000 (after a push the QPs are hard: capped there too, the
LIP falls on diagonal_push), then the previous plan shifted (FALLBACK). These tests walk the
LIP with the robot's timing (0.25 s steps, 0.05 s double support, N = 50) capped and uncapped:

* no solve runs beyond its solver's limit, and the nominal one's is the cap;
* the walks without a push stay within WALK_DEVIATION of the uncapped ones in the CoM and the
  ZMP, tick by tick (measured 0.02-0.11 mm), the pushed ones within PUSH_DEVIATION (measured:
  lateral_push 3.7 mm in the CoM and 12.6 mm in the ZMP, where the capped nominal QP gives
  way to a recovery plan on ticks the uncapped one solved after up to 1960 iterations, ~10 ms
  here; diagonal_push 0.09 / 0.43 mm), with no FALLBACK and no fall;
* a cap far too low (10 iterations on both QPs) takes the defined path: no exception, the
  fallbacks, then STOPPED, and the LIP does not fall.

The robot's figures with the cap are in docs/performance.md (benchmarks/robot_acceptance.py
and benchmarks/robot_limits.py re-run with it).
"""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from ismpc_core.planner import GaitPlannerConfig
from ismpc_core.scenario import load_scenario
from ismpc_core.sim.lip_walk import planner_config_for, run_lip_walk
from ismpc_core.solvers import OsqpSolver
from ismpc_core.types import PlannerStatus

REPO = Path(__file__).resolve().parents[2]
ROBOT_CAP = 200  # config/gait_planner.yaml's osqp_max_iter
WALK_DEVIATION = 5e-4  # [m] CoM and ZMP, capped against uncapped, any tick, no push
PUSH_DEVIATION = (6e-3, 2e-2)  # [m] CoM, ZMP: with a push
ROBOT_TIMING = dict(step_duration=0.25, double_support_duration=0.05, horizon_duration=0.5,
                    velocity_average_samples=50, com_height=0.25)


def _walk(name: str, cap: int | None, monkeypatch=None):
    """A LIP walk of the scenario at the robot's timing; with `monkeypatch`, the solves as
    (the solver's max_iter, iterations)."""
    scenario = load_scenario(REPO / 'config' / 'scenarios' / f'{name}.yaml')
    config = planner_config_for(scenario, GaitPlannerConfig(**ROBOT_TIMING))
    if cap is not None:
        config = replace(config, osqp_max_iter=cap)
    solves = []
    if monkeypatch is not None:
        solve = OsqpSolver.solve

        def counted(self):
            result = solve(self)
            solves.append((self.settings.max_iter, result.iterations))
            return result
        monkeypatch.setattr(OsqpSolver, 'solve', counted)
    log = run_lip_walk(scenario, config, snapshot_every=0)
    return log, solves


@pytest.mark.parametrize('name, bound', [
    ('walk_and_stop', (WALK_DEVIATION, WALK_DEVIATION)),
    ('turn_in_place', (WALK_DEVIATION, WALK_DEVIATION)),
    ('lateral_push', PUSH_DEVIATION),
    ('diagonal_push', PUSH_DEVIATION)])
def test_the_robots_cap_stays_within_its_bound_of_the_uncapped_walk(name, bound, monkeypatch):
    free, _ = _walk(name, None)
    capped, solves = _walk(name, ROBOT_CAP, monkeypatch)
    assert all(iterations <= limit for limit, iterations in solves)
    assert any(limit == ROBOT_CAP and iterations == ROBOT_CAP for limit, iterations in solves)
    assert PlannerStatus.FALLBACK not in set(capped.status.tolist())
    assert np.max(np.linalg.norm(capped.com - capped.zmp, axis=1)) < 0.1  # no fall
    assert np.max(np.abs(capped.com - free.com)) <= bound[0]
    assert np.max(np.abs(capped.zmp - free.zmp)) <= bound[1]


def test_a_cap_far_too_low_takes_the_defined_fallback_and_comes_to_rest():
    scenario = load_scenario(REPO / 'config' / 'scenarios' / 'straight.yaml')
    scenario = replace(scenario, duration=4.0)
    config = replace(planner_config_for(scenario, GaitPlannerConfig(**ROBOT_TIMING)),
                     osqp_max_iter=10, osqp_recovery_max_iter=10)
    log = run_lip_walk(scenario, config, snapshot_every=0)
    statuses = set(log.status.tolist())
    assert {PlannerStatus.FALLBACK, PlannerStatus.STOPPED} <= statuses
    assert np.all(np.isfinite(log.com)) and np.all(np.isfinite(log.zmp))
    assert np.max(np.linalg.norm(log.com - log.zmp, axis=1)) < 0.1  # the LIP did not fall
