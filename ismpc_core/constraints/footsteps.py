"""Kinematic constraint of the footstep variables: a box in the previous foot's frame (Sect. V-A).

For footstep slot m with predecessor p (slot m-1, or for m = 0 the last landed/frozen footstep,
a constant f_p), in the frame of the predecessor's yaw theta_p (known: orientations are planned
before the QP, see ismpc_core.gait):

    lower_m <= R(theta_p)' (f_m - f_p) <= upper_m,

two rows per slot. lower/upper encode the step-length bound along the foot and the lateral
minimum and maximum distance (feet never cross or collide); their sign depends on the side of
the landing foot. A slot the schedule does not use gets lower = upper = 0 (it repeats its
predecessor), so the pattern of the QP is the same in every tick.
"""

import math

import numpy as np

from ismpc_core.qp import Constraint, QpContext, VariableLayout


class FootstepKinematics(Constraint):
    """Relative box on consecutive footsteps, rows 2m (along) and 2m+1 (across) per slot m.

    Reads ctx.kinematics (ismpc_core.qp.FootstepBoxes): `yaws` (S,) the yaws of the box
    frames [rad] (the predecessor's, or midway between the predecessor and the slot:
    GaitPlanner's `kinematic_frame`), `lower` and `upper` (S, 2) in that frame [m], and
    `anchor` (2,) the position of slot 0's constant predecessor [m].

    Args:
        n_slots: S.
        f_blocks: footstep blocks (x, y).
    """

    name = 'footstep_kinematics'

    def __init__(self, n_slots: int, f_blocks=('fx', 'fy')):
        self.S = int(n_slots)
        self.f_blocks = f_blocks
        self._last = None  # (yaws' bytes, values, cos and sin of slot 0's predecessor)
        self._last_bounds = None  # (box lower, upper, anchor key, lower, upper) of values()

    def structure(self, layout: VariableLayout):
        fx, fy = (layout.index(b) for b in self.f_blocks)
        rows, cols = [], []
        for m in range(self.S):
            for r in (2 * m, 2 * m + 1):
                rows += [r, r]
                cols += [fx[m], fy[m]]
                if m > 0:
                    rows += [r, r]
                    cols += [fx[m - 1], fy[m - 1]]
        # per slot m the rows along = (c, s) and across = (-s, c) of the predecessor's yaw,
        # each on f_m and (m > 0) with the opposite sign on f_(m-1): the order above, as a
        # gather from (cos(yaw_0..S-1), sin(yaw_0..S-1)) with signs
        pick, sign = [], []
        for m in range(self.S):
            c, s = m, self.S + m
            pick += [c, s] + ([c, s] if m > 0 else []) + [s, c] + ([s, c] if m > 0 else [])
            sign += [1, 1] + ([-1, -1] if m > 0 else []) + [-1, 1] + ([1, -1] if m > 0 else [])
        self._pick = np.array(pick, dtype=np.int64)
        self._sign = np.array(sign, dtype=float)
        return np.array(rows), np.array(cols), 2 * self.S

    def values(self, ctx: QpContext):
        kin = ctx.kinematics
        yaws = np.asarray(kin.yaws, dtype=float)
        # the yaws change at touchdowns only: the values (read-only) are kept while the same
        # yaws, bit for bit, come back
        key = yaws.tobytes()
        if self._last is None or self._last[0] != key:
            cs = np.concatenate([np.cos(yaws), np.sin(yaws)])
            vals = self._sign * cs[self._pick]
            vals.flags.writeable = False
            self._last = (key, vals, float(cs[0]), float(cs[self.S]))
        _, vals, c, s = self._last
        ax, ay = np.asarray(kin.anchor, dtype=float).reshape(2).tolist()
        # the bounds change with the boxes and the anchor: kept (read-only) while the same
        # read-only box arrays (GaitSchedule.assign keeps them) and anchor come back
        # (with the signs: 0.0 == -0.0, but a signed zero can decide a sum's sign)
        bounds_key = (ax, ay, c, s) + tuple(math.copysign(1.0, v) for v in (ax, ay, c, s))
        kept = self._last_bounds
        if kept is not None and kept[0] is kin.lower and kept[1] is kin.upper and \
                kept[2] == bounds_key and _immutable(kin.lower) and _immutable(kin.upper):
            return vals, kept[3], kept[4]
        # (in Python floats: the same additions as on the arrays' entries, fewer calls)
        lower = np.asarray(kin.lower, dtype=float).reshape(-1).tolist()
        upper = np.asarray(kin.upper, dtype=float).reshape(-1).tolist()
        # slot 0: the predecessor is a constant, moved to the bounds: R(theta_0)' anchor
        along, across = c * ax + s * ay, -s * ax + c * ay
        lower[0] += along
        lower[1] += across
        upper[0] += along
        upper[1] += across
        lower, upper = np.array(lower), np.array(upper)
        lower.flags.writeable = upper.flags.writeable = False
        # (the box arrays are kept with the bounds: their ids cannot be reused meanwhile)
        self._last_bounds = (kin.lower, kin.upper, bounds_key, lower, upper)
        return vals, lower, upper

    def violation(self, ctx: QpContext, footsteps: np.ndarray) -> float:
        """Largest violation of the boxes by footstep values (S, 2) [m]."""
        kin = ctx.kinematics
        worst = 0.0
        prev = np.asarray(kin.anchor, dtype=float)
        for m in range(self.S):
            local = rotation_t(kin.yaws[m]) @ (footsteps[m] - prev)
            worst = max(worst, float(np.max(kin.lower[m] - local)),
                        float(np.max(local - kin.upper[m])))
            prev = footsteps[m]
        return max(worst, 0.0)


def _immutable(a) -> bool:
    """A read-only array that owns its data (no writeable array behind it)."""
    return isinstance(a, np.ndarray) and not a.flags.writeable and a.base is None


def rotation_t(yaw: float) -> np.ndarray:
    """R(yaw)' (world -> frame of yaw)."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, s], [-s, c]])
