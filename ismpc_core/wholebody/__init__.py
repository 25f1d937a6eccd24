"""Whole-body kinematic control of the NAO (Pinocchio; imported only inside this subpackage).

Typical use::

    from ismpc_core.wholebody import RobotModel, WholeBodyController, WholeBodyReference
    controller = WholeBodyController(RobotModel.from_urdf(urdf_path))
    command = controller.step(joint_positions, WholeBodyReference.from_planner_output(out), t)
    command.joint_positions  # 25 targets, LoLA order; command.status says what happened
"""

from ismpc_core.wholebody.activation import HeightBlend
from ismpc_core.wholebody.config import DEFAULT_POSTURE, StepBounds, WholeBodyConfig
from ismpc_core.wholebody.controller import (
    WholeBodyCommand,
    WholeBodyController,
    WholeBodyReference,
    WholeBodyStatus,
)
from ismpc_core.wholebody.joints import LEG_JOINT_NAMES, LOLA_JOINT_NAMES
from ismpc_core.wholebody.model import ModelSpec, RobotModel
from ismpc_core.wholebody.schedule import FootScheduler, FootTarget
from ismpc_core.wholebody.stiffness import StiffnessRamp
from ismpc_core.wholebody.swing import SwingTrajectory

__all__ = [
    'DEFAULT_POSTURE', 'FootScheduler', 'FootTarget', 'HeightBlend', 'LEG_JOINT_NAMES',
    'LOLA_JOINT_NAMES', 'ModelSpec', 'RobotModel', 'StepBounds', 'StiffnessRamp',
    'SwingTrajectory', 'WholeBodyCommand', 'WholeBodyConfig', 'WholeBodyController',
    'WholeBodyReference', 'WholeBodyStatus',
]
