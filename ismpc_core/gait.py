"""Velocity-driven gait schedule: timing, orientation and candidates of the footsteps (Sect. V).

The gait is a sequence of supports on a fixed time grid (one touchdown every T_step, all times
in integer samples of delta; with the planner's step timing adaptation, ismpc_core.timing, the
touchdown after the last committed support may be shifted, and the grid goes on from it).
Support j begins at its touchdown T_j: the ZMP region slides in T_ds from support j-1 to
support j (the double-support box moving between the feet, linear in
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

`GaitSchedule` keeps the gait planner's schedule: the committed supports and the feet, the
supports to come from the reference, their slots in the QP, and the footsteps and phase the
planner reports.
"""

from dataclasses import dataclass
import enum
import math

import numpy as np

from ismpc_core.footsteps import wrap_angle
from ismpc_core.types import Phase, PlannedFootstep, Side, VelocityReference, planned_footstep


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
        anchored: the landed foot (both, for a STAND) has been replaced by the measured one
            (`GaitSchedule.anchor`).
        staggered: a closing STAND that may land up to `stop_stagger` along the other foot
            instead of `stop_tolerance` (the planner's second attempt at a stop).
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
    anchored: bool = False
    staggered: bool = False  # a closing STAND whose along box is stop_stagger (see box)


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
        inside_band: the weights are known to lie inside the sparsity band of
            ismpc_core.constraints.ZmpRegion (checked for the window they were cut from,
            `ZmpRegion.outside_band`), so that its values() need not check them again.
        box_bounds: optional (box_mid - half_sizes, box_mid + half_sizes), (n, 2) each [m],
            computed beforehand with box_values.
    """

    centres: np.ndarray
    weights: np.ndarray
    yaws: np.ndarray
    half_sizes: np.ndarray
    box_values: np.ndarray | None = None
    box_mid: np.ndarray | None = None
    inside_band: bool = False
    box_bounds: tuple | None = None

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
            GaitSchedule.kinematic_yaw for why it matters.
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


def walking_requested(ref: VelocityReference, deadband: float) -> bool:
    """A reference above the dead band in any component means walk [m/s, rad/s]."""
    return max(abs(ref.vx), abs(ref.vy), abs(ref.wz)) > deadband


class GaitSchedule:
    """The planner's gait: the committed supports, the feet, and the supports to come.

    Time is in samples k of delta since `reset` (`t0`). The committed supports (landed or
    frozen: their positions are final) end the past; every tick `schedule` continues them
    from the velocity reference (timing, sides, yaws and candidate positions, `chain`) and
    `assign` gives the footsteps inside the horizon their QP slots. `commit` freezes what is
    about to land. Starting and stopping are STANDs (module docstring).

    Args:
        config: the planner's parameters (ismpc_core.planner.GaitPlannerConfig: the timing,
            the step bounds, `kinematic_frame`, `velocity_deadband`, `freeze_time`,
            `start_delay`).
        tail_samples: samples past the horizon the schedule must reach (the anticipative
            tail's), 0 for the others.
    """

    def __init__(self, config, tail_samples: int = 0):
        self.config = config
        self.dt = dt = config.sampling_period
        self.N = config.horizon_steps
        self.S = config.footstep_slots
        self.n_step = config.step_samples
        self.n_ds = config.double_support_samples
        self.n_freeze = max(1, int(round(config.freeze_time / dt)))
        self.n_start = max(1, int(round(config.start_delay / dt)))
        self.n_tail = int(tail_samples)
        self._midline = config.kinematic_frame == 'midline'
        # the kinematic box of a landing foot per (kind, side), see box; read-only
        self._boxes = {}
        for kind in SupportKind:
            for side in Side:
                for staggered in (False, True):
                    lo, hi = self.box(Support(kind, side, 0, 0.0, np.zeros(2),
                                              staggered=staggered))
                    lo.flags.writeable = hi.flags.writeable = False
                    self._boxes[kind, side, staggered] = (lo, hi)
        self._origin2 = np.zeros(2)
        self._origin2.flags.writeable = False
        self._chains = {}
        self._slot_boxes = {}  # assign's boxes per slot tuple
        self._walking = (None, False)  # (the last reference, walking) of walking()
        self.reset(0.0, np.zeros(2), np.zeros(2), 0.0)

    def reset(self, time: float, left, right, yaw: float) -> None:
        """Standing at `time` [s] (sample 0) on the soles `left` and `right` (x, y) [m]."""
        self.t0 = float(time)
        self.feet = {Side.LEFT: (left, float(yaw)), Side.RIGHT: (right, float(yaw))}
        stand = Support(SupportKind.STAND, Side.RIGHT, -self.n_step, float(yaw), right.copy(),
                        committed=True, other_position=left.copy(), other_yaw=float(yaw))
        self.committed = [stand]
        self.last_chain = None   # the chain of the last schedule()
        # the step timing adaptation's plan (ismpc_core.timing): (the touchdown of the
        # committed support it follows, the shift of the next touchdown [samples]), or None
        self.timing = None

    def shift_after(self, last: Support) -> int:
        """The planned shift of the touchdown after `last` [samples] (ismpc_core.timing):
        the adapted one while `last` is the support it was planned after, else 0."""
        timing = self.timing
        return timing[1] if timing is not None and timing[0] == last.touchdown else 0

    def walking(self, ref: VelocityReference) -> bool:
        """The reference asks for walking (`velocity_deadband`)."""
        if ref is self._walking[0]:  # (asked up to three times a tick of the same reference)
            return self._walking[1]
        walk = walking_requested(ref, self.config.velocity_deadband)
        if type(ref) is VelocityReference:  # (frozen: the answer cannot change)
            self._walking = (ref, walk)
        return walk

    def stand_centre(self) -> np.ndarray:
        """Midpoint of the two feet [m]."""
        return 0.5 * (self.feet[Side.LEFT][0] + self.feet[Side.RIGHT][0])

    def heading(self) -> float:
        """Mean yaw of the two feet [rad]."""
        yl, yr = self.feet[Side.LEFT][1], self.feet[Side.RIGHT][1]
        return yl + wrap_float(yr - yl) / 2.0

    def commit(self, k: int, planned) -> list[list[Support]]:
        """Freeze planned supports within n_freeze of touchdown; remember landed feet.

        A step is due every n_step samples after the last committed STEP, and the next one is
        frozen n_freeze before its touchdown, as long as the QP solves. When it has not solved
        since (the fallback plays the last plan out, and that plan ends), no foot lifts any
        more: both stay down, so a STAND of the two feet where they are is committed at the
        tick the next step was due, and the schedule goes on from it (without it, the chain
        would start from the old step with touchdowns in the past).

        Args:
            k: the tick [samples].
            planned: the future supports of the last solved plan (None: none yet).

        Returns:
            Per support committed now, the supports ending with it (up to three: the steps
            of ismpc_core.feedback.VelocityIntegral).
        """
        if planned is None:
            return []
        committed = self.committed
        count = len(committed)
        for s in planned:
            if s.committed or s.touchdown - k > self.n_freeze:
                continue
            if s.touchdown <= committed[-1].touchdown:
                continue
            s.committed = True
            s.slot = -1
            s.foot_c0, s.foot_slot = None, -1
            committed.append(s)
            self.feet[s.side] = (np.array(s.position, dtype=float), float(s.yaw))
            if s.kind is SupportKind.STAND:
                break
        landed = [committed[max(0, i - 2):i + 1] for i in range(count, len(committed))]
        last = committed[-1]
        if last.kind is SupportKind.STEP and \
                last.touchdown + self.n_step + self.shift_after(last) <= k:
            side = last.side.other()
            position, yaw = self.feet[side]
            other_position, other_yaw = self.feet[last.side]
            committed.append(Support(
                SupportKind.STAND, side, k, yaw, position.copy(), committed=True,
                other_position=other_position.copy(), other_yaw=other_yaw))
        del committed[:-4]
        return landed

    def anchor(self, k: int, feet, max_distance: float):
        """Take the measured foot as the support: the plan follows the robot, not its own past.

        The planner's footsteps are where it told the feet to go; the robot's are where they
        went (a step cut short by a push, landed late, or not taken at all while a node
        stalled). Once the support that has landed last (touchdown <= k) is measured on the
        ground, its foot (for a STAND both feet) is replaced by the measured sole, position
        and yaw, once per support; the chain of the next steps, the kinematic boxes and the
        ZMP regions then start from it. A step not taken is thereby re-planned from where
        the feet are: the foot that should have landed is measured where it stayed, and the
        next step leaves from there. A measured foot farther than `max_distance` from the
        planned one (an estimator glitch) is not taken; the support stays as planned.

        Which landing the measurement shows, when it carries the foot's touchdown time
        (`MeasuredFeet.touchdown`, from the FSR): the landing foot of a STEP was to lift at
        t_lift = t(T_j - n_ss) (n_ss the single support's samples). Down since after
        t_lift - n_ss delta / 2: it landed from this step (early, late or on time): taken.
        Down since before: it has not lifted yet; a late swing (its controller stalled) may
        still lift, so it is taken as a step not taken only once half a single support has
        passed after the planned touchdown T_j without a liftoff; until then it waits.

        Args:
            k: the tick [samples].
            feet: `ismpc_core.types.MeasuredFeet` (None: not measured, nothing done).
            max_distance: [m], see above (0: never anchor).

        Returns:
            (side, distance [m] from the planned foot) of what was re-anchored now, or None.
        """
        if feet is None or max_distance <= 0.0:
            return None
        support = next((s for s in reversed(self.committed) if s.touchdown <= k), None)
        if support is None or support.anchored:
            return None
        sides = [support.side] if support.kind is SupportKind.STEP else \
            [support.side, support.side.other()]
        if not all(feet.contact(side) for side in sides):
            return None  # not down yet (a late touchdown): the next ticks look again
        if support.kind is SupportKind.STEP:
            n_ss = self.n_step - self.n_ds
            down = getattr(feet, 'touchdown', None)
            down = down(support.side) if down is not None else math.nan
            t_lift = self.t0 + (support.touchdown - n_ss) * self.dt
            if math.isfinite(down) and down < t_lift - 0.5 * n_ss * self.dt and \
                    k < support.touchdown + max(1, n_ss // 2):
                return None  # not lifted yet: it may still (a late swing)
        measured = {}
        for side in sides:
            x, y, yaw = (float(v) for v in feet.sole(side))
            if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(yaw)):
                return None
            measured[side] = (np.array([x, y]), yaw)
        planned = {support.side: (support.position, support.yaw)}
        if support.kind is SupportKind.STAND and support.other_position is not None:
            planned[support.side.other()] = (support.other_position, support.other_yaw)
        distance = max(float(np.hypot(*(measured[side][0] - planned[side][0])))
                       for side in measured if side in planned)
        support.anchored = True
        if distance > max_distance:
            return None
        for side, (position, yaw) in measured.items():
            # the plan's yaw is unwrapped (a walk in circles): keep it continuous
            yaw = planned[side][1] + wrap_float(yaw - planned[side][1]) if side in planned \
                else yaw
            if side is support.side:
                support.position, support.yaw = position, yaw
            else:
                support.other_position, support.other_yaw = position, yaw
            self.feet[side] = (position.copy(), yaw)
        return support.side, distance

    def schedule(self, k: int, ref: VelocityReference, planned, stop_delay: int,
                 step_towards: float | None = None, staggered: bool = False,
                 timing: int | None = None):
        """Future supports from the committed ones, with slots and candidates.

        Args:
            k: the tick [samples].
            ref: the velocity reference.
            planned: the future supports of the last solved plan, whose positions the new
                ones start from (None: none).
            stop_delay: with a zero reference, the number of steps before the closing one.
            step_towards: when standing, take a step anyway (a recovery step) with the foot on
                this side of the heading (lateral offset sign) even with a zero reference.
            staggered: the closing step's along box is `stop_stagger` (`Support.staggered`).
            timing: the shift [samples] of the next touchdown to plan with (a candidate of
                ismpc_core.timing); None: the planned one (`shift_after`).

        Returns:
            (supports for the regions, future supports, candidate positions of the future).
        """
        walk = self.walking(ref)
        last = self.committed[-1]
        if last.kind is SupportKind.STAND:
            if not ((walk or step_towards is not None) and last.touchdown <= k):
                self.last_chain = None
                return list(self.committed), [], []
            # start: the support foot is chosen so that the first swing goes the way of the
            # lateral / turning reference (left foot first unless going right); a recovery
            # step swings the foot on the side the CoM is pushed to
            if step_towards is not None:
                first_swing = Side.LEFT if step_towards >= 0.0 else Side.RIGHT
            else:
                first_swing = Side.RIGHT if (ref.vy < 0.0 or (ref.vy == 0.0 and ref.wz < 0.0)) \
                    else Side.LEFT
            support_side = first_swing.other()
            pos, yaw = self.feet[support_side]
            start = Support(SupportKind.STEP, support_side, k + self.n_start, yaw, pos.copy(),
                            committed=True)
            self.committed.append(start)
            last = start
        end = k + self.N + self.n_tail
        count = max(0, int(math.ceil((end - last.touchdown) / self.n_step)))
        shift = self.shift_after(last) if timing is None else int(timing)
        chain = self.last_chain = self.chain(last, count, ref, walk, stop_delay, staggered,
                                             shift)
        future, candidates = [], []
        old = {s.touchdown: s for s in (planned or [])}
        for kind, side, touchdown, yaw, cand in chain:
            previous = old.get(touchdown)
            position = previous.position if (previous is not None and previous.side is side) \
                else cand
            future.append(Support(kind, side, touchdown, yaw, _float_copy(position),
                                  staggered=staggered and kind is SupportKind.STAND))
            candidates.append(cand)
        return list(self.committed[-3:]) + future, future, candidates

    def chain(self, last: Support, count: int, ref: VelocityReference, walk: bool,
              stop_delay: int, staggered: bool = False, shift: int = 0) -> list:
        """(kind, side, touchdown, yaw, candidate) of the next `count` supports after `last`.

        The touchdowns are last.touchdown + j n_step + shift, j = 1..count (`shift` the step
        timing adaptation's, ismpc_core.timing; 0 the fixed timing).

        A function of its arguments alone (`last`'s side, yaw, position and touchdown), so
        it is kept per argument set: with a steady reference it is the same for every tick
        of a step. The candidates are read-only.
        """
        key = (last.touchdown, last.side, last.yaw, float(last.position[0]),
               float(last.position[1]), count, ref.vx, ref.vy, ref.wz, walk, stop_delay,
               staggered, shift)
        found = self._chains.get(key)
        if found is not None:
            return found
        c = self.config
        yaws = plan_yaws(last.yaw, count, ref.wz, c.step_duration, c.max_rotation)
        velocity = np.array([ref.vx, ref.vy]) if walk else np.zeros(2)
        # sideways, the inner foot steps |vy| T_step less than the nominal width: the gait
        # widens so that it stays above the lateral minimum (else the candidates clip and
        # the achieved lateral speed falls short of the reference)
        width = min(max(c.foot_separation, c.lateral_distance_min + abs(velocity[1]) *
                        c.step_duration), c.lateral_distance_max)
        chain = []
        previous_pos, previous_side, previous_yaw = \
            np.asarray(last.position, dtype=float), last.side, last.yaw
        # candidate_offset's parts, each computed once for the chain
        advance = velocity * c.step_duration
        offsets = {s: midline_offset(s, width) for s in (Side.LEFT, Side.RIGHT)}
        R = rotation(previous_yaw)
        for j in range(count):
            side = previous_side.other()
            touchdown = last.touchdown + (j + 1) * self.n_step + shift
            closing = (not walk) and j == stop_delay
            kind = SupportKind.STAND if closing else SupportKind.STEP
            yaw = previous_yaw if closing else float(yaws[j])
            R_now = rotation(yaw)
            offset = candidate_offset_from(R, offsets[previous_side], previous_yaw, R_now,
                                           offsets[side], yaw, advance)
            # candidates are kept kinematically feasible: the offset is clipped to the box,
            # in the frame the QP's kinematic rows use (kinematic_yaw)
            lo, hi = self._boxes[kind, side, staggered and closing]
            Rk = rotation(self.kinematic_yaw(previous_yaw, yaw)) if self._midline else R
            cand = previous_pos + Rk @ np.clip(Rk.T @ offset, lo, hi)
            cand.flags.writeable = False
            chain.append((kind, side, touchdown, yaw, cand))
            previous_pos, previous_side, previous_yaw, R = cand, side, yaw, R_now
            if closing:
                break
        if len(self._chains) >= 64:
            self._chains.clear()
        self._chains[key] = chain
        return chain

    def assign(self, k: int, future, candidates, with_targets: bool = True):
        """Slots for the footsteps inside the horizon; the rest relative to the last slot.

        The boxes depend on the slots' (kinematic yaw, kind, side, staggered) alone, which
        change at touchdowns and with the reference: they are kept per such tuple, read-only
        (the same arrays tick after tick, which FootstepKinematics then reads as it did).

        Args:
            with_targets: also the candidate per slot (else None: for a QP without a
                footstep cost).

        Returns:
            ((yaws (S,), lower (S, 2), upper (S, 2), anchor (2,)) of the slots' kinematic
            boxes (ismpc_core.qp.FootstepBoxes, in world positions), the candidate per slot
            (S, 2) or None, the number of slots used).
        """
        S = self.S
        last_slot, last_cand = -1, None
        anchor = np.asarray(self.committed[-1].position, dtype=float)
        previous = self.committed[-1]
        horizon_end = k + self.N
        slots, slot_candidates = [], []  # per slot used: its box's key; its candidate
        for s, cand in zip(future, candidates):
            if s.touchdown <= horizon_end and last_slot + 1 < S:
                last_slot += 1
                s.slot = last_slot
                s.foot_c0, s.foot_slot = self._origin2, last_slot
                last_cand = cand
                slot_candidates.append(cand)
                yaw = self.kinematic_yaw(previous.yaw, s.yaw)
                # (the yaw's sign too: 0.0 == -0.0, but their sines differ in sign)
                slots.append((yaw, math.copysign(1.0, yaw), s.kind, s.side, s.staggered))
            elif last_slot >= 0:
                s.slot = -1
                s.foot_c0, s.foot_slot = cand - last_cand, last_slot
            else:
                s.slot = -1
                s.foot_c0, s.foot_slot = cand, -1
            previous = s
        key = tuple(slots)
        boxes = self._slot_boxes.get(key)
        if boxes is None:
            yaws, lower, upper = np.zeros(S), np.zeros((S, 2)), np.zeros((S, 2))
            for m, (yaw, _, kind, side, staggered) in enumerate(slots):
                yaws[m] = yaw
                lower[m], upper[m] = self._boxes[kind, side, staggered]
            for a in (yaws, lower, upper):
                a.flags.writeable = False
            if len(self._slot_boxes) >= 64:
                self._slot_boxes.clear()
            boxes = self._slot_boxes[key] = (yaws, lower, upper)
        targets = None
        if with_targets:
            targets = np.zeros((S, 2))
            for m, cand in enumerate(slot_candidates):
                targets[m] = cand
            # unused slots repeat their predecessor (rows with zero bounds), pattern unchanged
            for m in range(last_slot + 1, S):
                targets[m] = targets[m - 1] if m > 0 else anchor
        return (*boxes, anchor), targets, last_slot + 1

    def kinematic_yaw(self, previous_yaw: float, yaw: float) -> float:
        """Yaw of the frame of a landing foot's kinematic box (`kinematic_frame`) [rad].

        'previous': the previous foot's yaw theta_(j-1), the paper's "bounding box whose
        location depends on the previous footstep". 'midline': theta_(j-1) + wrap(theta_j -
        theta_(j-1)) / 2, the frame midway between the two feet.

        Why the frame matters: cost (15) prefers the narrowest gait, so the lateral bound of
        every step is active (multiplier lambda, ~144 on the LIP), while a footstep is free
        along its own yaw theta_j within its ZMP box's slack (walking straight the exact QP's
        cost is flat there). Moving footstep j forward by d along theta_j changes its lateral
        distance in the frame F_j of its own bound by sin(theta_j - F_j) d, and that of the
        next footstep, in F_(j+1), by sin(F_(j+1) - theta_j) d. The two bounds lie on
        opposite sides (for a left foot j: its lateral >= min, and the next, right foot's <=
        -min), so the first change relaxes its bound and the second tightens the other: the
        cost's gradient along the step is -lambda_j sin(theta_j - F_j) + lambda_(j+1)
        sin(F_(j+1) - theta_j). With F_j = theta_(j-1) (previous) the second term vanishes and
        the first is lambda sin(dtheta), dtheta = wz T_step: it tilts the flat direction, and the
        optimum goes to one end of it, alternating with the side. Any turn thus staggers the
        steps by about the slack (on the LIP at 0.002 rad/s 20.2 / 27.8 mm for 24; the left
        steps of a left turn long: benchmarks/footstep_stagger.py). With the midline frame
        both sines are sin(dtheta / 2), and the terms cancel for equal multipliers (a steady
        gait).
        """
        if not self._midline:
            return previous_yaw
        return kinematic_yaw('midline', previous_yaw, yaw)

    def box(self, s: Support):
        """(lower, upper) of a landing foot relative to the previous foot, in the frame of
        kinematic_yaw (the previous foot's, or the midline) [m]."""
        c = self.config
        if s.kind is SupportKind.STAND:
            reach = c.stop_stagger if s.staggered else c.stop_tolerance
            along = (-reach, reach)
        else:
            along = (-c.step_length_backward, c.step_length_forward)
        if s.side is Side.LEFT:
            across = (c.lateral_distance_min, c.lateral_distance_max)
        else:
            across = (-c.lateral_distance_max, -c.lateral_distance_min)
        return np.array([along[0], across[0]]), np.array([along[1], across[1]])

    # ------------------------------------------------------------ the output

    def time(self, n: int) -> float:
        """The time of sample n [s]."""
        return self.t0 + n * self.dt

    def phase(self, k: int) -> Phase:
        """The support phase at tick k."""
        # the last committed support landed by k (the first one when none has)
        cur = self.committed[0]
        for s in reversed(self.committed):
            if s.touchdown <= k:
                cur = s
                break
        if cur.kind is SupportKind.STAND or k < cur.touchdown + self.n_ds:
            return Phase.DOUBLE_STANCE
        return Phase.LEFT_STANCE if cur.side is Side.LEFT else Phase.RIGHT_STANCE

    def _liftoff(self, s: Support, nxt: Support | None) -> float:
        if s.kind is SupportKind.STAND or nxt is None or nxt.kind is SupportKind.STAND:
            return math.inf
        return self.t0 + (nxt.touchdown + self.n_ds) * self.dt

    def footsteps(self, k: int, future) -> list[PlannedFootstep]:
        """Current contact(s) first (the one lifting first), then the planned steps."""
        t0, dt = self.t0, self.dt   # (the time of sample n is t0 + n dt, as `time`)
        chain = self.committed + [s for s in future if not s.committed]
        # the last support landed by k (the first one when none has)
        i = len(chain) - 1
        while i >= 0 and not chain[i].touchdown <= k:
            i -= 1
        i = max(i, 0)
        cur = chain[i]
        nxt = chain[i + 1] if i + 1 < len(chain) else None
        steps = []
        feet = self.feet

        def foot(side, touchdown, liftoff):
            pos, yaw = feet[side]
            return planned_footstep(side, _float_copy(pos), float(yaw), touchdown, liftoff)

        before = t0 + chain[i - 1].touchdown * dt if i > 0 else t0 + cur.touchdown * dt
        if cur.kind is SupportKind.STAND:
            # both feet down; when walking resumes, nxt is the support foot and the other
            # one lifts first, at the end of nxt's double support
            if nxt is None:
                steps += [foot(cur.side.other(), before, math.inf),
                          foot(cur.side, t0 + cur.touchdown * dt, math.inf)]
            else:
                lifting = nxt.side.other()
                touch = {cur.side: t0 + cur.touchdown * dt, cur.side.other(): before}
                steps += [foot(lifting, touch[lifting], t0 + (nxt.touchdown + self.n_ds) * dt),
                          foot(nxt.side, touch[nxt.side],
                               self._liftoff(nxt, chain[i + 2] if i + 2 < len(chain) else None))]
                i += 1  # nxt is already listed as a contact
        else:
            if k < cur.touchdown + self.n_ds and i > 0:
                prev = chain[i - 1]
                lift = t0 + (cur.touchdown + self.n_ds) * dt
                if prev.kind is SupportKind.STEP:
                    steps.append(planned_footstep(prev.side, _float_copy(prev.position),
                                                  float(prev.yaw), t0 + prev.touchdown * dt,
                                                  lift))
                else:
                    steps.append(foot(cur.side.other(), t0 + prev.touchdown * dt, lift))
            steps.append(planned_footstep(cur.side, _float_copy(cur.position), float(cur.yaw),
                                          t0 + cur.touchdown * dt, self._liftoff(cur, nxt)))
        n_ds, count = self.n_ds, len(chain)
        for j in range(i + 1, min(count, i + 2 + self.S)):
            s = chain[j]
            after = chain[j + 1] if j + 1 < count else None
            # (_liftoff, inline)
            liftoff = math.inf if s.kind is SupportKind.STAND or after is None or \
                after.kind is SupportKind.STAND else t0 + (after.touchdown + n_ds) * dt
            steps.append(planned_footstep(s.side, _float_copy(s.position), float(s.yaw),
                                          t0 + s.touchdown * dt, liftoff))
        return steps


def _float_copy(position) -> np.ndarray:
    """np.array(position, dtype=float): a float array's copy() (the same array, a third of the
    cost), anything else converted."""
    if type(position) is np.ndarray and position.dtype == np.float64:
        return position.copy()
    return np.array(position, dtype=float)


def _stand_yaw(support: Support) -> float:
    return support.yaw + float(wrap_angle(support.other_yaw - support.yaw)) / 2.0
