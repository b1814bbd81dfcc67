"""Particle shifting: the Fickian displacement of Lind, Xu, Stansby & Rogers (2012).

``dr_i = -D_i <grad C>_i``, ``D_i = coef |u_i|`` (``coef = A d0 dt``), with the
concentration gradient in the MPS form of the gradient of a field of ones,

    <grad C>_i = (d/n0) sum_j r_ij / |r_ij|^2 w(|r_ij|; re),      r_ij = r_j - r_i,

which points towards the crowded side (zero on a full lattice), so the shift moves a
particle from crowded to sparse regions.  At a free-surface particle the shift keeps
only its part tangential to the surface (as in the optimised shifting of Khayyer,
Gotoh & Shimizu 2017): ``dr <- (I - n n^T) dr`` with the outward normal
``n = -m/|m|``, ``m = sum_j r_ij/|r_ij|^2 w(|r_ij|; re_normal)`` taken over the wider
radius ``re_normal``, so that the surface does not move along its normal.  The length
of the shift is capped at ``limit``.

The kernel is a pair term on :mod:`mpsflow.kernels.pairs` (one loop over the
neighbours within the larger radius gives both sums); its NumPy twin is
:func:`mpsflow.kernels.reference.shifting_displacement`.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from .pairs import each_within, store, two_displacement_sums


@nb.njit(cache=True, inline="always")
def _shift_term(acc, data, pos, period, i, j, r2, w):
    """``g += r_ij (re/r - 1)/r^2`` within ``re`` and ``m += r_ij (re_n/r - 1)/r^2``
    within ``re_n``; ``data = (re, re_n)``, the loop's radius the larger of the two."""
    r = np.sqrt(r2)
    fg = (data[0] / r - 1.0) / r2 if r2 <= data[0] * data[0] else 0.0
    fm = (data[1] / r - 1.0) / r2 if r2 <= data[1] * data[1] else 0.0
    return two_displacement_sums(acc, fg, fm, pos, period, i, j)


@nb.njit(cache=True, parallel=True)
def shifting_displacement(pos, vel, offsets, indices, re, re_normal, n0, period, active_i,
                          source_j, surface_i, coef, limit, out):
    """The shift ``dr_i`` at the particles with ``active_i`` (``out`` is ``(N, dim)``,
    zero elsewhere); ``source_j`` are the neighbours that enter the concentration,
    ``surface_i`` the particles that shift only tangentially."""
    n, dim = pos.shape
    scale = dim / n0
    data = (re, re_normal)
    reach = max(re, re_normal)
    for i in nb.prange(n):
        for d in range(dim):
            out[i, d] = 0.0
        if not active_i[i]:
            continue
        speed2 = 0.0
        for d in range(dim):
            speed2 += vel[i, d] * vel[i, d]
        if speed2 == 0.0:
            continue
        g0, g1, g2, m0, m1, m2 = each_within(_shift_term, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
                                             data, pos, offsets, indices, i, period, reach,
                                             source_j)
        amount = -coef * np.sqrt(speed2) * scale
        g0 *= amount
        g1 *= amount
        g2 *= amount
        if surface_i[i]:
            mm = m0 * m0 + m1 * m1 + m2 * m2
            if mm > 0.0:
                gm = (g0 * m0 + g1 * m1 + g2 * m2) / mm
                g0 -= gm * m0
                g1 -= gm * m1
                g2 -= gm * m2
        length2 = g0 * g0 + g1 * g1 + g2 * g2
        factor = 1.0
        if length2 > limit * limit:
            factor = limit / np.sqrt(length2)
        store(out, i, (g0, g1, g2), factor)
