"""The options of the floor-mode study (docs/model.md, section 6, last subsection): the
wall pressure set from the fluid (``scheme.walls.pressure = "hydrostatic"``) and the walls
left out of the stabilized gradient's corrected difference (``scheme.gradient.walls``).
Both are off by default."""

import numpy as np

from mpsflow.build import build_model
from mpsflow.cases import get_case
from mpsflow.kernels import operators as ops
from mpsflow.neighbors import NeighborList
from mpsflow.physics.consistency import make_laplacian_correction
from mpsflow.physics.pressure_gradient import StabilizedGradient, make_pressure_gradient
from mpsflow.physics.wall_pressure import HydrostaticWallPressure, SolvedWallPressure


def test_off_by_default():
    case = get_case("hydrostatic")
    p = case.parameters()
    assert p.scheme.walls.pressure == "solved"
    assert p.scheme.gradient.walls
    model = build_model(p, case.build(p))
    assert isinstance(model.walls.pressure, SolvedWallPressure)
    assert make_pressure_gradient("stabilized", 0.01, True, False) == \
        StabilizedGradient(0.01, walls_in_difference=False)


def _cloud(seed=3):
    """A jittered 2D cloud: rows below y = 0 are 'walls', the rest 'fluid'."""
    rng = np.random.default_rng(seed)
    d0 = 0.01
    xs, ys = np.meshgrid(np.arange(10) * d0, (np.arange(10) - 2.5) * d0)
    pos = np.stack([xs.ravel(), ys.ravel()], axis=1)
    pos[:, 0] += rng.uniform(-0.2, 0.2, len(pos)) * d0
    pos[ys.ravel() > 0, 1] += rng.uniform(-0.2, 0.2, (ys.ravel() > 0).sum()) * d0
    return pos, d0


def test_hydrostatic_wall_pressure_is_exact_for_a_hydrostatic_field():
    """Adami, Hu & Adams (2012): p_w = sum w (p_f + rho g . (r_w - r_f)) / sum w, exact
    for p = rho g (H - y) on any cloud: the walls get rho g (H - y_w) to round-off."""
    pos, d0 = _cloud()
    rho, g, H = 1000.0, 9.81, 0.1
    wall = pos[:, 1] < 0.0
    fluid = ~wall
    exact = rho * g * (H - pos[:, 1])
    pressure = np.where(fluid, exact, -1.0)
    nl = NeighborList(cutoff=3.1 * d0, skin=0.0, period=np.zeros(2), lower=pos.min(axis=0))
    nl.update(pos, force=True)
    out = pressure.copy()
    ops.hydrostatic_wall_pressure(pos, pressure, nl.offsets, nl.indices, 3.1 * d0,
                                  np.zeros(2), np.array([0.0, -rho * g]), wall, fluid, out)
    reached = wall & (pos[:, 1] > -2.0 * d0)  # the two wall rows next to the fluid
    assert np.allclose(out[reached], exact[reached], rtol=0.0, atol=1e-9)
    assert np.all(out[fluid] == pressure[fluid])  # the fluid is left as it is


def test_walls_out_of_the_difference_keep_a_linear_pressure_exact():
    """The corrective matrix makes the one-sided fluid cloud at a wall exact for linear
    pressure: with the walls carrying nonsense the gradient at the fluid is still rho g."""
    pos, d0 = _cloud()
    rho, g, H = 1000.0, 9.81, 0.1
    wall = pos[:, 1] < 0.0
    fluid = ~wall
    pressure = np.where(fluid, rho * g * (H - pos[:, 1]), 0.0)
    nl = NeighborList(cutoff=3.1 * d0, skin=0.0, period=np.zeros(2), lower=pos.min(axis=0))
    nl.update(pos, force=True)
    n0, _ = ops.lattice_reference(2, 2.1 * d0, d0)
    out = np.zeros_like(pos)
    carriers = np.ones(len(pos), dtype=np.bool_)
    StabilizedGradient(0.0, walls_in_difference=False).evaluate(
        pos, pressure, nl.offsets, nl.indices, 2.1 * d0, n0, np.zeros(2), fluid, carriers,
        carriers, out)
    inner = fluid & (pos[:, 0] > 2.2 * d0) & (pos[:, 0] < 6.8 * d0) & (pos[:, 1] < 0.06)
    assert np.allclose(out[inner], [0.0, -rho * g], rtol=0.0, atol=1e-6)
    with_walls = np.zeros_like(pos)
    StabilizedGradient(0.0).evaluate(pos, pressure, nl.offsets, nl.indices, 2.1 * d0, n0,
                                     np.zeros(2), fluid, carriers, carriers, with_walls)
    assert np.abs(with_walls[inner] - [0.0, -rho * g]).max() > 1.0  # walls at p = 0 do


def test_hydrostatic_walls_build():
    case = get_case("hydrostatic")
    p = case.parameters(scheme={"name": "stabilized-mixed", "walls": {"pressure":
                                                                      "hydrostatic"}})
    assert isinstance(build_model(p, case.build(p)).walls.pressure, HydrostaticWallPressure)


def test_the_linear_fit_laplacian_is_the_laplacian_of_a_linear_field():
    """``scheme.laplacian.correction_fit``: the Laplacian of each particle's linear fit
    (its corrected gradient) equals the MPS Laplacian for a linear field on a jittered
    cloud wherever the fit is exact, and is zero for it on a full lattice."""
    pos, d0 = _cloud()
    phi = 3.0 + 200.0 * pos[:, 0] - 500.0 * pos[:, 1]
    nl = NeighborList(cutoff=3.1 * d0, skin=0.0, period=np.zeros(2), lower=pos.min(axis=0))
    nl.update(pos, force=True)
    n0g, _ = ops.lattice_reference(2, 2.1 * d0, d0)
    n0l, lam = ops.lattice_reference(2, 3.1 * d0, d0)
    everyone = np.ones(len(pos), dtype=np.bool_)
    grad = np.zeros_like(pos)
    ops.stabilized_gradient(pos, phi, nl.offsets, nl.indices, 2.1 * d0, n0g, np.zeros(2),
                            everyone, everyone, everyone, everyone, 0.0, 0.3, grad)
    exact = np.all(np.abs(grad - [200.0, -500.0]) < 1e-8, axis=1)
    assert exact.mean() > 0.9  # all but a few corners, where the matrix is not applied
    fit = np.zeros(len(pos))
    lap = np.zeros(len(pos))
    ops.linear_fit_laplacian(pos, grad, nl.offsets, nl.indices, 3.1 * d0, n0l, lam,
                             np.zeros(2), everyone, everyone, fit)
    ops.scalar_laplacian(pos, phi, nl.offsets, nl.indices, 3.1 * d0, n0l, lam, np.zeros(2),
                         everyone, everyone, lap)
    assert np.allclose(fit[exact], lap[exact], rtol=0.0, atol=1e-6)
    assert np.abs(lap[exact]).max() > 1e3  # one-sided at the cloud's edges
    assert make_laplacian_correction("gradient-divergence", 3, 1.0, True, 0.5).fit == 0.5


CONS_DS = {"name": "stabilized-mixed", "source": {"relaxation": 0.005},
           "laplacian": {"correction": "gradient-divergence", "correction_passes": 3},
           "collision": {"kind": "dynamic", "distance": 0.95}}


def _row_pressure_curvature(scheme, steps=300):
    """Second differences (Pa) of the row-mean pressures of the periodic channel (12 x 10
    on a floor, d0 = 1 cm) after ``steps`` steps of 6.4 ms with the velocities reset after
    each: ``benchmarks/stability.py --row-response``'s ``pressure_second_differences``."""
    import scipy.sparse.linalg as spla

    from mpsflow.build import build
    from mpsflow.cases import CaseSetup
    from mpsflow.cases.couette import wall_slab
    from mpsflow.geometry import fluid_block, support_layers
    from mpsflow.particles import NO_GROUP, Particles
    from mpsflow.solvers.info import SolveInfo, relative_residual
    from mpsflow.step import step

    class Direct:
        def solve(self, A, b, x0, **options):
            x = spla.spsolve(A.tocsc(), b)
            return x, SolveInfo(1, relative_residual(A, x, b), True)

    d0 = 0.01
    case = get_case("hydrostatic")
    p = case.parameters(particle_distance=d0, end_time=1.0, output_interval=1.0, threads=1,
                        geometry={"width": 12 * d0, "depth": 10 * d0}, scheme=scheme)
    water = fluid_block([0.0, 0.0], [12 * d0, 10 * d0], d0)
    floor = wall_slab([12 * d0], 0.0, -1, support_layers(p), p.scheme.walls.layers, d0,
                      NO_GROUP)
    setup = CaseSetup(Particles.concatenate([water, floor]),
                      period=np.array([12 * d0, 0.0]), lower=np.zeros(2))
    parts = build(p, setup)
    model, s = parts.model, parts.state
    s.solver = Direct()
    for _ in range(steps):
        s.particles.vel[:] = 0.0
        step(model, s, 0.0064)
    part = s.particles
    y = part.pos[s.fluid, 1]
    row = np.rint(y / d0 - 0.5).astype(int)
    pressure = part.pressure[s.fluid]
    means = np.array([pressure[row == r].mean() for r in np.unique(row)])
    return means[:-2] - 2 * means[1:-1] + means[2:]


def test_the_solved_walls_seed_a_row_alternating_pressure():
    """docs/model.md, the floor mode: after 300 steps the consistent scheme's pressure has
    a row-alternating part decaying from the floor (+5.55, -4.79 Pa at rows 1 and 2), whose
    curvature makes the second row slide; with the walls out of the corrected difference
    it is five times smaller (-0.70, 0.99 Pa)."""
    solved = _row_pressure_curvature(CONS_DS)
    assert 4.5 < solved[0] < 6.5 and -5.8 < solved[1] < -3.8
    out = _row_pressure_curvature({**CONS_DS, "gradient": {"walls": False}})
    assert np.abs(out[:4]).max() < 1.5
