"""One semi-implicit MPS step (MODEL.md section 2), stage by stage.

``step()`` is the algorithm and nothing else: each stage is a module of
:mod:`mpsflow.stages`; scheduling (output, checkpoints, progress, health checks) lives in
:mod:`mpsflow.simulation`.  The choices it needs were made once at set-up
(:mod:`mpsflow.build`), in a frozen :class:`~mpsflow.state.Model`.

Between the stages the step goes through a *seam*: where the neighbour lists are
rebuilt, where a stage's results must reach the particles' copies held elsewhere (the
halo of a distributed run, :mod:`mpsflow.parallel.distributed`) and how the free-surface
particles are counted.  :data:`SERIAL`, the seam of a run on one process, rebuilds its
own lists and has nothing to exchange; a distributed run passes its own, so that both
run this one sequence of stages.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from .neighbors import wrap_periodic
from .stages.collide import collide
from .stages.correct import correct
from .stages.explicit import explicit_forces, filter_velocity
from .stages.free_surface import detect_free_surface
from .stages.neighbors import update_neighbors
from .stages.number_density import number_density
from .stages.predict import predict
from .stages.pressure import solve_pressure
from .stages.shift import shift
from .stages.stabilize import stabilize
from .stages.time_step import stable_dt
from .state import Model, State, StepInfo

__all__ = ["SERIAL", "Model", "Seam", "Serial", "State", "StepInfo", "stable_dt", "step"]

# what the rebuild after the collisions keeps of the state besides the particles: the
# explicit acceleration, which the energy budget reads after the step (the viscous work)
KEPT = ("acc",)


class Seam(Protocol):
    """What :func:`step` does between its stages beyond the stages themselves."""

    def neighbors(self, model: Model, s: State, kept: tuple[str, ...] = ()
                  ) -> tuple[State, bool]:
        """Rebuild the neighbour lists if due: ``(state, rebuilt)``, the state the next
        stages work on (a distributed run's is new after a migration, with the state
        arrays named in ``kept`` carried)."""

    def refresh(self, *arrays: np.ndarray) -> None:
        """Bring the copies of per-particle ``arrays`` up to date with their owners."""

    def count(self, flags: np.ndarray) -> int:
        """How many of the run's own particles are flagged."""


class Serial:
    """The seam of a run on one process: its own lists, no copies, every particle its
    own."""

    @staticmethod
    def neighbors(model: Model, s: State, kept: tuple[str, ...] = ()) -> tuple[State, bool]:
        return s, update_neighbors(model, s)

    @staticmethod
    def refresh(*arrays: np.ndarray) -> None:
        return None

    @staticmethod
    def count(flags: np.ndarray) -> int:
        return int(np.count_nonzero(flags))


SERIAL = Serial()


def step(model: Model, s: State, dt: float, seam: Seam = SERIAL) -> StepInfo:
    """Advance the state by one time step ``dt``."""
    s, rebuilt = seam.neighbors(model, s)
    rebuilds = int(rebuilt)
    explicit_forces(model, s)
    filter_velocity(model, s)
    predict(model, s, dt)
    seam.refresh(s.particles.pos, s.particles.vel)
    collide(model, s, dt)
    seam.refresh(s.particles.pos, s.particles.vel)
    s, rebuilt = seam.neighbors(model, s, KEPT)
    rebuilds += int(rebuilt)
    p = s.particles
    number_density(model, s)
    seam.refresh(p.number_density)
    detect_free_surface(model, s)
    solve = solve_pressure(model, s, dt)
    seam.refresh(p.pressure)
    correct(model, s, dt)
    seam.refresh(p.pos, p.vel)
    if stabilize(model, s, dt):  # its pairs read the corrected velocities of the copies
        seam.refresh(p.pos, p.vel)
    if shift(model, s, dt):
        seam.refresh(p.pos)
    s.time += dt
    s.step += 1
    for zone in model.velocity_zones:  # by position (and state carried per particle)
        zone.apply(p, s.time)
    if np.any(model.period > 0.0):
        wrap_periodic(p.pos, model.lower, model.period)
    return StepInfo(dt, solve, rebuilds, seam.count(p.free_surface))
