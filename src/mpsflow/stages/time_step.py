"""The time step: the largest one the Courant number, gravity and viscosity allow."""

from __future__ import annotations

import numpy as np

from ..kernels import stages
from ..state import Model, State


def stable_dt(model: Model, s: State, cfl: float, dt_max: float | None) -> float:
    """Largest step allowed by the Courant number, gravity and viscosity.

    ``dt = min(cfl d0/|u|max, cfl sqrt(d0/|g|), 0.125 d0^2/(nu + nu_t,max), dt_max)``.
    """
    p = s.particles
    umax = float(stages.max_speed(p.vel, s.fluid, p.group))
    limits = [np.inf if dt_max is None else dt_max]
    if umax > 0.0:
        limits.append(cfl * model.d0 / umax)
    g = float(np.linalg.norm(model.gravity))
    if g > 0.0:
        limits.append(cfl * np.sqrt(model.d0 / g))
    nu = model.viscosity + (float(s.eddy_viscosity.max()) if s.eddy_viscosity.size else 0.0)
    if nu > 0.0:
        limits.append(0.125 * model.d0**2 / nu)
    dt = min(limits)
    if not np.isfinite(dt):
        raise ValueError("no time-step limit applies: set 'dt' or 'dt_max'")
    return dt
