"""The free surface, chosen once at set-up: which particles carry the Dirichlet condition
of the pressure equation (``scheme.free_surface.kind``), and what pressure they carry
(``scheme.free_surface.pressure``).

- :class:`NumberDensitySurface`: ``n*_i < beta n0`` (Koshizuka & Oka 1996), at fluid and
  wall particles.
- :class:`ZeroSurfacePressure`: ``p = 0`` at the surface particles (the paper's).  The
  particles sit half a spacing inside the surface they stand for (a lattice block of
  height ``H`` has its top row at ``H - d0/2``), so the pressure field is that of a
  fluid ``d0/2`` shallower: 4.4 % (relative L2) off ``rho g (H - y)`` in the 20-row
  hydrostatic tank.
- :class:`ExtrapolatedSurfacePressure`: ``p = 0`` on the surface ``d0/2`` beyond the
  surface particles.  A fluid surface particle carries ``p_s = (d0/2) |<grad p>|``, the
  first-order extrapolation from the surface (where ``p`` is constant, so its gradient
  is normal to it) with the previous step's pressure and the corrected gradient
  (linearly exact, :func:`mpsflow.kernels.operators.stabilized_gradient` without its
  repulsion) over the pressure carriers but the walls above the water.  Where the
  particle has less than half the reference number density (spray, a sparse
  neighbourhood) it keeps ``p = 0``.  The values enter the other rows' right-hand side
  (:func:`mpsflow.solvers.assembly.add_dirichlet_values`).  Wall particles on the
  surface (walls above the water) keep 0.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..kernels import operators as ops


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


@dataclass(frozen=True)
class ZeroSurfacePressure:
    """``p = 0`` at the surface particles."""

    def values(self, pos, pressure, offsets, indices, re, n0, period, fluid, solid,
               carriers, surface, number_density, out, table=None) -> np.ndarray | None:
        """The Dirichlet values of the surface particles (none: all zero)."""
        return None


@dataclass(frozen=True)
class ExtrapolatedSurfacePressure:
    """``p = 0`` on the surface, ``d0/2`` beyond the surface particles (``d0`` in m)."""

    d0: float
    n0: float  # the reference number density of the free-surface test
    min_density: float = 0.5  # of n0: sparser surface particles keep p = 0
    min_eigenvalue: float = 0.3  # of the gradient's corrective matrix
    # a distributed run's halo refresh of a per-particle array (mpsflow.parallel): the
    # values of the halo's surface particles are their owners'
    halo: Callable[[np.ndarray], None] | None = field(default=None, compare=False,
                                                      repr=False)

    def values(self, pos, pressure, offsets, indices, re, n0, period, fluid, solid,
               carriers, surface, number_density, out, table=None) -> np.ndarray:
        """``out`` ``(N,)``: ``(d0/2) |<grad p>|`` at fluid surface particles dense enough,
        0 elsewhere; ``pressure`` is the previous step's, ``re`` and ``n0`` the
        gradient's radius and reference number density (``table``, a pair table of the
        list at ``re``, gives the same bits)."""
        active = surface & fluid & (number_density >= self.min_density * self.n0)
        sources = carriers & ~(surface & solid)
        gradient = np.zeros_like(pos)
        ops.stabilized_gradient(pos, pressure, offsets, indices, re, n0, period, active,
                                sources, sources, sources, 0.0, self.min_eigenvalue,
                                gradient, table)
        np.multiply(0.5 * self.d0, np.sqrt((gradient * gradient).sum(axis=1)), out=out)
        out[~active] = 0.0
        if self.halo is not None:
            self.halo(out)
        return out


# the detections by their name in the case schema (scheme.free_surface.kind); each is
# built from beta and n0
SURFACES = {"number-density": NumberDensitySurface}

# the surface pressures (scheme.free_surface.pressure); each is built from d0 and n0
SURFACE_PRESSURES = {
    "zero": lambda d0, n0: ZeroSurfacePressure(),
    "extrapolated": ExtrapolatedSurfacePressure,
}
