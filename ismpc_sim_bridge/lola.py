"""LoLA command semantics as the real NAO applies them (pure: no physics, no ROS).

- Commands merge per index: a message sets only the joints it lists; the others keep their last
  value, and the merged targets are re-applied every cycle.
- A message whose ``indexes`` and value arrays differ in length is rejected with an error and
  nothing of it is applied (also: indexes outside 0..24, non-finite values).
- Position targets are clamped to the joint limits; stiffnesses are clamped to [0, 1].
- Stiffness 0 is a limp joint; stiffness s scales the position servo (gain and torque limit).
- ``LHipYawPitch`` (index 7) drives both hip yaw-pitch joints: the URDF's ``RHipYawPitch`` always
  receives the same target and stiffness (there is no RHipYawPitch index).
"""

from collections.abc import Sequence

import numpy as np

from ismpc_sim_bridge.errors import LolaCommandError
from ismpc_sim_bridge.model import (
    COUPLED_JOINTS,
    LOLA_INDEX,
    LOLA_LOWER_LIMITS,
    LOLA_UPPER_LIMITS,
    NUM_LOLA_JOINTS,
    URDF_JOINT_NAMES,
)

# For each URDF revolute joint (URDF order), the LoLA index that drives it.
URDF_TO_LOLA_INDEX = np.array(
    [LOLA_INDEX[COUPLED_JOINTS.get(name, name)] for name in URDF_JOINT_NAMES], dtype=int)

_ALL_INDEXES = list(range(NUM_LOLA_JOINTS))  # a command for every joint, in order


class LolaCommandState:
    """The merged, retained LoLA joint commands (25 position targets and 25 stiffnesses).

    Args:
        positions: Initial position targets, 25 values in LoLA order [rad] (clamped to limits).
        stiffnesses: Initial stiffnesses, 25 values in [0, 1] (default all 0: limp, as the real
            robot starts).
    """

    def __init__(self, positions: Sequence[float] | None = None,
                 stiffnesses: Sequence[float] | None = None):
        self._positions = np.zeros(NUM_LOLA_JOINTS)
        self._stiffnesses = np.zeros(NUM_LOLA_JOINTS)
        self.reset(positions, stiffnesses)

    def reset(self, positions: Sequence[float] | None = None,
              stiffnesses: Sequence[float] | None = None) -> None:
        """Replace all 25 targets and stiffnesses (e.g. on a simulator reset).

        Args:
            positions: 25 position targets [rad], or None for zeros (clamped to limits).
            stiffnesses: 25 stiffnesses in [0, 1], or None for zeros (limp).

        Raises:
            LolaCommandError: If an array does not have 25 finite values.
        """
        pos = np.zeros(NUM_LOLA_JOINTS) if positions is None else self._full(positions,
                                                                              'positions')
        stiff = np.zeros(NUM_LOLA_JOINTS) if stiffnesses is None else self._full(stiffnesses,
                                                                                 'stiffnesses')
        self._positions = np.clip(pos, LOLA_LOWER_LIMITS, LOLA_UPPER_LIMITS)
        self._stiffnesses = np.clip(stiff, 0.0, 1.0)

    @staticmethod
    def _full(values, field: str) -> np.ndarray:
        arr = np.asarray(values, dtype=float).reshape(-1)
        if arr.shape[0] != NUM_LOLA_JOINTS or not np.isfinite(arr).all():
            raise LolaCommandError(field, f'need {NUM_LOLA_JOINTS} finite values')
        return arr

    @staticmethod
    def _validate(indexes, values, field: str) -> tuple[np.ndarray | None, np.ndarray]:
        """The command's (integer indexes, or None for every joint in order; float values)."""
        # every joint in order (the whole-body node's and the bridge's command every cycle):
        # none of the index checks below can fail, and the merge needs no indexing
        if type(indexes) is list and indexes == _ALL_INDEXES:
            idx = None
        else:
            idx = np.asarray(indexes).reshape(-1)
            if idx.shape[0] == NUM_LOLA_JOINTS and idx.tolist() == _ALL_INDEXES:
                idx = None
        val = np.asarray(values, dtype=float).reshape(-1)
        if idx is None:
            if val.shape[0] != NUM_LOLA_JOINTS:
                raise LolaCommandError(field, f'{NUM_LOLA_JOINTS} indexes but {val.shape[0]} '
                                       f'{field}: command rejected')
            if not np.isfinite(val).all():
                raise LolaCommandError(field, 'non-finite value: command rejected')
            return None, val
        if idx.shape[0] != val.shape[0]:
            raise LolaCommandError(
                field, f'{idx.shape[0]} indexes but {val.shape[0]} {field}: command rejected')
        # (an integer array needs no whole-number test: the bridge's and the whole-body
        # node's every-cycle commands skip numpy's mod)
        if idx.size and ((idx.dtype.kind not in 'iu' and not np.all(np.equal(np.mod(idx, 1), 0)))
                         or idx.min() < 0 or idx.max() >= NUM_LOLA_JOINTS):
            raise LolaCommandError('indexes', f'must be integers in 0..{NUM_LOLA_JOINTS - 1}, '
                                   f'got {idx.tolist()}: command rejected')
        if not np.isfinite(val).all():
            raise LolaCommandError(field, 'non-finite value: command rejected')
        return idx.astype(int), val

    def apply_positions(self, indexes: Sequence[int], positions: Sequence[float]) -> None:
        """Merge an ``effectors/joint_positions`` command.

        Args:
            indexes: LoLA joint indexes (0..24); a repeated index takes its last value.
            positions: Targets [rad], same length; clamped to the joint limits.

        Raises:
            LolaCommandError: On a length mismatch, a bad index or a non-finite value; nothing is
                applied.
        """
        idx, val = self._validate(indexes, positions, 'positions')
        if idx is None:
            self._positions[:] = np.clip(val, LOLA_LOWER_LIMITS, LOLA_UPPER_LIMITS)
        else:
            self._positions[idx] = np.clip(val, LOLA_LOWER_LIMITS[idx], LOLA_UPPER_LIMITS[idx])

    def apply_stiffnesses(self, indexes: Sequence[int], stiffnesses: Sequence[float]) -> None:
        """Merge an ``effectors/joint_stiffnesses`` command.

        Args:
            indexes: LoLA joint indexes (0..24).
            stiffnesses: Stiffnesses, same length; clamped to [0, 1].

        Raises:
            LolaCommandError: On a length mismatch, a bad index or a non-finite value; nothing is
                applied.
        """
        idx, val = self._validate(indexes, stiffnesses, 'stiffnesses')
        self._stiffnesses[slice(None) if idx is None else idx] = np.clip(val, 0.0, 1.0)

    @property
    def positions(self) -> np.ndarray:
        """Retained position targets, LoLA order, shape (25,) [rad] (a copy)."""
        return self._positions.copy()

    @property
    def stiffnesses(self) -> np.ndarray:
        """Retained stiffnesses, LoLA order, shape (25,) in [0, 1] (a copy)."""
        return self._stiffnesses.copy()

    def urdf_positions(self) -> np.ndarray:
        """Position targets for the 26 URDF revolute joints (URDF order; RHipYawPitch coupled)."""
        return self._positions[URDF_TO_LOLA_INDEX]

    def urdf_stiffnesses(self) -> np.ndarray:
        """Stiffnesses for the 26 URDF revolute joints (URDF order; RHipYawPitch coupled)."""
        return self._stiffnesses[URDF_TO_LOLA_INDEX]
