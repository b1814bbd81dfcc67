"""Particle regularisation (shifting), chosen once at set-up.

- :class:`NoShifting`: the particles move with the flow only (the paper's method, the
  default).
- :class:`LindShifting`: after the pressure correction each fluid particle moves by the
  Fickian shift of Lind, Xu, Stansby & Rogers (2012), ``dr_i = -A d0 |u_i| dt <grad C>_i``,
  free-surface particles only along the surface (Khayyer, Gotoh & Shimizu 2017); the
  kernel and its formulas: :mod:`mpsflow.kernels.shifting`.  Velocities are not
  corrected for the shift.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class NoShifting:
    """No shift: the step's positions are left as they are."""

    active = False

    def displacement(self, pos, vel, offsets, indices, period, fluid, sources, surface, dt,
                     out) -> None:  # pragma: no cover - never called
        raise RuntimeError("NoShifting has no displacement")


@dataclass(frozen=True)
class LindShifting:
    """Fickian shift with coefficient ``A`` (``coefficient``); radii and lengths in metres.

    ``re`` is the concentration's radius, ``re_normal`` the free-surface normal's,
    ``d0`` the particle distance, ``limit`` the longest shift of one step.
    """

    coefficient: float
    d0: float
    re: float
    re_normal: float
    n0: float
    limit: float
    active = True

    def displacement(self, pos, vel, offsets, indices, period, fluid, sources, surface, dt,
                     out) -> None:
        from ..kernels.shifting import shifting_displacement

        shifting_displacement(pos, vel, offsets, indices, self.re, self.re_normal, self.n0,
                              period, fluid, sources, surface,
                              self.coefficient * self.d0 * dt, self.limit, out)


# the shifting models by their name in the case schema (``shifting``); each is built from
# the coefficient A, d0, the concentration radius and its n0, and the normal's radius
SHIFTINGS = {
    "none": lambda coefficient, d0, re, n0, re_normal: NoShifting(),
    "lind": lambda coefficient, d0, re, n0, re_normal: LindShifting(
        coefficient, d0, re, re_normal, n0, 0.2 * d0),
}


def make_shifting(kind: str, coefficient: float, d0: float, re: float, n0: float,
                  re_normal: float):
    """The shifting model named ``kind`` (one of :data:`SHIFTINGS`; lengths in metres)."""
    try:
        return SHIFTINGS[kind](coefficient, d0, re, n0, re_normal)
    except KeyError:
        raise ValueError(f"unknown shifting '{kind}' (known: {', '.join(SHIFTINGS)})") from None
