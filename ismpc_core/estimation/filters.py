"""Small filters of the state estimator: constant-velocity Kalman filter, support detection."""

from dataclasses import dataclass
import math

import numpy as np

from ismpc_core.types import Side


class _PositionVelocityFilter:
    """What the two Kalman filters share: a (position, velocity) state of 3 axes, the noise
    parameters, the initialisation on the first measurement and the accessors."""

    def __init__(self, acceleration_density: float, measurement_variance: float):
        self._q = acceleration_density
        self._r = measurement_variance
        self._state = np.zeros((2, 3))  # rows: position [m], velocity [m/s]; columns x, y, z
        self._covariance = self._initial_covariance(1.0)
        self._initialised = False

    def _initial_covariance(self, position_variance: float) -> np.ndarray:
        raise NotImplementedError

    @property
    def initialised(self) -> bool:
        """True once a measurement has been given."""
        return self._initialised

    @property
    def position(self) -> np.ndarray:
        """Filtered position [m]."""
        return self._state[0].copy()

    @property
    def velocity(self) -> np.ndarray:
        """Filtered velocity [m/s]."""
        return self._state[1].copy()

    def reset(self, position: np.ndarray, velocity: np.ndarray | None = None) -> None:
        """Start at a position (velocity default zero, uncertain: variance 1 (m/s)^2)."""
        self._state[0] = position
        self._state[1] = 0.0 if velocity is None else velocity
        self._covariance = self._initial_covariance(self._r)
        self._initialised = True


class ConstantVelocityFilter(_PositionVelocityFilter):
    """Kalman filter of a 3-D position and velocity from position measurements.

    Model per axis (the three axes share the same noises, hence one 2x2 covariance): state
    (p, v), p_{k+1} = p_k + dt v_k, v_{k+1} = v_k + w with white acceleration noise of spectral
    density q; exact discretisation gives
    F = [[1, dt], [0, 1]], Q = q [[dt^3 / 3, dt^2 / 2], [dt^2 / 2, dt]]; measurement z = p + n,
    var(n) = r. Update: K = P H^T / (H P H^T + r), H = [1, 0].

    Args:
        acceleration_density: q [m^2 / s^3].
        measurement_variance: r [m^2].
    """

    def _initial_covariance(self, position_variance: float) -> np.ndarray:
        return np.diag([position_variance, 1.0])  # one 2x2 for all three axes

    def shift(self, offset: np.ndarray) -> None:
        """Move the position estimate by `offset` [m] (e.g. re-anchoring), velocity kept."""
        self._state[0] += offset

    def update(self, measurement: np.ndarray, dt: float) -> None:
        """Predict over dt [s] (> 0), then correct with a position measurement [m]."""
        if not self._initialised:
            self.reset(measurement)
            return
        transition = np.array([[1.0, dt], [0.0, 1.0]])
        noise = self._q * np.array([[dt ** 3 / 3.0, dt ** 2 / 2.0], [dt ** 2 / 2.0, dt]])
        self._state = transition @ self._state
        covariance = transition @ self._covariance @ transition.T + noise
        gain = covariance[:, 0] / (covariance[0, 0] + self._r)
        # (np.outer(a, b) is a[:, None] * b[None, :], without its wrapper)
        self._state = self._state + gain[:, None] * (measurement - self._state[0])[None, :]
        self._covariance = covariance - gain[:, None] * covariance[0][None, :]


@dataclass
class SupportState:
    """Support detection result.

    Attributes:
        support: the foot carrying most of the weight (with hysteresis), None when unloaded.
        left_contact: left foot load above the contact threshold.
        right_contact: same, right foot.
        left_load: sum of the left FSR cells [kg].
        right_load: same, right [kg].
    """

    support: Side | None
    left_contact: bool
    right_contact: bool
    left_load: float
    right_load: float


class SupportDetector:
    """Support foot from the FSR loads, with hysteresis.

    The support switches to the other foot only when that foot carries at least
    `switch_fraction` of the total load (> 1/2 gives hysteresis: with 0.6, a foot must carry 60 %
    to take over, and keeps support until the other carries 60 %). With less than `min_total_load`
    on both feet together the robot is considered lifted: no support.

    Args:
        contact_load: load above which a foot is in contact [kg].
        switch_fraction: fraction of the total load needed to take over support, in (0.5, 1].
        min_total_load: total load below which there is no support [kg].
    """

    def __init__(self, contact_load: float, switch_fraction: float, min_total_load: float):
        self._contact_load = contact_load
        self._switch = switch_fraction
        self._min_total = min_total_load
        self._support: Side | None = None

    @property
    def support(self) -> Side | None:
        """Current support foot."""
        return self._support

    def reset(self) -> None:
        """Forget the support foot."""
        self._support = None

    def update(self, fsr: np.ndarray) -> SupportState:
        """Update from the 8 FSR values [kg] (left front-left, front-right, back-left,
        back-right, then the right foot's in the same order)."""
        left = float(np.maximum(fsr[0:4], 0.0).sum())  # (the method: np.sum's own reduction)
        right = float(np.maximum(fsr[4:8], 0.0).sum())
        total = left + right
        if total < self._min_total or not math.isfinite(total):
            self._support = None
        elif self._support is None:
            self._support = Side.LEFT if left >= right else Side.RIGHT
        else:
            other = Side.RIGHT if self._support is Side.LEFT else Side.LEFT
            other_load = right if other is Side.RIGHT else left
            if other_load >= self._switch * total:
                self._support = other
        return SupportState(self._support, left > self._contact_load,
                            right > self._contact_load, left, right)


class LipComFilter(_PositionVelocityFilter):
    """Kalman filter of the CoM with the LIP as process model and the measured CoP as input.

    Horizontal axes: the LIP, c'' = omega^2 (c - p), omega^2 = g / h, with the centre of pressure
    p (from the FSR) as a known input held over the sample. Exact discretisation of
    d/dt (c, c') = [[0, 1], [omega^2, 0]] (c, c') + [0, -omega^2] p gives
    F = [[ch, sh / omega], [omega sh, ch]], G = [1 - ch, -omega sh], ch = cosh(omega dt),
    sh = sinh(omega dt). Model errors (a whole body is not a LIP, CoP noise) enter as white
    acceleration noise of density q, with the constant-velocity covariance
    q [[dt^3 / 3, dt^2 / 2], [dt^2 / 2, dt]] (its LIP counterpart differs by O((omega dt)^2),
    0.5 % at 12 ms). Without a CoP (robot lifted) the horizontal axes fall back to constant
    velocity. The vertical axis is always constant velocity. Measurement: the kinematic CoM,
    variance r per axis.

    Args:
        acceleration_density: q [m^2 / s^3].
        measurement_variance: r [m^2].
    """

    def _initial_covariance(self, position_variance: float) -> np.ndarray:
        return np.tile(np.diag([position_variance, 1.0]), (3, 1, 1))  # a 2x2 per axis

    def update(self, measurement: np.ndarray, dt: float, cop: np.ndarray | None = None,
               gravity: float = 9.80665, ground_height: float = 0.0) -> None:
        """Predict over dt [s] with the CoP (x, y) [m] as input, correct with the CoM [m]."""
        if not self._initialised:
            self.reset(measurement)
            return
        noise = self._q * np.array([[dt ** 3 / 3.0, dt ** 2 / 2.0], [dt ** 2 / 2.0, dt]])
        height = max(float(self._state[0, 2]) - ground_height, 0.05)
        # the three axes at once, stacked along the first index (a stacked matmul computes each
        # axis's product as the 2-D one did; the elementwise operations are the same)
        constant_velocity = ((1.0, dt), (0.0, 1.0))
        if cop is not None:  # the LIP's F and G, the same for x and y
            omega = math.sqrt(gravity / height)
            ch, sh = math.cosh(omega * dt), math.sinh(omega * dt)
            lip = ((ch, sh / omega), (omega * sh, ch))
            transitions = np.array((lip, lip, constant_velocity))
            g0, g1 = 1.0 - ch, -omega * sh
            forcing = np.array(((g0 * cop[0], g1 * cop[0]), (g0 * cop[1], g1 * cop[1]),
                                (0.0, 0.0)))
        else:
            transitions = np.array((constant_velocity,) * 3)
            forcing = np.zeros((3, 2))
        # rows: axes; columns: position, velocity
        state = (transitions @ self._state.T[:, :, None])[:, :, 0] + forcing
        covariance = transitions @ self._covariance @ transitions.transpose(0, 2, 1) + noise
        gain = covariance[:, :, 0] / (covariance[:, 0, 0] + self._r)[:, None]
        self._state = (state + gain * (measurement - state[:, 0])[:, None]).T.copy()
        self._covariance = covariance - gain[:, :, None] * covariance[:, 0, None, :]
