"""Sampling particle fields at points: point-particle pairs, Shepard averages, and the
surface layer of the walls.

Plain NumPy, vectorised; used by :mod:`mpsflow.probes` and usable on snapshots read
back from files.  Distances in metres, ``d0`` the particle distance.  :class:`Ranks`
combines the sums that the ranks of a distributed run take over their own particles.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .kernels.operators import lattice_reference
from .particles import DUMMY, WALL

SUPPORT_RADIUS = 2.1  # d0, neighbour count of the gauge and the wall-surface test
SURFACE_DEFICIT = 0.1  # solid number density below n0 - this marks the wall's surface layer
BRUTE_FORCE_PAIRS = 65536  # point-particle distances computed directly below this many


def pairs_within(points: np.ndarray, pos: np.ndarray, radius: float):
    """``(k, j, r)``: every sample point ``points[k]`` and particle ``pos[j]`` closer than
    ``radius`` (m), and their distance ``r`` (m).

    The particles inside the points' bounding box (grown by ``radius``) are found in
    one O(N) pass; few of them are compared with every point directly, more are
    binned in cells of size ``radius`` (sorted keys, 3**dim neighbour cells per
    point).  Never O(N P).
    """
    points = np.atleast_2d(np.asarray(points, float))
    dim = points.shape[1]
    lo = points.min(axis=0) - radius
    hi = points.max(axis=0) + radius
    near = np.nonzero(np.all((pos >= lo) & (pos <= hi), axis=1))[0]
    empty = (np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0))
    if near.size == 0:
        return empty
    if near.size * len(points) <= BRUTE_FORCE_PAIRS:
        r = np.sqrt(((pos[near][None, :, :] - points[:, None, :]) ** 2).sum(axis=2))
        k, m = np.nonzero(r < radius)
        return k, near[m], r[k, m]
    ncell = np.floor((hi - lo) / radius).astype(np.int64) + 1
    stride = np.cumprod(np.concatenate(([1], ncell[:-1])))
    cells = np.minimum(np.floor((pos[near] - lo) / radius).astype(np.int64), ncell - 1)
    keys = cells @ stride
    order = np.argsort(keys, kind="stable")
    sorted_keys = keys[order]
    pcell = np.minimum(np.floor((points - lo) / radius).astype(np.int64), ncell - 1)
    ks, js = [], []
    for offset in np.ndindex(*(3,) * dim):
        c = pcell + np.asarray(offset) - 1
        valid = np.all((c >= 0) & (c < ncell), axis=1)
        key = c @ stride
        first = np.searchsorted(sorted_keys, key, "left")
        count = np.where(valid, np.searchsorted(sorted_keys, key, "right") - first, 0)
        total = int(count.sum())
        if total == 0:
            continue
        k = np.repeat(np.arange(len(points)), count)
        starts = np.repeat(first - np.concatenate(([0], np.cumsum(count)[:-1])), count)
        ks.append(k)
        js.append(near[order[starts + np.arange(total)]])
    if not ks:
        return empty
    k = np.concatenate(ks)
    j = np.concatenate(js)
    r = np.sqrt(((pos[j] - points[k]) ** 2).sum(axis=1))
    inside = r < radius
    return k[inside], j[inside], r[inside]


def shepard_sums(values: np.ndarray, k, j, r, re: float, n_points: int):
    """``(num, den, counts)``: the sums of a Shepard average per point, ``num = sum_j w
    f_j`` (``(P,)`` or ``(P, m)``), ``den = sum_j w`` (``(P,)``) and the pair counts,
    ``w = re/r - 1`` capped at ``1e9``.  Sums over disjoint sets of particles (the
    ranks of a distributed run) add up to those over their union."""
    w = re / np.maximum(r, 1e-9 * re) - 1.0
    den = np.bincount(k, weights=w, minlength=n_points)
    counts = np.bincount(k, minlength=n_points)
    vals = np.asarray(values)[j]
    if vals.ndim == 1:
        num = np.bincount(k, weights=w * vals, minlength=n_points)
    else:
        num = np.stack([np.bincount(k, weights=w * vals[:, c], minlength=n_points)
                        for c in range(vals.shape[1])], axis=1)
    return num, den, counts


def shepard_average(num: np.ndarray, den: np.ndarray) -> np.ndarray:
    """``num / den`` of :func:`shepard_sums` (NaN where a point has no neighbours)."""
    if num.ndim > 1:
        den = den[:, None]
    with np.errstate(invalid="ignore", divide="ignore"):
        return num / den


def shepard(values: np.ndarray, k, j, r, re: float, n_points: int):
    """``(averages, counts)``: ``sum_j w f_j / sum_j w`` per point, ``w = re/r - 1``.

    ``values`` is ``(N,)`` or ``(N, m)``; points without neighbours get NaN.  A
    particle exactly on a point dominates (the weight is capped at ``1e9``).
    """
    num, den, counts = shepard_sums(values, k, j, r, re, n_points)
    return shepard_average(num, den), counts


class Ranks:
    """How a recorder combines what each rank found over its own particles.

    ``Ranks()`` is one process (a serial run): every value is returned as it is, so a
    serial run's numbers are those of the sums over all its particles.  ``Ranks(comm)``
    combines the values of the ranks of ``comm`` (an mpi4py communicator) by one
    all-gather per call, in rank order, so every rank gets the same result.
    """

    def __init__(self, comm=None):
        self.comm = comm if comm is not None and comm.Get_size() > 1 else None
        self.rank = 0 if comm is None else comm.Get_rank()

    @property
    def root(self) -> bool:
        """Whether this rank writes the files (rank 0)."""
        return self.rank == 0

    def _every(self, values) -> np.ndarray:
        return np.stack(self.comm.allgather(np.asarray(values, dtype=float)))

    def sum(self, values):
        """The sum over the ranks (element by element for arrays)."""
        return values if self.comm is None else self._every(values).sum(axis=0)

    def max(self, values):
        """The largest value of the ranks (element by element)."""
        return values if self.comm is None else self._every(values).max(axis=0)

    def min(self, values):
        """The smallest value of the ranks (element by element)."""
        return values if self.comm is None else self._every(values).min(axis=0)


SERIAL = Ranks()


def ranks_of(sim) -> Ranks:
    """The :class:`Ranks` of a run: ``sim.ranks`` of a distributed run, else one."""
    return getattr(sim, "ranks", SERIAL)


def owned_count(sim) -> int:
    """How many of ``sim.particles`` (first) this rank owns: all in a serial run; a
    distributed run's rank holds copies of its neighbours' after its own."""
    return int(getattr(sim, "n_owned", sim.particles.n))


def lattice_count(dim: int, radius: float) -> int:
    """Neighbours of an interior lattice particle closer than ``radius`` (in d0)."""
    m = int(np.ceil(radius))
    grid = np.stack(np.meshgrid(*[np.arange(-m, m + 1)] * dim, indexing="ij"), -1)
    r2 = (grid.reshape(-1, dim) ** 2).sum(axis=1)
    return int(np.count_nonzero((r2 > 0) & (r2 < radius * radius)))


def wall_surface(pos: np.ndarray, kind: np.ndarray, d0: float) -> np.ndarray:
    """Mask of the wall particles on the fluid side of the walls (the first solved layer).

    Their solid number density (wall and dummy neighbours within ``2.1 d0``) is more
    than :data:`SURFACE_DEFICIT` below the lattice value: the fluid side is empty.
    Deeper layers lack at most a ``w(2 d0) = 0.05`` neighbour; surface ones at least a
    diagonal (``0.21`` in 3D, ``0.48`` in 2D).
    """
    re = SUPPORT_RADIUS * d0
    solid = np.nonzero((kind == WALL) | (kind == DUMMY))[0]
    mask = np.zeros(len(kind), dtype=bool)
    walls = solid[kind[solid] == WALL]
    if walls.size == 0:
        return mask
    k, j, r = pairs_within(pos[walls], pos[solid], re)
    keep = r > 1e-12 * d0
    n_solid = np.bincount(k[keep], weights=re / r[keep] - 1.0, minlength=walls.size)
    n0, _ = lattice_reference(pos.shape[1], re, d0)
    mask[walls[n_solid < n0 - SURFACE_DEFICIT]] = True
    return mask


@dataclass
class WallSurface:
    """The surface-layer wall mask, computed once and shared by a run's probes."""

    d0: float
    _mask: np.ndarray | None = None
    _particles: object = None  # those of the mask (a distributed run's change at rebuilds)

    def mask(self, particles) -> np.ndarray:
        if (self._mask is None or self._mask.shape[0] != particles.n
                or self._particles is not particles):
            self._mask = wall_surface(particles.pos, particles.kind, self.d0)
            self._particles = particles
        return self._mask
