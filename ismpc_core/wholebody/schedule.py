"""From a timed footstep plan to per-foot targets: contact or swing (pure numpy).

The planner lists the current support foot (both in double support) and then the planned steps,
each with touch-down and lift-off times (ismpc_core.types.PlannedFootstep). The scheduler keeps a
small memory per foot so that

- a foot in contact stays exactly where it landed (the plan may be re-optimised, the support foot
  never moves);
- a swing starts from where the foot actually left the ground and ends on the current plan's next
  footstep of that side (re-planned footsteps move the end point, not the start);
- the swing lift-off time is the one the plan announced while the foot was still on the ground;
- a touch-down time the plan moves during the swing (the planner's step timing adaptation) retimes
  the rest of the swing continuously (`SwingTrajectory.retime`): no jump, bounded velocity.
"""

from dataclasses import dataclass
import math

import numpy as np

from ismpc_core.types import Phase, PlannedFootstep, Side
from ismpc_core.wholebody.swing import SwingTrajectory


@dataclass(frozen=True)
class FootTarget:
    """Where one sole must be at the queried time.

    Attributes:
        side: which foot.
        in_contact: True when the sole is on the ground (a fixed-foot task).
        position: sole centre (x, y, z) in odom [m].
        yaw: sole heading in odom [rad] (roll and pitch are always zero: the sole stays flat).
        linear_velocity: (vx, vy, vz) in odom [m/s] (zero in contact).
        yaw_rate: heading rate [rad/s].
        swing: the swing trajectory when swinging, else None.
    """

    side: Side
    in_contact: bool
    position: np.ndarray
    yaw: float
    linear_velocity: np.ndarray
    yaw_rate: float
    swing: SwingTrajectory | None = None


@dataclass
class _FootMemory:
    in_contact: bool
    position: np.ndarray          # contact pose, or lift-off pose while swinging [m]
    yaw: float                    # [rad]
    liftoff: float                # announced lift-off of the current contact [s] (inf unknown)
    swing: SwingTrajectory | None = None


class FootScheduler:
    """Turns successive footstep plans into contact / swing targets for both feet.

    Args:
        apex_height: swing apex above the start-end line [m].
        ground_height: z of the ground plane in odom, used for planned footsteps [m].
        min_swing_duration: shortest swing accepted; a shorter one is stretched to it [s].
    """

    def __init__(self, apex_height: float, ground_height: float = 0.0,
                 min_swing_duration: float = 0.02):
        self._apex_height = apex_height
        self._ground_height = ground_height
        self._min_swing_duration = min_swing_duration
        self._feet: dict[Side, _FootMemory] = {}

    @property
    def initialised(self) -> bool:
        """True once reset() has given both contact poses."""
        return len(self._feet) == 2

    def reset(self, left_position: np.ndarray, left_yaw: float, right_position: np.ndarray,
              right_yaw: float) -> None:
        """Start with both soles on the ground at the given poses (odom) [m, rad]."""
        self._feet = {
            Side.LEFT: _FootMemory(True, np.array(left_position, dtype=float), float(left_yaw),
                                   math.inf),
            Side.RIGHT: _FootMemory(True, np.array(right_position, dtype=float),
                                    float(right_yaw), math.inf),
        }

    def in_contact(self, side: Side) -> bool:
        """Whether the remembered state of a sole is on the ground."""
        return self._feet[side].in_contact

    def landing_pose(self, side: Side) -> tuple[np.ndarray, float]:
        """Where a sole is or will be on the ground: its contact pose, or its swing's end."""
        memory = self._feet[side]
        if memory.in_contact or memory.swing is None:
            return memory.position.copy(), memory.yaw
        return memory.swing.end.copy(), memory.swing.end_yaw

    def contact_pose(self, side: Side) -> tuple[np.ndarray, float]:
        """Remembered contact (or lift-off) pose of a sole: (position [m], yaw [rad])."""
        memory = self._feet[side]
        return memory.position.copy(), memory.yaw

    def _ground_point(self, step: PlannedFootstep) -> np.ndarray:
        xy = np.asarray(step.position, dtype=float).reshape(-1)
        return np.array([xy[0], xy[1], self._ground_height if xy.size < 3 else xy[2]])

    def update(self, footsteps: list[PlannedFootstep], time: float
               ) -> tuple[dict[Side, FootTarget], Phase | None, str]:
        """Advance the per-foot memory to `time` with the latest plan and return the targets.

        Rules per side (steps of that side, in plan order):
        contact placement = a step with touchdown <= time < liftoff; next step = the earliest
        step with touchdown > time. A foot in contact stays in contact while the plan lists a
        contact placement for it, or lists no next step for it, or the other foot is airborne;
        otherwise it lifts off now. A swinging foot lands when time reaches its touch-down.

        Args:
            footsteps: the plan (support first, then the planned steps).
            time: current time [s].

        Returns:
            (targets per side, phase or None when the plan leaves both feet in the air, message).
        """
        if not self.initialised:
            return {}, None, 'scheduler not initialised'
        contact_step: dict[Side, PlannedFootstep | None] = {Side.LEFT: None, Side.RIGHT: None}
        next_step: dict[Side, PlannedFootstep | None] = {Side.LEFT: None, Side.RIGHT: None}
        for step in footsteps:
            side = Side(step.side)
            if step.touchdown <= time < step.liftoff:
                if contact_step[side] is None:
                    contact_step[side] = step
            elif step.touchdown > time:
                if next_step[side] is None or step.touchdown < next_step[side].touchdown:
                    next_step[side] = step

        # Landings first, so that the lift-off rule below sees the other foot's new state.
        for side, memory in self._feet.items():
            if not memory.in_contact and memory.swing is not None:
                planned = contact_step[side] or next_step[side]
                if planned is not None:
                    self._retarget(memory, planned, time)
                if time >= memory.swing.touchdown:
                    memory.in_contact = True
                    memory.position = memory.swing.end.copy()
                    memory.yaw = memory.swing.end_yaw
                    memory.swing = None
                    memory.liftoff = math.inf
        for side, memory in self._feet.items():
            if memory.in_contact:
                if contact_step[side] is not None:
                    memory.liftoff = contact_step[side].liftoff
                    continue
                other = self._feet[side.other()]
                if next_step[side] is None or not other.in_contact:
                    continue
                step = next_step[side]
                liftoff = memory.liftoff if memory.liftoff <= time else time
                touchdown = max(step.touchdown, liftoff + self._min_swing_duration)
                memory.in_contact = False
                memory.swing = SwingTrajectory(
                    start=memory.position.copy(), start_yaw=memory.yaw,
                    end=self._ground_point(step), end_yaw=float(step.yaw), liftoff=liftoff,
                    touchdown=touchdown, apex_height=self._apex_height)

        targets = {}
        for side, memory in self._feet.items():
            if memory.in_contact:
                targets[side] = FootTarget(side, True, memory.position.copy(), memory.yaw,
                                           np.zeros(3), 0.0)
            else:
                state = memory.swing.sample(time)
                targets[side] = FootTarget(side, False, state.position, state.yaw,
                                           state.linear_velocity, state.yaw_rate, memory.swing)
        left, right = self._feet[Side.LEFT].in_contact, self._feet[Side.RIGHT].in_contact
        if left and right:
            phase = Phase.DOUBLE_STANCE
        elif left:
            phase = Phase.LEFT_STANCE
        elif right:
            phase = Phase.RIGHT_STANCE
        else:
            return targets, None, 'both feet in the air'
        return targets, phase, ''

    def _retarget(self, memory: _FootMemory, step: PlannedFootstep, time: float) -> None:
        """Move a running swing's end to a re-planned footstep (start and lift-off kept)."""
        swing = memory.swing
        end = self._ground_point(step)
        touchdown = step.touchdown if step.touchdown > time else swing.touchdown
        touchdown = max(touchdown, swing.liftoff + self._min_swing_duration)
        # (np.array_equal of two 3-vectors: element-wise equality everywhere, here of their
        # floats: new ones, so a NaN is unequal to itself as in numpy)
        if (end.tolist() == swing.end.tolist() and float(step.yaw) == swing.end_yaw
                and touchdown == swing.touchdown):
            return
        if touchdown != swing.touchdown:
            # a touch-down moved during the swing (the planner's step timing adaptation):
            # the foot goes on from where it is, at its speed (SwingTrajectory.retime),
            # instead of jumping to where the new time law has it
            swing = swing.retime(time, touchdown)
        memory.swing = SwingTrajectory(
            start=swing.start, start_yaw=swing.start_yaw, end=end, end_yaw=float(step.yaw),
            liftoff=swing.liftoff, touchdown=touchdown, apex_height=swing.apex_height,
            retimed=swing.retimed)
