"""Activation helpers: bring the CoM height from where the robot stands to the walking height.

The planner's LIP has a constant CoM height; the robot, when the controller takes over, stands at
whatever height its posture gives. Tracking the planner's height at once would move the CoM
vertically within a few cycles (a jolt the LIP does not model, which the state estimate then
feeds back into the planner). :class:`HeightBlend` replaces the reference's height by a quintic
from the measured height to the reference's over a settling time.
"""

import math

import numpy as np

from ismpc_core.errors import ConfigError
from ismpc_core.wholebody.swing import quintic_blend


class HeightBlend:
    """z(t) = z0 + (z_ref - z0) s((t - t0) / T), s the quintic with zero end rates.

    Args:
        duration: settling time T [s], > 0.
    """

    def __init__(self, duration: float = 1.0):
        if not (math.isfinite(duration) and duration > 0.0):
            raise ConfigError('duration', f'must be a finite number > 0, got {duration!r}')
        self.duration = duration
        self._start_time: float | None = None
        self._start_height = 0.0

    @property
    def started(self) -> bool:
        """True once start() was called."""
        return self._start_time is not None

    def start(self, time: float, height: float) -> None:
        """Begin at `time` [s] from the measured CoM height [m]."""
        self._start_time, self._start_height = float(time), float(height)

    def done(self, time: float) -> bool:
        """True once started and the blend is over at `time` [s] (the height is the
        reference's from then on)."""
        return self._start_time is not None and time - self._start_time >= self.duration

    def apply(self, time: float, position: np.ndarray, velocity: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
        """The CoM reference with its height (and vertical rate) blended at `time`.

        Args:
            time: instant of `position` [s].
            position: reference CoM (x, y, z) [m]; z is the walking height.
            velocity: reference CoM velocity [m/s].

        Returns:
            (position, velocity), copies; unchanged before start() and after the blend.
        """
        position = np.array(position, dtype=float)
        velocity = np.array(velocity, dtype=float)
        if self._start_time is None:
            return position, velocity
        tau = (time - self._start_time) / self.duration
        if tau >= 1.0:
            return position, velocity
        value, rate = quintic_blend(min(max(tau, 0.0), 1.0))
        dz = position[2] - self._start_height
        position[2] = self._start_height + dz * value
        velocity[2] = velocity[2] * value + dz * rate / self.duration
        return position, velocity
