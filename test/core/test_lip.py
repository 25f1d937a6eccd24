"""LIP model: exact discretisation against the matrix exponential, input checks."""

import numpy as np
import pytest
from scipy.linalg import expm

from ismpc_core.errors import ConfigError, StateError
from ismpc_core.lip import LipModel, lip_omega, lip_transition


@pytest.mark.parametrize('height,dt', [(0.26, 0.01), (0.23, 0.005), (0.8, 0.1)])
def test_transition_matches_matrix_exponential(height, dt):
    omega = lip_omega(height)
    Ac = np.array([[0.0, 1.0, 0.0], [omega ** 2, 0.0, -omega ** 2], [0.0, 0.0, 0.0]])
    Bc = np.array([0.0, 0.0, 1.0])
    M = np.zeros((4, 4))
    M[:3, :3] = Ac
    M[:3, 3] = Bc
    E = expm(M * dt)  # exact zero-order-hold discretisation of eq. (4)
    A, B = lip_transition(omega, dt)
    np.testing.assert_allclose(A, E[:3, :3], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(B, E[:3, 3], rtol=1e-12, atol=1e-14)


def test_integrate_both_axes_alike_and_matches_fine_euler():
    model = LipModel(0.26)
    rng = np.random.default_rng(0)
    state = rng.normal(size=(3, 2)) * 0.05
    u = np.array([0.3, -0.2])
    exact = model.integrate(state, u, 0.01)
    for axis in range(2):
        np.testing.assert_allclose(exact[:, axis], model.integrate(state[:, axis], u[axis], 0.01))
    # a very fine explicit integration converges to the exact step
    s = state.copy()
    h = 1e-6
    for _ in range(10000):
        acc = model.omega ** 2 * (s[0] - s[2])
        s = s + h * np.stack([s[1], acc, u])
    np.testing.assert_allclose(s, exact, atol=1e-7)


@pytest.mark.parametrize('height', [0.0, -0.1, float('nan'), float('inf')])
def test_bad_height_is_rejected(height):
    with pytest.raises(ConfigError, match='com_height'):
        LipModel(height)


@pytest.mark.parametrize('dt', [0.0, -0.01, float('nan')])
def test_bad_sampling_period_is_rejected(dt):
    with pytest.raises(ConfigError, match='sampling_period'):
        lip_transition(6.0, dt)


def test_nan_state_is_rejected():
    with pytest.raises(StateError, match='not finite'):
        LipModel(0.26).integrate([0.0, float('nan'), 0.0], 0.0, 0.01)
