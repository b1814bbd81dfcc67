"""MPS particle-interaction operators (Koshizuka & Oka 1996; Gotoh et al. eqs. 3-8, 22).

All kernels take arrays and numbers only (no module globals), work for any
dimension ``dim = pos.shape[1]`` and use the CSR neighbour list of
:mod:`mpsflow.neighbors`.  Notation: ``r_ij = r_j - r_i``, ``w(r; re) = re/r - 1``
for ``0 < r <= re``.

Masks select particles: ``active_i`` says at which particles an operator is
evaluated, ``source_j`` which neighbours contribute (dummy wall particles, for
instance, only complete the number density).
"""

from __future__ import annotations

import numba as nb
import numpy as np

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
    as in :func:`weight` where ``0 < r2 <= re2``, else 0, chosen by a select, not a
    branch.

    Which candidates of a neighbour list lie inside the radius follows no pattern once
    the particles have left their initial lattice, and a branch on it is mispredicted
    for a good share of them: in a 20k-particle dam break at ``T = 2.9`` the number
    density took 2.07 ms with the branch and 1.01 ms with the select (0.81 and 1.10 ms
    on the lattice of the first steps, where the branch is always predicted right;
    docs/performance-history.md).
    Adding ``0.0`` leaves a sum that started at ``+0.0`` unchanged, so the results are
    the same to the bit."""
    q = r2 if r2 > 0.0 else 4.0 * re2  # a coincident pair is outside
    w = re / np.sqrt(q) - 1.0
    return w if q <= re2 else 0.0


@nb.njit(cache=True, inline="always")
def displacement(pos, i, j, period, out):
    """``out = r_j - r_i`` with the minimum image in periodic directions; returns |r|^2."""
    r2 = 0.0
    for d in range(pos.shape[1]):
        dx = pos[j, d] - pos[i, d]
        if period[d] > 0.0:
            dx -= period[d] * np.round(dx / period[d])
        out[d] = dx
        r2 += dx * dx
    return r2


@nb.njit(cache=True, inline="always")
def component(pos, i, j, d, period):
    """Component ``d`` of ``r_j - r_i`` with the minimum image (no work array: the
    kernels below recompute it rather than allocate one per particle)."""
    dx = pos[j, d] - pos[i, d]
    if period[d] > 0.0:
        dx -= period[d] * np.round(dx / period[d])
    return dx


@nb.njit(cache=True, inline="always")
def distance_sq(pos, i, j, period):
    """``|r_j - r_i|^2`` with the minimum image.

    Without periodic directions, 2D and 3D take a branch of their own with the
    components written out: the test is the same for every pair of a kernel's loop, so
    the compiler moves it out of the loop, and the loop over the dimensions is gone.
    That makes neighbour loops up to four times faster (the pressure matrix's row
    count at 20k particles: 5.3 ms to 1.3 ms).  The sum is formed in the same order,
    so the results are the same to the bit."""
    dim = pos.shape[1]
    if dim == 2 and period[0] == 0.0 and period[1] == 0.0:
        dx = pos[j, 0] - pos[i, 0]
        dy = pos[j, 1] - pos[i, 1]
        return dx * dx + dy * dy
    if dim == 3 and period[0] == 0.0 and period[1] == 0.0 and period[2] == 0.0:
        dx = pos[j, 0] - pos[i, 0]
        dy = pos[j, 1] - pos[i, 1]
        dz = pos[j, 2] - pos[i, 2]
        return dx * dx + dy * dy + dz * dz
    r2 = 0.0
    for d in range(dim):
        dx = component(pos, i, j, d, period)
        r2 += dx * dx
    return r2


@nb.njit(cache=True, parallel=True)
def number_density(pos, offsets, indices, re, period, out):
    """``n_i = sum_{j != i} w(|r_ij|; re)`` over every neighbour (eq. 8)."""
    n = pos.shape[0]
    re2 = re * re
    for i in nb.prange(n):
        s = 0.0
        for k in range(U(offsets[i]), U(offsets[i + 1])):
            r2 = distance_sq(pos, i, indices[k], period)
            s += pair_weight(r2, re, re2)  # branch-free, the same terms as ``if inside``
        out[i] = s


@nb.njit(cache=True, parallel=True)
def scalar_gradient(pos, phi, offsets, indices, re, n0, period, active_i, source_j,
                    use_minimum, out):
    """Gradient of a scalar (eq. 3, 22) at the particles with ``active_i``.

    ``<grad phi>_i = (d/n0) sum_j (phi_j - phi_hat_i) r_ij / |r_ij|^2 w(|r_ij|; re)``
    with ``phi_hat_i = phi_i`` (the paper) or, with ``use_minimum``, the minimum of
    ``phi`` over ``i`` and its contributing neighbours within ``re`` (Koshizuka,
    Nobe & Oka 1998), which keeps the pressure force between close particles
    repulsive.  ``out`` is ``(N, dim)``; inactive rows are set to zero.

    One pass over the neighbours: the sum is split as ``sum_j (phi_j - phi_i) v_ij -
    (phi_hat_i - phi_i) sum_j v_ij`` with ``v_ij = r_ij w / |r_ij|^2``, so the minimum
    need not be known first (and no large values cancel).
    """
    n, dim = pos.shape
    coef = dim / n0
    re2 = re * re
    for i in nb.prange(n):
        for d in range(dim):
            out[i, d] = 0.0
        if not active_i[i]:
            continue
        # the sums in registers, one per direction (dim <= 3)
        g0 = 0.0
        g1 = 0.0
        g2 = 0.0
        v0 = 0.0
        v1 = 0.0
        v2 = 0.0
        phi_i = phi[i]
        phi_hat = phi_i
        for k in range(U(offsets[i]), U(offsets[i + 1])):
            j = indices[k]
            if not source_j[j]:
                continue
            r2 = distance_sq(pos, i, j, period)
            if r2 > re2 or r2 <= 0.0:
                continue
            w = re / np.sqrt(r2) - 1.0
            if w <= 0.0:
                continue
            if phi[j] < phi_hat:
                phi_hat = phi[j]
            f = w / r2
            fd = f * (phi[j] - phi_i)
            dx = component(pos, i, j, 0, period)
            g0 += fd * dx
            v0 += f * dx
            if dim > 1:
                dx = component(pos, i, j, 1, period)
                g1 += fd * dx
                v1 += f * dx
            if dim > 2:
                dx = component(pos, i, j, 2, period)
                g2 += fd * dx
                v2 += f * dx
        shift = phi_hat - phi_i if use_minimum else 0.0
        out[i, 0] = coef * (g0 - shift * v0)
        if dim > 1:
            out[i, 1] = coef * (g1 - shift * v1)
        if dim > 2:
            out[i, 2] = coef * (g2 - shift * v2)


@nb.njit(cache=True, parallel=True)
def vector_laplacian(pos, u, offsets, indices, re, n0, lambda0, period, active_i,
                     source_j, out):
    """Laplacian of a vector field (eq. 4) at the particles with ``active_i``.

    ``<lap u>_i = (2d/(lambda0 n0)) sum_j (u_j - u_i) w(|r_ij|; re)``; ``out`` is
    ``(N, dim)``, inactive rows zero.
    """
    n, dim = pos.shape
    coef = 2.0 * dim / (lambda0 * n0)
    re2 = re * re
    for i in nb.prange(n):
        for d in range(dim):
            out[i, d] = 0.0
        if not active_i[i]:
            continue
        for k in range(U(offsets[i]), U(offsets[i + 1])):
            j = indices[k]
            if not source_j[j]:
                continue
            r2 = distance_sq(pos, i, j, period)
            if r2 > re2 or r2 <= 0.0:
                continue
            w = re / np.sqrt(r2) - 1.0
            for d in range(dim):
                out[i, d] += (u[j, d] - u[i, d]) * w
        for d in range(dim):
            out[i, d] *= coef


@nb.njit(cache=True, parallel=True)
def scalar_laplacian(pos, phi, offsets, indices, re, n0, lambda0, period, active_i,
                     source_j, out):
    """Laplacian of a scalar field (eq. 4); ``out`` is ``(N,)``, inactive entries zero."""
    n, dim = pos.shape
    coef = 2.0 * dim / (lambda0 * n0)
    for i in nb.prange(n):
        out[i] = 0.0
        if not active_i[i]:
            continue
        s = 0.0
        for k in range(U(offsets[i]), U(offsets[i + 1])):
            j = indices[k]
            if not source_j[j]:
                continue
            s += (phi[j] - phi[i]) * weight(np.sqrt(distance_sq(pos, i, j, period)), re)
        out[i] = coef * s


@nb.njit(cache=True, parallel=True)
def collision(pos, vel, offsets, indices, period, moving, solid, distance, restitution,
              mass, new_vel):
    """Collision correction for pairs closer than ``distance`` (MPS textbook).

    Approaching pairs exchange the normal momentum an inelastic collision with
    ``restitution`` would; ``moving`` particles are corrected, ``solid`` ones
    (walls) act with the velocity they carry.  ``mass`` is per particle.
    Jacobi-style: ``new_vel`` is computed from the old ``vel``.
    """
    n, dim = pos.shape
    d2 = distance * distance
    for i in nb.prange(n):
        for d in range(dim):
            new_vel[i, d] = vel[i, d]
        if not moving[i]:
            continue
        for k in range(U(offsets[i]), U(offsets[i + 1])):
            j = indices[k]
            if not (moving[j] or solid[j]):
                continue
            r2 = distance_sq(pos, i, j, period)
            if r2 >= d2 or r2 == 0.0:
                continue
            r = np.sqrt(r2)
            approach = 0.0
            for d in range(dim):
                approach += (vel[i, d] - vel[j, d]) * component(pos, i, j, d, period) / r
            if approach <= 0.0:
                continue
            mi = mass[i]
            mj = mass[j]
            impulse = (1.0 + restitution) * approach * mi * mj / (mi + mj)
            for d in range(dim):
                new_vel[i, d] -= impulse / mi * component(pos, i, j, d, period) / r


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


@nb.njit(cache=True, parallel=True)
def vector_divergence(pos, u, offsets, indices, re, n0, period, active_i, source_j, out):
    """Divergence of a vector field at the particles with ``active_i``.

    ``<div u>_i = (d/n0) sum_j (u_j - u_i) . r_ij / |r_ij|^2 w(|r_ij|; re)`` (the
    trace of the gradient of eq. 22); ``out`` is ``(N,)``, inactive entries zero.
    """
    n, dim = pos.shape
    coef = dim / n0
    for i in nb.prange(n):
        out[i] = 0.0
        if not active_i[i]:
            continue
        s = 0.0
        for k in range(U(offsets[i]), U(offsets[i + 1])):
            j = indices[k]
            if not source_j[j]:
                continue
            r2 = distance_sq(pos, i, j, period)
            w = weight(np.sqrt(r2), re)
            if w == 0.0:
                continue
            dot = 0.0
            for d in range(dim):
                dot += (u[j, d] - u[i, d]) * component(pos, i, j, d, period)
            s += dot * w / r2
        out[i] = coef * s


@nb.njit(cache=True, inline="always")
def neighbour_minimum(pos, phi, i, offsets, indices, re, period, mask):
    """The minimum of ``phi`` over ``i`` and its neighbours ``j`` with ``mask[j]`` closer
    than ``re`` (``phi_hat_i`` of Koshizuka, Nobe & Oka 1998)."""
    phi_hat = phi[i]
    for k in range(U(offsets[i]), U(offsets[i + 1])):
        j = indices[k]
        if mask[j] and phi[j] < phi_hat and distance_sq(pos, i, j, period) < re * re:
            phi_hat = phi[j]
    return phi_hat


@nb.njit(cache=True, parallel=True)
def corrected_scalar_gradient(pos, phi, offsets, indices, re, n0, period, active_i, source_j,
                              use_minimum, out):
    """Gradient with a corrective matrix: exact for linear fields on any particle cloud.

    ``<grad phi>_i = C_i (d/n0) sum_j (phi_j - phi_hat_i) r_ij / |r_ij|^2 w`` with
    ``C_i = [(d/n0) sum_j w r_ij r_ij^T / |r_ij|^2]^-1`` (Khayyer & Gotoh 2011).
    Where ``C_i`` is singular (too few neighbours) the plain gradient is used.
    """
    n, dim = pos.shape
    coef = dim / n0
    for i in nb.prange(n):
        for d in range(dim):
            out[i, d] = 0.0
        if not active_i[i]:
            continue
        dx = np.empty(dim)
        m = np.zeros((dim, dim))
        g = np.zeros(dim)
        phi_hat = phi[i]
        if use_minimum:
            phi_hat = neighbour_minimum(pos, phi, i, offsets, indices, re, period, source_j)
        for k in range(U(offsets[i]), U(offsets[i + 1])):
            j = indices[k]
            if not source_j[j]:
                continue
            r2 = displacement(pos, i, j, period, dx)
            w = weight(np.sqrt(r2), re)
            if w == 0.0:
                continue
            f = coef * w / r2
            for a in range(dim):
                g[a] += f * (phi[j] - phi_hat) * dx[a]
                for b in range(dim):
                    m[a, b] += f * dx[a] * dx[b]
        det = np.linalg.det(m)
        if abs(det) > 1e-6 * (np.trace(m) / dim) ** dim:
            g = np.linalg.solve(m, g)
        for d in range(dim):
            out[i, d] = g[d]


@nb.njit(cache=True, parallel=True)
def stabilized_gradient(pos, phi, offsets, indices, re, n0, period, active_i, source_j,
                        stabilizer_j, re_stabilizer, min_eigenvalue, out):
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
    first term, ``stabilizer_j`` those of the second (and of the minimum).  ``out``
    is ``(N, dim)``; inactive rows are zero.
    """
    n, dim = pos.shape
    coef = dim / n0
    for i in nb.prange(n):
        for d in range(dim):
            out[i, d] = 0.0
        if not active_i[i]:
            continue
        dx = np.empty(dim)
        m = np.zeros((dim, dim))
        g = np.zeros(dim)
        s = np.zeros(dim)
        phi_hat = neighbour_minimum(pos, phi, i, offsets, indices, re, period, stabilizer_j)
        for k in range(U(offsets[i]), U(offsets[i + 1])):
            j = indices[k]
            if not (source_j[j] or stabilizer_j[j]):
                continue
            r2 = displacement(pos, i, j, period, dx)
            r = np.sqrt(r2)
            w = weight(r, re)
            if w == 0.0:
                continue
            if stabilizer_j[j]:
                fs = coef * (phi[i] - phi_hat) * weight(r, re_stabilizer) / r2
                for a in range(dim):
                    s[a] += fs * dx[a]
            if source_j[j]:
                f = coef * w / r2
                for a in range(dim):
                    g[a] += f * (phi[j] - phi[i]) * dx[a]
                    for b in range(dim):
                        m[a, b] += f * dx[a] * dx[b]
        if np.linalg.eigvalsh(m)[0] >= min_eigenvalue:
            g = np.linalg.solve(m, g)
        for d in range(dim):
            out[i, d] = g[d] + s[d]
