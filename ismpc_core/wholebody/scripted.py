"""Hand-made quasi-static gait (no MPC): footsteps with timing and a CoM reference.

For bring-up, tests and benchmarks of the whole-body controller and the estimator without the
planner: the CoM moves over the next support foot during a double support, stays there while the
other foot swings, and so on; at the end it returns between the feet. Slow enough, the ZMP stays
close to the CoM's ground projection, so the gait is statically stable.
"""

from dataclasses import dataclass
import math

import numpy as np

from ismpc_core.errors import ConfigError
from ismpc_core.types import PlannedFootstep, Side
from ismpc_core.wholebody.controller import WholeBodyReference
from ismpc_core.wholebody.swing import quintic_blend


@dataclass(frozen=True)
class ScriptedGait:
    """Quasi-static stepping: shift, swing, shift, swing, ..., return to the middle.

    Timeline: both feet on the ground until `start_time`; then per step i: a double support of
    `shift_duration` (CoM moves over the support foot), a single support of `swing_duration`
    (the other foot steps to `step_length` ahead of the support foot, `feet_width` beside it);
    after the last step a final shift brings the CoM between the feet.

    Attributes:
        steps: number of steps (0 = only sway side to side is not possible: use >= 0; with 0
            the CoM stays between the feet).
        start_time: first shift starts [s].
        shift_duration: double-support CoM shift [s].
        swing_duration: single support [s].
        step_length: landing x ahead of the support foot [m] (0 = step in place).
        feet_width: lateral sole-centre distance [m] (0.111: the NAO standing with its ankles
            under its hips, each sole centre 5.62 mm outward of its ankle).
        com_height: CoM z [m].
        sway_fraction: CoM lateral excursion toward the support sole, fraction of feet_width / 2.
        com_forward: CoM x offset ahead of the sole centres [m].
        first_swing: the foot that steps first.
        origin: midpoint of the feet at the start, (x, y) [m].
    """

    steps: int = 4
    start_time: float = 0.5
    shift_duration: float = 0.8
    swing_duration: float = 0.5
    step_length: float = 0.0
    feet_width: float = 0.111
    com_height: float = 0.26
    sway_fraction: float = 0.8
    com_forward: float = 0.0
    first_swing: Side = Side.LEFT
    origin: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self):
        if not (isinstance(self.steps, int) and self.steps >= 0):
            raise ConfigError('steps', f'must be an int >= 0, got {self.steps!r}')
        for name in ('shift_duration', 'swing_duration', 'feet_width', 'com_height'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ConfigError(name, f'must be finite and > 0, got {value!r}')
        if not 0.0 <= self.sway_fraction <= 1.0:
            raise ConfigError('sway_fraction', f'must be in [0, 1], got {self.sway_fraction}')
        for name in ('start_time', 'step_length', 'com_forward'):
            if not math.isfinite(getattr(self, name)):
                raise ConfigError(name, 'must be finite')

    @property
    def period(self) -> float:
        """One step: shift + swing [s]."""
        return self.shift_duration + self.swing_duration

    @property
    def end_time(self) -> float:
        """When the final shift ends and the robot stands still [s]."""
        return self.start_time + self.steps * self.period + self.shift_duration

    def footsteps(self) -> list[PlannedFootstep]:
        """Every placement with its timing, in touchdown order (the two initial ones first)."""
        x0, y0 = self.origin
        half = self.feet_width / 2.0
        current = {Side.LEFT: np.array([x0, y0 + half]), Side.RIGHT: np.array([x0, y0 - half])}
        touchdown = {Side.LEFT: -math.inf, Side.RIGHT: -math.inf}
        placements = []
        swing = self.first_swing
        for i in range(self.steps):
            liftoff = self.start_time + i * self.period + self.shift_duration
            placements.append(PlannedFootstep(swing, current[swing].copy(), 0.0,
                                              touchdown[swing], liftoff))
            support = swing.other()
            sign = 1.0 if swing is Side.LEFT else -1.0
            current[swing] = current[support] + np.array([self.step_length,
                                                          sign * self.feet_width])
            touchdown[swing] = liftoff + self.swing_duration
            swing = support
        for side in (swing, swing.other()):
            placements.append(PlannedFootstep(side, current[side].copy(), 0.0, touchdown[side],
                                              math.inf))
        return sorted(placements, key=lambda s: (s.touchdown, int(s.side)))

    def plan(self, time: float) -> tuple[PlannedFootstep, ...]:
        """The plan as the planner would give it at `time`: contacts first, then future steps."""
        steps = self.footsteps()
        contact = [s for s in steps if s.touchdown <= time < s.liftoff]
        contact.sort(key=lambda s: s.liftoff)
        future = [s for s in steps if s.touchdown > time]
        return tuple(contact + future)

    def _com_waypoints(self) -> list[tuple[float, np.ndarray]]:
        """(time, CoM xy) at the ends of every shift; hold in between."""
        steps = self.footsteps()
        x0, y0 = self.origin
        points = [(self.start_time, np.array([x0 + self.com_forward, y0]))]
        swing = self.first_swing
        feet = {Side.LEFT: steps[0] if steps[0].side is Side.LEFT else steps[1]}
        feet[Side.RIGHT] = steps[1] if steps[1].side is Side.RIGHT else steps[0]
        feet = {side: step.position for side, step in feet.items()}
        later = [s for s in steps if math.isfinite(s.touchdown)]
        for i in range(self.steps):
            support = swing.other()
            middle = 0.5 * (feet[Side.LEFT] + feet[Side.RIGHT])
            target = middle + self.sway_fraction * (feet[support] - middle)
            end = self.start_time + i * self.period + self.shift_duration
            points.append((end, target + np.array([self.com_forward, 0.0])))
            landing = later[i]
            feet[swing] = landing.position
            points.append((end + self.swing_duration, points[-1][1]))
            swing = support
        middle = 0.5 * (feet[Side.LEFT] + feet[Side.RIGHT])
        points.append((self.end_time, middle + np.array([self.com_forward, 0.0])))
        return points

    def com(self, time: float) -> tuple[np.ndarray, np.ndarray]:
        """CoM reference (position (3,) [m], velocity (3,) [m/s]): quintic between waypoints."""
        points = self._com_waypoints()
        xy, velocity = points[0][1], np.zeros(2)
        for (t0, p0), (t1, p1) in zip(points[:-1], points[1:]):
            if t0 <= time < t1:
                s, ds = quintic_blend((time - t0) / (t1 - t0))
                xy = p0 + (p1 - p0) * s
                velocity = (p1 - p0) * ds / (t1 - t0)
                break
            if time >= t1:
                xy = p1
        return (np.array([xy[0], xy[1], self.com_height]),
                np.array([velocity[0], velocity[1], 0.0]))

    def reference(self, time: float) -> WholeBodyReference:
        """The whole-body reference at `time`."""
        position, velocity = self.com(time)
        return WholeBodyReference(time, position, velocity, self.plan(time))
