"""How glibc's ``malloc`` treats the large arrays a time step frees (Linux only).

A time step allocates and frees arrays of a few megabytes every step: the neighbour
lists and their slots, the pressure matrix, the multigrid products, per-particle work
arrays.  glibc serves a block from its heap when it is smaller than the mmap
threshold, and maps fresh pages for it otherwise.  The threshold starts at 128 kB and
grows to the size of any mapped block that is freed (up to 32 MB); the heap gives
memory at its top back to the system once more than twice that is free there.  Both
adjustments hurt here, in different ways:

- fresh pages cost a page fault each on first touch, which in a virtual machine is
  about a microsecond: at 20k particles (2D dam break) a step took 2,300 faults and
  4.6 ms of system time, 5 to 10 % of the step;
- a heap that keeps freed blocks holds memory that no array uses: at 316,640 particles
  about 120 MB (380 bytes per particle) above what the arrays in use needed, which set
  the run's peak.

So :meth:`mpsflow.simulation.Simulation.run` picks one of two settings by the size of
the run, for as long as it runs (:func:`scoped`; both fix the threshold, which also stops
its adjustment):

- below :data:`LARGE_RUN` particles, :func:`keep_freed_memory`: blocks up to 32 MB come
  from the heap and the heap is never trimmed, so a step reuses the pages of the one
  before (no page faults after the first steps; 2D dam break, 20k particles: a step
  5 to 10 % faster, 80k: about 5 %);
- from :data:`LARGE_RUN` particles, :func:`return_freed_memory`: blocks of 1 MB and
  more are mapped and go back to the system when freed (316,640 particles: peak
  memory 2,062 to 1,919 bytes per particle, the step within 2 % of the default).

When the run ends the setting before it comes back: the one of an enclosing run, else
glibc's initial thresholds (128 kB each, or those of ``MALLOC_MMAP_THRESHOLD_`` and
``MALLOC_TRIM_THRESHOLD_``).  glibc can neither report its settings nor turn the
adjustment of the mmap threshold on again once a threshold was set, so after a run the
threshold stays at its initial value instead of growing with the blocks freed.
"""

from __future__ import annotations

import ctypes
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager

M_TRIM_THRESHOLD = -1  # glibc's mallopt parameter numbers
M_MMAP_THRESHOLD = -3
RETURN_THRESHOLD = 1 << 20  # bytes
KEEP_THRESHOLD = 32 << 20  # glibc's largest mmap threshold
NEVER_TRIM = 2**31 - 1
LARGE_RUN = 100_000  # particles
DEFAULT_THRESHOLD = 128 << 10  # glibc's initial mmap and trim thresholds (bytes)

_applied: str | None = None


def _mallopt():
    if not sys.platform.startswith("linux"):
        return None
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return None
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    mallopt.restype = ctypes.c_int
    return mallopt


def return_freed_memory() -> bool:
    """Map (and on free unmap) every block of at least 1 MB.  True where it took effect
    (Linux with glibc).  The setting holds for the whole process."""
    global _applied
    mallopt = _mallopt()
    if mallopt is None or mallopt(M_MMAP_THRESHOLD, RETURN_THRESHOLD) != 1:
        return False
    _applied = "return"
    return True


def keep_freed_memory() -> bool:
    """Serve blocks of up to 32 MB from the heap and never trim it, so freed pages are
    used again without page faults.  True where it took effect (Linux with glibc)."""
    global _applied
    mallopt = _mallopt()
    if mallopt is None:
        return False
    if mallopt(M_MMAP_THRESHOLD, KEEP_THRESHOLD) != 1 or mallopt(M_TRIM_THRESHOLD,
                                                                 NEVER_TRIM) != 1:
        return False
    _applied = "keep"
    return True


def for_run(particles: int) -> bool:
    """The setting for a run of ``particles`` particles (see the module text)."""
    return return_freed_memory() if particles >= LARGE_RUN else keep_freed_memory()


def applied() -> str | None:
    """``"keep"`` or ``"return"``: the setting last made in this process, if any."""
    return _applied


def _initial(variable: str) -> int:
    try:
        return int(os.environ.get(variable, DEFAULT_THRESHOLD))
    except ValueError:
        return DEFAULT_THRESHOLD


def restore(setting: str | None) -> bool:
    """Make ``setting`` (``"keep"``, ``"return"`` or ``None``: glibc's initial
    thresholds, see the module text) the current one.  True where it took effect."""
    global _applied
    if setting == "keep":
        return keep_freed_memory()
    mallopt = _mallopt()
    if mallopt is None:
        return False
    mmap = RETURN_THRESHOLD if setting == "return" else _initial("MALLOC_MMAP_THRESHOLD_")
    if (mallopt(M_MMAP_THRESHOLD, mmap) != 1
            or mallopt(M_TRIM_THRESHOLD, _initial("MALLOC_TRIM_THRESHOLD_")) != 1):
        return False
    _applied = setting
    return True


@contextmanager
def scoped(particles: int) -> Iterator[str | None]:
    """The setting for a run of ``particles`` particles while the ``with`` block runs
    (it yields :func:`applied`); the setting before it afterwards."""
    before = _applied
    for_run(particles)
    try:
        yield applied()
    finally:
        if applied() != before:
            restore(before)
