"""The planner's disturbance feedback (feedback_mode 'disturbance') and its velocity limits."""

import math

import numpy as np
import pytest

from ismpc_core.errors import ConfigError
from ismpc_core.planner import GaitPlanner, GaitPlannerConfig
from ismpc_core.types import PlannerObservation, VelocityReference

DT = 0.01
WALK = VelocityReference(0.08)
DISTURBANCE = dict(feedback_mode='disturbance', state_feedback_position=0.5,
                   state_feedback_velocity=0.5, feedback_delay=0.03,
                   feedback_deadband_position=0.003, feedback_deadband_velocity=0.1)
OFF = dict(state_feedback_position=0.0, state_feedback_velocity=0.0)


def _walk(config, ticks, measure, start=0, offsets=None):
    """Run the planner `ticks` ticks; measure(k, lagged_output) -> (com, vel) observed.
    `offsets`: a list that gets each tick's fed-back CoM offset e_k (position row)."""
    planner = GaitPlanner(config)
    planner.reset(0.0, np.zeros(2))
    outputs = []
    for k in range(start, start + ticks):
        # the output of tick k - 4 holds the planned CoM of tick k - 3
        lagged = outputs[-4] if len(outputs) >= 4 else None
        com, vel = measure(k, lagged)
        outputs.append(planner.step(PlannerObservation(com, vel), WALK, k * DT))
        if offsets is not None:
            offsets.append(planner.feedback.offset[0].copy())
    return outputs


def _follow(offset_from=None, offset=(0.0, 0.0)):
    """A robot that tracks com_ref three ticks late, displaced by `offset` from tick k."""
    def measure(k, lagged):
        if lagged is None:
            return np.zeros(2), np.zeros(2)
        extra = np.asarray(offset) if offset_from is not None and k >= offset_from else np.zeros(2)
        return lagged.com_position[:2] + extra, lagged.com_velocity[:2]
    return measure


def test_a_deviation_inside_the_dead_band_plans_as_without_feedback():
    on = _walk(GaitPlannerConfig(**DISTURBANCE), 120, _follow(60, np.array([0.0, 0.002])))
    off = _walk(GaitPlannerConfig(**OFF), 120, _follow(60, np.array([0.0, 0.002])))
    for a, b in zip(on, off):
        np.testing.assert_array_equal(a.com_position, b.com_position)
        assert [f.position.tolist() for f in a.footsteps] == \
            [f.position.tolist() for f in b.footsteps]


def test_a_lasting_displacement_moves_the_footsteps_but_not_the_tracked_reference():
    # 10 mm sideways from tick 60 on, as a tilted robot would be: the plan starts from the
    # displaced CoM (gain 0.5 x (10 - 3) mm), the reference the controller tracks does not
    # chase it (it would push the robot further out), and the displacement is not integrated
    config = GaitPlannerConfig(**DISTURBANCE)
    shift = np.array([0.0, 0.01])
    offsets = []
    on = _walk(config, 110, _follow(60, shift), offsets=offsets)
    off = _walk(config, 110, _follow())
    expected = 0.5 * (0.01 - 0.003)
    k = 60  # the first tick that sees the displacement
    np.testing.assert_allclose(offsets[k][1], expected, atol=2e-3)
    # the QP planned from the displaced CoM; the CoM the controller is to follow over the
    # horizon (walk/com_prediction) is that plan minus the offset, as the reference is
    assert abs(on[k].com_prediction[0, 1] - off[k].com_prediction[0, 1]) < 2e-3
    moved = max(abs(a.footsteps[1].position[1] - b.footsteps[1].position[1])
                for a, b in zip(on[61:90], off[61:90]))
    assert moved > 0.003
    # the tracked reference differs from the undisturbed one by the plan's reaction only,
    # never by the accumulated displacement
    drift = max(abs(a.com_position[1] - b.com_position[1]) for a, b in zip(on, off))
    assert drift < 0.01


def _states_with_and_without(config, extra_velocity, ticks=60):
    """The QP's start state at tick `ticks` of a robot that follows com_ref three ticks late,
    with and without `extra_velocity` [m/s] added to that tick's measured velocity (two
    planners walked alike: the walk is deterministic)."""
    states = []
    for extra in (np.zeros(2), np.asarray(extra_velocity)):
        planner = GaitPlanner(config)
        planner.reset(0.0, np.zeros(2))
        outputs = []
        for k in range(ticks):
            lagged = outputs[-4] if len(outputs) >= 4 else None
            com, vel = _follow()(k, lagged)
            outputs.append(planner.step(PlannerObservation(com, vel), WALK, k * DT))
        com, vel = _follow()(ticks, outputs[-4])
        state, _ = planner.feedback.state(PlannerObservation(com, vel + extra), ticks * DT)
        states.append(state)
    return states[0], states[1], planner.omega


def test_the_divergent_component_is_fed_back_alone():
    # a measured velocity 0.2 m/s above the planned one is a DCM 0.2 / omega ahead; gain 0.5
    # beyond a 10 mm dead band moves the planned DCM by 0.5 (0.2 / omega - 0.01) and leaves
    # the convergent component x - xdot / omega as planned
    config = GaitPlannerConfig(feedback_mode='disturbance', state_feedback_position=0.0,
                               state_feedback_velocity=0.0, state_feedback_dcm=0.5,
                               feedback_deadband_dcm=0.01, feedback_delay=0.03)
    plain, pushed, omega = _states_with_and_without(config, (0.0, 0.2))
    shift = pushed - plain
    expected = 0.5 * (0.2 / omega - 0.01)
    assert shift[0, 1] + shift[1, 1] / omega == pytest.approx(expected, rel=1e-9)
    assert shift[0, 1] - shift[1, 1] / omega == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_array_equal(shift[:, 0], 0.0)  # nothing along x
    # inside the dead band: nothing
    plain, small, _ = _states_with_and_without(config, (0.0, 0.9 * 0.01 * omega))
    np.testing.assert_array_equal(small, plain)


def test_the_paper_loop_is_unchanged_in_state_mode():
    config = GaitPlannerConfig()
    assert config.feedback_mode == 'state'
    planner = GaitPlanner(config)
    planner.reset(0.0, np.zeros(2))
    out = planner.step(PlannerObservation(np.array([0.0, 0.004]), np.zeros(2)), WALK, 0.0)
    out = planner.step(PlannerObservation(np.array([0.0, 0.004]), np.zeros(2)), WALK, DT)
    # gain 1: the QP starts from the measurement
    assert out.com_prediction[0, 1] == pytest.approx(0.004, abs=1e-3)


@pytest.mark.parametrize('field, value', [('feedback_mode', 'observer'),
                                          ('feedback_delay', -0.01),
                                          ('feedback_deadband_position', -1.0),
                                          ('state_feedback_dcm', 1.5),
                                          ('feedback_deadband_dcm', -0.01),
                                          ('max_backward_velocity', -0.1)])
def test_bad_feedback_settings_are_refused_naming_the_field(field, value):
    with pytest.raises(ConfigError, match=field):
        GaitPlannerConfig(**{field: value})


def test_backward_and_forward_velocities_saturate_separately():
    config = GaitPlannerConfig(max_forward_velocity=0.2, max_backward_velocity=0.15)
    planner = GaitPlanner(config)
    planner.reset(0.0, np.zeros(2))
    out = planner.step(PlannerObservation(np.zeros(2), np.zeros(2)), VelocityReference(-1.0), 0.0)
    assert out.reference.vx == pytest.approx(-0.15)
    out = planner.step(PlannerObservation(np.zeros(2), np.zeros(2)), VelocityReference(1.0), DT)
    assert out.reference.vx == pytest.approx(0.2)


def _turn_rate(config, heading, ticks=40):
    planner = GaitPlanner(config)
    planner.reset(0.0, np.zeros(2))
    out = None
    for k in range(ticks):
        out = planner.step(PlannerObservation(np.zeros(2), np.zeros(2), heading=heading), WALK,
                           k * DT)
    return out, planner


def test_a_heading_behind_the_command_turns_the_plan_back():
    config = GaitPlannerConfig(heading_feedback_gain=1.0)
    # walking straight from heading 0 (the reset's), measured 0.2 rad to the left: the plan
    # turns right, and the reported reference stays the command
    out, planner = _turn_rate(config, 0.2)
    assert out.reference == WALK
    assert planner.heading < -0.01
    _, straight = _turn_rate(config, 0.0)
    assert abs(straight.heading) < 1e-9
    _, unmeasured = _turn_rate(config, None)
    assert abs(unmeasured.heading) < 1e-9


def test_without_the_gain_the_measured_heading_is_ignored():
    _, planner = _turn_rate(GaitPlannerConfig(), 0.2)
    assert abs(planner.heading) < 1e-9


def test_a_non_finite_heading_is_reported_and_ignored():
    out, planner = _turn_rate(GaitPlannerConfig(heading_feedback_gain=1.0), float('nan'))
    assert 'heading not finite' in out.message
    assert abs(planner.heading) < 1e-9


def test_the_heading_error_is_averaged_over_a_gait_cycle():
    """The torso's yaw sways with every step: a sway at the gait period is not fed back (tick
    by tick it turned the planned footsteps one way and then the other), a lasting error is."""
    config = GaitPlannerConfig(heading_feedback_gain=1.0)
    cycle = 2.0 * config.step_duration  # [s]

    def turn_planned(heading_at):
        """Largest yaw spread of the planned footsteps of a tick over the last 150 ticks."""
        planner = GaitPlanner(config)
        planner.reset(0.0, np.zeros(2))
        spread = []
        for k in range(300):
            t = k * DT
            out = planner.step(PlannerObservation(np.zeros(2), np.zeros(2),
                                                  heading=heading_at(t)), WALK, t)
            spread.append(np.ptp([s.yaw for s in out.footsteps]))
        return max(spread[150:])

    # measured: 0 with the cycle's average, 0.021 rad fed back tick by tick; a lasting
    # 0.02 rad error turns the plan, 0.024 rad over the horizon's footsteps
    assert turn_planned(lambda t: 0.02 * math.sin(2.0 * math.pi * t / cycle + 1.0)) < 1e-3
    assert turn_planned(lambda t: 0.02) > 0.01
