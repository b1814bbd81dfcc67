"""Dry walls: wall particles with no fluid particle within the Laplacian radius.

A wall particle far from the fluid has an incomplete neighbourhood (nothing on its
inner side), so its number-density source ``(n* - n0)/n0`` is strongly negative.  In a
free-surface case with ``beta = 0.97`` such particles are below ``beta n0`` and get
``p = 0`` anyway.  In a closed case (``beta`` near 0: the jet, the channels) they stayed
in the pressure equation as sinks: in the jet the pipe walls the piston leaves behind it
(288 of them at t = 4 s, at -39 kPa on average) drew a pressure gradient of 20 kPa/m along
the pipe and an adverse one at the nozzle exit, which slowed the jet there by 30-45 %.

:func:`mark_dry_walls` finds them; :func:`mpsflow.stages.pressure.solve_pressure` sets their
right-hand side to zero, so their pressure is the harmonic extension of their neighbours'
(``-(1/rho) <lap p>_i + (alpha/dt^2) p_i = 0``): they stand for the empty space behind a
moving wall, not for fluid, and neither pull the pressure down nor fix its level.  No
fluid particle has one in its gradient stencil (``re_gradient <= re_laplacian``), nor in
its Laplacian row.  (Making them Dirichlet ``p = 0`` rows instead anchored the pressure of
the closed jet tank at the far-wall corners and blew the run up at t = 0.5 s.)
"""

from __future__ import annotations

import numba as nb

from ..kernels.pairs import any_within


@nb.njit(cache=True, parallel=True)
def mark_dry_walls(pos, offsets, indices, re, period, is_wall, is_fluid, flags):
    """``flags[i] = True`` for every wall particle ``i`` with no fluid particle within
    ``re`` (m); other entries are left as they are.  ``flags`` is ``(N,)``."""
    for i in nb.prange(pos.shape[0]):
        if is_wall[i] and not any_within(pos, offsets, indices, i, period, re, is_fluid):
            flags[i] = True
