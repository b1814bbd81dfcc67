"""Stage 4: free-surface detection (the Dirichlet particles of the pressure equation)."""

from __future__ import annotations

from ..state import Model, State, timed


@timed("number_density")
def detect_free_surface(model: Model, s: State) -> None:
    """Stage 4: the free-surface particles (Dirichlet ``p = 0``), by the scheme's
    detection (``n*_i < beta n0``, :mod:`mpsflow.physics.surface`)."""
    p = s.particles
    model.free_surface.detect(p.number_density, s.pressure_carrier, p.free_surface)
