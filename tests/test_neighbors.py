"""Cell-list neighbour search against brute force, 2D and 3D, with and without periodicity."""

import numpy as np
import pytest

from mpsflow.kernels.reference import pairs_within
from mpsflow.neighbors import (
    NeighborList,
    build_lists,
    build_pairs,
    wrap_periodic,
)


def as_sets(offsets, indices):
    return [set(indices[offsets[i] : offsets[i + 1]].tolist()) for i in range(len(offsets) - 1)]


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("periodic", [False, True])
def test_pairs_match_brute_force(dim, periodic, rng):
    n = 400 if dim == 2 else 600
    box = np.array([10.0, 7.0, 6.0][:dim])
    pos = rng.random((n, dim)) * box
    period = np.zeros(dim)
    if periodic:
        period[0] = box[0]
    radius = 1.3
    offsets, indices = build_pairs(pos, radius, period, np.zeros(dim))
    expected = pairs_within(pos, radius, period)
    assert as_sets(offsets, indices) == expected
    # every pair appears once per side and the list is symmetric
    assert offsets[-1] == sum(len(s) for s in expected)


def test_far_outlier_does_not_blow_up_the_grid(rng):
    pos = rng.random((200, 2))
    pos[0] = [1e7, -1e7]
    offsets, indices = build_pairs(pos, 0.1)
    assert as_sets(offsets, indices) == pairs_within(pos, 0.1)


def test_periodic_length_too_short_is_refused():
    pos = np.zeros((4, 2))
    with pytest.raises(ValueError, match="periodic length"):
        build_pairs(pos, 1.0, np.array([2.5, 0.0]), np.zeros(2))


def test_skin_keeps_list_until_half_skin_moved(rng):
    pos = rng.random((300, 2)) * 5
    nl = NeighborList(cutoff=0.5, skin=0.2, period=np.zeros(2), lower=np.zeros(2))
    assert nl.update(pos)
    moved = pos + 0.09 / np.sqrt(2)  # 0.09 < skin/2
    assert not nl.update(moved)
    # pairs inside the cutoff are all present in the stale list
    true = pairs_within(moved, 0.5)
    stale = as_sets(nl.offsets, nl.indices)
    assert all(t <= s for t, s in zip(true, stale, strict=True))
    assert nl.update(pos + 0.11)  # beyond skin/2: rebuilt
    assert nl.builds == 2


def test_wrap_periodic():
    pos = np.array([[-0.5, 3.0], [10.25, -1.0]])
    wrap_periodic(pos, np.zeros(2), np.array([10.0, 0.0]))
    assert np.allclose(pos, [[9.5, 3.0], [0.25, -1.0]])


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("period_dims", [(), (0,), (1,), (0, 1)])
def test_inner_lists_and_sorted_rows(dim, period_dims, rng):
    n = 500 if dim == 2 else 700
    box = np.array([8.0, 6.5, 5.0][:dim])
    pos = rng.random((n, dim)) * box
    period = np.zeros(dim)
    for d in period_dims:
        period[d] = box[d]
    lists = build_lists(pos, 1.6, 0.9, period, np.zeros(dim))
    outer = pairs_within(pos, 1.6, period)
    inner = pairs_within(pos, 0.9, period)
    assert as_sets(lists.offsets, lists.indices) == outer
    assert as_sets(lists.inner_offsets, lists.inner_indices) == inner
    for o, ix in [(lists.offsets, lists.indices), (lists.inner_offsets, lists.inner_indices)]:
        for i in range(n):
            assert np.all(np.diff(ix[o[i]:o[i + 1]]) > 0)  # sorted, no repeats


@pytest.mark.parametrize("moved", [0.0, 0.05, 2.0])
def test_build_from_a_hint_gives_the_same_lists(moved, rng):
    """The one-scan build sized from an earlier build's row lengths (too small when the
    particles crowded together since) gives exactly what a fresh build gives."""
    pos = rng.random((2000, 2)) * [10.0, 10.0]
    hint = np.diff(build_pairs(pos, 0.7)[0])
    later = pos + moved * rng.standard_normal(pos.shape)
    later[:50] = later[0] + 0.01 * rng.random((50, 2))  # a crowd: slots overflow
    fresh = build_lists(later, 0.7, 0.4)
    hinted = build_lists(later, 0.7, 0.4, hint=hint)
    for a, b in zip(fresh, hinted, strict=True):
        assert np.array_equal(a, b)


def test_periodic_positions_outside_the_box_are_found(rng):
    """Particles not yet wrapped back into the box still get their minimum-image pairs."""
    pos = rng.random((300, 2)) * [5.0, 4.0]
    pos[:20, 0] += 5.0  # one period to the right
    pos[20:40, 0] -= 5.0
    period = np.array([5.0, 0.0])
    offsets, indices = build_pairs(pos, 0.8, period, np.zeros(2))
    assert as_sets(offsets, indices) == pairs_within(pos, 0.8, period)


def test_crowded_cells_longer_than_a_segment(rng):
    """Thousands of candidates in one run of cells (the distances go in segments)."""
    pos = rng.random((3000, 2)) * [0.05, 0.05]
    pos[:5] += 3.0
    offsets, indices = build_pairs(pos, 0.02)
    assert as_sets(offsets, indices) == pairs_within(pos, 0.02)


def test_duplicate_positions_are_pairs_but_never_self(rng):
    pos = np.repeat(rng.random((50, 2)), 2, axis=0)
    offsets, indices = build_pairs(pos, 0.1)
    for i in range(len(pos)):
        row = indices[offsets[i]:offsets[i + 1]]
        assert i not in row
        assert (i ^ 1) in row


def test_neighbor_list_inner_lists(rng):
    pos = rng.random((400, 3)) * 4
    nl = NeighborList(cutoff=1.0, skin=0.2, period=np.zeros(3), lower=np.zeros(3),
                      inner_cutoff=0.6)
    nl.update(pos)
    assert as_sets(nl.inner_offsets, nl.inner_indices) == pairs_within(pos, 0.8, None)
    assert as_sets(nl.offsets, nl.indices) == pairs_within(pos, 1.2, None)
    plain = NeighborList(cutoff=1.0, skin=0.2, period=np.zeros(3), lower=np.zeros(3))
    plain.update(pos)
    assert plain.inner_indices is plain.indices
    # asking for another inner radius rebuilds at once
    assert plain.update(pos, inner_cutoff=0.5) and plain.builds == 2
    assert as_sets(plain.inner_offsets, plain.inner_indices) == pairs_within(pos, 0.7, None)
    assert not plain.update(pos, inner_cutoff=0.5)


