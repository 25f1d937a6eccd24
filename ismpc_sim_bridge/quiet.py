"""Silencing what PyBullet's C code prints on the process's stdout and stderr.

PyBullet prints its build time on stderr when imported and `argv[0]=` on stdout when it
connects, with C `printf`, which Python's `sys.stdout`/`sys.stderr` cannot catch.
`c_output_silenced` points file descriptors 1 and 2 at /dev/null for the duration of a block;
Python exceptions raised inside still propagate and are printed after it. GUI connections are
not silenced: their messages may matter to the person who asked for the window.
"""

import contextlib
import os
import sys


@contextlib.contextmanager
def c_output_silenced(enabled: bool = True, descriptors: tuple[int, ...] = (1, 2)):
    """The descriptors go to /dev/null inside the block (nothing happens if they cannot)."""
    if not enabled:
        yield
        return
    saved = []
    try:
        for stream in (sys.stdout, sys.stderr):
            if stream is not None:
                stream.flush()
        with open(os.devnull, 'wb') as null:
            for fd in descriptors:
                saved.append((fd, os.dup(fd)))
                os.dup2(null.fileno(), fd)
    except (OSError, ValueError):
        pass  # a closed descriptor: print as it will
    try:
        yield
    finally:
        for fd, copy in saved:
            os.dup2(copy, fd)
            os.close(copy)
