"""IS-MPC with assigned footsteps (Sect. III) and the standard-MPC comparison (Sect. IV)."""

import numpy as np
import pytest

from ismpc_core.baselines.standard import StandardMpc
from ismpc_core.errors import ConfigError, PlanError, StateError
from ismpc_core.footsteps import evenly_spaced_plan
from ismpc_core.mpc import IsMpc, IsMpcConfig
from ismpc_core.sim.closed_loop import run_closed_loop, run_metrics
from ismpc_core.solvers import SolveStatus, available_solvers, make_solver

SOLVERS = available_solvers()


def plan(n=30):
    return evenly_spaced_plan(n, stride=0.1, width=0.1, start_time=0.3)


@pytest.mark.parametrize('solver', SOLVERS)
@pytest.mark.parametrize('tail', ['periodic', 'anticipative'])
@pytest.mark.parametrize('horizon', [0.6, 0.9])
def test_closed_loop_meets_constraints_every_tick(solver, tail, horizon):
    mpc = IsMpc(IsMpcConfig(horizon_duration=horizon, tail=tail), plan(), make_solver(solver))
    log = run_closed_loop(mpc, 4.0)
    assert log.diverged_at is None
    assert np.all(log.status <= SolveStatus.INACCURATE)
    # the stability constraint (14) holds at every tick to the solver's tolerance (1e-5)
    assert np.max(log.stability_residual) < 1e-5
    # the applied ZMP is inside its box at every sample (to the solver's tolerance)
    assert np.max(log.zmp_violation) < 2e-5
    # the CoM follows the footsteps: it ends near the last support region reached
    assert abs(log.com[-1, 0] - log.zmp_centre[-1, 0]) < 0.1


def test_ismpc_bounded_at_short_horizon_where_standard_diverges():
    solver = 'clarabel' if 'clarabel' in SOLVERS else 'osqp'
    config = IsMpcConfig(horizon_duration=0.6)
    ismpc = run_metrics(run_closed_loop(IsMpc(config, plan(), make_solver(solver)), 5.0))
    standard = run_metrics(run_closed_loop(StandardMpc(config, plan(), make_solver(solver)),
                                           5.0))
    assert ismpc['bounded']
    assert 0.005 < ismpc['com_y_max'] < 0.05 and -0.05 < ismpc['com_y_min'] < -0.005
    assert not standard['bounded']
    assert standard['diverged_at'] < 3.0


def test_standard_mpc_bounded_and_symmetric_with_long_horizon():
    config = IsMpcConfig(horizon_duration=0.9)
    m = run_metrics(run_closed_loop(StandardMpc(config, plan()), 4.0))
    assert m['bounded']
    assert m['asymmetry'] < 0.01


def test_qp_values_change_but_pattern_does_not():
    mpc = IsMpc(IsMpcConfig(), plan())
    P0, A0 = mpc.qp.P.copy(), mpc.qp.A.copy()
    state = np.zeros((3, 2))
    datas = []
    for k in range(40):
        step = mpc.step(state, k * 0.01)
        state = mpc.advance(state, step.control)
        datas.append(mpc.qp.last_l.copy())
    assert (mpc.qp.P != P0).nnz == 0 and (mpc.qp.A.indices == A0.indices).all()
    assert not np.allclose(datas[0], datas[-1])


@pytest.mark.parametrize('field,value', [
    ('com_height', 0.0), ('com_height', -1.0), ('sampling_period', 0.0),
    ('sampling_period', -0.01), ('horizon_duration', 0.005), ('horizon_duration', 0.0),
    ('horizon_duration', 0.605), ('zmp_box_size', 0.0), ('tail', 'cubic'),
])
def test_impossible_parameters_name_the_field(field, value):
    with pytest.raises(ConfigError, match=field if field != 'tail' else 'tail'):
        IsMpcConfig(**{field: value})


def test_plan_ending_inside_horizon_is_reported():
    mpc = IsMpc(IsMpcConfig(horizon_duration=0.6), plan(n=3))
    with pytest.raises(PlanError, match='inside the horizon'):
        mpc.step(np.zeros((3, 2)), 0.7)


@pytest.mark.parametrize('bad', [float('nan'), float('inf')])
def test_nan_state_raises_state_error(bad):
    mpc = IsMpc(IsMpcConfig(), plan())
    state = np.zeros((3, 2))
    state[1, 0] = bad
    with pytest.raises(StateError, match='not finite'):
        mpc.step(state, 0.0)


def test_wrong_state_shape_raises_state_error():
    with pytest.raises(StateError, match='shape'):
        IsMpc(IsMpcConfig(), plan()).step(np.zeros(3), 0.0)


@pytest.mark.parametrize('solver', SOLVERS)
def test_infeasible_qp_is_a_status_not_an_exception(solver):
    mpc = IsMpc(IsMpcConfig(), plan(), make_solver(solver))
    state = np.zeros((3, 2))
    state[1, 1] = 3.0  # 3 m/s sideways: no ZMP inside the feet can catch that
    step = mpc.step(state, 0.0)
    assert step.status in (SolveStatus.INFEASIBLE, SolveStatus.FAILED)
    assert step.control is None
    # and the controller keeps working afterwards
    assert mpc.step(np.zeros((3, 2)), 0.0).status == SolveStatus.SOLVED
