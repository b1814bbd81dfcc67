"""Recursive coordinate bisection: every particle owned once, balanced loads, boxes that
tile the domain, halos that hold every neighbour from another rank."""

from __future__ import annotations

import numpy as np
import pytest

from mpsflow.cases import get_case
from mpsflow.parallel.partition import PartitionError, imbalance, rcb


def dam_break_points(d0=0.146 / 40, dim=2):
    name = "dam-break" if dim == 2 else "dam-break-3d"
    case = get_case(name)
    params = case.parameters(particle_distance=d0)
    return case.build(params).particles.pos, params.cutoff + params.skin * d0


@pytest.mark.parametrize("ranks", [1, 2, 3, 4, 5, 8])
def test_every_particle_has_one_owner_and_the_load_is_balanced(ranks):
    pos, cell = dam_break_points()  # 4,832 particles, cells of 3.5 d0
    part = rcb(pos, cell, ranks)
    owner = part.owner(pos)
    assert part.ranks == ranks and owner.min() == 0 and owner.max() == ranks - 1
    # each cut lies between planes of cells (up to ~100 particles here), so it misses its
    # target by up to half a plane, and the misses of the levels of cuts add up: measured
    # 1.04 (2 ranks) to 1.11 (8 ranks, parts of ~600 particles)
    assert imbalance(owner, ranks) <= 1.12
    # the boxes tile the box of occupied cells: their volumes add up to it, none overlap
    volume = np.prod(part.upper - part.lower)
    assert sum(np.prod(hi - lo) for lo, hi in part.boxes) == volume
    assert rcb(pos, cell, ranks).boxes.__repr__() == part.boxes.__repr__()  # deterministic


def test_in_3d_too():
    pos, cell = dam_break_points(0.146 / 10, dim=3)
    owner = rcb(pos, cell, 4).owner(pos)  # 13,120 particles; planes of cells hold ~700
    assert np.bincount(owner).size == 4 and imbalance(owner, 4) <= 1.2  # measured 1.15


@pytest.mark.parametrize("dim", [2, 3])
def test_the_halo_holds_every_neighbour_of_another_rank(dim):
    rng = np.random.default_rng(7)
    pos = rng.random((1500, dim))
    cell = 0.1
    part = rcb(pos, cell, 4)
    owner = part.owner(pos)
    for rank in range(4):
        mine = owner == rank
        d2 = ((pos[:, None, :] - pos[None, mine, :]) ** 2).sum(axis=2)
        needed = np.flatnonzero((d2.min(axis=1) <= cell**2) & ~mine)
        halo = part.halo(pos, owner, rank)
        assert set(needed) <= set(halo)
        assert not np.any(owner[halo] == rank)


def test_a_particle_that_moved_out_of_the_box_has_an_owner():
    pos, cell = dam_break_points()
    part = rcb(pos, cell, 3)
    far = np.array([[-5.0, -5.0], [5.0, 5.0], [0.3, 10.0]])
    assert np.all((part.owner(far) >= 0) & (part.owner(far) < 3))


def test_more_ranks_than_cells_is_one_line_saying_what_to_do():
    pos = np.array([[0.0, 0.0], [0.01, 0.0], [0.02, 0.01]])
    with pytest.raises(PartitionError, match=r"cannot split the particles into 3 ranks.*"
                                              r"use fewer ranks"):
        rcb(pos, 0.5, 3)
    with pytest.raises(PartitionError, match="use at most 3 ranks"):
        rcb(pos, 0.001, 4)
    # a periodic direction is not cut: the other one must carry the ranks
    line = np.column_stack([np.linspace(0, 1, 50), np.zeros(50)])
    with pytest.raises(PartitionError):
        rcb(line, 0.1, 2, directions=[False, True])
    assert rcb(line, 0.1, 2, directions=[True, False]).ranks == 2
