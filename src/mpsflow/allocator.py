"""Give freed large arrays back to the operating system (glibc only).

glibc's ``malloc`` serves a block from the heap when it is smaller than its mmap
threshold and maps fresh pages for it otherwise.  The threshold starts at 128 kB and
grows to the size of any mapped block that is freed, up to 32 MB.  A time step frees
and allocates many arrays of a few megabytes (per-particle work arrays, the
neighbour search's, the multigrid products'); once the threshold has grown past them
they come from the heap, and the heap keeps what they free.  On a 2D dam break of
316,640 particles that kept resident memory was about 120 MB (380 bytes per
particle) above what the arrays in use needed, and it set the run's peak.

:func:`return_freed_memory` fixes the threshold (which also stops it from growing),
so blocks of at least that size are mapped and go back to the system when freed.
:class:`mpsflow.simulation.Simulation` does this for runs of at least
:data:`LARGE_RUN` particles.  Below that size the memory matters less than the time
of mapping fresh pages (about 3 % of a step at 20k particles, measured with the
threshold at 1 MB; within the noise at 320k).
"""

from __future__ import annotations

import ctypes
import sys

M_MMAP_THRESHOLD = -3  # glibc's mallopt parameter number
THRESHOLD_BYTES = 1 << 20
LARGE_RUN = 100_000  # particles

_applied: int | None = None


def return_freed_memory(threshold: int = THRESHOLD_BYTES) -> bool:
    """Map (and on free unmap) every block of at least ``threshold`` bytes.

    Returns True where it took effect (Linux with glibc), False elsewhere.  The
    setting holds for the whole process."""
    global _applied
    if _applied == threshold:
        return True
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None)
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    mallopt.restype = ctypes.c_int
    if mallopt(M_MMAP_THRESHOLD, int(threshold)) != 1:
        return False
    _applied = threshold
    return True


def applied_threshold() -> int | None:
    """The threshold set by :func:`return_freed_memory` in this process, if any."""
    return _applied
