"""Velocity-driven gait schedule: timing, orientation and candidates of the footsteps (Sect. V).

The gait is a sequence of supports on a fixed time grid (one touchdown every T_step, all times
in integer samples of delta). Support j begins at its touchdown T_j: the ZMP region slides in
T_ds from support j-1 to support j (the double-support box moving between the feet, linear in
the footstep positions because the timing is fixed), then stays on support j until T_(j+1).
Two kinds of support:

* STEP: one foot (the one that landed at T_j); region = the central square of that foot.
* STAND: both feet (the one that landed at T_j and the other); region = a box between the two
  foot centres. The robot starts in a STAND and comes to rest in one.

A support's region centre is c0 + sum_m weights[m] f_m, with f_m the footstep decision variables
("slots") of the current QP: a landed or frozen footstep is a constant (weights zero), a planned
one has weight 1 on its slot, a STAND is the mean of its two feet. Orientations are not decision
variables: they are planned first from the yaw-rate reference (closed form with a bound on the
relative rotation of consecutive feet), so every constraint written in a foot's frame stays
linear, as in the T-RO 2020 version of IS-MPC.

Candidate footsteps (for the anticipative tail and the optional footstep regulariser) follow the
velocity reference: with o_j = (0, +-w/2) the offset of foot j from the gait's midline (+ for the
left foot) and v the reference in the heading frame,

    f_j = f_(j-1) - R(theta_(j-1)) o_(j-1) + R(psi_j) v T_step + R(theta_j) o_j,
    psi_j = theta_(j-1) + wrap(theta_j - theta_(j-1)) / 2,

i.e. the midline point advances by v T_step per step (rotated by the mean heading of the step)
and each foot sits half the nominal width to its side. f_j is f_(j-1) plus a known offset.
"""

from dataclasses import dataclass
import enum
import math

import numpy as np

from ismpc_core.footsteps import wrap_angle
from ismpc_core.types import Side


class SupportKind(enum.IntEnum):
    """What the ZMP stands on during a support."""

    STAND = 0
    STEP = 1


def rotation(yaw: float) -> np.ndarray:
    """2-D rotation matrix of angle yaw [rad]."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]])


def midline_offset(side: Side, width: float) -> np.ndarray:
    """o: offset of a foot of `side` from the gait's midline in its own frame [m]."""
    return np.array([0.0, width / 2.0 if side is Side.LEFT else -width / 2.0])


@dataclass
class Support:
    """One support of the schedule.

    Attributes:
        kind: STEP or STAND.
        side: the foot that lands at `touchdown` (for the initial STAND: the foot that will
            support the first step).
        touchdown: T_j [samples since the planner's reset].
        yaw: heading of the landing foot [rad].
        position: landed, frozen or last planned sole centre (x, y) [m].
        committed: True once landed or frozen (the position no longer changes).
        slot: index of its footstep variable in the current QP (-1 if committed or beyond the
            horizon).
        other_position: for a STAND, the other foot's position (x, y) [m] when known.
        other_yaw: for a STAND, the other foot's yaw [rad].
        foot_c0: the landing foot as a function of the footstep slots f of the current QP:
            foot_c0 + f[foot_slot] (foot_slot -1: foot_c0 alone); None = the constant
            `position` (set by the planner each tick).
        foot_slot: see foot_c0.
    """

    kind: SupportKind
    side: Side
    touchdown: int
    yaw: float
    position: np.ndarray
    committed: bool = False
    slot: int = -1
    other_position: np.ndarray | None = None
    other_yaw: float = 0.0
    foot_c0: np.ndarray | None = None
    foot_slot: int = -1


def plan_yaws(previous_yaw: float, count: int, yaw_rate: float, step_duration: float,
              max_rotation: float) -> np.ndarray:
    """Yaws of the next `count` feet: each turns yaw_rate * T_step from the previous one,
    bounded to +-max_rotation (the relative rotation of consecutive feet).

    Returns:
        shape (count,) [rad].
    """
    # (np.clip of one float, as min/max: the same float, NaN included, at a tenth the cost)
    delta = float(min(max(yaw_rate * step_duration, -max_rotation), max_rotation))
    return previous_yaw + delta * np.arange(1, count + 1)


def candidate_offset(previous_side: Side, previous_yaw: float, side: Side, yaw: float,
                     velocity, step_duration: float, width: float) -> np.ndarray:
    """d_j = f_j - f_(j-1) of the candidate footstep (module docstring) [m]."""
    return candidate_offset_from(rotation(previous_yaw), midline_offset(previous_side, width),
                                 previous_yaw, rotation(yaw), midline_offset(side, width), yaw,
                                 np.asarray(velocity, dtype=float) * step_duration)


def candidate_offset_from(previous_rotation: np.ndarray, previous_offset: np.ndarray,
                          previous_yaw: float, rotation_now: np.ndarray, offset: np.ndarray,
                          yaw: float, advance: np.ndarray) -> np.ndarray:
    """`candidate_offset` from its parts, for a caller that has them already (a chain of
    candidates: each foot's rotation is the next one's previous rotation).

    d_j = -R(theta_(j-1)) o_(j-1) + R(psi_j) v T_step + R(theta_j) o_j, psi_j = theta_(j-1) +
    wrap(theta_j - theta_(j-1)) / 2 (module docstring).

    Args:
        previous_rotation: R(theta_(j-1)).
        previous_offset: o_(j-1) [m].
        previous_yaw: theta_(j-1) [rad].
        rotation_now: R(theta_j).
        offset: o_j [m].
        yaw: theta_j [rad].
        advance: v T_step, the reference velocity times the step duration [m].
    """
    psi = previous_yaw + wrap_float(yaw - previous_yaw) / 2.0
    return (-previous_rotation @ previous_offset + rotation(psi) @ advance
            + rotation_now @ offset)


@dataclass
class Regions:
    """ZMP regions at a run of samples (ismpc_core.constraints.ZmpRegion reads these).

    Attributes:
        centres: constant part c0 of the centres (n, 2) [m].
        weights: dependence on the footstep slots (n, S).
        yaws: box yaw (n,) [rad].
        half_sizes: box half sides along its own axes (n, 2) [m].
        box_values: optional ismpc_core.constraints.zmp.box_rows values of these samples.
        box_mid: the box centres in their own axes that come with box_values (n, 2) [m].
    """

    centres: np.ndarray
    weights: np.ndarray
    yaws: np.ndarray
    half_sizes: np.ndarray
    box_values: np.ndarray | None = None
    box_mid: np.ndarray | None = None

    def evaluate(self, footsteps) -> np.ndarray:
        """Actual centres (n, 2) for footstep slot values (S, 2)."""
        return self.centres + self.weights @ np.asarray(footsteps).reshape(-1, 2)


def support_table(supports: list[Support], n_slots: int, step_half, stand_half) -> np.ndarray:
    """Each support's region as one row [c0 (2), weights (S), half sides (2), yaw, dyaw].

    The centre is c0 + sum_m weights[m] f_m: a STEP's own foot (weight 1 on its slot, or a
    constant), a STAND the mean of its landing foot and the foot before it (the previous
    support's foot when that is a STEP, whose yaw becomes the STAND's other_yaw, in place;
    else its other_position). yaw is the box yaw (a STAND's: midway between its feet), dyaw
    = wrap(yaw_i - yaw_(i-1)) the turn from the previous row (0 for the first).

    Args:
        supports: ordered by touchdown.
        n_slots: S.
        step_half: half sides of a STEP's box (2,) [m].
        stand_half: half sides of a STAND's box (2,) [m].

    Returns:
        shape (len(supports), S + 6).
    """
    rows = []
    previous = None   # (support, its foot's c0, weights) of the previous row
    step_half = np.asarray(step_half, dtype=float).tolist()
    stand_half = np.asarray(stand_half, dtype=float).tolist()
    yaw_before = None
    for s in supports:
        w = [0.0] * n_slots
        if s.foot_c0 is None:
            c0 = np.asarray(s.position, dtype=float).tolist()
        else:
            c0 = np.asarray(s.foot_c0, dtype=float).tolist()
            if s.foot_slot >= 0:
                w[s.foot_slot] = 1.0
        foot = (s, c0, w)
        if s.kind is SupportKind.STAND:
            if previous is not None and previous[0].kind is SupportKind.STEP:
                _, pc0, pw = previous
                c0 = [0.5 * (c0[0] + pc0[0]), 0.5 * (c0[1] + pc0[1])]
                w = [0.5 * (a + b) for a, b in zip(w, pw)]
                s.other_yaw = previous[0].yaw
            elif s.other_position is not None:
                c0 = [0.5 * (c0[0] + float(s.other_position[0])),
                      0.5 * (c0[1] + float(s.other_position[1]))]
                w = [0.5 * a for a in w]
            yaw = _stand_yaw(s)
            half = stand_half
        else:
            yaw = float(s.yaw)
            half = step_half
        dyaw = 0.0 if yaw_before is None else wrap_float(yaw - yaw_before)
        rows.append(c0 + w + half + [yaw, dyaw])
        previous, yaw_before = foot, yaw
    return np.array(rows, dtype=float).reshape(len(supports), n_slots + 6)


def kinematic_yaw(frame: str, previous_yaw: float, yaw: float) -> float:
    """Yaw of the frame a landing foot's kinematic box is measured in [rad].

    Args:
        frame: 'previous' (the previous foot's yaw, theta_(j-1)) or 'midline' (midway
            between the two feet, theta_(j-1) + wrap(theta_j - theta_(j-1)) / 2); see
            GaitPlanner._kinematic_yaw for why it matters.
        previous_yaw: theta_(j-1) [rad].
        yaw: theta_j, the landing foot's [rad].
    """
    if frame == 'midline':
        return previous_yaw + wrap_float(yaw - previous_yaw) / 2.0
    return previous_yaw


def wrap_float(angle: float) -> float:
    """wrap_angle for one float (the same floor-mod arithmetic, bit for bit)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


class RegionBlend:
    """Regions of the schedule at a run of samples, from the supports' rows (support_table).

    At sample i the region is support idx_i's (the last landed by then) blended with the one
    before it: X_i = (1 - a_i) X_(idx-1) + a_i X_idx for the centre, weights and half sides,
    yaw_i = yaw_(idx-1) + a_i wrap(yaw_idx - yaw_(idx-1)), with a_i = clip((i - T_idx) /
    T_ds, 0, 1) the double-support progress (a = 1 on the first support listed). (idx, a)
    depend only on the touchdowns relative to the first sample, which the fixed timing makes
    periodic in the tick: they are computed once per such pattern and kept (up to
    `max_patterns`, then the table restarts).

    Args:
        ds_samples: T_ds [samples].
        n_slots: S.
        max_patterns: size of the pattern table.
    """

    def __init__(self, ds_samples: int, n_slots: int, max_patterns: int = 512):
        self.ds = int(ds_samples)
        self.S = int(n_slots)
        self.max_patterns = int(max_patterns)
        self._patterns: dict = {}

    def _pattern(self, touchdowns, first_sample: int, n_samples: int):
        key = (tuple(t - first_sample for t in touchdowns), n_samples)
        found = self._patterns.get(key)
        if found is not None:
            return found
        if len(self._patterns) >= self.max_patterns:
            self._patterns.clear()
        T = np.array(touchdowns)
        samples = first_sample + np.arange(n_samples)
        idx = np.searchsorted(T, samples, side='right') - 1
        idx = np.maximum(idx, 0)
        if self.ds > 0:
            a = np.clip((samples - T[idx]) / self.ds, 0.0, 1.0)
        else:
            a = np.ones(samples.shape)
        a = np.where(idx == 0, 1.0, a)  # the first support listed is fully active
        prev = np.maximum(idx - 1, 0)
        found = (idx, prev, a, (1.0 - a)[:, None], a[:, None])
        self._patterns[key] = found
        return found

    def regions(self, supports: list[Support], table: np.ndarray, first_sample: int,
                n_samples: int) -> 'Regions':
        """Regions at samples first_sample .. first_sample + n_samples - 1.

        supports must be ordered by touchdown, the first one active at first_sample or
        earlier; table is their support_table().
        """
        idx, prev, a, b2, a2 = self._pattern([s.touchdown for s in supports], first_sample,
                                             n_samples)
        S = self.S
        at_prev, at_idx = table[prev], table[idx]
        blend = b2 * at_prev + a2 * at_idx
        yaws = at_prev[:, S + 4] + a * at_idx[:, S + 5]
        return Regions(blend[:, :2], blend[:, 2:2 + S], yaws, blend[:, 2 + S:4 + S])


def _stand_yaw(support: Support) -> float:
    return support.yaw + float(wrap_angle(support.other_yaw - support.yaw)) / 2.0
