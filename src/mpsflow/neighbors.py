"""Cell-linked-list neighbour search, pairs in CSR form.

Every particle ``i`` owns the slice ``indices[offsets[i]:offsets[i + 1]]`` of the
particles ``j != i`` closer than ``radius``.  The list is built with
``radius = re_max + skin`` and kept until some particle has moved more than
``skin / 2`` since the build, so every pair closer than ``re_max`` is always in it
(two particles approach each other by at most ``skin``).  Kernels re-check the
distance against their own radius.

Periodic directions are given by ``period`` (one entry per dimension, 0 = not
periodic); distances use the minimum image and positions are expected inside
``[lower, lower + period)`` in those directions (see :func:`wrap_periodic`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numba as nb
import numpy as np

from .kernels import U
from .kernels.stages import bounding_box

SUBDIVISION = 2  # cells per search radius: a (2k+1)**dim stencil of cells r/k wide


@nb.njit(cache=True, parallel=True)
def _cell_index(pos, lower, cell, ncell, periodic):
    """Linear cell index of every particle, dimension 0 fastest."""
    n, dim = pos.shape
    out = np.empty(n, dtype=np.int64)
    for i in nb.prange(n):
        c = 0
        stride = 1
        for d in range(dim):
            k = int(np.floor((pos[i, d] - lower[d]) / cell[d]))
            if periodic[d]:
                k = k % ncell[d]
            elif k < 0:
                k = 0
            elif k >= ncell[d]:
                k = ncell[d] - 1
            c += k * stride
            stride *= ncell[d]
        out[i] = c
    return out


@nb.njit(cache=True)
def _counting_sort(cell_of, total_cells):
    """``(order, cell_start)``: particles sorted by cell (stable), and where each cell's
    particles start in ``order``."""
    n = cell_of.shape[0]
    cell_start = np.zeros(total_cells + 1, dtype=np.int64)
    for i in range(n):
        cell_start[cell_of[i] + 1] += 1
    for c in range(total_cells):
        cell_start[c + 1] += cell_start[c]
    fill = cell_start[:-1].copy()
    order = np.empty(n, dtype=np.int64)
    for i in range(n):
        c = cell_of[i]
        order[fill[c]] = i
        fill[c] += 1
    return order, cell_start


@nb.njit(cache=True)
def _runs(cell_of_i, ncell, periodic, period, reach, lo_out, hi_out, shift_out, coords):
    """The stencil of a cell as runs of consecutive cells along dimension 0.

    Fills ``lo_out[m]..hi_out[m]`` (inclusive linear cell indices) and ``shift_out[m]``,
    what to add to the positions of that run's particles to get the image nearest to
    the cell (non-zero only across a periodic boundary); returns the number of runs.
    ``coords`` is a work array of ``dim`` integers.
    """
    dim = ncell.shape[0]
    r = cell_of_i
    for d in range(dim):
        coords[d] = r % ncell[d]
        r //= ncell[d]
    width = 2 * reach + 1
    m = 0
    for s in range(width ** (dim - 1)):
        base = 0
        stride = ncell[0]
        valid = True
        t = s
        for d in range(1, dim):
            cd = coords[d] + t % width - reach
            t //= width
            shift_out[m, d] = 0.0
            if periodic[d]:
                if cd < 0:
                    cd += ncell[d]
                    shift_out[m, d] = -period[d]
                elif cd >= ncell[d]:
                    cd -= ncell[d]
                    shift_out[m, d] = period[d]
            elif cd < 0 or cd >= ncell[d]:
                valid = False
                break
            base += cd * stride
            stride *= ncell[d]
        if not valid:
            continue
        a = coords[0] - reach
        b = coords[0] + reach
        shift_out[m, 0] = 0.0
        if periodic[0]:
            if a < 0:
                lo_out[m] = base + a + ncell[0]
                hi_out[m] = base + ncell[0] - 1
                for d in range(1, dim):
                    shift_out[m + 1, d] = shift_out[m, d]
                shift_out[m, 0] = -period[0]
                m += 1
                a = 0
            if b >= ncell[0]:
                lo_out[m] = base
                hi_out[m] = base + b - ncell[0]
                for d in range(1, dim):
                    shift_out[m + 1, d] = shift_out[m, d]
                shift_out[m, 0] = period[0]
                m += 1
                b = ncell[0] - 1
            shift_out[m, 0] = 0.0
        else:
            a = max(a, 0)
            b = min(b, ncell[0] - 1)
        lo_out[m] = base + a
        hi_out[m] = base + b
        m += 1
    return m


@nb.njit(cache=True, parallel=True)
def _scan(spos_t, order, cell_of, cell_start, ncell, periodic, period, reach, r2max, inner2,
          visit, slot_lo, slot_hi, buf, counts, inner_len, outer_len, fill):
    """Count (``fill`` False) or store the pairs of every particle, in cell order.

    ``spos_t`` is ``(dim, N)``: the positions sorted by cell, one row per dimension.
    The candidates of a cell (the particles of its stencil, each run of cells a
    contiguous range of ``spos_t``) are copied once into a work array, shifted to the
    periodic image nearest the cell; each particle of the cell then gets its distances
    to all of them in one vectorised loop per dimension.  Only the particles
    ``order[visit]`` are done (``visit`` ascending; an empty ``visit``: all of them, in
    cell order).  Counting writes ``counts[i]``;
    storing writes the pairs of ``i`` into its slot ``buf[slot_lo[i]:slot_hi[i]]``, those
    within ``sqrt(inner2)`` from the front (``inner_len[i]`` of them), the others from
    the back (``outer_len[i]``); a slot shorter than the pairs plus one gets
    ``inner_len[i] = -1``.
    """
    dim = spos_t.shape[0]
    every = visit.shape[0] == 0
    nvisit = order.shape[0] if every else visit.shape[0]
    nrun = 2 * (2 * reach + 1) ** (dim - 1)
    chunk = 256
    for c in nb.prange((nvisit + chunk - 1) // chunk):
        lo = np.empty(nrun, dtype=np.int64)
        hi = np.empty(nrun, dtype=np.int64)
        shift = np.zeros((nrun, dim))
        coords = np.empty(dim, dtype=np.int64)
        cap = 256
        cand = np.empty((dim, cap))
        cand_id = np.empty(cap, dtype=np.int64)
        r2 = np.empty(cap)
        last_cell = -1
        mc = 0
        for v in range(c * chunk, min(nvisit, (c + 1) * chunk)):
            q = v if every else visit[v]
            i = order[q]
            ci = cell_of[i]
            if ci != last_cell:
                last_cell = ci
                m = _runs(ci, ncell, periodic, period, reach, lo, hi, shift, coords)
                mc = 0
                for run in range(m):
                    mc += cell_start[hi[run] + 1] - cell_start[lo[run]]
                if mc > cap:
                    cap = 2 * mc
                    cand = np.empty((dim, cap))
                    cand_id = np.empty(cap, dtype=np.int64)
                    r2 = np.empty(cap)
                t = 0
                for run in range(m):
                    a = cell_start[lo[run]]
                    length = cell_start[hi[run] + 1] - a
                    for d in range(dim):
                        src = spos_t[d, a:a + length]
                        dst = cand[d, t:t + length]
                        sh = shift[run, d]
                        for u in range(length):
                            dst[u] = src[u] + sh
                    ids = order[a:a + length]
                    dst_id = cand_id[t:t + length]
                    for u in range(length):
                        dst_id[u] = ids[u]
                    t += length
            for u in range(mc):
                r2[u] = 0.0
            for d in range(dim):
                x = spos_t[d, q]
                row = cand[d]
                for u in range(mc):
                    dx = row[u] - x
                    r2[u] += dx * dx
            count = 0
            for u in range(mc):
                count += r2[u] <= r2max
            count -= 1  # the particle itself
            if not fill:
                counts[i] = count
                continue
            front = slot_lo[i]
            back = slot_hi[i]
            if back - front < count + 1:
                inner_len[i] = -1
                continue
            # branch-free: whether a candidate is a pair is close to random, and
            # mispredicted branches would cost the most.  Every candidate is written
            # into the free gap between the two ends and kept by moving an end; the gap
            # stays at least one entry longer than the pairs still to come.
            for u in range(mc):
                j = cand_id[u]
                other = j != i
                inside = r2[u] <= inner2
                buf[U(front)] = j
                front += inside & other
                buf[U(back - 1)] = j
                back -= (r2[u] <= r2max) & (not inside) & other
            inner_len[i] = front - slot_lo[i]
            outer_len[i] = slot_hi[i] - back


@nb.njit(cache=True)
def _transposed_counts(slot_lo, slot_hi, buf, inner_len, outer_len, counts, inner_counts):
    """Row lengths of the transposed lists (the same as the scan's where the pair test
    is symmetric; across a periodic boundary a pair at the search radius may be seen
    from one side only)."""
    n = inner_len.shape[0]
    counts[:] = 0
    inner_counts[:] = 0
    for j in range(n):
        for k in range(U(slot_lo[j]), U(slot_lo[j] + inner_len[j])):
            counts[buf[k]] += 1
            inner_counts[buf[k]] += 1
        for k in range(U(slot_hi[j] - outer_len[j]), U(slot_hi[j])):
            counts[buf[k]] += 1


@nb.njit(cache=True, parallel=True)
def _transpose(slot_lo, slot_hi, buf, inner_len, outer_len, offsets, inner_offsets, indices,
               inner_indices, with_inner, tasks):
    """Row ``i`` of the result lists every ``j`` whose slot holds ``i``, in increasing
    order (``j`` is visited in order); the pairs are symmetric, so these are ``i``'s own
    pairs, now sorted.  The inner pairs also go to ``inner_indices``.

    ``tasks`` tasks share the rows (a contiguous range each); every task reads all the
    slots and writes the entries of its own rows, so the result is the same for any
    number of tasks (with one it is the serial transposition)."""
    n = inner_len.shape[0]
    for t in nb.prange(tasks):
        lo = t * n // tasks
        hi = (t + 1) * n // tasks
        fill = offsets[lo:hi].copy()
        inner_fill = inner_offsets[lo:hi].copy()
        for j in range(n):
            for k in range(U(slot_lo[j]), U(slot_lo[j] + inner_len[j])):
                i = buf[k]
                if i < lo or i >= hi:
                    continue
                at = U(i - lo)
                indices[U(fill[at])] = j
                fill[at] += 1
                if with_inner:
                    inner_indices[U(inner_fill[at])] = j
                    inner_fill[at] += 1
            for k in range(U(slot_hi[j] - outer_len[j]), U(slot_hi[j])):
                i = buf[k]
                if i < lo or i >= hi:
                    continue
                at = U(i - lo)
                indices[U(fill[at])] = j
                fill[at] += 1


@nb.njit(cache=True, parallel=True)
def _gather_t(pos, order, lower, period, out):
    """``out[d, q] = pos[order[q], d]``, periodic coordinates wrapped into the box."""
    dim = pos.shape[1]
    for q in nb.prange(order.shape[0]):
        for d in range(dim):
            x = pos[order[q], d]
            if period[d] > 0.0:
                x = lower[d] + (x - lower[d]) % period[d]
            out[d, q] = x


@nb.njit(cache=True, parallel=True)
def max_displacement_sq(pos, ref, period):
    n, dim = pos.shape
    best = np.zeros(n)
    for i in nb.prange(n):
        r2 = 0.0
        for d in range(dim):
            dx = pos[i, d] - ref[i, d]
            if period[d] > 0.0:
                dx -= period[d] * np.round(dx / period[d])
            r2 += dx * dx
        best[i] = r2
    return best.max() if n > 0 else 0.0


def _grid(pos, radius, period, lower):
    """Cell widths, counts and origin of the search grid (``SUBDIVISION`` cells per
    radius; periodic directions get a whole number of cells per period)."""
    n, dim = pos.shape
    lo, hi = bounding_box(pos) if n else (np.zeros(dim), np.zeros(dim))
    for d in range(dim):
        if period[d] > 0.0 and np.floor(period[d] / radius) < 3:
            raise ValueError(
                f"periodic length {period[d]} in direction {d} must be at least "
                f"3 times the neighbour search radius {radius}"
            )
    width = radius / SUBDIVISION
    # cells may be wider (the stencil then covers more than the radius): a particle far
    # away from the rest must not create a huge, empty grid
    while True:
        cell = np.empty(dim)
        ncell = np.empty(dim, dtype=np.int64)
        for d in range(dim):
            if period[d] > 0.0:
                ncell[d] = max(1, int(np.floor(period[d] / width)))
                cell[d] = period[d] / ncell[d]
                lo[d] = 0.0 if lower is None else lower[d]
            else:
                ncell[d] = max(1, int(np.floor((hi[d] - lo[d]) / width)) + 1)
                cell[d] = width
        if np.prod(ncell.astype(np.float64)) <= 4.0 * max(n, 1) + 64:
            return cell, ncell, lo
        width *= 2.0


def build_pairs(
    pos: np.ndarray,
    radius: float,
    period: np.ndarray | None = None,
    lower: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(offsets, indices)`` of all pairs closer than ``radius``, each row sorted.

    ``pos`` is ``(N, dim)``.  ``period[d] > 0`` makes direction ``d`` periodic with
    that length, its cells starting at ``lower[d]``.  See :func:`build_lists` for the
    pairs within a second, smaller radius.
    """
    lists = build_lists(pos, radius, 0.0, period, lower)
    return lists.offsets, lists.indices


class PairLists(NamedTuple):
    """Pairs closer than the search radius (``offsets, indices``) and, as a second CSR
    list, those closer than the inner radius (``inner_offsets, inner_indices``); every
    row in increasing particle order."""

    offsets: np.ndarray
    indices: np.ndarray
    inner_offsets: np.ndarray
    inner_indices: np.ndarray


@nb.njit(cache=True)
def _slots_in_visit_order(room, extra, order, slot_lo, slot_hi):
    """Slots of ``room[i] + extra`` entries per particle, laid out in the order the
    scan visits the particles (``order``, cell by cell), so that the scan writes them
    one after another; returns the total.  (In particle order the slots are written
    all over the buffer: 8 % slower at 320k particles in 2D, where the buffer is far
    larger than the caches.)"""
    total = 0
    for q in range(order.shape[0]):
        i = order[q]
        slot_lo[i] = total
        total += room[i] + extra
        slot_hi[i] = total
    return total


def build_lists(
    pos: np.ndarray,
    radius: float,
    inner_radius: float,
    period: np.ndarray | None = None,
    lower: np.ndarray | None = None,
    hint: np.ndarray | None = None,
) -> PairLists:
    """The pairs closer than ``radius`` and those closer than ``inner_radius``.

    Particles are visited cell by cell and their candidates are read from a copy of
    the positions sorted by cell, so the scan streams through memory.  Each particle's
    pairs go to a slot of its own; with ``hint`` (the row lengths of an earlier,
    similar build) the slots get that much room plus a margin and one scan suffices
    (the few particles that gained more neighbours are counted and scanned again
    into spare room), otherwise a counting scan sizes them first.  The slots
    are then transposed into the CSR lists, which sorts every row (the pair lists are
    symmetric), so matrices assembled from them have sorted columns.  With
    ``inner_radius <= 0`` the inner lists are empty.
    """
    pos = np.ascontiguousarray(pos, dtype=np.float64)
    n, dim = pos.shape
    period = np.zeros(dim) if period is None else np.asarray(period, dtype=np.float64)
    cell, ncell, lo = _grid(pos, float(radius), period, lower)
    periodic = period > 0.0
    # how many cells the stencil reaches out: enough for the radius in every direction
    reach = int(max(np.ceil(radius / cell[d] - 1e-12) for d in range(dim))) if dim else 1
    reach = max(reach, 1)
    cell_of = _cell_index(pos, lo, cell, ncell, periodic)
    order, cell_start = _counting_sort(cell_of, int(np.prod(ncell)))
    spos_t = np.empty((dim, n))
    _gather_t(pos, order, lo, period, spos_t)
    r2max = float(radius) ** 2
    with_inner = inner_radius > 0.0
    inner2 = float(inner_radius) ** 2 if with_inner else -1.0
    counts = np.zeros(n, dtype=np.int64)
    inner_len = np.zeros(n, dtype=np.int64)
    outer_len = np.zeros(n, dtype=np.int64)
    args = (spos_t, order, cell_of, cell_start, ncell, periodic, period, reach, r2max, inner2)
    every = np.empty(0, dtype=np.int64)  # no visit list: every particle in cell order
    slot_lo = np.empty(n, dtype=np.int64)
    slot_hi = np.empty(n, dtype=np.int64)
    if hint is not None and hint.shape[0] == n:
        total = _slots_in_visit_order(hint + hint // 8, 3, order, slot_lo, slot_hi)
        spare = total // 16 + 1024  # room for the particles whose slot is too small
        buf = np.empty(total + spare, dtype=np.uint32)
        _scan(*args, every, slot_lo, slot_hi, buf, counts, inner_len, outer_len, True)
        misfits = np.flatnonzero(inner_len[order] < 0)  # positions in cell order
        if misfits.size:
            _scan(*args, misfits, slot_lo, slot_hi, buf, counts, inner_len, outer_len, False)
            who = order[misfits]
            need = np.cumsum(counts[who] + 1)
            if need[-1] <= spare:
                slot_hi[who] = total + need
                slot_lo[who] = slot_hi[who] - (counts[who] + 1)
                _scan(*args, misfits, slot_lo, slot_hi, buf, counts, inner_len, outer_len,
                      True)
            else:
                buf = None
    else:
        buf = None
    if buf is None:
        _scan(*args, every, slot_lo, slot_hi, np.empty(0, np.uint32), counts, inner_len,
              outer_len, False)
        total = _slots_in_visit_order(counts, 1, order, slot_lo, slot_hi)
        buf = np.empty(total, dtype=np.uint32)
        _scan(*args, every, slot_lo, slot_hi, buf, counts, inner_len, outer_len, True)
    if periodic.any():
        inner_counts = np.empty(n, dtype=np.int64)
        _transposed_counts(slot_lo, slot_hi, buf, inner_len, outer_len, counts, inner_counts)
    else:
        counts = inner_len + outer_len
        inner_counts = inner_len
    offsets = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(counts, out=offsets[1:])
    inner_offsets = np.zeros(n + 1, dtype=np.int64)
    if with_inner:
        np.cumsum(inner_counts, out=inner_offsets[1:])
    # unsigned: the kernels index arrays with them, without numba's negative-index test
    indices = np.empty(offsets[n], dtype=np.uint32)
    inner_indices = np.empty(inner_offsets[n], dtype=np.uint32)
    _transpose(slot_lo, slot_hi, buf, inner_len, outer_len, offsets, inner_offsets, indices,
               inner_indices, with_inner, nb.get_num_threads())
    return PairLists(offsets, indices, inner_offsets, inner_indices)


@nb.njit(cache=True)
def wrap_periodic(pos, lower, period):
    """Move positions back into ``[lower, lower + period)`` in periodic directions."""
    n, dim = pos.shape
    for d in range(dim):
        if period[d] > 0.0:
            for i in range(n):
                pos[i, d] = lower[d] + (pos[i, d] - lower[d]) % period[d]


@dataclass
class NeighborList:
    """Verlet-style neighbour list with a skin, rebuilt only when needed.

    ``cutoff`` is the largest interaction radius used by any kernel; the list holds
    every pair closer than ``cutoff + skin`` (``offsets, indices``).  With
    ``inner_cutoff`` (a smaller kernel radius) the pairs closer than
    ``inner_cutoff + skin`` form a second list (``inner_offsets, inner_indices``), so
    kernels of that radius visit only those; without it the second list is the first.
    Rows are sorted by particle index.
    """

    cutoff: float
    skin: float
    period: np.ndarray
    lower: np.ndarray
    offsets: np.ndarray = field(default_factory=lambda: np.zeros(1, dtype=np.int64))
    indices: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.uint32))
    reference: np.ndarray | None = None
    builds: int = 0
    inner_cutoff: float | None = None
    inner_offsets: np.ndarray = field(default_factory=lambda: np.zeros(1, dtype=np.int64))
    inner_indices: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.uint32))

    def update(self, pos: np.ndarray, force: bool = False,
               inner_cutoff: float | None = None) -> bool:
        """Rebuild if some particle moved more than ``skin/2`` (or ``inner_cutoff``, when
        given, differs from the list's); return True if rebuilt."""
        if inner_cutoff is not None and inner_cutoff != self.inner_cutoff:
            self.inner_cutoff = inner_cutoff
            force = True
        if not force and self.reference is not None and self.reference.shape == pos.shape:
            limit = 0.5 * self.skin
            if max_displacement_sq(pos, self.reference, self.period) <= limit * limit:
                return False
        outer = self.cutoff + self.skin
        inner = 0.0
        if self.inner_cutoff is not None and self.inner_cutoff < self.cutoff:
            inner = self.inner_cutoff + self.skin
        hint = np.diff(self.offsets) if self.offsets.shape[0] == pos.shape[0] + 1 else None
        # the old lists go before the build, which holds its slots and the new lists
        self.indices = self.inner_indices = None
        lists = build_lists(pos, outer, inner, self.period, self.lower, hint)
        self.offsets, self.indices = lists.offsets, lists.indices
        if inner > 0.0:
            self.inner_offsets, self.inner_indices = lists.inner_offsets, lists.inner_indices
        else:
            self.inner_offsets, self.inner_indices = self.offsets, self.indices
        if self.reference is None or self.reference.shape != pos.shape:
            self.reference = pos.copy()
        else:
            self.reference[...] = pos
        self.builds += 1
        return True

    def state_dict(self) -> dict:
        """What rebuilds this list exactly (:meth:`load_state_dict`): the positions it was
        built from and its inner radius (empty before the first build)."""
        if self.reference is None:
            return {}
        inner = -1.0 if self.inner_cutoff is None else float(self.inner_cutoff)
        return {"reference": self.reference, "inner_cutoff": inner}

    def load_state_dict(self, d: dict) -> None:
        """Build the list of :meth:`state_dict` again: the same pairs in the same order
        (rows sorted by particle index), the same reference for the skin test."""
        if "reference" not in d:
            self.reference = None
            return
        inner = float(d["inner_cutoff"])
        self.inner_cutoff = None if inner < 0.0 else inner
        self.update(np.array(d["reference"], dtype=np.float64), force=True)

    @property
    def pair_count(self) -> int:
        return int(self.indices.shape[0])
