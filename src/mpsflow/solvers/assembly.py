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

from ..kernels import U
from ..kernels.pairs import each_candidate, each_pair, inside


@nb.njit(cache=True, inline="always")
def _count_term(acc, data, pos, period, i, j, r2, w):
    """Counts an unknown neighbour inside the radius, without a branch (which the
    count's loop over every candidate needs: docs/performance.md)."""
    unknown = (data[0][j] >= 0) & (not data[1][j])
    return acc + (unknown & inside(r2, data[2]))


@nb.njit(cache=True, parallel=True)
def _count(pos, offsets, indices, re, period, row_of, dirichlet, counts):
    """``counts[r + 1]``: the length of row ``r`` (its diagonal and the unknown neighbours
    inside ``re``)."""
    data = (row_of, dirichlet, re * re)
    for i in nb.prange(pos.shape[0]):
        r = row_of[i]
        if r < 0:
            continue
        c = 1
        if not dirichlet[i]:
            c = each_candidate(_count_term, c, data, pos, offsets, indices, i, period, None)
        counts[r + 1] = c


@nb.njit(cache=True, inline="always")
def _row_term(acc, data, pos, period, i, j, r2, w):
    """Adds neighbour ``j`` to the row of particle ``i``: its coefficient to the
    diagonal and, if ``j`` is an unknown, ``-coef w`` at column ``row_of[j]``, with the
    diagonal's slot kept before the first neighbour of higher index.  ``acc`` is
    ``(diagonal, its slot or -1, next slot, last neighbour, row, end of the row's
    room)``, the last two carried along unchanged (in registers, where ``stops[row]``
    would be loaded at every pair); slots at or past the end are not written.  ``data =
    (row_of, dirichlet, coef_lap, cols, vals, unsorted)``."""
    diagonal, slot, nxt, prev, row, end = acc
    coefficient = data[2] * w
    diagonal += coefficient
    if data[1][j]:
        return diagonal, slot, nxt, prev, row, end
    if slot < 0 and j > i:
        slot = nxt
        nxt += 1
    if j < prev:
        data[5][row] = True
    if nxt < end:
        data[3][U(nxt)] = data[0][j]
        data[4][U(nxt)] = -coefficient
    return diagonal, slot, nxt + 1, np.int64(j), row, end


@nb.njit(cache=True, parallel=True)
def _fill(pos, offsets, indices, re, period, row_of, dirichlet, number_density, n0,
          coef_lap, diag_shift, source_coef, divergence, divergence_coef, visit, starts,
          stops, cols, vals, rhs, unsorted, lengths, table):
    """Rows in the order of the neighbour lists, the diagonal placed before the first
    neighbour of higher index: sorted columns when the lists are sorted (``unsorted[r]``
    is set for a row that is not).  Only the particles ``visit`` (all with a row, or
    some) are done.  Row ``r`` goes to ``starts[r]:stops[r]`` and its length to
    ``lengths[r]``, -1 if it did not fit (the rest of that row is not written).  With a
    pair ``table`` of the lists at ``re`` (:func:`mpsflow.kernels.pairs.tabulate`) the
    pairs come from it, with the same bits."""
    data = (row_of, dirichlet, coef_lap, cols, vals, unsorted)
    for v in nb.prange(visit.shape[0]):
        i = visit[v]
        r = row_of[i]
        if r < 0:
            continue
        start = starts[r]
        stop = stops[r]
        unsorted[r] = False
        if dirichlet[i]:
            if stop > start:
                cols[start] = r
                vals[start] = 1.0
            lengths[r] = 1 if stop > start else -1
            rhs[r] = 0.0
            continue
        diag, at, p, _, _, _ = each_pair(
            _row_term, (diag_shift, np.int64(-1), start, np.int64(-1), r, stop), data, pos,
            offsets, indices, i, period, re, row_of, table)
        if at < 0:
            at = p
            p += 1
        if p > stop:
            lengths[r] = -1
        else:
            cols[U(at)] = r
            vals[U(at)] = diag
            lengths[r] = p - start
        rhs[r] = source_coef * (number_density[i] - n0) / n0 + divergence_coef * divergence[i]


@nb.njit(cache=True)
def _room(hint, offsets, row_particle, room):
    """Room for the rows of this step's matrix from ``hint``, the row lengths of the
    last one: a margin of 2 plus 1/16 for rows that had neighbours; a row of length one
    (a free-surface identity row, or a row with no unknown neighbour) may fill up from
    one step to the next, so it gets its particle's whole neighbour list.  Returns the
    total."""
    total = 0
    for r in range(hint.shape[0]):
        h = hint[r]
        if h > 1:
            room[r] = h + 2 + h // 16
        else:
            i = row_particle[r]
            room[r] = offsets[i + 1] - offsets[i] + 1
        total += room[r]
    return total


@nb.njit(cache=True)
def _compact(sources, lengths, spilled, spill_cols, spill_vals, indptr, cols, vals):
    """Move every row ``r`` from ``sources[r]`` (in ``cols, vals``, or in the spill
    arrays where ``spilled[r]``) down to ``indptr[r]``.  Safe in one pass in row order
    when ``indptr[r + 1]`` is never above where row ``r + 1`` was written."""
    for r in range(lengths.shape[0]):
        d = U(indptr[r])
        s = U(sources[r])
        n = U(lengths[r])  # every length is set (>= 1) when this runs
        if spilled[r]:
            for t in range(n):
                cols[d + t] = spill_cols[s + t]
                vals[d + t] = spill_vals[s + t]
        elif d != s:
            for t in range(n):
                cols[d + t] = cols[s + t]
                vals[d + t] = vals[s + t]


def assemble_ppe(pos, offsets, indices, period, row_of, dirichlet, number_density, *,
                 re, n0_number_density, n0_laplacian, lambda0, density, dt, relaxation,
                 compressibility, n_rows, divergence=None, hint=None, rows=None, table=None):
    """Return ``(indptr, indices, data, rhs)`` of the CSR pressure matrix, columns sorted.

    ``row_of[i]`` is the matrix row of particle ``i`` (``-1`` for dummies, rows in
    particle order); ``dirichlet[i]`` marks free-surface particles (``p = 0``).  With
    ``divergence`` (``<div u*>_i`` per particle) the right-hand side is the mixed source
    ``-(1/dt) div u* + (relaxation/dt^2) (n* - n0)/n0`` (Tanaka & Masunaga 2010),
    otherwise the number-density source alone.  ``rows`` (optional) lists the particles
    with a row, in order.  Rows come out sorted when the neighbour lists are (as
    :class:`mpsflow.neighbors.NeighborList` keeps them); other lists are sorted here.

    Without ``hint`` a counting pass over the neighbours sizes the rows, and the fill
    writes them in place.  With ``hint`` (the row lengths of the last step's matrix, any
    integer type; see :func:`_room`) the rows are filled straight into that much room,
    moved together in one pass, and the arrays shrunk in place: the count costs more
    than the move, and the room is about 13 % above the matrix (slots as long as the
    neighbour lists would take 1.4 times the matrix in 2D and about twice in 3D).  The
    few rows that outgrow their room are filled again into spare room as long as their
    neighbour lists; only where moving a row down would overwrite one not yet moved does
    the step count after all.  Either way the matrix is the same, bit for bit, and so it
    is with ``table``, a pair table of the lists at ``re``
    (:func:`mpsflow.kernels.pairs.tabulate`), which saves the fill the pairs' distances.
    """
    dim = pos.shape[1]
    rhs = np.empty(n_rows)
    unsorted = np.empty(n_rows, dtype=np.bool_)
    lengths = np.empty(n_rows, dtype=np.int32)
    coef_lap = laplacian_coefficient(dim, lambda0, n0_laplacian, density)
    div_coef = 0.0 if divergence is None else -1.0 / dt
    if divergence is None:
        divergence = np.zeros(1) if pos.shape[0] == 0 else np.zeros(pos.shape[0])
    args = (pos, offsets, indices, re, period, row_of, dirichlet, number_density,
            n0_number_density, coef_lap, compressibility / dt**2, relaxation / dt**2,
            divergence, div_coef)
    if rows is None:
        rows = np.flatnonzero(row_of >= 0)
    indptr = None
    if hint is not None and hint.shape[0] == n_rows and n_rows > 0:
        indptr, cols, vals = _fill_into_room(args, rows, hint, offsets, n_rows, rhs, unsorted,
                                             lengths, table)
    if indptr is None:
        counts = np.zeros(n_rows + 1, dtype=np.int64)
        _count(pos, offsets, indices, re, period, row_of, dirichlet, counts)
        indptr = np.cumsum(counts)
        nnz = int(indptr[-1])
        cols = np.empty(nnz, dtype=np.int32)
        vals = np.empty(nnz)
        _fill(*args, rows, indptr[:-1], indptr[1:], cols, vals, rhs, unsorted, lengths, table)
    if unsorted.any():
        A = sp.csr_matrix((vals, cols, indptr), shape=(n_rows, n_rows))
        A.has_sorted_indices = False
        A.sort_indices()
        indptr, cols, vals = A.indptr, A.indices, A.data
    return indptr, cols, vals, rhs


def _fill_into_room(args, rows, hint, offsets, n_rows, rhs, unsorted, lengths, table):
    """The hinted fill of :func:`assemble_ppe`: ``(indptr, cols, vals)``, or three
    ``None`` where the rows cannot be moved together in place (then count)."""
    room = np.empty(n_rows + 1, dtype=np.int64)
    room[0] = 0
    total = _room(hint, offsets, rows, room[1:])
    np.cumsum(room, out=room)
    cols = np.empty(total, dtype=np.int32)
    vals = np.empty(total)
    _fill(*args, rows, room[:-1], room[1:], cols, vals, rhs, unsorted, lengths, table)
    sources = room[:-1]
    spilled = lengths < 0
    spill_cols, spill_vals = np.empty(0, dtype=np.int32), np.empty(0)
    if spilled.any():  # rows that grew past their room: their whole neighbour list
        again = np.flatnonzero(spilled)
        sources = sources.copy()
        ends = np.empty(n_rows, dtype=np.int64)
        need = offsets[rows[again] + 1] - offsets[rows[again]] + 1
        ends[again] = np.cumsum(need)
        sources[again] = ends[again] - need
        spill_cols = np.empty(int(ends[again[-1]]), dtype=np.int32)
        spill_vals = np.empty(spill_cols.shape[0])
        _fill(*args, rows[again], sources, ends, spill_cols, spill_vals, rhs, unsorted,
              lengths, table)
    indptr = np.zeros(n_rows + 1, dtype=np.int64)
    np.cumsum(lengths, out=indptr[1:])
    if np.any(indptr[1:] > room[1:]):  # a row would overwrite one not yet moved
        return None, None, None
    _compact(sources, lengths, spilled, spill_cols, spill_vals, indptr, cols, vals)
    nnz = int(indptr[-1])
    cols.resize(nnz, refcheck=False)  # shrinks in place (realloc), no copy
    vals.resize(nnz, refcheck=False)
    return indptr, cols, vals


@nb.njit(cache=True, inline="always")
def _known_term(acc, data, pos, period, i, j, r2, w):
    """``s += w p_j`` for a Dirichlet neighbour ``j``; ``data = (dirichlet, values)``."""
    return acc + (w * data[1][j] if data[0][j] else 0.0)


@nb.njit(cache=True, parallel=True)
def add_dirichlet_values(pos, offsets, indices, re, period, row_of, dirichlet, values,
                         coef_lap, rhs, table=None):
    """``rhs[r] += coef_lap sum_j w_ij p_j`` over the Dirichlet neighbours ``j`` of the
    particle of each unknown row: the known values ``values`` (Pa) that
    :func:`assemble_ppe` takes as 0 when it drops their columns (``table`` as in
    :func:`assemble_ppe`)."""
    data = (dirichlet, values)
    for i in nb.prange(pos.shape[0]):
        r = row_of[i]
        if r < 0 or dirichlet[i]:
            continue
        rhs[r] += coef_lap * each_pair(_known_term, 0.0, data, pos, offsets, indices, i,
                                       period, re, None, table)


def laplacian_coefficient(dim: int, lambda0: float, n0_laplacian: float,
                          density: float) -> float:
    """``(1/rho) 2d/(lambda0 n0)``, the weight of a pair in a row of the matrix."""
    return 2.0 * dim / (lambda0 * n0_laplacian) / density


def ppe_matrix(*args, **kwargs) -> tuple[sp.csr_matrix, np.ndarray]:
    """``(A, rhs)``: :func:`assemble_ppe` (same arguments) as a SciPy CSR matrix that
    knows its columns are sorted (SciPy would otherwise check every row)."""
    indptr, cols, vals, rhs = assemble_ppe(*args, **kwargs)
    n = rhs.shape[0]
    A = sp.csr_matrix((vals, cols, indptr), shape=(n, n), copy=False)
    A.has_sorted_indices = True
    return A, rhs
