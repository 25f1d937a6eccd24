"""Exogenous swing-foot trajectory between two footsteps (pure numpy).

The paper (Sect. V-B) leaves the swing foot trajectory exogenous to the MPC; this one is the usual
choice: a quintic time law along the straight line in the ground plane and for the yaw, plus a
bell-shaped lift in z. Both have zero velocity and zero acceleration at lift-off and touch-down, so
the foot leaves and reaches the ground tangentially and without impact velocity.
"""

from dataclasses import dataclass
import math

import numpy as np

from ismpc_core.errors import ConfigError


def wrap_angle(angle: float) -> float:
    """Wrap an angle to [-pi, pi) [rad]."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def quintic_blend(tau: float) -> tuple[float, float]:
    """Quintic time law s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 and its derivative ds/dtau.

    Derivation: the unique degree-5 polynomial with s(0) = 0, s(1) = 1 and zero first and second
    derivatives at both ends; ds/dtau = 30 tau^2 (1 - tau)^2.

    Args:
        tau: normalised time, clipped to [0, 1].

    Returns:
        (s, ds/dtau), both dimensionless.
    """
    tau = min(max(tau, 0.0), 1.0)
    s = tau * tau * tau * (10.0 + tau * (-15.0 + 6.0 * tau))
    ds = 30.0 * tau * tau * (1.0 - tau) * (1.0 - tau)
    return s, ds


def bell(tau: float) -> tuple[float, float]:
    """Bell b(tau) = 64 tau^3 (1 - tau)^3 and its derivative db/dtau.

    Derivation: b is symmetric about tau = 1/2 where it peaks at 64 / 2^6 = 1; its first and second
    derivatives vanish at tau = 0 and tau = 1 (triple roots), so the lift starts and ends with zero
    velocity and acceleration; db/dtau = 192 tau^2 (1 - tau)^2 (1 - 2 tau).

    Args:
        tau: normalised time, clipped to [0, 1].

    Returns:
        (b, db/dtau), both dimensionless; b in [0, 1].
    """
    tau = min(max(tau, 0.0), 1.0)
    u = tau * (1.0 - tau)
    return 64.0 * u * u * u, 192.0 * u * u * (1.0 - 2.0 * tau)


@dataclass(frozen=True)
class SoleState:
    """Planar sole state used by the swing trajectory.

    Attributes:
        position: sole centre (x, y, z) in odom [m].
        yaw: sole heading in odom [rad].
        linear_velocity: (vx, vy, vz) in odom [m/s].
        yaw_rate: heading rate [rad/s].
    """

    position: np.ndarray
    yaw: float
    linear_velocity: np.ndarray
    yaw_rate: float


@dataclass(frozen=True)
class SwingTrajectory:
    """Swing of one sole from `start` to `end` between `liftoff` and `touchdown`.

    x, y and yaw follow start + (end - start) s(tau); z follows
    z0 + (z1 - z0) s(tau) + apex_height b(tau), with tau = (t - liftoff) / (touchdown - liftoff),
    so the apex is `apex_height` above the straight line at mid-swing.

    Attributes:
        start: sole position (x, y, z) at lift-off, odom [m].
        start_yaw: sole yaw at lift-off [rad].
        end: sole position (x, y, z) at touch-down, odom [m].
        end_yaw: sole yaw at touch-down [rad].
        liftoff: lift-off time [s].
        touchdown: touch-down time [s]; must exceed liftoff.
        apex_height: lift at mid-swing above the start-end line [m], >= 0.
        retimed: None, or (t_r, tau_r, rate_r) when the touch-down was moved during the swing
            (`retime`): from t_r on, tau follows the cubic Hermite from (t_r, tau_r, rate_r)
            to (touchdown, 1, 0) instead of the straight law [s, -, 1/s].
    """

    start: np.ndarray
    start_yaw: float
    end: np.ndarray
    end_yaw: float
    liftoff: float
    touchdown: float
    apex_height: float
    retimed: tuple | None = None

    def __post_init__(self):
        if not (math.isfinite(self.liftoff) and math.isfinite(self.touchdown)):
            raise ConfigError('liftoff', 'lift-off and touch-down times must be finite')
        if self.touchdown <= self.liftoff:
            raise ConfigError('touchdown', f'touch-down {self.touchdown} s must come after '
                              f'lift-off {self.liftoff} s')
        if not (math.isfinite(self.apex_height) and self.apex_height >= 0.0):
            raise ConfigError('apex_height', f'must be finite and >= 0, got {self.apex_height}')
        for name in ('start', 'end'):
            value = np.asarray(getattr(self, name), dtype=float)
            # (the floats' own finite test: a swing is re-made on most cycles of a step)
            if value.shape != (3,) or not all(map(math.isfinite, value.tolist())):
                raise ConfigError(name, f'must be a finite 3-vector, got {value!r}')
            object.__setattr__(self, name, value)

    @property
    def duration(self) -> float:
        """Swing duration [s]."""
        return self.touchdown - self.liftoff

    def sample(self, time: float) -> SoleState:
        """Sole pose and velocity at `time` (held at the ends outside [liftoff, touchdown]).

        Velocity by the chain rule: d/dt = (1 / duration) d/dtau, zero outside the interval.

        Args:
            time: query time [s].

        Returns:
            The sole state in odom.
        """
        if self.retimed is not None:
            tau, rate = self.phase(time)
            duration = 1.0 / rate if rate > 0.0 else math.inf
        else:
            duration = self.duration
            tau = (time - self.liftoff) / duration
        inside = 0.0 < tau < 1.0
        s, ds = quintic_blend(tau)
        b, db = bell(tau)
        delta = self.end - self.start
        delta_yaw = wrap_angle(self.end_yaw - self.start_yaw)
        position = self.start + delta * s
        position[2] += self.apex_height * b
        if inside:
            velocity = delta * (ds / duration)
            velocity[2] += self.apex_height * db / duration
            yaw_rate = delta_yaw * ds / duration
        else:
            velocity = np.zeros(3)
            yaw_rate = 0.0
        return SoleState(position, wrap_angle(self.start_yaw + delta_yaw * s), velocity, yaw_rate)

    def phase(self, time: float) -> tuple[float, float]:
        """(tau, dtau/dt [1/s]) at `time`: the normalised swing time and its rate.

        Straight: tau = (t - liftoff) / duration. Retimed at t_r (`retime`), for t >= t_r the
        cubic Hermite on u = (t - t_r) / D, D = touchdown - t_r,

            tau = h00(u) tau_r + h10(u) D r_r + h01(u),  h00 = 2u^3 - 3u^2 + 1,
            h10 = u^3 - 2u^2 + u, h01 = -2u^3 + 3u^2,

        which starts at the old law's tau_r with its rate r_r and reaches 1 with rate 0 at the
        new touch-down (the foot's velocity, delta s'(tau) dtau/dt, is continuous at t_r and
        zero at touch-down, where s' = 0 too). It rises monotonically when r_r <= 3 m, m = (1
        - tau_r) / D its mean slope (Fritsch and Carlson, SIAM J. Numer. Anal. 1980: the end
        slopes over the secant within 3), which `retime` ensures. Before t_r: tau_r + r_r (t
        - t_r), clipped at 0 (not sampled in use: time goes forward).
        """
        if self.retimed is None:
            duration = self.duration
            return (time - self.liftoff) / duration, 1.0 / duration
        t_r, tau_r, rate_r = self.retimed
        if time <= t_r:
            return max(0.0, tau_r + rate_r * (time - t_r)), rate_r
        span = self.touchdown - t_r
        u = min((time - t_r) / span, 1.0)
        if u >= 1.0:
            return 1.0 + (time - self.touchdown) / span, 0.0
        u2, u3 = u * u, u * u * u
        tau = ((2 * u3 - 3 * u2 + 1) * tau_r + (u3 - 2 * u2 + u) * span * rate_r
               + (-2 * u3 + 3 * u2))
        rate = ((6 * u2 - 6 * u) * tau_r + (3 * u2 - 4 * u + 1) * span * rate_r
                + (-6 * u2 + 6 * u)) / span
        return tau, rate

    def retime(self, time: float, touchdown: float) -> 'SwingTrajectory':
        """This swing with its touch-down moved to `touchdown` at `time` (the planner's step
        timing adaptation, ismpc_core.timing), without a jump: the same path, tau and its
        rate continuous at `time` (`phase`), the foot landing at the new time with zero
        velocity.

        The rate at `time` is capped at 3 m (m = (1 - tau) / (touchdown - time)) so that tau
        stays monotone (`phase`): a touch-down put off a lot slows the foot down at once (a
        velocity step, to a lower speed) instead of overshooting the landing. Before lift-off
        or at or after the old touch-down, and for a new touch-down not after `time`, there is
        no running swing to keep continuous: the swing is rebuilt on its straight law from
        lift-off (as a swing made now would be).

        Args:
            time: now [s].
            touchdown: the new touch-down time [s].
        """
        if not (self.liftoff < time < self.touchdown and touchdown > time):
            return SwingTrajectory(self.start, self.start_yaw, self.end, self.end_yaw,
                                   self.liftoff, touchdown, self.apex_height)
        tau, rate = self.phase(time)
        if tau >= 1.0:
            return SwingTrajectory(self.start, self.start_yaw, self.end, self.end_yaw,
                                   self.liftoff, touchdown, self.apex_height)
        rate = min(rate, 3.0 * (1.0 - tau) / (touchdown - time))
        return SwingTrajectory(self.start, self.start_yaw, self.end, self.end_yaw,
                               self.liftoff, touchdown, self.apex_height,
                               (float(time), float(tau), float(rate)))
