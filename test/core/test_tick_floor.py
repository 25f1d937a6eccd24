"""benchmarks/tick_floor.py replays what a tick sends OSQP: the replay must be that tick's QP.

The benchmark's numbers (issue 12: how much of a 1.5x tick OSQP's interface leaves for the
planner) mean something only if the replayed data is what the planner solved. Replayed into
a fresh OSQP, it must take the recorded iterations on every tick and end on the planner's own
last solution, bit for bit; a tick that changed P, or a call the recording missed, breaks it.
"""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope='module')
def tick_floor():
    spec = importlib.util.spec_from_file_location('tick_floor',
                                                  REPO / 'benchmarks' / 'tick_floor.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize('scheme', ['planner', 'ismpc'])
def test_replay_is_the_recorded_tick(tick_floor, scheme):
    # 80 ticks: the planner starts walking at tick 51 (the bench's reference), so the
    # replay covers standing, the start and the first steps with their A updates
    owner, problem, recorded = tick_floor.recorded_loop(scheme, 60, ticks=40, warmup=40)
    assert len(recorded) == 80
    if scheme == 'planner':
        assert sum(tick.get('Ax') is not None for tick in recorded) > 20
    ticks, solves, mismatches, last_x = tick_floor._replay(scheme, owner, problem, recorded,
                                                           warmup=40)
    assert mismatches == 0
    assert len(ticks) == len(solves) == 40
    assert all(t >= s > 0.0 for t, s in zip(ticks, solves))
    np.testing.assert_array_equal(last_x, owner.qp.solver._x)


def test_replay_detects_other_data(tick_floor):
    # the check above can fail: the same replay with one tick's bounds moved takes other
    # iterations from there on or ends elsewhere
    owner, problem, recorded = tick_floor.recorded_loop('planner', 60, ticks=40, warmup=40)
    recorded[60]['u'] = recorded[60]['u'] - 0.01
    _, _, mismatches, last_x = tick_floor._replay('planner', owner, problem, recorded,
                                                  warmup=40)
    assert mismatches > 0 or not np.array_equal(last_x, owner.qp.solver._x)
