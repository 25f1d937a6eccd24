"""The physical limit beside the measurement: the largest 0.1 s push a LIP captures (issue 29).

For each cell of `benchmarks/robot_limits.py` (4 directions x 3 phases) the largest force F,
held for 0.1 s on the CoM of a LIP with the robot's numbers, that the LIP can still capture in
at most three steps, with the CoP anywhere in the support polygon and the footsteps anywhere
in the planner's kinematic box: (a) on the fixed schedule, (b) with every single support's
duration free in [T_min, T_max], each with and without the ankle-torque limit on the CoP.
Printed beside the measured margins (feedback on / off) as a fraction of the bound.

    python benchmarks/push_bounds.py [--measured robot_limits.json] [--t-max 0.4]
        [--t-min-from liftoff|push] [--first-landing free|frozen] [--json FILE]

numpy only (and the planner's configuration, config/gait_planner.yaml, read through
ismpc_core.planner.GaitPlannerConfig); no simulator, no asserts.

The model
---------
LIP, eq. (1) of the paper with the push: per axis x_ddot = omega^2 (x - p) + F / m, omega =
sqrt(g / h), h the planner's com_height (0.25 m), m = 5.305 kg (NAO.md). Its divergent
component (the paper's x_u, the DCM) xi = x + x_dot / omega obeys

    xi_dot = omega (xi - p) + F / (m omega) = omega (xi - (p - s)),   s = F / (m omega^2),

so a force held on the CoM acts on the DCM exactly as the CoP moved back by s = F h / (m g)
for as long as it lasts (no impulse approximation; F = 33.6 N is s = 0.161 m). Over an
interval of length tau with p constant and the push on for its first a <= tau,

    xi(tau) = p + (xi0 - p) e^{omega tau} + s (e^{omega tau} - e^{omega (tau - a)}).    (A)

The convergent component x - x_dot / omega converges whatever p does, so capture is a matter
of xi alone: the LIP is captured when xi lies in the support polygon after the push, since
then p = xi holds xi still and x converges to it (a bounded stand). Off the polygon xi runs
away from every admissible p (xi_dot has the sign of xi - p), so it can enter the polygon
only when the polygon grows, at a touchdown, or while the push still acts: capture is checked
at each touchdown after the push's end and, when the push ends within a double support, at
its end (within three touchdowns after the push starts).

Per axis everything is relative to the current support foot: r = xi - c (c the sole centre).
The single support's CoP interval is the sole's, [lo, hi] (+-0.080 m along, +-0.0444 m
across); with the ankle-torque limit it is also within ankle +- tau_max / (m g) (the ground
reaction's moment about the ankle, m g (p - ankle), is what the ankle holds): the ankle axis
is 30 mm behind and 5.62 mm inward of the sole centre (ismpc_sim_bridge/model/table.py,
SOLE_*_IN_ANKLE), tau_max = 3.02 N m of ankle pitch and 3.348 N m of ankle roll (NAO.md), so
along [-0.080, -0.030 + 0.058 = +0.028] m (the toe's +0.080 is out of reach) and across
the roll limit (64 mm) is beyond both edges (50.0 / 38.8 mm from the ankle): it never binds.
Since r(tau) of (A) increases with r0 and decreases with p, the set of r reachable from an
interval [r_lo, r_hi] is the interval

    [hi + (r_lo - hi) e + s k,  lo + (r_hi - lo) e + s k],   e = e^{omega tau},
                                                             k = e - e^{omega (tau - a)},

the CoP held at the edge that best opposes the excursion (hi against the low end, lo against
the high end). A step places the next sole centre at c' = c + d, d in the box [d_lo, d_hi]
(relative to the support foot, as the planner's constraint has it: along
[-step_length_backward, step_length_forward] = [-0.06, 0.08] m, across [lateral_distance_min,
lateral_distance_max] = [0.095, 0.16] m toward the landing foot's side: no crossing), so
r' = r - d. In the double support that follows, the CoP interval relative to c' is that of
the convex hull of both soles, projected on the axis: [lo_ds(d), hi_ds(d)] = [lo + min(0, -d),
hi + max(0, -d)]; with the ankle limit it is the best over the load split f + (W - f) = W =
m g, each sole's moment about its own ankle f_i (p_i - ankle_i) within its sole and
+-tau_max: W p = f_new a_new + f_old a_old + M_new + M_old, concave (hi) / convex (lo) piecewise
linear in f, so its extremes are among f in {0, W} and the kinks (where f_i x (edge - ankle) =
tau_max). hi_ds is convex in d and lo_ds concave (a maximum / minimum of functions linear in d), so
the new interval's ends (the maximum of a convex function of d, the minimum of a concave one) are
at d_lo or d_hi: the reachable set after a step and its double support is again an interval,
computed from both ends of the box. At a touchdown (push over) the interval relative to the old
foot meets the union over d of the hulls relative to it, [min_d lo_ds(d) + d, max_d hi_ds(d) + d],
again at the box's ends; a push ending within a double support is checked on a grid of d.

Timing: the push starts at the cell's time (robot_limits.PHASES: 0.05 s into the 0.2 s single
support in both single-support cells, 0.175 s into it in `double`, 0.025 s before the landing
that starts that double support; its centre is in the double support). Fixed: every single
support 0.2 s, every double support 0.05 s (config/gait_planner.yaml). Free: the current single
support ends (the swing foot lands) at a total duration T_1 in [T_min, T_max] (not before the
push starts), the two after it last T_2, T_3 in [T_min, T_max]; double supports stay 0.05 s;
swept on a 0.01 s grid (`--t-min-from push`: T_1 counted from the push's start instead, the
convention of issue 29's figures; it leaves the `double` cell's fixed 0.025 s out of its grid).
`--first-landing frozen` holds the first footstep at its nominal place when the push starts
within the planner's freeze_time of its touchdown (the `double` cell). The two axes share the
timing and must be captured at the same touchdown; the unpushed one starts on the nominal
gait.

The nominal state at the push: the periodic LIP gait of walking at 0.08 m/s on the schedule
(0.02 m steps, sole centres foot_separation = 0.111 m apart), the ZMP at the support sole's
centre in single support and moving linearly from sole to sole in double support; xi is
the stable solution, eq. (3) of the paper, xi(t) = omega int_t^inf e^{-omega (tau - t)} p(tau)
dtau. The left and right single-support cells are mirror images here: the same bound.

Bisection on F in [0, 300] N to 0.05 N per cell.

What the bound leaves out: swing-leg speed (a foot may land anywhere in the box however late
in its swing it is retargeted), the double support hull's corners (per axis, the hull is its
projection), the angular momentum of the body (the LIP has none), friction (0.7 is far from
binding at these forces) and the torque of every joint but the ankle.

The measured margins: `--measured FILE` reads robot_limits.py's --json output
(`push['<phase>/<direction>/<on|off>']['force']`); without it, MEASURED below, copied from
docs/push-recovery.md's "Push margins" table (the bisection with the ankle roll damper).
"""

import argparse
import itertools
import json
import math
from pathlib import Path
import sys

import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this tree, not an installed copy

from ismpc_core.planner import GaitPlannerConfig

REPO = Path(__file__).resolve().parents[1]
PLANNER_YAML = REPO / 'config' / 'gait_planner.yaml'

MASS = 5.305  # [kg] NAO H25 V5 (NAO.md, "Masses")
PUSH_DURATION = 0.1  # [s]
WALK_SPEED = 0.08  # [m/s] robot_limits.WALK_SPEED
STEPS = 3  # capture within this many touchdowns after the push starts
T_MAX = 0.4  # [s] longest single support of the free timing
T_MINS = (0.15, 0.10)  # [s] issue 29's two lower bounds of a single support
TIMING_GRID = 0.01  # [s]
# the sole about the ankle axis (ismpc_sim_bridge/model/table.py, SOLE_*_IN_ANKLE: 110 mm to
# the front edge, 50 to the back, 50.02 outward, 38.78 inward); sole frame = the sole centre
SOLE_FRONT_IN_ANKLE = 0.110  # [m]
SOLE_BACK_IN_ANKLE = 0.050  # [m]
SOLE_OUTER_IN_ANKLE = 0.05002  # [m]
SOLE_INNER_IN_ANKLE = 0.03878  # [m]
ANKLE_PITCH_TORQUE = 3.02  # [N m] NAO.md: L/RAnklePitch effort 3.023 / 3.0226
ANKLE_ROLL_TORQUE = 3.348  # [N m] NAO.md: L/RAnkleRoll
# the cells (robot_limits.PHASES): single support elapsed at the push's start [s], the
# support foot then (+1 left, -1 right), robot_limits' lateral sign of "the swing foot"
PHASES = {'left_single': (0.05, 1, -1), 'right_single': (0.05, -1, 1),
          'double': (0.175, 1, 1)}
DIRECTIONS = ('away_from_swing', 'toward_swing', 'forward', 'backward')
# docs/push-recovery.md, "Push margins" (robot_limits.py --push-only --feedback on off, with
# the ankle roll damper): (on, off) [N]
MEASURED = {
    ('left_single', 'away_from_swing'): (22.5, 22.5),
    ('left_single', 'toward_swing'): (24.8, 27.0),
    ('left_single', 'forward'): (20.2, 20.2),
    ('left_single', 'backward'): (20.2, 22.5),
    ('right_single', 'away_from_swing'): (20.2, 22.5),
    ('right_single', 'toward_swing'): (27.0, 27.0),
    ('right_single', 'forward'): (18.0, 20.2),
    ('right_single', 'backward'): (20.2, 22.5),
    ('double', 'away_from_swing'): (22.5, 27.0),
    ('double', 'toward_swing'): (27.0, 27.0),
    ('double', 'forward'): (18.0, 20.2),
    ('double', 'backward'): (22.5, 27.0),
}


def planner_config(path: Path = PLANNER_YAML) -> GaitPlannerConfig:
    """The robot's gait planner configuration (the YAML's planner.* over the defaults)."""
    data = yaml.safe_load(path.read_text())
    return GaitPlannerConfig.from_dict(data['/**/gait_planner']['ros__parameters']['planner'])


class Model:
    """The LIP, the sole and the kinematic box of one configuration (per axis: 0 x, 1 y).

    Args:
        config: the planner's configuration (com_height, gravity, step and double support
            durations, the box, foot_separation).
        mass: [kg].
        ankle_limit: bound the CoP by the ankle torques (else the sole alone).
        push_duration: [s].
        first_landing: 'free' (the first footstep after the push anywhere in the box) or
            'frozen' (where the unpushed gait puts it when the push starts less than the
            planner's freeze_time before its nominal touchdown: a footstep too close to its
            touchdown to be moved; only the `double` cell's, 0.025 s).
    """

    def __init__(self, config: GaitPlannerConfig, mass: float = MASS,
                 ankle_limit: bool = False, push_duration: float = PUSH_DURATION,
                 first_landing: str = 'free'):
        if first_landing not in ('free', 'frozen'):
            raise ValueError(f"first_landing: 'free' or 'frozen', got {first_landing!r}")
        self.first_landing = first_landing
        self.config = config
        self.mass = mass
        self.omega = math.sqrt(config.gravity / config.com_height)
        self.weight = mass * config.gravity  # [N]
        self.push_duration = push_duration
        self.ds = config.double_support_duration
        self.ss = config.step_duration - config.double_support_duration
        inf = math.inf
        # per axis and side (+1 left, -1 right): (lo, hi) edge and the ankle, relative to the
        # sole centre [m], and the ankle torque [N m]
        half_length = (SOLE_FRONT_IN_ANKLE + SOLE_BACK_IN_ANKLE) / 2.0
        ankle_x = -(SOLE_FRONT_IN_ANKLE - SOLE_BACK_IN_ANKLE) / 2.0
        half_width = (SOLE_OUTER_IN_ANKLE + SOLE_INNER_IN_ANKLE) / 2.0
        ankle_y = (SOLE_INNER_IN_ANKLE - SOLE_OUTER_IN_ANKLE) / 2.0  # left foot: inward = -y
        self.sole = {
            (0, 1): (-half_length, half_length, ankle_x),
            (0, -1): (-half_length, half_length, ankle_x),
            (1, 1): (-half_width, half_width, ankle_y),
            (1, -1): (-half_width, half_width, -ankle_y),
        }
        self.torque = (ANKLE_PITCH_TORQUE if ankle_limit else inf,
                       ANKLE_ROLL_TORQUE if ankle_limit else inf)

    def box(self, axis: int, side: int, step: int = 1, phase: str | None = None
            ) -> tuple[float, float]:
        """(d_lo, d_hi) [m] of a `side` foot landing relative to the support foot, the
        `step`-th after the push (1, 2, ...) of the cell `phase`."""
        c = self.config
        frozen = step == 1 and self.first_landing == 'frozen' and phase is not None and \
            self.ss - PHASES[phase][0] < c.freeze_time
        if frozen:
            d = WALK_SPEED * c.step_duration if axis == 0 else side * c.foot_separation
            return d, d
        if axis == 0:
            return -c.step_length_backward, c.step_length_forward
        if side > 0:
            return c.lateral_distance_min, c.lateral_distance_max
        return -c.lateral_distance_max, -c.lateral_distance_min

    def single(self, axis: int, side: int) -> tuple[float, float]:
        """CoP interval [m] of single support on a `side` sole, relative to its centre."""
        lo, hi, ankle = self.sole[axis, side]
        reach = self.torque[axis] / self.weight
        return max(lo, ankle - reach), min(hi, ankle + reach)

    def double(self, axis: int, new_side: int, d):
        """CoP interval [m] of double support on the new sole (centre 0) and the old one
        (centre -d), relative to the new: the projection of their hull, within the ankles'
        torques over the best load split (the module docstring)."""
        d = np.asarray(d, dtype=float)
        w, tau = self.weight, self.torque[axis]
        lo_n, hi_n, a_n = self.sole[axis, new_side]
        lo_o, hi_o, a_o = self.sole[axis, -new_side]
        # each sole's reach from its own ankle, forward (+) and back (-) [m]
        gaps = ((hi_n - a_n, a_n - lo_n), (hi_o - a_o, a_o - lo_o))
        # the load on the new sole at the ends and the kinks of the moments' saturation
        loads = [0.0, w] + [min(w, tau / g) for g in gaps[0]] + \
            [max(0.0, w - tau / g) for g in gaps[1]]
        his, los = [], []
        for f in loads:
            f_old = w - f
            base = f * a_n + f_old * (a_o - d)  # W x the CoP with both moments zero
            up = min(tau, f * gaps[0][0]) + min(tau, f_old * gaps[1][0])
            down = min(tau, f * gaps[0][1]) + min(tau, f_old * gaps[1][1])
            his.append((base + up) / w)
            los.append((base - down) / w)
        return np.min(los, axis=0), np.max(his, axis=0)

    def nominal_dcm(self, phase: str) -> np.ndarray:
        """(x, y) [m] of the nominal gait's DCM at the cell's push start, relative to the
        support sole's centre (the module docstring's periodic gait)."""
        elapsed, support, _ = PHASES[phase]
        c = self.config
        step_length = WALK_SPEED * c.step_duration
        n = 40
        # sole centres j = 0..n, alternating, j = 0 the support foot at the push
        centres = np.array([[j * step_length, support * (1 if j % 2 == 0 else -1) *
                             c.foot_separation / 2.0] for j in range(n + 1)])
        xi = centres[n] + np.array([WALK_SPEED / self.omega, 0.0])
        # backward from the last step: each step = double support (from j - 1 to j), then
        # single support on j; the stable solution of xi_dot = omega (xi - p), eq. (3)
        for j in range(n, 0, -1):
            xi = centres[j] + (xi - centres[j]) * math.exp(-self.omega * self.ss)
            slope = (centres[j] - centres[j - 1]) / self.ds
            xi = centres[j - 1] + slope / self.omega + (
                xi - centres[j] - slope / self.omega) * math.exp(-self.omega * self.ds)
        # xi at the start of the double support onto sole 0 is xi(double support of 1);
        # redo the last step for sole 0: its single support up to `elapsed`
        remaining = self.ss - elapsed
        return centres[0] + (xi - centres[0]) * math.exp(-self.omega * remaining) \
            - centres[0]


def _phase(r_lo, r_hi, tau, a, lo, hi, s, omega):
    """(A) on an interval: the reachable [r_lo, r_hi] after tau with the push on for its
    first a, the CoP in [lo, hi]."""
    e = np.exp(omega * tau)
    k = s * (e - np.exp(omega * (tau - a)))
    return hi + (r_lo - hi) * e + k, lo + (r_hi - lo) * e + k


def captured_axis(model: Model, axis: int, phase: str, shift: float, durations) -> np.ndarray:
    """Whether one axis is captured at touchdown 1..STEPS, per timing.

    Args:
        shift: s = F / (m omega^2) on this axis [m] (0: unpushed).
        durations: (t_1, T_2, T_3) arrays [s]: what remains of the current single support
            at the push's start, and the next two single supports.

    Returns:
        bool array (STEPS, *timing shape).
    """
    omega, p_end, ds = model.omega, model.push_duration, model.ds
    elapsed, support, _ = PHASES[phase]
    r0 = model.nominal_dcm(phase)[axis]
    shape = np.broadcast(*durations).shape
    r_lo, r_hi = np.full(shape, r0), np.full(shape, r0)
    t = np.zeros(shape)
    side = support
    out = []
    for k in range(STEPS):
        tau = np.broadcast_to(durations[k], shape)
        lo, hi = model.single(axis, side)
        a = np.clip(p_end - t, 0.0, tau)
        r_lo, r_hi = _phase(r_lo, r_hi, tau, a, lo, hi, shift, omega)
        t = t + tau
        # touchdown of the other foot
        new = -side
        d_lo, d_hi = model.box(axis, new, k + 1, phase)
        ends = []
        for d in (d_lo, d_hi):
            lo_d, hi_d = model.double(axis, new, d)
            ends.append((lo_d + d, hi_d + d))
        union_lo = min(e[0] for e in ends)
        union_hi = max(e[1] for e in ends)
        caught = (t >= p_end - 1e-12) & (r_lo <= union_hi) & (r_hi >= union_lo)
        # the push ends within this double support: checked there, on a grid of d
        within = (t < p_end) & (t + ds > p_end)
        if np.any(within):
            a_in = np.clip(p_end - t, 0.0, ds)
            for d in np.linspace(d_lo, d_hi, 41):
                lo_d, hi_d = model.double(axis, new, d)
                lo_end, hi_end = _phase(r_lo - d, r_hi - d, a_in, a_in, lo_d, hi_d, shift,
                                        omega)
                caught |= within & (lo_end <= hi_d) & (hi_end >= lo_d)
        out.append(caught)
        # through the double support, from both ends of the box
        a = np.clip(p_end - t, 0.0, ds)
        los, his = [], []
        for d in (d_lo, d_hi):
            lo_d, hi_d = model.double(axis, new, d)
            nlo, nhi = _phase(r_lo - d, r_hi - d, ds, a, lo_d, hi_d, shift, omega)
            los.append(nlo)
            his.append(nhi)
        r_lo, r_hi = np.minimum(*los), np.maximum(*his)
        t = t + ds
        side = new
    return np.array(out)


def timings(model: Model, phase: str, t_min: float | None, t_max: float = T_MAX,
            first_from: str = 'liftoff'):
    """(t_1, T_2, T_3) arrays: the fixed schedule (t_min None) or the free grid.

    Args:
        first_from: what [T_min, T_max] bounds of the current single support: its whole
            duration ('liftoff', the default) or what remains of it from the push's start
            ('push': issue 29's figures).
    """
    elapsed = PHASES[phase][0]
    if t_min is None:
        return (np.array([round(model.ss - elapsed, 6)]), np.array([model.ss]),
                np.array([model.ss]))
    if first_from == 'push':
        elapsed = 0.0
    grid = np.round(np.arange(t_min, t_max + 1e-9, TIMING_GRID), 6)
    first = np.unique(np.round(np.maximum(grid - elapsed, 0.0), 6))
    return np.meshgrid(first, grid, grid, indexing='ij')


def push_axes(direction: str, phase: str) -> tuple[int, float]:
    """(axis, sign) of a push (robot_limits.push_vector)."""
    swing = PHASES[phase][2]
    return {'forward': (0, 1.0), 'backward': (0, -1.0), 'toward_swing': (1, swing),
            'away_from_swing': (1, -swing)}[direction]


def capturable(model: Model, direction: str, phase: str, force: float, durations,
               ) -> np.ndarray:
    """Per timing: captured (both axes at the same touchdown) with a push of `force` [N]."""
    axis, sign = push_axes(direction, phase)
    shift = sign * force / (model.mass * model.omega ** 2)
    caught = None
    for ax in (0, 1):
        c = captured_axis(model, ax, phase, shift if ax == axis else 0.0, durations)
        caught = c if caught is None else caught & c
    return np.any(caught, axis=0)


def bound(model: Model, direction: str, phase: str, t_min: float | None,
          t_max: float = T_MAX, high: float = 300.0, tolerance: float = 0.05,
          first_from: str = 'liftoff'):
    """The largest capturable force [N] and a timing that captures it, by bisection.

    Returns:
        (force [N], (t_1, T_2, T_3) [s] of a capturing timing, or None if none captures 0).
    """
    durations = timings(model, phase, t_min, t_max, first_from)

    def ok(force):
        return capturable(model, direction, phase, force, durations)

    if not np.any(ok(0.0)):
        return 0.0, None
    lo, hi = 0.0, high
    if np.any(ok(hi)):
        lo = hi
    while hi - lo > tolerance:
        mid = 0.5 * (lo + hi)
        if np.any(ok(mid)):
            lo = mid
        else:
            hi = mid
    mask = ok(lo)
    index = np.unravel_index(int(np.argmax(mask)), mask.shape)
    timing = tuple(float(np.broadcast_to(d, mask.shape)[index]) for d in durations)
    return lo, timing


def simulate(model: Model, direction: str, phase: str, force: float, durations,
             dt: float = 1e-3) -> bool:
    """Forward simulation of the LIP's push axis (x, x_dot, the force on the CoM) under the
    bound's extreme policy: the CoP at the sole's (or hull's) edge in the push's direction,
    every foot at the box's end in it; captured when xi is in the support polygon at a
    touchdown after the push (or at the push's end). Independent of the interval algebra:
    exact per dt of the state (x, x_dot) with p and F constant.

    Args:
        durations: (t_1, T_2, T_3) [s].

    Returns:
        True if captured within STEPS touchdowns.
    """
    axis, sign = push_axes(direction, phase)
    omega, m = model.omega, model.mass
    _, support, _ = PHASES[phase]
    xi0 = model.nominal_dcm(phase)[axis]
    # the CoM at the nominal xi with zero convergent offset is enough: capture depends on xi
    x, v = xi0, 0.0
    foot, side, t = 0.0, support, 0.0
    previous = None  # the other foot in double support

    def polygon():
        lo, hi = model.single(axis, side)
        if previous is None:
            return foot + lo, foot + hi
        dlo, dhi = model.double(axis, side, foot - previous)
        return foot + float(dlo), foot + float(dhi)

    def advance(duration):
        nonlocal x, v, t
        n = max(1, int(round(duration / dt)))
        h = duration / n
        for _ in range(n):
            lo, hi = polygon()
            p = hi if sign > 0 else lo
            f = sign * force if t < model.push_duration - 1e-12 else 0.0
            # x_ddot = omega^2 (x - x_eq), x_eq = p - F / (m omega^2)
            x_eq = p - f / (m * omega ** 2)
            z = x - x_eq
            c, s = math.cosh(omega * h), math.sinh(omega * h)
            x, v = x_eq + z * c + v / omega * s, z * omega * s + v * c
            t += h

    def inside():
        lo, hi = polygon()
        return t >= model.push_duration - 1e-9 and lo - 1e-9 <= x + v / omega <= hi + 1e-9

    for k in range(STEPS):
        previous = None
        advance(durations[k])
        d_lo, d_hi = model.box(axis, -side, k + 1, phase)
        previous, foot, side = foot, foot + (d_hi if sign > 0 else d_lo), -side
        if inside():
            return True
        end = t + model.ds
        if t < model.push_duration < end:
            advance(model.push_duration - t)
            if inside():
                return True
        advance(end - t)
        if inside():
            return True
    return False


def measured_table(path: str | None) -> dict:
    """{(phase, direction): (on, off) [N]} from robot_limits.py --json, else MEASURED."""
    if path is None:
        return dict(MEASURED)
    data = json.loads(Path(path).read_text())['push']
    table = {}
    for phase, direction in itertools.product(PHASES, DIRECTIONS):
        row = tuple(data.get(f'{phase}/{direction}/{f}', {}).get('force') for f in ('on', 'off'))
        if any(v is not None for v in row):
            table[phase, direction] = row
    return table


def bounds_table(config: GaitPlannerConfig, t_max: float = T_MAX, first_from: str = 'liftoff',
                 first_landing: str = 'free') -> dict:
    """{(phase, direction): {(t_min or None, ankle_limit): (force, timing)}}."""
    models = {limit: Model(config, ankle_limit=limit, first_landing=first_landing)
              for limit in (False, True)}
    table = {}
    for phase, direction in itertools.product(PHASES, DIRECTIONS):
        table[phase, direction] = {
            (t_min, limit): bound(models[limit], direction, phase, t_min, t_max,
                                  first_from=first_from)
            for limit in (False, True) for t_min in (None, *T_MINS)}
    return table


def _fraction(value, of):
    return '-' if value is None or not of else f'{value / of:.2f}'


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--measured', help="robot_limits.py --json output (default: "
                                           "docs/push-recovery.md's table)")
    parser.add_argument('--t-max', type=float, default=T_MAX, help='[s] longest single support')
    parser.add_argument('--t-min-from', choices=('liftoff', 'push'), default='liftoff',
                        help="T_min bounds the current single support's whole duration "
                             "(liftoff) or what remains of it at the push (push: issue 29's "
                             'convention)')
    parser.add_argument('--first-landing', choices=('free', 'frozen'), default='free',
                        help='the first footstep after the push anywhere in the box, or, '
                             "within the planner's freeze_time of its touchdown, where the "
                             'unpushed gait puts it')
    parser.add_argument('--json', help='write the bounds here')
    args = parser.parse_args()
    config = planner_config()
    measured = measured_table(args.measured)
    table = bounds_table(config, args.t_max, args.t_min_from, args.first_landing)
    m = Model(config)
    toe = Model(config, ankle_limit=True).single(0, 1)[1]
    print(f'LIP: m {MASS} kg, h {config.com_height} m, omega {m.omega:.3f} 1/s; sole '
          f'{SOLE_FRONT_IN_ANKLE + SOLE_BACK_IN_ANKLE:.3f} x '
          f'{SOLE_OUTER_IN_ANKLE + SOLE_INNER_IN_ANKLE:.4f} m; box along '
          f'[-{config.step_length_backward}, {config.step_length_forward}] m, across '
          f'[{config.lateral_distance_min}, {config.lateral_distance_max}] m; schedule '
          f'{m.ss:.2f} s single + {m.ds:.2f} s double; T_max {args.t_max} s; ankle: CoP along '
          f'within [{m.sole[0, 1][0]:+.3f}, {toe:+.3f}] m of the sole centre in single '
          f'support')
    print(f'T_min bounds the current single support from {args.t_min_from}; the first '
          f'footstep after the push: {args.first_landing}')
    print(f'source of the measured margins: {args.measured or "docs/push-recovery.md"}\n')
    print('largest capturable 0.1 s push [N], within three steps: fixed timing / single '
          'support >= 0.15 s / >= 0.10 s; measured (feedback on / off) as a fraction of the '
          'fixed bound without and with the ankle limit')
    print('| push starts | direction | sole | sole, ankle limit | measured on / off | '
          'of fixed | of fixed, ankle |')
    print('|---|---|---|---|---|---|---|')
    out = {}
    for (phase, direction), cells in table.items():
        sole = ' / '.join(f'{cells[t, False][0]:.1f}' for t in (None, *T_MINS))
        ankle = ' / '.join(f'{cells[t, True][0]:.1f}' for t in (None, *T_MINS))
        on, off = measured.get((phase, direction), (None, None))
        fixed, fixed_ankle = cells[None, False][0], cells[None, True][0]
        text = ' / '.join('-' if v is None else f'{v:.1f}' for v in (on, off))
        print(f'| {phase} | {direction} | {sole} | {ankle} | {text} | '
              f'{_fraction(on, fixed)} / {_fraction(off, fixed)} | '
              f'{_fraction(on, fixed_ankle)} / {_fraction(off, fixed_ankle)} |')
        out[f'{phase}/{direction}'] = {
            'bounds': {f'{"fixed" if t is None else f"t_min_{t}"}/'
                       f'{"ankle" if limit else "sole"}': {'force': f, 'timing': timing}
                       for (t, limit), (f, timing) in cells.items()},
            'measured': {'on': on, 'off': off}}
    print('\ncapturing timings (remaining single support at the push, then the next two '
          'single supports [s]) at the bound, T_min 0.10 s, sole:')
    for (phase, direction), cells in table.items():
        timing = cells[T_MINS[-1], False][1]
        print(f'  {phase}, {direction}: ' + (', '.join(f'{v:.2f}' for v in timing)
                                              if timing else 'none'))
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
