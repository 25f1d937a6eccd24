"""SIGINT and SIGTERM in the CLI: stop between steps, keep what was recorded, exit 130/143.

Two ways to take a signal:

* `raising_on_sigterm()` (the whole CLI): SIGTERM raises `Terminated`, a `KeyboardInterrupt`
  as SIGINT raises, so `finally` blocks run (bags close) and the CLI exits 143 (130 for SIGINT).
* `StopRequest` (a closed loop, e.g. `run_walk`): the first SIGINT or SIGTERM only sets a flag
  that the loop reads between two steps, so no callback and no bag write is cut in half; a
  second one raises as above (a user who insists is not kept waiting).
"""

import contextlib
import signal
import threading


class Terminated(KeyboardInterrupt):
    """SIGTERM (or another stop signal) arrived; `signal` is its number."""

    def __init__(self, signum: int = signal.SIGTERM):
        super().__init__(signal.Signals(signum).name)
        self.signal = int(signum)


def exit_code(exc: KeyboardInterrupt) -> int:
    """128 + the signal's number: 130 for SIGINT (Ctrl-C), 143 for SIGTERM."""
    return 128 + int(getattr(exc, 'signal', signal.SIGINT))


def _in_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


@contextlib.contextmanager
def raising_on_sigterm():
    """SIGTERM raises `Terminated` in the main thread while the block runs."""
    if not _in_main_thread():
        yield
        return

    def handler(signum, frame):
        raise Terminated(signum)
    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


class StopRequest:
    """SIGINT/SIGTERM as a flag for a loop to read (`signal` is None until one arrives).

    Use as a context manager around the loop; outside the main thread it never fires (signals
    are delivered to the main thread only) and the loop runs to its end.
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self):
        self.signal: int | None = None
        self._previous = {}

    def _handle(self, signum, frame):
        if self.signal is not None:  # the second one: stop now
            if signum == signal.SIGINT:
                raise KeyboardInterrupt
            raise Terminated(signum)
        self.signal = int(signum)

    def __enter__(self):
        if _in_main_thread():
            self._previous = {s: signal.signal(s, self._handle) for s in self.SIGNALS}
        return self

    def __exit__(self, *exc):
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)
        self._previous = {}
