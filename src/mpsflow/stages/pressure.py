"""Stage 5: the pressure Poisson equation, assembled and solved."""

from __future__ import annotations

import numpy as np

from ..physics.dry_walls import mark_dry_walls
from ..solvers.assembly import add_dirichlet_values, laplacian_coefficient, ppe_matrix
from ..solvers.linear import SolveInfo
from ..state import Model, State, per_particle, timer
from .neighbors import tabulate_pairs


def solve_pressure(model: Model, s: State, dt: float) -> SolveInfo:
    """Stage 5: assemble and solve the pressure Poisson equation (warm start)."""
    p = s.particles
    nl = s.neighbors
    source = model.source
    correction = model.laplacian_correction
    if correction.active:  # its operators are evaluated several times at these positions
        with per_particle():
            s.pair_tables = tabulate_pairs(model, s)
    tables = s.tables()
    inner, outer = (tables.inner, tables.outer) if tables is not None else (None, None)
    with per_particle():
        # the pressure of the surface particles, from the previous step's (physics/surface.py)
        known = model.surface_pressure.values(
            p.pos, p.pressure, nl.inner_offsets, nl.inner_indices, model.re_gradient,
            model.n0_gradient, model.period, s.fluid, s.solid, s.pressure_carrier,
            p.free_surface, p.number_density, s.surface_values, inner)
        # the weight of the density term and the divergence of the source (physics/source.py)
        relaxation, divergence = source.terms(model, s, dt)
        # walls whose pressure is set from the fluid are Dirichlet rows too
        # (physics/wall_pressure.py); the others are solved
        wall_pressure = model.walls.pressure
        dirichlet = p.free_surface
        if wall_pressure.active:
            set_walls = s.solid & s.pressure_carrier & ~p.free_surface
            dirichlet = p.free_surface | set_walls
        with timer(s, "assembly"):
            A, rhs = ppe_matrix(
                p.pos, nl.offsets, nl.indices, model.period, s.row_of, dirichlet,
                p.number_density, re=model.re_laplacian, n0_number_density=model.n0,
                n0_laplacian=model.n0_laplacian, lambda0=model.lambda0, density=model.density,
                dt=dt, relaxation=relaxation, compressibility=source.compressibility,
                n_rows=s.n_rows, divergence=divergence, hint=s.matrix_row_lengths,
                rows=s.rows, table=outer)
        if known is not None:  # their identity rows and the columns dropped for them
            _impose(model, s, rhs, p.free_surface, p.free_surface, known)
        # dry walls carry no source (physics/dry_walls.py)
        s.dry[:] = False
        mark_dry_walls(p.pos, nl.offsets, nl.indices, model.re_laplacian, model.period,
                       s.solid, s.fluid, s.dry)
    s.matrix_row_lengths = np.diff(A.indptr).astype(np.int32)
    base = rhs.copy() if correction.active or wall_pressure.active else rhs
    passes = correction.passes if correction.active else 1
    for k in range(passes):
        defect = correction.active and (k > 0 or correction.memory)
        if wall_pressure.active or defect:  # this pass's right-hand side, afresh
            rhs = base.copy()
        if wall_pressure.active:
            with per_particle():
                # the walls' values from the latest fluid pressure
                wall_pressure.values(model, s, p.pressure)
        if defect:
            # physics/consistency.py: the defect of the latest pressure
            with per_particle():
                correction.add_defect(model, s, p.free_surface, rhs, known)
        if wall_pressure.active:
            with per_particle():
                _impose(model, s, rhs, set_walls, dirichlet,
                        np.where(set_walls, p.pressure, 0.0))
        rhs[s.row_of[s.dry]] = 0.0
        x0 = p.pressure[s.rows] if s.n_rows < p.n else p.pressure
        # the passes before the last to the correction's own tolerance, where it has one
        loose = k < passes - 1 and correction.tolerance > 0.0
        with timer(s, "solve"):
            x, info = s.solver.solve(A, rhs, x0, keep=k < passes - 1,
                                     tolerance=correction.tolerance if loose else None)
        if s.n_rows < p.n:
            p.pressure[s.rows] = x
            p.pressure[s.dummies] = 0.0
        else:
            p.pressure[:] = x
    if source.clip_negative:
        np.maximum(p.pressure, 0.0, out=p.pressure)
    return info


def _impose(model: Model, s: State, rhs: np.ndarray, rows: np.ndarray,
            columns: np.ndarray, values: np.ndarray) -> None:
    """Dirichlet values in ``rhs``: the identity rows of the particles ``rows`` get their
    ``values``, and the other rows the terms of the columns the matrix dropped for the
    particles ``columns`` (:func:`~mpsflow.solvers.assembly.add_dirichlet_values`)."""
    p = s.particles
    nl = s.neighbors
    rhs[s.row_of[rows]] = values[rows]
    tables = s.tables()
    add_dirichlet_values(p.pos, nl.offsets, nl.indices, model.re_laplacian, model.period,
                         s.row_of, columns, values,
                         laplacian_coefficient(model.dim, model.lambda0, model.n0_laplacian,
                                               model.density), rhs,
                         tables.outer if tables is not None else None)
