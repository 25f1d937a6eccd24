"""The QP solver interface: refused data is an error status, never a stale solution (D8)."""

import copy
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp

from ismpc_core.errors import IsmpcError, QpDataError
from ismpc_core.planner import GaitPlanner, GaitPlannerConfig
from ismpc_core.solvers import (
    ClarabelSolver,
    OsqpSettings,
    OsqpSolver,
    PiqpSolver,
    SolveStatus,
    available_solvers,
    make_solver,
)
from ismpc_core.types import PlannerObservation, PlannerStatus, VelocityReference


def box_qp(solver, centre):
    """min ||x - centre||^2 s.t. -1 <= x <= 1 (solution: centre clipped to the box)."""
    P = sp.triu(sp.csc_matrix(2.0 * np.eye(2)), format='csc')
    A = sp.csc_matrix(np.eye(2))
    solver.setup(P, -2.0 * np.asarray(centre, float), A, -np.ones(2), np.ones(2))
    return solver


def test_osqp_solves_the_box_qp():
    result = box_qp(OsqpSolver(), [0.5, 3.0]).solve()
    assert result.status is SolveStatus.SOLVED
    np.testing.assert_allclose(result.x, [0.5, 1.0], atol=1e-3)


@pytest.mark.parametrize('q, lower, upper', [
    # a state of 1e295 m (the D8 push): bounds beyond OSQP's infinity (1e30), lower above
    # upper once OSQP clips them
    (np.zeros(2), np.array([1e300, -1.0]), np.array([1e300, 1.0])),
    (np.zeros(2), np.array([-1.0, -1.0]), np.array([np.nan, 1.0])),
    (np.array([np.inf, 0.0]), -np.ones(2), np.ones(2)),
])
def test_refused_update_is_rejected_not_the_previous_solution(q, lower, upper):
    solver = box_qp(OsqpSolver(), [0.5, 0.25])
    assert solver.solve().status is SolveStatus.SOLVED
    with pytest.raises(QpDataError) as info:
        solver.update(q, lower, upper)
    assert isinstance(info.value, IsmpcError) and info.value.solver == 'osqp'
    result = solver.solve()
    assert result.status is SolveStatus.REJECTED
    assert result.x is None
    # the next accepted update is solved afresh, on its own data
    solver.update(-2.0 * np.array([-0.2, 0.7]), -np.ones(2), np.ones(2))
    result = solver.solve()
    assert result.status is SolveStatus.SOLVED
    np.testing.assert_allclose(result.x, [-0.2, 0.7], atol=1e-3)


def test_exit_code_of_a_refused_matrix_update_is_checked():
    # P = diag(-1, 1) passes the finiteness check but OSQP refuses its KKT matrix (exit code
    # 1, which OSQP's Python wrapper drops): the solver must not solve the old problem
    solver = box_qp(OsqpSolver(), [0.5, 0.25])
    assert solver.solve().status is SolveStatus.SOLVED
    with pytest.raises(QpDataError) as info:
        solver.update(np.zeros(2), -np.ones(2), np.ones(2), Px=np.array([-1.0, 1.0]))
    assert info.value.code != 0
    assert solver.solve().status is SolveStatus.REJECTED


def test_refused_setup_is_rejected():
    solver = OsqpSolver()
    with pytest.raises(QpDataError):
        P = sp.triu(sp.csc_matrix(np.eye(2)), format='csc')
        solver.setup(P, np.zeros(2), sp.csc_matrix(np.eye(2)), np.array([2.0, 0.0]),
                     np.array([1.0, 1.0]))
    assert solver.solve().status is SolveStatus.REJECTED


def test_planner_never_reports_ok_after_a_1e300_newton_push():
    # D8: a push of 1e300 N for 0.1 s on the LIP (5.3 kg). Before the fix OSQP refused every
    # update, the stale plan was returned and the planner said OK for 110 ticks.
    planner = GaitPlanner()
    planner.reset(0.0, np.zeros(2))
    com, vel = np.zeros(2), np.zeros(2)
    statuses, messages = [], []
    for k in range(130):
        if k == 100:
            vel = vel + np.array([0.0, -1e300 * 0.1 / 5.3])
        out = planner.step(PlannerObservation(com, vel), VelocityReference(0.08, 0.0, 0.0),
                           k * 0.01)
        statuses.append(out.status)
        messages.append(out.message)
        com, vel = out.com_position[:2], out.com_velocity[:2]
    assert all(s is PlannerStatus.OK for s in statuses[:100])
    after = statuses[100:]
    assert PlannerStatus.OK not in after and PlannerStatus.INACCURATE not in after
    assert after[0] is PlannerStatus.FALLBACK and after[-1] is PlannerStatus.STOPPED
    assert 'QP rejected' in messages[100]


@pytest.mark.parametrize('name', [n for n in available_solvers() if n != 'osqp'])
def test_other_backends_solve_the_box_qp_and_refuse_bad_data(name):
    solver = box_qp(make_solver(name), [0.5, 3.0])
    result = solver.solve()
    assert result.status is SolveStatus.SOLVED
    np.testing.assert_allclose(result.x, [0.5, 1.0], atol=1e-5)
    # same contract as OSQP: refused data, then REJECTED, then solved afresh
    with pytest.raises(QpDataError):
        solver.update(np.zeros(2), np.array([2.0, -1.0]), np.ones(2))
    assert solver.solve().status is SolveStatus.REJECTED
    solver.update(-2.0 * np.array([-0.2, 0.7]), -np.ones(2), np.ones(2))
    np.testing.assert_allclose(solver.solve().x, [-0.2, 0.7], atol=1e-5)


@pytest.mark.skipif('piqp' not in available_solvers(), reason='piqp not installed')
def test_gait_planner_on_piqp_matches_clarabel():
    # the same planner through the same interface on PIQP: every tick solved, and the
    # closed loop equal to the interior-point reference (Clarabel) to 1e-4 m
    from dataclasses import replace

    from ismpc_core.scenario import load_scenario
    from ismpc_core.sim.lip_walk import planner_config_for, run_lip_walk
    path = Path(__file__).resolve().parents[2] / 'config' / 'scenarios' / 'direction_change.yaml'
    scenario = replace(load_scenario(path), duration=4.0)
    logs = {}
    for name in ('piqp', 'clarabel'):
        if name not in available_solvers():
            pytest.skip(f'{name} not installed')
        config = replace(planner_config_for(scenario), solver=name)
        logs[name] = run_lip_walk(scenario, config, snapshot_every=0)
        assert np.all(logs[name].status == int(PlannerStatus.OK))
    assert np.max(np.abs(logs['piqp'].com - logs['clarabel'].com)) < 1e-4


@pytest.mark.skipif('clarabel' not in available_solvers(), reason='clarabel not installed')
def test_condensed_planner_qp_has_the_sparse_optimum():
    # `ismpc bench --backends` compares against the condensed (dense) formulation: it must be
    # the same problem, i.e. its optimum mapped back (x = T y + t) is the sparse one's
    from ismpc_ros.commands.bench import _Condensed, _planner_qps
    qps, planner = _planner_qps(60, 5)
    P, q, A, lower, upper = qps[-1]
    sparse = make_solver('clarabel', tol=1e-10)
    sparse.setup(P, q, A, lower, upper)
    x = sparse.solve().x
    condensed = _Condensed(planner.qp, P, A)
    Pc, qc, Ac, lc, uc, t = condensed.form(P, q, A, lower, upper)
    Pp, Ap = condensed.pattern(lc.size)
    Pp.data, Ap.data = Pc, Ac
    dense = make_solver('clarabel', tol=1e-10)
    dense.setup(Pp, qc, Ap, lc, uc)
    y = dense.solve().x
    x_dense = condensed.T @ y + t
    z = np.concatenate([planner.layout.index(b) for b in ('zx', 'zy', 'ux', 'uy')])
    np.testing.assert_allclose(x_dense[z], x[z], atol=1e-6)


def _optional(cls):
    pytest.importorskip(cls.name)  # the optional solvers: pip install -e '.[solvers]'
    return cls()


@pytest.mark.parametrize('make', [lambda: OsqpSolver(OsqpSettings(eps_abs=1e-5, eps_rel=1e-5)),
                                  lambda: _optional(ClarabelSolver),
                                  lambda: _optional(PiqpSolver)],
                         ids=['osqp', 'clarabel', 'piqp'])
def test_planner_takes_each_solver_and_walks(make):
    # GaitPlanner(solver=...) deep-copies the solver for its recovery QP; the solvers keep
    # their module, which deepcopy refused ("cannot pickle 'module' object"), so the
    # documented argument failed with every solver of this module
    solver = make()
    planner = GaitPlanner(GaitPlannerConfig(), solver=solver)
    assert planner.qp.solver is solver
    assert planner.recovery_qp.solver is not solver
    assert type(planner.recovery_qp.solver) is type(solver)
    planner.reset(0.0, np.zeros(2))
    com, vel = np.zeros(2), np.zeros(2)
    for k in range(60):
        out = planner.step(PlannerObservation(com, vel), VelocityReference(0.1), k * 0.01)
        assert out.status is PlannerStatus.OK, out.message
        com, vel = out.com_position[:2], out.com_velocity[:2]
    assert com[0] > 0.0


def test_a_set_up_solver_is_not_copied():
    solver = OsqpSolver()
    twin = copy.deepcopy(solver)           # before setup: a copy with its own settings
    assert twin.settings == solver.settings and twin._osqp is solver._osqp
    P = sp.csc_matrix(np.eye(2))
    A = sp.csc_matrix(np.eye(2))
    solver.setup(P, np.zeros(2), A, -np.ones(2), np.ones(2))
    with pytest.raises(TypeError, match='before its setup'):
        copy.deepcopy(solver)
