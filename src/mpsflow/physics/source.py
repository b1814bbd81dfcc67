"""The source of the pressure Poisson equation, chosen once at set-up (MODEL.md eq. 9).

- :class:`DensitySource`: the number-density source of the paper (sign corrected),
  ``(gamma/dt^2) (n*_i - n0)/n0``, with the compressibility ``alpha`` on the diagonal.
- :class:`MixedSource`: the velocity divergence ``-(1/dt) <div u*>_i`` plus the same
  density term as a weak correction (Tanaka & Masunaga 2010).

Both say whether negative pressures are set to zero after the solve (``clip_negative``).
The matrix and right-hand side are assembled by :func:`mpsflow.solvers.assembly.ppe_matrix`
from what the source gives it: the weights and, for the mixed source, the divergence.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..kernels import operators as ops


@dataclass(frozen=True)
class DensitySource:
    """Number-density source with relaxation ``gamma`` (``relaxation``)."""

    relaxation: float
    compressibility: float  # alpha (1/Pa)
    clip_negative: bool

    def divergence(self, pos, vel, offsets, indices, re, n0, period, carriers,
                   out: np.ndarray) -> np.ndarray | None:
        """The velocity divergence the source needs (none)."""
        return None


@dataclass(frozen=True)
class MixedSource(DensitySource):
    """Velocity divergence plus the weak density term."""

    def divergence(self, pos, vel, offsets, indices, re, n0, period, carriers,
                   out: np.ndarray) -> np.ndarray:
        """``<div u*>_i`` at every pressure carrier, into ``out``."""
        ops.vector_divergence(pos, vel, offsets, indices, re, n0, period, carriers, carriers,
                              out)
        return out


# the sources by their name in the case schema (scheme.source.kind); each is built from
# the relaxation, the compressibility and clip_negative
SOURCES = {"density": DensitySource, "mixed": MixedSource}
