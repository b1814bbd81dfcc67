"""A compiled multigrid V-cycle on transfer operators set up by PyAMG.

PyAMG's smoothed aggregation chooses the aggregates and builds the prolongators
``P_l`` and restrictions ``R_l = P_l^T`` (Python set-up, the expensive part).  They
are kept for many steps while the particles move a little.  The level matrices are
not: every step the Galerkin products ``A_{l+1} = R_l A_l P_l`` are formed again from
the current matrix (compiled, a few sparse products).  This matters because the
free-surface (Dirichlet) rows change from step to step, and coarse matrices from an
older step then misjudge the energy of the coarse functions next to the surface:
measured on a 20k-particle dam break, a fully stale hierarchy needs 56 CG
iterations one step after its set-up and 150 twenty steps later, the refreshed one 9
to 14.

The smoother is a hybrid Gauss-Seidel: a true Gauss-Seidel sweep within blocks of
``BLOCK`` consecutive rows and Jacobi between blocks, which run in parallel.
Pre-smoothing sweeps forwards, post-smoothing backwards, so the cycle is a symmetric
positive-definite preconditioner.  The block size is fixed, so the result does not
depend on the number of threads.  The coarsest level is solved with a dense inverse.
"""

from __future__ import annotations

import types
from typing import NamedTuple

import numba as nb
import numpy as np
import scipy.linalg
import scipy.sparse as sp
from numba.typed import List

from ..kernels import U

BLOCK = 1024


# ---------------------------------------------------------------- sparse products


@nb.njit(cache=True, parallel=True)
def _spgemm_count(xs, xe, xi, ys, ye, yi, ncols, rows, counts, tasks):
    """``counts[t]``: the length of row ``i = rows[t]`` of ``X @ Y``; an empty ``rows``
    means every row, ``i = t`` (row ``i`` of a matrix is ``indices[s[i]:e[i]]``, see
    :class:`RowSlots`).  Task ``c`` does ``tasks[c] <= t < tasks[c + 1]``."""
    every = rows.shape[0] == 0
    for c in nb.prange(tasks.shape[0] - 1):
        mark = np.full(ncols, -1, np.int64)
        for t in range(tasks[c], tasks[c + 1]):
            i = t if every else rows[t]
            cnt = 0
            for k in range(U(xs[i]), U(xe[i])):
                r = xi[k]
                for q in range(U(ys[r]), U(ye[r])):
                    j = yi[q]
                    if mark[j] != i:
                        mark[j] = i
                        cnt += 1
            counts[t] = cnt


@nb.njit(cache=True, parallel=True)
def _spgemm_fill(xs, xe, xi, xv, ys, ye, yi, yv, ncols, rows, cs, ce, ci, cv, lengths,
                 sort, tasks):
    """Row ``i = rows[t]`` of ``X @ Y`` (``i = t`` where ``rows`` is empty) into the
    slot ``cs[i]:ce[i]``; ``lengths[i]`` receives its length, or -1 if it did not fit.
    Task ``c`` does ``tasks[c] <= t < tasks[c + 1]``.  The slots must ascend with ``t``
    (a marker before ``cs[i]`` is then one of an earlier row)."""
    every = rows.shape[0] == 0
    for c in nb.prange(tasks.shape[0] - 1):
        mark = np.full(ncols, -1, np.int64)
        for t in range(tasks[c], tasks[c + 1]):
            i = t if every else rows[t]
            start = cs[i]
            stop = ce[i]
            p = start
            for k in range(U(xs[i]), U(xe[i])):
                r = xi[k]
                a = xv[k]
                for q in range(U(ys[r]), U(ye[r])):
                    j = yi[q]
                    at = mark[j]
                    if at < start:
                        if p == stop:
                            p = stop + 1
                            break
                        mark[j] = p
                        ci[U(p)] = j
                        cv[U(p)] = a * yv[q]
                        p += 1
                    else:
                        cv[U(at)] += a * yv[q]
                if p > stop:
                    break
            if p > stop:
                lengths[i] = -1
                continue
            lengths[i] = p - start
            if not sort:
                continue
            for s in range(start + 1, p):  # insertion sort of the short row
                j = ci[s]
                v = cv[s]
                u = s - 1
                while u >= start and ci[u] > j:
                    ci[u + 1] = ci[u]
                    cv[u + 1] = cv[u]
                    u -= 1
                ci[u + 1] = j
                cv[u + 1] = v


@nb.njit(cache=True, parallel=True)
def _compact(cs, ci, cv, lengths, out_p, out_i, out_v):
    """Copy the rows that fitted (``lengths >= 0``) from their slots to ``out``."""
    for i in nb.prange(lengths.shape[0]):
        if lengths[i] <= 0:
            continue
        d = U(out_p[i])
        s = U(cs[i])
        for t in range(U(lengths[i])):
            out_i[d + t] = ci[s + t]
            out_v[d + t] = cv[s + t]


def _tasks(m: int, indptr: np.ndarray | None = None) -> np.ndarray:
    """Bounds of the tasks over ``m`` rows: at most 64 tasks (each clears a marker as
    long as a row of the result), at least 64 rows each.  With ``indptr`` (of ``X``,
    CSR) the tasks hold about equal numbers of ``X``'s non-zeros rather than of rows: a
    row's work grows with them, and the threads take contiguous runs of tasks, so rows
    of unequal length in one part of the matrix (the single-particle aggregates at the
    end of ``R``) would leave a thread idle.  Either way every row is computed alike,
    so the result does not depend on the bounds."""
    chunk = max(64, -(-m // 64))
    count = max(1, -(-m // chunk))
    if indptr is None or m == 0:
        return np.minimum(np.arange(count + 1, dtype=np.int64) * chunk, m)
    total = int(indptr[m])
    bounds = np.searchsorted(indptr[:m + 1], (np.arange(count + 1) * total) // count)
    bounds[0], bounds[-1] = 0, m
    return bounds.astype(np.int64)


class RowSlots(NamedTuple):
    """A sparse matrix whose row ``i`` is ``indices[starts[i]:ends[i]]`` (with ``data``
    alongside): CSR where the rows may have gaps between them.  A product that is only
    read by the next product is left in this form, saving the copy into exact arrays
    (and the second allocation, at the memory peak of the step)."""

    starts: np.ndarray  # int64
    ends: np.ndarray  # int64
    indices: np.ndarray  # uint32
    data: np.ndarray  # float64
    shape: tuple[int, int]


def _rows(M) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(starts, ends, indices, data)`` of a CSR matrix or :class:`RowSlots`."""
    if isinstance(M, RowSlots):
        return M.starts, M.ends, M.indices, M.data
    p, i, v = triple(M)
    return p[:-1], p[1:], i, v


def spgemm(X, Y, hint: np.ndarray | None = None, sort: bool = True,
           slots: bool = False):
    """``(X @ Y, row lengths)``, rows computed in a fixed order, columns sorted if
    ``sort``.  ``X`` and ``Y`` are CSR matrices or :class:`RowSlots`.  ``hint`` (the
    row lengths of an earlier, similar product) saves most of the counting pass: each
    row gets that much room plus a small margin, and only the rows that do not fit are
    counted and computed again (into spare room at the end).  With ``slots`` and a
    hint, the product is returned as :class:`RowSlots` in that room, otherwise as an
    exact CSR matrix."""
    m, ncols = X.shape[0], Y.shape[1]
    xs, xe, xi, xv = _rows(X)
    ys, ye, yi, yv = _rows(Y)
    every = np.empty(0, np.int64)  # no row list: every row in turn
    work = _tasks(m, None if isinstance(X, RowSlots) else X.indptr)
    lengths = np.empty(m, np.int32)
    if hint is None or hint.shape[0] != m:
        counts = np.zeros(m, np.int64)
        _spgemm_count(xs, xe, xi, ys, ye, yi, ncols, every, counts, work)
        indptr = np.zeros(m + 1, np.int64)
        np.cumsum(counts, out=indptr[1:])
        ci = np.empty(indptr[-1], np.int32)
        cv = np.empty(indptr[-1])
        _spgemm_fill(xs, xe, xi, xv, ys, ye, yi, yv, ncols, every, indptr[:-1], indptr[1:],
                     ci.view(np.uint32), cv, lengths, sort, work)
        if slots:
            return RowSlots(indptr[:-1], indptr[1:], ci.view(np.uint32), cv, (m, ncols)), \
                lengths
        return sp.csr_matrix((cv, ci, indptr), shape=(m, ncols)), lengths
    room = np.zeros(m + 1, np.int64)
    np.cumsum(hint + 1 + hint // 16, out=room[1:])
    spare = int(room[-1]) // 16 + 64 if slots else 0
    ti = np.empty(room[-1] + spare, np.uint32)
    tv = np.empty(room[-1] + spare)
    starts, ends = room[:-1], room[1:]
    _spgemm_fill(xs, xe, xi, xv, ys, ye, yi, yv, ncols, every, starts, ends, ti, tv,
                 lengths, sort, work)
    misfits = np.flatnonzero(lengths < 0)
    if misfits.size:
        counts = np.zeros(misfits.size, np.int64)
        _spgemm_count(xs, xe, xi, ys, ye, yi, ncols, misfits, counts, _tasks(misfits.size))
    if slots:
        if not misfits.size:
            return RowSlots(starts, starts + lengths, ti, tv, (m, ncols)), lengths
        need = np.cumsum(counts)
        if need[-1] > spare:  # not enough spare room: exact arrays after all
            del ti, tv
            return spgemm(X, Y, None, sort, slots)
        ends = ends.copy()  # the misfits' starts move in place, in ``room``
        ends[misfits] = room[-1] + need
        starts[misfits] = ends[misfits] - counts
        _spgemm_fill(xs, xe, xi, xv, ys, ye, yi, yv, ncols, misfits, starts,
                     ends, ti, tv, lengths, sort, _tasks(misfits.size))
        np.add(starts, lengths, out=ends)
        return RowSlots(starts, ends, ti, tv, (m, ncols)), lengths
    fitted = lengths.copy()
    if misfits.size:
        lengths[misfits] = counts
    indptr = np.zeros(m + 1, np.int64)
    np.cumsum(lengths, out=indptr[1:])
    ci = np.empty(indptr[-1], np.int32)
    cv = np.empty(indptr[-1])
    _compact(starts, ti, tv, fitted, indptr, ci.view(np.uint32), cv)
    if misfits.size:
        _spgemm_fill(xs, xe, xi, xv, ys, ye, yi, yv, ncols, misfits,
                     indptr[:-1], indptr[1:], ci.view(np.uint32), cv, fitted, sort,
                     _tasks(misfits.size))
    return sp.csr_matrix((cv, ci, indptr), shape=(m, ncols)), lengths


# ---------------------------------------------------------------- cycle kernels


@nb.njit(cache=True, parallel=True)
def _spmv_add(indptr, indices, data, x, y, beta):
    """``y = beta y + A x``."""
    for i in nb.prange(indptr.shape[0] - 1):
        s = 0.0
        for k in range(U(indptr[i]), U(indptr[i + 1])):
            s += data[k] * x[indices[k]]
        y[i] = beta * y[i] + s


@nb.njit(cache=True, parallel=True)
def row_marks(indptr, indices, data, block, marks, dinv):
    """Where the sweeps start in each row, and the inverse diagonal, once per matrix:
    ``marks[0, i]`` is the first entry of row ``i`` in its own block of ``block`` rows,
    ``marks[1, i]`` the first entry at or after its diagonal; ``dinv[i] = 1 / a_ii``
    (zero where the diagonal is missing or zero).  Rows must have sorted columns."""
    n = indptr.shape[0] - 1
    for i in nb.prange(n):
        lo = (i // block) * block
        k = U(indptr[i])
        end = U(indptr[i + 1])
        while k < end and indices[k] < lo:
            k += U(1)
        marks[0, i] = k
        while k < end and indices[k] < i:
            k += U(1)
        marks[1, i] = k
        dinv[i] = 0.0
        if k < end and indices[k] == i and data[k] != 0.0:
            dinv[i] = 1.0 / data[k]


@nb.njit(cache=True, parallel=True)
def gs_forward_from_zero(indptr, indices, data, dinv, b, x, block, marks):
    """One forward hybrid Gauss-Seidel sweep on ``A x = b`` from ``x = 0``: only the
    strictly lower part of each block meets non-zero values, the entries
    ``marks[0, i]:marks[1, i]`` of row ``i`` (see :func:`row_marks`)."""
    n = indptr.shape[0] - 1
    for c in nb.prange((n + block - 1) // block):
        lo = c * block
        for i in range(U(lo), U(min(n, lo + block))):
            s = b[i]
            for k in range(U(marks[0, i]), U(marks[1, i])):
                s -= data[k] * x[indices[k]]
            x[i] = s * dinv[i]


@nb.njit(cache=True, parallel=True)
def residual_after_forward(indptr, indices, data, x, b, r, marks):
    """``r = b - A x`` right after :func:`gs_forward_from_zero`: there ``b_i`` equals the
    diagonal and same-block lower terms, so only the other blocks' lower part and the
    upper part of each row are left to read (about half the matrix)."""
    for i in nb.prange(indptr.shape[0] - 1):
        d = U(marks[1, i])
        end = U(indptr[i + 1])
        if d < end and indices[d] == i:
            s = 0.0
            for k in range(U(indptr[i]), U(marks[0, i])):
                s -= data[k] * x[indices[k]]
            start = d + U(1)
        else:  # no stored diagonal (x_i = 0): the whole row
            s = b[i]
            start = U(indptr[i])
        for k in range(start, end):
            s -= data[k] * x[indices[k]]
        r[i] = s


@nb.njit(cache=True, parallel=True)
def gs_backward(indptr, indices, data, dinv, b, x, delta, block, marks):
    """One backward hybrid Gauss-Seidel sweep, as a correction: within each block, from
    its last row to its first, ``delta_i = (b_i - sum_j a_ij x_j - sum_{i < j in the
    block} a_ij delta_j) / a_ii`` with the ``x`` of before the sweep, then ``x += delta``
    (the same as sweeping ``x`` in place, and every row is read once).  ``marks`` (see
    :func:`row_marks`) say where each row's diagonal is."""
    n = indptr.shape[0] - 1
    for c in nb.prange((n + block - 1) // block):
        lo = c * block
        hi = min(n, lo + block)
        for back in range(hi - lo):
            i = U(hi - 1 - back)
            s = b[i]
            end = U(indptr[i + U(1)])
            diag = U(marks[1, i])
            for k in range(U(indptr[i]), diag):
                s -= data[k] * x[indices[k]]
            k = diag
            if k < end and indices[k] == i:
                s -= data[k] * x[i]
                k += U(1)
            while k < end and indices[k] < hi:
                j = indices[k]
                s -= data[k] * (x[j] + delta[j])
                k += U(1)
            for t in range(k, end):
                s -= data[t] * x[indices[t]]
            # no stored diagonal: x_i = 0, as the in-place sweep would leave it
            delta[i] = s * dinv[i] if dinv[i] != 0.0 else -x[i]
    for i in nb.prange(n):
        x[i] += delta[i]


# Serial twins of the cycle kernels for the small coarse levels: there a parallel
# region costs more than the work (and, on a loaded machine, a thread that is not
# scheduled holds up every region), and the results are the same.
PARALLEL_ROWS = 8192


def _serial_twin(kernel):
    """``kernel`` compiled without ``parallel``, cached under a name of its own.

    numba files a cached kernel under its function's name and finds it again by its
    signature and code, not by its flags: a twin compiled from the same function would
    share the entry, and both would load whichever of the two was compiled and saved
    first after the cache was cleared (the parallel ``row_marks``, called from Python,
    ran serially that way)."""
    f = kernel.py_func
    twin = types.FunctionType(f.__code__, f.__globals__, f.__name__ + "_serial",
                              f.__defaults__, f.__closure__)
    twin.__qualname__ = f.__qualname__ + "_serial"
    twin.__doc__ = f.__doc__
    return nb.njit(cache=True)(twin)


_spmv_add_serial = _serial_twin(_spmv_add)
_gs_forward_serial = _serial_twin(gs_forward_from_zero)
_row_marks_serial = _serial_twin(row_marks)
_residual_serial = _serial_twin(residual_after_forward)
_gs_backward_serial = _serial_twin(gs_backward)


@nb.njit(cache=True)
def cholesky(a):
    """Lower Cholesky factor of the dense SPD matrix ``a``; ``ok`` False if not SPD."""
    n = a.shape[0]
    low = np.zeros_like(a)
    for j in range(n):
        d = a[j, j]
        for k in range(j):
            d -= low[j, k] * low[j, k]
        if not d > 1e-14 * abs(a[j, j]) or d <= 0.0:
            return low, False
        low[j, j] = np.sqrt(d)
        for i in range(j + 1, n):
            s = a[i, j]
            for k in range(j):
                s -= low[i, k] * low[j, k]
            low[i, j] = s / low[j, j]
    return low, True


@nb.njit(cache=True)
def _dense_solve(coarse, b, x):
    """``x = coarse^-1 b``: ``coarse`` is a lower Cholesky factor (upper triangle zero)
    or, when its ``[0, -1]`` entry is not zero, a dense (pseudo-)inverse."""
    n = b.shape[0]
    if n > 1 and coarse[0, n - 1] != 0.0:
        for i in range(n):
            s = 0.0
            for j in range(n):
                s += coarse[i, j] * b[j]
            x[i] = s
        return
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= coarse[i, k] * x[k]
        x[i] = s / coarse[i, i]
    for i in range(n - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, n):
            s -= coarse[k, i] * x[k]
        x[i] = s / coarse[i, i]


@nb.njit(cache=True)
def vcycle(mats, dinvs, cinv, b, x, scratch, marks, block):
    """``x = M^-1 b``: one V-cycle from zero.

    ``mats[l]`` is ``(indptr, indices, data)`` of level ``l``'s matrix and, on every level
    but the coarsest, of ``P_l`` and ``R_l`` (9 arrays); ``scratch[l]`` holds four vectors
    of that level (``x, b, r, delta``), ``marks[l]`` the level's :func:`row_marks` (for
    ``block``); level 0 uses ``b`` and ``x`` as given.
    """
    nlev = len(mats)
    for lv in range(nlev - 1):
        ap, ai, ad, _, _, _, rp, ri, rd = mats[lv]
        w = scratch[lv]
        bl = b if lv == 0 else w[1]
        xl = x if lv == 0 else w[0]
        if ap.shape[0] > PARALLEL_ROWS:
            gs_forward_from_zero(ap, ai, ad, dinvs[lv], bl, xl, block, marks[lv])
            residual_after_forward(ap, ai, ad, xl, bl, w[2], marks[lv])
            _spmv_add(rp, ri, rd, w[2], scratch[lv + 1][1], 0.0)
        else:
            _gs_forward_serial(ap, ai, ad, dinvs[lv], bl, xl, block, marks[lv])
            _residual_serial(ap, ai, ad, xl, bl, w[2], marks[lv])
            _spmv_add_serial(rp, ri, rd, w[2], scratch[lv + 1][1], 0.0)
    last = scratch[nlev - 1]
    if nlev == 1:
        _dense_solve(cinv, b, x)
    else:
        _dense_solve(cinv, last[1], last[0])
    for lv in range(nlev - 2, -1, -1):
        ap, ai, ad, pp, pi, pd, _, _, _ = mats[lv]
        w = scratch[lv]
        bl = b if lv == 0 else w[1]
        xl = x if lv == 0 else w[0]
        if ap.shape[0] > PARALLEL_ROWS:
            _spmv_add(pp, pi, pd, scratch[lv + 1][0], xl, 1.0)
            gs_backward(ap, ai, ad, dinvs[lv], bl, xl, w[3], block, marks[lv])
        else:
            _spmv_add_serial(pp, pi, pd, scratch[lv + 1][0], xl, 1.0)
            _gs_backward_serial(ap, ai, ad, dinvs[lv], bl, xl, w[3], block, marks[lv])


# ---------------------------------------------------------------- the hierarchy


def coarse_factor(A: sp.csr_matrix) -> np.ndarray:
    """Cholesky factor of the (small) coarsest matrix, its pseudo-inverse if singular
    (see :func:`_dense_solve`)."""
    dense = A.toarray()
    low, ok = cholesky(dense)
    if ok:
        return low
    inv = scipy.linalg.pinvh(dense)
    if inv.shape[0] > 1 and inv[0, -1] == 0.0:
        inv[0, -1] = np.finfo(float).tiny  # mark it as a full inverse
    return inv


def triple(M: sp.csr_matrix) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(indptr, indices, data)`` as int64, uint32 and float64 arrays.

    Unsigned column indices spare the compiled loops numba's test for negative
    indices (about 25 % of a sparse product)."""
    indices = np.ascontiguousarray(M.indices, np.int32).view(np.uint32)
    return (np.ascontiguousarray(M.indptr, np.int64), indices,
            np.ascontiguousarray(M.data, np.float64))


@nb.njit(cache=True, parallel=True)
def inverse_diagonal(indptr, indices, data, out):
    """``out_i = 1 / a_ii`` (zero where the diagonal is missing or zero)."""
    for i in nb.prange(indptr.shape[0] - 1):
        out[i] = 0.0
        for k in range(indptr[i], indptr[i + 1]):
            if indices[k] == i:
                if data[k] != 0.0:
                    out[i] = 1.0 / data[k]
                break


def _marks_and_inverse_diagonal(M: tuple[np.ndarray, np.ndarray, np.ndarray],
                                marks: np.ndarray) -> np.ndarray:
    """Fill ``marks`` for the sweeps of the matrix triple ``M`` and return its inverse
    diagonal (:func:`row_marks`, parallel on the large levels)."""
    n = M[0].shape[0] - 1
    out = np.empty(n)
    kernel = row_marks if n > PARALLEL_ROWS else _row_marks_serial
    kernel(*M, BLOCK, marks, out)
    return out


@nb.njit(cache=True)
def _jacobi_radius(indptr, indices, data, steps):
    """Estimate of the spectral radius of ``D^-1 A`` (SPD ``A``): the Rayleigh quotient
    of ``D^-1/2 A D^-1/2`` after ``steps`` power iterations from a fixed start.  The
    Gershgorin bound (the row sums) is used when it is smaller."""
    n = indptr.shape[0] - 1
    if n == 0:
        return 1.0
    s = np.zeros(n)
    bound = 0.0
    for i in range(n):
        d = 0.0
        row = 0.0
        for k in range(indptr[i], indptr[i + 1]):
            row += abs(data[k])
            if indices[k] == i:
                d = data[k]
        if d > 0.0:
            s[i] = 1.0 / np.sqrt(d)
            bound = max(bound, row / d)
    v = np.empty(n)
    for i in range(n):  # a fixed, rough start vector
        v[i] = 1.0 + ((i * 2654435761) % 1000) / 1000.0 * (1.0 if i % 2 else -1.0)
    w = np.empty(n)
    lam = 0.0
    for _ in range(steps):
        norm = np.sqrt(np.sum(v * v))
        if norm == 0.0:
            return bound
        v /= norm
        for i in range(n):
            acc = 0.0
            for k in range(indptr[i], indptr[i + 1]):
                acc += data[k] * s[indices[k]] * v[indices[k]]
            w[i] = s[i] * acc
        lam = np.sum(v * w)
        v, w = w, v
    return min(lam, bound) if lam > 0.0 else bound


@nb.njit(cache=True, parallel=True)
def _smooth_rows(a_ptr, a_idx, a_val, t_val, agg, weight, p_ptr, p_idx, at_val, out):
    """``P = T - weight D^-1 A T`` on the pattern ``(p_ptr, p_idx)`` of ``A T`` (whose
    values are ``at_val``); ``T`` has ``t_val[i]`` at column ``agg[i]`` (none if -1)."""
    n = p_ptr.shape[0] - 1
    for i in nb.prange(n):
        d = 0.0
        for k in range(a_ptr[i], a_ptr[i + 1]):
            if a_idx[k] == i:
                d = a_val[k]
        f = weight / d if d != 0.0 else 0.0
        for k in range(p_ptr[i], p_ptr[i + 1]):
            out[k] = -f * at_val[k]
            if p_idx[k] == agg[i]:
                out[k] += t_val[i]


def _prolongator(A: sp.csr_matrix, agg: np.ndarray, ncoarse: int) -> sp.csr_matrix:
    """Smoothed-aggregation prolongator of the constant vector: the tentative ``T``
    (``1/sqrt(aggregate size)`` on each row's aggregate) after one damped Jacobi step
    ``P = (I - (4/3)/rho D^-1 A) T``, ``rho`` the spectral radius of ``D^-1 A`` from a
    few power iterations (PyAMG's Arnoldi estimate is most of its set-up time)."""
    n = A.shape[0]
    inside = agg >= 0
    size = np.bincount(agg[inside], minlength=ncoarse).astype(float)
    t = np.zeros(n)
    t[inside] = 1.0 / np.sqrt(size[agg[inside]])
    T = sp.csr_matrix((t[inside], agg[inside], np.concatenate([[0], np.cumsum(inside)])),
                      shape=(n, ncoarse))
    ap, ai, av = triple(A)
    rho = _jacobi_radius(ap, ai, av, 30)
    AT, _ = spgemm(A, T)
    out = np.empty_like(AT.data)
    _smooth_rows(ap, ai, av, t, agg, (4.0 / 3.0) / rho, AT.indptr,
                 AT.indices.view(np.uint32), AT.data, out)
    P = sp.csr_matrix((out, AT.indices, AT.indptr), shape=(n, ncoarse))
    P.eliminate_zeros()
    return P


@nb.njit(cache=True)
def strong_pattern(indptr, indices, data, theta, sp_out, sj_out):
    """The pattern of PyAMG's symmetric strength of connection: the diagonal and every
    ``j`` with ``a_ij^2 >= theta^2 |a_ii| |a_jj|``, row by row in the matrix's order
    (``sp_out``, ``sj_out`` int32, ``sj_out`` as long as ``indices``); returns its
    length.  Standard aggregation reads only the pattern, so the values (and the
    copies of them PyAMG makes, several times the matrix) are not formed."""
    n = indptr.shape[0] - 1
    diag = np.zeros(n)
    for i in range(n):
        d = 0.0
        for k in range(indptr[i], indptr[i + 1]):
            if indices[k] == i:
                d += data[k]
        diag[i] = abs(d)
    t2 = theta * theta
    m = 0
    sp_out[0] = 0
    for i in range(n):
        eps = t2 * diag[i]
        for k in range(indptr[i], indptr[i + 1]):
            j = indices[k]
            if j == i or data[k] * data[k] >= eps * diag[j]:
                sj_out[m] = j
                m += 1
        sp_out[i + 1] = m
    return m


def aggregates(A: sp.csr_matrix, theta: float) -> tuple[np.ndarray, int]:
    """``(agg, count)``: PyAMG's standard aggregation on the symmetric strength of
    connection of ``A`` (``agg[i] = -1`` where a row has no strong neighbour)."""
    from pyamg import amg_core

    n = A.shape[0]
    ap, ai, ad = triple(A)
    sp_ = np.empty(n + 1, np.int32)
    sj = np.empty(ai.shape[0], np.int32)
    strong_pattern(ap, ai, ad, float(theta), sp_, sj)
    tj = np.empty(n, np.int32)
    cpts = np.empty(n, np.int32)
    count = amg_core.standard_aggregation(n, sp_, sj, tj, cpts)
    return tj.astype(np.int64), int(count)


def aggregation_setup(A: sp.csr_matrix, theta: float = 0.01, max_coarse: int = 100,
                      max_levels: int = 10) -> list[tuple[sp.csr_matrix, sp.csr_matrix]]:
    """Smoothed-aggregation transfer operators ``[(P_0, R_0), ...]``.

    Per level: symmetric strength of connection (``theta``; its pattern, see
    :func:`strong_pattern`) and standard aggregation (PyAMG's compiled routine), the
    prolongator of :func:`_prolongator`, ``R = P^T``
    and the Galerkin product for the next level.  Unlike PyAMG's driver, rows of the
    finest level without strong connections (the free-surface identity rows at set-up
    time) become aggregates of their own instead of being left out: such a particle
    may be inside the fluid a few steps later (the floor in front of a collapsing
    water column), and a row that the coarse levels cannot see there costs dozens of
    iterations.  Coarser levels leave such rows out, as PyAMG does.
    """
    transfer = []
    current = A
    while current.shape[0] > max_coarse and len(transfer) < max_levels - 1:
        n = current.shape[0]
        agg, ncoarse = aggregates(current, theta)
        if ncoarse == 0:
            agg[:] = -1
        if not transfer:
            lonely = np.flatnonzero(agg < 0)
            agg[lonely] = ncoarse + np.arange(lonely.size)
            ncoarse += lonely.size
        if ncoarse == 0 or ncoarse > 0.8 * n:
            break  # no longer coarsening: solve this level directly
        P = _prolongator(current, agg, ncoarse)
        P.sort_indices()
        R = sp.csr_matrix(P.T)
        R.sort_indices()
        transfer.append((P, R))
        current = spgemm(R, spgemm(current, P, sort=False)[0])[0]
    return transfer


class Hierarchy:
    """Aggregates and transfer operators of one set-up, coarse matrices of the last
    :meth:`refresh`.  ``levels`` is the number of levels."""

    def __init__(self, A: sp.csr_matrix, max_coarse: int = 100, theta: float = 0.01):
        self._init(aggregation_setup(A, theta, max_coarse), A.shape)

    @classmethod
    def from_prolongators(cls, prolongators: list[sp.csr_matrix], shape) -> Hierarchy:
        """The hierarchy of an earlier set-up from its prolongators ``P_0, P_1, ...``
        (``R = P^T`` formed as the set-up forms it)."""
        h = cls.__new__(cls)
        transfer = []
        for P in prolongators:
            P = sp.csr_matrix(P)
            P.sort_indices()
            R = sp.csr_matrix(P.T)
            R.sort_indices()
            transfer.append((P, R))
        h._init(transfer, tuple(shape))
        return h

    def _init(self, transfer, shape) -> None:
        self.transfer = transfer
        self.shape = shape
        sizes = [shape[0]] + [P.shape[1] for P, _ in self.transfer]
        self.scratch = List([np.zeros((4, n)) for n in sizes])
        self.marks = List([np.zeros((2, n), np.int64) for n in sizes])
        self.levels = len(sizes)
        self.mats = self.dinvs = self.cinv = None
        self._hints = [(None, None)] * len(self.transfer)

    @property
    def operator_complexity(self) -> float:
        """Non-zeros of all level matrices over those of the finest (after a refresh)."""
        return float(sum(m[1].shape[0] for m in self.mats) / self.mats[0][1].shape[0])

    @classmethod
    def trivial(cls) -> Hierarchy:
        """A one-level hierarchy of a 1 x 1 identity (a placeholder of the right types)."""
        h = cls.__new__(cls)
        h.transfer = []
        h._hints = []
        h.shape = (1, 1)
        h.scratch = List([np.zeros((4, 1))])
        h.marks = List([np.zeros((2, 1), np.int64)])
        h.levels = 1
        h.refresh(sp.identity(1, format="csr"))
        return h

    def refresh(self, A: sp.csr_matrix) -> None:
        """Galerkin coarse matrices ``R A P`` of the current fine matrix."""
        mats, dinvs = List(), List()
        current = A
        for lv, (P, R) in enumerate(self.transfer):
            level = triple(current)
            mats.append(level + triple(P) + triple(R))
            dinvs.append(_marks_and_inverse_diagonal(level, self.marks[lv]))
            ap_hint, rap_hint = self._hints[lv]
            AP, ap_hint = spgemm(current, P, ap_hint, sort=False, slots=True)
            current, rap_hint = spgemm(R, AP, rap_hint)
            del AP
            self._hints[lv] = (ap_hint, rap_hint)
        none = triple(sp.csr_matrix((0, 0)))
        level = triple(current)
        mats.append(level + none + none)
        dinvs.append(_marks_and_inverse_diagonal(level, self.marks[-1]))
        self.cinv = coarse_factor(current)
        self.mats = mats
        self.dinvs = dinvs

    def release(self) -> None:
        """Drop the level matrices (the next :meth:`refresh` forms them again): the
        finest is the caller's matrix, which need not outlive its solve."""
        self.mats = self.dinvs = self.cinv = None

    def apply(self, b: np.ndarray, x: np.ndarray) -> None:
        """``x = M^-1 b``, one V-cycle (for tests; the solver calls it from compiled CG)."""
        vcycle(self.mats, self.dinvs, self.cinv, b, x, self.scratch, self.marks, BLOCK)
