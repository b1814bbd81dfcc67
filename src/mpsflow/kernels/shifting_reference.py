"""Plain NumPy twin of :mod:`mpsflow.kernels.shifting` (all pairs, no neighbour list),
for the tests: the same arguments, with a pair list replaced by every pair within the
radii."""

from __future__ import annotations

import numpy as np


def shifting_displacement(pos, vel, re, re_normal, n0, period, active_i, source_j, surface_i,
                          coef, limit):
    """The shift ``dr`` (N, dim) of :func:`mpsflow.kernels.shifting.shifting_displacement`."""
    n, dim = pos.shape
    period = np.asarray(period, dtype=float)
    out = np.zeros((n, dim))
    for i in np.nonzero(active_i)[0]:
        speed = np.linalg.norm(vel[i])
        if speed == 0.0:
            continue
        dx = pos - pos[i]
        periodic = period > 0.0
        dx[:, periodic] -= period[periodic] * np.round(dx[:, periodic] / period[periodic])
        r = np.linalg.norm(dx, axis=1)
        use = source_j & (np.arange(n) != i) & (r > 0.0)
        rr = np.where(use, r, 1.0)
        w = np.where(use & (r <= re), re / rr - 1.0, 0.0) / rr**2
        wn = np.where(use & (r <= re_normal), re_normal / rr - 1.0, 0.0) / rr**2
        g = -coef * speed * (dim / n0) * (dx * w[:, None]).sum(axis=0)
        if surface_i[i]:
            m = (dx * wn[:, None]).sum(axis=0)
            if m @ m > 0.0:
                g = g - (g @ m) * m / (m @ m)
        length = np.linalg.norm(g)
        if length > limit:
            g = g * (limit / length)
        out[i] = g
    return out
