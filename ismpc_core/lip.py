"""Linear Inverted Pendulum with the ZMP velocity as input, eq. (4), discretised exactly.

Per axis (x shown; y is identical) the state is s = (x_c, xdot_c, x_z): CoM position, CoM
velocity and ZMP position. The input is the ZMP velocity u = xdot_z, eq. (4):

    d/dt (x_c, xdot_c, x_z) = [[0, 1, 0], [w^2, 0, -w^2], [0, 0, 0]] s + (0, 0, 1) u,

with w = sqrt(g / h_CoM) (eq. (1)).

Exact discretisation for u constant over [0, dt) (not forward Euler). Let e = x_c - x_z. While
u is constant, xddot_z = 0, so e'' = xddot_c = w^2 e and e' = xdot_c - u. Hence

    e(dt)  = e0 cosh(w dt) + (xdot_c0 - u) sinh(w dt) / w
    e'(dt) = e0 w sinh(w dt) + (xdot_c0 - u) cosh(w dt)

and, with x_z(dt) = x_z0 + dt u (eq. (5)), x_c = e + x_z, xdot_c = e' + u:

    A = [[ch, sh / w, 1 - ch], [w sh, ch, -w sh], [0, 0, 1]]
    B = (dt - sh / w, 1 - ch, dt)

where ch = cosh(w dt), sh = sinh(w dt). This equals expm([[A_c, B_c], [0, 0]] dt), which the
tests check.
"""

import math

import numpy as np

from ismpc_core.errors import ConfigError, StateError

GRAVITY = 9.81  # [m/s^2] default gravitational acceleration


def lip_omega(com_height: float, gravity: float = GRAVITY) -> float:
    """Natural frequency w = sqrt(g / h) of the LIP, eq. (1) [1/s].

    Raises:
        ConfigError: non-positive or non-finite height or gravity.
    """
    if not (math.isfinite(com_height) and com_height > 0.0):
        raise ConfigError('com_height', f'must be a positive finite height [m], got {com_height}')
    if not (math.isfinite(gravity) and gravity > 0.0):
        raise ConfigError('gravity', f'must be positive and finite [m/s^2], got {gravity}')
    return math.sqrt(gravity / com_height)


def lip_transition(omega: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact transition (A, B) of eq. (4) over dt for a piecewise-constant ZMP velocity.

    Args:
        omega: LIP natural frequency [1/s].
        dt: sampling period [s].

    Returns:
        A of shape (3, 3) and B of shape (3,), with s+ = A s + B u (see module docstring).

    Raises:
        ConfigError: non-positive dt or omega.
    """
    if not (math.isfinite(dt) and dt > 0.0):
        raise ConfigError('sampling_period', f'must be positive and finite [s], got {dt}')
    if not (math.isfinite(omega) and omega > 0.0):
        raise ConfigError('omega', f'must be positive and finite [1/s], got {omega}')
    ch = math.cosh(omega * dt)
    sh = math.sinh(omega * dt)
    A = np.array([
        [ch, sh / omega, 1.0 - ch],
        [omega * sh, ch, -omega * sh],
        [0.0, 0.0, 1.0],
    ])
    B = np.array([dt - sh / omega, 1.0 - ch, dt])
    return A, B


class LipModel:
    """The LIP + ZMP-velocity model of eq. (4) for both horizontal axes.

    States are arrays of shape (3,) for one axis or (3, 2) for both (columns x, y), rows
    (CoM position [m], CoM velocity [m/s], ZMP position [m]).
    """

    def __init__(self, com_height: float, gravity: float = GRAVITY):
        self.com_height = float(com_height)
        self.gravity = float(gravity)
        self.omega = lip_omega(self.com_height, self.gravity)
        self._cache: dict[float, tuple[np.ndarray, np.ndarray]] = {}

    def transition(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """(A, B) of the exact discretisation over dt (cached per dt)."""
        key = float(dt)
        if key not in self._cache:
            self._cache[key] = lip_transition(self.omega, key)
        return self._cache[key]

    def integrate(self, state, zmp_velocity, dt: float) -> np.ndarray:
        """Advance the state over dt with a constant ZMP velocity.

        Args:
            state: shape (3,) or (3, 2).
            zmp_velocity: scalar, or shape (2,) for a (3, 2) state [m/s].
            dt: duration [s], > 0.

        Returns:
            The new state, same shape.

        Raises:
            StateError: non-finite state or input (or a result beyond the float range).
        """
        s = np.asarray(state, dtype=float)
        u = np.asarray(zmp_velocity, dtype=float)
        A, B = self.transition(dt)
        if s.ndim == 1:
            result = A @ s + B * float(u)
        else:
            result = A @ s + B[:, None] * u  # the outer product B u'
        # checked once, on the result: A's diagonal (cosh, cosh, 1) and B[2] = dt are
        # non-zero, so a non-finite entry of the state or input makes its row non-finite
        finite = np.isfinite(result)
        if np.count_nonzero(finite) != finite.size:  # (.all() at half the cost)
            raise StateError(f'LIP state/input not finite: state={s.tolist()}, u={u.tolist()}')
        return result

    def com_acceleration(self, state) -> np.ndarray:
        """CoM acceleration w^2 (x_c - x_z), eq. (1) [m/s^2]."""
        s = np.asarray(state, dtype=float)
        return self.omega ** 2 * (s[0] - s[2])

    def divergent_component(self, state) -> np.ndarray:
        """Unstable component x_u = x_c + xdot_c / w of Sect. II [m]."""
        s = np.asarray(state, dtype=float)
        return s[0] + s[1] / self.omega
