"""The plan follows the robot: re-planning from a diverged state, re-anchoring the support on
the measured feet, and planning on without an observation."""

import math

import numpy as np

from ismpc_core.planner import GaitPlanner, GaitPlannerConfig
from ismpc_core.types import MeasuredFeet, PlannerObservation, PlannerStatus, VelocityReference

DT = 0.01
WALK = VelocityReference(0.1)
ROBOT = dict(feedback_mode='disturbance', state_feedback_position=0.3,
             state_feedback_velocity=0.0, feedback_delay=0.03,
             feedback_deadband_position=0.003)


def _planner(**overrides):
    planner = GaitPlanner(GaitPlannerConfig(**{**ROBOT, **overrides}))
    planner.reset(0.0, np.zeros(2))
    return planner


def _walk(planner, ticks, observe, start=0):
    """`observe(k, outputs)` -> PlannerObservation or None, for `ticks` ticks."""
    outputs = []
    for k in range(start, start + ticks):
        outputs.append(planner.step(observe(k, outputs), WALK, k * DT))
    return outputs


def _tracking(displace_from=None, displacement=(0.0, 0.0), feet=None):
    """A robot three ticks behind the plan, displaced from tick `displace_from` on."""
    def observe(k, outputs):
        if len(outputs) < 4:
            return PlannerObservation(np.zeros(2), np.zeros(2))
        lagged = outputs[-4]
        extra = np.asarray(displacement) if displace_from is not None and k >= displace_from \
            else np.zeros(2)
        return PlannerObservation(lagged.com_position[:2] + extra, lagged.com_velocity[:2],
                                  feet=None if feet is None else feet(k, outputs))
    return observe


def _pushed(at: int, displacement):
    """A robot three ticks behind the plan, displaced at tick `at` (a push, a step cut short)
    and from then on behind whatever the plan says once the plan has taken it in."""
    track = _tracking(at, displacement)

    def observe(k, outputs):
        observation = track(k, outputs)
        if any('measured state' in o.message for o in outputs[at:]):
            taken = next(i for i in range(at, len(outputs))
                         if 'measured state' in outputs[i].message)
            if len(outputs) - 4 >= taken:  # the lagged plan already holds the displacement
                lagged = outputs[-4]
                return PlannerObservation(lagged.com_position[:2], lagged.com_velocity[:2])
        return observation
    return observe


def test_a_diverged_robot_is_planned_from_and_the_tick_is_not_ok():
    planner = _planner(replan_divergence=0.03)
    outputs = _walk(planner, 150, _pushed(100, (0.0, 0.05)))
    assert all(o.status is PlannerStatus.OK for o in outputs[40:100])
    jump = outputs[100]
    assert jump.com_divergence > 0.03
    assert jump.status is not PlannerStatus.OK
    assert 'planned from the measured state' in jump.message
    # planned from where the robot is: the CoM reference moves by the displacement at once,
    # and the plan then describes the robot again (no more re-plans, small divergence)
    assert jump.com_position[1] - outputs[99].com_position[1] > 0.04
    assert all('measured state' not in o.message for o in outputs[110:])
    assert max(o.com_divergence for o in outputs[110:]) < 0.01


def test_below_the_bound_or_without_it_the_feedback_filters_as_before():
    with_bound = _walk(_planner(replan_divergence=0.03), 150, _tracking(100, (0.0, 0.02)))
    without = _walk(_planner(), 150, _tracking(100, (0.0, 0.02)))
    for a, b in zip(with_bound, without):
        np.testing.assert_array_equal(a.com_position, b.com_position)
        assert a.status == b.status
    big = _walk(_planner(), 150, _tracking(100, (0.0, 0.05)))
    assert all('measured state' not in o.message for o in big)  # 0 = never re-plan


def _feet_where_planned(shift_side=None, shift=(0.0, 0.0)):
    """Measured feet: each foot where the plan's last footstep of that side is (both in
    contact), one side moved by `shift` (a step that went elsewhere)."""
    def feet(k, outputs):
        if not outputs:
            return None
        soles = {}
        for step in outputs[-1].footsteps:
            if step.touchdown <= k * DT and step.side not in soles:
                soles[step.side] = (*step.position[:2], step.yaw)
        if len(soles) < 2:
            return None
        soles = {side: (x + (shift[0] if side == shift_side else 0.0),
                        y + (shift[1] if side == shift_side else 0.0), yaw)
                 for side, (x, y, yaw) in soles.items()}
        return MeasuredFeet(soles[0], soles[1], True, True)
    return feet


def test_the_support_is_re_anchored_on_the_measured_foot():
    planned = _walk(_planner(), 120, _tracking())
    feet = _walk(_planner(anchor_distance=0.15), 120, _tracking(feet=_feet_where_planned()))
    # feet where the plan put them: the same walk, no note
    assert all('re-anchored' not in o.message for o in feet)
    assert abs(feet[-1].footsteps[0].position[0] - planned[-1].footsteps[0].position[0]) < 1e-3
    # the left foot measured 4 cm behind where the plan has it: once it is the support, the
    # plan takes it, says so, and the next footsteps start from it
    moved = _walk(_planner(anchor_distance=0.15), 120,
                  _tracking(feet=_feet_where_planned(0, (-0.04, 0.0))))
    # 0 (the default): measured feet are not taken
    ignored = _walk(_planner(), 120, _tracking(feet=_feet_where_planned(0, (-0.04, 0.0))))
    assert all('re-anchored' not in o.message for o in ignored)
    notes = [o for o in moved if 're-anchored the left' in o.message]
    assert notes and all(o.status is not PlannerStatus.OK for o in notes)
    assert notes[0].support_divergence > 0.03
    left = [s for s in moved[-1].footsteps if int(s.side) == 0]
    left_planned = [s for s in planned[-1].footsteps if int(s.side) == 0]
    assert left[0].position[0] < left_planned[0].position[0] - 0.01


def test_a_measured_foot_far_from_the_plan_is_a_glitch_and_not_taken():
    far = _walk(_planner(anchor_distance=0.15), 120,
                _tracking(feet=_feet_where_planned(0, (0.5, 0.0))))
    plain = _walk(_planner(), 120, _tracking())
    assert all('re-anchored' not in o.message for o in far)
    np.testing.assert_allclose(far[-1].footsteps[0].position, plain[-1].footsteps[0].position)


def test_without_an_observation_the_plan_goes_on_from_its_own_prediction():
    planner = _planner()
    seen = _walk(planner, 80, _tracking())
    blind = [planner.step(None, WALK, k * DT) for k in range(80, 110)]
    assert all(o.status is PlannerStatus.OK for o in blind)
    assert all('no observation' in o.message for o in blind)
    # the CoM goes on along the walk, continuously
    xs = [o.com_position[0] for o in seen[-5:] + blind]
    assert all(0.0 < b - a < 0.1 * DT * 3 for a, b in zip(xs, xs[1:]))
    assert all(math.isfinite(v) for o in blind for v in o.com_position)
