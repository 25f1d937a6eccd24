"""Step timing adaptation (ismpc_core.timing; issue 29, item 1).

On the LIP with the robot's timing (0.25 s steps, 0.05 s double support, N = 50, as
test_iteration_cap.py), walking 0.08 m/s, a 0.1 s push from 3.95 s, mid left single support
(the right foot swings, landing at 4.1 s):

* a push the fixed timing does not recover (the walk falls or ends in FALLBACK / STOPPED) is
  recovered with the adaptation, every single support within [T_min, T_max] and one of them
  not the nominal 0.2 s (on this tree, by bisection to 1.2 N: towards the swing foot the fixed
  timing survives up to 17.5 N, adapted 23.8; away from it 12.5 and 16.2 N);
* an unpushed walk is the same, tick by tick, with the adaptation on and off;
* bad parameters are refused with ConfigError.

And the swing foot of a retimed step (ismpc_core.wholebody.swing.SwingTrajectory.retime, read
by the FootScheduler): no jump, bounded velocity, a landing at the new time at rest.
"""

from dataclasses import replace
import math
from pathlib import Path

import numpy as np
import pytest

from ismpc_core.errors import ConfigError
from ismpc_core.planner import GaitPlannerConfig
from ismpc_core.scenario import Command, Push, Scenario, load_scenario
from ismpc_core.sim.lip_walk import planner_config_for, run_lip_walk
from ismpc_core.timing import StepTiming
from ismpc_core.types import PlannedFootstep, PlannerStatus, Side, VelocityReference
from ismpc_core.wholebody.schedule import FootScheduler
from ismpc_core.wholebody.swing import SwingTrajectory

REPO = Path(__file__).resolve().parents[2]
ROBOT_TIMING = dict(step_duration=0.25, double_support_duration=0.05, horizon_duration=0.5,
                    velocity_average_samples=50, com_height=0.25)
NOMINAL_SINGLE = 0.2  # [s] 0.25 - 0.05
PUSH_START = 3.95  # [s] mid left single support of the walk below


def _config(adapt: bool, **overrides) -> GaitPlannerConfig:
    return GaitPlannerConfig(**ROBOT_TIMING, step_timing_adaptation=adapt, **overrides)


def _pushed_walk(force, adapt: bool):
    scenario = Scenario(duration=8.0, commands=(
        Command(0.0, VelocityReference()), Command(0.5, VelocityReference(0.08, 0.0, 0.0))),
        pushes=(Push(PUSH_START, tuple(force), 0.1),))
    return run_lip_walk(scenario, _config(adapt), snapshot_every=0)


def _recovered(log) -> bool:
    statuses = set(log.status.tolist())
    fell = float(np.max(np.linalg.norm(log.com - log.zmp, axis=1))) > 0.1
    return not fell and PlannerStatus.FALLBACK not in statuses and \
        PlannerStatus.STOPPED not in statuses


def _single_supports(log, config) -> list[float]:
    """Lift-off to touchdown of each step that landed after the start [s]."""
    touchdowns = [td for (_, _, _, _, td) in log.landed]
    return [b - a - config.double_support_duration
            for a, b in zip(touchdowns[1:], touchdowns[2:])]


@pytest.mark.parametrize('direction, force', [
    ('towards the swing foot', (0.0, -20.0, 0.0)),
    ('away from the swing foot', (0.0, 15.0, 0.0))])
def test_a_push_the_fixed_timing_does_not_recover_is_recovered_by_adapting_it(direction,
                                                                              force):
    fixed = _pushed_walk(force, adapt=False)
    assert not _recovered(fixed), f'{direction}: the fixed timing recovers this push'
    adapted = _pushed_walk(force, adapt=True)
    assert _recovered(adapted), f'{direction}: not recovered with the adaptation'
    config = _config(True)
    singles = _single_supports(adapted, config)
    assert all(config.single_support_min - 1e-9 <= s <= config.single_support_max + 1e-9
               for s in singles), singles
    changed = [s for s in singles if abs(s - NOMINAL_SINGLE) > 1e-6]
    assert changed, 'recovered without a timing change'
    # the walk goes on at the nominal timing after the adapted steps
    assert all(abs(s - NOMINAL_SINGLE) < 1e-6 for s in singles[-4:]), singles


@pytest.mark.parametrize('name', ['walk_and_stop', 'turn_in_place'])
def test_an_unpushed_walk_is_the_same_with_the_adaptation_on_and_off(name):
    scenario = load_scenario(REPO / 'config' / 'scenarios' / f'{name}.yaml')
    off = run_lip_walk(scenario, planner_config_for(scenario, _config(False)),
                       snapshot_every=0)
    on = run_lip_walk(scenario, planner_config_for(scenario, _config(True)), snapshot_every=0)
    for field in ('com', 'com_velocity', 'zmp', 'heading', 'status'):
        assert np.array_equal(getattr(off, field), getattr(on, field)), field
    assert off.landed == on.landed


@pytest.mark.parametrize('overrides', [
    dict(single_support_min=0.3, single_support_max=0.2),    # T_min > T_max
    dict(single_support_min=0.0),                            # T_min <= 0
    dict(single_support_min=-0.1),
    dict(timing_resolution=0.0),
    dict(single_support_min=0.25, step_timing_adaptation=True),  # nominal 0.2 below T_min
    dict(single_support_max=0.18, single_support_min=0.1, step_timing_adaptation=True),
])
def test_bad_timing_parameters_are_refused(overrides):
    values = dict(ROBOT_TIMING, **overrides)
    with pytest.raises(ConfigError):
        GaitPlannerConfig(**values)


def test_the_candidates_are_the_smallest_changes_first_within_the_bounds():
    config = _config(True, timing_resolution=0.02, single_support_min=0.15,
                     single_support_max=0.3, freeze_time=0.05)
    timing = StepTiming(config)
    # the last support landed at sample 100: lift-off at 105, the nominal touchdown at 125
    shifts = timing.candidates(110, 100, 0)
    assert shifts == [-2, 2, -4, 4, -5, 6, 8, 10]  # -5: T_min 0.15 s; 10: T_max 0.3 s
    # late in the step: the touchdown must stay more than freeze_time ahead of the tick
    assert min(timing.candidates(118, 100, 0)) == 118 + 5 + 1 - 125
    # from an adapted plan, the distances are from it
    assert timing.candidates(110, 100, 4)[:3] == [2, 6, 0]
    assert timing.candidates(119, 100, 0) == [2, 4, 6, 8, 10]  # too late to shorten
    assert all(timing.single_support(d) <= 0.3 + 1e-12 for d in timing.candidates(100, 100, 0))


def _max_speed(swing, t_from, t_to, n=4000) -> tuple[float, np.ndarray]:
    times = np.linspace(t_from, t_to, n)
    positions = np.array([swing.sample(t).position for t in times])
    speeds = [float(np.linalg.norm(swing.sample(t).linear_velocity)) for t in times]
    return max(speeds), positions


@pytest.mark.parametrize('new_touchdown', [0.15, 0.18, 0.25, 0.4])
def test_a_retimed_swing_goes_on_without_a_jump_and_lands_at_the_new_time(new_touchdown):
    swing = SwingTrajectory(np.zeros(3), 0.0, np.array([0.06, 0.03, 0.0]), 0.1, 0.0, 0.2, 0.02)
    now = 0.1
    retimed = swing.retime(now, new_touchdown)
    before, after = swing.sample(now), retimed.sample(now)
    assert np.allclose(before.position, after.position, atol=1e-12)
    # the velocity is continuous unless the touch-down is put off so far that it is capped
    if new_touchdown <= 0.25:
        assert np.allclose(before.linear_velocity, after.linear_velocity, atol=1e-9)
    speed, positions = _max_speed(retimed, now, new_touchdown + 0.02)
    # finite differences of the sampled positions: no step anywhere (a jump would show as
    # one step of the size of the path)
    steps = np.linalg.norm(np.diff(positions, axis=0), axis=1)
    dt = (new_touchdown + 0.02 - now) / (positions.shape[0] - 1)
    assert float(np.max(steps)) <= 1.01 * speed * dt + 1e-12
    # the speed bound: the time law's rate is at most 3 m (m = (1 - tau) / (T - t) the mean
    # rate of what is left; SwingTrajectory.phase), the path's s' at most 1.875 (the
    # quintic's at 1/2) and the bell's b' at most 3.08 (at tau = 0.211)
    left = 1.0 - retimed.phase(now)[0]
    bound = (np.hypot(0.06, 0.03) * 1.875 + 0.02 * 3.08) * 3.0 * left / (new_touchdown - now)
    assert speed <= bound
    landing = retimed.sample(new_touchdown)
    assert np.allclose(landing.position, [0.06, 0.03, 0.0], atol=1e-12)
    assert np.allclose(landing.linear_velocity, 0.0)
    assert np.allclose(retimed.sample(new_touchdown - 1e-4).position, [0.06, 0.03, 0.0],
                       atol=1e-4)
    taus = [retimed.phase(t)[0] for t in np.linspace(now, new_touchdown, 500)]
    assert all(b >= a - 1e-12 for a, b in zip(taus, taus[1:]))


def test_the_foot_scheduler_follows_a_touchdown_moved_during_the_swing_without_a_jump():
    def scheduler():
        feet = FootScheduler(apex_height=0.02)
        feet.reset(np.array([0.0, 0.05, 0.0]), 0.0, np.array([0.0, -0.05, 0.0]), 0.0)
        return feet

    left = PlannedFootstep(Side.LEFT, np.array([0.0, 0.05]), 0.0, -math.inf, math.inf)

    def plan(touchdown):
        return [left, PlannedFootstep(Side.RIGHT, np.array([0.05, -0.05]), 0.0, touchdown,
                                      math.inf)]
    adapted, fixed = scheduler(), scheduler()
    dt = 0.01
    previous, largest = None, 0.0
    for i in range(30):
        time = i * dt
        touchdown = 0.2 if time < 0.1 else 0.16   # the planner shortens the step at 0.1 s
        position = adapted.update(plan(touchdown), time)[0][Side.RIGHT].position
        reference = fixed.update(plan(0.2), time)[0][Side.RIGHT].position
        if time <= 0.1 + 1e-12:
            # up to the retiming, and at it, where the fixed swing is: no jump
            assert np.allclose(position, reference, atol=1e-12), time
        if previous is not None:
            largest = max(largest, float(np.linalg.norm(position - previous)))
        previous = position
        if time >= 0.16 - 1e-12:
            assert adapted.in_contact(Side.RIGHT)
            assert np.allclose(position, [0.05, -0.05, 0.0])
    # the time law's rate stays within 3 x the mean of what is left (half the path in
    # 0.06 s), the path's s' within 1.875, the bell's within 3.08: a jump (to the straight
    # law of the new timing: 8 mm at once, on top of the motion) would exceed this
    bound = (0.05 * 1.875 + 0.02 * 3.08) * 3.0 * 0.5 / 0.06 * dt
    assert largest < bound
    # (without the retiming the swing's straight law jumps at 0.1 s: s(0.5) -> s(0.625))


def test_the_adaptation_is_off_by_default():
    assert GaitPlannerConfig().step_timing_adaptation is False
    config = replace(GaitPlannerConfig(**ROBOT_TIMING), step_timing_adaptation=True)
    assert config.single_support_min <= NOMINAL_SINGLE <= config.single_support_max
