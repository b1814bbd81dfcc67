"""Domain decomposition by recursive coordinate bisection (RCB) over neighbour cells.

The particles are binned into cubic cells of side ``cell`` (the neighbour search's
reach, ``re_max + skin``).  The bounding box of the occupied cells is cut, recursively,
by planes between cells, each cut across the longest side of the box being cut and
where the particle counts on either side are closest to the share of the ranks they
go to (``k`` of ``n`` ranks: ``floor(n / 2)`` to the lower side).  So every rank owns a
box of whole cells, the boxes tile the bounding box, and a particle's owner follows
from its cell alone (:meth:`Partition.owner`), also after it has moved (cells outside
the box go to the nearest box).  The halo of a rank (:meth:`Partition.halo`) is every
particle of another rank within one cell of its box: all that its particles' kernels
can reach.

Periodic directions are not wrapped here: a periodic case is cut along its other
directions only (:func:`rcb` is given the directions it may cut).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


class PartitionError(ValueError):
    """The particles cannot be split into that many ranks (one line for users)."""


@dataclass(frozen=True)
class Partition:
    """``boxes[r] = (lo, hi)``: the cells ``lo <= c < hi`` (integer cell coordinates,
    per direction) that rank ``r`` owns; ``origin`` and ``cell`` map metres to cells."""

    origin: np.ndarray
    cell: float
    boxes: tuple[tuple[np.ndarray, np.ndarray], ...]
    lower: np.ndarray  # the box of all occupied cells, in cells
    upper: np.ndarray

    @property
    def ranks(self) -> int:
        return len(self.boxes)

    def cells(self, pos: np.ndarray) -> np.ndarray:
        """Integer cell coordinates ``(N, dim)`` of positions, clamped into the box."""
        c = np.floor((np.asarray(pos, float) - self.origin) / self.cell).astype(np.int64)
        return np.clip(c, self.lower, self.upper - 1)

    def owner(self, pos: np.ndarray) -> np.ndarray:
        """The rank that owns each position ``(N,)``."""
        c = self.cells(pos)
        out = np.full(c.shape[0], -1, dtype=np.int64)
        for r, (lo, hi) in enumerate(self.boxes):
            inside = np.all((c >= lo) & (c < hi), axis=1)
            out[inside] = r
        return out

    def halo(self, pos: np.ndarray, owner: np.ndarray, rank: int) -> np.ndarray:
        """Indices of the particles of other ranks within one cell of ``rank``'s box."""
        lo, hi = self.boxes[rank]
        c = self.cells(pos)
        near = np.all((c >= lo - 1) & (c < hi + 1), axis=1)
        return np.flatnonzero(near & (owner != rank))


def imbalance(owner: np.ndarray, ranks: int) -> float:
    """``max / mean`` of the particles per rank (1 is perfect balance)."""
    counts = np.bincount(owner, minlength=ranks)
    return float(counts.max() / counts.mean()) if counts.sum() else 1.0


def rcb(pos: np.ndarray, cell: float, ranks: int,
        directions: np.ndarray | None = None) -> Partition:
    """The RCB partition of the particles ``pos`` ``(N, dim)`` into ``ranks`` boxes of
    whole cells of side ``cell`` (m); ``directions`` (booleans, default all) says along
    which directions a cut may be made.  Deterministic: the same input gives the same
    partition.  Raises :class:`PartitionError` when a box must be cut but has a single
    plane of cells along every allowed direction (more ranks than cells)."""
    pos = np.asarray(pos, dtype=np.float64)
    if ranks < 1:
        raise PartitionError(f"the number of ranks must be at least 1, got {ranks}")
    if pos.shape[0] < ranks:
        raise PartitionError(f"{ranks} ranks for {pos.shape[0]} particles: use at most "
                             f"{pos.shape[0]} ranks")
    dim = pos.shape[1]
    allowed = np.ones(dim, bool) if directions is None else np.asarray(directions, bool)
    origin = pos.min(axis=0)
    c = np.floor((pos - origin) / cell).astype(np.int64)
    keys, counts = np.unique(c, axis=0, return_counts=True)
    lower = keys.min(axis=0)
    upper = keys.max(axis=0) + 1
    boxes: list[tuple[np.ndarray, np.ndarray]] = []

    def split(lo: np.ndarray, hi: np.ndarray, n: int, members: np.ndarray) -> None:
        if n == 1:
            boxes.append((lo.copy(), hi.copy()))
            return
        extent = np.where(allowed, hi - lo, 0)
        for axis in np.argsort(-extent, kind="stable"):
            if extent[axis] < 2:
                break
            planes = keys[members, axis]
            weights = np.bincount(planes - lo[axis], weights=counts[members],
                                  minlength=int(hi[axis] - lo[axis]))
            below = np.cumsum(weights)[:-1]  # particles below the plane after each cell
            k = n // 2
            target = weights.sum() * k / n
            at = int(np.argmin(np.abs(below - target))) + 1  # cut between at-1 and at
            mid = lo[axis] + at
            lo_hi, hi_lo = hi.copy(), lo.copy()
            lo_hi[axis] = mid
            hi_lo[axis] = mid
            side = keys[members, axis] < mid
            split(lo, lo_hi, k, members[side])
            split(hi_lo, hi, n - k, members[~side])
            return
        raise PartitionError(f"cannot split the particles into {ranks} ranks: a part of "
                             f"{int(counts[members].sum())} particles spans a single cell "
                             f"({cell:g} m) along every direction that may be cut; use "
                             "fewer ranks")

    split(lower, upper, ranks, np.arange(keys.shape[0]))
    return Partition(origin=origin, cell=float(cell), boxes=tuple(boxes), lower=lower,
                     upper=upper)
