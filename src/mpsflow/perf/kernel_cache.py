"""Keep numba's on-disk cache of the compiled kernels consistent with the sources.

numba caches each compiled function next to its source file (``__pycache__/*.nbi``,
``*.nbc``) and compiles it again when that file changes, but not when a function it
inlines from another module does.  The neighbour loop of ``kernels/pairs.py``, for
example, is inlined into kernels of five other modules: after an edit of it those
modules' cached kernels would still hold the old code, with other results.

:func:`check` stamps the cache with a hash of every source file of the package and,
when the stamp does not match, deletes the package's cached kernels (the ``*.nbi`` and
``*.nbc`` files in its ``__pycache__`` folders, nothing else), so they are all compiled
again (about a minute, once).  It does nothing where the package folder cannot be
written (an installed package whose files do not change), or where ``NUMBA_CACHE_DIR``
moves the cache elsewhere.

Importing :mod:`mpsflow` does not check: :func:`ensure` does, once per process, before
the first kernel runs.  :class:`mpsflow.simulation.Simulation` calls it when it is
built and ``mpsflow bench`` before it measures; code that calls kernels without a
simulation calls it first.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

STAMP = "mpsflow-kernels.stamp"
PACKAGE = Path(__file__).resolve().parents[1]

_checked: set[Path] = set()


def source_hash(package: Path) -> str:
    """Hash of the names and contents of every ``.py`` file under ``package``."""
    h = hashlib.sha256()
    for path in sorted(package.rglob("*.py")):
        h.update(str(path.relative_to(package)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def cached_kernels(package: Path) -> list[Path]:
    """numba's cache files of ``package``: ``*.nbi`` and ``*.nbc`` in its ``__pycache__``
    folders."""
    return sorted(path for folder in package.rglob("__pycache__") if folder.is_dir()
                  for pattern in ("*.nbi", "*.nbc") for path in folder.glob(pattern)
                  if path.is_file() and not path.is_symlink())


def check(package: Path | None = None) -> bool:
    """Delete the cached kernels under ``package`` if its sources changed since the
    stamp was written; return True if it deleted (or stamped a fresh cache)."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return False
    package = PACKAGE if package is None else Path(package)
    stamp = package / "__pycache__" / STAMP
    try:
        digest = source_hash(package)
        if stamp.is_file() and stamp.read_text() == digest:
            return False
        for cached in cached_kernels(package):
            cached.unlink()
        stamp.parent.mkdir(exist_ok=True)
        stamp.write_text(digest)
    except OSError:  # read-only install, or another process at it: leave it alone
        return False
    return True


def ensure(package: Path | None = None) -> bool:
    """:func:`check` the first time in this process (per package); later calls do nothing.
    True if it deleted (or stamped a fresh cache)."""
    package = PACKAGE if package is None else Path(package).resolve()
    if package in _checked:
        return False
    _checked.add(package)
    return check(package)
