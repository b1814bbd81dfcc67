"""The particle-scale velocity filter (scheme.filter.kind = "bilaplacian",
physics/velocity_filter.py): ``du = -beta d0^4 L_f (L u)`` a step.

The numbers follow from the MPS Laplacian (eq. 4) on the lattice: for a mode
``u_x = cos(k y)`` on a periodic square lattice ``d0^2 L u = -kappa u`` with
``kappa = (2d d0^2/(lambda0 n0)) sum_j w_j (1 - cos(k y_j))``, so the filter multiplies
it by ``1 - beta kappa^2``, to round-off."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import lattice, random_cloud

from mpsflow.build import build_model
from mpsflow.cases import get_case
from mpsflow.kernels import operators as ops
from mpsflow.neighbors import build_pairs
from mpsflow.physics.velocity_filter import BiLaplacianFilter, NoVelocityFilter

D0 = 0.01
RE = 2.1


def make_filter(dim: int, beta: float = 0.02, d0: float = D0, re: float = RE):
    n0, lam = ops.lattice_reference(dim, re * d0, d0)
    return BiLaplacianFilter(beta, d0, re * d0, n0, lam)


def kappa(k: float, dim: int = 2, d0: float = D0, re: float = RE) -> float:
    """``-d0^2 L`` of ``cos(k y)`` on the lattice, from the lattice sums."""
    m = int(np.ceil(re)) + 1
    grid = np.stack(np.meshgrid(*[np.arange(-m, m + 1)] * dim, indexing="ij"),
                    axis=-1).reshape(-1, dim) * d0
    r = np.linalg.norm(grid, axis=1)
    keep = (r > 0) & (r <= re * d0)
    w = re * d0 / r[keep] - 1.0
    n0, lam = ops.lattice_reference(dim, re * d0, d0)
    return 2 * dim * d0 ** 2 / (lam * n0) * float(np.sum(w * (1 - np.cos(k * grid[keep, -1]))))


@pytest.mark.parametrize("waves", [1, 4, 8])
def test_a_lattice_mode_is_multiplied_by_one_minus_beta_kappa_squared(waves):
    # 16 x 16 periodic lattice, all fluid; waves = 8 is the row-alternating shear (rows
    # sliding in turn), the mode the filter is for
    n, dim = 16, 2
    pos = lattice(dim, n, D0)
    period = np.full(dim, n * D0)
    offsets, indices = build_pairs(pos, RE * D0, period, np.zeros(dim))
    k = 2 * np.pi * waves / (n * D0)
    vel = np.zeros_like(pos)
    vel[:, 0] = np.cos(k * pos[:, 1])
    everyone = np.ones(len(pos), dtype=bool)
    out = np.zeros_like(pos)
    make_filter(dim).change(pos, vel, offsets, indices, period, everyone, everyone, out)
    factor = 1 - 0.02 * kappa(k) ** 2
    assert np.allclose(vel + out, factor * vel, rtol=0, atol=1e-12)
    assert np.all(out[:, 1] == 0.0)
    if waves == 8:  # the row-alternating mode: kappa = 3.65, 27 % of it gone a step
        assert kappa(k) == pytest.approx(3.648, abs=0.001)
        assert 1 - factor == pytest.approx(0.266, abs=0.001)
    if waves == 1:  # a wave of 16 spacings keeps all but 4.6e-4 of itself
        assert 1 - factor == pytest.approx(4.6e-4, abs=0.1e-4)


def test_a_quadratic_velocity_is_untouched_in_the_interior():
    # u_x = y^2: L u = 2 exactly on the lattice (eq. 5's lambda0), so L_f (L u) = 0 two
    # radii from the edge of the cloud
    n, dim = 16, 2
    pos = lattice(dim, n, D0)
    offsets, indices = build_pairs(pos, RE * D0)
    vel = np.zeros_like(pos)
    vel[:, 0] = (pos[:, 1] / D0) ** 2
    everyone = np.ones(len(pos), dtype=bool)
    out = np.zeros_like(pos)
    make_filter(dim).change(pos, vel, offsets, indices, np.zeros(dim), everyone, everyone,
                            out)
    margin = 2 * int(np.ceil(RE)) * D0
    inner = np.all((pos >= margin - 1e-9) & (pos <= (n - 1) * D0 - margin + 1e-9), axis=1)
    assert inner.sum() == 16
    assert np.abs(out[inner]).max() < 1e-9  # of u of order 100
    assert np.abs(out[~inner]).max() > 1e-3  # where L u is not 2, it acts


@pytest.mark.parametrize("dim", [2, 3])
def test_momentum_is_kept_and_energy_only_lost(dim, rng):
    # a random cloud with walls: the second Laplacian is over fluid pairs only, so the
    # change sums to zero over the fluid; all fluid and periodic, L is symmetric and
    # sum u . du = -beta d0^4 |L u|^2
    pos, box, period = random_cloud(rng, 400, dim, periodic=True)
    d0 = 0.5
    offsets, indices = build_pairs(pos, RE * d0, period, np.zeros(dim))
    vel = rng.standard_normal(pos.shape)
    fluid = rng.random(len(pos)) < 0.7
    everyone = np.ones(len(pos), dtype=bool)
    filt = make_filter(dim, d0=d0)
    out = np.zeros_like(pos)
    filt.change(pos, vel, offsets, indices, period, fluid, everyone, out)
    assert np.all(out[~fluid] == 0.0)
    assert np.abs(out.sum(axis=0)).max() < 1e-12 * np.abs(out).sum()
    filt.change(pos, vel, offsets, indices, period, everyone, everyone, out)
    lap = np.zeros_like(pos)
    ops.vector_laplacian(pos, vel, offsets, indices, filt.re, filt.n0, filt.lambda0, period,
                         everyone, everyone, lap)
    power = float(np.sum(vel * out))
    assert power < 0.0
    assert power == pytest.approx(-0.02 * d0 ** 4 * float(np.sum(lap * lap)), rel=1e-10)


def test_the_scheme_part_builds_the_filter_in_metres():
    case = get_case("hydrostatic")
    p = case.parameters(particle_distance=0.02, scheme="gotoh-1999")
    assert isinstance(build_model(p, case.build(p)).velocity_filter, NoVelocityFilter)
    p = case.parameters(particle_distance=0.02,
                        scheme={"filter": {"kind": "bilaplacian", "strength": 0.01}})
    f = build_model(p, case.build(p)).velocity_filter
    n0, lam = ops.lattice_reference(2, 2.1 * 0.02, 0.02)
    assert (f.strength, f.d0, f.re, f.n0, f.lambda0) == pytest.approx(
        (0.01, 0.02, 0.042, n0, lam), rel=1e-14)


@pytest.mark.parametrize("dim", [2, 3])
def test_the_filter_over_the_inner_list_gives_the_full_lists_bits(dim, rng):
    """The explicit stage hands the filter the inner neighbour list where the filter's
    radius is no longer than the short one (stages/explicit.py): its rows hold the same
    pairs within that radius, sorted as the full list's, so the change is the same to
    the bit with half the candidates; so is it over a pair table of that list."""
    from mpsflow.kernels.pairs import tabulate
    from mpsflow.neighbors import build_lists

    n = 400 if dim == 2 else 1500  # periodic in x, at least three search radii long
    pos, box, period = random_cloud(rng, n, dim, True)
    scale = (n * D0 ** dim / np.prod(box)) ** (1.0 / dim)  # mean spacing D0
    pos *= scale
    period *= scale
    filt = make_filter(dim)
    lists = build_lists(pos, 3.4 * D0, RE * D0 + 0.2 * D0, period, np.zeros(dim))
    vel = rng.standard_normal((n, dim))
    fluid = rng.random(n) < 0.8
    every = np.ones(n, dtype=bool)
    full, inner = np.empty((n, dim)), np.empty((n, dim))
    filt.change(pos, vel, lists.offsets, lists.indices, period, fluid, every, full)
    filt.change(pos, vel, lists.inner_offsets, lists.inner_indices, period, fluid, every,
                inner)
    tabled = np.empty((n, dim))  # and over a pair table of the inner list, as the stage
    table = tabulate(pos, lists.inner_offsets, lists.inner_indices, period, filt.re,
                     displacements=False)
    filt.change(pos, vel, lists.inner_offsets, lists.inner_indices, period, fluid, every,
                tabled, table)
    assert lists.inner_indices.shape[0] < 0.6 * lists.indices.shape[0]
    assert np.count_nonzero(full[fluid]) > 0.9 * full[fluid].size
    assert np.array_equal(full, inner)
    assert np.array_equal(full, tabled)
