"""The gait planner closed on an exactly integrated LIP, driven by a scenario (Sect. V on the LIP).

Per tick: the planner gets the LIP's CoM position and velocity and the scenario's reference,
the LIP integrates the planned ZMP velocity over delta. A push acts on the LIP as an
instantaneous CoM-velocity jump of force * duration / mass at its start time (the paper's
Fig. 7). Everything checked here is checked against the planner's *outputs* (footsteps, phase,
ZMP), independently of its QP internals.
"""

from dataclasses import dataclass, field
import math

import numpy as np

from ismpc_core.footsteps import wrap_angle
from ismpc_core.gait import kinematic_yaw
from ismpc_core.geometry import convex_hull, polygon_violation, rectangle_corners
from ismpc_core.lip import LipModel
from ismpc_core.planner import GaitPlanner, GaitPlannerConfig
from ismpc_core.scenario import Scenario
from ismpc_core.types import Phase, PlannerObservation, PlannerStatus, Side

DEFAULT_MASS = 5.3  # [kg] NAO H25


@dataclass
class LipWalkLog:
    """Time series of a LIP walk (arrays over ticks).

    Attributes:
        times: t_k [s]; com, com_velocity, zmp: LIP state at t_k (before the tick) [m, m/s].
        heading: planner heading at t_k [rad]; reference: (vx, vy, wz) commanded at t_k.
        status: PlannerStatus per tick; tick_time [s]; stability_residual [m].
        zmp_violation: distance of z^k outside its support (single-support square or the hull
            of the two squares in double support) [m]; kinematic_violation [m] and
            rotation_violation [rad] of the planned footsteps of the tick.
        support: (xmin, xmax, ymin, ymax) [m] of the ZMP's region per tick (the region of
            zmp_violation).
        footsteps: (t_k, footsteps) snapshots every `snapshot_every` ticks; pushes: (t, dv).
        landed: (side, x, y, yaw, touchdown) of each support foot as it became the contact.
    """

    times: np.ndarray
    com: np.ndarray
    com_velocity: np.ndarray
    zmp: np.ndarray
    heading: np.ndarray
    reference: np.ndarray
    status: np.ndarray
    tick_time: np.ndarray
    stability_residual: np.ndarray
    zmp_violation: np.ndarray
    kinematic_violation: np.ndarray
    rotation_violation: np.ndarray
    support: np.ndarray | None = None  # (xmin, xmax, ymin, ymax) of the ZMP's region per tick
    footsteps: list = field(default_factory=list)
    pushes: list = field(default_factory=list)
    landed: list = field(default_factory=list)
    final_footsteps: list = field(default_factory=list)
    stop_tolerance: float = 0.01


def _rot_t(yaw):
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, s], [-s, c]])


def support_violation(zmp, phase: Phase, footsteps, half: float) -> float:
    """z outside the support: the contact's square, or the hull of both in double stance."""
    contacts = footsteps[:2] if phase is Phase.DOUBLE_STANCE else footsteps[:1]
    corners = np.vstack([rectangle_corners(f.position, f.yaw, half) for f in contacts])
    return polygon_violation(zmp, convex_hull(corners))


def support_extent(phase: Phase, footsteps, half: float) -> tuple[float, float, float, float]:
    """(xmin, xmax, ymin, ymax) [m] of the region `support_violation` measures against."""
    contacts = footsteps[:2] if phase is Phase.DOUBLE_STANCE else footsteps[:1]
    corners = np.vstack([rectangle_corners(f.position, f.yaw, half) for f in contacts])
    low, high = corners.min(axis=0), corners.max(axis=0)
    return float(low[0]), float(high[0]), float(low[1]), float(high[1])


def footstep_violations(footsteps, config: GaitPlannerConfig) -> tuple[float, float]:
    """(kinematic [m], rotation [rad]) violation of consecutive footsteps of a plan.

    Consecutive entries of different sides are checked in the frame the planner's kinematic
    box uses (`kinematic_frame`: the first one's, or midway between the two; step length,
    lateral minimum and maximum); a final side-by-side pair uses the stop tolerance.
    """
    kin, rot = 0.0, 0.0
    for a, b in zip(footsteps, footsteps[1:]):
        if a.side is b.side:
            continue
        frame = kinematic_yaw(config.kinematic_frame, a.yaw, b.yaw)
        local = _rot_t(frame) @ (np.asarray(b.position) - np.asarray(a.position))
        lat = local[1] if b.side is Side.LEFT else -local[1]
        along_lo, along_hi = -config.step_length_backward, config.step_length_forward
        kin = max(kin, along_lo - local[0], local[0] - along_hi,
                  config.lateral_distance_min - lat, lat - config.lateral_distance_max)
        rot = max(rot, abs(float(wrap_angle(b.yaw - a.yaw))) - config.max_rotation)
    return max(kin, 0.0), max(rot, 0.0)


def planner_config_for(scenario: Scenario, base: GaitPlannerConfig | None = None
                       ) -> GaitPlannerConfig:
    """The planner configuration with the scenario's `planner:` overrides applied.

    Raises:
        ConfigError: an unknown or rejected override.
    """
    base = base or GaitPlannerConfig()
    values = {name: getattr(base, name) for name in base.__dataclass_fields__}
    values.update(scenario.planner)
    return GaitPlannerConfig.from_dict(values)


def run_lip_walk(scenario: Scenario, config: GaitPlannerConfig | None = None,
                 mass: float = DEFAULT_MASS, snapshot_every: int = 10, solver=None
                 ) -> LipWalkLog:
    """Walk the scenario with the gait planner on the LIP.

    Args:
        scenario: commands and pushes (pushes are CoM-velocity jumps on the LIP).
        config: planner configuration (default: defaults + the scenario's overrides).
        mass: robot mass for the pushes [kg].
        snapshot_every: keep the planned footsteps every this many ticks (for plots).
        solver: optional QP solver for the planner (tests inject failing ones).

    Raises:
        ConfigError: bad configuration or mass.
    """
    from ismpc_core.errors import ConfigError
    if not (math.isfinite(mass) and mass > 0.0):
        raise ConfigError('mass', f'must be positive, got {mass}')
    config = config or planner_config_for(scenario)
    planner = GaitPlanner(config, solver=solver)
    dt = config.sampling_period
    model = LipModel(config.com_height, config.gravity)
    planner.reset(0.0, np.zeros(2))
    state = np.zeros((3, 2))
    pushes = sorted(scenario.pushes, key=lambda p: p.t)
    n = int(round(scenario.duration / dt))
    rec = {key: [] for key in ('t', 'com', 'vel', 'zmp', 'heading', 'ref', 'status', 'tick',
                               'res', 'zv', 'kv', 'rv', 'support')}
    log_fs, log_push, landed = [], [], []
    half = config.zmp_box_size / 2.0
    last_contact = None
    out = None
    for k in range(n):
        t = k * dt
        while pushes and pushes[0].t <= t + 1e-9:
            p = pushes.pop(0)
            dv = np.asarray(p.impulse[:2]) / mass
            state = state.copy()
            state[1] += dv
            log_push.append((t, dv))
        ref = scenario.reference_at(t)
        out = planner.step(PlannerObservation(state[0].copy(), state[1].copy()), ref, t)
        rec['t'].append(t)
        rec['com'].append(state[0].copy())
        rec['vel'].append(state[1].copy())
        rec['zmp'].append(state[2].copy())
        rec['heading'].append(planner.heading)
        rec['ref'].append((ref.vx, ref.vy, ref.wz))  # the command (the error is vs it)
        rec['status'].append(int(out.status))
        rec['tick'].append(out.tick_time)
        rec['res'].append(out.stability_residual)
        rec['zv'].append(support_violation(state[2], out.phase, out.footsteps, half))
        rec['support'].append(support_extent(out.phase, out.footsteps, half))
        kv, rv = footstep_violations(out.footsteps, config)
        rec['kv'].append(kv)
        rec['rv'].append(rv)
        if out.phase is not Phase.DOUBLE_STANCE:
            contact = out.footsteps[0]
            key = (contact.side, round(contact.touchdown, 6))
            if key != last_contact:
                last_contact = key
                landed.append((int(contact.side), float(contact.position[0]),
                               float(contact.position[1]), float(contact.yaw),
                               float(contact.touchdown)))
        if snapshot_every and k % snapshot_every == 0:
            log_fs.append((t, out.footsteps))
        u = (out.zmp - state[2]) / dt
        state = model.integrate(state, u, dt)
    arr = {key: np.array(v) for key, v in rec.items()}
    return LipWalkLog(times=arr['t'], com=arr['com'], com_velocity=arr['vel'], zmp=arr['zmp'],
                      heading=arr['heading'], reference=arr['ref'], status=arr['status'],
                      tick_time=arr['tick'], stability_residual=arr['res'],
                      zmp_violation=arr['zv'], kinematic_violation=arr['kv'],
                      rotation_violation=arr['rv'], support=arr['support'].reshape(-1, 4),
                      footsteps=log_fs, pushes=log_push,
                      landed=landed, final_footsteps=list(out.footsteps) if out else [],
                      stop_tolerance=config.stop_tolerance)


def velocity_windows(log: LipWalkLog, transient: float = 1.5, window: float = 0.6):
    """(start, end, reference (3,), achieved (3,)) per window after transients.

    Windows of `window` (one gait period: the sway averages out) tile each constant-reference
    segment after its first `transient` seconds. Achieved (vx, vy) is the CoM displacement over
    the window in the heading frame at its middle; wz the heading change over the window.
    """
    t = log.times
    ref = log.reference
    change = np.flatnonzero(np.any(np.diff(ref, axis=0) != 0.0, axis=1)) + 1
    starts = np.concatenate([[0], change])
    ends = np.concatenate([change, [t.size]])
    out = []
    for s, e in zip(starts, ends):
        a = t[s] + transient
        while a + window <= t[e - 1] + 1e-9:
            i, j = np.searchsorted(t, [a - 1e-9, a + window - 1e-9])
            j = min(j, t.size - 1)
            mid = (i + j) // 2
            disp = _rot_t(log.heading[mid]) @ (log.com[j] - log.com[i])
            dt = t[j] - t[i]
            wz = float(wrap_angle(log.heading[j] - log.heading[i])) / dt
            out.append((t[i], t[j], ref[s].copy(), np.array([disp[0] / dt, disp[1] / dt, wz])))
            a += window
    return out


def at_rest(log: LipWalkLog, velocity_tolerance: float = 2e-3) -> bool:
    """Standing still at the end: both feet down side by side, CoM still and between them."""
    feet = log.final_footsteps
    if len(feet) != 2 or any(math.isfinite(f.liftoff) for f in feet):
        return False
    if np.linalg.norm(log.com_velocity[-1]) > velocity_tolerance:
        return False
    left, right = (feet[0], feet[1]) if feet[0].side is Side.LEFT else (feet[1], feet[0])
    local = _rot_t(right.yaw) @ (np.asarray(left.position) - np.asarray(right.position))
    if abs(local[0]) > log.stop_tolerance + 1e-6:
        return False
    axis = np.asarray(left.position) - np.asarray(right.position)
    s = float(axis @ (log.com[-1] - np.asarray(right.position)) / (axis @ axis))
    return 0.0 <= s <= 1.0


def walk_metrics(log: LipWalkLog) -> dict:
    """The metrics.json of `ismpc lip-walk` (see docs/paper.md)."""
    windows = velocity_windows(log)
    if windows:
        err = np.mean([np.abs(r - a) for _, _, r, a in windows], axis=0)
        velocity_error = {'vx': float(err[0]), 'vy': float(err[1]), 'wz': float(err[2])}
    else:
        velocity_error = {'vx': None, 'vy': None, 'wz': None}
    counts = {s.name: int(np.sum(log.status == int(s))) for s in PlannerStatus}
    res = log.stability_residual[np.isfinite(log.stability_residual)]
    return {
        'velocity_error': velocity_error,
        'velocity_windows': len(windows),
        'zmp_violation_max': float(np.max(log.zmp_violation)),
        'kinematic_violation_max': float(np.max(log.kinematic_violation)),
        'rotation_violation_max': float(np.max(log.rotation_violation)),
        'stability_residual_max': float(np.max(res)) if res.size else None,
        'status_counts': counts,
        'tick_p50': float(np.percentile(log.tick_time, 50)),
        'tick_p99': float(np.percentile(log.tick_time, 99)),
        'ended_at_rest': bool(at_rest(log)),
        'com_final': [float(v) for v in log.com[-1]],
        'duration': float(log.times[-1] + (log.times[1] - log.times[0])),
        'pushes': [{'t': float(t), 'dv': [float(v) for v in dv]} for t, dv in log.pushes],
    }
