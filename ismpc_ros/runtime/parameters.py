"""Parameters of the standalone runtime, with rclpy's semantics.

The same checks as rclpy's `Node.declare_parameter` / `set_parameters`: the type is fixed by the
declared default (no dynamic typing), `floating_point_range` / `integer_range` of the descriptor
bound the value, read-only parameters cannot be set after declaration, and every
on-set-parameters callback must accept the change.
"""

import enum
import math

from ismpc_core.errors import IsmpcError
from ismpc_ros.wire import msgs


class ParameterException(IsmpcError):  # noqa: N818 (rclpy's names)
    """Base of the runtime's parameter errors (rclpy raises its own exception types)."""


class ParameterAlreadyDeclaredException(ParameterException):  # noqa: N818 (rclpy's names)
    """The parameter was declared before."""


class ParameterNotDeclaredException(ParameterException):  # noqa: N818 (rclpy's names)
    """The parameter was never declared."""


class InvalidParameterTypeException(ParameterException):  # noqa: N818 (rclpy's names)
    """The value's type differs from the declared type."""


class InvalidParameterValueException(ParameterException):  # noqa: N818 (rclpy's names)
    """The value is out of the descriptor's range or a callback rejected it."""


class Parameter:
    """A named parameter value, like `rclpy.parameter.Parameter`."""

    class Type(enum.IntEnum):
        """Parameter types; values are rcl_interfaces/msg/ParameterType's."""

        NOT_SET = 0
        BOOL = 1
        INTEGER = 2
        DOUBLE = 3
        STRING = 4
        BYTE_ARRAY = 5
        BOOL_ARRAY = 6
        INTEGER_ARRAY = 7
        DOUBLE_ARRAY = 8
        STRING_ARRAY = 9

        @classmethod
        def from_parameter_value(cls, value) -> 'Parameter.Type':
            """The type of a Python value.

            Raises:
                TypeError: not a parameter value type.
            """
            if value is None:
                return cls.NOT_SET
            if isinstance(value, bool):
                return cls.BOOL
            if isinstance(value, int):
                return cls.INTEGER
            if isinstance(value, float):
                return cls.DOUBLE
            if isinstance(value, str):
                return cls.STRING
            if isinstance(value, bytes):
                return cls.BYTE_ARRAY
            if isinstance(value, (list, tuple)):
                for element_type, array_type in ((bool, cls.BOOL_ARRAY), (int, cls.INTEGER_ARRAY),
                                                 (float, cls.DOUBLE_ARRAY),
                                                 (str, cls.STRING_ARRAY)):
                    if value and all(isinstance(v, element_type) and
                                     (element_type is bool or not isinstance(v, bool))
                                     for v in value):
                        return array_type
                if not value:
                    return cls.STRING_ARRAY
            raise TypeError(f'not a parameter value: {value!r}')

    def __init__(self, name: str, type_: 'Parameter.Type | None' = None, value=None):
        if type_ is None:
            type_ = Parameter.Type.from_parameter_value(value)
        self.name = name
        self.type_ = Parameter.Type(type_)
        self.value = list(value) if isinstance(value, tuple) else value

    def __repr__(self):
        return f'Parameter({self.name!r}, {self.type_.name}, {self.value!r})'


def range_violation(name: str, value, descriptor) -> str | None:
    """Why a value is outside the descriptor's range (None when inside).

    Follows rclpy: bounds inclusive (with a small tolerance for doubles), step 0 = any value.
    """
    for ranges, is_float in ((descriptor.floating_point_range, True),
                             (descriptor.integer_range, False)):
        if not ranges or isinstance(value, bool) or not isinstance(value, (int, float)):
            continue
        bounds = ranges[0]
        low, high, step = bounds.from_value, bounds.to_value, bounds.step
        tolerance = 1e-9 * max(1.0, abs(low), abs(high)) if is_float else 0
        inside = low - tolerance <= value <= high + tolerance
        if inside and step:
            ratio = (value - low) / step
            inside = abs(ratio - round(ratio)) <= 1e-9 or math.isclose(value, high)
        if not inside:
            return (f'parameter {name!r} value {value!r} out of range: '
                    f'min {low}, max {high}, step {step}')
    return None


def set_result(successful: bool, reason: str = ''):
    """An rcl_interfaces/msg/SetParametersResult."""
    return msgs.get('rcl_interfaces/msg/SetParametersResult')(successful=successful,
                                                              reason=reason)
