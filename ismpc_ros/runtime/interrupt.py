"""SIGINT, SIGTERM and SIGHUP in the CLI: stop between steps, keep what was recorded, exit
128 + the signal (130, 143, 129).

Two ways to take a signal:

* `raising_on_signals()` (the whole CLI): SIGTERM and SIGHUP raise `Terminated`, a
  `KeyboardInterrupt` as SIGINT raises, so `finally` blocks run and the CLI exits 143 / 129
  (130 for SIGINT).
* `StopRequest` (a run, e.g. `run_walk`, from its start to its end): a signal only sets a flag
  that the run reads between two steps, so no callback and no bag write is cut in half. Inside
  `StopRequest.abortable()` (the start-up and the loop; reading the bag for the summary and
  drawing the plots), a second signal raises `Aborted` once, to skip what is left of that
  part (a user who insists is not kept waiting); everywhere else (closing the bag, writing
  the summary, releasing the run directory) signals are only counted, so what is being
  written is finished first.
"""

import contextlib
import signal
import threading

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class Terminated(KeyboardInterrupt):
    """SIGTERM, SIGHUP (or another stop signal) arrived; `signal` is its number."""

    def __init__(self, signum: int = signal.SIGTERM):
        super().__init__(signal.Signals(signum).name)
        self.signal = int(signum)


def exit_code(exc: KeyboardInterrupt) -> int:
    """128 + the signal's number: 130 for SIGINT (Ctrl-C), 143 for SIGTERM, 129 for SIGHUP."""
    return 128 + int(getattr(exc, 'signal', signal.SIGINT))


def _in_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _raise(signum: int):
    if signum == signal.SIGINT:
        raise KeyboardInterrupt
    raise Terminated(signum)


@contextlib.contextmanager
def raising_on_signals():
    """SIGTERM and SIGHUP raise `Terminated` in the main thread while the block runs."""
    if not _in_main_thread():
        yield
        return

    def handler(signum, frame):
        _raise(signum)
    previous = {s: signal.signal(s, handler) for s in (signal.SIGTERM, signal.SIGHUP)}
    try:
        yield
    finally:
        for signum, old in previous.items():
            signal.signal(signum, old)


raising_on_sigterm = raising_on_signals  # the name of the first version


class Aborted(KeyboardInterrupt):
    """A second signal inside `StopRequest.abortable()`; `signal` is its number."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signal = int(signum)


class StopRequest:
    """SIGINT/SIGTERM/SIGHUP as a flag for a run to read (`signal` is None until one arrives).

    Use as a context manager around the run; outside the main thread it never fires (signals
    are delivered to the main thread only) and the run goes to its end.

    Attributes:
        signal: the first signal's number (None: none yet).
        count: how many arrived.
    """

    SIGNALS = STOP_SIGNALS

    def __init__(self):
        self.signal: int | None = None
        self.count = 0
        self._abortable = False
        self._previous = {}

    @property
    def again(self) -> bool:
        """A second signal arrived: do only what keeps the record (close, a short summary)."""
        return self.count > 1

    def _handle(self, signum, frame):
        self.count += 1
        if self.signal is None:
            self.signal = int(signum)
        elif self._abortable:  # a second one: skip what is left of this part, once
            self._abortable = False
            raise Aborted(signum)

    @contextlib.contextmanager
    def abortable(self):
        """A part of the run that a second signal cuts short (`Aborted`, raised at most once;
        one that arrived before the part raises at its start)."""
        if self.again:
            raise Aborted(self.signal)
        self._abortable = True
        try:
            yield self
        finally:
            self._abortable = False

    def __enter__(self):
        if _in_main_thread():
            self._previous = {s: signal.signal(s, self._handle) for s in self.SIGNALS}
        return self

    def __exit__(self, *exc):
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)
        self._previous = {}
