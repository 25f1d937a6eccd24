"""The per-tick shortcuts of the QP assembly give what evaluating everything afresh gives.

Issue 12 made a tick cheaper by evaluating things once and reusing them: the planner's ZMP
regions for a window of ticks (GaitPlanner._regions), the assigned plan's support table
(SupportSequence.regions), the ZMP rows from precomputed box rows (ZmpRegion), the stability
values while the same weight arrays come back. Each is compared here, bit for bit, with the
direct evaluation it replaces.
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
    step_half, stand_half = (planner._wide_step_half, planner._wide_stand_half) if wide \
        else (planner._step_half, planner._stand_half)
    table = support_table(supports, planner.S, step_half, stand_half)
    reg = planner._blend.regions(supports, table, k + 1, planner.N + planner.n_tail)
    reg.centres += (reg.weights.sum(axis=1) - 1.0)[:, None] * origin
    return reg


@pytest.mark.parametrize('tail', ['periodic', 'anticipative'])
def test_region_window_gives_the_regions_of_each_tick(tail):
    planner = GaitPlanner(GaitPlannerConfig(tail=tail))
    planner.reset(0.0, np.zeros(2))
    window_reads, builds = [0], [0]
    original = planner._regions

    def checked(k, supports, future, origin, wide):
        before = planner._windows.get(wide)
        regions, horizon = original(k, supports, future, origin, wide)
        builds[0] += planner._windows.get(wide) is not before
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

    planner._regions = checked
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
    assert True in planner._windows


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

