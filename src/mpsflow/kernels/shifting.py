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

Kernels take arrays and numbers only and use the CSR neighbour lists of
:mod:`mpsflow.neighbors` with the minimum image in periodic directions; its NumPy twin
is :mod:`mpsflow.kernels.shifting_reference`.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from . import U


@nb.njit(cache=True, parallel=True)
def shifting_displacement(pos, vel, offsets, indices, re, re_normal, n0, period, active_i,
                          source_j, surface_i, coef, limit, out):
    """The shift ``dr_i`` at the particles with ``active_i`` (``out`` is ``(N, dim)``,
    zero elsewhere); ``source_j`` are the neighbours that enter the concentration,
    ``surface_i`` the particles that shift only tangentially."""
    n, dim = pos.shape
    scale = dim / n0
    re2 = re * re
    rn2 = re_normal * re_normal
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
        g = np.zeros(dim)
        m = np.zeros(dim)
        dx = np.zeros(dim)
        for k in range(U(offsets[i]), U(offsets[i + 1])):
            j = indices[k]
            if j == i or not source_j[j]:
                continue
            r2 = 0.0
            for d in range(dim):
                x = pos[j, d] - pos[i, d]
                if period[d] > 0.0:
                    x -= period[d] * np.round(x / period[d])
                dx[d] = x
                r2 += x * x
            if r2 <= 0.0:
                continue
            r = np.sqrt(r2)
            if r2 <= re2:
                w = (re / r - 1.0) / r2
                for d in range(dim):
                    g[d] += dx[d] * w
            if r2 <= rn2:
                w = (re_normal / r - 1.0) / r2
                for d in range(dim):
                    m[d] += dx[d] * w
        amount = -coef * np.sqrt(speed2) * scale
        for d in range(dim):
            g[d] *= amount
        if surface_i[i]:
            mm = 0.0
            for d in range(dim):
                mm += m[d] * m[d]
            if mm > 0.0:
                gm = 0.0
                for d in range(dim):
                    gm += g[d] * m[d]
                for d in range(dim):
                    g[d] -= gm * m[d] / mm
        length2 = 0.0
        for d in range(dim):
            length2 += g[d] * g[d]
        factor = 1.0
        if length2 > limit * limit:
            factor = limit / np.sqrt(length2)
        for d in range(dim):
            out[i, d] = g[d] * factor
