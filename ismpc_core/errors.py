"""Exceptions of the ismpc core: one base class, subclasses that carry context."""


class IsmpcError(Exception):
    """Base class of every error raised on purpose by ismpc."""


class ConfigError(IsmpcError, ValueError):
    """A parameter is out of range or inconsistent (names the field)."""

    def __init__(self, field: str, message: str):
        super().__init__(f'{field}: {message}')
        self.field = field


class StateError(IsmpcError, ValueError):
    """A state or reference given to the controller is not usable (NaN, inf, wrong shape)."""


class PlanError(IsmpcError, ValueError):
    """A footstep plan does not cover what is asked of it (e.g. it ends inside the horizon)."""


class InputFileError(IsmpcError, ValueError):
    """A file given to ismpc cannot be read as what it should be (names the file and why)."""


class ScenarioError(InputFileError):
    """A scenario file is malformed; the message names the file and the key."""


class QpDataError(IsmpcError, ValueError):
    """The QP solver refused the problem data of an update or a setup; nothing was solved.

    Attributes:
        solver: the solver's name.
        code: the solver's exit code (0 when the data was refused before reaching it).
        detail: what was wrong.
    """

    def __init__(self, solver: str, code: int, detail: str):
        super().__init__(f'{solver} refused the QP data (code {code}): {detail}')
        self.solver = solver
        self.code = code
        self.detail = detail
