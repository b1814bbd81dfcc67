"""Stage 0 (and again after the collision): the neighbour lists; and the pair tables of
the present positions, for stages that evaluate operators several times at them."""

from __future__ import annotations

from ..kernels.pairs import tabulate
from ..state import Model, PairTables, State, timed


def short_radius(model: Model) -> float:
    """The largest radius of the kernels that use the inner neighbour list: number
    density, pressure gradient, velocity divergence and collision (metres)."""
    return max(model.re_number_density, model.re_gradient, model.collision.reach)


@timed("neighbors")
def update_neighbors(model: Model, s: State) -> bool:
    """Rebuild the neighbour lists if the particles moved too far (see
    :class:`mpsflow.neighbors.NeighborList`); the inner list serves the short radius."""
    return s.neighbors.update(s.particles.pos, inner_cutoff=short_radius(model))


def tabulate_pairs(model: Model, s: State) -> PairTables:
    """The pair tables of the present positions (:class:`~mpsflow.state.PairTables`), in
    the arrays of the state's earlier ones.  Whoever moves the particles after them marks
    them stale."""
    p = s.particles
    nl = s.neighbors
    pool = s.table_arrays
    inner = pool["inner"] = tabulate(p.pos, nl.inner_offsets, nl.inner_indices,
                                     model.period, model.re_gradient,
                                     reuse=pool.get("inner"))
    outer = pool["outer"] = tabulate(p.pos, nl.offsets, nl.indices, model.period,
                                     model.re_laplacian, displacements=False,
                                     reuse=pool.get("outer"))
    return PairTables(inner, outer)
