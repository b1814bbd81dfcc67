"""Pressure-gradient models for the correction stage, chosen once at set-up.

- :class:`MinimumPressureGradient`: ``(d/n0) sum_j (p_j - p_hat_i) r_ij/r^2 w`` with
  ``p_hat_i`` the neighbourhood minimum (Koshizuka, Nobe & Oka 1998) or, with
  ``use_minimum=False``, ``p_i`` (the paper's eq. 3).
- :class:`StabilizedGradient`: the corrected (linearly exact) gradient of ``p_j - p_i``
  plus the minimum-pressure repulsion acting only on pairs closer than
  ``stabilizer_radius`` (see :func:`mpsflow.kernels.operators.stabilized_gradient`).

Why the second exists: under a hydrostatic pressure the minimum-pressure term is a
central repulsion of strength ``p_i - p_hat_i ~ 2 rho g d0`` between every pair within
``re``.  Such a preloaded repulsion makes the square lattice unstable to shear (rows
sliding in alternate directions): growth rate ``sqrt(0.88 g/d0)``, about 28/s at
``d0 = 1 cm``, whatever the pressure source or time step (docs/model.md, section 5).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..kernels import operators as ops


@dataclass(frozen=True)
class MinimumPressureGradient:
    """Koshizuka-Nobe-Oka gradient (``use_minimum``) or the paper's plain difference."""

    use_minimum: bool = True

    def evaluate(self, pos, pressure, offsets, indices, re, n0, period, active, sources,
                 carriers, out, surface=None, table=None):
        """The gradient at ``active`` particles into ``out`` (``table`` unused)."""
        ops.scalar_gradient(pos, pressure, offsets, indices, re, n0, period, active, sources,
                            self.use_minimum, out)


@dataclass(frozen=True)
class StabilizedGradient:
    """Corrected gradient plus the close-pair repulsion (``stabilizer_radius`` in metres).

    The corrective matrix is used where the smallest eigenvalue of the moment matrix is
    at least ``min_eigenvalue`` (1 on a full lattice, 1/2 at a flat surface).  Unless
    ``surface_in_minimum``, the free-surface particles (``surface``, ``p = 0``) are left out
    of the minimum ``p_hat`` (they still repel): with them the row below a still surface,
    which sits closer than ``d0`` to it, carries a repulsion preloaded by its whole
    pressure (docs/model.md, section 6).  Unless ``walls_in_difference``, only the fluid
    (``active``) enters the corrected difference, whose corrective matrix makes it exact
    for linear pressure on the one-sided cloud at a wall as well; the walls still repel
    (docs/model.md, section 6, the floor mode).
    """

    stabilizer_radius: float
    min_eigenvalue: float = 0.3
    surface_in_minimum: bool = True
    walls_in_difference: bool = True

    def evaluate(self, pos, pressure, offsets, indices, re, n0, period, active, sources,
                 carriers, out, surface=None, table=None):
        """``sources`` enter the corrected difference; every pressure carrier the
        repulsion, so walls always push back on close fluid particles.  ``table``, a pair
        table of the list at ``re`` (:func:`mpsflow.kernels.pairs.tabulate`), gives the
        same bits without computing the pairs' distances again."""
        if not self.walls_in_difference:
            sources = sources & active
        minimum = carriers
        if not self.surface_in_minimum and surface is not None:
            minimum = carriers & ~surface
        ops.stabilized_gradient(pos, pressure, offsets, indices, re, n0, period, active,
                                sources, carriers, minimum, self.stabilizer_radius,
                                self.min_eigenvalue, out, table)


# The gradient models by their name in the case schema (``pressure_gradient``): each
# is built from the stabilizer radius in metres and whether the free surface enters the
# minimum.  A new model is a class above (or a module of its own) and one entry here; the
# schema takes its allowed values from this.
# (and, for the stabilized one, whether the walls enter its corrected difference)
GRADIENTS = {
    "minimum": lambda stabilizer_radius, surface, walls=True: MinimumPressureGradient(True),
    "paper": lambda stabilizer_radius, surface, walls=True: MinimumPressureGradient(False),
    "stabilized": lambda stabilizer_radius, surface, walls=True: StabilizedGradient(
        stabilizer_radius, surface_in_minimum=surface, walls_in_difference=walls),
}


def make_pressure_gradient(kind: str, stabilizer_radius: float,
                           surface_in_minimum: bool = True, walls_in_difference: bool = True):
    """The gradient model named ``kind`` (one of :data:`GRADIENTS`; radius in metres)."""
    try:
        return GRADIENTS[kind](stabilizer_radius, surface_in_minimum, walls_in_difference)
    except KeyError:
        raise ValueError(f"unknown pressure gradient '{kind}' (known: "
                         f"{', '.join(GRADIENTS)})") from None
