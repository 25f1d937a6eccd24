"""Exceptions of the simulator bridge (subclasses of the suite's :class:`IsmpcError`)."""

from ismpc_core.errors import IsmpcError


class LolaCommandError(IsmpcError, ValueError):
    """A LoLA command was rejected (nothing of it was applied).

    Attributes:
        field: The offending part of the command ('indexes', 'positions', 'stiffnesses').
    """

    def __init__(self, field: str, message: str):
        super().__init__(f'{field}: {message}')
        self.field = field


class SimulationProcessError(IsmpcError, RuntimeError):
    """The simulator's child process could not be started, or died."""
