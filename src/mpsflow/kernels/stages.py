"""Fused kernels of the step's explicit stages (MODEL.md section 2).

Each does in one compiled pass what the stage would otherwise do with several NumPy
expressions over boolean masks, each of which allocates a temporary the size of the
particle arrays and reads them again.  Kernels take arrays and
numbers only; any dimension.  Every loop writes per particle, so results do not
depend on the number of threads.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from .pairs import component, each_candidate, pair_weight, vector_difference


@nb.njit(cache=True, inline="always")
def _viscous_term(acc, data, pos, period, i, j, r2, w):
    """``s += (u_j - u_i) w`` with the select's weight; ``data = (vel, re, re^2)``."""
    return vector_difference(acc, data, pos, period, i, j, r2,
                             pair_weight(r2, data[1], data[2]))


@nb.njit(cache=True, parallel=True)
def explicit_acceleration(pos, vel, offsets, indices, re, coef, period, fluid, force, gravity,
                          acc):
    """Explicit acceleration (eq. 9, explicit part), one pass.

    ``acc_i = coef sum_j (u_j - u_i) w(|r_ij|; re) + force_i + g`` at fluid particles
    (``coef = nu 2d/(lambda0 n0)`` in 1/s, every neighbour contributing, by the select
    of :func:`~mpsflow.kernels.pairs.each_candidate`), ``acc_i = force_i`` elsewhere.
    ``vel``, ``force`` and ``acc`` are ``(N, dim)``, ``gravity`` ``(dim,)`` (m/s^2).
    """
    n, dim = pos.shape
    data = (vel, re, re * re)
    for i in nb.prange(n):
        if not fluid[i]:
            for d in range(dim):
                acc[i, d] = force[i, d]
            continue
        s0, s1, s2 = each_candidate(_viscous_term, (0.0, 0.0, 0.0), data, pos, offsets,
                                    indices, i, period, None)
        acc[i, 0] = coef * s0 + force[i, 0] + gravity[0]
        if dim > 1:
            acc[i, 1] = coef * s1 + force[i, 1] + gravity[1]
        if dim > 2:
            acc[i, 2] = coef * s2 + force[i, 2] + gravity[2]


@nb.njit(cache=True, inline="always")
def _mirrored_viscous_term(acc, data, pos, period, i, j, r2, w):
    """``s += (u_j - u_i) w``, where ``j`` is behind a wall line (``depth_j > 0``)
    ``s -= beta (u_i - u_j) w`` with ``beta = min(1 + depth_j/d_i, cap)``, ``d_i`` the
    distance of ``i`` from ``j``'s wall line along its normal (Morris, Fox & Zhu 1997);
    ``data = (vel, re, re^2, normal, depth, cap)``."""
    w = pair_weight(r2, data[1], data[2])
    dj = data[4][j]
    if dj <= 0.0:
        return vector_difference(acc, data, pos, period, i, j, r2, w)
    dim = pos.shape[1]
    along = 0.0  # (r_i - r_j) . n_j
    for d in range(dim):
        along -= component(pos, i, j, d, period) * data[3][j, d]
    di = along - dj
    cap = data[5]
    beta = cap
    if di * (cap - 1.0) > dj:
        beta = 1.0 + dj / di
    s0, s1, s2 = acc
    s0 -= beta * (data[0][i, 0] - data[0][j, 0]) * w
    if dim > 1:
        s1 -= beta * (data[0][i, 1] - data[0][j, 1]) * w
    if dim > 2:
        s2 -= beta * (data[0][i, 2] - data[0][j, 2]) * w
    return s0, s1, s2


@nb.njit(cache=True, parallel=True)
def explicit_acceleration_mirrored(pos, vel, offsets, indices, re, coef, period, fluid,
                                   normal, depth, cap, force, gravity, acc):
    """:func:`explicit_acceleration` with the walls as the fluid's mirror image in the
    viscous sum (:func:`_mirrored_viscous_term`): ``normal`` ``(N, dim)`` and ``depth``
    ``(N,)`` (m) of each particle behind a wall line, ``depth = 0`` for the others."""
    n, dim = pos.shape
    data = (vel, re, re * re, normal, depth, cap)
    for i in nb.prange(n):
        if not fluid[i]:
            for d in range(dim):
                acc[i, d] = force[i, d]
            continue
        s0, s1, s2 = each_candidate(_mirrored_viscous_term, (0.0, 0.0, 0.0), data, pos,
                                    offsets, indices, i, period, None)
        acc[i, 0] = coef * s0 + force[i, 0] + gravity[0]
        if dim > 1:
            acc[i, 1] = coef * s1 + force[i, 1] + gravity[1]
        if dim > 2:
            acc[i, 2] = coef * s2 + force[i, 2] + gravity[2]


@nb.njit(cache=True)
def explicit_power(vel, acc, gravity, active):
    """``sum_i u_i . (acc_i - g)`` over the first ``active.shape[0]`` particles with
    ``active[i]``: the power of the explicit forces but gravity, per unit mass (one
    thread, in particle order, so the sum does not depend on the thread count)."""
    dim = vel.shape[1]
    total = 0.0
    for i in range(active.shape[0]):
        if active[i]:
            for d in range(dim):
                total += vel[i, d] * (acc[i, d] - gravity[d])
    return total


@nb.njit(cache=True, parallel=True)
def predict(pos, vel, acc, active, dt):
    """``u* = u + dt acc``, ``r* = r + dt u*`` at the ``active`` particles."""
    n, dim = pos.shape
    for i in nb.prange(n):
        if active[i]:
            for d in range(dim):
                vel[i, d] += dt * acc[i, d]
                pos[i, d] += dt * vel[i, d]


@nb.njit(cache=True, parallel=True)
def move_to_velocity(pos, vel, new_vel, active, dt):
    """``r += dt (u_new - u)``, ``u = u_new`` at the ``active`` particles (the position
    follows the velocity change over the step, as after a collision)."""
    n, dim = pos.shape
    for i in nb.prange(n):
        if active[i]:
            for d in range(dim):
                pos[i, d] += dt * (new_vel[i, d] - vel[i, d])
                vel[i, d] = new_vel[i, d]


@nb.njit(cache=True, parallel=True)
def pressure_correction(pos, vel, gradient, active, factor, dt):
    """``du = factor <grad p>`` (``factor = -dt/rho``), ``u += du``, ``r += dt du`` at
    the ``active`` particles (eq. 13-14)."""
    n, dim = pos.shape
    for i in nb.prange(n):
        if active[i]:
            for d in range(dim):
                du = factor * gradient[i, d]
                vel[i, d] += du
                pos[i, d] += dt * du


@nb.njit(cache=True)
def max_speed(vel, fluid, group):
    """``max |u_i|`` over fluid particles and moving walls (``group >= 0``); 0 if none."""
    n, dim = vel.shape
    best = 0.0
    for i in range(n):
        if fluid[i] or group[i] >= 0:
            u2 = 0.0
            for d in range(dim):
                u2 += vel[i, d] * vel[i, d]
            if u2 > best:
                best = u2
    return np.sqrt(best)


@nb.njit(cache=True)
def bounding_box(pos):
    """``(lo, hi)``: the smallest and largest coordinate in every direction (NaN in a
    direction where some coordinate is NaN, as ``pos.min(axis=0)`` gives; NumPy's
    reduction along the long axis of an ``(N, dim)`` array is about 40 times slower)."""
    n, dim = pos.shape
    lo = np.full(dim, np.inf)
    hi = np.full(dim, -np.inf)
    bad = np.zeros(dim, dtype=np.bool_)
    for i in range(n):
        for d in range(dim):
            x = pos[i, d]
            if x < lo[d]:
                lo[d] = x
            if x > hi[d]:
                hi[d] = x
            if x != x:
                bad[d] = True
    for d in range(dim):
        if bad[d]:
            lo[d] = np.nan
            hi[d] = np.nan
    return lo, hi


@nb.njit(cache=True)
def outside_box(pos, mask, lo, hi):
    """``(count, first)``: how many particles of ``mask`` lie outside ``[lo, hi]`` in some
    direction, and the lowest index among them (-1 if none)."""
    n, dim = pos.shape
    count = 0
    first = -1
    for i in range(n):
        if not mask[i]:
            continue
        for d in range(dim):
            if pos[i, d] < lo[d] or pos[i, d] > hi[d]:
                count += 1
                if first < 0:
                    first = i
                break
    return count, first
