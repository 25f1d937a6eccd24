"""A node that stalls mid-walk (`Runtime.stall`, deterministic) on the PyBullet NAO: the walk
goes on. The cases are benchmarks/stalls.py's (docs/stalls.md has its whole table); these are
the ones the suite must keep walking through: an estimator stalled up to 1 s (the planner
plans on from its own prediction, the estimator anchors a support switch it did not see at
the planner's footstep), a planner stalled 0.3-1.0 s (whole_body follows the last plan's
prediction, then holds where it ended; the planner resumes on that plan,
`StateFeedback.catch_up`), and a whole-body
controller stalled 0.3-1.0 s: in single support, and in double support, where the plan's step
went on without the robot (whole_body refuses it, puts a foot in the air down where it is, and
publishes `walk/contacts`; the planner re-plans standing from them)."""

import importlib.util
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location('stalls', REPO / 'benchmarks' / 'stalls.py')
stalls = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(stalls)

CASES = [('state_estimator', 0.3, 'double'), ('state_estimator', 0.3, 'late_single'),
         ('state_estimator', 1.0, 'early_single'), ('gait_planner', 0.3, 'double'),
         ('gait_planner', 0.3, 'early_single'), ('gait_planner', 0.5, 'late_single'),
         ('gait_planner', 1.0, 'late_single'),
         ('whole_body', 0.3, 'double'), ('whole_body', 0.5, 'double'),
         ('whole_body', 0.3, 'late_single'), ('whole_body', 1.0, 'early_single')]


@pytest.mark.parametrize('node, length, phase', CASES)
def test_the_walk_goes_on_through_a_stall(node, length, phase):
    result = stalls.run_one(node, length, phase)
    print(f'\n{node} stalled {length} s ({phase}): {result["outcome"]}, '
          f'{result["moved_last_2s"]:.3f} m in the last 2 s')
    assert result['outcome'] == 'walks', result
