"""MPS particle-interaction operators (Koshizuka & Oka 1996; Gotoh et al. eqs. 3-8, 22).

All kernels take arrays and numbers only (no module globals), work for any
dimension ``dim = pos.shape[1]`` (at most 3) and loop over the CSR neighbour list of
:mod:`mpsflow.neighbors` with :mod:`mpsflow.kernels.pairs`: each kernel is a pair term
and what it does with the sums.  Notation: ``r_ij = r_j - r_i``, ``w(r; re) = re/r - 1``
for ``0 < r <= re``.  Positions are in m, radii in m.

Masks select particles: ``active_i`` says at which particles an operator is
evaluated, ``source_j`` which neighbours contribute (dummy wall particles, for
instance, only complete the number density).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from .pairs import (
    component,
    each_candidate,
    each_pair,
    each_within,
    pair_weight,
    scalar_sums,
    store,
    two_displacement_sums,
    vector_difference,
    weight,
)


@nb.njit(cache=True, inline="always")
def _density_term(acc, data, pos, period, i, j, r2, w):
    return acc + pair_weight(r2, data[0], data[1])  # 0 outside, no branch


@nb.njit(cache=True, parallel=True)
def number_density(pos, offsets, indices, re, period, out):
    """``n_i = sum_{j != i} w(|r_ij|; re)`` over every neighbour (eq. 8); ``out`` ``(N,)``."""
    data = (re, re * re)
    for i in nb.prange(pos.shape[0]):
        out[i] = each_candidate(_density_term, 0.0, data, pos, offsets, indices, i, period,
                                None)


@nb.njit(cache=True, inline="always")
def _gradient_term(acc, data, pos, period, i, j, r2, w):
    """``g += (phi_j - phi_i) v_ij``, ``v += v_ij`` with ``v_ij = r_ij w / r^2``, and the
    minimum of ``phi``; ``data = (phi, phi_i)``."""
    g0, g1, g2, v0, v1, v2, phi_hat = acc
    phi_j = data[0][j]
    if phi_j < phi_hat:
        phi_hat = phi_j
    f = w / r2
    g0, g1, g2, v0, v1, v2 = two_displacement_sums((g0, g1, g2, v0, v1, v2),
                                                   f * (phi_j - data[1]), f, pos, period, i, j)
    return g0, g1, g2, v0, v1, v2, phi_hat


@nb.njit(cache=True, parallel=True)
def scalar_gradient(pos, phi, offsets, indices, re, n0, period, active_i, source_j,
                    use_minimum, out):
    """Gradient of a scalar (eq. 3, 22) at the particles with ``active_i``.

    ``<grad phi>_i = (d/n0) sum_j (phi_j - phi_hat_i) r_ij / |r_ij|^2 w(|r_ij|; re)``
    with ``phi_hat_i = phi_i`` (the paper) or, with ``use_minimum``, the minimum of
    ``phi`` over ``i`` and its contributing neighbours within ``re`` (Koshizuka,
    Nobe & Oka 1998), which keeps the pressure force between close particles
    repulsive.  ``out`` is ``(N, dim)`` (units of ``phi`` per m); inactive rows are set
    to zero.

    One pass over the neighbours: the sum is split as ``sum_j (phi_j - phi_i) v_ij -
    (phi_hat_i - phi_i) sum_j v_ij`` with ``v_ij = r_ij w / |r_ij|^2``, so the minimum
    need not be known first (and no large values cancel).
    """
    n, dim = pos.shape
    coef = dim / n0
    for i in nb.prange(n):
        for d in range(dim):
            out[i, d] = 0.0
        if not active_i[i]:
            continue
        g0, g1, g2, v0, v1, v2, phi_hat = each_within(
            _gradient_term, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, phi[i]), (phi, phi[i]), pos,
            offsets, indices, i, period, re, source_j)
        shift = phi_hat - phi[i] if use_minimum else 0.0
        store(out, i, (g0 - shift * v0, g1 - shift * v1, g2 - shift * v2), coef)


@nb.njit(cache=True, parallel=True)
def vector_laplacian(pos, u, offsets, indices, re, n0, lambda0, period, active_i,
                     source_j, out, table=None):
    """Laplacian of a vector field (eq. 4) at the particles with ``active_i``.

    ``<lap u>_i = (2d/(lambda0 n0)) sum_j (u_j - u_i) w(|r_ij|; re)``; ``u`` and ``out``
    are ``(N, dim)``, inactive rows zero.  ``table`` as in :func:`scalar_laplacian`.
    """
    n, dim = pos.shape
    coef = 2.0 * dim / (lambda0 * n0)
    data = (u,)
    for i in nb.prange(n):
        for d in range(dim):
            out[i, d] = 0.0
        if not active_i[i]:
            continue
        acc = each_pair(vector_difference, (0.0, 0.0, 0.0), data, pos, offsets, indices, i,
                        period, re, source_j, table)
        store(out, i, acc, coef)


@nb.njit(cache=True, inline="always")
def _scalar_difference(acc, data, pos, period, i, j, r2, w):
    return acc + (data[0][j] - data[0][i]) * w


def scalar_laplacian(pos, phi, offsets, indices, re, n0, lambda0, period, active_i,
                     source_j, out, table=None):
    """Laplacian of a scalar field (eq. 4); ``phi`` and ``out`` are ``(N,)``, inactive
    entries zero.  ``table``: a pair table of the list at ``re``
    (:func:`~mpsflow.kernels.pairs.tabulate`), the same bits without the distances."""
    scalar_sums(_scalar_difference, (phi,), 2.0 * pos.shape[1] / (lambda0 * n0), pos,
                offsets, indices, re, period, active_i, source_j, out, table)


@nb.njit(cache=True, inline="always")
def _collision_term(acc, data, pos, period, i, j, r2, w):
    """The velocity change of ``i`` from an approaching ``j``."""
    dim = pos.shape[1]
    r = np.sqrt(r2)
    approach = 0.0
    for d in range(dim):
        approach += (data[0][i, d] - data[0][j, d]) * component(pos, i, j, d, period) / r
    if approach <= 0.0:
        return acc
    mi = data[1][i]
    mj = data[1][j]
    impulse = (1.0 + data[2]) * approach * mi * mj / (mi + mj)
    a0, a1, a2 = acc
    a0 -= impulse / mi * component(pos, i, j, 0, period) / r
    if dim > 1:
        a1 -= impulse / mi * component(pos, i, j, 1, period) / r
    if dim > 2:
        a2 -= impulse / mi * component(pos, i, j, 2, period) / r
    return a0, a1, a2


@nb.njit(cache=True, parallel=True)
def collision(pos, vel, offsets, indices, period, moving, solid, distance, restitution,
              mass, new_vel):
    """Collision correction for pairs closer than ``distance`` (MPS textbook).

    Approaching pairs (``(u_i - u_j) . r_ij / |r_ij| > 0``) exchange the normal momentum
    an inelastic collision with ``restitution`` would: ``u_i -= (1 + e) v_n m_j / (m_i +
    m_j) r_ij / |r_ij|``.  ``moving`` particles are corrected, ``solid`` ones (walls)
    act with the velocity they carry.  ``mass`` is per particle (kg); ``vel`` and
    ``new_vel`` are ``(N, dim)`` (m/s).  Jacobi-style: ``new_vel`` is computed from the
    old ``vel``; rows of particles that are not ``moving`` are copies of ``vel``.
    """
    n, dim = pos.shape
    data = (vel, mass, restitution)
    for i in nb.prange(n):
        for d in range(dim):
            new_vel[i, d] = vel[i, d]
        if not moving[i]:
            continue
        start = (vel[i, 0], vel[i, 1] if dim > 1 else 0.0, vel[i, 2] if dim > 2 else 0.0)
        acc = each_within(_collision_term, start, data, pos, offsets, indices, i, period,
                          distance, (moving, solid))
        store(new_vel, i, acc, 1.0)


def lattice_reference(dim: int, re: float, d0: float = 1.0) -> tuple[float, float]:
    """``(n0, lambda0)`` of an interior particle of the square/cubic lattice.

    ``n0 = sum_j w(r_j; re)`` and ``lambda0 = sum_j w r_j^2 / sum_j w`` (eq. 5) over
    the lattice points ``d0 * (k_1, ..., k_dim) != 0`` within ``re``.
    """
    m = int(np.ceil(re / d0)) + 1
    axes = [np.arange(-m, m + 1) * d0] * dim
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, dim)
    r = np.sqrt((grid * grid).sum(axis=1))
    r = r[(r > 0) & (r <= re)]
    w = re / r - 1.0
    n0 = float(w.sum())
    return n0, float((w * r * r).sum() / n0)


@nb.njit(cache=True, inline="always")
def _divergence_term(acc, data, pos, period, i, j, r2, w):
    dot = 0.0
    for d in range(pos.shape[1]):
        dot += (data[0][j, d] - data[0][i, d]) * component(pos, i, j, d, period)
    return acc + dot * w / r2


def vector_divergence(pos, u, offsets, indices, re, n0, period, active_i, source_j, out,
                      table=None):
    """Divergence of a vector field at the particles with ``active_i``.

    ``<div u>_i = (d/n0) sum_j (u_j - u_i) . r_ij / |r_ij|^2 w(|r_ij|; re)`` (the
    trace of the gradient of eq. 22); ``u`` is ``(N, dim)`` (m/s), ``out`` ``(N,)``
    (1/s), inactive entries zero.  ``table`` as in :func:`scalar_laplacian`.
    """
    scalar_sums(_divergence_term, (u,), pos.shape[1] / n0, pos, offsets, indices, re,
                period, active_i, source_j, out, table)


@nb.njit(cache=True, inline="always")
def _minimum_term(acc, data, pos, period, i, j, r2, w):
    phi_j = data[0][j]
    return phi_j if phi_j < acc else acc


@nb.njit(cache=True, inline="always")
def _stabilized_term(acc, data, pos, period, i, j, r2, w):
    """The corrected difference (``g``, ``m``) of a ``source_j`` neighbour and the
    repulsion (``s``) of a ``stabilizer_j`` one; the repulsion's weight (a root and a
    division) only for pairs that can be inside its radius (``r2`` below ``data[6]``,
    its square and a little more): the others would add 0, which leaves the sums as they
    are."""
    coef, re_stabilizer, phi_hat = data[3], data[4], data[5]
    dim = pos.shape[1]
    (g0, g1, g2, s0, s1, s2,
     m00, m01, m02, m10, m11, m12, m20, m21, m22) = acc
    x0 = component(pos, i, j, 0, period)
    x1 = component(pos, i, j, 1, period) if dim > 1 else 0.0
    x2 = component(pos, i, j, 2, period) if dim > 2 else 0.0
    if data[2][j] and r2 < data[6]:
        fs = coef * (data[0][i] - phi_hat) * weight(np.sqrt(r2), re_stabilizer) / r2
        s0 += fs * x0
        s1 += fs * x1
        s2 += fs * x2
    if data[1][j]:
        f = coef * w / r2
        df = f * (data[0][j] - data[0][i])
        g0 += df * x0
        g1 += df * x1
        g2 += df * x2
        m00 += f * x0 * x0
        m01 += f * x0 * x1
        m02 += f * x0 * x2
        m10 += f * x1 * x0
        m11 += f * x1 * x1
        m12 += f * x1 * x2
        m20 += f * x2 * x0
        m21 += f * x2 * x1
        m22 += f * x2 * x2
    return (g0, g1, g2, s0, s1, s2, m00, m01, m02, m10, m11, m12, m20, m21, m22)


@nb.njit(cache=True, parallel=True)
def stabilized_gradient(pos, phi, offsets, indices, re, n0, period, active_i, source_j,
                        stabilizer_j, minimum_j, re_stabilizer, min_eigenvalue, out,
                        table=None):
    """Corrected gradient plus the minimum-pressure repulsion restricted to close pairs.

    ``<grad phi>_i = C_i (d/n0) sum_j (phi_j - phi_i) r_ij/|r_ij|^2 w(|r_ij|; re)
    + (d/n0) sum_j (phi_i - phi_hat_i) r_ij/|r_ij|^2 w(|r_ij|; re_stabilizer)``

    The first term is exact for linear fields on any cloud: ``C_i`` is the inverse of
    ``M_i = (d/n0) sum_j w r_ij r_ij^T/|r_ij|^2`` (``I`` on a full lattice, about ``I/2``
    at a flat free surface), applied only where the smallest eigenvalue of ``M_i`` is at
    least ``min_eigenvalue``; elsewhere (sparse or one-sided neighbourhoods, where the
    inverse would amplify noise) the plain sum is kept.  The
    second is the Koshizuka, Nobe & Oka (1998) repulsion (``phi_hat_i`` the minimum
    over ``i`` and its neighbours within ``re``) acting only on pairs closer than
    ``re_stabilizer``: with ``re_stabilizer = d0`` it vanishes on a lattice at rest,
    so a hydrostatic pressure puts no compressive preload on the pairs (which makes
    the square lattice shear-unstable).  ``source_j`` selects the neighbours of the
    first term, ``stabilizer_j`` those of the second, ``minimum_j`` those of the minimum
    (``stabilizer_j`` itself, or fewer: without the free surface, whose ``p = 0`` would
    otherwise preload the pairs below it).  ``out`` is ``(N, dim)``; inactive rows are
    zero.

    The sums are kept in registers.  ``table`` as in :func:`scalar_laplacian`.
    """
    n, dim = pos.shape
    coef = dim / n0
    zeros = (0.0,) * 15
    # above this no pair is inside the repulsion's radius (a margin for the root's rounding)
    close2 = re_stabilizer * re_stabilizer * (1.0 + 1e-10)
    for i in nb.prange(n):
        for d in range(dim):
            out[i, d] = 0.0
        if not active_i[i]:
            continue
        phi_hat = each_pair(_minimum_term, phi[i], (phi,), pos, offsets, indices, i, period,
                            re, minimum_j, table)
        data = (phi, source_j, stabilizer_j, coef, re_stabilizer, phi_hat, close2)
        acc = each_pair(_stabilized_term, zeros, data, pos, offsets, indices, i, period, re,
                        (source_j, stabilizer_j), table)
        g = _corrected(acc, dim, min_eigenvalue)
        for d in range(dim):
            out[i, d] = g[d] + acc[3 + d]


@nb.njit(cache=True, inline="always")
def _corrected(acc, dim, min_eigenvalue):
    """``M^-1 g`` where the smallest eigenvalue of the symmetric ``M`` is at least
    ``min_eigenvalue``, else ``g`` (``g = acc[0:3]``, ``M = acc[6:15]`` row by row; 2D
    leaves the third row and column zero).  In closed form, no allocation: in 2D the
    eigenvalue of the 2 x 2 matrix, in 3D the trigonometric solution of the
    characteristic cubic (Smith 1961), and the solve by the adjugate."""
    g0, g1, g2 = acc[0], acc[1], acc[2]
    a, b, c = acc[6], acc[7], acc[8]
    e, f, k = acc[10], acc[11], acc[14]  # M = [[a, b, c], [b, e, f], [c, f, k]]
    if dim == 2:
        half = 0.5 * (a - e)
        smallest = 0.5 * (a + e) - np.sqrt(half * half + b * b)
        if smallest < min_eigenvalue:
            return (g0, g1, g2)
        det = a * e - b * b
        return ((e * g0 - b * g1) / det, (a * g1 - b * g0) / det, 0.0)
    off = b * b + c * c + f * f
    q = (a + e + k) / 3.0
    if off == 0.0:
        smallest = min(a, min(e, k))
    else:
        da, de, dk = a - q, e - q, k - q
        p = np.sqrt((da * da + de * de + dk * dk + 2.0 * off) / 6.0)
        # det((M - q I)/p)/2, clamped to the cosine's range against round-off
        r = (da * (de * dk - f * f) - b * (b * dk - f * c) + c * (b * f - de * c)) \
            / (2.0 * p * p * p)
        r = min(1.0, max(-1.0, r))
        smallest = q + 2.0 * p * np.cos(np.arccos(r) / 3.0 + 2.0 * np.pi / 3.0)
    if smallest < min_eigenvalue:
        return (g0, g1, g2)
    c00, c01, c02 = e * k - f * f, c * f - b * k, b * f - c * e
    c11, c12, c22 = a * k - c * c, b * c - a * f, a * e - b * b
    det = a * c00 + b * c01 + c * c02
    return ((c00 * g0 + c01 * g1 + c02 * g2) / det,
            (c01 * g0 + c11 * g1 + c12 * g2) / det,
            (c02 * g0 + c12 * g1 + c22 * g2) / det)


@nb.njit(cache=True, inline="always")
def _density_rate_term(acc, data, pos, period, i, j, r2, w):
    """``s -= (re/r^3) r_ij . u_ij``, the rate of ``w(r_ij; re)`` along the pair's motion;
    ``data = (u, re)``."""
    dot = 0.0
    for d in range(pos.shape[1]):
        dot += (data[0][j, d] - data[0][i, d]) * component(pos, i, j, d, period)
    return acc - data[1] * dot / (r2 * np.sqrt(r2))


def number_density_rate(pos, u, offsets, indices, re, period, active_i, source_j, out):
    """The rate of the number density along the velocities ``u`` (Khayyer & Gotoh 2009).

    ``(Dn/Dt)_i = sum_j dw(|r_ij|; re)/dt = -sum_j (re/|r_ij|^3) r_ij . u_ij`` with
    ``u_ij = u_j - u_i``, over the ``source_j`` neighbours within ``re``, at the
    particles with ``active_i``: the time derivative of ``n_i`` (eq. 8) for the
    particles moving with ``u``.  Positive where the particles approach.  ``u`` is
    ``(N, dim)`` (m/s), ``out`` ``(N,)`` (1/s), inactive entries zero.
    """
    scalar_sums(_density_rate_term, (u, re), 1.0, pos, offsets, indices, re, period,
                active_i, source_j, out)


@nb.njit(cache=True, inline="always")
def _wall_pressure_term(acc, data, pos, period, i, j, r2, w):
    """``(sum w, sum w (p_j - rho g . r_ij))``; ``data = (p, rho g)``."""
    lift = 0.0
    for d in range(pos.shape[1]):
        lift += data[1][d] * component(pos, i, j, d, period)
    return (acc[0] + w, acc[1] + w * (data[0][j] - lift))


@nb.njit(cache=True, parallel=True)
def hydrostatic_wall_pressure(pos, phi, offsets, indices, re, period, rho_g, active_i,
                              source_j, out):
    """The pressure of wall particles set from the fluid, hydrostatically extrapolated.

    ``p_i = sum_j w_ij (p_j - rho g . r_ij) / sum_j w_ij`` over the ``source_j``
    neighbours within ``re`` (``r_ij = r_j - r_i``, ``rho_g`` the vector ``rho g`` in
    Pa/m): the generalized wall boundary of Adami, Hu & Adams (2012) for walls at rest,
    with the MPS weight.  Exact for a hydrostatic field on any cloud.  Rows with
    ``active_i`` and no source within ``re`` get 0, inactive rows are left as they are.
    """
    n = pos.shape[0]
    data = (phi, rho_g)
    for i in nb.prange(n):
        if not active_i[i]:
            continue
        acc = each_within(_wall_pressure_term, (0.0, 0.0), data, pos, offsets, indices, i,
                          period, re, source_j)
        out[i] = acc[1] / acc[0] if acc[0] > 0.0 else 0.0



@nb.njit(cache=True, inline="always")
def _fit_difference(acc, data, pos, period, i, j, r2, w):
    """``s += (g_i . r_ij) w``; ``data = (g,)``."""
    dot = 0.0
    for d in range(pos.shape[1]):
        dot += data[0][i, d] * component(pos, i, j, d, period)
    return acc + dot * w


def linear_fit_laplacian(pos, grad, offsets, indices, re, n0, lambda0, period, active_i,
                         source_j, out):
    """The Laplacian (eq. 4) of each particle's local linear fit ``phi_i + g_i . r_ij``.

    ``out_i = (2d/(lambda0 n0)) sum_j (g_i . r_ij) w(|r_ij|; re)`` over the ``source_j``
    neighbours: zero on a full lattice, the one-sided part of :func:`scalar_laplacian`
    at a wall or a surface.  With ``g`` a gradient exact for linear fields, the two are
    equal for every linear ``phi`` on any cloud.  ``grad`` is ``(N, dim)``, ``out``
    ``(N,)``, inactive entries zero.
    """
    scalar_sums(_fit_difference, (grad,), 2.0 * pos.shape[1] / (lambda0 * n0), pos,
                offsets, indices, re, period, active_i, source_j, out)
