"""The planner's loop closed on the state estimate, and the command limits (issue 10).

Through `ismpc walk` (run_walk), read from the bag as a user would:
- on the PyBullet NAO, a lateral push in single support moves the next planned footstep
  (the planner plans from walk/com_state, config/gait_planner.yaml's disturbance feedback);
- the backwards limit and the combined command at 80 % of the limits walk 10 s and stop;
- after a diagonal push that turns the robot on its sole, the heading feedback brings the
  world-frame velocity back to the command within 3 s;
- a push that, without the whole-body controller's ankle roll damper, leaves the robot rocking
  from sole edge to sole edge at a slower speed, is walked off within 3 s with it;
- on the LIP plant, the paper's full feedback recovers a lateral push; without feedback the
  plant runs away from the plan, push or not (the LIP is unstable). (The robot's disturbance
  feedback is not for a plant that integrates the ZMP itself: its reference correction does
  not reach the LIP plant, which then runs away from the plan after a push.)
"""

import math
from pathlib import Path
import shutil

import numpy as np
import pytest

from ismpc_core.scenario import Command, Push, Scenario, load_scenario
from ismpc_core.types import VelocityReference
from ismpc_ros.bags import reading
from ismpc_ros.runs.standalone import run_walk

WALK = 0.08  # [m/s]
# the middle of the left foot's single support: touchdown at 3.85 s (0.6 s + 13 steps of
# 0.25 s), 0.05 s of double support, single support to 4.1 s; the push is centred on 4.0 s
PUSH_START = 3.95  # [s]
PUSH = (0.0, 18.0, 0.0)  # [N] towards the support foot (away from the swing foot), 0.1 s
OFF = {'feedback_mode': 'state', 'state_feedback_position': 0.0,
       'state_feedback_velocity': 0.0}


def _walk(tmp_path, name, commands, duration, pushes=(), planner=None, plant='pybullet'):
    scenario = Scenario(duration=duration,
                        commands=tuple(Command(t, VelocityReference(*v)) for t, v in commands),
                        pushes=tuple(pushes), planner=dict(planner or {}), name=name)
    out = tmp_path / name
    summary = run_walk(scenario, out, plant=plant, plots=False)
    return summary, reading.read_run(out / 'bag')


def _next_step(run, t):
    """(time, the first planned footstep not on the ground) of the first plan at or after t."""
    for stamp, phase, steps in run.plans:
        if stamp >= t - 1e-9:
            on_ground = 2 if phase == 2 else 1
            return stamp, steps[on_ground] if len(steps) > on_ground else None
    return None, None


def _largest_footstep_change(run, reference, t_from, t_to):
    """Largest distance [m] between the next planned footstep of two runs over [t_from, t_to]
    (same foot, same touchdown)."""
    largest = 0.0
    for stamp, phase, steps in run.plans:
        if not t_from <= stamp <= t_to:
            continue
        on_ground = 2 if phase == 2 else 1
        _, other = _next_step(reference, stamp)
        if other is None or len(steps) <= on_ground:
            continue
        step = steps[on_ground]
        if step[0] == other[0] and abs(step[4] - other[4]) < 1e-3:
            largest = max(largest, math.hypot(step[1] - other[1], step[2] - other[2]))
    return largest


@pytest.fixture(scope='module')
def unpushed(tmp_path_factory):
    return _walk(tmp_path_factory.mktemp('unpushed'), 'unpushed',
                 [(0.0, (0.0, 0.0, 0.0)), (0.5, (WALK, 0.0, 0.0))], 5.0)


def test_a_lateral_push_moves_the_next_footstep_within_0_3_s(tmp_path, unpushed):
    summary, run = _walk(tmp_path, 'pushed', [(0.0, (0.0, 0.0, 0.0)), (0.5, (WALK, 0.0, 0.0))],
                         5.0, pushes=(Push(PUSH_START, PUSH, 0.1),))
    assert not summary['fell']
    change = _largest_footstep_change(run, unpushed[1], PUSH_START, PUSH_START + 0.3)
    assert change >= 0.01
    # before the push, the plans are the same (the feedback's dead band leaves the unpushed
    # walk as it was)
    assert _largest_footstep_change(run, unpushed[1], 1.0, PUSH_START) < 1e-6


def test_the_unpushed_walk_is_planned_as_without_feedback(tmp_path, unpushed):
    _, run = _walk(tmp_path, 'off', [(0.0, (0.0, 0.0, 0.0)), (0.5, (WALK, 0.0, 0.0))], 5.0,
                   planner=OFF)
    assert _largest_footstep_change(run, unpushed[1], 0.5, 5.0) < 1e-6


@pytest.mark.parametrize('name, command', [('backward', (-0.15, 0.0, 0.0)),
                                           ('combined', (0.16, 0.08, 0.48)),
                                           ('combined_backward', (-0.12, -0.08, -0.48))])
def test_commands_at_the_limits_walk_10_s_and_stop(tmp_path, name, command):
    summary, run = _walk(tmp_path, name, [(0.0, (0.0, 0.0, 0.0)), (0.5, command),
                                          (10.5, (0.0, 0.0, 0.0))], 13.5)
    assert not summary['fell']
    assert summary['cop_in_support'] >= 0.95
    assert run.plans[-1][1] == 2  # standing at the end


def test_the_lip_plant_recovers_a_push_with_the_papers_feedback(tmp_path):
    summary, run = _walk(tmp_path, 'paper', [(0.0, (0.0, 0.0, 0.0)), (0.5, (WALK, 0.0, 0.0)),
                                             (6.0, (0.0, 0.0, 0.0))], 8.0,
                         pushes=(Push(4.1, (0.0, -10.0, 0.0), 0.1),), plant='lip')
    assert not summary['fell']
    assert summary['mpc_fallbacks'] == 0
    assert run.plans[-1][1] == 2


def test_without_feedback_the_lip_plant_runs_away_from_the_plan(tmp_path):
    # docs/robot-results.md's claim: the LIP is unstable, so a planner on its own LIP
    # (feedback 0) loses the plant even without a push; the LIP configuration keeps the paper's
    # feedback
    summary, _ = _walk(tmp_path, 'off', [(0.0, (0.0, 0.0, 0.0)), (0.5, (WALK, 0.0, 0.0)),
                                         (6.0, (0.0, 0.0, 0.0))], 8.0, planner=OFF, plant='lip')
    assert summary['fell']


@pytest.fixture(scope='module')
def diagonal_push():
    return load_scenario(Path(__file__).parents[2] / 'config' / 'scenarios'
                         / 'diagonal_push.yaml')


def test_after_a_diagonal_push_the_heading_comes_back_within_3_s(tmp_path, diagonal_push):
    """Issue 10, item 4: 18 N along (+x, +y) turns the robot on its sole; the planner turns it
    back to the commanded heading (gait_planner.yaml heading_feedback_gain, on the
    estimator's gyro yaw), so that 3 s after the push the world-frame velocity is the
    command's, (0.08, 0, 0), within 20 % or 0.02 on each of vx, vy and wz."""
    push = diagonal_push.pushes[0]
    command = diagonal_push.reference_at(push.t)
    summary, run = _walk(tmp_path, 'heading', [(c.t, (c.reference.vx, c.reference.vy,
                                                      c.reference.wz))
                                               for c in diagonal_push.commands],
                         diagonal_push.duration, pushes=diagonal_push.pushes)
    assert not summary['fell']
    windows = reading.world_velocity_windows(run, push.t + 3.0)
    assert len(windows) >= 3
    for t0, vx, vy, wz in windows:
        for measured, commanded in ((vx, command.vx), (vy, command.vy), (wz, command.wz)):
            assert abs(measured - commanded) <= max(0.2 * abs(commanded), 0.02), (t0, vx, vy, wz)
    assert abs(np.unwrap(run.true_yaw.values['yaw'])[-1]) < 0.05  # [rad] measured -0.003
    # without the heading feedback the push's turn stays (measured 0.30 rad)
    summary, run = _walk(tmp_path, 'no_heading', [(c.t, (c.reference.vx, c.reference.vy,
                                                         c.reference.wz))
                                                  for c in diagonal_push.commands],
                         diagonal_push.duration, pushes=diagonal_push.pushes,
                         planner={'heading_feedback_gain': 0.0})
    assert not summary['fell']
    assert abs(np.unwrap(run.true_yaw.values['yaw'])[-1]) > 0.2


ROCKING_PUSH = (12.73, 12.73, 0.0)  # [N] 18 N along (+x, +y), from 4.0 s for 0.1 s


def _rocking_walk(tmp_path, name):
    summary, run = _walk(tmp_path, name, [(0.0, (0.0, 0.0, 0.0)), (0.5, (WALK, 0.0, 0.0))],
                         9.0, pushes=[Push(4.0, ROCKING_PUSH, 0.1)])
    return summary, run, reading.late_roll_range(run, 1.5)  # [rad] the walk's last 1.5 s


def test_the_ankle_roll_damper_walks_off_the_rocking_a_push_leaves(tmp_path, monkeypatch):
    """Issue 10, item 4: this push (benchmarks/push_recovery.py, diagonal (+x, +y) at 4.0 s)
    left the robot rocking on the outer edges of its soles, torso roll +-0.11 rad, the swing
    sole touching down mid-swing, walking 0.045 m/s for as long as it walked. With
    whole_body.yaml's ankle roll damper (0.08 s, scaled in above 0.45 rad/s of roll rate rms)
    it walks the command again within 3 s."""
    summary, run, rocking = _rocking_walk(tmp_path, 'damped')
    assert not summary['fell']
    windows = reading.world_velocity_windows(run, 4.0 + 3.0)
    assert len(windows) >= 2
    for t0, vx, vy, wz in windows:
        assert abs(vx - WALK) <= 0.2 * WALK and abs(vy) <= 0.02 and abs(wz) <= 0.02, \
            (t0, vx, vy, wz)
    assert rocking < 0.04  # [rad] torso roll, peak to peak over the last 1.5 s (0.016 measured)
    # the same walk without the damper: the rocking (0.24 rad measured) and the slow walk
    # (0.048-0.052 m/s)
    config = tmp_path / 'config'
    shutil.copytree(Path(__file__).parents[2] / 'config', config)
    text = (config / 'whole_body.yaml').read_text()
    assert 'ankle_roll_damping: 0.08 ' in text
    (config / 'whole_body.yaml').write_text(
        text.replace('ankle_roll_damping: 0.08 ', 'ankle_roll_damping: 0.0  '))
    monkeypatch.setenv('ISMPC_CONFIG_DIR', str(config))
    summary, run, rocking = _rocking_walk(tmp_path, 'undamped')
    assert not summary['fell']
    assert rocking > 0.1
    speeds = [vx for _, vx, _, _ in reading.world_velocity_windows(run, 4.0 + 3.0)]
    assert max(speeds) < 0.8 * WALK


@pytest.mark.parametrize('bridge', [{'accelerometer': 'lola'},
                                    {'startup': 'limp', 'accelerometer': 'lola'}])
def test_the_real_drivers_conventions_walk_in_the_closed_loop(tmp_path, bridge):
    # the accelerometer with LoLA's sign and no imu orientation (the estimator finds the sign
    # standing, takes sensors/angle); the limp start held upright until the legs are stiff.
    # Walking is commanded from t = 0: the planner plans standing (STANDING_UP) until
    # whole_body says the robot stands (walk/ready: its stiffness ramp, 1 s from limp, and
    # the CoM height blend, 1 s, done), then walks
    scenario = Scenario(duration=8.0, commands=(Command(0.0, VelocityReference(vx=WALK)),),
                        bridge=dict(bridge), name='lola')
    summary = run_walk(scenario, tmp_path / 'lola', plots=False)
    assert not summary['fell']
    from rosbags.highlevel import AnyReader

    from ismpc_ros.wire import msgs
    first, ready = {}, []
    with AnyReader([tmp_path / 'lola' / 'bag'], default_typestore=msgs.typestore()) as reader:
        wanted = ('/sensors/accelerometer', '/sensors/joint_stiffnesses', '/walk/ready')
        connections = [c for c in reader.connections if c.topic in wanted]
        for connection, stamp, raw in reader.messages(connections=connections):
            message = reader.deserialize(raw, connection.msgtype)
            if connection.topic == '/walk/ready':
                ready.append((stamp * 1e-9, message.data))
            elif connection.topic not in first:
                first[connection.topic] = message
    assert first['/sensors/accelerometer'].z < -9.0  # what the estimator got: LoLA's sign
    if 'startup' in bridge:  # limp until commanded
        assert max(first['/sensors/joint_stiffnesses'].stiffnesses) == 0.0
    assert [r for _, r in ready] == [False, True]  # ready once, never lost
    t_ready = ready[1][0]
    # the ramp from limp (1 s) and the height blend (1 s), or the blend alone from standing;
    # 2.03 s and 1.03 s measured
    assert t_ready >= (2.0 if 'startup' in bridge else 1.0) and t_ready < 4.0
    run = reading.read_run(tmp_path / 'lola' / 'bag')
    t, status = run.status.t, run.status.values['status'].astype(int)
    planned = status[(t < t_ready) & (status != 4)]  # (4: NO_STATE, no estimate yet)
    assert planned.size > 50 and set(planned.tolist()) == {6}  # STANDING_UP: not walking
    assert 6 not in status[t > t_ready + 0.05].tolist()
    # cmd_vel before readiness did not move the robot: the true torso stayed within 2 cm
    # (without the wait it walked 0.09 m by 2 s)
    torso = run.true_yaw.values['position']
    before = torso[run.true_yaw.t <= t_ready, :2]
    assert np.abs(before[:, 0] - before[0, 0]).max() < 0.02  # (7.9 mm: the collapse, the hold)
    # then it walked on the estimate (walk/com_state: the estimator's, from joints, imu and
    # FSR): 0.08 m/s from rest at the acceleration limit (0.45 m from limp measured)
    com = run.com_state.values['position']
    assert com[-1, 0] - com[run.com_state.t <= t_ready][-1, 0] > 0.3
