"""Child processes that never outlive the run that started them.

A run's children (a sweep's walks, an rclpy walk's node processes and recorder) get a
parent-death signal (Linux `prctl(PR_SET_PDEATHSIG, SIGTERM)`): when the run dies, even by
SIGKILL, the kernel sends each of them SIGTERM, and each closes what it writes (a walk its
bag, the recorder the bag) and exits. The signal comes when the *thread* that started the
child ends, so children are started from the run's main thread.
"""

import os
import signal
import sys


def parent_death_signal(parent: int):
    """A `preexec_fn` for `subprocess.Popen`: SIGTERM to the child when the thread that started
    it ends, however it ends; None where there is no prctl (not Linux).

    Args:
        parent: the starting process's pid (`os.getpid()`), to catch a parent that died
            before the prctl took effect (the child is then an orphan already and ends).
    """
    if not sys.platform.startswith('linux'):
        return None
    try:
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        prctl = libc.prctl
    except (OSError, AttributeError):
        return None

    def setup():
        prctl(1, int(signal.SIGTERM), 0, 0, 0)  # PR_SET_PDEATHSIG
        if os.getppid() != parent:  # the parent died before the prctl: end at once
            os.kill(os.getpid(), signal.SIGTERM)
    return setup
