"""Dry walls (``mpsflow.physics.dry_walls``): wall particles with no fluid particle within
the Laplacian radius carry no pressure source.

Checked here: the marking against its NumPy twin (``kernels/reference.py``), in 2D and
3D and across a periodic boundary.  The effect on the jet (the pipe walls a piston
leaves behind were pressure sinks that slowed the jet at the nozzle by 20 %) is checked by
the reduced jet run in ``test_jet.py``.
"""

import numpy as np
import pytest

from mpsflow.kernels import reference as ref
from mpsflow.neighbors import build_pairs
from mpsflow.physics.dry_walls import mark_dry_walls


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("periodic", [False, True])
def test_marking_matches_brute_force(dim, periodic):
    rng = np.random.default_rng(7 + dim)
    n = 300 if dim == 2 else 600
    box = 10.0
    pos = rng.random((n, dim)) * box
    kind_wall = rng.random(n) < 0.7
    fluid = ~kind_wall & (rng.random(n) < 0.5)  # the rest are neither (dummies)
    re = 1.3
    period = np.zeros(dim)
    if periodic:
        period[0] = box
    offsets, indices = build_pairs(pos, re, period=period)
    flags = np.zeros(n, dtype=bool)
    mark_dry_walls(pos, offsets, indices, re, period, kind_wall, fluid, flags)
    expected = ref.dry_walls(pos, re, kind_wall, fluid, period)
    assert 0 < expected.sum() < kind_wall.sum()  # both kinds present
    assert np.array_equal(flags, expected)


def test_flags_already_set_are_kept():
    pos = np.array([[0.0, 0.0], [5.0, 0.0], [0.5, 0.0]])
    wall = np.array([True, True, False])
    fluid = np.array([False, False, True])
    offsets, indices = build_pairs(pos, 1.0)
    flags = np.array([False, False, True])
    mark_dry_walls(pos, offsets, indices, 1.0, np.zeros(2), wall, fluid, flags)
    assert flags.tolist() == [False, True, True]
