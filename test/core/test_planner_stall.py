"""Missed planner ticks (a stalled planner process): the state follows the last plan."""

import dataclasses

import numpy as np
import pytest

from ismpc_core.planner import GaitPlanner, GaitPlannerConfig
from ismpc_core.types import PlannerObservation, VelocityReference

DT = 0.01
WALK = VelocityReference(0.1)
MODES = ('state', 'disturbance')


def _config(mode):
    return dataclasses.replace(GaitPlannerConfig(), feedback_mode=mode)


def _tick(planner, state, t):
    return planner.step(PlannerObservation(state[0].copy(), state[1].copy()), WALK, t)


def _next(out):
    return np.stack([out.com_position[:2], out.com_velocity[:2], out.zmp])


def _walk(planner, ticks, start=0.5):
    """The planner closed on a plant that tracks its reference a feedback delay late (the
    'disturbance' mode's model of a whole-body controller; in 'state' mode the delay is 0:
    the exact LIP), `ticks` ticks from `start`. Returns the last output and the references
    sent (newest last)."""
    lag = planner.feedback.n_delay if planner.config.feedback_mode == 'disturbance' else 0
    sent = [np.zeros((3, 2))] * (lag + 1)
    out = None
    for k in range(ticks):
        out = _tick(planner, sent[-1 - lag], start + k * DT)
        sent.append(_next(out))
    return out, sent


@pytest.mark.parametrize('mode', MODES)
def test_after_missed_ticks_the_state_is_the_last_plans_prediction(mode):
    planner = GaitPlanner(_config(mode))
    last, _ = _walk(planner, 180)
    missed = 30  # 0.3 s
    t = last.time + (missed + 1) * DT
    assert planner.feedback.catch_up(t) == missed
    j = int(np.argmin(np.abs(last.prediction_times - t)))
    assert last.prediction_times[j] == pytest.approx(t)
    # what the whole-body node followed through the stall (walk/com_prediction)
    np.testing.assert_allclose(planner.feedback.last_state[0], last.com_prediction[j], atol=1e-9)
    np.testing.assert_allclose(planner.feedback.last_state[2], last.zmp_prediction[j], atol=1e-9)
    assert planner.feedback.catch_up(t) == 0  # on time now


@pytest.mark.parametrize('mode', MODES)
def test_a_planner_that_missed_0_3_s_plans_as_one_that_did_not(mode):
    # the plant followed the plan through the stall (the LIP plant, a whole-body node playing
    # walk/com_prediction): the resumed planner's plan is the one it would have made on time
    on_time, stalled = GaitPlanner(_config(mode)), GaitPlanner(_config(mode))
    before, _ = _walk(stalled, 180)
    reference, _ = _walk(on_time, 180 + 30)
    t = reference.time
    lag = stalled.feedback.n_delay if mode == 'disturbance' else 0
    j = int(np.argmin(np.abs(before.prediction_times - (t - lag * DT))))
    robot = np.stack([before.com_prediction[j], before.com_prediction[j],
                      before.zmp_prediction[j]])
    robot[1] = (before.com_prediction[j + 1] - before.com_prediction[j - 1]) / (2 * DT)
    out = _tick(stalled, robot, t)
    assert 'ticks missed' in out.message
    assert np.linalg.norm(out.com_position[:2] - reference.com_position[:2]) < 1e-3
    for a, b in zip(out.footsteps[:3], reference.footsteps[:3]):
        assert a.side == b.side and a.touchdown == pytest.approx(b.touchdown)
        assert np.linalg.norm(np.asarray(a.position)[:2] - np.asarray(b.position)[:2]) < 5e-3


@pytest.mark.parametrize('observed', [False, True])
def test_beyond_the_horizon_it_plans_from_where_the_prediction_ended_at_rest(observed):
    # the whole-body node held the posture the prediction ended in; the resumed planner's
    # first tick may have no fresh estimate (its timer runs before its queue is read)
    planner = GaitPlanner(_config('disturbance'))
    last, _ = _walk(planner, 180)
    t = last.time + (planner.N + 10) * DT
    end = last.com_prediction[-1]
    observation = PlannerObservation(end.copy(), np.zeros(2)) if observed else None
    out = planner.step(observation, WALK, t)
    state = planner.feedback.last_state  # the state after this tick
    # planned from the end of the prediction, at rest: not from the stale state before the
    # stall, nor from the standing ZMP
    assert np.linalg.norm(out.com_position[:2] - end) < 0.005
    assert np.linalg.norm(out.com_velocity[:2]) < 0.05
    assert np.all(np.isfinite(out.com_prediction)) and np.all(np.isfinite(state))


@pytest.mark.parametrize('keep_frame', [True, False])
def test_a_restart_in_the_plans_frame_keeps_the_measurements_offset(keep_frame):
    # the estimator's odometry 5 cm off the plan's frame (a drift the feedback's bias has
    # learnt): a restart standing from whole_body's contacts (the plan's frame) with
    # keep_frame plans from the estimate minus that offset; a fresh start (keep_frame False,
    # `~/reset` after a fall) from the estimate itself
    planner = GaitPlanner(dataclasses.replace(_config('disturbance'),
                                              feedback_bias_time_constant=1.0))
    lag = planner.feedback.n_delay
    offset = np.array([0.05, 0.0])
    sent = [np.zeros((3, 2))] * (lag + 1)
    out = None
    for k in range(400):  # 4 s: several bias time constants
        measured = sent[-1 - lag]
        out = planner.step(PlannerObservation(measured[0] + offset, measured[1].copy()), WALK,
                           0.5 + k * DT)
        sent.append(_next(out))
    np.testing.assert_allclose(planner.feedback.frame_offset()[0], offset, atol=0.01)
    com = out.com_position[:2].copy()  # where the plan has the robot
    t = out.time + DT
    planner.reset(t, com, feet=None, keep_frame=keep_frame)
    after = planner.step(PlannerObservation(com + offset, np.zeros(2)), VelocityReference(), t)
    jump = np.linalg.norm(after.com_position[:2] - com)
    if keep_frame:
        assert jump < 0.01
    else:
        assert jump > 0.04  # the odometry's frame: the reference would jump by the offset
