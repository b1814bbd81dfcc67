"""Loops that measure the machine (:func:`mpsflow.perf.bench.machine_probe`)."""

from __future__ import annotations

import numba as nb
import numpy as np

CHUNKS = 64


@nb.njit(parallel=True, cache=True)
def read(a):
    """Sum of ``a`` in ``CHUNKS`` parts: one pass over memory, shared by the threads."""
    n = a.shape[0]
    part = np.zeros(CHUNKS)
    for c in nb.prange(CHUNKS):
        s = 0.0
        for i in range(c * n // CHUNKS, (c + 1) * n // CHUNKS):
            s += a[i]
        part[c] = s
    return part.sum()


@nb.njit(parallel=True, cache=True)
def compute(n):
    """Square roots in ``CHUNKS`` independent chains of ``n``: arithmetic, no memory
    traffic."""
    part = np.zeros(CHUNKS)
    for c in nb.prange(CHUNKS):
        s = 0.0
        for i in range(n):
            s += np.sqrt(i + c + 1.0)
        part[c] = s
    return part.sum()
