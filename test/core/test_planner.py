"""Gait planner (Sect. V): constraints, tracking, stopping, turning, pushes, failures."""

import dataclasses
import math

import numpy as np
import pytest

from ismpc_core.errors import ConfigError
from ismpc_core.lip import LipModel
from ismpc_core.planner import GaitPlanner, GaitPlannerConfig
from ismpc_core.scenario import Command, Push, Scenario
from ismpc_core.sim.lip_walk import run_lip_walk, velocity_windows, walk_metrics
from ismpc_core.solvers import SolverResult, SolveStatus
from ismpc_core.types import Phase, PlannerObservation, PlannerStatus, Side, VelocityReference

TOL = 2e-4  # [m] constraint tolerance: twice the planner's OSQP eps_abs = eps_rel = 1e-4
# footstep boxes: OSQP's relative tolerance applies to rows whose values are footstep positions
# (up to ~1 m), so they are met to a few 1e-4 m (0.5 mm against a 5 cm step-length bound)
TOL_KINEMATICS = 5e-4


def scenario(duration, *commands, pushes=()):
    return Scenario(duration=duration,
                    commands=tuple(Command(t, VelocityReference(*v)) for t, *v in commands),
                    pushes=tuple(pushes))


def assert_feasible(m):
    assert m['zmp_violation_max'] < TOL
    assert m['kinematic_violation_max'] < TOL_KINEMATICS
    assert m['rotation_violation_max'] < 1e-9
    assert m['stability_residual_max'] < TOL
    assert m['status_counts']['FALLBACK'] == 0 and m['status_counts']['STOPPED'] == 0


@pytest.mark.parametrize('field,value', [
    ('com_height', -0.1), ('sampling_period', 0.0), ('double_support_duration', 0.3),
    ('horizon_duration', 0.005), ('tail', 'bogus'), ('lateral_distance_min', 0.5),
    ('step_duration', 0.305), ('velocity_weight', float('nan')),
    ('kinematic_frame', 'heading')])
def test_config_rejects_bad_values(field, value):
    with pytest.raises(ConfigError, match=field):
        GaitPlannerConfig(**{field: value})


def test_config_from_dict_names_unknown_and_mistyped_keys():
    with pytest.raises(ConfigError, match='horizon'):
        GaitPlannerConfig.from_dict({'horizon': 0.6})
    with pytest.raises(ConfigError, match='tail'):
        GaitPlannerConfig.from_dict({'tail': 3})
    assert GaitPlannerConfig.from_dict({'com_height': 1}).com_height == 1.0


def test_start_walk_stop_is_feasible_tracks_and_ends_at_rest():
    log = run_lip_walk(scenario(8.0, (0.0, 0, 0, 0), (0.5, 0.08, 0, 0), (4.5, 0, 0, 0)))
    m = walk_metrics(log)
    assert_feasible(m)
    assert m['velocity_error']['vx'] < 0.1 * 0.08   # 10 % of the reference, after transients
    assert m['ended_at_rest']
    # it walked: about 0.08 m/s for 4 s
    assert 0.25 < log.com[-1, 0] < 0.4


@pytest.mark.parametrize('tail', ['periodic', 'anticipative'])  # truncated: see the note
def test_steady_velocity_tracking_each_tail(tail):
    config = GaitPlannerConfig(tail=tail)
    log = run_lip_walk(scenario(6.0, (0.0, 0, 0, 0), (0.5, 0.06, 0.02, 0)), config=config)
    m = walk_metrics(log)
    assert_feasible(m)
    windows = velocity_windows(log)
    assert len(windows) >= 4
    for _, _, ref, achieved in windows:
        if ref[0] > 0:
            # within 10 % of the larger component (with the default integral action; cost
            # (15) alone leaves 0.0137 of 0.02 m/s sideways, see the next test)
            assert abs(achieved[0] - ref[0]) < 0.1 * 0.06
            assert abs(achieved[1] - ref[1]) < 0.1 * 0.06


def test_turning_in_place_rotates_the_feet_within_the_bound():
    config = GaitPlannerConfig(max_rotation=0.05)  # binds: 0.3 rad/s * 0.3 s = 0.09 > 0.05
    log = run_lip_walk(scenario(5.0, (0.0, 0, 0, 0), (0.5, 0, 0, 0.3)), config=config)
    m = walk_metrics(log)
    assert_feasible(m)
    yaws = [yaw for _, _, _, yaw, _ in log.landed]
    steps = np.diff(yaws)
    assert np.all(np.abs(steps) <= 0.05 + 1e-9)
    assert np.sum(np.isclose(steps, 0.05)) >= 5          # the bound is active, turning left
    assert np.linalg.norm(log.com[-1]) < 0.05             # in place


def _step_lengths(log):
    """(side, along) of each landed step in the previous foot's frame, after the first two."""
    steps = []
    for a, b in zip(log.landed, log.landed[1:]):
        c, s = math.cos(a[3]), math.sin(a[3])
        steps.append((Side(b[0]), c * (b[1] - a[1]) + s * (b[2] - a[2])))
    return steps[2:]


@pytest.mark.parametrize('wz', [0.002, 0.05])
def test_midline_kinematic_frame_walks_a_turn_without_staggered_steps(wz):
    # GaitSchedule.kinematic_yaw: with the lateral bound in the previous foot's frame, any
    # turn tilts the step length, which cost (15) leaves free, so the steps alternate long
    # and short by the ZMP box's slack; the midline frame cancels the tilt. Left turn at
    # 0.08 m/s, 24 mm steps: the right (outer) foot's steps are then the longer ones, as
    # the geometry has it (0.095 m sin(wz T_step): 0.06 mm at 0.002 rad/s, 1.4 mm at 0.05;
    # the planner's: 0.2 and 2.4 mm)
    walk = scenario(8.0, (0.0, 0, 0, 0), (0.5, 0.08, 0, wz))
    lengths = {}
    for frame in ('previous', 'midline'):
        log = run_lip_walk(walk, config=GaitPlannerConfig(kinematic_frame=frame))
        assert_feasible(walk_metrics(log))   # the box is checked in the frame it is set in
        steps = _step_lengths(log)[-8:]
        lengths[frame] = {side: np.mean([a for s, a in steps if s is side]) for side in Side}
    staggered, even = lengths['previous'], lengths['midline']
    assert staggered[Side.LEFT] - staggered[Side.RIGHT] > 0.005   # inner foot 5+ mm longer
    outer_longer = even[Side.RIGHT] - even[Side.LEFT]
    assert 0.0 < outer_longer < 0.003
    assert abs(0.5 * (even[Side.RIGHT] + even[Side.LEFT]) - 0.024) < 0.001


def test_lateral_push_in_single_support_is_recovered_by_replanning_footsteps():
    push = Push(4.1, (0.0, -10.0, 0.0), 0.1)
    walk = scenario(8.0, (0.0, 0, 0, 0), (0.5, 0.08, 0, 0))
    pushed = dataclasses.replace(walk, pushes=(push,))
    free, hit = run_lip_walk(walk), run_lip_walk(pushed)
    m = walk_metrics(hit)
    assert_feasible(m)
    assert m['velocity_error']['vx'] < 0.2 * 0.08
    # the footsteps after the push moved towards the push (y decreased), by more than 1 cm
    after = [y for (_, _, y, _, td) in hit.landed if td > 4.3]
    before = [y for (_, _, y, _, td) in free.landed if td > 4.3]
    n = min(len(after), len(before), 3)
    assert n >= 2
    assert min(b - a for a, b in zip(after[:n], before[:n])) > 0.01


STAGGER_TIMING = dict(step_duration=0.25, double_support_duration=0.05, horizon_duration=0.5,
                      velocity_average_samples=50, com_height=0.25, max_forward_velocity=0.2,
                      step_length_forward=0.08, stop_stagger=0.06)


def _stop_notes(urgent: bool, stagger_stops: str) -> set:
    """What the planner says while it stops from 0.2 m/s at 3.15 s (the robot's timing, on
    its own prediction); the zero reference urgent (a silent teleop) or a command."""
    planner = GaitPlanner(GaitPlannerConfig(**STAGGER_TIMING, stagger_stops=stagger_stops))
    planner.reset(0.0, np.zeros(2))
    notes = set()
    for k in range(500):
        t, stop = k * 0.01, k >= 315
        out = planner.step(None, VelocityReference(0.0 if stop else 0.2), t,
                           urgent=urgent and stop)
        if stop:
            notes.update(out.message.split('; '))
    return notes


@pytest.mark.parametrize('urgent, stagger_stops, staggered', [
    (True, 'urgent', True), (False, 'urgent', False), (False, 'all', True)])
def test_only_an_urgent_stop_staggers_its_closing_step_unless_all_may(urgent, stagger_stops,
                                                                       staggered):
    """From 0.2 m/s the closing step beside the other foot is infeasible: the stop either
    lands it staggered (stop_stagger) or puts it off by one step (stagger_stops decides which
    stops may stagger: the urgent ones, or all)."""
    notes = _stop_notes(urgent, stagger_stops)
    assert ('closing step staggered (side by side infeasible now)' in notes) is staggered
    assert ('stop put off by one step (closing step infeasible now)' in notes) is not staggered


def test_config_rejects_an_unknown_stagger_choice():
    with pytest.raises(ConfigError, match='stagger_stops'):
        GaitPlannerConfig(stagger_stops='commanded')


def test_frozen_footstep_does_not_move_before_touchdown():
    config = GaitPlannerConfig()
    planner = GaitPlanner(config)
    model = LipModel(config.com_height)
    state = np.zeros((3, 2))
    seen = {}
    for k in range(300):
        t = k * 0.01
        ref = VelocityReference(0.08 if t < 1.5 else 0.12, 0.03 if t > 2.0 else 0.0)
        out = planner.step(PlannerObservation(state[0], state[1]), ref, t)
        for f in out.footsteps:
            if 0 < f.touchdown - t <= config.freeze_time - 1e-9:
                seen.setdefault(round(f.touchdown, 6), []).append(f.position.copy())
        state = model.integrate(state, (out.zmp - state[2]) / 0.01, 0.01)
    assert len(seen) >= 5
    for positions in seen.values():
        assert np.max(np.ptp(np.array(positions), axis=0)) == 0.0


def _cost_direct(planner, state, U, ref_world):
    """||Ux||^2 + ||Uy||^2 + w ||mean CoM velocity over nu samples - ref||^2 by simulation."""
    c = planner.config
    s = state.copy()
    vels = []
    for j in range(c.velocity_average_samples):
        s = planner.model.integrate(s, U[j], planner.dt)
        vels.append(s[1].copy())
    v_ave = np.mean(vels, axis=0)
    return float(np.sum(U ** 2) + c.velocity_weight * np.sum((v_ave - ref_world) ** 2))


def test_qp_cost_matches_finite_differences_of_cost_15():
    """The QP's cost, with the mean velocity v eliminated through its equality rows, differs
    from cost (15) computed by simulating the LIP by a constant only; checked on the finite
    differences of both along random ZMP-velocity directions."""
    planner = GaitPlanner(GaitPlannerConfig())
    state = np.array([[0.01, -0.02], [0.05, 0.1], [0.0, 0.01]])
    ref = VelocityReference(0.08, 0.01, 0.0)
    planner.step(PlannerObservation(state[0], state[1], zmp=state[2]), ref, 0.0)
    planner.step(PlannerObservation(state[0], state[1], zmp=state[2]), ref, 0.01)  # walking
    P, q, A, lower, _ = planner.qp.matrices()
    P = P.toarray()
    P = P + np.triu(P, 1).T
    A = A.toarray()
    L = planner.layout
    rows = planner.qp.rows['velocity_average']
    v_idx = L.index('v')
    heading = planner.heading
    R = np.array([[math.cos(heading), -math.sin(heading)], [math.sin(heading), math.cos(heading)]])
    ref_world = R @ np.array([ref.vx, ref.vy])

    def qp_cost(U):
        x = np.zeros(L.size)
        x[L['ux']], x[L['uy']] = U[:, 0], U[:, 1]
        # rows: v_axis - g'U_axis = a's_axis  =>  v = rhs - (row without v) x
        Ar = A[rows]
        x[v_idx] = lower[rows] - (Ar @ x - Ar[:, v_idx] @ x[v_idx])
        return 0.5 * x @ P @ x + q @ x

    rng = np.random.default_rng(3)
    U0 = rng.normal(scale=0.3, size=(planner.N, 2))
    for _ in range(6):
        d = np.zeros_like(U0)
        d[:10] = rng.normal(size=(10, 2))        # the first samples carry the velocity term
        eps = 1e-5
        fd_qp = (qp_cost(U0 + eps * d) - qp_cost(U0 - eps * d)) / (2 * eps)
        fd_direct = (_cost_direct(planner, state, U0 + eps * d, ref_world)
                     - _cost_direct(planner, state, U0 - eps * d, ref_world)) / (2 * eps)
        assert fd_qp == pytest.approx(fd_direct, rel=1e-6, abs=1e-6)
    # and the quadratic parts agree: second differences
    d = rng.normal(size=U0.shape)
    h = 1e-2
    second_qp = qp_cost(U0 + h * d) - 2 * qp_cost(U0) + qp_cost(U0 - h * d)
    second_direct = (_cost_direct(planner, state, U0 + h * d, ref_world)
                     - 2 * _cost_direct(planner, state, U0, ref_world)
                     + _cost_direct(planner, state, U0 - h * d, ref_world))
    assert second_qp == pytest.approx(second_direct, rel=1e-6)


class FailingSolver:
    """Sets up fine, never solves."""

    def setup(self, *args, **kwargs):
        pass

    def update(self, *args, **kwargs):
        pass

    def solve(self):
        return SolverResult(None, SolveStatus.FAILED, 0, 0.0, float('nan'), 'forced failure')


def test_failing_qp_gives_fallback_then_stopped_without_exception():
    config = GaitPlannerConfig(max_fallbacks=5)
    planner = GaitPlanner(config, solver=FailingSolver())
    statuses = []
    for k in range(20):
        out = planner.step(PlannerObservation(np.zeros(2), np.zeros(2)),
                           VelocityReference(0.08), k * 0.01)
        statuses.append(out.status)
        assert np.all(np.isfinite(out.com_position)) and np.all(np.isfinite(out.zmp))
    assert statuses[:5] == [PlannerStatus.FALLBACK] * 5
    assert all(s is PlannerStatus.STOPPED for s in statuses[5:])
    assert planner.stopped


class OsqpFailingOn:
    """OSQP, but every solve fails on the ticks `failing(tick)` picks; the tick is the one the
    planner's step is at (`_count_ticks`), shared by the nominal and recovery copies."""

    def __init__(self, ticks, failing):
        from ismpc_core.solvers import OsqpSolver
        self.inner = OsqpSolver()
        self.ticks, self.failing = ticks, failing

    def __deepcopy__(self, memo):
        return OsqpFailingOn(self.ticks, self.failing)

    def setup(self, *a, **kw):
        self.inner.setup(*a, **kw)

    def update(self, *a, **kw):
        self.inner.update(*a, **kw)

    def solve(self):
        res = self.inner.solve()
        if self.failing(self.ticks['now']):
            return SolverResult(None, SolveStatus.FAILED, 0, 0.0, float('nan'), 'forced')
        return res


def _count_ticks(monkeypatch, outputs=None) -> dict:
    """{'now': the tick GaitPlanner.step is at} (0.01 s ticks), kept by wrapping step; with
    `outputs`, each step's output is appended to it."""
    ticks = {'now': 0}
    step = GaitPlanner.step

    def counting_step(self, observation, reference, time):
        ticks['now'] = int(round(time / 0.01))
        out = step(self, observation, reference, time)
        if outputs is not None:
            outputs.append(out)
        return out
    monkeypatch.setattr(GaitPlanner, 'step', counting_step)
    return ticks


def test_failing_qp_mid_walk_uses_the_shifted_previous_plan(monkeypatch):
    log_ok = run_lip_walk(scenario(2.0, (0.0, 0, 0, 0), (0.5, 0.08, 0, 0)))
    assert np.all(log_ok.status == 0)

    ticks = _count_ticks(monkeypatch)
    log = run_lip_walk(scenario(2.0, (0.0, 0, 0, 0), (0.5, 0.08, 0, 0)),
                       solver=OsqpFailingOn(ticks, lambda tick: 119 <= tick < 122))
    assert list(log.status[119:122]) == [int(PlannerStatus.FALLBACK)] * 3
    assert np.all(log.status[122:] == 0)
    assert np.max(log.zmp_violation) < TOL   # the shifted plan keeps the ZMP in the support


def test_qp_failing_for_good_mid_walk_stops_on_both_feet_with_the_fallback_law(monkeypatch):
    """A QP that fails from mid-walk on: after max_fallbacks ticks the planner stops. Its last
    plan's steps still land as due; when they run out, both feet stay down, and the schedule
    must go on from a stand where they are. It went on from the last step instead, with a
    touchdown in the past, and every tick from then on raised inside the planner ('outside
    the sparsity pattern'), which left the capture-point fallback for the emergency output."""
    outputs = []
    ticks = _count_ticks(monkeypatch, outputs)
    config = GaitPlannerConfig(max_fallbacks=5)
    log = run_lip_walk(scenario(3.0, (0.0, 0, 0, 0), (0.5, 0.08, 0, 0)), config=config,
                       solver=OsqpFailingOn(ticks, lambda tick: tick >= 119))
    assert np.all(log.status[:119] == int(PlannerStatus.OK))
    assert list(log.status[119:124]) == [int(PlannerStatus.FALLBACK)] * 5
    assert np.all(log.status[124:] == int(PlannerStatus.STOPPED))
    assert not [o.message for o in outputs if 'planner error' in o.message]
    last = outputs[-1]
    assert last.phase is Phase.DOUBLE_STANCE
    # the two feet, down for good, where the last plan put them
    assert sorted(int(f.side) for f in last.footsteps) == [int(Side.LEFT), int(Side.RIGHT)]
    assert all(f.liftoff == math.inf for f in last.footsteps)
    # the capture-point law: the ZMP goes to the divergent component clamped into the stand
    # (the emergency output would hold it where it was)
    assert np.max(np.abs(np.diff(log.zmp[150:], axis=0))) > 0.0
    assert np.all(np.isfinite(log.com)) and np.all(np.isfinite(log.zmp))


def test_bad_references_are_held_or_saturated_and_reported():
    config = GaitPlannerConfig()
    planner = GaitPlanner(config)
    obs = PlannerObservation(np.zeros(2), np.zeros(2))
    out = planner.step(obs, VelocityReference(0.05, 0.0, 0.1), 0.0)
    assert out.message == ''
    out = planner.step(obs, VelocityReference(float('nan'), 0.0, 0.0), 0.01)
    assert 'not finite' in out.message
    assert out.reference == VelocityReference(0.05, 0.0, 0.1)
    out = planner.step(obs, VelocityReference(math.inf, 0.0, 0.0), 0.02)
    assert out.reference == VelocityReference(0.05, 0.0, 0.1)
    out = planner.step(obs, VelocityReference(1.0, -1.0, 5.0), 0.03)
    assert 'saturated' in out.message
    assert out.reference == VelocityReference(config.max_forward_velocity,
                                              -config.max_lateral_velocity,
                                              config.max_yaw_rate)
    assert out.status is PlannerStatus.OK


def test_non_finite_observation_does_not_raise():
    planner = GaitPlanner()
    out = planner.step(PlannerObservation(np.array([np.nan, 0.0]), np.zeros(2)),
                       VelocityReference(), 0.0)
    assert 'observation' in out.message
    assert np.all(np.isfinite(out.com_position))
    out = planner.step(PlannerObservation(np.zeros(3), np.zeros(1)), VelocityReference(), 0.01)
    assert 'observation' in out.message


def test_push_while_standing_is_caught_by_a_recovery_step():
    config = GaitPlannerConfig()
    planner = GaitPlanner(config)
    model = LipModel(config.com_height)
    state = np.zeros((3, 2))
    messages, statuses = [], []
    for k in range(400):
        if k == 50:
            state = state.copy()
            state[1] += (0.1, 0.0)    # DCM 16 mm ahead: outside the 10 mm stance box
        out = planner.step(PlannerObservation(state[0], state[1]), VelocityReference(), k * 0.01)
        messages.append(out.message)
        statuses.append(out.status)
        state = model.integrate(state, (out.zmp - state[2]) / 0.01, 0.01)
    assert any('recovery step' in m for m in messages)
    assert PlannerStatus.FALLBACK not in statuses and PlannerStatus.STOPPED not in statuses
    assert planner.standing
    assert np.linalg.norm(state[1]) < 1e-3
    left, right = out.footsteps[0].position, out.footsteps[1].position
    assert state[0, 0] > 0.02                       # it stepped forward, with the push
    assert min(left[0], right[0]) - 0.02 < state[0, 0] < max(left[0], right[0]) + 0.02


@pytest.mark.parametrize('seed', [0, 1])
def test_random_references_and_pushes_never_stop_the_planner(seed):
    """Random references (all directions, turning, stops) every 0.37 s and small random
    pushes: every tick returns a finite plan, the planner never gives up (no STOPPED), and
    OK ticks keep the ZMP in the nominal support."""
    from ismpc_core.sim.lip_walk import support_violation
    rng = np.random.default_rng(seed)
    config = GaitPlannerConfig(tail=('periodic', 'anticipative')[seed])
    planner = GaitPlanner(config)
    model = LipModel(config.com_height)
    state = np.zeros((3, 2))
    ref = VelocityReference()
    worst = 0.0
    statuses = []
    for k in range(1500):
        if k % 37 == 0:
            ref = VelocityReference() if rng.integers(5) == 0 else VelocityReference(
                *rng.uniform([-0.1, -0.06, -0.5], [0.15, 0.06, 0.5]))
        if rng.random() < 0.003:
            state = state.copy()
            state[1] += rng.normal(scale=0.05, size=2)
        out = planner.step(PlannerObservation(state[0], state[1]), ref, k * 0.01)
        statuses.append(out.status)
        assert np.all(np.isfinite(out.zmp)) and np.all(np.isfinite(out.com_position))
        # z^k was planned by the previous tick: check it when that tick was OK too (after a
        # recovery plan z^k may lie outside the nominal square, inside the sole)
        if out.status is PlannerStatus.OK and len(statuses) > 1 and \
                statuses[-2] is PlannerStatus.OK:
            worst = max(worst, support_violation(state[2], out.phase, out.footsteps,
                                                 config.zmp_box_size / 2))
        state = model.integrate(state, (out.zmp - state[2]) / 0.01, 0.01)
    assert PlannerStatus.STOPPED not in statuses
    assert statuses.count(PlannerStatus.OK) > 0.9 * len(statuses)
    assert worst < 1e-3


def test_state_feedback_gain_zero_plans_on_the_planners_own_lip():
    """K = 0: what the observation says is ignored (open loop on the planner's LIP); K = 1:
    a disturbed observation changes the plan."""
    def run(gain, disturb):
        config = GaitPlannerConfig(state_feedback_position=gain, state_feedback_velocity=gain)
        planner = GaitPlanner(config)
        out = None
        for k in range(120):
            com, vel = (np.zeros(2), np.zeros(2)) if out is None else \
                (out.com_position[:2], out.com_velocity[:2])
            if disturb and k >= 80:
                vel = vel + np.array([0.0, 0.1])
            out = planner.step(PlannerObservation(com, vel), VelocityReference(0.08), k * 0.01)
        return out.footsteps[-1].position

    assert np.allclose(run(0.0, True), run(0.0, False))
    assert np.linalg.norm(run(1.0, True) - run(1.0, False)) > 0.005


def test_without_integral_action_cost_15_leaves_a_sideways_steady_state_error():
    """The measured limitation that motivates velocity_integral_gain: with it off, walking at
    (0.06, 0.02) m/s achieves about 0.014 m/s sideways; with it on, 0.02."""
    scenario_ = scenario(8.0, (0.0, 0, 0, 0), (0.5, 0.06, 0.02, 0))
    off = velocity_windows(run_lip_walk(scenario_, config=GaitPlannerConfig(
        velocity_integral_gain=0.0)))[-1][3]
    on = velocity_windows(run_lip_walk(scenario_))[-1][3]
    assert off[1] < 0.8 * 0.02
    assert abs(on[1] - 0.02) < 0.1 * 0.02
