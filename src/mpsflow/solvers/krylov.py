"""Compiled sparse kernels and preconditioned conjugate gradients (numba).

Matrices are CSR triples ``(indptr, indices, data)`` with sorted column indices.
Reductions (dot products) sum fixed chunks of ``CHUNK`` entries in parallel and then
the chunk sums in order, so every result is the same for any number of threads.

The preconditioner is chosen by ``kind``: ``NONE``, ``JACOBI`` (``z = r / diag A``)
or ``VCYCLE`` (one symmetric multigrid V-cycle, see :mod:`mpsflow.solvers.multigrid`,
on the levels ``mats, dinvs, cinv, scratch, marks``).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ..kernels import U
from .multigrid import BLOCK, vcycle

CHUNK = 4096
NONE, JACOBI, VCYCLE = 0, 1, 2


@nb.njit(cache=True, parallel=True)
def dot(a, b):
    n = a.shape[0]
    nchunk = (n + CHUNK - 1) // CHUNK
    part = np.zeros(nchunk)
    for c in nb.prange(nchunk):
        s = 0.0
        for i in range(U(c * CHUNK), U(min(n, (c + 1) * CHUNK))):
            s += a[i] * b[i]
        part[c] = s
    total = 0.0
    for c in range(nchunk):
        total += part[c]
    return total


@nb.njit(cache=True, parallel=True)
def spmv(indptr, indices, data, x, y):
    """``y = A x``."""
    for i in nb.prange(indptr.shape[0] - 1):
        s = 0.0
        for k in range(U(indptr[i]), U(indptr[i + 1])):
            s += data[k] * x[indices[k]]
        y[i] = s


@nb.njit(cache=True, parallel=True)
def residual(indptr, indices, data, x, b, r):
    """``r = b - A x``."""
    for i in nb.prange(indptr.shape[0] - 1):
        s = b[i]
        for k in range(U(indptr[i]), U(indptr[i + 1])):
            s -= data[k] * x[indices[k]]
        r[i] = s


@nb.njit(cache=True, parallel=True)
def _update_xr(x, r, p, q, alpha):
    """``x += alpha p``, ``r -= alpha q``; returns ``|r|^2`` (chunked, deterministic)."""
    n = x.shape[0]
    nchunk = (n + CHUNK - 1) // CHUNK
    part = np.zeros(nchunk)
    for c in nb.prange(nchunk):
        s = 0.0
        for i in range(U(c * CHUNK), U(min(n, (c + 1) * CHUNK))):
            x[i] += alpha * p[i]
            ri = r[i] - alpha * q[i]
            r[i] = ri
            s += ri * ri
        part[c] = s
    total = 0.0
    for c in range(nchunk):
        total += part[c]
    return total


@nb.njit(cache=True, parallel=True)
def _update_p(p, z, beta):
    for i in nb.prange(p.shape[0]):
        p[i] = z[i] + beta * p[i]


@nb.njit(cache=True, parallel=True)
def _scale(d, r, z):
    for i in nb.prange(r.shape[0]):
        z[i] = d[i] * r[i]


@nb.njit(cache=True)
def _precondition(kind, inv_diag, r, z, mats, dinvs, cinv, scratch, marks):
    if kind == JACOBI:
        _scale(inv_diag, r, z)
    elif kind == VCYCLE:
        vcycle(mats, dinvs, cinv, r, z, scratch, marks, BLOCK)
    else:
        z[:] = r


@nb.njit(cache=True)
def pcg(indptr, indices, data, b, x, rtol, max_iterations, kind, inv_diag, mats, dinvs,
        cinv, scratch, marks, r, z, p, q):
    """Preconditioned CG on ``A x = b`` from the initial ``x`` (overwritten).

    Stops when the recursive residual ``|r| <= rtol |b|`` or after ``max_iterations``.
    ``r, z, p, q`` are work vectors of the matrix size.  Returns ``(iterations,
    relative true residual, converged)``.
    """
    bnorm = np.sqrt(dot(b, b))
    if bnorm == 0.0:
        x[:] = 0.0
        return 0, 0.0, True
    target = rtol * bnorm
    residual(indptr, indices, data, x, b, r)
    rr = dot(r, r)
    it = 0
    if np.sqrt(rr) > target:
        _precondition(kind, inv_diag, r, z, mats, dinvs, cinv, scratch, marks)
        p[:] = z
        rz = dot(r, z)
        if not rz > 0.0:
            it = max_iterations  # the preconditioner is not positive definite (or NaN)
        while it < max_iterations:
            it += 1
            spmv(indptr, indices, data, p, q)
            pq = dot(p, q)
            if pq <= 0.0:
                break  # breakdown: A or the preconditioner is not positive definite
            rr = _update_xr(x, r, p, q, rz / pq)
            if np.sqrt(rr) <= target:
                break
            _precondition(kind, inv_diag, r, z, mats, dinvs, cinv, scratch, marks)
            rz_new = dot(r, z)
            if not rz_new > 0.0:
                break  # the preconditioner is not positive definite (or NaN)
            _update_p(p, z, rz_new / rz)
            rz = rz_new
    residual(indptr, indices, data, x, b, q)
    true = np.sqrt(dot(q, q)) / bnorm
    return it, true, np.sqrt(rr) <= target
