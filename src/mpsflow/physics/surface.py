"""Free-surface detection, chosen once at set-up: which particles carry the Dirichlet
condition ``p = 0`` of the pressure equation.

- :class:`NumberDensitySurface`: ``n*_i < beta n0`` (Koshizuka & Oka 1996), at fluid and
  wall particles.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class NumberDensitySurface:
    """Free surface where the number density falls below ``beta n0``."""

    beta: float
    n0: float

    def detect(self, number_density: np.ndarray, carriers: np.ndarray,
               out: np.ndarray) -> None:
        """``out[i]``: particle ``i`` is on the free surface (pressure carriers only)."""
        np.less(number_density, self.beta * self.n0, out=out)
        out &= carriers


# the detections by their name in the case schema (scheme.free_surface.kind); each is
# built from beta and n0
SURFACES = {"number-density": NumberDensitySurface}
