"""benchmarks/push_bounds.py: the largest push a LIP with the robot's sole, box and schedule
captures (issue 29, item 5). Its interval algebra against a closed form, a forward simulation
of the LIP with the force on the CoM, and the properties the bound must have."""

import importlib.util
import json
import math
from pathlib import Path

import numpy as np
import pytest

from ismpc_sim_bridge.model import table

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope='module')
def pb():
    spec = importlib.util.spec_from_file_location('push_bounds',
                                                  REPO / 'benchmarks' / 'push_bounds.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope='module')
def config(pb):
    return pb.planner_config()


def test_the_geometry_is_the_sim_models_and_the_planners(pb, config):
    assert pb.SOLE_FRONT_IN_ANKLE == table.SOLE_FRONT_IN_ANKLE
    assert pb.SOLE_BACK_IN_ANKLE == table.SOLE_BACK_IN_ANKLE
    assert pb.SOLE_OUTER_IN_ANKLE == table.SOLE_OUTER_IN_ANKLE
    assert pb.SOLE_INNER_IN_ANKLE == table.SOLE_INNER_IN_ANKLE
    m = pb.Model(config)
    lo, hi, ankle = m.sole[0, 1]
    assert hi - lo == pytest.approx(config.sole_length)
    assert ankle == pytest.approx(-0.030)
    lo, hi, ankle_left = m.sole[1, 1]
    assert hi - lo == pytest.approx(config.sole_width)
    assert ankle_left == pytest.approx(-0.00562) and m.sole[1, -1][2] == pytest.approx(0.00562)
    # 3.02 N m over the 52 N weight: 58 mm ahead of the ankle, +28 mm of the sole centre
    limited = pb.Model(config, ankle_limit=True)
    assert limited.single(0, 1) == pytest.approx((-0.080, -0.030 + 3.02 / (5.305 * 9.81)))
    assert limited.single(1, 1) == m.single(1, 1)  # the ankle roll never binds
    assert (config.com_height, config.step_duration, config.double_support_duration) == \
        (0.25, 0.25, 0.05)


def test_the_nominal_dcm_is_periodic(pb, config):
    """One step of the LIP's DCM from the nominal state (the ZMP on the sole centre, then
    moving to the next one in double support) ends on the mirrored state of the next foot."""
    m = pb.Model(config)
    xi = m.nominal_dcm('left_single') + np.array([0.0, config.foot_separation / 2.0])
    step = np.array([pb.WALK_SPEED * config.step_duration, -config.foot_separation])
    left, right = np.array([0.0, config.foot_separation / 2.0]), None
    right = left + step
    dt, t, elapsed = 1e-5, 0.0, pb.PHASES['left_single'][0]
    # rest of the left single support, the double support to the right foot, then its single
    # support up to the same elapsed time
    for duration, zmp in ((m.ss - elapsed, lambda t: left),
                          (m.ds, lambda t: left + (right - left) * t / m.ds),
                          (elapsed, lambda t: right)):
        n = int(round(duration / dt))
        for i in range(n):
            xi = xi + dt * m.omega * (xi - zmp((i + 0.5) * dt))
        t += duration
    relative = xi - right
    expected = m.nominal_dcm('right_single')
    assert relative == pytest.approx(expected, abs=2e-4)
    assert m.nominal_dcm('right_single') == pytest.approx(
        m.nominal_dcm('left_single') * np.array([1.0, -1.0]))


def _one_step_force(pb, config, model, impulse=False):
    """The closed form of a forward push in left single support, fixed timing, one step: the
    DCM at the touchdown at most the hull's front edge, the new sole (d = 0.08 m ahead) its toe.
    With the ankle limit the CoP on the sole ahead of the ankle is the single-support hi, but
    in double support two ankles share the weight: the most forward CoP has the new sole
    loaded f* = tau / (toe - ankle) (its ankle saturated, the CoP on its toe) and the rest
    on the old sole's toe (its ankle below the limit):
    W p = f* (d + toe) + (W - f*) toe, as the old sole cannot saturate too (2 f* > W)."""
    omega, m = model.omega, model.mass
    t1 = model.ss - pb.PHASES['left_single'][0]
    hi = model.single(0, 1)[1]
    d, toe = config.step_length_forward, 0.08
    reach = d + toe  # the new toe, relative to the support foot
    if math.isfinite(model.torque[0]):
        f = model.torque[0] / (toe + 0.030)
        assert 2.0 * f > model.weight
        reach = (f * (d + toe) + (model.weight - f) * toe) / model.weight
    r0 = model.nominal_dcm('left_single')[0]
    e1 = math.exp(omega * t1)
    room = reach - hi - (r0 - hi) * e1
    if impulse:  # an impulse J moves the DCM by J / (m omega) at once
        return m * omega * room / e1
    d = model.push_duration
    return m * omega ** 2 * room / (e1 - math.exp(omega * (t1 - d)))


@pytest.mark.parametrize('ankle_limit', [False, True])
def test_one_step_bound_is_the_closed_form(pb, config, monkeypatch, ankle_limit):
    monkeypatch.setattr(pb, 'STEPS', 1)
    model = pb.Model(config, ankle_limit=ankle_limit)
    force, _ = pb.bound(model, 'forward', 'left_single', None, tolerance=0.01)
    assert force == pytest.approx(_one_step_force(pb, config, model), abs=0.02)


def test_a_short_push_is_an_impulse(pb, config, monkeypatch):
    monkeypatch.setattr(pb, 'STEPS', 1)
    short = pb.Model(config, push_duration=1e-4)
    force, _ = pb.bound(short, 'forward', 'left_single', None, high=1e6, tolerance=0.1)
    impulse = _one_step_force(pb, config, short, impulse=True)
    assert force * 1e-4 == pytest.approx(impulse, rel=1e-3)
    # and the 0.1 s push needs more impulse than the instantaneous one (it acts later)
    long, _ = pb.bound(pb.Model(config), 'forward', 'left_single', None, tolerance=0.01)
    assert long * 0.1 > impulse * 1.05


CELLS = [(phase, direction) for phase in ('left_single', 'double')
         for direction in ('away_from_swing', 'toward_swing', 'forward', 'backward')]


@pytest.mark.parametrize('phase, direction', CELLS)
def test_shorter_steps_never_lower_the_bound_and_the_ankle_never_raises_it(
        pb, config, monkeypatch, phase, direction):
    # a 0.05 s grid: the T_min 0.10 grid holds the 0.15 one, both hold the fixed schedule
    monkeypatch.setattr(pb, 'TIMING_GRID', 0.05)
    forces = {}
    for limit in (False, True):
        model = pb.Model(config, ankle_limit=limit)
        for t_min in (None, 0.15, 0.10):
            forces[t_min, limit] = pb.bound(model, direction, phase, t_min, t_max=0.3,
                                            tolerance=0.1)[0]
    for limit in (False, True):
        assert forces[None, limit] <= forces[0.15, limit] + 0.1
        assert forces[0.15, limit] <= forces[0.10, limit] + 0.1
    for t_min in (None, 0.15, 0.10):
        assert forces[t_min, True] <= forces[t_min, False] + 0.1
        if direction == 'forward':  # the toe is out of the ankle's reach
            assert forces[t_min, True] < forces[t_min, False] - 5.0
        if direction != 'forward':  # the heel is within it; laterally the roll never binds
            assert forces[t_min, True] == pytest.approx(forces[t_min, False], abs=0.1)
    assert forces[None, False] > 20.0


@pytest.mark.parametrize('phase, direction, ankle_limit, t_min', [
    ('left_single', 'forward', False, None), ('left_single', 'forward', True, None),
    ('left_single', 'away_from_swing', False, None), ('right_single', 'toward_swing', False, None),
    ('double', 'backward', False, None), ('double', 'forward', True, None),
    ('left_single', 'backward', False, 0.10), ('double', 'toward_swing', False, 0.10)])
def test_the_forward_simulation_captures_below_the_bound_and_not_above(
        pb, config, monkeypatch, phase, direction, ankle_limit, t_min):
    """The LIP integrated with the force on the CoM (not the DCM algebra) under the bound's
    extreme policy, on the timing that captures at the bound."""
    monkeypatch.setattr(pb, 'TIMING_GRID', 0.05)
    model = pb.Model(config, ankle_limit=ankle_limit)
    force, timing = pb.bound(model, direction, phase, t_min, t_max=0.3, tolerance=0.02)
    assert pb.simulate(model, direction, phase, 0.97 * force, timing)
    assert not pb.simulate(model, direction, phase, 1.03 * force, timing)
    assert np.all(pb.capturable(model, direction, phase, 0.97 * force, [np.array([v])
                                                                         for v in timing]))


def test_what_t_min_bounds(pb, config):
    """T_min bounds the whole single support (0.05 s of it gone at the push in the single
    support cells) or, issue 29's figures, what remains of it from the push."""
    model = pb.Model(config)
    fixed = pb.timings(model, 'left_single', None)
    assert [float(v[0]) for v in fixed] == pytest.approx([0.15, 0.2, 0.2])
    assert [float(v[0]) for v in pb.timings(model, 'left_single', None, first_from='push')] \
        == pytest.approx([0.15, 0.2, 0.2])
    assert float(np.min(pb.timings(model, 'left_single', 0.10)[0])) == pytest.approx(0.05)
    assert float(np.min(pb.timings(model, 'left_single', 0.10, first_from='push')[0])) == \
        pytest.approx(0.10)
    assert float(np.min(pb.timings(model, 'double', 0.15)[0])) == 0.0


def test_capture_is_an_interval_of_the_force(pb, config):
    model = pb.Model(config)
    durations = pb.timings(model, 'double', None)
    force, _ = pb.bound(model, 'forward', 'double', None, tolerance=0.01)
    for f in np.linspace(0.0, 2.0 * force, 41):
        assert bool(np.any(pb.capturable(model, 'forward', 'double', f, durations))) == \
            (f <= force + 0.01), f


def test_a_frozen_first_landing_lowers_the_double_support_bound_alone(pb, config):
    """The first footstep lands 0.025 s after the push starts in `double`, within the
    planner's freeze_time: held at its nominal place, the push away from the swing foot
    (toward the landing one) loses most; the single-support cells (0.15 s) are unchanged."""
    frozen = pb.Model(config, first_landing='frozen')
    free = pb.Model(config)
    assert pb.bound(frozen, 'away_from_swing', 'double', None)[0] < \
        pb.bound(free, 'away_from_swing', 'double', None)[0] - 5.0
    for direction in pb.DIRECTIONS:
        assert pb.bound(frozen, direction, 'left_single', None)[0] == \
            pb.bound(free, direction, 'left_single', None)[0]


def test_measured_margins_from_robot_limits_json(pb, tmp_path):
    path = tmp_path / 'limits.json'
    path.write_text(json.dumps({'push': {
        'double/forward/on': {'force': 18.0, 'fall_force': 20.25, 'diagnosis': None},
        'double/forward/off': {'force': 20.25, 'fall_force': 22.5, 'diagnosis': None}},
        'speed': {}}))
    assert pb.measured_table(str(path)) == {('double', 'forward'): (18.0, 20.25)}
    assert pb.measured_table(None) == pb.MEASURED and len(pb.MEASURED) == 12
    with pytest.raises(ValueError, match='first_landing'):
        pb.Model(pb.planner_config(), first_landing='late')
