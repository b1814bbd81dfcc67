"""Kernels of the sub-particle-scale (SPS) turbulence closure (Gotoh et al. eqs. 12, 17-22).

Three passes, all with the MPS gradient model of eq. (22),
``<d phi/d x_m>_i = (d/n0) sum_j (phi_j - phi_i) (x_m,j - x_m,i) / |r_ij|^2 w(|r_ij|; re)``:

1. :func:`velocity_gradient` ``g_lm = <du_l/dx_m>`` at every particle that needs a stress;
2. :func:`sps_stress` the Smagorinsky closure, particle by particle;
3. :func:`stress_divergence` ``F_l = d tau_lm / d x_m``.

:func:`shepard_fill` carries the stress from the fluid onto wall and dummy
particles (see :mod:`mpsflow.physics.sps` for why).

Conventions as in :mod:`mpsflow.kernels.operators`: arrays and numbers only, any
``dim``, CSR neighbours, ``period`` for the minimum image, masks ``active_i`` /
``source_j``, outputs passed in and fully overwritten.  A particle without
contributing neighbours gets zeros.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from . import U
from .operators import displacement, weight


@nb.njit(cache=True, parallel=True)
def velocity_gradient(pos, vel, offsets, indices, re, n0, period, active_i, source_j, out):
    """Velocity gradient tensor (eq. 22) at the particles with ``active_i``.

    ``out[i, l, m] = <du_l/dx_m>_i = (d/n0) sum_j (u_l,j - u_l,i) (x_m,j - x_m,i)
    / |r_ij|^2 w(|r_ij|; re)`` over the neighbours with ``source_j``.  ``pos`` and
    ``vel`` are ``(N, d)`` (m, m/s); ``out`` is ``(N, d, d)`` (1/s), inactive rows zero.
    """
    n, dim = pos.shape
    coef = dim / n0
    re2 = re * re
    for i in nb.prange(n):
        for a in range(dim):
            for b in range(dim):
                out[i, a, b] = 0.0
        if not active_i[i]:
            continue
        dx = np.empty(dim)
        for k in range(U(offsets[i]), U(offsets[i + 1])):
            j = indices[k]
            if not source_j[j]:
                continue
            r2 = displacement(pos, i, j, period, dx)
            if r2 >= re2:  # pairs in the list's skin: skip the square root
                continue
            w = weight(np.sqrt(r2), re)
            if w == 0.0:
                continue
            f = coef * w / r2
            for a in range(dim):
                du = f * (vel[j, a] - vel[i, a])
                for b in range(dim):
                    out[i, a, b] += du * dx[b]


@nb.njit(cache=True, parallel=True)
def sps_stress(grad, active_i, cs, cv, ce, delta, tau_out, nu_t_out, k_out):
    """Smagorinsky closure from the velocity gradient ``g = grad[i]`` (``(N, d, d)``, 1/s).

    - ``S_lm = (g_lm + g_ml)/2``, production ``Pr = 2 S_lm S_lm`` (eq. 21, any ``d``),
    - eddy viscosity ``nu_t = (cs delta)^2 Pr^(1/2)`` (eq. 19, m^2/s),
    - SPS kinetic energy ``k = (cv/ce) delta^2 Pr`` (eq. 20, m^2/s^2),
    - SPS stress per unit mass ``tau_lm = nu_t (g_lm + g_ml) - (2/3) k delta_lm``
      (eq. 12, m^2/s^2) into ``tau_out`` ``(N, d, d)``.

    ``delta`` is the filter width (m).  Inactive particles get zeros everywhere.
    """
    n = grad.shape[0]
    dim = grad.shape[1]
    c_nu = (cs * delta) ** 2
    c_k = cv / ce * delta * delta
    for i in nb.prange(n):
        if not active_i[i]:
            nu_t_out[i] = 0.0
            k_out[i] = 0.0
            for a in range(dim):
                for b in range(dim):
                    tau_out[i, a, b] = 0.0
            continue
        pr = 0.0
        for a in range(dim):
            for b in range(dim):
                s = 0.5 * (grad[i, a, b] + grad[i, b, a])
                pr += 2.0 * s * s
        nu_t = c_nu * np.sqrt(pr)
        k = c_k * pr
        nu_t_out[i] = nu_t
        k_out[i] = k
        for a in range(dim):
            for b in range(dim):
                tau_out[i, a, b] = nu_t * (grad[i, a, b] + grad[i, b, a])
            tau_out[i, a, a] -= 2.0 / 3.0 * k


@nb.njit(cache=True, parallel=True)
def stress_divergence(pos, tau, offsets, indices, re, n0, period, active_i, source_j,
                      conservative, out):
    """Divergence of a per-particle tensor, ``F_l = d tau_lm / d x_m`` (eqs. 17-18).

    ``F_l,i = (d/n0) sum_j (tau_lm,j -+ tau_lm,i) (x_m,j - x_m,i) / |r_ij|^2 w(|r_ij|; re)``
    over the neighbours with ``source_j``:

    - ``conservative=False``: ``tau_j - tau_i``, eq. (22) applied to each component;
      exact for a linear stress on a lattice, zero for a constant one on any cloud.
    - ``conservative=True``: ``tau_j + tau_i``.  The pair terms are then equal and
      opposite (``w`` symmetric, ``r_ij = -r_ji``, one ``n0``), so the force adds no
      momentum on any cloud.  On a lattice interior it equals the other form, since
      ``sum_j r_ij w / r^2 = 0`` there.

    ``tau`` is ``(N, d, d)`` (m^2/s^2); ``out`` is ``(N, d)`` (m/s^2), inactive rows zero.
    """
    n, dim = pos.shape
    coef = dim / n0
    re2 = re * re
    sign = 1.0 if conservative else -1.0
    for i in nb.prange(n):
        for a in range(dim):
            out[i, a] = 0.0
        if not active_i[i]:
            continue
        dx = np.empty(dim)
        for k in range(U(offsets[i]), U(offsets[i + 1])):
            j = indices[k]
            if not source_j[j]:
                continue
            r2 = displacement(pos, i, j, period, dx)
            if r2 >= re2:  # pairs in the list's skin: skip the square root
                continue
            w = weight(np.sqrt(r2), re)
            if w == 0.0:
                continue
            f = coef * w / r2
            for a in range(dim):
                s = 0.0
                for b in range(dim):
                    s += (tau[j, a, b] + sign * tau[i, a, b]) * dx[b]
                out[i, a] += f * s


@nb.njit(cache=True, parallel=True)
def shepard_fill(pos, values, offsets, indices, re, period, active_i, source_j):
    """Overwrite, in place, the rows ``values[i]`` of the particles with ``active_i``
    by the weighted mean of their ``source_j`` neighbours (Shepard interpolation):

    ``values[i] = sum_j w(|r_ij|; re) values[j] / sum_j w(|r_ij|; re)``, zero if no
    source lies within ``re``.  ``values`` is ``(N, c)`` (a tensor field reshaped to
    rows); rows without ``active_i`` are left as they are.  No particle may be both
    active and a source, so the result does not depend on the order of evaluation.
    """
    n, dim = pos.shape
    nc = values.shape[1]
    re2 = re * re
    for i in nb.prange(n):
        if not active_i[i]:
            continue
        dx = np.empty(dim)
        acc = np.zeros(nc)
        total = 0.0
        for k in range(U(offsets[i]), U(offsets[i + 1])):
            j = indices[k]
            if not source_j[j]:
                continue
            r2 = displacement(pos, i, j, period, dx)
            if r2 >= re2:  # pairs in the list's skin: skip the square root
                continue
            w = weight(np.sqrt(r2), re)
            if w == 0.0:
                continue
            total += w
            for c in range(nc):
                acc[c] += w * values[j, c]
        scale = 1.0 / total if total > 0.0 else 0.0
        for c in range(nc):
            values[i, c] = acc[c] * scale
