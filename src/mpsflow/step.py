"""One semi-implicit MPS step (MODEL.md section 2), stage by stage.

``step()`` is the algorithm and nothing else: each stage is a module of
:mod:`mpsflow.stages`; scheduling (output, checkpoints, progress, health checks) lives in
:mod:`mpsflow.simulation`.  The choices it needs were made once at set-up
(:mod:`mpsflow.build`), in a frozen :class:`~mpsflow.state.Model`.
"""

from __future__ import annotations

import numpy as np

from .neighbors import wrap_periodic
from .stages.collide import collide
from .stages.correct import correct
from .stages.explicit import explicit_forces
from .stages.free_surface import detect_free_surface
from .stages.neighbors import update_neighbors
from .stages.number_density import number_density
from .stages.predict import predict
from .stages.pressure import solve_pressure
from .stages.shift import shift
from .stages.time_step import stable_dt
from .state import Model, State, StepInfo

__all__ = ["Model", "State", "StepInfo", "stable_dt", "step"]


def step(model: Model, s: State, dt: float) -> StepInfo:
    """Advance the state by one time step ``dt``."""
    rebuilds = int(update_neighbors(model, s))
    explicit_forces(model, s)
    predict(model, s, dt)
    collide(model, s, dt)
    rebuilds += int(update_neighbors(model, s))
    number_density(model, s)
    detect_free_surface(model, s)
    solve = solve_pressure(model, s, dt)
    correct(model, s, dt)
    shift(model, s, dt)
    s.time += dt
    s.step += 1
    for zone in model.velocity_zones:
        zone.apply(s.particles, s.time)
    if np.any(model.period > 0.0):
        wrap_periodic(s.particles.pos, model.lower, model.period)
    return StepInfo(dt, solve, rebuilds, int(np.count_nonzero(s.particles.free_surface)))
