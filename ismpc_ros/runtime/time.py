"""Time, Duration and Clock of the standalone runtime (the subset of rclpy's that nodes use).

All times are integer nanoseconds of simulated time, as with rclpy under `use_sim_time`.
"""

from functools import total_ordering

from ismpc_ros.wire import msgs

_NS = 1_000_000_000
_new = object.__new__


@total_ordering
class Duration:
    """A span of time, like `rclpy.duration.Duration`."""

    __slots__ = ('nanoseconds',)

    def __init__(self, *, seconds: float = 0.0, nanoseconds: int = 0):
        self.nanoseconds = int(round(seconds * _NS)) + int(nanoseconds)

    def to_msg(self):
        """As builtin_interfaces/msg/Duration."""
        sec, nanosec = divmod(self.nanoseconds, _NS)
        return msgs.get('builtin_interfaces/msg/Duration')(sec=sec, nanosec=nanosec)

    def __eq__(self, other):
        return isinstance(other, Duration) and self.nanoseconds == other.nanoseconds

    def __lt__(self, other):
        if not isinstance(other, Duration):
            return NotImplemented
        return self.nanoseconds < other.nanoseconds

    def __hash__(self):
        return hash(self.nanoseconds)

    def __repr__(self):
        return f'Duration(nanoseconds={self.nanoseconds})'


@total_ordering
class Time:
    """A point in (simulated) time, like `rclpy.time.Time`."""

    __slots__ = ('nanoseconds',)

    def __init__(self, *, seconds: float = 0.0, nanoseconds: int = 0):
        self.nanoseconds = int(round(seconds * _NS)) + int(nanoseconds)
        if self.nanoseconds < 0:
            raise ValueError('time must not be negative')

    @classmethod
    def from_nanoseconds(cls, nanoseconds: int) -> 'Time':
        """`Time(nanoseconds=nanoseconds)` of an int, without the seconds' arithmetic (every
        clock read of every node makes one).

        Raises:
            ValueError: negative.
        """
        if nanoseconds < 0:
            raise ValueError('time must not be negative')
        time = _new(cls)
        time.nanoseconds = int(nanoseconds)
        return time

    def seconds_nanoseconds(self) -> tuple[int, int]:
        """(seconds, nanoseconds) as in builtin_interfaces/msg/Time."""
        return divmod(self.nanoseconds, _NS)

    def to_msg(self):
        """As builtin_interfaces/msg/Time."""
        sec, nanosec = self.seconds_nanoseconds()
        return msgs.get('builtin_interfaces/msg/Time')(sec=sec, nanosec=nanosec)

    @classmethod
    def from_msg(cls, msg) -> 'Time':
        """From a builtin_interfaces/msg/Time."""
        return cls(nanoseconds=msg.sec * _NS + msg.nanosec)

    def __add__(self, other):
        if isinstance(other, Duration):
            return Time(nanoseconds=self.nanoseconds + other.nanoseconds)
        return NotImplemented

    __radd__ = __add__

    def __sub__(self, other):
        if isinstance(other, Time):
            return Duration(nanoseconds=self.nanoseconds - other.nanoseconds)
        if isinstance(other, Duration):
            return Time(nanoseconds=self.nanoseconds - other.nanoseconds)
        return NotImplemented

    def __eq__(self, other):
        return isinstance(other, Time) and self.nanoseconds == other.nanoseconds

    def __lt__(self, other):
        if not isinstance(other, Time):
            return NotImplemented
        return self.nanoseconds < other.nanoseconds

    def __hash__(self):
        return hash(self.nanoseconds)

    def __repr__(self):
        return f'Time(nanoseconds={self.nanoseconds})'


class Clock:
    """A node's clock: reads the runtime's simulated time."""

    def __init__(self, now_ns):
        """Create a clock.

        Args:
            now_ns: callable returning the current simulated time [ns].
        """
        self._now_ns = now_ns

    def now(self) -> Time:
        """The current simulated time."""
        return Time.from_nanoseconds(self._now_ns())
