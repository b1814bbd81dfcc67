"""Particle shifting (Lind et al. 2012 with a tangential free surface): the numba kernel
against its NumPy twin on random clouds, no shift on a uniform lattice, surface particles
shifting only along the surface, and the scheme part off by default."""

import numpy as np
import pytest
from conftest import lattice, random_cloud

from mpsflow.build import build_model
from mpsflow.cases import get_case
from mpsflow.kernels import reference as ref
from mpsflow.kernels.shifting import shifting_displacement
from mpsflow.neighbors import build_pairs
from mpsflow.physics.shifting import LindShifting, NoShifting
from mpsflow.simulation import Simulation


def kernel(pos, vel, re, re_normal, n0, period, active, source, surface, coef, limit):
    offsets, indices = build_pairs(pos, max(re, re_normal), period, np.zeros(pos.shape[1]))
    out = np.full_like(pos, np.nan)
    shifting_displacement(pos, vel, offsets, indices, re, re_normal, n0, period, active,
                          source, surface, coef, limit, out)
    return out


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("periodic", [False, True])
@pytest.mark.parametrize("limit", [10.0, 0.05])
def test_kernel_matches_the_twin_on_a_random_cloud(rng, dim, periodic, limit):
    n = 150 if dim == 2 else 300
    pos, _, period = random_cloud(rng, n, dim, periodic)
    vel = rng.normal(size=(n, dim))
    vel[::7] = 0.0
    active = rng.random(n) < 0.8
    source = rng.random(n) < 0.9
    surface = rng.random(n) < 0.3
    args = (pos, vel, 1.3, 1.9, 7.0, period, active, source, surface, 0.02, limit)
    got = kernel(*args)
    want = ref.shifting_displacement(*args)
    assert np.abs(got).max() > 0.0
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-14)
    assert np.all(got[~active] == 0.0)
    assert np.all(np.linalg.norm(got, axis=1) <= limit * (1 + 1e-12))


@pytest.mark.parametrize("dim", [2, 3])
def test_a_uniform_lattice_does_not_shift(dim):
    side = 12 if dim == 2 else 9
    pos = lattice(dim, side)
    n = len(pos)
    inner = np.all((pos >= 3.1) & (pos <= side - 1 - 3.1), axis=1)
    vel = np.ones((n, dim))
    out = kernel(pos, vel, 2.1, 3.1, 10.0, np.zeros(dim), inner, np.ones(n, bool),
                 np.zeros(n, bool), 1.0, 10.0)
    assert inner.sum() > 0
    assert np.abs(out).max() < 1e-12


@pytest.mark.parametrize("dim", [2, 3])
def test_free_surface_particles_shift_along_the_surface(rng, dim):
    # a block of water under a flat surface, jittered so that the shifts are not zero
    side = 10 if dim == 2 else 7
    pos = lattice(dim, side) + rng.normal(scale=0.05, size=(side**dim, dim))
    n = len(pos)
    top = np.isclose(np.round(pos[:, -1]), side - 1)
    vel = rng.normal(size=(n, dim))
    period = np.zeros(dim)
    everyone = np.ones(n, bool)
    free = kernel(pos, vel, 2.1, 3.1, 10.0, period, everyone, everyone, top, 0.5, 10.0)
    plain = kernel(pos, vel, 2.1, 3.1, 10.0, period, everyone, everyone,
                   np.zeros(n, bool), 0.5, 10.0)
    # the surface normal the shift is projected against (radius re_normal)
    for i in np.nonzero(top)[0]:
        dx = pos - pos[i]
        r = np.linalg.norm(dx, axis=1)
        use = (r > 0) & (r <= 3.1)
        m = (dx[use] * ((3.1 / r[use] - 1) / r[use] ** 2)[:, None]).sum(axis=0)
        m /= np.linalg.norm(m)
        assert abs(free[i] @ m) < 1e-12 * max(1.0, np.linalg.norm(plain[i]))
        if np.all((pos[i, :-1] > 3) & (pos[i, :-1] < side - 4)):  # away from the sides
            assert m[-1] < -0.9  # it points into the water
            # left alone, a surface particle would move out of the water
            assert plain[i] @ m < 0.0
    assert np.abs(free[top]).max() > 1e-3
    np.testing.assert_array_equal(free[~top], plain[~top])


def test_shifting_is_off_by_default_and_built_when_chosen():
    case = get_case("dam-break")
    p = case.parameters()
    assert p.scheme.shifting.kind == "none"
    assert build_model(p, case.build(case.parameters(particle_distance=0.073))).shifting \
        == NoShifting()
    q = case.parameters(particle_distance=0.0146,
                        scheme={"shifting": {"kind": "lind", "coefficient": 3.0}})
    model = build_model(q, case.build(q))
    assert isinstance(model.shifting, LindShifting)
    assert model.shifting.coefficient == 3.0
    assert model.shifting.limit == pytest.approx(0.2 * q.particle_distance)
    assert model.shifting.re == pytest.approx(q.scheme.gradient.radius * q.particle_distance)


def test_a_dam_break_runs_with_shifting():
    case = get_case("dam-break")
    p = case.parameters(particle_distance=0.146 / 10, end_time=0.05, output_interval=1.0,
                        scheme={"shifting": {"kind": "lind"}})
    sim = Simulation(p, case.build(p))
    sim.run()
    part = sim.particles
    assert np.isfinite(part.pos).all()
    assert sim.stats.steps > 3
