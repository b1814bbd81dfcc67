"""Keep numba's on-disk cache of the compiled kernels consistent with the sources.

numba caches each compiled function next to its source file (``__pycache__/*.nbi``,
``*.nbc``) and compiles it again when that file changes, but not when a function it
inlines from another module does.  The neighbour loop of ``kernels/pairs.py``, for
example, is inlined into kernels of five other modules: after an edit of it those
modules' cached kernels would still hold the old code, with other results.

:func:`check` stamps the cache with a hash of every source file of the package and
deletes the package's cached kernels when the stamp does not match, so they are all
compiled again (about a minute, once).  It runs when :mod:`mpsflow` is imported and
does nothing where the package folder cannot be written (an installed package whose
files do not change), or where ``NUMBA_CACHE_DIR`` moves the cache elsewhere.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

STAMP = "mpsflow-kernels.stamp"


def source_hash(package: Path) -> str:
    """Hash of the names and contents of every ``.py`` file under ``package``."""
    h = hashlib.sha256()
    for path in sorted(package.rglob("*.py")):
        h.update(str(path.relative_to(package)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def check(package: Path | None = None) -> bool:
    """Delete the cached kernels under ``package`` if its sources changed since the
    stamp was written; return True if it deleted (or stamped a fresh cache)."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return False
    package = Path(__file__).resolve().parent if package is None else Path(package)
    stamp = package / "__pycache__" / STAMP
    try:
        digest = source_hash(package)
        if stamp.is_file() and stamp.read_text() == digest:
            return False
        for cached in (*package.rglob("*.nbi"), *package.rglob("*.nbc")):
            cached.unlink()
        stamp.parent.mkdir(exist_ok=True)
        stamp.write_text(digest)
    except OSError:  # read-only install, or another process at it: leave it alone
        return False
    return True
