"""Node loggers of the standalone runtime, with rclpy's once / throttle / skip_first options.

Records go to Python's `logging` (logger `ismpc.<node name>`), formatted as rclpy's console
output `[LEVEL] [sim time] [node]: message`. Throttling always runs on the simulated clock, so a
run logs the same lines however fast it computes.
"""

import logging
import sys

_NS = 1_000_000_000


class RuntimeLogger:
    """The object `Node.get_logger()` returns in the runtime."""

    def __init__(self, name: str, now_ns):
        """Create a logger.

        Args:
            name: the node's logger name (its name, dots for namespaces, as in rclpy).
            now_ns: callable returning the current simulated time [ns].
        """
        self.name = name
        self._now_ns = now_ns
        self._logger = logging.getLogger(f'ismpc.{name}')
        self._sites: dict[tuple, dict] = {}

    def get_child(self, suffix: str) -> 'RuntimeLogger':
        """A logger named `<name>.<suffix>`."""
        return RuntimeLogger(f'{self.name}.{suffix}', self._now_ns)

    def log(self, message, level: int, *, once: bool = False,
            throttle_duration_sec: float | None = None, throttle_time_source_type=None,
            skip_first: bool = False, _depth: int = 1) -> bool:
        """Log `message` at a Python logging level; True when it was emitted.

        `throttle_time_source_type` is accepted for rclpy compatibility; the runtime always
        throttles on simulated time.
        """
        del throttle_time_source_type
        frame = sys._getframe(_depth)
        site = self._sites.setdefault((frame.f_code.co_filename, frame.f_lineno), {'calls': 0})
        site['calls'] += 1
        now = self._now_ns()
        if once and site.get('logged'):
            return False
        if skip_first and site['calls'] == 1:
            return False
        if throttle_duration_sec is not None:
            last = site.get('last')
            if last is not None and now - last < throttle_duration_sec * _NS:
                return False
        if not self._logger.isEnabledFor(level):
            return False
        site['logged'] = True
        site['last'] = now
        name = logging.getLevelName(level).replace('CRITICAL', 'FATAL').replace('WARNING',
                                                                                  'WARN')
        self._logger.log(level, '[%s] [%.3f] [%s]: %s', name, now / _NS, self.name, message)
        return True

    def debug(self, message, **kwargs) -> bool:
        """Log at DEBUG."""
        return self.log(message, logging.DEBUG, _depth=2, **kwargs)

    def info(self, message, **kwargs) -> bool:
        """Log at INFO."""
        return self.log(message, logging.INFO, _depth=2, **kwargs)

    def warning(self, message, **kwargs) -> bool:
        """Log at WARN."""
        return self.log(message, logging.WARNING, _depth=2, **kwargs)

    warn = warning

    def error(self, message, **kwargs) -> bool:
        """Log at ERROR."""
        return self.log(message, logging.ERROR, _depth=2, **kwargs)

    def fatal(self, message, **kwargs) -> bool:
        """Log at FATAL."""
        return self.log(message, logging.CRITICAL, _depth=2, **kwargs)
