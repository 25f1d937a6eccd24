"""Closed-loop LIP simulation of an MPC scheme with assigned footsteps (Sect. III-C, IV).

The loop, per tick k: solve the QP from the current state, apply the first control sample,
integrate the plant exactly over delta. A failed QP (infeasible, or the solver gave up) does not
stop the run: the previous plan's next control is applied (the shifted previous plan) and the
failure is counted, so that a divergence shows as the growing CoM it is.
"""

from dataclasses import dataclass, field

import numpy as np

from ismpc_core.solvers import SolveStatus


@dataclass
class RunLog:
    """Time series of a run; arrays over ticks.

    Attributes:
        times: t_k [s], shape (K,).
        com: CoM (x, y) after each tick [m], shape (K, 2).
        zmp: ZMP (x, y) after each tick [m], shape (K, 2).
        zmp_centre: region centre at the same instants [m], shape (K, 2).
        zmp_violation: distance of the ZMP outside its box at those instants [m], shape (K,).
        status: solver status per tick, shape (K,).
        solve_time: solver time per tick [s]; tick_time: build + solve + extract [s].
        iterations: solver iterations per tick.
        stability_residual: |lhs - rhs| of (14) per tick [m] (nan without it).
        predictions: (t_k, zmp prediction (N, 2), com prediction (N, 2)) at a few ticks.
        diverged_at: first time |CoM - ZMP centre| exceeded the divergence bound [s] or None.
    """

    times: np.ndarray
    com: np.ndarray
    zmp: np.ndarray
    zmp_centre: np.ndarray
    zmp_violation: np.ndarray
    status: np.ndarray
    solve_time: np.ndarray
    tick_time: np.ndarray
    iterations: np.ndarray
    stability_residual: np.ndarray
    predictions: list = field(default_factory=list)
    diverged_at: float | None = None


def box_violation(point, centre, yaw: float, half_sizes) -> float:
    """Distance by which point lies outside the box (0 inside) along the box axes [m]."""
    c, s = np.cos(yaw), np.sin(yaw)
    d = np.asarray(point) - np.asarray(centre)
    local = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]])
    return float(max(0.0, np.max(np.abs(local) - np.asarray(half_sizes))))


def run_closed_loop(controller, duration: float, initial_state=None,
                    divergence_bound: float = 0.5, prediction_every: float = 0.0) -> RunLog:
    """Simulate `controller` (IsMpc or StandardMpc) on its exact plant for `duration` [s].

    Args:
        controller: has step(state, t), advance(state, control), com(state), zmp(state),
            plan, dt, config.zmp_box_size.
        duration: simulated time [s].
        initial_state: (3, 2) initial plant state (zeros: standing at the origin).
        divergence_bound: the run stops early once the CoM is this far from the ZMP region
            centre [m] (the pendulum has fallen for any practical purpose).
        prediction_every: keep the predictions every this many seconds (0 = never).
    """
    dt = controller.dt
    K = int(round(duration / dt))
    state = np.zeros((3, 2)) if initial_state is None else np.array(initial_state, float)
    half = np.full(2, controller.config.zmp_box_size / 2.0)
    logs = {name: [] for name in ('times', 'com', 'zmp', 'centre', 'viol', 'status', 'solve',
                                  'tick', 'iter', 'res')}
    predictions = []
    last_plan = None
    last_plan_age = 0
    diverged_at = None
    every = int(round(prediction_every / dt)) if prediction_every > 0 else 0
    for k in range(K):
        t = k * dt
        step = controller.step(state, t)
        if step.control is not None and step.status in (SolveStatus.SOLVED,
                                                        SolveStatus.INACCURATE):
            control = step.control
            last_plan = step
            last_plan_age = 0
            if every and k % every == 0:
                predictions.append((t, step.zmp_prediction, step.com_prediction))
        else:
            last_plan_age += 1
            control = np.zeros(2)
            if last_plan is not None and last_plan_age < controller.N:
                # shifted previous plan: its control at the current instant
                control = _plan_control(controller, last_plan, last_plan_age)
        state = controller.advance(state, control)
        centre, yaw = controller.plan.regions([t + dt])
        zmp = controller.zmp(state)
        com = controller.com(state)
        logs['times'].append(t + dt)
        logs['com'].append(com.copy())
        logs['zmp'].append(zmp.copy())
        logs['centre'].append(centre[0])
        logs['viol'].append(box_violation(zmp, centre[0], yaw[0], half))
        logs['status'].append(int(step.status))
        logs['solve'].append(step.solve_time)
        logs['tick'].append(step.solve_time + step.build_time)
        logs['iter'].append(step.iterations)
        logs['res'].append(step.stability_residual)
        if np.linalg.norm(com - centre[0]) > divergence_bound or not np.all(np.isfinite(state)):
            diverged_at = t + dt
            break
    arr = {k: np.array(v) for k, v in logs.items()}
    return RunLog(times=arr['times'], com=arr['com'], zmp=arr['zmp'], zmp_centre=arr['centre'],
                  zmp_violation=arr['viol'], status=arr['status'], solve_time=arr['solve'],
                  tick_time=arr['tick'], iterations=arr['iter'],
                  stability_residual=arr['res'], predictions=predictions,
                  diverged_at=diverged_at)


def _plan_control(controller, plan, age: int) -> np.ndarray:
    """Control of a stored plan `age` ticks after it was made (ZMP velocity or jerk)."""
    seq = plan.control_sequence
    return seq[age].copy() if seq is not None and age < seq.shape[0] else np.zeros(2)


def run_metrics(log: RunLog, transient: float = 2.0) -> dict:
    """The lip-compare metrics of a run (see `ismpc lip-compare`).

    Args:
        log: the run.
        transient: start transient excluded from the lateral statistics [s].
    """
    after = log.times > transient
    y = log.com[after, 1] if np.any(after) else log.com[:, 1]
    y_min, y_max = float(np.min(y)), float(np.max(y))
    span = y_max - y_min
    failures = int(np.sum(log.status >= int(SolveStatus.INFEASIBLE)))
    res = log.stability_residual[np.isfinite(log.stability_residual)]
    return {
        'bounded': log.diverged_at is None,
        'diverged_at': log.diverged_at,
        'com_y_min': y_min,
        'com_y_max': y_max,
        'asymmetry': float(abs(y_max + y_min) / span) if span > 0 else 0.0,
        'zmp_violation_max': float(np.max(log.zmp_violation)),
        'qp_failures': failures,
        'stability_residual_max': float(np.max(res)) if res.size else None,
        'solve_p50': float(np.percentile(log.solve_time, 50)),
        'solve_p99': float(np.percentile(log.solve_time, 99)),
        'tick_p50': float(np.percentile(log.tick_time, 50)),
        'tick_p99': float(np.percentile(log.tick_time, 99)),
        'iterations_p50': float(np.percentile(log.iterations, 50)),
        'simulated': float(log.times[-1]) if log.times.size else 0.0,
    }
