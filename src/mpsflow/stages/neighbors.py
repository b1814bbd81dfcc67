"""Stage 0 (and again after the collision): the neighbour lists."""

from __future__ import annotations

from ..state import Model, State, timed


def short_radius(model: Model) -> float:
    """The largest radius of the kernels that use the inner neighbour list: number
    density, pressure gradient, velocity divergence and collision (metres)."""
    return max(model.re_number_density, model.re_gradient, model.collision.reach)


@timed("neighbors")
def update_neighbors(model: Model, s: State) -> bool:
    """Rebuild the neighbour lists if the particles moved too far (see
    :class:`mpsflow.neighbors.NeighborList`); the inner list serves the short radius."""
    return s.neighbors.update(s.particles.pos, inner_cutoff=short_radius(model))
