"""Commands from a teleop on the PyBullet NAO (`ismpc walk`'s graph, `run_walk`, seed 0):

- a step from standing to saturated commands (`linear.x: 100` and the like: the planner's
  limits, one axis and all three at once) walks, with the gait planner's joint saturation and
  rate limit (ismpc_core.command, docs/commands-and-recovery.md); without the joint
  saturation, the box's corner falls (what the saturation is for);
- a teleop that goes silent (a scenario `silent` entry: no cmd_vel, no zero either) stops the
  robot after the planner's `cmd_vel_timeout`, within the timeout and one step: at a slow
  walk the step in progress closes the gait; at full speed, where a closing step beside the
  other foot is infeasible, it lands staggered along the heading (the shipped `stop_stagger`
  for urgent stops); without the stagger (`stop_stagger: 0`) the planner puts it off by one
  step: the timeout and two.
"""

import numpy as np
import pytest

from ismpc_core.scenario import parse_scenario
from ismpc_ros.bags import reading
from ismpc_ros.runs.standalone import run_walk
from ismpc_ros.runtime import Parameter

START = 0.5  # [s] the step from standing
TIMEOUT = 0.5  # [s] config/gait_planner.yaml's (the node default) cmd_vel_timeout
STEP = 0.25  # [s] config/gait_planner.yaml's step_duration
TICK = 0.01  # [s]


def _walk(tmp_path, name, commands, duration, on_start=None, planner=None):
    scenario = parse_scenario({'duration': duration, 'commands': commands,
                               **({'planner': planner} if planner else {})}, name)
    out = tmp_path / name
    summary = run_walk(scenario, out, plots=False, physics_process=False, on_start=on_start)
    return summary, reading.read_run(out)


def _yaw_change(run, t_from, t_to):
    t, yaw = run.true_yaw.t, np.unwrap(run.true_yaw.values['yaw'])
    return float(np.interp(t_to, t, yaw) - np.interp(t_from, t, yaw))


def _displacement(run, t_from, t_to):
    t, xy = run.true_yaw.t, run.true_yaw.values['position'][:, :2]
    start = [np.interp(t_from, t, xy[:, i]) for i in range(2)]
    end = [np.interp(t_to, t, xy[:, i]) for i in range(2)]
    return float(np.hypot(end[0] - start[0], end[1] - start[1]))


@pytest.mark.slow
@pytest.mark.parametrize('name, command, duration, walked, turned', [
    ('forward', (100.0, 0.0, 0.0), 6.0, 0.6, None),     # 0.2 m/s for 4 s after the ramp
    ('backward', (-100.0, 0.0, 0.0), 6.0, 0.45, None),  # 0.15 m/s
    ('left', (0.0, 100.0, 0.0), 6.0, 0.25, None),       # 0.1 m/s
    ('turn_right', (0.0, 0.0, -100.0), 6.0, None, -1.6),  # -0.6 rad/s
    # 0.891 of the forward and the lateral limit (the box's corner falls at 4.9 s)
    ('forward_left', (100.0, 100.0, 0.0), 6.0, 0.7, None),
    # 0.833 of each limit (the box's corner falls at 6.7 s)
    ('combined', (100.0, 100.0, 100.0), 8.0, 0.25, 2.0),
    ('combined_back', (-100.0, -100.0, -100.0), 6.0, 0.2, -1.3),
])
def test_a_step_from_standing_to_the_limits_walks(tmp_path, name, command, duration, walked,
                                                  turned):
    summary, run = _walk(tmp_path, name, [{'t': 0.0}, {'t': START, 'vx': command[0],
                                                       'vy': command[1], 'wz': command[2]}],
                         duration)
    assert not summary['fell'], f'{name} fell at {summary["fall_time"]} s'
    assert summary['cop_in_support'] >= 0.95
    # it walks at the limit: from 2 s (after the 0.4 s ramp and the first steps) to the end
    if walked is not None:
        assert _displacement(run, 2.0, duration) >= walked
    if turned is not None:
        assert np.sign(_yaw_change(run, 2.0, duration)) == np.sign(turned)
        assert abs(_yaw_change(run, 2.0, duration)) >= abs(turned)


@pytest.mark.slow
def test_without_the_joint_saturation_the_box_corner_falls(tmp_path):
    """The control of the combined cases: velocity_limit_exponent 0 leaves the planner's
    per-axis box, whose corner (0.2 m/s, 0.1 m/s, 0) falls (measured at 4.9 s, at 2.6 s
    without the rate limit): the rate limit alone does not make it walkable, it is the
    corner, not the step."""
    def box_only(runtime, nodes):
        node = nodes['gait_planner'].node
        assert node.set_parameters([Parameter('velocity_limit_exponent', value=0.0)])[0] \
            .successful
    summary, _ = _walk(tmp_path, 'corner', [{'t': 0.0}, {'t': START, 'vx': 100.0,
                                                         'vy': 100.0}], 6.0, on_start=box_only)
    assert summary['fell']


def _standing_from(run):
    """The first plan time after which every plan stands (double stance, no foot to lift)."""
    since = None
    for t, phase, steps in run.plans:
        stands = phase == 2 and all(step[5] == float('inf') for step in steps)
        if stands and since is None:
            since = t
        elif not stands:
            since = None
    return since


@pytest.mark.slow
@pytest.mark.parametrize('name, command, steps, stagger', [
    ('slow', 0.08, 1, None), ('full_speed', 100.0, 1, None), ('unstaggered', 100.0, 2, 0.0)])
def test_a_silent_teleop_stops_the_robot_after_the_timeout(tmp_path, name, command, steps,
                                                           stagger):
    summary, run = _walk(tmp_path, f'silent_{name}', [
        {'t': 0.0}, {'t': START, 'vx': command}, {'t': 3.0, 'silent': True}], 5.0,
        planner=None if stagger is None else {'stop_stagger': stagger})
    assert not summary['fell']
    last_command = run.cmd_vel.t.max()
    assert last_command == pytest.approx(2.95)  # 20 Hz until the silence, no zero sent
    standing = _standing_from(run)
    assert standing is not None, 'never stood'
    # the timeout, then the step in progress closes the gait (or it and one more)
    assert standing <= last_command + TIMEOUT + steps * STEP + 2 * TICK
    # and it was walking until the timeout: no stop before it
    assert standing > last_command + TIMEOUT
    assert _displacement(run, standing + 0.5, 5.0) < 0.01
    print(f'\nsilent teleop {name}: last cmd_vel {last_command:.2f} s, standing from '
          f'{standing:.2f} s ({standing - last_command:.2f} s later)')
