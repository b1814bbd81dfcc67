"""Stage 0 (and again after the collision): the neighbour lists."""

from __future__ import annotations

from ..state import Model, State, timed


def short_radius(model: Model) -> float:
    """The largest radius of the kernels that use the inner neighbour list: number
    density, pressure gradient, velocity divergence and collision (metres)."""
    radii = [model.re_number_density, model.re_gradient]
    if model.collision_distance is not None:
        radii.append(model.collision_distance)
    return max(radii)


@timed("neighbors")
def update_neighbors(model: Model, s: State) -> bool:
    """Rebuild the neighbour lists if the particles moved too far (see
    :class:`mpsflow.neighbors.NeighborList`); the inner list serves the short radius."""
    return s.neighbors.update(s.particles.pos, inner_cutoff=short_radius(model))
