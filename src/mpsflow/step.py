"""One semi-implicit MPS step (MODEL.md section 2), stage by stage.

``step()`` is the algorithm and nothing else: scheduling (output, checkpoints,
progress, health checks) lives in :mod:`mpsflow.simulation`.  The choices it
needs were made once at set-up, in a frozen :class:`Model`.
"""

from __future__ import annotations

import contextlib
import functools
from collections.abc import Callable
from contextlib import AbstractContextManager
from dataclasses import dataclass, field
from typing import Protocol

import numba
import numpy as np

from .kernels import operators as ops
from .kernels import stages
from .neighbors import NeighborList, wrap_periodic
from .particles import DUMMY, FLUID, WALL, Particles
from .physics.dry_walls import mark_dry_walls
from .physics.walls import MovingWall, VelocityZone
from .solvers.assembly import ppe_matrix
from .solvers.linear import SolveInfo

# Particles per task in the parallel loops over particles of the stages below: threads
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
    beta: float
    relaxation: float
    compressibility: float
    mixed_source: bool  # velocity-divergence source plus a weak density term
    clip_negative_pressure: bool
    collision_distance: float | None  # metres; None = no collision correction
    restitution: float
    closure: Closure
    pressure_gradient: object  # the correction stage's model (mpsflow.physics.pressure_gradient)
    n0_sps: float
    period: np.ndarray
    lower: np.ndarray
    moving_walls: tuple[MovingWall, ...] = ()
    velocity_zones: tuple[VelocityZone, ...] = ()
    # whether wall particles on the free surface (walls above the water) enter it
    surface_walls_in_gradient: bool = True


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


def short_radius(model: Model) -> float:
    """The largest radius of the kernels that use the inner neighbour list: number
    density, pressure gradient, velocity divergence and collision (metres)."""
    radii = [model.re_number_density, model.re_gradient]
    if model.collision_distance is not None:
        radii.append(model.collision_distance)
    return max(radii)


@timed("neighbors")
def update_neighbors(model: Model, s: State) -> bool:
    """Rebuild the neighbour lists if the particles moved too far (see
    :class:`mpsflow.neighbors.NeighborList`); the inner list serves the short radius."""
    return s.neighbors.update(s.particles.pos, inner_cutoff=short_radius(model))


@timed("explicit_forces")
def explicit_forces(model: Model, s: State) -> None:
    """Stage 1a: ``acc = nu lap u + g + F_sps`` at fluid particles (eq. 9, explicit part)."""
    p = s.particles
    nl = s.neighbors
    coef = model.viscosity * 2.0 * model.dim / (model.lambda0 * model.n0_laplacian)
    with per_particle():
        model.closure.acceleration(p.pos, p.vel, p.kind, nl.offsets, nl.indices, model.d0,
                                   model.n0_sps, model.period, s.sps_force,
                                   s.eddy_viscosity, s.sps_k)
        stages.explicit_acceleration(p.pos, p.vel, nl.offsets, nl.indices,
                                     model.re_laplacian, coef, model.period, s.fluid,
                                     s.sps_force, model.gravity, s.acc)


@timed("predict_collide")
def predict(model: Model, s: State, dt: float) -> None:
    """Stage 1b: ``u* = u + dt acc``, ``r* = r + dt u*`` for fluid; walls follow their motion."""
    p = s.particles
    with per_particle():
        stages.predict(p.pos, p.vel, s.acc, s.fluid, dt)
    for wall in model.moving_walls:
        wall.move(p, s.time, dt)


@timed("predict_collide")
def collide(model: Model, s: State, dt: float) -> None:
    """Stage 2: collision correction of fluid pairs closer than ``collision_distance``."""
    if model.collision_distance is None:
        return
    p = s.particles
    nl = s.neighbors
    with per_particle():
        ops.collision(p.pos, p.vel, nl.inner_offsets, nl.inner_indices, model.period,
                      s.fluid, s.solid, model.collision_distance, model.restitution, s.mass,
                      s.work)
        stages.move_to_velocity(p.pos, p.vel, s.work, s.fluid, dt)


@timed("number_density")
def number_density(model: Model, s: State) -> None:
    """Stage 3: ``n*_i`` at the predicted positions (eq. 8)."""
    p = s.particles
    with per_particle():
        ops.number_density(p.pos, s.neighbors.inner_offsets, s.neighbors.inner_indices,
                           model.re_number_density, model.period, p.number_density)


@timed("number_density")
def detect_free_surface(model: Model, s: State) -> None:
    """Stage 4: ``n*_i < beta n0`` marks a free-surface particle (Dirichlet ``p = 0``)."""
    p = s.particles
    np.less(p.number_density, model.beta * model.n0, out=p.free_surface)
    p.free_surface &= s.pressure_carrier


def solve_pressure(model: Model, s: State, dt: float) -> SolveInfo:
    """Stage 5: assemble and solve the pressure Poisson equation (warm start)."""
    p = s.particles
    nl = s.neighbors
    divergence = None
    with per_particle():
        if model.mixed_source:
            divergence = s.divergence
            ops.vector_divergence(p.pos, p.vel, nl.inner_offsets, nl.inner_indices,
                                  model.re_gradient, model.n0_gradient, model.period,
                                  s.pressure_carrier, s.pressure_carrier, divergence)
        with timer(s, "assembly"):
            A, rhs = ppe_matrix(
                p.pos, nl.offsets, nl.indices, model.period, s.row_of, p.free_surface,
                p.number_density, re=model.re_laplacian, n0_number_density=model.n0,
                n0_laplacian=model.n0_laplacian, lambda0=model.lambda0, density=model.density,
                dt=dt, relaxation=model.relaxation, compressibility=model.compressibility,
                n_rows=s.n_rows, divergence=divergence, hint=s.matrix_row_lengths,
                rows=s.rows)
        # dry walls carry no source (physics/dry_walls.py)
        s.dry[:] = False
        mark_dry_walls(p.pos, nl.offsets, nl.indices, model.re_laplacian, model.period,
                       s.solid, s.fluid, s.dry)
    s.matrix_row_lengths = np.diff(A.indptr).astype(np.int32)
    rhs[s.row_of[s.dry]] = 0.0
    x0 = p.pressure[s.rows] if s.n_rows < p.n else p.pressure
    with timer(s, "solve"):
        x, info = s.solver.solve(A, rhs, x0)
    if s.n_rows < p.n:
        p.pressure[s.rows] = x
        p.pressure[s.dummies] = 0.0
    else:
        p.pressure[:] = x
    if model.clip_negative_pressure:
        np.maximum(p.pressure, 0.0, out=p.pressure)
    return info


@timed("correction")
def correct(model: Model, s: State, dt: float) -> None:
    """Stage 7: ``u = u* - (dt/rho) <grad p>``, ``r = r* + dt (u - u*)`` at fluid particles.

    The gradient model is ``model.pressure_gradient``.  Unless
    ``model.surface_walls_in_gradient``, wall particles flagged as free surface (walls
    above the water, ``p = 0``) are left out of its pressure differences: they stand for
    air, and in the corrected gradient their positions would tilt the contact-line
    particles' matrix.  Every pressure carrier still enters the close-pair repulsion.
    """
    p = s.particles
    nl = s.neighbors
    gradient = model.pressure_gradient
    sources = s.pressure_carrier
    if not model.surface_walls_in_gradient:
        sources = s.pressure_carrier & ~(p.free_surface & s.solid)
    with per_particle():
        gradient.evaluate(p.pos, p.pressure, nl.inner_offsets, nl.inner_indices,
                          model.re_gradient, model.n0_gradient, model.period, s.fluid,
                          sources, s.pressure_carrier, s.work)
        stages.pressure_correction(p.pos, p.vel, s.work, s.fluid, -dt / model.density, dt)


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
    s.time += dt
    s.step += 1
    for zone in model.velocity_zones:
        zone.apply(s.particles, s.time)
    if np.any(model.period > 0.0):
        wrap_periodic(s.particles.pos, model.lower, model.period)
    return StepInfo(dt, solve, rebuilds, int(np.count_nonzero(s.particles.free_surface)))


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
