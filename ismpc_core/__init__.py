"""ismpc_core: Intrinsically Stable MPC for humanoid gait generation, free of ROS and simulators.

Scianca, Cognetti, De Simone, Lanari, Oriolo, "Intrinsically Stable MPC for Humanoid Gait
Generation", Humanoids 2016. Only numpy, scipy and osqp are needed here (the optional
whole-body controller also needs Pinocchio).
"""

from ismpc_core.errors import ConfigError, IsmpcError, PlanError, ScenarioError, StateError

__all__ = ['ConfigError', 'IsmpcError', 'PlanError', 'ScenarioError', 'StateError']
