"""Geometry helpers: fluid lattices and wall/dummy layers, in 2D and 3D.

Particles sit at cell centres: a fluid block ``[lo, hi]`` with spacing ``d0`` holds
``prod((hi - lo)/d0)`` particles at ``lo + (k + 1/2) d0``, so its volume is exact.
Walls of a region are the cell-centre layers just outside it: layer 1 touches the
region, layer ``wall_layers`` is the last one solved in the pressure equation, the
layers beyond are dummies.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .particles import DUMMY, FLUID, WALL, Particles


def cells_along(length: float, d0: float, name: str) -> int:
    """``length/d0`` as a whole number of particle spacings (ValueError naming ``name`` if
    it is not)."""
    count = int(np.rint(length / d0))
    if count < 1 or abs(count * d0 - length) > 1e-6 * d0:
        raise ValueError(f"{name} = {length:g} m must be a whole number of particle "
                         f"spacings d0 = {d0:g} m")
    return count


def support_layers(p) -> int:
    """Wall plus dummy rows around a fluid region of the parameters ``p``: the last solved
    wall row has a full number density, and the fluid row next to a wall has every
    neighbour within the largest radius (``p.cutoff``)."""
    full_support = int(np.floor(p.cutoff / p.particle_distance + 1e-9))
    return max(sum(wall_rows(p.scheme)), full_support)


def wall_rows(scheme) -> tuple[int, int]:
    """``(wall layers, dummy layers)`` of a :class:`~mpsflow.scheme.Scheme`: the walls
    part's solved rows, and the dummies behind them that give the last a full number
    density."""
    return scheme.walls.layers, dummy_layers_for(scheme.number_density.radius)


@dataclass(frozen=True)
class WallBox:
    """The fluid side of a case's walls: the box ``lo <= x <= hi`` (infinite bounds
    allowed: an open top, a periodic direction).  Every wall particle lies outside it;
    :meth:`frame` gives each particle's distance behind the wall line and the unit normal
    towards the fluid (at a corner, towards the box's corner)."""

    lo: tuple[float, ...]
    hi: tuple[float, ...]

    def frame(self, pos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(normal (N, dim), depth (N,))``; zero for points inside the box."""
        pos = np.asarray(pos, dtype=float)
        nearest = np.clip(pos, np.asarray(self.lo, float), np.asarray(self.hi, float))
        offset = nearest - pos
        depth = np.sqrt((offset * offset).sum(axis=1))
        normal = np.divide(offset, depth[:, None], out=np.zeros_like(offset),
                           where=depth[:, None] > 0.0)
        return normal, depth


def open_tank(lo, hi) -> WallBox:
    """The fluid side of the walls of :func:`tank` ``(lo, hi)`` with an open top: the box
    without a top."""
    top = np.asarray(hi, float).copy()
    top[-1] = np.inf
    return WallBox(tuple(float(v) for v in lo), tuple(float(v) for v in top))


def _cells(lo, hi, d0):
    lo = np.asarray(lo, float)
    hi = np.asarray(hi, float)
    counts = np.rint((hi - lo) / d0).astype(int)
    if np.any(counts <= 0):
        return np.empty((0, lo.size))
    axes = [lo[d] + (np.arange(counts[d]) + 0.5) * d0 for d in range(lo.size)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, lo.size)


def fill_box(lo, hi, d0) -> np.ndarray:
    """Cell-centre lattice filling the box ``[lo, hi]`` (2D rectangle or 3D box)."""
    return _cells(lo, hi, d0)


def dummy_layers_for(re_number_density: float) -> int:
    """Layers behind the last solved wall layer so that it has a full number density."""
    return max(1, int(np.ceil(re_number_density - 1e-9)) - 1)


def wall_layer_index(points, lo, hi, d0) -> np.ndarray:
    """For each point, how many cells outside the box ``[lo, hi]`` it lies (0 = inside)."""
    lo = np.asarray(lo, float)
    hi = np.asarray(hi, float)
    below = np.ceil((lo - points) / d0 - 1e-9).clip(min=0)
    above = np.ceil((points - hi) / d0 - 1e-9).clip(min=0)
    return np.max(np.maximum(below, above), axis=1).astype(int)


def tank(lo, hi, d0, wall_layers, dummy_layers, open_top=True, wall_top=None) -> Particles:
    """Wall and dummy particles around the box ``[lo, hi]``.

    With ``open_top`` the box has no lid and its side walls rise to ``wall_top``
    (default ``hi``) in the last coordinate.
    """
    lo = np.asarray(lo, float)
    hi = np.asarray(hi, float)
    layers = wall_layers + dummy_layers
    outer_lo = lo - layers * d0
    outer_hi = hi + layers * d0
    inner_hi = hi.copy()
    if open_top:
        outer_hi[-1] = hi[-1] if wall_top is None else float(wall_top)
        inner_hi[-1] = np.inf
    pts = _cells(outer_lo, outer_hi, d0)
    layer = wall_layer_index(pts, lo, inner_hi, d0)
    keep = layer > 0
    pts, layer = pts[keep], layer[keep]
    kind = np.where(layer <= wall_layers, WALL, DUMMY)
    return Particles.create(pts, kind)


def fluid_block(lo, hi, d0, tag=0) -> Particles:
    pts = fill_box(lo, hi, d0)
    return Particles.create(pts, np.full(len(pts), FLUID), tag=np.full(len(pts), tag))
