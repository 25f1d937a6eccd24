"""The per-tick shortcuts of the QP assembly give what evaluating everything afresh gives.

Issue 12 made a tick cheaper by evaluating things once and reusing them: the planner's ZMP
regions for a window of ticks (QpContextBuilder.regions), the assigned plan's support table
(SupportSequence.regions), the ZMP rows from precomputed box rows (ZmpRegion), the stability
values while the same weight arrays come back. Each is compared here, bit for bit, with the
direct evaluation it replaces. Issue 28's round added more (the band of the ZMP rows once per
region window, the 'state' feedback and the kinematic bounds in floats, the slots of the
frozen tick data written directly, the velocity cost kept per reference, the reference
check's fast path, no zero tail coefficients): below, each against what it replaces.
"""

import math

import numpy as np
import pytest

from ismpc_core.constraints.zmp import ZmpRegion, box_rows
from ismpc_core.footsteps import SupportSequence, phase_schedule, wrap_angle
from ismpc_core.gait import Regions, support_table
from ismpc_core.planner import GaitPlanner, GaitPlannerConfig
from ismpc_core.stability import AnticipativeTail, StabilityConstraint
from ismpc_core.types import PlannerObservation, VelocityReference


def _fresh_regions(planner, k, supports, origin, wide):
    """The regions of samples k+1 .. k+N+n_tail evaluated at this tick alone."""
    contexts = planner.contexts
    step_half, stand_half = (contexts.wide_step_half, contexts.wide_stand_half) if wide \
        else (contexts.step_half, contexts.stand_half)
    table = support_table(supports, planner.S, step_half, stand_half)
    reg = contexts.blend.regions(supports, table, k + 1, planner.N + planner.n_tail)
    reg.centres += (reg.weights.sum(axis=1) - 1.0)[:, None] * origin
    return reg


@pytest.mark.parametrize('tail', ['periodic', 'anticipative'])
def test_region_window_gives_the_regions_of_each_tick(tail):
    planner = GaitPlanner(GaitPlannerConfig(tail=tail))
    planner.reset(0.0, np.zeros(2))
    window_reads, builds = [0], [0]
    original = planner.contexts.regions

    def checked(k, supports, future, origin, wide):
        before = planner.contexts.windows.get(wide)
        regions, horizon = original(k, supports, future, origin, wide)
        builds[0] += planner.contexts.windows.get(wide) is not before
        window_reads[0] += 1
        fresh = _fresh_regions(planner, k, supports, origin, wide)
        for name in ('centres', 'weights', 'yaws', 'half_sizes'):
            assert np.array_equal(getattr(regions, name), getattr(fresh, name)), name
        values, mid = box_rows(fresh.centres, fresh.weights, fresh.yaws)
        assert np.array_equal(regions.box_values, values)
        assert np.array_equal(regions.box_mid, mid)
        assert horizon.yaws.shape == (planner.N,)
        assert np.array_equal(horizon.centres, fresh.centres[:planner.N])
        return regions, horizon

    planner.contexts.regions = checked
    com, vel = np.zeros(2), np.zeros(2)
    # start, walk and turn, change direction, stop, start again sideways
    for k in range(420):
        ref = (VelocityReference() if k < 20 else VelocityReference(0.1, 0.0, 0.3) if k < 150
               else VelocityReference(-0.05, 0.03, -0.2) if k < 250
               else VelocityReference() if k < 330 else VelocityReference(0.0, -0.05, 0.0))
        out = planner.step(PlannerObservation(com, vel), ref, k * 0.01)
        assert 'planner error' not in out.message
        com, vel = out.com_position[:2], out.com_velocity[:2]
        if k in (120, 290):
            vel = vel + np.array([0.0, 0.2])  # a lateral push: recovery (wide) regions
    # the window is read far more often than it is built (else nothing was reused), and the
    # recovery plans had theirs
    assert window_reads[0] >= 420 and builds[0] < window_reads[0] / 4
    assert True in planner.contexts.windows


def test_precomputed_box_rows_give_the_same_region_values():
    rng = np.random.default_rng(3)
    N, S, P = 40, 3, 15
    region = ZmpRegion(N, S, slot_period=P)
    band = np.arange(S)[None, :] <= (np.arange(N) // P)[:, None]
    weights = rng.uniform(0.0, 1.0, (N, S)) * band
    centres = rng.normal(0.0, 0.3, (N, 2))
    yaws = rng.uniform(-4.0, 4.0, N)
    half = rng.uniform(0.01, 0.05, (N, 2))

    class Ctx:
        regions = Regions(centres, weights, yaws, half)

    direct = region.values(Ctx)
    values, mid = box_rows(centres, weights, yaws)
    Ctx.regions = Regions(centres, weights, yaws, half, values, mid)
    for a, b in zip(region.values(Ctx), direct):
        assert np.array_equal(a, b)
    # a weight outside the pattern is refused on both paths
    weights[0, S - 1] = 0.5
    with pytest.raises(Exception, match='sparsity pattern'):
        region.values(Ctx)


def test_assigned_plan_regions_follow_the_phase_schedule():
    # turning supports whose yaws cross +-pi, touchdowns every 0.3 s with 0.1 s of double
    # support: the table-based regions against phase_schedule and the formula of the module
    yaws = np.array([0.0, 2.9, -3.0, 3.1, -2.8, 1.0])
    centres = np.column_stack([np.arange(6) * 0.1, np.array([0, 1, -1, 1, -1, 0]) * 0.05])
    plan = SupportSequence(centres, yaws, np.array([-1, 0, 1, 0, 1, -1]),
                           np.array([0.3, 0.6, 0.9, 1.2, 1.5]), 0.1, math.inf)
    times = np.concatenate([np.linspace(-0.2, 2.0, 997), [0.3, 0.4, 0.6 - 1e-12, 1.5]])
    c, yaw = plan.regions(times)
    idx, a = phase_schedule(times, plan.touchdowns, plan.double_support_duration)
    prev = np.maximum(idx - 1, 0)
    expected_c = (1.0 - a)[:, None] * centres[prev] + a[:, None] * centres[idx]
    expected_yaw = yaws[prev] + a * wrap_angle(yaws[idx] - yaws[prev])
    assert np.array_equal(c, expected_c)
    assert np.array_equal(yaw, expected_yaw)


def test_stability_values_follow_a_new_weight_array():
    con = StabilityConstraint(6.1, 0.01, 5, AnticipativeTail(), f_blocks=None)

    class Ctx:
        state = np.zeros((3, 2))
        stability_weights = np.ones(5)
        tail_beyond = staticmethod(lambda axis: (None, 0.0))

    first = con.values(Ctx)[0]
    Ctx.stability_weights = np.full(5, 2.0)
    second = con.values(Ctx)[0]
    assert np.array_equal(second, 2.0 * first)
    # the returned values are the caller's: changing them changes nothing kept
    second[:] = 0.0
    assert np.array_equal(con.values(Ctx)[0], 2.0 * first)



def test_band_of_every_window_start_matches_the_direct_check():
    # GaitPlanner checks the ZMP rows' band once per region window (ZmpRegion.outside_band)
    # instead of every tick: per horizon start, the direct check of values()
    rng = np.random.default_rng(5)
    for N, S, P in [(50, 2, 30), (60, 2, 30), (100, 4, 30), (40, 3, 15), (20, 2, 30)]:
        region = ZmpRegion(N, S, slot_period=P)
        for trial in range(40):
            rows = N + int(rng.integers(0, 40))
            starts = rows - N + 1
            # weights mostly inside the band of start 0, a few stray entries (NaN too)
            weights = rng.uniform(0.0, 1.0, (rows, S)) * (rng.random((rows, S)) < 0.5)
            weights[:, 1:] *= rng.random((rows, S - 1)) < 0.3
            if trial % 3 == 0:
                weights[rng.integers(0, rows), rng.integers(0, S)] = np.nan
            flags = region.outside_band(weights, starts)
            direct = [bool(np.count_nonzero(weights[s:s + N][region._outside]))
                      for s in range(starts)]
            assert flags.tolist() == direct
    # no slots, or a band that covers every row: never outside
    assert not ZmpRegion(10, 0, slot_period=5).outside_band(np.zeros((12, 0)), 3).any()
    assert not ZmpRegion(10, 2).outside_band(np.ones((12, 2)), 3).any()


def test_state_feedback_in_floats_matches_the_array_path():
    # 'state' mode plans from s_pred + K (s_meas - s_pred), computed in floats: the array
    # expression it replaces, bit for bit (signed zeros included), and the diverged case
    rng = np.random.default_rng(7)
    for _ in range(200):
        gains = dict(state_feedback_position=float(rng.choice([1.0, 0.0, rng.random()])),
                     state_feedback_velocity=float(rng.choice([1.0, 0.3, rng.random()])),
                     replan_divergence=float(rng.choice([0.0, 0.01])))
        planner = GaitPlanner(GaitPlannerConfig(**gains))
        feedback = planner.feedback
        predicted = rng.normal(0.0, 0.02, (3, 2))
        predicted[rng.random((3, 2)) < 0.2] = -0.0
        feedback.last_state = predicted
        com, vel = predicted[0] + rng.normal(0.0, 0.01, 2), predicted[1] + rng.normal(0, 0.1, 2)
        com[rng.random(2) < 0.2] = -0.0
        measured = np.stack([com, vel, feedback.zmp])
        used, notes = feedback.state(PlannerObservation(com, vel), 0.0)
        if feedback.replanned:
            expected = measured
        else:
            expected = measured.copy()
            expected[:2] = predicted[:2] + feedback._state_gains * (measured[:2] - predicted[:2])
        assert used.tobytes() == expected.tobytes()
        assert feedback.divergence == math.hypot(*(measured[0] - predicted[0]).tolist())


def test_fast_constructors_give_the_dataclasses():
    import dataclasses

    from ismpc_core.qp import FootstepBoxes, QpContext
    from ismpc_core.types import PlannedFootstep, Side, planned_footstep

    a, b, c, d = (np.arange(2.0) + i for i in range(4))
    fields = dict(state=a, regions=b, tail_beyond=len, stability_weights=c, kinematics=d,
                  footstep_targets=a, velocity_state_term=b, velocity_reference=c,
                  zmp_centre_weight=2.5, origin=d)
    for kwargs in (fields, dict(state=a, regions=b)):
        fast, direct = QpContext.of(**kwargs), QpContext(**kwargs)
        for f in dataclasses.fields(QpContext):
            assert getattr(fast, f.name) is getattr(direct, f.name)
        with pytest.raises(dataclasses.FrozenInstanceError):
            fast.state = b
    fast, direct = FootstepBoxes.of(a, b, c, d), FootstepBoxes(a, b, c, d)
    assert all(getattr(fast, f.name) is getattr(direct, f.name)
               for f in dataclasses.fields(FootstepBoxes))
    fast = planned_footstep(Side.RIGHT, a, 0.5, 1.0, math.inf)
    direct = PlannedFootstep(Side.RIGHT, a, 0.5, 1.0, math.inf)
    assert vars(fast) == vars(direct) and list(vars(fast)) == list(vars(direct))
    assert repr(fast) == repr(direct)
    with pytest.raises(dataclasses.FrozenInstanceError):
        fast.yaw = 0.0


def test_velocity_cost_kept_per_reference():
    from ismpc_core.costs import VelocityTargetCost
    from ismpc_core.qp import VariableLayout

    layout = VariableLayout([('u', 4), ('v', 2)])
    cost = VelocityTargetCost(3.0)
    cost.structure(layout)

    class Ctx:
        velocity_reference = None

    for v in ([0.1, 0.0], [0.1, -0.0], [0.1, -0.0], [-0.0, 0.0], [0.2, 0.05], [0.1, 0.0]):
        Ctx.velocity_reference = np.array(v)
        q = cost.linear(Ctx)
        direct = np.zeros(layout.size)
        direct[layout['v']] = -2.0 * cost.weight * np.array(v)
        assert q.tobytes() == direct.tobytes() and not q.flags.writeable
    cost.weight = 5.0
    assert cost.linear(Ctx)[-2] == -10.0 * 0.1


def test_reference_check_fast_path_matches_the_full_check():
    planner = GaitPlanner(GaitPlannerConfig(max_backward_velocity=0.0))

    class Ref:  # not a VelocityReference: always the full check
        def __init__(self, vx, vy, wz):
            self.vx, self.vy, self.wz = vx, vy, wz

    c = planner.config
    values = [0.0, -0.0, 0.05, -0.05, c.max_forward_velocity, c.max_lateral_velocity,
              -c.max_lateral_velocity, c.max_yaw_rate, -c.max_yaw_rate, 0.2, -1.0, math.nan,
              math.inf]
    for vx in values:
        for vy in values[:6]:
            for wz in values[::3]:
                fast, fast_notes = planner._validate_reference(VelocityReference(vx, vy, wz))
                full, full_notes = planner._validate_reference(Ref(vx, vy, wz))
                assert fast_notes == full_notes
                assert (fast.vx, fast.vy, fast.wz) == (full.vx, full.vy, full.wz) or \
                    math.isnan(vx)
                assert [math.copysign(1.0, x) for x in (fast.vx, fast.vy, fast.wz)] == \
                    [math.copysign(1.0, x) for x in (full.vx, full.vy, full.wz)]


def test_stability_rows_without_tail_coefficients_match_zero_ones():
    # the planner gives no coefficients (None) where s_beyond = 0 instead of zero arrays: the
    # same values, bounds and residual
    from ismpc_core.qp import VariableLayout

    rng = np.random.default_rng(11)
    N, S = 8, 2
    layout = VariableLayout([('ux', N), ('uy', N), ('fx', S), ('fy', S)])
    for _ in range(50):
        zero, none = (StabilityConstraint(6.1, 0.01, N, AnticipativeTail(),
                                          f_blocks=('fx', 'fy')) for _ in range(2))
        zero.structure(layout)
        none.structure(layout)
        class Zero:
            state = rng.normal(0.0, 0.05, (3, 2))
            stability_weights = rng.uniform(0.0, 1.0, N)
            tail_beyond = staticmethod(lambda axis: (np.zeros(S), 0.0))

        class NoCoeffs(Zero):
            tail_beyond = staticmethod(lambda axis: (None, 0.0))

        for a, b in zip(zero.values(Zero), none.values(NoCoeffs)):
            assert a.tobytes() == b.tobytes()
        x = rng.normal(0.0, 0.1, layout.size)
        x[rng.random(layout.size) < 0.2] = -0.0
        assert zero.residual(Zero, x, layout) == none.residual(NoCoeffs, x, layout)


def test_kinematic_bounds_in_floats_match_the_array_expression():
    from ismpc_core.constraints.footsteps import FootstepKinematics
    from ismpc_core.qp import FootstepBoxes, VariableLayout

    rng = np.random.default_rng(13)
    S = 3
    con = FootstepKinematics(S)
    con.structure(VariableLayout([('fx', S), ('fy', S)]))
    for _ in range(50):
        yaws = rng.uniform(-3.0, 3.0, S)
        lower, upper = rng.normal(0.0, 0.1, (S, 2)), rng.normal(0.0, 0.1, (S, 2))
        anchor = rng.normal(0.0, 1.0, 2)

        class Ctx:
            kinematics = FootstepBoxes(yaws, lower, upper, anchor)

        _assert_kinematic_bounds(con.values(Ctx), yaws, lower, upper, anchor)


def _assert_kinematic_bounds(values, yaws, lower, upper, anchor):
    """FootstepKinematics.values' bounds: the boxes, the first slot's shifted by the anchor in
    that slot's frame, bit for bit."""
    _, lo, up = values
    c, s = math.cos(yaws[0]), math.sin(yaws[0])
    shift = np.array([c * anchor[0] + s * anchor[1], -s * anchor[0] + c * anchor[1]])
    for got, box in ((lo, lower), (up, upper)):
        expected = box.reshape(-1).copy()
        expected[:2] += shift
        assert got.tobytes() == expected.tobytes()


def test_kept_slot_boxes_are_those_of_each_tick():
    # GaitSchedule.assign keeps the kinematic boxes per slot tuple: each tick's against the
    # boxes built afresh from its slots
    planner = GaitPlanner(GaitPlannerConfig(kinematic_frame='midline'))
    planner.reset(0.0, np.zeros(2))
    gait = planner.gait
    original = gait.assign
    checked = [0]

    def assign(k, future, candidates, with_targets=True):
        (yaws, lower, upper, anchor), targets, used = original(k, future, candidates,
                                                               with_targets)
        S = gait.S
        fresh_yaws, fresh_lower, fresh_upper = np.zeros(S), np.zeros((S, 2)), np.zeros((S, 2))
        previous = gait.committed[-1]
        for s in future:
            if s.slot >= 0:
                fresh_yaws[s.slot] = gait.kinematic_yaw(previous.yaw, s.yaw)
                fresh_lower[s.slot], fresh_upper[s.slot] = gait.box(s)
            previous = s
        for got, fresh in ((yaws, fresh_yaws), (lower, fresh_lower), (upper, fresh_upper)):
            assert got.tobytes() == fresh.tobytes() and not got.flags.writeable
        checked[0] += 1
        return (yaws, lower, upper, anchor), targets, used

    gait.assign = assign
    com, vel = np.zeros(2), np.zeros(2)
    for k in range(300):
        ref = (VelocityReference() if k < 20 else VelocityReference(0.1, 0.02, 0.4) if k < 150
               else VelocityReference(0.0, 0.0, -0.5) if k < 220 else VelocityReference())
        out = planner.step(PlannerObservation(com, vel), ref, k * 0.01)
        assert 'planner error' not in out.message
        com, vel = out.com_position[:2], out.com_velocity[:2]
    assert checked[0] >= 300


def test_kept_kinematic_bounds_follow_the_anchor():
    from ismpc_core.constraints.footsteps import FootstepKinematics
    from ismpc_core.qp import FootstepBoxes, VariableLayout

    rng = np.random.default_rng(17)
    S = 2
    con = FootstepKinematics(S)
    con.structure(VariableLayout([('fx', S), ('fy', S)]))
    yaws, lower, upper = (np.array(a, dtype=float) for a in
                          (rng.uniform(-3.0, 3.0, S), rng.normal(0.0, 0.1, (S, 2)),
                           rng.normal(0.0, 0.1, (S, 2))))
    for a in (yaws, lower, upper):
        a.flags.writeable = False  # as GaitSchedule.assign keeps them
    for anchor in ([0.0, 0.0], [0.0, 0.0], [-0.0, 0.0], [0.0, -0.0], [0.1, -0.2],
                   [0.1, -0.2], [0.0, 0.0]):
        anchor = np.array(anchor)

        class Ctx:
            kinematics = FootstepBoxes(yaws, lower, upper, anchor)

        _assert_kinematic_bounds(con.values(Ctx), yaws, lower, upper, anchor)


def test_window_bounds_and_band_give_the_region_values_of_each_tick():
    # the horizon cut from the region window carries its rows' bounds and band check: the
    # ZMP values with them against the values evaluated from the same regions without
    from dataclasses import replace

    planner = GaitPlanner(GaitPlannerConfig())
    planner.reset(0.0, np.zeros(2))
    original = planner.contexts.regions
    checked = [0]

    def regions(k, supports, future, origin, wide):
        full, horizon = original(k, supports, future, origin, wide)
        assert horizon.box_bounds is not None and horizon.inside_band

        class With:
            regions = horizon

        class Without:
            regions = replace(horizon, box_bounds=None, inside_band=False)

        for a, b in zip(planner.region.values(With), planner.region.values(Without)):
            assert a.tobytes() == b.tobytes()
        checked[0] += 1
        return full, horizon

    planner.contexts.regions = regions
    com, vel = np.zeros(2), np.zeros(2)
    for k in range(250):
        ref = VelocityReference() if k < 20 else VelocityReference(0.12, -0.03, 0.3)
        out = planner.step(PlannerObservation(com, vel), ref, k * 0.01)
        assert 'planner error' not in out.message
        com, vel = out.com_position[:2], out.com_velocity[:2]
        if k == 150:
            vel = vel + np.array([0.0, 0.2])  # a push: the recovery (wide) regions too
    assert checked[0] >= 250
