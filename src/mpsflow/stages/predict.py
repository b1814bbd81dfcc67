"""Stage 1b: the predicted velocities and positions; walls follow their motion."""

from __future__ import annotations

from ..kernels import stages
from ..state import Model, State, per_particle, timed


@timed("predict_collide")
def predict(model: Model, s: State, dt: float) -> None:
    """Stage 1b: ``u* = u + dt acc``, ``r* = r + dt u*`` for fluid; walls follow their motion."""
    p = s.particles
    with per_particle():
        stages.predict(p.pos, p.vel, s.acc, s.fluid, dt)
    for wall in model.moving_walls:
        wall.move(p, s.time, dt)
