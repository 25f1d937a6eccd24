"""Headless walking runs of the whole suite on the PyBullet NAO (`ismpc walk`, the main job).

Each run is the graph of `ismpc walk --plant pybullet`: scenario_player, nao_sim_bridge,
state_estimator, gait_planner, whole_body, recorded; the checks read the bag like any user
would. Acceptance of issue 5, on short scenarios so that CI stays fast: no fall
(docs/outputs.md), velocity within 20 % of the command over a 3 s window after the start transient,
true CoP in the true support polygon in at least 95 % of contact samples, the stop ends
standing.
"""

import math

import numpy as np
import pytest

from ismpc_core.scenario import Command, Push, Scenario
from ismpc_core.types import VelocityReference
from ismpc_ros.bags import reading
from ismpc_ros.runs.standalone import run_walk

CONTRACT_TOPICS = {
    '/sensors/joint_positions', '/sensors/joint_stiffnesses', '/sensors/fsr',
    '/sensors/accelerometer', '/sensors/gyroscope', '/sensors/angle', '/joint_states', '/imu',
    '/effectors/joint_positions', '/effectors/joint_stiffnesses', '/cmd_vel',
    '/walk/com_state', '/odom', '/walk/com_ref', '/walk/zmp_ref', '/walk/footsteps',
    '/walk/com_prediction', '/walk/zmp_prediction', '/walk/mpc_status',
    '/sim/ground_truth/odom', '/sim/ground_truth/com', '/sim/ground_truth/cop',
    '/sim/ground_truth/feet', '/sim/push'}


def _scenario(duration, commands, pushes=()):
    return Scenario(duration=duration,
                    commands=tuple(Command(t, VelocityReference(*v)) for t, *v in commands),
                    pushes=tuple(pushes), name='test')


def _window_velocity(run, start, end):
    """(vx, vy) of the true CoM over [start, end] in the true heading frame, wz [rad/s]."""
    com = run.true_com
    i, j = np.searchsorted(com.t, [start, end])
    d = (com.values['position'][j, :2] - com.values['position'][i, :2]) / (com.t[j] - com.t[i])
    yaw = run.true_yaw
    a, b = np.searchsorted(yaw.t, [start, end])
    h0, h1 = yaw.values['yaw'][a], yaw.values['yaw'][b]
    mid = math.atan2(math.sin(h0) + math.sin(h1), math.cos(h0) + math.cos(h1))
    c, s = math.cos(mid), math.sin(mid)
    wz = math.remainder(h1 - h0, 2 * math.pi) / (yaw.t[b] - yaw.t[a])
    return c * d[0] + s * d[1], -s * d[0] + c * d[1], wz


@pytest.fixture(scope='module')
def walk_and_stop_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp('walk_and_stop')
    scenario = _scenario(9.0, [(0.0, 0.0, 0.0, 0.0), (1.0, 0.08, 0.0, 0.0),
                               (6.0, 0.0, 0.0, 0.0)])
    summary = run_walk(scenario, out, plant='pybullet', plots=False)
    return summary, out


@pytest.fixture(scope='module')
def walk_and_stop(walk_and_stop_dir):
    summary, out = walk_and_stop_dir
    return summary, reading.read_run(out / 'bag')


def test_the_gyro_integrates_to_the_true_yaw(walk_and_stop_dir):
    """The sim's gyro is the cycle's mean rate: integrated, it turns as the torso does, and
    so does the estimator's gyro yaw (odom). (End-of-cycle point samples aliased the
    per-cycle joint commands into a -0.018 rad/s bias: 0.16 rad over this walk.)"""
    from rosbags.highlevel import AnyReader

    from ismpc_ros.wire import msgs

    _, out = walk_and_stop_dir
    rates, truth, odom = [], [], []
    with AnyReader([out / 'bag'], default_typestore=msgs.typestore()) as reader:
        wanted = {'/imu': rates, '/sim/ground_truth/odom': truth, '/odom': odom}
        connections = [c for c in reader.connections if c.topic in wanted]
        for connection, stamp, raw in reader.messages(connections=connections):
            message = reader.deserialize(raw, connection.msgtype)
            if connection.topic == '/imu':
                rates.append((stamp * 1e-9, message.angular_velocity.z))
            else:
                wanted[connection.topic].append(
                    (stamp * 1e-9, reading.quaternion_to_yaw(message.pose.pose.orientation)))
    rates, truth, odom = (np.array(x) for x in (rates, truth, odom))
    integrated = np.sum(np.diff(rates[:, 0]) * rates[1:, 1])
    true_turn = np.unwrap(truth[:, 1])[-1] - truth[0, 1]
    assert abs(integrated - true_turn) < 0.01  # [rad] over 9 s (measured 0.0006 on 24 s)
    assert abs(np.unwrap(odom[:, 1])[-1] - np.unwrap(truth[:, 1])[-1]) < 0.01


def test_walks_without_falling_at_the_commanded_speed(walk_and_stop):
    summary, run = walk_and_stop
    assert not summary['fell']
    vx, vy, _ = _window_velocity(run, 2.5, 5.5)     # 3 s after the start transient
    assert abs(vx - 0.08) < 0.2 * 0.08
    assert abs(vy) < 0.2 * 0.08
    assert summary['cop_in_support'] >= 0.95
    assert summary['mpc_fallbacks'] == 0


def test_the_stop_ends_standing(walk_and_stop):
    _, run = walk_and_stop
    end = run.true_com.t[-1]
    feet = reading.true_support_feet(run, end)
    assert len(feet) == 2                               # both soles down
    i = np.searchsorted(run.true_com.t, end - 1.0)
    speed = np.linalg.norm(run.true_com.values['velocity'][i:, :2], axis=1)
    assert np.max(speed) < 0.02                          # still during the last second
    left, right = np.array(feet[0][1:3]), np.array(feet[1][1:3])
    com = run.true_com.values['position'][-1, :2]
    axis = left - right
    s = float(axis @ (com - right) / (axis @ axis))
    assert 0.0 < s < 1.0                                 # the CoM between the feet


def test_the_bag_holds_the_contract_topics_at_their_rates(walk_and_stop):
    _, run = walk_and_stop
    topics = {t.name: t for t in run.topics}
    assert CONTRACT_TOPICS <= set(topics)
    assert topics['/joint_states'].rate == pytest.approx(1 / 0.012, rel=1e-3)
    assert topics['/walk/mpc_status'].rate == pytest.approx(100.0, rel=1e-3)
    assert '/clock' not in topics


def test_turning_in_place_follows_the_yaw_rate(tmp_path):
    scenario = _scenario(7.0, [(0.0, 0.0, 0.0, 0.0), (0.5, 0.0, 0.0, 0.3)])
    summary = run_walk(scenario, tmp_path, plant='pybullet', plots=False)
    run = reading.read_run(tmp_path / 'bag')
    assert not summary['fell']
    _, _, wz = _window_velocity(run, 3.0, 6.0)
    assert abs(wz - 0.3) < 0.2 * 0.3
    assert summary['cop_in_support'] >= 0.95


def test_survives_a_lateral_push_while_walking(tmp_path):
    scenario = _scenario(7.0, [(0.0, 0.0, 0.0, 0.0), (0.5, 0.08, 0.0, 0.0)],
                         pushes=[Push(4.1, (0.0, 10.0, 0.0), 0.1)])
    summary = run_walk(scenario, tmp_path, plant='pybullet', plots=False)
    assert not summary['fell']


def test_the_physics_process_leaves_the_whole_walk_unchanged(tmp_path):
    # `ismpc walk --physics-in-process` against the default: the same bag, message for message
    scenario = _scenario(1.5, [(0.0, 0.0, 0.0, 0.0), (0.3, 0.06, 0.0, 0.0)],
                         [Push(1.0, (0.0, 4.0, 0.0), 0.05)])
    runs = {}
    for physics_process in (True, False):
        out = tmp_path / str(physics_process)
        run_walk(scenario, out, plant='pybullet', plots=False, physics_process=physics_process)
        runs[physics_process] = reading.read_run(out / 'bag')
    child, local = runs[True], runs[False]
    for series in ('true_com', 'com_state', 'com_ref'):
        np.testing.assert_array_equal(getattr(child, series).t, getattr(local, series).t)
        np.testing.assert_array_equal(getattr(child, series).values['position'],
                                      getattr(local, series).values['position'])
