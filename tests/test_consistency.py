"""The deferred correction of the PPE Laplacian (physics/consistency.py): off by default,
and the still-water fixed point of the step it gives is the undistorted lattice
(``n* = n0``) at a large step, where the MPS Laplacian's is strained."""

import numpy as np
import pytest

from mpsflow.build import build, build_model
from mpsflow.cases import CaseSetup, get_case
from mpsflow.cases.couette import wall_slab
from mpsflow.geometry import fluid_block, support_layers
from mpsflow.particles import NO_GROUP, Particles
from mpsflow.physics.consistency import (
    GradientDivergenceCorrection,
    NoLaplacianCorrection,
    make_laplacian_correction,
)
from mpsflow.step import step

REMEDY = {"name": "stabilized-mixed"}


def test_off_by_default():
    case = get_case("dam-break")
    p = case.parameters()
    assert p.scheme.laplacian.correction == "none"
    assert isinstance(build_model(p, case.build(p)).laplacian_correction,
                      NoLaplacianCorrection)
    assert make_laplacian_correction("gradient-divergence", 3, 0.9, False) == \
        GradientDivergenceCorrection(3, 0.9, False)
    with pytest.raises(ValueError):
        make_laplacian_correction("nonsense")


def settled_channel(correction: str, dt: float, steps: int = 150):
    """A periodic channel of 12 x 8 particles on a floor, stepped with the velocities
    reset after every step: the fixed point of the step with ``u = 0``."""
    d0 = 0.01
    case = get_case("hydrostatic")
    p = case.parameters(particle_distance=d0, end_time=1.0, output_interval=1.0,
                        solver={"tolerance": 1e-10},
                        scheme={**REMEDY, "laplacian": {"correction": correction}})
    water = fluid_block([0.0, 0.0], [12 * d0, 8 * d0], d0)
    floor = wall_slab([12 * d0], 0.0, -1, support_layers(p), p.scheme.walls.layers, d0, NO_GROUP)
    setup = CaseSetup(Particles.concatenate([water, floor]),
                      period=np.array([12 * d0, 0.0]), lower=np.zeros(2))
    parts = build(p, setup)
    model, s = parts.model, parts.state
    for _ in range(steps):
        s.particles.vel[:] = 0.0
        step(model, s, dt)
    part = s.particles
    inner = s.fluid & ~part.free_surface
    return part.number_density[inner] / model.n0 - 1.0, part


def test_the_fixed_point_is_the_undistorted_lattice_at_a_large_step():
    dt = 0.2 * np.sqrt(0.01 / 9.81)  # the adaptive step of still water, 6.4 ms
    strain, part = settled_channel("gradient-divergence", dt)
    assert np.abs(strain).max() < 1e-3
    plain, _ = settled_channel("none", dt)
    assert np.abs(plain).max() > 1e-2  # rows next to the floor and the surface


def test_the_defect_reads_the_surface_at_its_dirichlet_values():
    # with the surface pressure extrapolated (p = 0 on the surface d0/2 beyond the surface
    # particles), the defect of the last pressure must see the surface particles at the
    # values the solve gives them, not at 0: read at 0 they put a step of rho g d0/2 into
    # the rows below, and the consistent scheme with the extrapolated surface ran away in
    # the still tank at 1.4 s (10 s now, docs/model.md section 6)
    case = get_case("hydrostatic")
    p = case.parameters(scheme={"name": "consistent"})
    assert p.scheme.free_surface.pressure == "extrapolated"
    parts = build(p, case.build(p))
    model, s = parts.model, parts.state
    step(model, s, 1e-3)
    part = s.particles
    surface = part.free_surface.copy()
    assert surface.sum() >= 20  # the top row
    part.pressure[:] = model.density * 9.81 * (0.2 - part.pos[:, 1])
    known = np.where(surface, part.pressure, 0.0)
    correction = model.laplacian_correction
    rows = s.fluid & ~surface
    reference = correction.defect(model, s, surface, known)
    part.pressure[surface] = 123.0  # a stale value: the known one must be read instead
    assert np.array_equal(correction.defect(model, s, surface, known), reference)
    at_zero = correction.defect(model, s, surface)
    below = rows & (part.pos[:, 1] > 0.2 - 3.5 * p.particle_distance)
    assert np.abs(at_zero[below] - reference[below]).max() > 1.0  # what the values fix
    deep = rows & (part.pos[:, 1] < 0.2 - 5.5 * p.particle_distance)  # beyond their reach
    assert np.array_equal(at_zero[deep], reference[deep])


def test_the_pair_tables_live_from_the_pressure_stage_to_the_correction():
    """The pressure stage of the consistent scheme makes the pair tables of the predicted
    positions, and the correction stage, which moves the particles, marks them stale: a
    stage after it (or the next step before its own pressure stage) never reads pairs
    of old positions.  Within the step the defect reads the tables' pairs, so it gives
    what the neighbour lists give, to the bit, at those positions."""
    case = get_case("hydrostatic")
    p = case.parameters(scheme={"name": "consistent"})
    parts = build(p, case.build(p))
    model, s = parts.model, parts.state
    assert s.tables() is None
    step(model, s, 1e-3)
    tables = s.pair_tables
    assert tables is not None and not tables.current and s.tables() is None
    step(model, s, 1e-3)
    assert s.pair_tables is not tables and s.tables() is None  # made anew each step
    part = s.particles
    known = np.zeros(part.n)
    from_lists = model.laplacian_correction.defect(model, s, part.free_surface, known)
    from mpsflow.stages.neighbors import tabulate_pairs

    s.pair_tables = tabulate_pairs(model, s)  # of the present positions
    from_tables = model.laplacian_correction.defect(model, s, part.free_surface, known)
    assert np.count_nonzero(from_lists) > part.n // 4
    assert np.array_equal(from_lists, from_tables)
    # the 1999 scheme makes none
    p99 = case.parameters(scheme={"name": "gotoh-1999"})
    parts99 = build(p99, case.build(p99))
    step(parts99.model, parts99.state, 1e-3)
    assert parts99.state.pair_tables is None
