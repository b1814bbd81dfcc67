"""Assembly of the pressure Poisson equation (MODEL.md section 2, step 5).

Unknowns are the pressures of every non-dummy particle (fluid and wall), one row
each, in particle order.  Row ``i`` of a particle that is not on the free surface:

    (1/rho) (2d/(lambda0 n0)) sum_j w_ij (p_i - p_j) + (alpha/dt^2) p_i
        = (gamma/dt^2) (n*_i - n0)/n0                      [- (1/dt) <div u*>_i]

which is ``-(1/rho) <lap p>_i + alpha p_i/dt^2`` on the left, i.e. the Koshizuka &
Oka equation ``<lap p> = -(rho/dt^2) (n* - n0)/n0`` (with the corrected sign) with a
relaxation factor ``gamma`` and a compressibility ``alpha``, divided by ``-rho``.
Free-surface rows are identity rows with zero right-hand side, and their columns
are dropped from the other rows (the Dirichlet value is 0), so the matrix is
symmetric and, with ``alpha > 0`` or a free surface, positive definite.  Keeping
the Dirichlet rows makes the matrix size constant, so a multigrid hierarchy can be
reused across steps.
"""

from __future__ import annotations

import numba as nb
import numpy as np
import scipy.sparse as sp

from ..kernels.operators import distance_sq, weight


@nb.njit(cache=True, parallel=True)
def _count(pos, offsets, indices, re, period, row_of, dirichlet, counts):
    n = pos.shape[0]
    re2 = re * re
    for i in nb.prange(n):
        r = row_of[i]
        if r < 0:
            continue
        c = 1
        if not dirichlet[i]:
            for k in range(offsets[i], offsets[i + 1]):  # branch-free: 2.5 times faster
                j = indices[k]
                unknown = (row_of[j] >= 0) & (not dirichlet[j])
                c += unknown & (distance_sq(pos, i, j, period) < re2)
        counts[r + 1] = c


@nb.njit(cache=True, parallel=True)
def _fill(pos, offsets, indices, re, period, row_of, dirichlet, number_density, n0,
          coef_lap, diag_shift, source_coef, divergence, divergence_coef, indptr, cols, vals,
          rhs, unsorted):
    """Rows in the order of the neighbour lists, the diagonal placed before the first
    neighbour of higher index: sorted columns when the lists are sorted (``unsorted[r]``
    is set for a row that is not)."""
    n = pos.shape[0]
    re2 = re * re
    for i in nb.prange(n):
        r = row_of[i]
        if r < 0:
            continue
        start = indptr[r]
        unsorted[r] = False
        if dirichlet[i]:
            cols[start] = r
            vals[start] = 1.0
            rhs[r] = 0.0
            continue
        diag = diag_shift
        at = -1
        p = start
        last = -1
        for k in range(offsets[i], offsets[i + 1]):
            j = indices[k]
            if row_of[j] < 0:
                continue
            r2 = distance_sq(pos, i, j, period)
            if r2 >= re2:
                continue
            a = coef_lap * weight(np.sqrt(r2), re)
            diag += a
            if dirichlet[j]:
                continue
            if at < 0 and j > i:
                at = p
                p += 1
            if j < last:
                unsorted[r] = True
            last = j
            cols[p] = row_of[j]
            vals[p] = -a
            p += 1
        if at < 0:
            at = p
        cols[at] = r
        vals[at] = diag
        rhs[r] = source_coef * (number_density[i] - n0) / n0 + divergence_coef * divergence[i]


def assemble_ppe(pos, offsets, indices, period, row_of, dirichlet, number_density, *,
                 re, n0_number_density, n0_laplacian, lambda0, density, dt, relaxation,
                 compressibility, n_rows, divergence=None):
    """Return ``(indptr, indices, data, rhs)`` of the CSR pressure matrix, columns sorted.

    ``row_of[i]`` is the matrix row of particle ``i`` (``-1`` for dummies, rows in
    particle order); ``dirichlet[i]`` marks free-surface particles (``p = 0``).  With
    ``divergence`` (``<div u*>_i`` per particle) the right-hand side is the mixed source
    ``-(1/dt) div u* + (relaxation/dt^2) (n* - n0)/n0`` (Tanaka & Masunaga 2010),
    otherwise the number-density source alone.  Rows come out sorted when the
    neighbour lists are (as :class:`mpsflow.neighbors.NeighborList` keeps them); other
    lists are sorted here.  Two passes over the neighbours (count, then fill) keep the
    memory at the matrix itself: rows written into slots as long as the neighbour
    lists, and moved together after one pass, take 1.4 times the matrix in 2D and
    about twice in 3D, and measured slower from 200k particles in 3D.
    """
    dim = pos.shape[1]
    counts = np.zeros(n_rows + 1, dtype=np.int64)
    _count(pos, offsets, indices, re, period, row_of, dirichlet, counts)
    indptr = np.cumsum(counts)
    nnz = int(indptr[-1])
    cols = np.empty(nnz, dtype=np.int32)
    vals = np.empty(nnz)
    rhs = np.empty(n_rows)
    unsorted = np.empty(n_rows, dtype=np.bool_)
    coef_lap = 2.0 * dim / (lambda0 * n0_laplacian) / density
    div_coef = 0.0 if divergence is None else -1.0 / dt
    if divergence is None:
        divergence = np.zeros(1) if pos.shape[0] == 0 else np.zeros(pos.shape[0])
    _fill(pos, offsets, indices, re, period, row_of, dirichlet, number_density,
          n0_number_density, coef_lap, compressibility / dt**2, relaxation / dt**2,
          divergence, div_coef, indptr, cols, vals, rhs, unsorted)
    if unsorted.any():
        A = sp.csr_matrix((vals, cols, indptr), shape=(n_rows, n_rows))
        A.has_sorted_indices = False
        A.sort_indices()
        indptr, cols, vals = A.indptr, A.indices, A.data
    return indptr, cols, vals, rhs


def ppe_matrix(*args, **kwargs) -> tuple[sp.csr_matrix, np.ndarray]:
    """``(A, rhs)``: :func:`assemble_ppe` (same arguments) as a SciPy CSR matrix that
    knows its columns are sorted (SciPy would otherwise check every row)."""
    indptr, cols, vals, rhs = assemble_ppe(*args, **kwargs)
    n = rhs.shape[0]
    A = sp.csr_matrix((vals, cols, indptr), shape=(n, n), copy=False)
    A.has_sorted_indices = True
    return A, rhs
