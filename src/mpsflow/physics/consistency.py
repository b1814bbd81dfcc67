"""Consistency of the pressure equation with the correction, chosen once at set-up.

The pressure equation is solved with the MPS Laplacian ``L`` (eq. 4, radius
``re_laplacian``), but the velocities are corrected with the gradient ``G`` of the
correction stage, so the corrected field keeps a divergence ``(dt/rho) (L - D G) p``
(``D`` the divergence operator of the mixed source, walls at rest).  The number-density
term of the source then has to balance that defect: at a still-water fixed point of the
step the density deviation is ``(n* - n0)/n0 = (dt^2/gamma) R``, with ``R`` the residual of
the discrete hydrostatic balance, which is not zero where the neighbourhood is
incomplete (the rows next to the free surface and to the walls).  It grows as ``dt^2``
(docs/model.md, section 6).

- :class:`NoLaplacianCorrection`: the MPS Laplacian alone (the paper; the default).
- :class:`GradientDivergenceCorrection`: a deferred (defect) correction,

      -(1/rho) L p_{k+1} + alpha p_{k+1}/dt^2 = source - (1/rho) (L - D G) p_k

  with ``p_k`` the pressure of the last step at the predicted positions (with
  ``passes > 1`` the equation is solved again from its own solution, ``passes`` times).
  The matrix is the usual symmetric one.  At a fixed point of the step
  (``p_{k+1} = p_k``) the equation is ``-(1/rho) D G p + alpha p/dt^2 = source``, so a
  hydrostatic pressure that ``G`` differentiates exactly (the corrected gradient)
  balances the divergence source of the mixed source with ``n* = n0``, at any ``dt``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..kernels import operators as ops


@dataclass(frozen=True)
class NoLaplacianCorrection:
    """The MPS Laplacian alone."""

    active = False
    passes = 1

    def add_defect(self, model, s, dirichlet, rhs) -> None:  # pragma: no cover
        raise RuntimeError("NoLaplacianCorrection has no defect")


@dataclass(frozen=True)
class GradientDivergenceCorrection:
    """Deferred correction of ``L`` towards ``D G`` (see the module doc), ``passes``
    solves per step, each from the pressure of the one before (the first from the last
    step's): more passes bring the step's pressure closer to the solution of ``D G p``
    and leave less of the last step's pressure in it.  ``weight < 1`` scales the defect:
    the fixed point then keeps ``1 - weight`` of the strain, and the part of the last
    pressure that ``D G`` does not see (which ``weight = 1`` carries on unchanged) decays
    by ``weight`` a pass.  Without ``memory`` the first pass is the plain MPS equation
    (no defect) and the others correct it: nothing of the last step's pressure is kept,
    and the odd-even part that ``D G`` does not see is the plain equation's, afresh each
    step."""

    passes: int = 1
    weight: float = 1.0
    memory: bool = True
    fit: float = 0.0
    # the relative residual of the solves before the last (0: the solver's own): they
    # only carry the iteration to the last, which starts from them
    tolerance: float = 0.0
    active = True
    # a distributed run's halo refresh of a per-particle array (mpsflow.parallel): the
    # last pressure and its gradient are read at neighbours within the defect
    halo: Callable[[np.ndarray], None] | None = field(default=None, compare=False,
                                                      repr=False)

    def defect(self, model, s, dirichlet, known=None) -> np.ndarray:
        """``-(1/rho) (L p - D G p)`` per particle for the last step's pressure ``p`` (at
        the ``dirichlet`` particles their values ``known``, the ones the solve gives
        them; zero where ``known`` is ``None``), evaluated at the present positions: ``G`` the
        correction stage's gradient at fluid particles (zero at walls, which do not move),
        ``D`` and ``L`` over the pressure carriers."""
        p = s.particles
        nl = s.neighbors
        pressure = np.where(dirichlet, 0.0 if known is None else known, p.pressure)
        if self.halo is not None:  # a solve leaves the halo's rows as they were
            self.halo(pressure)
        carriers = s.pressure_carrier
        sources = carriers
        if not model.surface_walls_in_gradient:
            sources = carriers & ~(dirichlet & s.solid)
        # the pressure stage's pair tables of these positions, where it made them
        tables = s.tables()
        grad = np.zeros_like(p.pos)
        model.pressure_gradient.evaluate(p.pos, pressure, nl.inner_offsets, nl.inner_indices,
                                         model.re_gradient, model.n0_gradient, model.period,
                                         s.fluid, sources, carriers, grad,
                                         surface=dirichlet,
                                         table=tables.inner if tables else None)
        if self.halo is not None:  # the halo's own gradients lack neighbours
            self.halo(grad)
        dg = np.zeros(p.n)
        ops.vector_divergence(p.pos, grad, nl.inner_offsets, nl.inner_indices,
                              model.re_gradient, model.n0_gradient, model.period, carriers,
                              carriers, dg, tables.inner if tables else None)
        lap = np.zeros(p.n)
        ops.scalar_laplacian(p.pos, pressure, nl.offsets, nl.indices, model.re_laplacian,
                             model.n0_laplacian, model.lambda0, model.period, carriers,
                             carriers, lap, tables.outer if tables else None)
        if self.fit > 0.0:
            # a share ``fit`` of L replaced by the Laplacian of each row's local linear
            # fit (its corrected gradient, without the close-pair term), which is L for
            # a linear pressure: the defect of a linear pressure is unchanged, and the
            # part of p that G does not see is damped a pass instead of carried on
            rows = s.fluid & ~dirichlet  # the walls' rows keep L
            grad_fit = np.zeros_like(p.pos)
            ops.stabilized_gradient(p.pos, pressure, nl.inner_offsets, nl.inner_indices,
                                    model.re_gradient, model.n0_gradient, model.period,
                                    rows, sources, carriers, carriers, 0.0,
                                    FIT_MIN_EIGENVALUE, grad_fit)
            lap_fit = np.zeros(p.n)
            ops.linear_fit_laplacian(p.pos, grad_fit, nl.offsets, nl.indices,
                                     model.re_laplacian, model.n0_laplacian, model.lambda0,
                                     model.period, rows, carriers, lap_fit)
            lap += self.fit * (lap_fit - lap)
        return -(lap - dg) / model.density

    def add_defect(self, model, s, dirichlet, rhs, known=None) -> None:
        """Add the defect to the right-hand side ``rhs`` (one entry per matrix row) of the
        rows that are not Dirichlet; ``known`` the Dirichlet values (zero if ``None``)."""
        extra = self.defect(model, s, dirichlet, known)
        if self.weight != 1.0:
            extra *= self.weight
        rows = s.rows
        keep = ~dirichlet[rows]
        rhs[keep] += extra[rows[keep]]


# the linear fit's corrective matrix is used where the smallest eigenvalue of the moment
# matrix is at least this (the stabilized gradient's default)
FIT_MIN_EIGENVALUE = 0.3

# the corrections by their name in the case schema (``laplacian_correction``)
LAPLACIAN_CORRECTIONS = {
    "none": NoLaplacianCorrection,
    "gradient-divergence": GradientDivergenceCorrection,
}


def make_laplacian_correction(kind: str, passes: int = 1, weight: float = 1.0,
                              memory: bool = True, fit: float = 0.0, tolerance: float = 0.0):
    """The correction named ``kind`` (one of :data:`LAPLACIAN_CORRECTIONS`)."""
    try:
        if kind == "none":
            return NoLaplacianCorrection()
        return LAPLACIAN_CORRECTIONS[kind](passes, weight, memory, fit, tolerance)
    except KeyError:
        raise ValueError(f"unknown Laplacian correction '{kind}' (known: "
                         f"{', '.join(LAPLACIAN_CORRECTIONS)})") from None
