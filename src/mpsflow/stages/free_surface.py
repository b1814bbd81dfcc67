"""Stage 4: free-surface detection (the Dirichlet particles of the pressure equation)."""

from __future__ import annotations

import numpy as np

from ..state import Model, State, timed


@timed("number_density")
def detect_free_surface(model: Model, s: State) -> None:
    """Stage 4: ``n*_i < beta n0`` marks a free-surface particle (Dirichlet ``p = 0``)."""
    p = s.particles
    np.less(p.number_density, model.beta * model.n0, out=p.free_surface)
    p.free_surface &= s.pressure_carrier
