"""Stage 5: the pressure Poisson equation, assembled and solved."""

from __future__ import annotations

import numpy as np

from ..kernels import operators as ops
from ..physics.dry_walls import mark_dry_walls
from ..solvers.assembly import ppe_matrix
from ..solvers.linear import SolveInfo
from ..state import Model, State, per_particle, timer


def solve_pressure(model: Model, s: State, dt: float) -> SolveInfo:
    """Stage 5: assemble and solve the pressure Poisson equation (warm start)."""
    p = s.particles
    nl = s.neighbors
    divergence = None
    with per_particle():
        if model.mixed_source:
            divergence = s.divergence
            ops.vector_divergence(p.pos, p.vel, nl.inner_offsets, nl.inner_indices,
                                  model.re_gradient, model.n0_gradient, model.period,
                                  s.pressure_carrier, s.pressure_carrier, divergence)
        with timer(s, "assembly"):
            A, rhs = ppe_matrix(
                p.pos, nl.offsets, nl.indices, model.period, s.row_of, p.free_surface,
                p.number_density, re=model.re_laplacian, n0_number_density=model.n0,
                n0_laplacian=model.n0_laplacian, lambda0=model.lambda0, density=model.density,
                dt=dt, relaxation=model.relaxation, compressibility=model.compressibility,
                n_rows=s.n_rows, divergence=divergence, hint=s.matrix_row_lengths,
                rows=s.rows)
        # dry walls carry no source (physics/dry_walls.py)
        s.dry[:] = False
        mark_dry_walls(p.pos, nl.offsets, nl.indices, model.re_laplacian, model.period,
                       s.solid, s.fluid, s.dry)
    s.matrix_row_lengths = np.diff(A.indptr).astype(np.int32)
    correction = model.laplacian_correction
    source = rhs.copy() if correction.active else rhs
    for k in range(correction.passes if correction.active else 1):
        if correction.active and (k > 0 or correction.memory):
            # physics/consistency.py: the defect of the latest pressure
            rhs = source.copy()
            with per_particle():
                correction.add_defect(model, s, p.free_surface, rhs)
        rhs[s.row_of[s.dry]] = 0.0
        x0 = p.pressure[s.rows] if s.n_rows < p.n else p.pressure
        with timer(s, "solve"):
            x, info = s.solver.solve(A, rhs, x0)
        if s.n_rows < p.n:
            p.pressure[s.rows] = x
            p.pressure[s.dummies] = 0.0
        else:
            p.pressure[:] = x
    if model.clip_negative_pressure:
        np.maximum(p.pressure, 0.0, out=p.pressure)
    return info
