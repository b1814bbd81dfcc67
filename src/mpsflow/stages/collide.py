"""Stage 2: the collision correction of close fluid pairs."""

from __future__ import annotations

from ..kernels import operators as ops
from ..kernels import stages
from ..state import Model, State, per_particle, timed


@timed("predict_collide")
def collide(model: Model, s: State, dt: float) -> None:
    """Stage 2: collision correction of fluid pairs closer than ``collision_distance``."""
    if model.collision_distance is None:
        return
    p = s.particles
    nl = s.neighbors
    with per_particle():
        ops.collision(p.pos, p.vel, nl.inner_offsets, nl.inner_indices, model.period,
                      s.fluid, s.solid, model.collision_distance, model.restitution, s.mass,
                      s.work)
        stages.move_to_velocity(p.pos, p.vel, s.work, s.fluid, dt)
