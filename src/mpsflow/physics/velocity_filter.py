"""A particle-scale velocity filter, chosen once at set-up (``scheme.filter``).

- :class:`NoVelocityFilter`: the velocities are the equations' (the paper's method).
- :class:`BiLaplacianFilter`: before the prediction each fluid particle's velocity
  changes by ``du_i = -beta d0^4 (L_f (L u))_i`` a step, with ``L`` the MPS Laplacian
  (eq. 4) over every particle within ``re`` (walls with their velocity) and ``L_f`` the
  same over the fluid only.  A hyperviscosity: on the lattice a velocity mode with
  ``d0^2 L u = -kappa u`` is multiplied by ``1 - beta kappa^2`` a step, so rows sliding
  in turn (``kappa = 3.65`` at ``re = 2.1 d0``) lose 27 % a step at ``beta = 0.02``,
  while a wave of 16 spacings loses ``4.6e-4`` of itself a step and one of ``l`` spacings
  about ``beta (2 pi/l)^4``; a velocity quadratic in position, whose ``L u`` is
  constant, is untouched where ``L`` is exact.  Its sum over the fluid is zero (momentum
  is kept; ``L_f`` is a sum of antisymmetric pair terms) and ``sum u . du <= 0`` in the
  interior, so it only dissipates.

Why it exists: the consistent pressure equation (``scheme.laplacian.correction``) holds
still water at the adaptive step, but slow modes of one particle row (the second row
above a floor sliding over the first, 1-3/s) grow from a pressure part that the
gradient does not see and end a wide tank after about 4 s; a physical viscosity of
``2e-4 m^2/s`` (200 times water's) stops them; this filter stops them and leaves the
flow on scales of many spacings nearly alone (docs/model.md, section 6).  Its strength is
per step, not a rate, as with the density filters of SPH codes: it acts as a viscosity
``beta d0^4 k^2/dt`` on a mode of wavenumber ``k``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..kernels import operators as ops


@dataclass(frozen=True)
class NoVelocityFilter:
    """No filter."""

    active = False

    def change(self, pos, vel, offsets, indices, period, fluid, everyone,
               out, table=None) -> None:  # pragma: no cover - never called
        raise RuntimeError("NoVelocityFilter has no change")


@dataclass(frozen=True)
class BiLaplacianFilter:
    """``du = -beta d0^4 L_f (L u)`` a step (module doc); radius ``re`` in metres with its
    lattice ``n0`` and ``lambda0`` (m^2)."""

    strength: float
    d0: float
    re: float
    n0: float
    lambda0: float
    active = True
    # a distributed run's halo refresh of a per-particle array (mpsflow.parallel): the
    # second Laplacian reads the first at neighbours
    halo: Callable[[np.ndarray], None] | None = field(default=None, compare=False,
                                                      repr=False)

    def change(self, pos, vel, offsets, indices, period, fluid, everyone, out,
               table=None) -> None:
        """``out`` (N, dim): the velocity change of one step at fluid particles, zero
        elsewhere; ``table``, a pair table of the list at ``re``
        (:func:`mpsflow.kernels.pairs.tabulate`), gives the same bits."""
        first = np.zeros_like(vel)
        ops.vector_laplacian(pos, vel, offsets, indices, self.re, self.n0, self.lambda0,
                             period, fluid, everyone, first, table)
        if self.halo is not None:
            self.halo(first)
        ops.vector_laplacian(pos, first, offsets, indices, self.re, self.n0, self.lambda0,
                             period, fluid, fluid, out, table)
        out *= -self.strength * self.d0 ** 4


# the filters by their name in the case schema (scheme.filter.kind); each is built from
# the strength, d0, the radius (m) and its lattice n0 and lambda0
VELOCITY_FILTERS = {
    "none": lambda strength, d0, re, n0, lambda0: NoVelocityFilter(),
    "bilaplacian": lambda strength, d0, re, n0, lambda0: BiLaplacianFilter(
        strength, d0, re, n0, lambda0),
}
