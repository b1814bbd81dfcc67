"""The source of the pressure Poisson equation, chosen once at set-up (MODEL.md eq. 9).

- :class:`DensitySource`: the number-density source of the paper (sign corrected),
  ``(gamma/dt^2) (n*_i - n0)/n0``, with the compressibility ``alpha`` on the diagonal.
- :class:`MixedSource`: the velocity divergence ``-(1/dt) <div u*>_i`` plus the same
  density term as a weak correction (Tanaka & Masunaga 2010).
- :class:`HigherOrderSource` (``hs``): the rate of the number density in place of the
  divergence, ``(1/(n0 dt)) (Dn/Dt)*_i``, plus the same weak density term.
- :class:`ErrorCompensatingSource` (``ecs``): the same rate plus the two error-compensating
  terms of Khayyer & Gotoh (2011), with coefficients that follow the flow instead of a
  fixed ``gamma``.

Every source says whether negative pressures are set to zero after the solve
(``clip_negative``).  The matrix and right-hand side are assembled by
:func:`mpsflow.solvers.assembly.ppe_matrix` from what the source gives it
(:meth:`DensitySource.terms`): the weight ``gamma`` of the density term and, for the
other sources, a per-particle divergence ``D_i`` that enters as ``-(1/dt) D_i``.

**The higher-order source** (Khayyer & Gotoh 2009, "Modified Moving Particle
Semi-implicit methods for the prediction of 2D wave impact pressure", Coastal
Engineering 56).  The density source is ``(1/dt^2) (n*_i - n0)/n0`` with ``n*_i - n0``
the first-order change of ``n`` over a step.  Its higher-order form is the analytic time
derivative of ``n_i = sum_j w(|r_ij|)``, ``w = re/r - 1`` (eq. 7), along the predicted
velocities:

    (Dn/Dt)_i = sum_j (dw/dr) (r_ij . u_ij)/|r_ij| = -sum_j (re/|r_ij|^3) r_ij . u_ij,

``r_ij = r_j - r_i``, ``u_ij = u*_j - u*_i``; the paper's equation is
``<lap p>_i = (rho/(n0 dt)) sum_j (re/|r_ij|^3) r_ij . u_ij``, which in the sign of
MODEL.md (``-(1/rho) <lap p> = source``, positive where compressed) is

    source_HS,i = (1/(n0 dt)) (Dn/Dt)_i.

For a uniform compression ``u = -c r`` on a lattice it is ``(c/(n0 dt)) sum_j re/|r_ij|``
(``tests/test_ecs_source.py``).  The radius and ``n0`` are those of the number density.

**The error-compensating terms** (Khayyer & Gotoh 2011, "Enhancement of stability and
accuracy of the moving particle semi-implicit method", Journal of Computational Physics
230, the ECS of its CMPS-HS-ECS method):

    source_i = source_HS,i
               + |(n_i - n0)/n0| (1/(n0 dt)) (Dn/Dt)_i           (instantaneous rate)
               + |(dt/n0) (Dn/Dt)_i| (1/dt^2) (n_i - n0)/n0        (density deviation)

The second term is the density term of the density source with a dynamic coefficient
``|(dt/n0) Dn/Dt|`` in place of ``gamma``: it corrects the accumulated deviation where
the particles are moving towards or away from each other, and vanishes where they are at
rest (so a still fluid is not pushed towards ``n0`` by it).  The first weights the
instantaneous rate by the deviation already there.  Both keep the sign of what they
correct, so each pushes ``n`` back towards ``n0``.  The paper evaluates the two
coefficients at step ``k``; here they are taken at the predicted state of the step (the
``n*`` of the free-surface test and the same ``(Dn/Dt)*`` as the first term), the latest
state known when the equation is assembled.  (The public texts at hand give no copy of
the two papers; the terms are as the papers are cited in the MPS literature, and the signs
are those that make the terms compensate.)

**Its gain.** The MPS number density changes faster than the density: under a uniform
compression ``u = -c r`` the rate is ``(1/n0) Dn/Dt = c sum_j (re/r_j)/n0 = 2.83 c`` on the
2D lattice at ``re = 2.1 d0`` (``3.22 c`` in 3D), where the divergence is ``2 c`` (``3 c``),
so with the MPS Laplacian the source asks 1.42 (1.07) times the pressure that cancels the
compression (a still tank's first step: 2544 Pa at the floor against 1952 Pa with the mixed
source, ``rho g H`` = 1962 Pa).  ``scheme.source.rate_scale = "lattice"`` scales the rate by
``d n0 / sum_j re/r_j`` (0.705 in 2D): not in the papers, a variant to measure.

Walls and dummies: as for the divergence of the mixed source, the rate is evaluated at
every pressure carrier (walls included) over the pressure carriers; walls carry their
velocity.  The term is a sum over the same neighbours as ``n`` (dummies behind the wall are
out of the radius of the fluid next to it).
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
                   out: np.ndarray, table=None) -> np.ndarray | None:
        """The velocity divergence the source needs (none)."""
        return None

    def terms(self, model, s, dt: float) -> tuple[float, np.ndarray | None]:
        """``(gamma, D)``: the weight of the density term and the divergence ``D`` (per
        particle, or None) of the right-hand side ``(gamma/dt^2) (n* - n0)/n0 - D/dt``."""
        p = s.particles
        nl = s.neighbors
        tables = s.tables()
        return self.relaxation, self.divergence(
            p.pos, p.vel, nl.inner_offsets, nl.inner_indices, model.re_gradient,
            model.n0_gradient, model.period, s.pressure_carrier, s.divergence,
            table=tables.inner if tables else None)


@dataclass(frozen=True)
class MixedSource(DensitySource):
    """Velocity divergence plus the weak density term."""

    def divergence(self, pos, vel, offsets, indices, re, n0, period, carriers,
                   out: np.ndarray, table=None) -> np.ndarray:
        """``<div u*>_i`` at every pressure carrier, into ``out`` (over the pair ``table``
        of the list at ``re`` where one is given: the same bits)."""
        ops.vector_divergence(pos, vel, offsets, indices, re, n0, period, carriers, carriers,
                              out, table)
        return out


def density_rate(model, s) -> np.ndarray:
    """``(Dn/Dt)*_i`` at every pressure carrier over the pressure carriers (1/s), from the
    predicted positions and velocities; zero elsewhere."""
    p = s.particles
    nl = s.neighbors
    rate = np.empty(p.n)
    ops.number_density_rate(p.pos, p.vel, nl.offsets, nl.indices, model.re_number_density,
                            model.period, s.pressure_carrier, s.pressure_carrier, rate)
    return rate


def lattice_rate_scale(dim: int, re: float, d0: float) -> float:
    """``d n0 / sum_j re/|r_j|`` over the lattice points within ``re``: the factor that
    makes ``(1/n0) Dn/Dt`` of a uniform compression ``u = -c r`` its divergence ``-d c``
    (0.705 in 2D and 0.932 in 3D at ``re = 2.1 d0``)."""
    n0, _ = ops.lattice_reference(dim, re, d0)
    m = int(np.ceil(re / d0)) + 1
    axes = [np.arange(-m, m + 1) * d0] * dim
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, dim)
    r = np.sqrt((grid * grid).sum(axis=1))
    r = r[(r > 0) & (r <= re)]
    return float(dim * n0 / (re / r).sum())


@dataclass(frozen=True)
class HigherOrderSource(DensitySource):
    """The rate of the number density (Khayyer & Gotoh 2009) plus the weak density term
    with relaxation ``gamma``; the rate times ``rate_scale`` (1: the paper)."""

    rate_scale: float = 1.0

    def rate(self, model, s) -> np.ndarray:
        rate = density_rate(model, s)
        if self.rate_scale != 1.0:
            rate *= self.rate_scale
        return rate

    def terms(self, model, s, dt: float) -> tuple[float, np.ndarray]:
        out = s.divergence
        np.multiply(self.rate(model, s), -1.0 / model.n0, out=out)
        return self.relaxation, out


@dataclass(frozen=True)
class ErrorCompensatingSource(HigherOrderSource):
    """The rate of the number density plus the error-compensating terms of Khayyer &
    Gotoh (2011); ``relaxation`` is not used (the density term's weight is dynamic)."""

    def terms(self, model, s, dt: float) -> tuple[float, np.ndarray]:
        n0 = model.n0
        rate = self.rate(model, s)
        deviation = (s.particles.number_density - n0) / n0
        # source = (1 + |dev|) rate/(n0 dt) + |dt rate/n0| dev/dt^2, written as -D/dt
        out = s.divergence
        out[:] = -((1.0 + np.abs(deviation)) * rate / n0
                   + np.abs(rate / n0) * deviation)
        return 0.0, out


# the sources by their name in the case schema (scheme.source.kind); each is built from
# the relaxation, the compressibility and clip_negative
SOURCES = {"density": DensitySource, "mixed": MixedSource, "hs": HigherOrderSource,
           "ecs": ErrorCompensatingSource}

# how the rate of hs and ecs is scaled (scheme.source.rate_scale)
RATE_SCALES = ("paper", "lattice")


def make_source(kind: str, relaxation: float, compressibility: float, clip_negative: bool,
                rate_scale: str = "paper", dim: int = 2, re: float = 2.1, d0: float = 1.0):
    """The source named ``kind``; for ``hs`` and ``ecs`` with ``rate_scale = "lattice"``
    the rate is scaled by :func:`lattice_rate_scale` of the number density's radius ``re``
    (metres, as ``d0``)."""
    cls = SOURCES[kind]
    if issubclass(cls, HigherOrderSource):
        scale = lattice_rate_scale(dim, re, d0) if rate_scale == "lattice" else 1.0
        return cls(relaxation, compressibility, clip_negative, scale)
    return cls(relaxation, compressibility, clip_negative)
