"""A run on several MPI ranks: the serial stages on each rank's particles and halo.

Every rank builds the case (:func:`mpsflow.build.build`), cuts it with
:func:`~.partition.rcb` into boxes of whole cells of side ``re_max + skin`` (periodic
directions are not cut) and keeps the particles in its box, followed by its halo
(:mod:`.exchange`).  On these it runs the stage functions of :func:`mpsflow.step.step`
unchanged, in the same order, and between them copies from the owners to the halo
what a stage wrote before the next one reads it at neighbours:

============================  ==========================================
after                         halo copies refreshed
============================  ==========================================
predict, collide, correct     positions and velocities
shift (when on)               positions
number density                number density (the free-surface flags follow from it)
pressure solve                pressure
SPS velocity gradient, stress the gradient, the stress (inside the closure)
============================  ==========================================

The values a stage computes at halo particles (from their incomplete neighbourhoods)
are never read before they are overwritten, so the owned particles' results are the
serial run's up to the order of the sums.  The neighbour lists are rebuilt when a
particle of any rank has moved more than ``skin / 2`` (the serial test, made
collective); at a rebuild the particles migrate to their owners and the halo is built
anew; where the largest rank then holds more than ``rebalance`` (1.25) times the mean
count, the domain is cut anew first and the particles go to their new owners.  The
pressure equation is solved by :class:`.pressure.DistributedPetscCG`, the
time step is the smallest over the ranks, and the particle count by kind and the set
of particle ids are checked after every step (:class:`ParticlesLost`), as are finite
values and the solver's convergence (:meth:`DistributedRun.check_health`).

Moving walls move the particles of their group that a rank holds (re-attached after
every migration); velocity zones and the periodic wrap act on each particle by its
position, so halo copies follow their owners.  Not distributed (a one-line
:class:`~mpsflow.errors.ParameterError`): zones that keep state per particle (the
jet's kinematic zone).  The SPS closure reads the velocity gradient and the stress at
neighbours within its one call; it refreshes both through its ``halo`` hook.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..build import build
from ..cases import CaseSetup
from ..errors import ParameterError
from ..health import SimulationError
from ..neighbors import max_displacement_sq, wrap_periodic
from ..params import Parameters
from ..particles import KIND_NAMES, Particles
from ..physics.sps import SPS, Laminar
from ..physics.surface import ZeroSurfacePressure
from ..physics.walls import VelocityZone
from ..simulation import following, landing_dt
from ..solvers.petsc import petsc
from ..stages.collide import collide
from ..stages.correct import correct
from ..stages.explicit import explicit_forces
from ..stages.free_surface import detect_free_surface
from ..stages.neighbors import short_radius
from ..stages.number_density import number_density
from ..stages.predict import predict
from ..stages.pressure import solve_pressure
from ..stages.shift import shift
from ..stages.time_step import stable_dt
from ..state import State, StepInfo
from .exchange import Exchange, take
from .partition import PartitionError, rcb
from .pressure import DistributedPetscCG

# the largest rank's share of the particles, over the mean, above which a rebuild of
# the neighbour lists cuts the domain anew (RCB of the particles where they are now)
REBALANCE = 1.25

# what the state holds per particle beyond the particles' arrays and a later step reads:
# the closure's eddy viscosity (the next time step) and SPS energy (outputs)
CARRIED = ("eddy_viscosity", "sps_k")


class ParticlesLost(RuntimeError):
    """The particles of all ranks no longer add up to those of the start."""


def world():
    """mpi4py's ``COMM_WORLD``, or a one-line :class:`ParameterError` without mpi4py."""
    try:
        from mpi4py import MPI
    except ImportError as exc:
        raise ParameterError(f"a run on several MPI ranks needs mpi4py, which cannot be "
                             f"imported ({exc}); install it with scripts/install-petsc.sh"
                             ) from None
    return MPI.COMM_WORLD


def check_distributable(model) -> None:
    """A :class:`ParameterError` for what the distributed step does not support."""
    if any(type(zone) is not VelocityZone for zone in model.velocity_zones):
        raise ParameterError("a run on several MPI ranks supports plain velocity zones "
                             "only (the jet's kinematic zone keeps state per particle); "
                             "run it on one rank")
    if not isinstance(model.closure, Laminar | SPS):
        raise ParameterError(f"a run on several MPI ranks does not support the closure "
                             f"{type(model.closure).__name__}; run it on one rank")
    # parts that read pressure gradients at the halo's particles before the solve, where
    # their neighbourhoods are incomplete (no refresh for them yet)
    if not isinstance(model.surface_pressure, ZeroSurfacePressure):
        raise ParameterError("a run on several MPI ranks supports scheme.free_surface."
                             "pressure = 'zero' only; run it on one rank")
    if getattr(model.laplacian_correction, "active", False):
        raise ParameterError("a run on several MPI ranks supports scheme.laplacian."
                             "correction = 'none' only; run it on one rank")


@dataclass
class Fingerprint:
    """What must stay the same in every step: particles by kind, the sums of the ids
    and of their squares (int64)."""

    values: np.ndarray

    @classmethod
    def of(cls, kind: np.ndarray, ids: np.ndarray) -> Fingerprint:
        counts = [np.count_nonzero(kind == k) for k in KIND_NAMES]
        ids = ids.astype(np.int64)
        return cls(np.array([*counts, ids.sum(), (ids * ids).sum()], dtype=np.int64))


class DistributedRun:
    """A run of ``setup`` on the ranks of ``comm`` (default ``COMM_WORLD``).

    ``state`` holds this rank's particles (owned first, ``n_owned`` of them, sorted by
    ``ids``) and then its halo, as one :class:`~mpsflow.state.State` of the serial step.
    ``rebalance``: the largest rank's count over the mean above which a rebuild cuts
    the domain anew (None: never; 1: at every rebuild).
    """

    def __init__(self, params: Parameters, setup: CaseSetup, comm=None,
                 rebalance: float | None = REBALANCE):
        self.comm = world() if comm is None else comm
        self.rank = self.comm.Get_rank()
        # what can go wrong before the first message, decided by all ranks together, so
        # that a rank that fails here does not leave the others waiting for it
        try:
            parts, partition = self._prepare(params, setup)
            failure = None
        except (ParameterError, PartitionError) as exc:
            failure = exc
        failures = self.comm.allgather(None if failure is None else
                                       (type(failure) is PartitionError, str(failure)))
        if failure is not None:
            raise failure
        for partition_error, text in filter(None, failures):
            raise (PartitionError if partition_error else ParameterError)(text)
        self.params = params
        self.schedule = parts.schedule
        self.exchange = None  # made below; the closure refreshes through it
        self.model = parts.model
        if isinstance(parts.model.closure, SPS):
            self.model = replace(parts.model, closure=replace(
                parts.model.closure, halo=lambda a: self.exchange.refresh(a)))
        particles = parts.state.particles
        self.partition = partition
        self.exchange = Exchange(self.comm, self.partition)
        arrays = {**particles.arrays(), **{k: getattr(parts.state, k) for k in CARRIED},
                  "id": np.arange(particles.n, dtype=np.int64)}
        self.fingerprint = Fingerprint.of(particles.kind, arrays["id"])
        s = params.solver
        self.solver = DistributedPetscCG(self.comm, s.tolerance, s.max_iterations)
        self.neighbors = parts.state.neighbors
        self.time, self.step_count = params.start_time, 0
        self.rebuilds = 0
        self.rebalance = rebalance
        self.repartitions = 0
        mine = self.partition.owner(particles.pos) == self.rank
        self._localise(take(arrays, mine))
        self.check_particles()

    def _prepare(self, params: Parameters, setup: CaseSetup):
        """``(parts, partition)``: the case's parts and their cut into this
        communicator's ranks, or the :class:`ParameterError` or :class:`PartitionError`
        of bad input."""
        try:
            petsc()
        except ParameterError:
            raise ParameterError("a run on several MPI ranks needs petsc4py, which cannot "
                                 "be imported; install PETSc and petsc4py with "
                                 "scripts/install-petsc.sh, or run on one rank") from None
        parts = build(params, setup)
        check_distributable(parts.model)
        cell = params.cutoff + params.skin * params.particle_distance
        return parts, rcb(parts.state.particles.pos, cell, self.comm.Get_size(),
                          directions=parts.model.period == 0.0)

    # ------------------------------------------------------------ the particles
    def _localise(self, owned: dict[str, np.ndarray]) -> None:
        """Hold ``owned`` and its halo as the state; number the pressure rows; build
        the neighbour lists."""
        self.n_owned = owned["pos"].shape[0]
        local = self.exchange.build_halo(owned)
        self.ids = local.pop("id")
        carried = {name: local.pop(name) for name in CARRIED}
        state = State(Particles.from_arrays(local), self.time, self.step_count,
                      self.neighbors, self.solver)
        for name, values in carried.items():
            getattr(state, name)[:] = values
        owned_rows = int(np.count_nonzero(state.pressure_carrier[:self.n_owned]))
        first = self.comm.exscan(owned_rows) or 0
        global_row = np.full(state.particles.n, -1.0)
        global_row[state.rows[:owned_rows]] = first + np.arange(owned_rows)
        self.exchange.refresh(global_row)
        self.solver.set_rows(global_row[state.rows].astype(np.int64), owned_rows,
                             self.comm.allreduce(owned_rows))
        self.neighbors.update(state.particles.pos, force=True,
                              inner_cutoff=short_radius(self.model))
        for wall in self.model.moving_walls:  # this rank's copy of the model's walls
            wall.attach(state.particles)
        self.state = state

    def owned(self) -> dict[str, np.ndarray]:
        """This rank's particles' arrays (copies), ``id`` and :data:`CARRIED` among them."""
        s = self.state
        n = self.n_owned
        return {**{k: v[:n].copy() for k, v in s.particles.arrays().items()},
                **{k: getattr(s, k)[:n].copy() for k in CARRIED}, "id": self.ids[:n].copy()}

    def update_neighbors(self) -> bool:
        """The collective rebuild: when a particle of any rank moved more than ``skin /
        2`` since the last one, migrate, build the halo and the lists again."""
        nl = self.neighbors
        n = self.n_owned
        pos = self.state.particles.pos
        limit = 0.5 * nl.skin
        moved = max_displacement_sq(pos[:n], nl.reference[:n], nl.period) > limit * limit
        if not self.exchange.any(moved):
            return False
        partition = self._new_partition()
        if partition is None:
            owned = self.exchange.migrate(self.owned())
        else:
            owned = self.exchange.repartition(self.owned(), partition)
            self.partition = partition
            self.repartitions += 1
        self._localise(owned)
        self.rebuilds += 1
        return True

    def _new_partition(self):
        """A new RCB cut of all ranks' particles where the largest rank holds more than
        ``rebalance`` times the mean (and a cut can be made), else None."""
        if self.rebalance is None or self.comm.Get_size() == 1:
            return None
        counts = np.array(self.comm.allgather(self.n_owned))
        if counts.max() <= self.rebalance * counts.mean():
            return None
        mine = self.state.particles.pos[:self.n_owned]
        pos = np.concatenate(self.comm.allgather(mine))
        self.exchange.messages += self.comm.Get_size() - 1
        self.exchange.bytes += (self.comm.Get_size() - 1) * mine.nbytes
        try:
            return rcb(pos, self.partition.cell, self.comm.Get_size(),
                       directions=self.model.period == 0.0)
        except PartitionError:  # the same on every rank: keep the old cut
            return None

    def check_particles(self) -> None:
        """Raise :class:`ParticlesLost` unless the owned particles of all ranks are
        those of the start: the same count of every kind and the same ids, each once."""
        from mpi4py import MPI

        n = self.n_owned
        ids = self.ids[:n]
        mine = Fingerprint.of(self.state.particles.kind[:n], ids).values
        total = np.empty_like(mine)
        self.comm.Allreduce(mine, total, op=MPI.SUM)
        twice = self.comm.allreduce(int(ids.size - np.unique(ids).size))
        if twice or not np.array_equal(total, self.fingerprint.values):
            raise ParticlesLost(f"step {self.step_count}: the particles of all ranks "
                                f"{total.tolist()} are not those of the start "
                                f"{self.fingerprint.values.tolist()} (fluid, wall, dummy, "
                                f"sum of ids, sum of squares), {twice} held twice")

    # ------------------------------------------------------------ the step
    def step(self, dt: float) -> StepInfo:
        """One step of :func:`mpsflow.step.step` on this rank's particles and halo."""
        m = self.model
        x = self.exchange
        rebuilds = int(self.update_neighbors())
        s = self.state
        explicit_forces(m, s)
        predict(m, s, dt)
        x.refresh(s.particles.pos, s.particles.vel)
        collide(m, s, dt)
        x.refresh(s.particles.pos, s.particles.vel)
        rebuilds += int(self.update_neighbors())
        s = self.state
        p = s.particles
        number_density(m, s)
        x.refresh(p.number_density)
        detect_free_surface(m, s)
        solve = solve_pressure(m, s, dt)
        x.refresh(p.pressure)
        correct(m, s, dt)
        x.refresh(p.pos, p.vel)
        if m.shifting.active:
            shift(m, s, dt)
            x.refresh(p.pos)
        self.time = s.time = s.time + dt
        self.step_count = s.step = s.step + 1
        for zone in m.velocity_zones:  # by position: the halo copies get the same
            zone.apply(p, s.time)
        if np.any(m.period > 0.0):
            wrap_periodic(p.pos, m.lower, m.period)
        self.check_particles()
        surface = self.comm.allreduce(int(np.count_nonzero(p.free_surface[:self.n_owned])))
        return StepInfo(dt, solve, rebuilds, surface)

    def next_dt(self, t_target: float) -> float:
        """The serial run's step: the stable step of all particles (the halo holds
        copies, so the smallest of the ranks' is the serial one), landing on
        ``t_target``."""
        from mpi4py import MPI

        sc = self.schedule
        dt = sc.dt
        if dt is None:
            dt = self.comm.allreduce(stable_dt(self.model, self.state, sc.cfl, sc.dt_max),
                                     op=MPI.MIN)
        return landing_dt(dt, t_target - self.time)

    def advance(self, t_target: float) -> StepInfo:
        """One step towards ``t_target``, landing on it exactly when close."""
        if not t_target > self.time:
            raise ValueError(f"advance: target time {t_target:.6g} s is not after the "
                             f"current time {self.time:.6g} s")
        info = self.step(self.next_dt(t_target))
        if abs(self.time - t_target) <= 1e-9 * max(1.0, abs(t_target)):
            self.time = self.state.time = t_target
        self.check_health(info)
        return info

    def check_health(self, info: StepInfo) -> None:
        """The serial run's stops that need no output folder, on all ranks at once:
        :class:`~mpsflow.health.SimulationError` for non-finite values at any rank's
        particles, or a pressure solve that did not converge (PETSc's verdict, the same
        on every rank)."""
        n = self.n_owned
        p = self.state.particles
        finite = all(np.isfinite(a[:n]).all() for a in (p.pos, p.vel, p.pressure))
        where = f"step {self.step_count}, t = {self.time:.6g} s"
        if self.exchange.any(not finite):
            raise SimulationError(f"{where}: non-finite positions, velocities or pressures")
        if not info.solve.converged:
            raise SimulationError(f"{where}: the pressure solve did not converge in "
                                  f"{info.solve.iterations} iterations (relative residual "
                                  f"{info.solve.residual:.3g})")

    def run(self, end_time: float | None = None, writer=None, on_step=None) -> int:
        """Run to ``end_time`` (default: the case's) with the serial run's steps, which
        land on every output time; ``writer(self, index)`` writes output ``index``
        (the first at the start), ``on_step(self, info)`` follows every step.  Returns
        the steps taken."""
        sc = self.schedule
        end = sc.end_time if end_time is None else min(end_time, sc.end_time)
        eps = 1e-9 * max(1.0, end)
        count = 0
        if writer is not None:
            writer(self, count)
        next_output = following(self.time, sc.output_interval, sc.start_time, sc.end_time)
        steps = 0
        while self.time < end - eps:
            info = self.advance(min(next_output, sc.end_time))
            steps += 1
            if on_step is not None:
                on_step(self, info)
            if self.time >= next_output - eps:
                count += 1
                if writer is not None:
                    writer(self, count)
                next_output = following(self.time, sc.output_interval, sc.start_time,
                                        sc.end_time)
        return steps

    # ------------------------------------------------------------ results
    def gather(self) -> dict[str, np.ndarray] | None:
        """On rank 0 every particle's arrays in id order (the serial run's order); None
        on the other ranks."""
        parts = self.comm.gather(self.owned(), root=0)
        if self.rank != 0:
            return None
        every = {k: np.concatenate([q[k] for q in parts]) for k in parts[0]}
        order = np.argsort(every["id"], kind="stable")
        return {k: v[order] for k, v in every.items()}

    def point_arrays(self) -> dict[str, np.ndarray]:
        """The point arrays of this rank's piece of an output: the serial output's, the
        global ``id`` included, and the ``rank``."""
        p = self.state.particles
        n = self.n_owned
        arrays = {"id": self.ids[:n], "velocity": p.vel[:n], "pressure": p.pressure[:n],
                  "number_density": p.number_density[:n],
                  "kind": p.kind[:n].astype(np.int32), "tag": p.tag[:n],
                  "free_surface": p.free_surface[:n].astype(np.int8),
                  "lost": np.zeros(n, dtype=np.int8),
                  "rank": np.full(n, self.rank, dtype=np.int32)}
        if self.schedule.sps_fields:
            arrays["eddy_viscosity"] = self.state.eddy_viscosity[:n]
            arrays["sps_k"] = self.state.sps_k[:n]
        return arrays

