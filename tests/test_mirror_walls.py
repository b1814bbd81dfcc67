"""Mirror walls in the viscous term (scheme.walls.kind = "mirror", Morris, Fox & Zhu 1997):
the wall frame of a tank, exactness for a velocity linear in the distance from the wall,
and the channel start-ups against their series (Morris et al. 1997 eqs. 21-22,
mpsflow.analysis.channel).  The kernel against its NumPy twin: tests/test_operators.py."""

import numpy as np
import pytest

from mpsflow.analysis.channel import (
    binned_profile,
    couette_startup,
    poiseuille_startup,
    profile_at,
)
from mpsflow.build import build_model
from mpsflow.cases import get_case
from mpsflow.geometry import WallBox, open_tank
from mpsflow.kernels import stages
from mpsflow.kernels.operators import lattice_reference
from mpsflow.neighbors import build_pairs
from mpsflow.params import ParameterError
from mpsflow.physics.wall_treatment import MirrorWalls, ParticleWalls
from mpsflow.simulation import Simulation

L = 1.0e-3
NU = 1.0e-6
CHECK_TIMES = (0.0225, 0.045, 0.1125, 0.225)


def test_the_frame_of_an_open_tank():
    box = open_tank([0.0, 0.0], [4.0, 2.0])
    normal, depth = box.frame(np.array([[1.0, -0.5], [-1.5, 3.0], [-0.5, -0.5], [5.0, 1.0],
                                        [2.0, 1.0]]))
    # floor, left wall above the water line (open top), corner, right wall, inside
    np.testing.assert_allclose(depth, [0.5, 1.5, np.sqrt(0.5), 1.0, 0.0])
    s = 1 / np.sqrt(2)
    np.testing.assert_allclose(normal, [[0, 1], [1, 0], [s, s], [-1, 0], [0, 0]])


def test_mirror_is_exact_for_a_velocity_linear_in_the_wall_distance():
    # a lattice above a floor at y = 0 (walls at -(k + 1/2) d0) moving at u_w, the fluid
    # at u = u_w + G y: the mirrored Laplacian of u is 0 at every fluid row, as it is
    # for the odd extension; the plain one is not
    d0, re = 0.1, 3.1 * 0.1
    xs = np.arange(30) * d0
    ys = (np.arange(-4, 8) + 0.5) * d0
    pos = np.array([(x, y) for x in xs for y in ys])
    period = np.array([30 * d0, 0.0])
    fluid = pos[:, 1] > 0
    u_w, G = 0.3, 2.0
    vel = np.zeros_like(pos)
    vel[:, 0] = np.where(fluid, u_w + G * pos[:, 1], u_w)
    normal, depth = WallBox((-np.inf, 0.0), (np.inf, np.inf)).frame(pos)
    offsets, indices = build_pairs(pos, re, period, np.zeros(2))
    zero = np.zeros_like(pos)
    n0, lam = lattice_reference(2, re, d0)
    coef = 4.0 / (lam * n0)
    mirrored, plain = np.empty_like(pos), np.empty_like(pos)
    stages.explicit_acceleration_mirrored(pos, vel, offsets, indices, re, coef, period, fluid,
                                          normal, depth, 10.0, zero, np.zeros(2), mirrored)
    stages.explicit_acceleration(pos, vel, offsets, indices, re, coef, period, fluid, zero,
                                 np.zeros(2), plain)
    rows = fluid & (pos[:, 1] < 8 * d0 - re)  # the lattice's own top is not a wall
    assert np.abs(mirrored[rows]).max() < 1e-9 * G / d0
    assert np.abs(plain[rows]).max() > 0.1 * G / d0  # the first rows feel the walls


def test_mirror_needs_the_cases_wall_lines():
    case = get_case("jet")
    p = case.parameters(particle_distance=0.02, scheme={"walls": {"kind": "mirror"}})
    setup = case.build(p)
    assert setup.wall_region is None
    with pytest.raises(ParameterError, match="scheme.walls.kind = 'mirror' needs"):
        build_model(p, setup)
    q = get_case("dam-break").parameters(particle_distance=0.0292)
    assert isinstance(build_model(q, get_case("dam-break").build(q)).walls, ParticleWalls)


def channel(case: str, n_across: int, **drive):
    c = get_case(case)
    d0 = L / n_across
    p = c.parameters(particle_distance=d0, threads=1, output={"vtu": False},
                     end_time=max(CHECK_TIMES), geometry={"length": 12 * d0},
                     scheme={"walls": {"kind": "mirror"}})
    sim = Simulation(p, c.build(p))
    assert isinstance(sim.model.walls, MirrorWalls)
    profiles = {}
    for t in CHECK_TIMES:
        sim.run(t)
        f = sim.particles.fluid
        profiles[t] = binned_profile(sim.particles.pos[f, -1], sim.particles.vel[f, 0], 0.0,
                                     L, n_across)[:2]
    return p, profiles


def test_poiseuille_startup_with_mirror_walls_at_L25():
    # the target: within 2 % of the series at all four times at L/25 (the
    # particle walls give +0.2, +1.2, +4.3, +7.6 %, tests/test_channel_flows.py);
    # measured with mirror walls: -0.06, -0.01, +0.16, +0.28 %
    p, profiles = channel("poiseuille", 25)
    force = p.gravity[0]
    for t in CHECK_TIMES:
        centres, u = profiles[t]
        expected = poiseuille_startup(np.array([L / 2]), t, L, force, NU)[0]
        assert abs(profile_at(centres, u, np.array([L / 2]))[0] / expected - 1) <= 0.02, t


def test_couette_startup_with_mirror_walls_at_L25():
    # at y = L/4, L/2, 3L/4 against the series, tolerance 1 % of V (the particle walls
    # are up to 4.8 % off at L/25); measured: at most 0.14 %
    p, profiles = channel("couette", 25)
    V = p.geometry.wall_speed
    y = np.array([L / 4, L / 2, 3 * L / 4])
    for t in CHECK_TIMES:
        centres, u = profiles[t]
        err = (profile_at(centres, u, y) - couette_startup(y, t, L, V, NU)) / V
        assert np.all(np.abs(err) <= 0.01), (t, err)
