"""The composition root: where the parameters of a run become the parts it is made of.

This module is the one reader of :class:`~mpsflow.params.Parameters` on the way to a
run (cases read them to build their geometry; the schema, case files and the command
line write and show them).  :func:`build` turns them, with the case's set-up, into

- the frozen :class:`~mpsflow.state.Model` of the step: every length in metres, every
  reference number density ``n0`` computed once, the closure and the gradient model
  chosen once;
- the :class:`~mpsflow.state.State` with its neighbour list;
- a factory of fresh pressure solvers (a restart without cached state needs one);
- the :class:`Schedule` of the loop (times, outputs, checkpoints, time step);
- the :class:`~mpsflow.health.HealthMonitor` and the recorders (the case's, the
  probes' and the energy budget's, :mod:`mpsflow.analysis.energy`).

:class:`~mpsflow.simulation.Simulation` keeps the loop and the scheduling, and holds
the parameters only to write them out (``parameters.json``, checkpoints, summary).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .analysis.energy import EnergyRecorder
from .cases import CaseSetup
from .health import HealthMonitor
from .kernels.operators import lattice_reference
from .neighbors import NeighborList
from .params import Parameters
from .physics.collision import COLLISIONS
from .physics.consistency import make_laplacian_correction
from .physics.pressure_gradient import make_pressure_gradient
from .physics.shifting import make_shifting
from .physics.source import make_source
from .physics.surface import SURFACE_PRESSURES, SURFACES
from .physics.velocity_filter import VELOCITY_FILTERS
from .physics.wall_pressure import WALL_PRESSURES
from .physics.wall_treatment import WALL_TREATMENTS
from .solvers.linear import make_linear_solver
from .state import Model, State


@dataclass(frozen=True)
class Schedule:
    """What the loop needs: times in s, the output and checkpoint plan, the step."""

    case: str
    start_time: float
    end_time: float
    output_interval: float
    checkpoint_interval: float | None
    checkpoint_steps: int | None
    keep_checkpoints: int
    write_vtu: bool
    dt: float | None  # fixed step; None = adaptive
    cfl: float
    dt_max: float | None
    sps_fields: bool  # outputs carry eddy_viscosity and sps_k
    threads: int | None


@dataclass(frozen=True)
class SolverFactory:
    """``factory()`` is a fresh pressure solver of the chosen strategy."""

    method: str
    tolerance: float
    max_iterations: int
    reuse_steps: int

    def __call__(self):
        return make_linear_solver(self.method, self.tolerance, self.max_iterations,
                                  self.reuse_steps)


@dataclass
class Parts:
    """Everything :func:`build` makes for one run."""

    model: Model
    state: State
    new_solver: SolverFactory
    schedule: Schedule
    health: HealthMonitor
    recorders: list
    bounds: tuple[np.ndarray, np.ndarray]


def make_closure(p: Parameters):
    """The turbulence closure: :class:`~mpsflow.physics.sps.SPS` or laminar."""
    from .physics.sps import SPS, Laminar

    if p.turbulence == "sps":
        return SPS(cs=p.sps.cs, cv=p.sps.cv, ce=p.sps.ce, delta=p.sps.delta, re=p.sps.re)
    return Laminar()


def build_model(p: Parameters, setup: CaseSetup) -> Model:
    """The frozen model: radii in metres (``re * d0``) and their ``n0`` and ``lambda0``
    on the initial lattice (eqs. 7-8, 6), and each part of the scheme built once."""
    d0 = p.particle_distance
    dim = p.dim
    sc = p.scheme
    re_n, re_g, re_l = (r * d0 for r in sc.radii)
    n0, _ = lattice_reference(dim, re_n, d0)
    n0_g, _ = lattice_reference(dim, re_g, d0)
    n0_l, lam = lattice_reference(dim, re_l, d0)
    n0_sps, _ = lattice_reference(dim, p.sps.re * d0, d0)
    re_f = sc.filter.radius * d0
    n0_f, lam_f = lattice_reference(dim, re_f, d0)
    period = np.zeros(dim) if setup.period is None else np.asarray(setup.period, float)
    lower = np.zeros(dim) if setup.lower is None else np.asarray(setup.lower, float)
    return Model(
        dim=dim, d0=d0, density=p.density, viscosity=p.viscosity,
        gravity=np.asarray(p.gravity, dtype=float),
        re_number_density=re_n, re_gradient=re_g, re_laplacian=re_l, n0=n0,
        n0_gradient=n0_g, n0_laplacian=n0_l, lambda0=lam,
        source=make_source(sc.source.kind, sc.source.relaxation, sc.source.compressibility,
                           sc.source.clip_negative, sc.source.rate_scale, dim, re_n, d0),
        free_surface=SURFACES[sc.free_surface.kind](sc.free_surface.beta, n0),
        surface_pressure=SURFACE_PRESSURES[sc.free_surface.pressure](d0, n0),
        collision=COLLISIONS[sc.collision.kind](sc.collision.distance * d0,
                                                sc.collision.restitution),
        walls=dataclasses.replace(
            WALL_TREATMENTS[sc.walls.kind](setup.wall_region, sc.walls.mirror_cap),
            pressure=WALL_PRESSURES[sc.walls.pressure]()),
        closure=make_closure(p), n0_sps=n0_sps, period=period,
        lower=lower, moving_walls=tuple(setup.moving_walls),
        velocity_zones=tuple(setup.velocity_zones),
        pressure_gradient=make_pressure_gradient(sc.gradient.kind,
                                                 sc.gradient.stabilizer_radius * d0,
                                                 sc.gradient.surface_minimum,
                                                 sc.gradient.walls),
        surface_walls_in_gradient=sc.gradient.surface_walls,
        laplacian_correction=make_laplacian_correction(
            sc.laplacian.correction, sc.laplacian.correction_passes,
            sc.laplacian.correction_weight, sc.laplacian.correction_memory,
            sc.laplacian.correction_fit, sc.laplacian.correction_tolerance),
        shifting=make_shifting(sc.shifting.kind, sc.shifting.coefficient, d0, re_g, n0_g,
                               re_l),
        velocity_filter=VELOCITY_FILTERS[sc.filter.kind](sc.filter.strength, d0, re_f, n0_f,
                                                         lam_f),
    )


def default_bounds(particles, d0: float) -> tuple[np.ndarray, np.ndarray]:
    """The initial bounding box of all particles, grown by a quarter of its size."""
    lo = particles.pos.min(axis=0)
    hi = particles.pos.max(axis=0)
    pad = 0.25 * (hi - lo) + 10 * d0
    return lo - pad, hi + pad


def build_schedule(p: Parameters) -> Schedule:
    o = p.output
    return Schedule(case=p.case, start_time=p.start_time, end_time=p.end_time,
                    output_interval=p.output_interval,
                    checkpoint_interval=o.checkpoint_interval,
                    checkpoint_steps=o.checkpoint_steps, keep_checkpoints=o.keep_checkpoints,
                    write_vtu=o.vtu, dt=p.dt, cfl=p.cfl, dt_max=p.dt_max,
                    sps_fields=p.turbulence == "sps", threads=p.threads)


def build(p: Parameters, setup: CaseSetup) -> Parts:
    """The parts of a run of ``setup`` (built by the case from ``p``)."""
    model = build_model(p, setup)
    particles = setup.particles
    for wall in model.moving_walls:
        wall.bind(particles)
    s = p.solver
    new_solver = SolverFactory(s.method, s.tolerance, s.max_iterations, s.amg_reuse_steps)
    neighbors = NeighborList(p.cutoff, p.skin * p.particle_distance, model.period,
                             model.lower)
    state = State(particles, p.start_time, 0, neighbors, new_solver())
    recorders = list(setup.recorders or [])
    if p.probes:
        from .probes import build_probe_recorders

        recorders += build_probe_recorders(p, model)
    recorders.append(EnergyRecorder.for_run(model, p.output_interval, p.start_time))
    bounds = setup.bounds or default_bounds(particles, p.particle_distance)
    fluid = state.fluid
    speeds = np.sqrt((particles.vel[fluid] ** 2).sum(axis=1)) if fluid.any() else [0.0]
    health = HealthMonitor(
        p.health, d0=p.particle_distance, fixed_dt=p.dt, tolerance=s.tolerance,
        bounds=bounds, gravity=model.gravity, initial_speed=float(np.max(speeds)),
        case_speed=setup.reference_speed, n_fluid=int(np.count_nonzero(fluid)))
    return Parts(model=model, state=state, new_solver=new_solver,
                 schedule=build_schedule(p), health=health, recorders=recorders,
                 bounds=bounds)
