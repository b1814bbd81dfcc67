"""What a step works on: the frozen :class:`Model`, the evolving :class:`State`, what a
step reports (:class:`StepInfo`), and the helpers the stages share (the per-particle
task size, the stage timer)."""

from __future__ import annotations

import contextlib
import functools
from collections.abc import Callable
from contextlib import AbstractContextManager
from dataclasses import dataclass, field
from typing import Protocol

import numba
import numpy as np

from .neighbors import NeighborList
from .particles import DUMMY, FLUID, WALL, Particles
from .physics.consistency import NoLaplacianCorrection
from .physics.shifting import NoShifting
from .physics.velocity_filter import NoVelocityFilter
from .physics.walls import MovingWall, VelocityZone
from .solvers.linear import SolveInfo

# Particles per task in the parallel loops over particles of the stages: threads
# take tasks as they finish instead of one equal share each, so loops whose work differs
# from particle to particle (fluid against walls and dummies, which come last in the
# arrays; free-surface rows of the pressure matrix) keep every thread busy.  Results do
# not depend on it (each particle is written by one task).  The neighbour search and
# the pressure solve keep numba's default: their loops run over a few blocks each.
PARTICLE_CHUNK = 512


def per_particle():
    """Context for a stage's kernels: see :data:`PARTICLE_CHUNK`."""
    return numba.parallel_chunksize(PARTICLE_CHUNK)


class Closure(Protocol):
    """Turbulence closure: fills the SPS force per unit mass at fluid particles."""

    def acceleration(self, pos, vel, kind, offsets, indices, d0, n0_sps, period,
                     out_force, out_nu_t, out_k) -> None: ...


@dataclass(frozen=True)
class Model:
    """Everything a step needs that does not change during a run (SI units)."""

    dim: int
    d0: float
    density: float
    viscosity: float
    gravity: np.ndarray
    re_number_density: float  # metres
    re_gradient: float
    re_laplacian: float
    n0: float  # reference number density (radius re_number_density)
    n0_gradient: float
    n0_laplacian: float
    lambda0: float
    # the parts of the scheme, each a frozen model of mpsflow.physics chosen in mpsflow.build
    source: object  # the pressure equation's source (mpsflow.physics.source)
    free_surface: object  # the Dirichlet particles (mpsflow.physics.surface)
    surface_pressure: object  # and their pressure (mpsflow.physics.surface)
    collision: object  # the close-pair correction (mpsflow.physics.collision)
    walls: object  # the walls in the viscous term (mpsflow.physics.wall_treatment)
    closure: Closure
    pressure_gradient: object  # the correction stage's model (mpsflow.physics.pressure_gradient)
    n0_sps: float
    period: np.ndarray
    lower: np.ndarray
    moving_walls: tuple[MovingWall, ...] = ()
    velocity_zones: tuple[VelocityZone, ...] = ()
    # whether wall particles on the free surface (walls above the water) enter it
    surface_walls_in_gradient: bool = True
    # particle shifting after the correction (mpsflow.physics.shifting); off by default
    shifting: object = NoShifting()
    # deferred correction of the PPE Laplacian (mpsflow.physics.consistency); off by default
    laplacian_correction: object = NoLaplacianCorrection()
    # the particle-scale velocity filter (mpsflow.physics.velocity_filter); off by default
    velocity_filter: object = NoVelocityFilter()


@dataclass
class StepInfo:
    dt: float
    solve: SolveInfo
    neighbor_rebuilds: int
    free_surface: int


@dataclass
class State:
    """The evolving state: particles, time and the work arrays reused every step."""

    particles: Particles
    time: float
    step: int
    neighbors: NeighborList
    solver: object
    row_of: np.ndarray = field(init=False)
    n_rows: int = field(init=False)
    rows: np.ndarray = field(init=False)  # the particles with a matrix row, in order
    dummies: np.ndarray = field(init=False)
    fluid: np.ndarray = field(init=False)
    solid: np.ndarray = field(init=False)
    pressure_carrier: np.ndarray = field(init=False)
    everyone: np.ndarray = field(init=False)
    acc: np.ndarray = field(init=False)
    work: np.ndarray = field(init=False)
    sps_force: np.ndarray = field(init=False)
    eddy_viscosity: np.ndarray = field(init=False)
    sps_k: np.ndarray = field(init=False)
    mass: np.ndarray = field(init=False)
    divergence: np.ndarray = field(init=False)
    dry: np.ndarray = field(init=False)  # walls with no fluid within re_laplacian
    surface_values: np.ndarray = field(init=False)  # the surface particles' pressure
    # the pair tables of the step's predicted positions (stages/neighbors.py,
    # tabulate_pairs): made by the pressure stage where its operators are evaluated several
    # times there (the deferred correction), read by it and the correction stage, which
    # then moves the particles and marks them stale; each new set reuses the arrays of the
    # last (table_arrays)
    pair_tables: PairTables | None = field(init=False, default=None)
    table_arrays: dict = field(init=False, default_factory=dict, repr=False)
    # row lengths of the last pressure matrix (sizes the next assembly's rows)
    matrix_row_lengths: np.ndarray | None = field(init=False, default=None)
    # timer(stage name) -> a context around each stage of step() (mpsflow.perf.bench); None:
    # the stages run untimed
    timer: Callable[[str], AbstractContextManager] | None = field(default=None, repr=False)

    def __post_init__(self):
        p = self.particles
        kind = p.kind
        self.fluid = kind == FLUID
        self.solid = kind == WALL
        self.pressure_carrier = kind != DUMMY
        self.everyone = np.ones(p.n, dtype=np.bool_)
        self.row_of = np.full(p.n, -1, dtype=np.int64)
        rows = np.nonzero(self.pressure_carrier)[0]
        self.row_of[rows] = np.arange(rows.size)
        self.n_rows = int(rows.size)
        self.rows = rows
        self.dummies = np.nonzero(~self.pressure_carrier)[0]
        self.acc = np.zeros_like(p.pos)
        self.work = np.zeros_like(p.pos)
        self.sps_force = np.zeros_like(p.pos)
        self.eddy_viscosity = np.zeros(p.n)
        self.sps_k = np.zeros(p.n)
        self.mass = np.ones(p.n)
        self.divergence = np.zeros(p.n)
        self.dry = np.zeros(p.n, dtype=np.bool_)
        self.surface_values = np.zeros(p.n)

    def tables(self) -> PairTables | None:
        """The pair tables if they hold the particles' present positions, else None."""
        tables = self.pair_tables
        return tables if tables is not None and tables.current else None


@dataclass
class PairTables:
    """Pair tables of the particles' positions (:func:`mpsflow.kernels.pairs.tabulate`):
    ``inner`` over the inner neighbour list at the gradient's radius (with displacements),
    ``outer`` over the full list at the Laplacian's; ``current`` until the particles move."""

    inner: tuple
    outer: tuple
    current: bool = True


_UNTIMED = contextlib.nullcontext()


def timer(s: State, stage: str) -> AbstractContextManager:
    """``s.timer(stage)``, or a context that does nothing when the state has no timer."""
    return _UNTIMED if s.timer is None else s.timer(stage)


def timed(stage: str):
    """The stage function ``f(model, s, ...)`` in the context ``s.timer(stage)`` when the
    state has a timer (see :attr:`State.timer`), called as it is otherwise."""
    def wrap(f):
        @functools.wraps(f)
        def run(model: Model, s: State, *args, **kwargs):
            if s.timer is None:
                return f(model, s, *args, **kwargs)
            with s.timer(stage):
                return f(model, s, *args, **kwargs)
        return run
    return wrap
