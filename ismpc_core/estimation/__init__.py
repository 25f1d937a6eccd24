"""State estimation: CoM and torso state in odom from joints, IMU and FSR (numpy only).

Typical use::

    from ismpc_core.estimation import EstimatorInput, StateEstimator
    estimator = StateEstimator(robot_model)  # any object with soles_and_com_in_torso()
    estimate = estimator.update(EstimatorInput(joints, accel, gyro, fsr, angle), t)
"""

from ismpc_core.estimation.estimator import (
    NAO_FSR_CELLS_IN_SOLE,
    EstimatorConfig,
    EstimatorInput,
    EstimatorOutput,
    Kinematics,
    StateEstimator,
    quaternion_of,
    rotation_of_quaternion,
    rotation_rpy,
    rpy_of,
)
from ismpc_core.estimation.filters import (
    ConstantVelocityFilter,
    LipComFilter,
    SupportDetector,
    SupportState,
)

__all__ = [
    'ConstantVelocityFilter', 'EstimatorConfig', 'EstimatorInput', 'EstimatorOutput',
    'Kinematics', 'LipComFilter', 'NAO_FSR_CELLS_IN_SOLE', 'StateEstimator', 'SupportDetector',
    'SupportState', 'quaternion_of', 'rotation_of_quaternion',
    'rotation_rpy', 'rpy_of',
]
