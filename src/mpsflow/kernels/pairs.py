"""The loop over a particle's neighbours, written once for every kernel.

A kernel over particle pairs is a ``prange`` over the particles ``i`` and, inside it,
one of the loops below over the CSR neighbour list ``indices[offsets[i]:offsets[i + 1]]``
of :mod:`mpsflow.neighbors`.  The loop owns what every kernel shares: the unsigned
counter, the neighbour mask ``source_j``, the minimum image (``period[d] > 0``), the
radius test and the weight.  What the kernel computes is a *pair term*, a small
``inline="always"`` function that takes the sums so far and returns them updated::

    term(acc, data, pos, period, i, j, r2, w) -> acc

``acc`` is a number or a tuple of numbers (the sums in registers, one per component;
no array is allocated per particle), ``data`` a tuple of the kernel's arrays and
numbers, ``r2 = |r_ij|^2`` and ``w = w(|r_ij|; re)``.  The term sees the pairs in the
order of the list, so each kernel keeps the summation order it had when it had a loop
of its own, and its results are the same to the bit.

A term reads an array of ``data`` where it uses it (``data[0][j, d]``) and never takes it
out into a name of its own (``u = data[0]``, or unpacking ``data``): such a name is
reference-counted at every pair, an atomic increment and decrement that slows the loop
down; and the pressure matrix's fill, written that way, gave wrong rows (and crashed),
where written this way it gives the rows of its old loop to the bit.

Two loops, for two kinds of kernels:

- :func:`each_within` calls the term only for pairs inside the radius, ``0 < r2 <= re^2``
  (a branch per candidate);
- :func:`each_candidate` calls it for every candidate of the list (no branch); the term
  takes the weight from :func:`pair_weight`, a select that gives 0 outside the radius.
  Adding ``0.0`` to a sum that started at ``+0.0`` leaves it unchanged, so both loops
  give the same bits; which is faster depends on the kernel (docs/performance-history.md,
  *Selects instead of branches*).

:func:`any_within` is the loop of a yes/no question, which stops at the first pair.

``source_j`` is ``None`` (every neighbour), a boolean array (the ``j`` with
``source_j[j]``), an integer array (the ``j`` with ``source_j[j] >= 0``, such as a row
number that is -1 for particles without one) or a pair of boolean arrays (the ``j`` in
either).  numba picks the test when it compiles the kernel, so ``None`` costs nothing.

``period`` is the same kind of choice.  Without periodic directions both loops hand the
term ``period = None``, and :func:`component` and :func:`distance_sq` compile to plain
differences; with them, to the minimum image.  The loop is compiled once for each and
picked per particle.  A term takes its displacements from these two and reads
``period`` nowhere else.

A *pair table* (:func:`tabulate`) holds the pairs inside one radius with their
displacements, squared distances and weights, for the operators evaluated several times
at the same positions (the pressure stage's deferred correction,
:mod:`mpsflow.physics.consistency`): :func:`each_tabled` hands the same terms the stored
values, in the order of the list, so they give the same bits as :func:`each_within`
without computing a distance again.  A kernel that can take a table calls
:func:`each_pair`, which is the one or the other by the table's type (``None``: the list).
``component`` reads the table's displacement where ``period`` is the pair's
``(displacements, k)``.

``takes``, ``component`` and ``distance_sq`` are overloads that numba compiles as small
functions of their own, which the compiler then inlines; inlined into numba's IR
instead (``inline="always"``), twice in one loop, they tripped numba's own check of
its IR (a ``NumbaIRAssumptionWarning``).
"""

from __future__ import annotations

import numba as nb
import numpy as np
from numba import types
from numba.extending import overload

from . import U


@nb.njit(cache=True, inline="always")
def weight(r, re):
    """Kernel ``w(r; re) = re/r - 1`` for ``0 < r <= re``, else 0 (eq. 7)."""
    if r <= 0.0 or r > re:
        return 0.0
    return re / r - 1.0


@nb.njit(cache=True, inline="always")
def pair_weight(r2, re, re2):
    """The weight of a candidate pair at squared distance ``r2``: ``re / sqrt(r2) - 1``
    where ``0 < r2 <= re2``, else 0, chosen by a select, not a branch.

    Which candidates of a neighbour list lie inside the radius follows no pattern once
    the particles have left their initial lattice, and a branch on it is mispredicted
    for a good share of them (docs/performance-history.md).  A coincident pair (``r2 = 0``) is
    outside."""
    q = r2 if r2 > 0.0 else 4.0 * re2
    w = re / np.sqrt(q) - 1.0
    return w if q <= re2 else 0.0


def component(pos, i, j, d, period):
    """Component ``d`` of ``r_j - r_i`` with the minimum image in a periodic direction
    (``period[d] > 0``, the period's length); ``period`` is ``None`` inside the loops
    below for a domain without periodic directions (see :func:`each_within`)."""
    raise NotImplementedError  # compiled only, through the overload below


@overload(component)
def _component(pos, i, j, d, period):
    if isinstance(period, types.NoneType):
        return lambda pos, i, j, d, period: pos[j, d] - pos[i, d]
    if isinstance(period, types.BaseTuple):  # a pair table's (displacements, k): each_tabled
        return lambda pos, i, j, d, period: period[0][period[1], d]

    def minimum_image(pos, i, j, d, period):
        dx = pos[j, d] - pos[i, d]
        if period[d] > 0.0:
            return dx - period[d] * np.round(dx / period[d])
        return dx
    return minimum_image


def distance_sq(pos, i, j, period):
    """``|r_j - r_i|^2`` with the minimum image (``period`` as in :func:`component`).

    With ``period = None`` (the loops below, without periodic directions) the components
    are written out and there is no loop over the dimensions; with an array, the loop
    takes the minimum image in every direction.  The sum is formed in the same order
    either way (from ``+0.0``, which adding a square leaves as it is), so a period of
    zeros gives the same bits as ``None``."""
    raise NotImplementedError  # compiled only, through the overload below


@overload(distance_sq)
def _distance_sq(pos, i, j, period):
    if isinstance(period, types.NoneType):
        def plain(pos, i, j, period):
            dim = pos.shape[1]
            dx = pos[j, 0] - pos[i, 0]
            if dim == 1:
                return dx * dx
            dy = pos[j, 1] - pos[i, 1]
            if dim == 2:
                return dx * dx + dy * dy
            dz = pos[j, 2] - pos[i, 2]
            return dx * dx + dy * dy + dz * dz
        return plain

    def minimum_image(pos, i, j, period):
        r2 = 0.0
        for d in range(pos.shape[1]):
            dx = component(pos, i, j, d, period)
            r2 += dx * dx
        return r2
    return minimum_image


@nb.njit(cache=True, inline="always")
def periodic(period):
    """Whether any direction of ``period`` is periodic."""
    for d in range(period.shape[0]):
        if period[d] > 0.0:
            return True
    return False


@nb.njit(cache=True, inline="always")
def inside(r2, re2):
    """Whether a pair at squared distance ``r2`` lies inside the radius, ``0 < r2 <= re2``
    (as a value, for branch-free counts)."""
    return (r2 > 0.0) & (r2 <= re2)


def takes(source_j, j):
    """Whether neighbour ``j`` contributes (see the module docstring)."""
    raise NotImplementedError  # compiled only, through the overload below


@overload(takes)
def _takes(source_j, j):
    if isinstance(source_j, types.NoneType):
        return lambda source_j, j: True
    if isinstance(source_j, types.BaseTuple):
        return lambda source_j, j: source_j[0][j] or source_j[1][j]
    if isinstance(source_j.dtype, types.Boolean):
        return lambda source_j, j: source_j[j]
    return lambda source_j, j: source_j[j] >= 0


@nb.njit(cache=True, inline="always")
def each_within(term, acc, data, pos, offsets, indices, i, period, re, source_j):
    """``acc`` after ``term`` over the neighbours ``j`` of ``i`` with ``source_j`` and
    ``0 < |r_ij|^2 <= re^2``, in the order of the list; ``w = re/|r_ij| - 1``.

    Without periodic directions the term gets ``period = None``: the loop is compiled
    a second time with plain differences in :func:`component` and
    :func:`distance_sq`, chosen once per particle.  The minimum image's branch and its
    loop over the dimensions in every pair made the whole loop several times slower
    (the divergence: 10 ms against 4 ms at 20k particles), with the same bits."""
    if periodic(period):
        return _each_within(term, acc, data, pos, offsets, indices, i, period, re,
                            source_j)
    return _each_within(term, acc, data, pos, offsets, indices, i, None, re, source_j)


@nb.njit(cache=True, inline="always")
def _each_within(term, acc, data, pos, offsets, indices, i, period, re, source_j):
    re2 = re * re
    for k in range(U(offsets[i]), U(offsets[i + 1])):
        j = indices[k]
        if not takes(source_j, j):
            continue
        r2 = distance_sq(pos, i, j, period)
        if r2 > re2 or r2 <= 0.0:  # not inside(r2, re2), as two branches
            continue
        acc = term(acc, data, pos, period, i, j, r2, re / np.sqrt(r2) - 1.0)
    return acc


@nb.njit(cache=True, parallel=True)
def scalar_sums(term, data, coef, pos, offsets, indices, re, period, active_i, source_j,
                out, table=None):
    """``out_i = coef * sum_j term`` (:func:`each_within` from 0) at the particles with
    ``active_i``, zero elsewhere: the one loop of the operators with a scalar per
    particle (the scalar Laplacian, the divergence, the rate of the number density, the
    linear fit's Laplacian).  ``out`` is ``(N,)``.  With a pair ``table`` of the list at
    ``re`` (:func:`tabulate`) the loop is :func:`each_tabled` (:func:`each_pair`), with the
    same bits."""
    for i in nb.prange(pos.shape[0]):
        out[i] = 0.0
        if not active_i[i]:
            continue
        out[i] = coef * each_pair(term, 0.0, data, pos, offsets, indices, i, period, re,
                                  source_j, table)


@nb.njit(cache=True, inline="always")
def each_candidate(term, acc, data, pos, offsets, indices, i, period, source_j):
    """``acc`` after ``term`` over every neighbour ``j`` of ``i`` with ``source_j``,
    inside the radius or not, in the order of the list; the term is called with
    ``w = 0`` and takes its weight from :func:`pair_weight` (``r2`` may be 0).
    ``period`` is ``None`` for the term without periodic directions, as in
    :func:`each_within`."""
    if periodic(period):
        return _each_candidate(term, acc, data, pos, offsets, indices, i, period, source_j)
    return _each_candidate(term, acc, data, pos, offsets, indices, i, None, source_j)


@nb.njit(cache=True, inline="always")
def _each_candidate(term, acc, data, pos, offsets, indices, i, period, source_j):
    for k in range(U(offsets[i]), U(offsets[i + 1])):
        j = indices[k]
        if not takes(source_j, j):
            continue
        acc = term(acc, data, pos, period, i, j, distance_sq(pos, i, j, period), 0.0)
    return acc


@nb.njit(cache=True, parallel=True)
def _fill_table(pos, offsets, indices, period, re, ends, table_indices, displacements,
                r2s, weights):
    """The pairs of :func:`each_within` in the order of the list, each particle's from
    ``offsets[i]`` to ``ends[i]``."""
    data = (table_indices, r2s, weights, displacements)
    for i in nb.prange(pos.shape[0]):
        ends[i] = each_within(_fill_term, offsets[i], data, pos, offsets, indices, i, period,
                              re, None)


@nb.njit(cache=True, inline="always")
def _fill_term(acc, data, pos, period, i, j, r2, w):
    """Store the pair at slot ``acc`` of the table; ``data = (indices, r2, w,
    displacements)`` (``r2`` and the displacements empty in a table of weights alone)."""
    data[0][acc] = j
    data[2][acc] = w
    if data[3].shape[0] > 0:
        data[1][acc] = r2
        for d in range(pos.shape[1]):
            data[3][acc, d] = component(pos, i, j, d, period)
    return acc + 1


def tabulate(pos, offsets, indices, period, re, displacements=True, reuse=None):
    """The pair table of the CSR neighbour list ``(offsets, indices)`` at radius ``re``:
    ``(starts, ends, indices, displacements, r2, w)``, the pairs of particle ``i`` with
    ``0 < r2 <= re^2`` in slots ``starts[i]`` to ``ends[i]`` in the order of the list
    (:func:`each_tabled`; the slots are the list's, so one pass fills them).
    ``displacements`` ``(slots, dim)`` is ``r_j - r_i`` with the minimum image; without
    ``displacements`` it and ``r2`` are empty, the table keeps the weights alone (for
    terms that read neither, such as the scalar Laplacian's, which :func:`each_tabled`
    hands ``r2 = 0``).  ``reuse``, an earlier table, lends its arrays where they are
    large enough (fresh memory costs a page fault a page, as much as the filling itself)."""
    n, dim = pos.shape
    slots = indices.shape[0]

    def array(k, shape, dtype):
        old = reuse[k] if reuse is not None else None
        if old is not None and old.dtype == dtype and old.shape[0] >= shape[0] \
                and old.shape[1:] == shape[1:]:
            return old
        return np.empty((max(shape[0], int(1.1 * shape[0])),) + shape[1:], dtype=dtype)

    ends = array(1, (n,), offsets.dtype)
    table_indices = array(2, (slots,), indices.dtype)
    if displacements:
        table_displacements = array(3, (slots, dim), np.float64)
        r2 = array(4, (slots,), np.float64)
    else:  # empty: nothing to lend
        table_displacements, r2 = np.empty((0, dim)), np.empty(0)
    w = array(5, (slots,), np.float64)
    _fill_table(pos, offsets, indices, period, re, ends, table_indices, table_displacements,
                r2, w)
    return offsets, ends, table_indices, table_displacements, r2, w


@nb.njit(cache=True, inline="always")
def each_tabled(term, acc, data, pos, table, i, source_j):
    """``acc`` after ``term`` over the pairs of ``i`` in the pair ``table`` (of
    :func:`tabulate`) with ``source_j``: :func:`each_within` over the list and radius the
    table was made from, from the stored values (``component`` reads the stored
    displacement), so with the same bits; a table of weights alone hands ``r2 = 0``."""
    distances = table[4].shape[0] > 0
    for k in range(U(table[0][i]), U(table[1][i])):
        j = table[2][k]
        if not takes(source_j, j):
            continue
        acc = term(acc, data, pos, (table[3], k), i, j, table[4][k] if distances else 0.0,
                   table[5][k])
    return acc


@nb.njit(cache=True, inline="always")
def each_pair(term, acc, data, pos, offsets, indices, i, period, re, source_j, table):
    """:func:`each_within` over the list, or :func:`each_tabled` over its pair ``table``
    where one is given (the same bits); numba compiles one of the two, by the type of
    ``table``."""
    if table is None:
        return each_within(term, acc, data, pos, offsets, indices, i, period, re, source_j)
    return each_tabled(term, acc, data, pos, table, i, source_j)


@nb.njit(cache=True, inline="always")
def any_within(pos, offsets, indices, i, period, re, source_j):
    """Whether ``i`` has a neighbour ``j`` with ``source_j`` and ``|r_ij| <= re``
    (a coincident one included); stops at the first.  Without periodic directions the
    loop runs with ``period = None``, as in :func:`each_within`."""
    if periodic(period):
        return _any_within(pos, offsets, indices, i, period, re, source_j)
    return _any_within(pos, offsets, indices, i, None, re, source_j)


@nb.njit(cache=True, inline="always")
def _any_within(pos, offsets, indices, i, period, re, source_j):
    re2 = re * re
    for k in range(U(offsets[i]), U(offsets[i + 1])):
        j = indices[k]
        if takes(source_j, j) and distance_sq(pos, i, j, period) <= re2:
            return True
    return False


@nb.njit(cache=True, inline="always")
def vector_difference(acc, data, pos, period, i, j, r2, w):
    """Pair term ``(s_0, s_1, s_2) += (u_j - u_i) w`` (components beyond ``dim`` stay
    0); ``data[0]`` is ``u``, ``(N, dim)``."""
    dim = pos.shape[1]
    s0, s1, s2 = acc
    s0 += (data[0][j, 0] - data[0][i, 0]) * w
    if dim > 1:
        s1 += (data[0][j, 1] - data[0][i, 1]) * w
    if dim > 2:
        s2 += (data[0][j, 2] - data[0][i, 2]) * w
    return s0, s1, s2


@nb.njit(cache=True, inline="always")
def two_displacement_sums(acc, a, b, pos, period, i, j):
    """``(s_0, s_1, s_2, t_0, t_1, t_2) += (a r_ij, b r_ij)``: two sums of the pair's
    displacement ``r_ij = r_j - r_i`` with their own factors (components beyond ``dim``
    stay 0), each component added to both before the next is taken."""
    s0, s1, s2, t0, t1, t2 = acc
    dim = pos.shape[1]
    dx = component(pos, i, j, 0, period)
    s0 += a * dx
    t0 += b * dx
    if dim > 1:
        dx = component(pos, i, j, 1, period)
        s1 += a * dx
        t1 += b * dx
    if dim > 2:
        dx = component(pos, i, j, 2, period)
        s2 += a * dx
        t2 += b * dx
    return s0, s1, s2, t0, t1, t2


@nb.njit(cache=True, inline="always")
def store(out, i, acc, scale):
    """``out[i, d] = scale * acc[d]`` for ``d < out.shape[1]`` (``acc`` a 3-tuple)."""
    dim = out.shape[1]
    out[i, 0] = scale * acc[0]
    if dim > 1:
        out[i, 1] = scale * acc[1]
    if dim > 2:
        out[i, 2] = scale * acc[2]
