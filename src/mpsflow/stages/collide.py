"""Stage 2: the collision correction of close fluid pairs."""

from __future__ import annotations

from ..state import Model, State, per_particle, timed


@timed("predict_collide")
def collide(model: Model, s: State, dt: float) -> None:
    """Stage 2: the scheme's collision correction of close fluid pairs
    (:mod:`mpsflow.physics.collision`)."""
    p = s.particles
    nl = s.neighbors
    with per_particle():
        model.collision.apply(p.pos, p.vel, nl.inner_offsets, nl.inner_indices, model.period,
                              s.fluid, s.solid, s.mass, s.work, dt)
