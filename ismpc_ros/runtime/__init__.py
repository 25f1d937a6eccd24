"""The standalone runtime: rclpy's node API on a simulated clock, in one process, recorded.

See `ismpc_ros.runtime.core` for the scheduling rules.
"""

from ismpc_ros.runtime.core import GraphError, Node, Publisher, Runtime, Subscription, Timer
from ismpc_ros.runtime.parameters import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    Parameter,
    ParameterAlreadyDeclaredException,
    ParameterException,
    ParameterNotDeclaredException,
)
from ismpc_ros.runtime.time import Clock, Duration, Time

__all__ = [
    'Clock', 'Duration', 'GraphError', 'InvalidParameterTypeException',
    'InvalidParameterValueException', 'Node', 'Parameter', 'ParameterAlreadyDeclaredException',
    'ParameterException', 'ParameterNotDeclaredException', 'Publisher', 'Runtime',
    'Subscription', 'Time', 'Timer',
]
