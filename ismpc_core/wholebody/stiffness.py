"""Stiffness ramp for activation: bring the servos from limp to stiff before commanding motion.

On activation the whole-body node commands the measured posture (hold) while the stiffness goes
from its initial value to the target along a smoothstep, and only then starts tracking: a sudden
stiffness step on a posture error would make the robot jump.
"""

import math

from ismpc_core.errors import ConfigError


class StiffnessRamp:
    """Smoothstep stiffness ramp s(t) from `initial` to `target` over `duration`.

    s(t) = initial + (target - initial) (3 tau^2 - 2 tau^3), tau = clip((t - t0) / T, 0, 1):
    the cubic with zero slope at both ends, so the servo gain neither jumps nor kinks. `duration`
    is that of a full ramp (0 to 1); a ramp from `initial` lasts T = duration |target -
    initial|, the same peak rate of change, and none at all when the robot already has the
    target stiffness (a simulated NAO starts stiff: holding it another second for nothing
    would let a planner that was told to walk early step without the controller).

    Args:
        duration: ramp duration [s], > 0.
        target: final stiffness in [0, 1].

    Raises:
        ConfigError: duration not > 0, or target outside [0, 1].
    """

    def __init__(self, duration: float = 1.0, target: float = 1.0):
        if not (math.isfinite(duration) and duration > 0.0):
            raise ConfigError('duration', f'must be a finite number > 0, got {duration!r}')
        if not (math.isfinite(target) and 0.0 <= target <= 1.0):
            raise ConfigError('target', f'must be in [0, 1], got {target!r}')
        self.duration = duration
        self.target = target
        self._start_time: float | None = None
        self._initial = 0.0
        self._length = duration  # [s] T of the ramp in progress

    @property
    def started(self) -> bool:
        """True once start() was called."""
        return self._start_time is not None

    def start(self, time: float, initial: float = 0.0) -> None:
        """Begin the ramp at `time` [s] from stiffness `initial` (clipped to [0, 1])."""
        self._start_time = float(time)
        self._initial = min(max(float(initial), 0.0), 1.0) if math.isfinite(initial) else 0.0
        self._length = self.duration * abs(self.target - self._initial)

    def value(self, time: float) -> float:
        """Stiffness to command at `time` (initial before start(), target after the ramp)."""
        if self._start_time is None:
            return self._initial
        if self._length <= 0.0:
            return self.target
        tau = min(max((time - self._start_time) / self._length, 0.0), 1.0)
        return self._initial + (self.target - self._initial) * tau * tau * (3.0 - 2.0 * tau)

    def done(self, time: float) -> bool:
        """True when the ramp has finished: motion may be commanded."""
        return self._start_time is not None and time >= self._start_time + self._length
