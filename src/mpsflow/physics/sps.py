"""Turbulence closures: the SPS Smagorinsky model (Gotoh, Sakai & Shibahara) and none.

Both classes offer the same :meth:`acceleration`, so the time step calls whichever
closure it was given without branching.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..kernels import sps as kernels
from ..kernels.operators import lattice_reference

FLUID = 0  # particle kind, as in mpsflow.particles (1 wall, 2 dummy)


@dataclass(frozen=True)
class SPS:
    """Sub-particle-scale eddy-viscosity closure (Gotoh et al., eqs. 10-23).

    With ``g_lm = du_l/dx_m`` from the MPS gradient model (eq. 22, radius
    ``re * d0``), at every fluid particle:

    - production ``Pr = 2 S_lm S_lm``, ``S_lm = (g_lm + g_ml)/2`` (eq. 21 in 2D),
    - eddy viscosity ``nu_t = (cs Delta)^2 Pr^(1/2)`` (eq. 19, m^2/s),
    - SPS kinetic energy ``k = (cv/ce) Delta^2 Pr`` (eq. 20, m^2/s^2),
    - SPS stress ``tau_lm = nu_t (g_lm + g_ml) - (2/3) k delta_lm`` (eq. 12),
    - force per unit mass ``F_l = d tau_lm / d x_m`` (eqs. 17-18, m/s^2),

    where ``Delta`` is the filter width (``delta`` in m, default ``d0``).  The
    constants are tied by ``cs^2 = cv^(3/2) ce^(-1/2)`` (eq. 23); :meth:`from_cs`
    builds a consistent set.  ``re`` is in units of ``d0`` (paper: 3.1).

    Walls (kind 1) and dummies (kind 2) carry the wall's velocity:

    - they are neighbours in the velocity gradient of the fluid, which is what
      puts the wall shear into ``nu_t`` and ``tau`` of the near-wall fluid;
    - they receive the stress of the adjacent fluid (a ``w``-weighted mean over
      fluid neighbours, :func:`~mpsflow.kernels.sps.shepard_fill`), i.e. a zero
      normal gradient of ``tau`` at the wall, as in a constant-stress wall layer.
      Their own velocity gradient is not used: with dummies at the wall velocity
      it sees only about half the wall shear;
    - the divergence, evaluated at fluid particles, sums over fluid, wall and dummy
      neighbours.

    With ``conservative`` (default) the divergence uses ``tau_j + tau_i``: pair
    terms are equal and opposite, the closure adds no momentum on any particle
    cloud, and a fluid-wall pair hands the wall the SPS shear it takes from the
    fluid.  On a lattice this equals eq. (22) (``tau_j - tau_i``), which is kept as
    ``conservative=False``; on a disordered cloud eq. (22) does not conserve
    momentum.  A missing neighbour (free surface) acts as ``tau = -tau_i``, so the
    stress falls to about zero there (traction-free).  See ``docs/model-sps.md``.
    """

    cs: float = 0.15
    cv: float = 0.08
    ce: float = 1.0
    delta: float | None = None
    re: float = 3.1
    conservative: bool = True
    # a distributed run's halo refresh of a per-particle array (mpsflow.parallel): the
    # velocity gradient and the stress are read at neighbours within this one call
    halo: Callable[[np.ndarray], None] | None = field(default=None, compare=False,
                                                      repr=False)

    def __post_init__(self) -> None:
        for name, value, low in (("cs", self.cs, 0.0), ("cv", self.cv, 0.0)):
            if not value >= low:
                raise ValueError(f"SPS.{name} must be >= 0, got {value}")
        for name, value in (("ce", self.ce), ("re", self.re)):
            if not value > 0.0:
                raise ValueError(f"SPS.{name} must be positive, got {value}")
        if self.delta is not None and not self.delta > 0.0:
            raise ValueError(f"SPS.delta must be positive or None, got {self.delta}")

    @classmethod
    def from_cs(cls, cs: float = 0.15, ce: float = 1.0, **kwargs) -> SPS:
        """Constants tied by eq. (23): ``cv = (cs^2 ce^(1/2))^(2/3)`` (0.15 -> 0.0797)."""
        return cls(cs=cs, cv=(cs * cs * np.sqrt(ce)) ** (2.0 / 3.0), ce=ce, **kwargs)

    def filter_width(self, d0: float) -> float:
        """``Delta`` in m: ``delta`` if given, else the particle spacing ``d0``."""
        return float(d0) if self.delta is None else float(self.delta)

    def radius(self, d0: float) -> float:
        """Interaction radius ``re * d0`` (m) the neighbour list must cover."""
        return self.re * d0

    def n0(self, dim: int, d0: float) -> float:
        """Lattice reference number density for the radius ``re * d0`` (the ``n0_sps``)."""
        return lattice_reference(dim, self.re * d0, d0)[0]

    def acceleration(
        self,
        pos: np.ndarray,
        vel: np.ndarray,
        kind: np.ndarray,
        offsets: np.ndarray,
        indices: np.ndarray,
        d0: float,
        n0_sps: float,
        period: np.ndarray,
        out_force: np.ndarray,
        out_nu_t: np.ndarray,
        out_k: np.ndarray,
    ) -> None:
        """Fill ``out_force`` ``(N, d)`` with ``F_sps`` (m/s^2) at fluid particles and
        ``out_nu_t``, ``out_k`` ``(N,)`` with ``nu_t`` (m^2/s) and ``k`` (m^2/s^2) there;
        zeros at wall and dummy particles.

        ``pos``, ``vel`` ``(N, d)``; ``kind`` ``(N,)`` (0 fluid, 1 wall, 2 dummy);
        ``(offsets, indices)`` a CSR neighbour list covering ``re * d0``;
        ``n0_sps = self.n0(d, d0)``; ``period`` ``(d,)``, 0 = not periodic.
        """
        n, dim = pos.shape
        re = self.re * d0
        fluid = kind == FLUID
        solid = ~fluid
        everyone = np.ones(n, dtype=np.bool_)
        grad = np.empty((n, dim, dim))
        kernels.velocity_gradient(pos, vel, offsets, indices, re, n0_sps, period, fluid,
                                  everyone, grad)
        if self.halo is not None:
            self.halo(grad)
        tau = np.empty((n, dim, dim))
        delta = self.filter_width(d0)
        kernels.sps_stress(grad, fluid, self.cs, self.cv, self.ce, delta, tau, out_nu_t,
                           out_k)
        kernels.shepard_fill(pos, tau.reshape(n, dim * dim), offsets, indices, re, period,
                             solid, fluid)
        if self.halo is not None:
            self.halo(tau)
        kernels.stress_divergence(pos, tau, offsets, indices, re, n0_sps, period, fluid,
                                  everyone, self.conservative, out_force)


@dataclass(frozen=True)
class Laminar:
    """No turbulence closure: ``F_sps = 0``, ``nu_t = 0``, ``k = 0``."""

    def radius(self, d0: float) -> float:
        """No interaction radius needed (0)."""
        return 0.0

    def n0(self, dim: int, d0: float) -> float:
        """Unused by :meth:`acceleration`; 1.0 so that any caller's division is safe."""
        return 1.0

    def acceleration(
        self,
        pos: np.ndarray,
        vel: np.ndarray,
        kind: np.ndarray,
        offsets: np.ndarray,
        indices: np.ndarray,
        d0: float,
        n0_sps: float,
        period: np.ndarray,
        out_force: np.ndarray,
        out_nu_t: np.ndarray,
        out_k: np.ndarray,
    ) -> None:
        """Same signature as :meth:`SPS.acceleration`; writes zeros."""
        out_force[...] = 0.0
        out_nu_t[...] = 0.0
        out_k[...] = 0.0
