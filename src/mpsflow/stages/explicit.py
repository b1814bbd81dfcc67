"""Stage 1a: the explicit forces (viscosity, gravity, SPS) and the velocity filter."""

from __future__ import annotations

from ..kernels.pairs import tabulate
from ..state import Model, State, per_particle, timed
from .neighbors import short_radius


@timed("explicit_forces")
def explicit_forces(model: Model, s: State) -> None:
    """Stage 1a: ``acc = nu lap u + g + F_sps`` at fluid particles (eq. 9, explicit part)."""
    p = s.particles
    nl = s.neighbors
    coef = model.viscosity * 2.0 * model.dim / (model.lambda0 * model.n0_laplacian)
    with per_particle():
        model.closure.acceleration(p.pos, p.vel, p.kind, nl.offsets, nl.indices, model.d0,
                                   model.n0_sps, model.period, s.sps_force,
                                   s.eddy_viscosity, s.sps_k)
        model.walls.viscous(p.pos, p.vel, nl.offsets, nl.indices, model.re_laplacian, coef,
                            model.period, s.fluid, s.sps_force, model.gravity, s.acc)


def filter_velocity(model: Model, s: State) -> None:
    """Stage 1a, last: the velocity filter's change of one step
    (:mod:`mpsflow.physics.velocity_filter`) added to the velocities, from which the
    prediction goes on; nothing (not even a timer entry) without a filter.  It is not in
    the explicit acceleration, so the energy budget counts what it dissipates in the
    numerical part, not as viscous work (which reads that acceleration)."""
    if model.velocity_filter.active:
        _filter(model, s)


@timed("explicit_forces")
def _filter(model: Model, s: State) -> None:
    p = s.particles
    nl = s.neighbors
    # the inner list where it holds the filter's pairs (its radius no longer than the
    # short one): the same pairs in the same order as the full list's, half the candidates
    offsets, indices = nl.offsets, nl.indices
    if model.velocity_filter.re <= short_radius(model):
        offsets, indices = nl.inner_offsets, nl.inner_indices
    with per_particle():
        # its two Laplacians over one pair table of these positions (the same bits)
        table = s.table_arrays["filter"] = tabulate(
            p.pos, offsets, indices, model.period, model.velocity_filter.re,
            displacements=False, reuse=s.table_arrays.get("filter"))
        model.velocity_filter.change(p.pos, p.vel, offsets, indices, model.period,
                                     s.fluid, s.everyone, s.work, table)
    p.vel += s.work
