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

from dataclasses import dataclass, field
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
    # the landing foot as a function of the slots: foot_c0 + foot_w @ f (set by the planner;
    # None = the constant `position`), and the region it gives (set by represent())
    foot_c0: np.ndarray | None = None
    foot_w: np.ndarray | None = None
    foot_repr: tuple | None = field(default=None, repr=False)
    c0: np.ndarray = field(default_factory=lambda: np.zeros(2))
    weights: np.ndarray | None = None


def plan_yaws(previous_yaw: float, count: int, yaw_rate: float, step_duration: float,
              max_rotation: float) -> np.ndarray:
    """Yaws of the next `count` feet: each turns yaw_rate * T_step from the previous one,
    bounded to +-max_rotation (the relative rotation of consecutive feet).

    Returns:
        shape (count,) [rad].
    """
    delta = float(np.clip(yaw_rate * step_duration, -max_rotation, max_rotation))
    return previous_yaw + delta * np.arange(1, count + 1)


def candidate_offset(previous_side: Side, previous_yaw: float, side: Side, yaw: float,
                     velocity, step_duration: float, width: float) -> np.ndarray:
    """d_j = f_j - f_(j-1) of the candidate footstep (module docstring) [m]."""
    psi = previous_yaw + float(wrap_angle(yaw - previous_yaw)) / 2.0
    return (-rotation(previous_yaw) @ midline_offset(previous_side, width)
            + rotation(psi) @ (np.asarray(velocity, dtype=float) * step_duration)
            + rotation(yaw) @ midline_offset(side, width))


@dataclass
class Regions:
    """ZMP regions at a run of samples (ismpc_core.constraints.ZmpRegion reads these).

    Attributes:
        centres: constant part c0 of the centres (n, 2) [m].
        weights: dependence on the footstep slots (n, S).
        yaws: box yaw (n,) [rad].
        half_sizes: box half sides along its own axes (n, 2) [m].
    """

    centres: np.ndarray
    weights: np.ndarray
    yaws: np.ndarray
    half_sizes: np.ndarray

    def evaluate(self, footsteps) -> np.ndarray:
        """Actual centres (n, 2) for footstep slot values (S, 2)."""
        return self.centres + self.weights @ np.asarray(footsteps).reshape(-1, 2)


def regions_at(supports: list[Support], samples: np.ndarray, ds_samples: int, n_slots: int,
               step_half: np.ndarray, stand_half: np.ndarray) -> Regions:
    """Regions of the schedule at the given sample indices.

    supports must be ordered by touchdown, the first one active at samples[0] or earlier, each
    with its c0/weights filled (see represent()).
    """
    T = np.array([s.touchdown for s in supports])
    C0 = np.array([s.c0 for s in supports])
    W = np.array([s.weights for s in supports]).reshape(len(supports), n_slots)
    Y = np.array([s.yaw if s.kind is SupportKind.STEP else _stand_yaw(s) for s in supports])
    H = np.array([step_half if s.kind is SupportKind.STEP else stand_half for s in supports])
    idx = np.searchsorted(T, samples, side='right') - 1
    idx = np.maximum(idx, 0)
    if ds_samples > 0:
        a = np.clip((samples - T[idx]) / ds_samples, 0.0, 1.0)
    else:
        a = np.ones(samples.shape)
    a = np.where(idx == 0, 1.0, a)  # the first support listed is fully active
    prev = np.maximum(idx - 1, 0)
    b = 1.0 - a
    centres = b[:, None] * C0[prev] + a[:, None] * C0[idx]
    weights = b[:, None] * W[prev] + a[:, None] * W[idx]
    yaws = Y[prev] + a * wrap_angle(Y[idx] - Y[prev])
    half = b[:, None] * H[prev] + a[:, None] * H[idx]
    return Regions(centres, weights, yaws, half)


def _stand_yaw(support: Support) -> float:
    return support.yaw + float(wrap_angle(support.other_yaw - support.yaw)) / 2.0


def represent(supports: list[Support], n_slots: int) -> None:
    """Fill c0/weights of each support from its position, slot and kind (in place).

    A STEP on a slot has weight 1 there; a committed STEP is a constant; a STAND is the mean of
    its landing foot (slot or constant) and the foot before it (the previous support's foot).
    """
    previous = None
    for s in supports:
        if s.foot_w is None:
            c0, w = np.asarray(s.position, dtype=float).copy(), np.zeros(n_slots)
        else:
            c0, w = np.asarray(s.foot_c0, dtype=float).copy(), np.asarray(s.foot_w, float)
        foot = (c0, w)
        if s.kind is SupportKind.STAND:
            if previous is not None and previous.kind is SupportKind.STEP:
                pc0, pw = previous.foot_repr
                c0 = 0.5 * (c0 + pc0)
                w = 0.5 * (w + pw)
                s.other_yaw = previous.yaw
            elif s.other_position is not None:
                c0 = 0.5 * (c0 + np.asarray(s.other_position, dtype=float))
                w = 0.5 * w
        s.foot_repr = foot
        s.c0, s.weights = c0, w
        previous = s
