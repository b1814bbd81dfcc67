"""Stage 7: the pressure correction of velocities and positions."""

from __future__ import annotations

from ..kernels import stages
from ..state import Model, State, per_particle, timed


@timed("correction")
def correct(model: Model, s: State, dt: float) -> None:
    """Stage 7: ``u = u* - (dt/rho) <grad p>``, ``r = r* + dt (u - u*)`` at fluid particles.

    The gradient model is ``model.pressure_gradient``.  Unless
    ``model.surface_walls_in_gradient``, wall particles flagged as free surface (walls
    above the water, ``p = 0``) are left out of its pressure differences: they stand for
    air, and in the corrected gradient their positions would tilt the contact-line
    particles' matrix.  Every pressure carrier still enters the close-pair repulsion.
    """
    p = s.particles
    nl = s.neighbors
    gradient = model.pressure_gradient
    sources = s.pressure_carrier
    if not model.surface_walls_in_gradient:
        sources = s.pressure_carrier & ~(p.free_surface & s.solid)
    with per_particle():
        # the pressure stage's pair tables of these positions, where it made them
        tables = s.tables()
        gradient.evaluate(p.pos, p.pressure, nl.inner_offsets, nl.inner_indices,
                          model.re_gradient, model.n0_gradient, model.period, s.fluid,
                          sources, s.pressure_carrier, s.work, surface=p.free_surface,
                          table=tables.inner if tables else None)
        stages.pressure_correction(p.pos, p.vel, s.work, s.fluid, -dt / model.density, dt)
        if tables is not None:  # the particles have moved
            tables.current = False
