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
- the :class:`~mpsflow.health.HealthMonitor` and the recorders (the case's and the
  probes).

:class:`~mpsflow.simulation.Simulation` keeps the loop and the scheduling, and holds
the parameters only to write them out (``parameters.json``, checkpoints, summary).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .cases import CaseSetup
from .health import HealthMonitor
from .kernels.operators import lattice_reference
from .neighbors import NeighborList
from .params import Parameters
from .physics.consistency import make_laplacian_correction
from .physics.pressure_gradient import make_pressure_gradient
from .physics.shifting import make_shifting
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
    on the initial lattice (eqs. 7-8, 6)."""
    d0 = p.particle_distance
    dim = p.dim
    n0, _ = lattice_reference(dim, p.re_number_density * d0, d0)
    n0_g, _ = lattice_reference(dim, p.re_gradient * d0, d0)
    n0_l, lam = lattice_reference(dim, p.re_laplacian * d0, d0)
    n0_sps, _ = lattice_reference(dim, p.sps.re * d0, d0)
    period = np.zeros(dim) if setup.period is None else np.asarray(setup.period, float)
    lower = np.zeros(dim) if setup.lower is None else np.asarray(setup.lower, float)
    return Model(
        dim=dim, d0=d0, density=p.density, viscosity=p.viscosity,
        gravity=np.asarray(p.gravity, dtype=float),
        re_number_density=p.re_number_density * d0, re_gradient=p.re_gradient * d0,
        re_laplacian=p.re_laplacian * d0, n0=n0, n0_gradient=n0_g, n0_laplacian=n0_l,
        lambda0=lam, beta=p.beta, relaxation=p.relaxation, compressibility=p.compressibility,
        mixed_source=p.pressure_source == "mixed",
        clip_negative_pressure=p.clip_negative_pressure,
        collision_distance=p.collision_distance * d0 if p.collision else None,
        restitution=p.restitution, closure=make_closure(p), n0_sps=n0_sps, period=period,
        lower=lower, moving_walls=tuple(setup.moving_walls),
        velocity_zones=tuple(setup.velocity_zones),
        pressure_gradient=make_pressure_gradient(p.pressure_gradient, p.stabilizer_radius * d0,
                                                 p.stabilizer_surface_minimum),
        surface_walls_in_gradient=p.surface_walls_in_gradient,
        laplacian_correction=make_laplacian_correction(p.laplacian_correction,
                                                       p.laplacian_correction_passes,
                                                       p.laplacian_correction_weight,
                                                       p.laplacian_correction_memory),
        shifting=make_shifting(p.shifting, p.shifting_coefficient, d0, p.re_gradient * d0,
                               n0_g, p.re_laplacian * d0),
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
