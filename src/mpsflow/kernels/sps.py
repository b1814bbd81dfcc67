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

from .pairs import component, each_within, store


@nb.njit(cache=True, inline="always")
def _components(pos, i, j, period):
    """``r_ij`` as a 3-tuple (0 beyond ``dim``)."""
    dim = pos.shape[1]
    return (component(pos, i, j, 0, period),
            component(pos, i, j, 1, period) if dim > 1 else 0.0,
            component(pos, i, j, 2, period) if dim > 2 else 0.0)


@nb.njit(cache=True, inline="always")
def _velocity_gradient_term(acc, data, pos, period, i, j, r2, w):
    """``g_lm += f (u_l,j - u_l,i) x_m`` with ``f = coef w / r^2``, row-major 3 x 3."""
    dim = pos.shape[1]
    x0, x1, x2 = _components(pos, i, j, period)
    f = data[1] * w / r2
    g00, g01, g02, g10, g11, g12, g20, g21, g22 = acc
    du = f * (data[0][j, 0] - data[0][i, 0])
    g00 += du * x0
    g01 += du * x1
    g02 += du * x2
    if dim > 1:
        du = f * (data[0][j, 1] - data[0][i, 1])
        g10 += du * x0
        g11 += du * x1
        g12 += du * x2
    if dim > 2:
        du = f * (data[0][j, 2] - data[0][i, 2])
        g20 += du * x0
        g21 += du * x1
        g22 += du * x2
    return g00, g01, g02, g10, g11, g12, g20, g21, g22


@nb.njit(cache=True, parallel=True)
def velocity_gradient(pos, vel, offsets, indices, re, n0, period, active_i, source_j, out):
    """Velocity gradient tensor (eq. 22) at the particles with ``active_i``.

    ``out[i, l, m] = <du_l/dx_m>_i = (d/n0) sum_j (u_l,j - u_l,i) (x_m,j - x_m,i)
    / |r_ij|^2 w(|r_ij|; re)`` over the neighbours with ``source_j``.  ``pos`` and
    ``vel`` are ``(N, d)`` (m, m/s); ``out`` is ``(N, d, d)`` (1/s), inactive rows zero.
    """
    n, dim = pos.shape
    data = (vel, dim / n0)
    for i in nb.prange(n):
        for a in range(dim):
            for b in range(dim):
                out[i, a, b] = 0.0
        if not active_i[i]:
            continue
        g = each_within(_velocity_gradient_term, (0.0,) * 9, data, pos, offsets, indices, i,
                        period, re, source_j)
        for a in range(dim):
            for b in range(dim):
                out[i, a, b] = g[3 * a + b]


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


@nb.njit(cache=True, inline="always")
def _row_dot(tau, sign, i, j, a, x0, x1, x2):
    """``sum_m (tau_am,j + sign tau_am,i) x_m``."""
    dim = tau.shape[1]
    s = 0.0
    s += (tau[j, a, 0] + sign * tau[i, a, 0]) * x0
    if dim > 1:
        s += (tau[j, a, 1] + sign * tau[i, a, 1]) * x1
    if dim > 2:
        s += (tau[j, a, 2] + sign * tau[i, a, 2]) * x2
    return s


@nb.njit(cache=True, inline="always")
def _stress_divergence_term(acc, data, pos, period, i, j, r2, w):
    sign = data[1]
    dim = pos.shape[1]
    x0, x1, x2 = _components(pos, i, j, period)
    f = data[2] * w / r2
    f0, f1, f2 = acc
    f0 += f * _row_dot(data[0], sign, i, j, 0, x0, x1, x2)
    if dim > 1:
        f1 += f * _row_dot(data[0], sign, i, j, 1, x0, x1, x2)
    if dim > 2:
        f2 += f * _row_dot(data[0], sign, i, j, 2, x0, x1, x2)
    return f0, f1, f2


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
    data = (tau, 1.0 if conservative else -1.0, dim / n0)
    for i in nb.prange(n):
        for a in range(dim):
            out[i, a] = 0.0
        if not active_i[i]:
            continue
        acc = each_within(_stress_divergence_term, (0.0, 0.0, 0.0), data, pos, offsets,
                          indices, i, period, re, source_j)
        store(out, i, acc, 1.0)


@nb.njit(cache=True, inline="always")
def _shepard_term(acc, data, pos, period, i, j, r2, w):
    """``values[i] += w values[j]`` (row ``i`` is no source, so it can hold the sum);
    returns the sum of the weights."""
    for c in range(data[0].shape[1]):
        data[0][i, c] += w * data[0][j, c]
    return acc + w


@nb.njit(cache=True, parallel=True)
def shepard_fill(pos, values, offsets, indices, re, period, active_i, source_j):
    """Overwrite, in place, the rows ``values[i]`` of the particles with ``active_i``
    by the weighted mean of their ``source_j`` neighbours (Shepard interpolation):

    ``values[i] = sum_j w(|r_ij|; re) values[j] / sum_j w(|r_ij|; re)``, zero if no
    source lies within ``re``.  ``values`` is ``(N, c)`` (a tensor field reshaped to
    rows); rows without ``active_i`` are left as they are.  No particle may be both
    active and a source, so the result does not depend on the order of evaluation.
    """
    data = (values,)
    for i in nb.prange(pos.shape[0]):
        if not active_i[i]:
            continue
        for c in range(values.shape[1]):
            values[i, c] = 0.0
        total = each_within(_shepard_term, 0.0, data, pos, offsets, indices, i, period, re,
                            source_j)
        scale = 1.0 / total if total > 0.0 else 0.0
        for c in range(values.shape[1]):
            values[i, c] *= scale
