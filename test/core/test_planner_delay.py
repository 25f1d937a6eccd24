"""A late observation: predicted from its stamp to the tick (ZmpHistory), future stamps refused."""

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ismpc_core.feedback import ZmpHistory
from ismpc_core.lip import lip_omega, lip_transition
from ismpc_core.planner import GaitPlanner, GaitPlannerConfig
from ismpc_core.types import PlannerObservation, VelocityReference

OMEGA = lip_omega(0.26)
DT = 0.01


def _jittered_history(seed=3, ticks=12):
    """A history with tick times off the 10 ms grid (timer jitter) and one held tick."""
    rng = np.random.default_rng(seed)
    history = ZmpHistory(DT, 50)
    t, zmp = 0.1, np.array([0.01, -0.02])
    times = []
    for j in range(ticks):
        u = rng.uniform(-0.5, 0.5, 2)  # [m/s]
        history.record(t, zmp, u)
        times.append(t)
        gap = DT + rng.uniform(-0.002, 0.002) + (0.013 if j == 5 else 0.0)  # j = 5: held
        zmp = zmp + u * min(gap, DT)
        t += gap
    return history, times


def _zmp_numeric(history, t):
    return history.zmp_at(t, np.zeros(2))


def test_zmp_history_is_piecewise_linear_with_the_commanded_velocities():
    history, times = _jittered_history()
    pieces = history.pieces(times[0] - 0.02, times[-1] + 0.005)
    assert sum(h for h, _ in pieces) == pytest.approx(times[-1] + 0.025 - times[0])
    # before the first tick the ZMP rests at its first value; a piece's velocity moves it
    assert np.allclose(history.zmp_at(times[0] - 1.0, [9, 9]), [0.01, -0.02])
    t = times[0] - 0.02
    for h, u in pieces:
        mid = history.zmp_at(t + h / 2, None)
        assert np.allclose(history.zmp_at(t + h, None) - history.zmp_at(t, None), u * h,
                           atol=1e-15)
        assert np.allclose(mid, history.zmp_at(t, None) + u * h / 2, atol=1e-15)
        t += h
    # the held tick (a gap of 23 ms): the ZMP ramps for delta, then rests
    held = times[5]
    assert np.allclose(history.zmp_at(held + DT, None), history.zmp_at(held + 0.02, None))


@pytest.mark.parametrize('t_from_offset,t_to_offset', [(0.0, 0.02), (0.0037, 0.0213),
                                                       (-0.015, 0.0), (0.0011, 0.0542)])
def test_prediction_matches_numerical_integration_of_the_lip(t_from_offset, t_to_offset):
    # eq. (1)-(4) integrated numerically with the ZMP as a given function of time (not the
    # closed form): xddot_c = w^2 (x_c - x_z(t))
    history, times = _jittered_history()
    t_from, t_to = times[2] + t_from_offset, times[6] + t_to_offset
    com, vel = np.array([0.02, -0.01]), np.array([0.15, -0.05])
    predicted = history.propagate(OMEGA, com, vel, history.zmp_at(t_from, None), t_from, t_to)

    def rhs(t, y):
        z = _zmp_numeric(history, t)
        return np.concatenate([y[2:], OMEGA ** 2 * (y[:2] - z)])

    breaks = [t_from] + [t for t in sorted(set(times) | {t + DT for t in times})
                         if t_from < t < t_to] + [t_to]
    y = np.concatenate([com, vel])
    for a, b in zip(breaks[:-1], breaks[1:]):  # integrate piece by piece: the ZMP is C0 only
        y = solve_ivp(rhs, (a, b), y, method='DOP853', rtol=1e-12, atol=1e-14).y[:, -1]
    np.testing.assert_allclose(predicted[0], y[:2], atol=1e-10)
    np.testing.assert_allclose(predicted[1], y[2:], atol=1e-9)
    np.testing.assert_allclose(predicted[2], history.zmp_at(t_to, None), atol=1e-15)


def test_prediction_on_the_grid_is_the_discretisation_of_eq_4():
    # on the 10 ms grid the prediction over two ticks is the product of the planner's own
    # exact transitions A s + B u (ismpc_core.lip)
    history = ZmpHistory(DT, 10)
    z0, u0, u1 = np.array([0.0, 0.05]), np.array([0.3, -0.2]), np.array([-0.1, 0.4])
    history.record(1.0, z0, u0)
    history.record(1.01, z0 + DT * u0, u1)
    s = np.stack([[0.01, 0.04], [0.1, 0.0], z0])
    A, B = lip_transition(OMEGA, DT)
    expected = A @ (A @ s + np.outer(B, u0)) + np.outer(B, u1)
    np.testing.assert_allclose(history.propagate(OMEGA, s[0], s[1], s[2], 1.0, 1.02), expected,
                               atol=1e-14)


WALK = VelocityReference(0.08)


def _walk(planner, ticks, start=0.0, ref=WALK):
    """Close the planner on the exact LIP (the planner's own next state) for some ticks."""
    state = np.zeros((3, 2))
    outputs = []
    for k in range(ticks):
        t = start + k * DT
        out = planner.step(PlannerObservation(state[0].copy(), state[1].copy()), ref, t)
        outputs.append(out)
        state = np.stack([out.com_position[:2], out.com_velocity[:2], out.zmp])
    return outputs


def _same_output(a, b):
    for f in ('com_position', 'com_velocity', 'zmp', 'com_prediction', 'zmp_prediction'):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
    assert [(s.side, s.touchdown) for s in a.footsteps] == \
        [(s.side, s.touchdown) for s in b.footsteps]


def test_a_stamp_at_the_tick_plans_bit_for_bit_as_without_a_stamp():
    config = GaitPlannerConfig()
    plain, stamped = GaitPlanner(config), GaitPlanner(config)
    state = np.zeros((3, 2))
    for k in range(150):
        t = 0.7 + k * DT
        ref = VelocityReference(0.08 if k > 10 else 0.0)
        a = plain.step(PlannerObservation(state[0], state[1]), ref, t)
        # the stamp as a message carries it: sec + nanosec 1e-9, not always equal to t
        stamp = int(round(t * 1e9)) // 10 ** 9 + (int(round(t * 1e9)) % 10 ** 9) * 1e-9
        b = stamped.step(PlannerObservation(state[0], state[1], stamp=stamp), ref, t)
        _same_output(a, b)
        state = np.stack([a.com_position[:2] + 1e-4 * np.sin(k), a.com_velocity[:2], a.zmp])


def _lip_at(history, state, t_from, t_to):
    return history.propagate(OMEGA, state[0], state[1], state[2], t_from, t_to)


def test_a_late_observation_is_planned_as_the_state_at_the_tick():
    # the plant is the exact LIP under the commanded ZMP; one planner sees the state at each
    # tick, the other the same LIP's state 13 ms earlier (off the grid), stamped then: with
    # the prediction both plan from the same state (to rounding), tick after tick
    config = GaitPlannerConfig()
    now, late = GaitPlanner(config), GaitPlanner(config)
    truth = ZmpHistory(DT, 200)  # the plant's ZMP: what `now` commanded
    state = np.array([[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]])
    states = [(0.0, state)]
    age = 0.013
    for k in range(120):
        t = k * DT
        ref = VelocityReference(0.08 if k > 5 else 0.0, 0.02 if k > 60 else 0.0)
        a = now.step(PlannerObservation(state[0], state[1]), ref, t)
        t_s = t - age
        if t_s < 0.0:
            observed, t_s = state, t
        else:
            t_prev, s_prev = max((ts, s) for ts, s in states if ts <= t_s)
            observed = _lip_at(truth, s_prev, t_prev, t_s)
        b = late.step(PlannerObservation(observed[0], observed[1], stamp=t_s), ref, t)
        np.testing.assert_allclose(b.com_position, a.com_position, atol=1e-9)
        np.testing.assert_allclose(b.zmp, a.zmp, atol=1e-7)  # OSQP's warm start, 1e-4 eps
        truth.record(t, state[2], (a.zmp - state[2]) / DT)
        state = _lip_at(truth, state, t, t + DT)
        states.append((t + DT, state))


def test_without_compensation_a_late_observation_is_used_as_if_taken_now():
    config = GaitPlannerConfig(delay_compensation=False)
    plain, stamped = GaitPlanner(config), GaitPlanner(config)
    obs = PlannerObservation(np.array([0.001, 0.0]), np.array([0.05, 0.0]))
    ref = VelocityReference()
    _same_output(plain.step(obs, ref, 1.0),
                 stamped.step(dataclasses.replace(obs, stamp=0.98), ref, 1.0))


@pytest.mark.parametrize('stamp_offset,words', [(0.006, 'after the tick time'),
                                                (-0.61, 'older than the horizon'),
                                                (float('nan'), 'not finite')])
def test_a_future_or_too_old_stamp_is_not_used(stamp_offset, words):
    # the planner plans from its own prediction and says so; the twin is told exactly that
    # prediction (the previous output's next state), so both plan the same
    config = GaitPlannerConfig()
    told, refused = GaitPlanner(config), GaitPlanner(config)
    out_a = _walk(told, 40)[-1]
    out_b = _walk(refused, 40)[-1]
    t = 40 * DT
    ref = VelocityReference(0.08)
    predicted = PlannerObservation(out_a.com_position[:2], out_a.com_velocity[:2])
    wrong = PlannerObservation(np.array([1.0, 1.0]), np.array([0.0, 0.0]),
                               stamp=t + stamp_offset)
    a, b = told.step(predicted, ref, t), refused.step(wrong, ref, t)
    assert words in b.message and 'planning from the predicted state' in b.message
    assert a.message == ''
    _same_output(a, b)
    np.testing.assert_array_equal(out_a.com_position, out_b.com_position)


def test_a_stamp_less_than_half_a_sample_ahead_is_this_sample():
    config = GaitPlannerConfig()
    plain, ahead = GaitPlanner(config), GaitPlanner(config)
    obs = PlannerObservation(np.array([0.002, 0.001]), np.array([0.01, 0.0]))
    a = plain.step(obs, VelocityReference(), 0.5)
    b = ahead.step(dataclasses.replace(obs, stamp=0.5 + 0.004), VelocityReference(), 0.5)
    assert b.message == ''
    _same_output(a, b)


def test_reset_forgets_the_commanded_zmp():
    planner = GaitPlanner(GaitPlannerConfig())
    _walk(planner, 30)
    planner.reset(5.0, [0.3, 0.1])
    # nothing recorded since the reset: a late state is predicted with the ZMP at rest where
    # the reset put it (under the CoM), i.e. a LIP at rest stays at rest
    out = planner.step(PlannerObservation(np.array([0.3, 0.1]), np.zeros(2), stamp=4.98),
                       VelocityReference(), 5.0)
    assert out.message == ''
    assert np.allclose(out.com_position[:2], [0.3, 0.1], atol=1e-4)


def _pieces_of_the_whole_timeline(history, t_from, t_to):
    """Reference: every piece of the history's whole timeline, clipped to [t_from, t_to]."""
    ticks = list(history._ticks)
    rest = np.zeros(2)
    timeline = [(-math.inf, ticks[0][0] if ticks else math.inf, rest)]
    for j, (t_j, _, u_j) in enumerate(ticks):
        t_next = ticks[j + 1][0] if j + 1 < len(ticks) else math.inf
        ramp_end = min(t_j + history.period, t_next)
        timeline += [(t_j, ramp_end, u_j), (ramp_end, t_next, rest)]
    return [(min(b, t_to) - max(a, t_from), u) for a, b, u in timeline
            if min(b, t_to) - max(a, t_from) > 1e-12]


def test_the_pieces_are_those_of_the_whole_timeline():
    """pieces() walks only the ticks that can overlap the interval: the same pieces, bit for
    bit, as the whole timeline gives, for stamps before, inside and after the history."""
    rng = np.random.default_rng(0)
    for _ in range(500):
        history = ZmpHistory(0.01, 10)
        t = 0.0
        for _ in range(int(rng.integers(0, 15))):
            t += float(rng.choice([0.005, 0.01, 0.013, 0.02]))
            history.record(t, rng.normal(size=2), rng.normal(size=2))
        t_from = float(rng.uniform(-0.05, t + 0.05))
        t_to = t_from + float(rng.uniform(0.0, 0.06))
        got = history.pieces(t_from, t_to)
        expected = _pieces_of_the_whole_timeline(history, t_from, t_to)
        assert len(got) == len(expected)
        for (h, u), (h_ref, u_ref) in zip(got, expected):
            assert h == h_ref and np.array_equal(u, u_ref)
