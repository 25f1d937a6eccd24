"""Stability constraint (14) and its tails against a numerical integral of eq. (3)."""

import math

import numpy as np
import pytest
from scipy.integrate import quad

from ismpc_core.lip import lip_omega
from ismpc_core.stability import PeriodicTail, TruncatedTail, lambda_of, stable_divergent_component

DT = 0.01
OMEGA = lip_omega(0.26)


def xu_star_numeric(z0: float, u: np.ndarray, dt: float, omega: float) -> float:
    """omega * int_0^inf exp(-omega t) x_z(t) dt with x_z piecewise linear (eq. (5)), by quad.

    u holds the ZMP velocity of every interval until the ZMP stops (zero afterwards).
    """
    z_knots = z0 + dt * np.concatenate([[0.0], np.cumsum(u)])
    total = 0.0
    for j, uj in enumerate(u):
        val, _ = quad(lambda s, j=j, uj=uj: math.exp(-omega * (j * dt + s)) *
                      (z_knots[j] + s * uj), 0.0, dt, epsabs=1e-14, epsrel=1e-12)
        total += omega * val
    # after the last interval the ZMP stays at z_knots[-1]: omega int_T^inf e^(-w t) = e^(-w T)
    total += math.exp(-omega * len(u) * dt) * z_knots[-1]
    return total


def constraint_lhs(z0, u_horizon, tail, omega=OMEGA, dt=DT):
    """x_z^k + (1 - lambda) / w * w_tail' Xdot_z: the stable x_u* that (14') imposes."""
    lam = lambda_of(omega, dt)
    w = tail.horizon_weights(len(u_horizon), lam)
    return z0 + (1.0 - lam) / omega * float(w @ u_horizon)


@pytest.mark.parametrize('seed', range(5))
def test_truncated_tail_matches_integral(seed):
    rng = np.random.default_rng(seed)
    N = int(rng.integers(10, 100))
    u = rng.normal(size=N)
    z0 = float(rng.normal())
    expected = xu_star_numeric(z0, u, DT, OMEGA)
    assert constraint_lhs(z0, u, TruncatedTail()) == pytest.approx(expected, abs=1e-9)


@pytest.mark.parametrize('N,P', [(60, 60), (65, 60), (90, 60), (40, 13)])
def test_periodic_tail_matches_integral_of_replicated_velocities(N, P):
    rng = np.random.default_rng(N * 100 + P)
    u = rng.normal(size=N)
    z0 = float(rng.normal())
    # the tail replicates the last P samples; lambda^(periods * P) ~ 1e-13 makes the rest moot
    lam = lambda_of(OMEGA, DT)
    periods = int(math.ceil(math.log(1e-13) / (P * math.log(lam))))
    full = np.concatenate([u] + [u[N - P:]] * periods)
    expected = xu_star_numeric(z0, full, DT, OMEGA)
    lhs = constraint_lhs(z0, u, PeriodicTail(P))
    assert lhs == pytest.approx(expected, abs=2e-8)


def test_periodic_tail_with_period_equal_to_horizon_is_paper_eq_14():
    N = 60
    lam = lambda_of(OMEGA, DT)
    w = PeriodicTail(N).horizon_weights(N, lam)
    b = lam ** np.arange(N)
    # eq. (14): (1/w) (1 - lambda) / (1 - lambda^N) b' Xdot_z  ==  (1-lambda)/w * w_tail' Xdot_z
    np.testing.assert_allclose(w, b / (1.0 - lam ** N), rtol=1e-13)


def test_period_longer_than_horizon_falls_back_to_horizon():
    tail = PeriodicTail(60)
    assert tail.effective_period(40) == 40
    lam = lambda_of(OMEGA, DT)
    np.testing.assert_allclose(tail.horizon_weights(40, lam),
                               PeriodicTail(40).horizon_weights(40, lam))


def test_explicit_velocities_helper_agrees_with_quadrature():
    rng = np.random.default_rng(7)
    u, tail = rng.normal(size=30), rng.normal(size=20)
    got = stable_divergent_component(0.1, u, DT, OMEGA, tail)
    assert got == pytest.approx(xu_star_numeric(0.1, np.concatenate([u, tail]), DT, OMEGA),
                                abs=1e-9)
