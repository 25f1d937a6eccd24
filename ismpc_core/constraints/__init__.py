"""Constraint families, one small class each, producing their QP rows (see ismpc_core.qp)."""

from ismpc_core.constraints.footsteps import FootstepKinematics
from ismpc_core.constraints.zmp import ZmpIntegration, ZmpRegion

__all__ = ['FootstepKinematics', 'ZmpIntegration', 'ZmpRegion']
