"""Stage 3: the particle number density at the predicted positions."""

from __future__ import annotations

from ..kernels import operators as ops
from ..state import Model, State, per_particle, timed


@timed("number_density")
def number_density(model: Model, s: State) -> None:
    """Stage 3: ``n*_i`` at the predicted positions (eq. 8)."""
    p = s.particles
    with per_particle():
        ops.number_density(p.pos, s.neighbors.inner_offsets, s.neighbors.inner_indices,
                           model.re_number_density, model.period, p.number_density)
