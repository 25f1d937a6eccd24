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
_spec = importlib.util.spec_from_file_location('jitter', REPO / 'benchmarks' / 'jitter.py')
jitter = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(jitter)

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


def test_a_late_whole_body_commands_once_from_the_newest_joint_state(tmp_path):
    # stalled 0.1 s (8 LoLA cycles of joint states published meanwhile), whole_body used to
    # run a control cycle per queued joint state (depth 10), all at the same instant: ~2 ms
    # of IK each, the controller later still. With the joint state at depth 1 it commands
    # once, from the newest sample.
    from ismpc_ros.runs.standalone import run_walk
    from ismpc_ros.wire import msgs
    stall_start, length = 3.0, 0.1
    commands = []

    def inject(runtime, _nodes):
        probe = runtime.create_node('probe')
        probe.create_subscription(msgs.get('nao_lola_command_msgs/msg/JointPositions'),
                                  'effectors/joint_positions',
                                  lambda _msg: commands.append(runtime.now.nanoseconds * 1e-9),
                                  100)
        runtime.stall('whole_body', stall_start, length)
    summary = run_walk(stalls._scenario(4.0), tmp_path / 'run', plots=False, on_start=inject)
    assert not summary['fell']
    during = [t for t in commands if stall_start - 1e-9 <= t < stall_start + length - 1e-9]
    assert not during  # (the stall holds it)
    at_release = [t for t in commands if abs(t - (stall_start + length)) < 6e-3]
    assert len(at_release) == 1, at_release
    before = [t for t in commands if 2.0 <= t < stall_start]
    assert 80 <= len(before) <= 86  # one command per 12 ms cycle otherwise


def test_the_walk_goes_on_through_many_short_whole_body_stalls():
    # benchmarks/jitter.py's loaded machine on whole_body alone: 67 stalls of 20-80 ms in
    # 10 s (half of the time late). With a control cycle per queued joint state it fell at
    # 7.9 s (seed 1; 2 of 4 seeds fell); commanding once from the newest one it walks
    result = jitter.run_one(('whole_body',), 1, 10.0, 0.02, 0.08, 0.1, 12.0)
    print(f'\n{result}')
    assert result['outcome'] == 'walks' and result['walked'] > 0.8, result


def test_the_walk_goes_on_when_all_three_nodes_stall_often_for_up_to_150_ms():
    # benchmarks/jitter.py, every control node stalled 3 times a second for 50-150 ms (58
    # stalls in 10 s, seed 0). A support switch the estimator did not see (its samples
    # missed) was anchored by the planner's step from the old support: 50 mm off where the
    # foot had landed after the stalls, and the robot fell at 9.7 s. With the torso carried
    # through such a short gap (`StateEstimator._predicted_anchor`) it walks
    result = jitter.run_one(jitter.NODES, 0, 3.0, 0.05, 0.15, 0.1, 12.0)
    print(f'\n{result}')
    assert result['outcome'] == 'walks' and result['walked'] > 0.7, result
