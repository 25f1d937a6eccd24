"""Preflight of the memory limits a walk runs under, checked before anything starts.

Native code cannot see signals: under an address-space limit too small for the walk
(`ulimit -v 450000`), OpenBLAS's allocator, called from the whole-body controller's SVD,
retries its failed `malloc` forever while holding the GIL, so no SIGTERM reaches Python and
only SIGKILL ends the process. A walk therefore checks first that the process's limits
(`ulimit -v`: RLIMIT_AS, `ulimit -d`: RLIMIT_DATA) leave it the room it needs beyond what it
already uses, and is refused (exit 2, naming the limit) when they do not.

The room is measured: a 2 s walk, from the moment the run directory is opened to its end,
grows the address space by 345 MB on the robot (pybullet: PyBullet, the whole-body model,
OpenBLAS's buffers) and by 98 MB on the LIP plant, and the data segment by 215 and 80 MB (this
machine, 2 cores, both OpenBLAS builds, numpy's and scipy's, with 2 threads each). `NEEDED`
is that with a margin of about 1.5, plus `PER_THREAD` for every BLAS thread beyond two.
"""

import os
import resource

from ismpc_core.errors import IsmpcError

MIB = 1 << 20
# plant -> (address space, data segment) [bytes] a walk needs beyond what the process uses
NEEDED = {'pybullet': (512 * MIB, 384 * MIB), 'lip': (192 * MIB, 160 * MIB)}
PER_THREAD = 64 * MIB  # [bytes] OpenBLAS buffers and a thread stack, both builds
_LIMITS = ((resource.RLIMIT_AS, 'VmSize', 'the address-space limit', 'ulimit -v', 0),
           (resource.RLIMIT_DATA, 'VmData', 'the data-segment limit', 'ulimit -d', 1))


class MemoryLimitError(IsmpcError):
    """The process's memory limits leave a walk too little room (exit 2: the limit is the
    input at fault)."""


def _status_bytes(field: str) -> int:
    """A `/proc/self/status` size [bytes] (0 where there is none: not Linux)."""
    try:
        with open('/proc/self/status', encoding='ascii') as status:
            for line in status:
                if line.startswith(field + ':'):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return 0


def blas_threads() -> int:
    """The threads OpenBLAS starts: OPENBLAS_NUM_THREADS (or OMP_NUM_THREADS), else a core
    each."""
    for name in ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS'):
        try:
            value = int(os.environ.get(name, ''))
        except ValueError:
            continue
        if value > 0:
            return value
    return os.cpu_count() or 1


def check_memory(plant: str, what: str = '') -> None:
    """Refuse a walk on `plant` that the process's memory limits would starve (`what`, such
    as 'a graph with the robot's nodes', names the run in the message).

    Raises:
        MemoryLimitError: naming the limit, what is left of it and what the walk needs.
    """
    extra = PER_THREAD * max(0, blas_threads() - 2)
    for limit, field, name, command, index in _LIMITS:
        soft, _ = resource.getrlimit(limit)
        if soft == resource.RLIM_INFINITY:
            continue
        left = soft - _status_bytes(field)
        needed = NEEDED.get(plant, NEEDED['pybullet'])[index] + extra
        if left < needed:
            raise MemoryLimitError(
                f'{name} ({command} {soft // 1024}) leaves this process {max(left, 0) // MIB} '
                f'MiB, and {what or f"a walk on the {plant} plant"} needs about '
                f'{needed // MIB} MiB more '
                '(under a limit it cannot meet, OpenBLAS retries forever and no signal can '
                f'stop it): raise it by {-(-(needed - left) // MIB)} MiB or more, or lift it')
