"""ismpc_core.command: the saturation, timeout and rate limit of the walking command."""

import math

import pytest

from ismpc_core.command import (
    CommandLimits,
    CommandShaper,
    ReadyGate,
    approach,
    norm,
    saturate,
)
from ismpc_core.types import VelocityReference as V

hypothesis = pytest.importorskip('hypothesis')
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

ROBOT = dict(max_forward=0.2, max_backward=0.15, max_lateral=0.1, max_yaw_rate=0.6)
finite = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)
commands = st.builds(V, finite, finite, finite)
exponents = st.sampled_from([0.0, 1.0, 2.0, 6.0, 40.0])


def _t(v):
    return (v.vx, v.vy, v.wz)


def _ratios(v, limits):
    return (v.vx / (limits.max_forward if v.vx >= 0 else limits.max_backward),
            v.vy / limits.max_lateral, v.wz / limits.max_yaw_rate)


def test_a_saturated_single_axis_is_the_planner_limit_whatever_the_exponent():
    for p in (0.0, 1.0, 6.0):
        limits = CommandLimits(**ROBOT, exponent=p)
        assert saturate(V(100.0), limits) == V(0.2, 0.0, 0.0)
        assert saturate(V(-100.0), limits) == V(-0.15, 0.0, 0.0)
        assert saturate(V(0.0, -3.0), limits) == V(0.0, -0.1, 0.0)
        assert saturate(V(0.0, 0.0, 1e300), limits) == V(0.0, 0.0, 0.6)


def test_the_corners_are_scaled_onto_the_p_sphere_and_80_percent_passes():
    limits = CommandLimits(**ROBOT, exponent=6.0)
    out = saturate(V(100.0, 100.0, 0.0), limits)
    # full forward and full sideways: r = (1, 1, 0) / ||(1, 1, 0)||_6 = 0.891 (1, 1, 0)
    assert _ratios(out, limits) == pytest.approx((2 ** (-1 / 6), 2 ** (-1 / 6), 0.0))
    inside = saturate(V(0.1, 0.1, 0.0), limits)  # r = (0.5, 1): scaled, direction kept
    r = _ratios(inside, limits)
    assert r[1] == pytest.approx(1.0 / (1.0 + 0.5 ** 6) ** (1 / 6))
    assert r[0] == pytest.approx(0.5 * r[1])
    corner = saturate(V(0.2, 0.1, 0.6), limits)
    assert _ratios(corner, limits) == pytest.approx((3 ** (-1 / 6),) * 3)  # 0.833 each
    eighty = V(0.16, 0.08, 0.48)
    assert saturate(eighty, limits) == eighty  # ||r||_6 = 0.961: unchanged
    # off: each component clipped alone (the planner's box)
    assert saturate(V(100.0, 100.0, -100.0), CommandLimits(**ROBOT, exponent=0.0)) == \
        V(0.2, 0.1, -0.6)


def test_a_zero_limit_disables_its_axis():
    limits = CommandLimits(0.2, 0.15, 0.0, 0.6)
    assert saturate(V(0.1, 0.05, 0.2), limits) == V(0.1, 0.0, 0.2)
    assert saturate(V(0.0, 5.0, 0.0), limits) == V(0.0, 0.0, 0.0)


@settings(max_examples=400, deadline=None)
@given(commands, exponents)
def test_saturation_stays_in_the_box_and_the_p_ball_and_keeps_the_direction(command, p):
    limits = CommandLimits(**ROBOT, exponent=p)
    out = saturate(command, limits)
    assert -0.15 <= out.vx <= 0.2 and abs(out.vy) <= 0.1 and abs(out.wz) <= 0.6
    assert _t(saturate(out, limits)) == pytest.approx(_t(out), abs=1e-15)  # idempotent
    if p > 0.0:
        r = _ratios(out, limits)
        assert sum(abs(x) ** p for x in r) ** (1 / p) <= 1.0 + 1e-12
        # a non-negative multiple of the command clipped to the box
        clipped = saturate(command, CommandLimits(**ROBOT, exponent=0.0))
        values, given_ = (out.vx, out.vy, out.wz), (clipped.vx, clipped.vy, clipped.wz)
        scale = max(abs(v) for v in values) / max(max(abs(g) for g in given_), 1e-300)
        assert values == pytest.approx(tuple(scale * g for g in given_), rel=1e-9, abs=1e-12)


def test_non_finite_commands_raise():
    limits = CommandLimits(**ROBOT)
    for bad in (V(math.nan), V(0.0, math.inf), V(0.0, 0.0, -math.inf)):
        with pytest.raises(ValueError, match='not finite'):
            saturate(bad, limits)


@pytest.mark.parametrize('kwargs', [dict(exponent=0.5), dict(exponent=math.inf),
                                    dict(linear_acceleration=0.0),
                                    dict(angular_deceleration=-1.0),
                                    dict(linear_deceleration=math.nan)])
def test_bad_limits_are_refused(kwargs):
    with pytest.raises(ValueError):
        CommandLimits(**ROBOT, **kwargs)
    with pytest.raises(ValueError):
        CommandLimits(math.nan, 0.1, 0.1, 0.1)


def test_approach_accelerates_decelerates_and_reverses_at_its_rates():
    assert approach(0.0, 0.2, 0.5, 1.0, 0.1) == pytest.approx(0.05)
    assert approach(0.2, 0.0, 0.5, 1.0, 0.1) == pytest.approx(0.1)
    assert approach(0.2, 0.1, 0.5, 1.0, 1.0) == 0.1
    # reversal: 0.1 s to decelerate from 0.1 to 0, then 0.1 s accelerating to -0.05
    assert approach(0.1, -0.15, 0.5, 1.0, 0.2) == pytest.approx(-0.05)
    assert approach(0.1, -0.15, 0.5, 1.0, 0.05) == pytest.approx(0.05)
    assert approach(0.1, 0.3, math.inf, math.inf, 1e-9) == 0.3
    assert approach(0.1, 0.3, 0.5, 0.5, 0.0) == 0.1
    assert approach(0.1, -0.3, math.inf, math.inf, 0.0) == -0.3  # a step needs no time
    assert approach(0.1, -0.3, 0.5, math.inf, 0.0) == 0.0


@settings(max_examples=400, deadline=None)
@given(st.floats(-1, 1), st.floats(-1, 1), st.floats(0.01, 10), st.floats(0.01, 10),
       st.floats(0, 1))
def test_approach_moves_towards_the_target_within_its_rates(current, target, a, d, dt):
    out = approach(current, target, a, d, dt)
    assert min(current, target) - 1e-12 <= out <= max(current, target) + 1e-12  # no overshoot
    assert abs(out - current) <= max(a, d) * dt + 1e-12
    if abs(target - current) <= min(a, d) * dt * 0.5:
        assert out == target
    # |u| never grows faster than a, never shrinks faster than d
    if current * out >= 0.0:
        change = abs(out) - abs(current)
        assert change <= a * dt + 1e-12 and -change <= d * dt + 1e-12


def _shaper(**kwargs):
    rates = dict(linear_acceleration=0.5, linear_deceleration=1.0, angular_acceleration=1.5,
                 angular_deceleration=3.0)
    rates.update(kwargs)
    return CommandShaper(CommandLimits(**ROBOT, **rates), timeout=0.5)


def test_a_step_from_standing_ramps_to_the_saturated_command():
    shaper = _shaper(exponent=0.0)
    shaper.update(0.0)
    refs = []
    for k in range(1, 61):
        if k % 5 == 1:  # a teleop at 20 Hz
            assert shaper.receive(V(100.0, 0.0, -100.0), 0.01 * (k - 1)) == ''
        refs.append(shaper.update(0.01 * k))
    # vx at 0.5 m/s^2 reaches 0.2 after 0.4 s; wz at 1.5 rad/s^2 reaches -0.6 after 0.4 s
    assert refs[19].vx == pytest.approx(0.1) and refs[19].wz == pytest.approx(-0.3)
    assert _t(refs[39]) == pytest.approx((0.2, 0.0, -0.6))
    assert refs[59] == V(0.2, 0.0, -0.6)


def test_the_timeout_zeroes_the_reference_at_once_a_zero_command_decelerates():
    shaper = _shaper()
    assert shaper.update(0.0) == V()  # nothing received yet: zero
    for k in range(11):
        shaper.receive(V(0.2), 0.1 * k)
        shaper.update(0.1 * k)
    assert shaper.update(1.0) == V(0.2)  # the last command at 1.0 s
    assert shaper.update(1.5) == V(0.2)  # exactly the timeout: still the command
    assert not shaper.timed_out(1.5) and shaper.timed_out(1.5 + 1e-6)
    assert shaper.update(1.51) == V()    # beyond it: zero at once
    shaper.receive(V(0.2), 1.6)           # the teleop is back: ramped from its arrival
    assert shaper.update(1.7).vx == pytest.approx(0.05)
    for k in range(1, 10):
        shaper.receive(V(0.2), 1.7 + 0.1 * k)
        shaper.update(1.7 + 0.1 * k)
    assert shaper.reference == V(0.2)
    # a zero command is a stop at the deceleration limit: 1 m/s^2, 0.2 s
    shaper.receive(V(), 2.6)
    assert shaper.update(2.7).vx == pytest.approx(0.1)
    assert shaper.update(2.81).vx == 0.0


def test_refused_commands_do_not_refresh_the_timeout():
    shaper = _shaper()
    shaper.update(0.0)
    shaper.receive(V(0.1), 0.0)
    for k in range(1, 20):
        assert 'not finite' in shaper.receive(V(math.nan), 0.1 * k)
        shaper.update(0.1 * k)
    assert shaper.target == V(0.1) and shaper.timed_out(1.0)
    assert shaper.update(1.0) == V()


def test_a_clock_jump_back_makes_the_command_stale():
    shaper = _shaper()
    shaper.update(5.0)
    shaper.receive(V(0.2), 5.0)
    assert shaper.update(5.2).vx == pytest.approx(0.1)
    assert shaper.timed_out(1.0)
    assert shaper.update(1.0) == V()  # a stop
    shaper.receive(V(0.2), 1.1)
    assert shaper.update(1.2).vx == pytest.approx(0.05)  # ramped from the arrival


def test_reset_restarts_the_reference_from_rest():
    shaper = _shaper()
    shaper.update(0.0)
    shaper.receive(V(0.2), 0.0)
    shaper.update(1.0)
    shaper.receive(V(0.2), 1.0)
    shaper.reset()
    assert shaper.update(1.0) == V()
    assert shaper.update(1.2).vx == pytest.approx(0.1)


def test_configure_applies_new_limits_and_timeout():
    shaper = _shaper()
    shaper.receive(V(0.2, 0.1, 0.6), 0.0)
    shaper.configure(limits=CommandLimits(**ROBOT, exponent=6.0), timeout=0.0)
    assert _t(shaper.target) == pytest.approx((0.2 * 3 ** (-1 / 6), 0.1 * 3 ** (-1 / 6),
                                               0.6 * 3 ** (-1 / 6)))
    assert not shaper.timed_out(1e6)  # timeout 0: never


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.floats(0.0, 0.2), st.one_of(commands, st.none())), min_size=1,
                max_size=60))
def test_the_reference_never_changes_faster_than_the_limits(events):
    """Random arrivals and ticks: every update's change is within rate x elapsed time (but
    for a timeout's stop), and the reference is always within the saturation."""
    shaper = _shaper()
    t = 0.0
    previous = shaper.update(t)
    for gap, command in events:
        t += gap
        # timed out at some instant of (t - gap, t]: the reference may have stopped at once
        stopped = shaper.timed_out(t)
        if command is not None:
            shaper.receive(command, t)
        ref = shaper.update(t)
        if shaper.timed_out(t):
            assert ref == V()  # a timeout stops at once
        elif stopped:  # stopped, then a new command: from zero, within the rates
            assert abs(ref.vx) <= 1.0 * gap + 1e-12 and abs(ref.wz) <= 3.0 * gap + 1e-12
        else:
            assert abs(ref.vx - previous.vx) <= 1.0 * gap + 1e-12
            assert abs(ref.vy - previous.vy) <= 1.0 * gap + 1e-12
            assert abs(ref.wz - previous.wz) <= 3.0 * gap + 1e-12
        assert norm(ref, shaper.limits) <= 1.0 + 1e-12
        previous = ref
    # then a teleop holding one command: the reference gets there (the scaling of the growing
    # components never stalls it: when it is on the sphere, a shrinking one still has room)
    final = V(0.1, -0.05, 0.3)
    for k in range(1, 200):
        shaper.receive(final, t + 0.01 * k)
        ref = shaper.update(t + 0.01 * k)
    assert _t(ref) == pytest.approx(_t(saturate(final, shaper.limits)), abs=1e-12)


def test_between_two_walkable_commands_the_reference_stays_in_the_p_ball():
    """From sideways-and-turning r = (0, 1, 1) (saturated to 0.891 each) to full sideways: vy
    reaches 0.1 in 22 ms, wz takes 0.18 s to stop; ramped on their own, (0, 1, 0.8) on the
    way leaves the ball (||r||_6 up to 1.007). The growing vy is slowed instead."""
    shaper = _shaper(exponent=6.0)
    shaper.update(0.0)
    for k in range(10):
        shaper.receive(V(0.0, 0.1, 0.6), 0.1 * k)
        shaper.update(0.1 * k + 0.05)
    start = shaper.reference
    assert _t(start) == pytest.approx((0.0, 0.1 * 2 ** (-1 / 6), 0.6 * 2 ** (-1 / 6)))
    shaper.receive(V(0.0, 1.0, 0.0), 1.0)
    independent, sizes = [], []
    for k in range(1, 30):
        t = 1.0 + 0.01 * k
        independent.append(norm(V(0.0, approach(start.vy, 0.1, 0.5, 1.0, t - 0.95),
                                  approach(start.wz, 0.0, 1.5, 3.0, t - 0.95)), shaper.limits))
        sizes.append(norm(shaper.update(t), shaper.limits))
    assert max(independent) > 1.005  # what the check guards against
    assert max(sizes) <= 1.0 + 1e-12
    assert shaper.reference == V(0.0, 0.1, 0.0)


def test_a_hold_stands_the_reference_and_its_release_ramps_up_from_rest():
    shaper = _shaper(exponent=0.0)
    shaper.hold(True)
    refs = []
    for k in range(0, 101):
        t = 0.01 * k
        if k % 5 == 0:  # a teleop at 20 Hz, from t = 0
            assert shaper.receive(V(0.1, 0.0, 0.0), t) == ''
        if k == 50:
            shaper.hold(False)  # the robot stands at 0.5 s
        refs.append(shaper.update(t))
    assert all(r == V() for r in refs[:50])  # received, not walked on
    assert shaper.target == V(0.1, 0.0, 0.0)  # kept: the release ramps up towards it
    # released at 0.5 s: 0.5 m/s^2 from rest, 0.1 m/s at 0.7 s
    assert refs[60].vx == pytest.approx(0.05) and refs[70].vx == pytest.approx(0.1)
    # held again while walking: down at the deceleration limit (1 m/s^2), not at once
    shaper.hold(True)
    assert shaper.update(1.05).vx == pytest.approx(0.05)
    assert shaper.update(1.2) == V()


def test_the_ready_gate_says_the_wait_once_and_its_end_once():
    gate = ReadyGate(wait=True)
    assert not gate.ready and 'no walk/ready received yet' in gate.reason()
    said = [gate.change() for _ in range(3)]
    assert said[0] == gate.reason() and said[1:] == [None, None]
    gate.receive(False)
    assert 'walk/ready false' in gate.change() and gate.change() is None
    gate.receive(True)
    assert gate.ready and gate.reason() == '' and gate.change() == '' and gate.change() is None
    gate.receive(False)  # a fall, a reset: waiting again
    assert gate.change() == gate.reason() != ''
    not_waiting = ReadyGate(wait=False)  # the LIP plant: ready from the start, nothing said
    assert not_waiting.ready and not_waiting.reason() == '' and not_waiting.change() is None
