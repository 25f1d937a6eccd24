"""The NAO's sole as the suite draws and judges it (footstep boxes, support polygons, CoP in
support): one definition, the robot model's (`ismpc_sim_bridge.model.SOLE_SIZE`, measured
from the NAO's foot: 0.160 m along the foot, 0.0888 m across)."""

from ismpc_sim_bridge.model import SOLE_LENGTH, SOLE_WIDTH

FOOT_LENGTH = float(SOLE_LENGTH)  # [m] x extent of the sole, along the foot
FOOT_WIDTH = float(SOLE_WIDTH)  # [m] y extent of the sole, across the foot
