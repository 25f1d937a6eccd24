"""Footstep timing and support regions, for assigned plans (Sect. III) and the planner (Sect. V).

A gait is a sequence of supports i = 0, 1, 2, ...: support 0 is the standing double support
(the region centred between the two feet); support i >= 1 begins at its touchdown time t_i with a
double-support phase of duration T_ds, during which the ZMP region slides linearly from
support i-1 to support i, followed by single support on support i until t_{i+1}:

    centre(t) = (1 - a) c_{i-1} + a c_i,   a = min(1, (t - t_i) / T_ds),   t_i <= t < t_{i+1}

(yaw interpolated the same way, along the shorter arc). The region is a box of the ZMP margin
size in the frame of that yaw; in single support it is the central square of the support foot
(eq. (6)), in double support it is one linear constraint (a box) moving from one foot to the
next, as Sect. III-B says. The robot starts in double support (support 0).
"""

from dataclasses import dataclass
import functools
import math

import numpy as np

from ismpc_core.errors import ConfigError, PlanError
from ismpc_core.types import Side


def wrap_angle(angle):
    """Wrap to [-pi, pi)."""
    return (np.asarray(angle) + math.pi) % (2.0 * math.pi) - math.pi


def phase_schedule(times, touchdowns, double_support_duration):
    """Support index and double-support progress at each time.

    Args:
        times: query times [s], shape (n,).
        touchdowns: t_i of supports 1..M-1 (support 0 has none), increasing, shape (M-1,).
        double_support_duration: T_ds [s] (0 = instantaneous switch).

    Returns:
        idx: support index i active at each time, shape (n,).
        a: progress in [0, 1] of the slide from support i-1 to i (1 = fully on support i).
    """
    times = np.asarray(times, dtype=float)
    touchdowns = np.asarray(touchdowns, dtype=float)
    idx = np.searchsorted(touchdowns, times + 1e-9, side='right')
    a = np.ones_like(times)
    moving = idx >= 1
    if double_support_duration > 0.0 and np.any(moving):
        since = times[moving] - touchdowns[idx[moving] - 1]
        a[moving] = np.clip(since / double_support_duration, 0.0, 1.0)
    return idx, a


@dataclass(frozen=True)
class SupportSequence:
    """An assigned footstep plan with timing.

    Attributes:
        centres: support region centres c_i, shape (M, 2) [m]; centres[0] is the standing
            double-support centre.
        yaws: support yaws, shape (M,) [rad].
        sides: side of each support foot (-1 for support 0 and any standing support).
        touchdowns: t_i of supports 1..M-1 [s], increasing.
        double_support_duration: T_ds [s].
        end_time: last time the plan covers [s] (inf when it ends standing).
    """

    centres: np.ndarray
    yaws: np.ndarray
    sides: np.ndarray
    touchdowns: np.ndarray
    double_support_duration: float
    end_time: float

    def __post_init__(self):
        M = len(self.centres)
        if np.shape(self.centres) != (M, 2) or len(self.yaws) != M or len(self.sides) != M:
            raise PlanError('centres, yaws and sides must describe the same supports')
        if len(self.touchdowns) != M - 1:
            raise PlanError(f'{M} supports need {M - 1} touchdown times')
        if np.any(np.diff(self.touchdowns) <= self.double_support_duration - 1e-12):
            raise PlanError('touchdowns must be increasing and longer apart than T_ds')
        if not np.all(np.isfinite(self.centres)):
            raise PlanError('support centres must be finite')

    def regions(self, times):
        """Region centres (n, 2) and yaws (n,) at the given times."""
        times = np.asarray(times, dtype=float)
        touchdowns, table, turns, touchdown_prev, table_prev = self._table
        # phase_schedule, without its masks: support idx, previous prev = max(idx - 1, 0)
        # (read through the tables shifted by one, x_prev[idx] = x[prev])
        idx = np.searchsorted(touchdowns, times + 1e-9, side='right')
        if self.double_support_duration > 0.0:
            since = times - touchdown_prev[idx]
            # np.clip(since / T_ds, 0, 1) as its two ufuncs
            a = np.where(idx >= 1, np.minimum(np.maximum(since / self.double_support_duration,
                                                         0.0), 1.0), 1.0)
        else:
            a = np.ones(times.shape)
        at_prev, at_idx = table_prev[idx], table[idx]
        c = (1.0 - a)[:, None] * at_prev[:, :2] + a[:, None] * at_idx[:, :2]
        # wrap(yaw_idx - yaw_prev) is turns[idx] (0 on support 0, where prev = idx = 0)
        yaw = at_prev[:, 2] + a * turns[idx]
        return c, yaw

    @functools.cached_property
    def _table(self):
        """(touchdowns, rows (centre x, centre y, yaw), turns = wrap(yaw_i - yaw_(i-1)), 0 for
        i = 0, and touchdowns and rows shifted by one: entry i is that of max(i - 1, 0)) as
        float arrays, computed once (the sequence is frozen)."""
        yaws = np.asarray(self.yaws, dtype=float)
        turns = np.zeros(yaws.shape)
        turns[1:] = wrap_angle(yaws[1:] - yaws[:-1])
        rows = np.column_stack([np.asarray(self.centres, dtype=float), yaws])
        touchdowns = np.asarray(self.touchdowns, dtype=float)
        # (no touchdown: nothing to shift; idx is then 0 and the entry is never read)
        touchdown_prev = np.concatenate([touchdowns[:1], touchdowns])
        rows_prev = np.concatenate([rows[:1], rows[:-1]])
        return touchdowns, rows, turns, touchdown_prev, rows_prev

    def phase(self, t: float) -> tuple[int, float]:
        """(support index, double-support progress) at time t."""
        idx, a = phase_schedule([t], self.touchdowns, self.double_support_duration)
        return int(idx[0]), float(a[0])

    def check_covers(self, t_end: float) -> None:
        """Raise PlanError if the plan ends before t_end."""
        if t_end > self.end_time + 1e-9:
            raise PlanError(
                f'footstep plan ends at t={self.end_time:.3f} s, inside the horizon '
                f'(which reaches t={t_end:.3f} s): extend the plan or end it standing')


def evenly_spaced_plan(n_steps: int, stride: float = 0.1, width: float = 0.1,
                       step_duration: float = 0.3, double_support_duration: float = 0.1,
                       start_time: float = 0.0, first_support: Side = Side.RIGHT,
                       end_standing: bool = False) -> SupportSequence:
    """The evenly spaced straight walk of Sect. IV.

    Feet start side by side at (0, +-width/2); support 1 is the `first_support` foot where it
    stands, then footstep i lands at x = i * stride on alternating sides, every step_duration.

    Args:
        n_steps: number of supports after the standing one (>= 1).
        stride: forward distance between consecutive footsteps [m].
        width: lateral distance between the feet [m].
        step_duration: T_step [s].
        double_support_duration: T_ds [s], < step_duration.
        start_time: touchdown time of support 1 (the end of standing) [s].
        first_support: foot that supports the first swing.
        end_standing: if True, a final standing support (centre between the last two feet)
            is appended and the plan covers all time; else it ends step_duration after the
            last touchdown.

    Raises:
        ConfigError: on out-of-range arguments.
    """
    if n_steps < 1:
        raise ConfigError('n_steps', f'must be >= 1, got {n_steps}')
    if not (0.0 <= double_support_duration < step_duration):
        raise ConfigError('double_support_duration',
                          f'must be in [0, step_duration={step_duration}), got '
                          f'{double_support_duration}')
    if width <= 0.0:
        raise ConfigError('width', f'must be positive, got {width}')
    centres = [(0.0, 0.0)]
    sides = [-1]
    side = first_support
    for i in range(n_steps):
        y = width / 2 if side is Side.LEFT else -width / 2
        centres.append((i * stride, y))
        sides.append(int(side))
        side = side.other()
    touchdowns = [start_time + i * step_duration for i in range(n_steps)]
    end_time = touchdowns[-1] + step_duration
    if end_standing:
        last_x = centres[-1][0]
        centres.append((last_x, 0.0))
        sides.append(-1)
        touchdowns.append(end_time)
        end_time = math.inf
    centres = np.array(centres, dtype=float)
    return SupportSequence(centres=centres, yaws=np.zeros(len(centres)),
                           sides=np.array(sides), touchdowns=np.array(touchdowns),
                           double_support_duration=double_support_duration,
                           end_time=end_time)


def anticipative_tail_constant(sequence: SupportSequence, t_horizon_end: float, dt: float,
                               omega: float, horizon_steps: int) -> np.ndarray:
    """s_beyond of the anticipative tail for an assigned plan, per axis.

    The ZMP velocity after the horizon is conjectured to follow the plan's region centres:
    u^(k+i) = (c(t_(k+i+1)) - c(t_(k+i))) / delta, i >= N, and
    s_beyond = sum_{i>=N} lambda^i u^(k+i), summed until lambda^i < 1e-12 or the plan ends.

    Returns:
        shape (2,) [m/s * samples].
    """
    lam = math.exp(-omega * dt)
    n_tail = int(math.ceil(math.log(1e-12) / math.log(lam)))
    times = t_horizon_end + dt * np.arange(n_tail + 1)
    times = times[times <= sequence.end_time + 1e-9] if math.isfinite(sequence.end_time) else times
    if times.size < 2:
        return np.zeros(2)
    centres, _ = sequence.regions(times)
    u = np.diff(centres, axis=0) / dt
    weights = lam ** (horizon_steps + np.arange(u.shape[0]))
    return weights @ u
