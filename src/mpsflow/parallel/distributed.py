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
stabilize, shift (when on)    positions and velocities, positions
number density                number density (the free-surface flags follow from it)
pressure solve                pressure
SPS velocity gradient, stress the gradient, the stress (inside the closure)
extrapolated surface values   the values (inside the surface pressure)
defect of each pass           the last pressure, its gradient (inside the correction)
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
of particle ids are checked after every step (:class:`ParticlesLost`), and so are the
serial run's health checks, on the owned particles and combined over the ranks
(:meth:`DistributedRun.check_health`).  :meth:`DistributedRun.checkpoint_data` is a
rank's piece of a checkpoint (:mod:`.checkpoint`); ``restored`` starts a run from the
particles of a checkpoint written on any number of ranks, cut anew.  The recorders
that say ``distributed`` (the probes, the energy budget, the jet's) sample after every
step, each rank over its owned particles, their sums combined over the ranks
(:class:`~mpsflow.sampling.Ranks`); their state is in the checkpoints.  SIGINT or
SIGTERM on any rank stops all of them after the same step, with a checkpoint.

Moving walls move the particles of their group that a rank holds (re-attached after
every migration); velocity zones and the periodic wrap act on each particle by its
position, so halo copies follow their owners; a zone that keeps state per particle (the
jet's kinematic zone) has it carried with the particles when they migrate
(``per_particle``).  The parts that read, within one call, values they computed at
neighbours (the SPS closure, the extrapolated surface pressure, the gradient-divergence
correction) refresh them through their ``halo`` hook.  Not distributed (a one-line
:class:`~mpsflow.errors.ParameterError`): the wall pressure set from the fluid
(``scheme.walls.pressure = "hydrostatic"``) and a recorder that does not combine the
ranks.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..build import build
from ..cases import CaseSetup
from ..errors import ParameterError
from ..health import Finding, SimulationError, WarningLog, _vector
from ..neighbors import max_displacement_sq
from ..params import Parameters
from ..particles import KIND_NAMES, Particles
from ..physics.sps import SPS, Laminar
from ..physics.walls import VelocityZone
from ..restart import schedule_scalars
from ..sampling import Ranks
from ..simulation import RunInterrupted, StopSignals, following, landing_dt
from ..solvers.petsc import petsc
from ..stages.neighbors import short_radius
from ..stages.time_step import stable_dt
from ..state import State, StepInfo
from ..step import KEPT, step
from .checkpoint import latest_step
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


def check_recorders(recorders) -> None:
    """A :class:`ParameterError` for a recorder that cannot run on several ranks: one
    that does not say it combines the ranks' particles (``distributed = True``: the
    probes, the energy budget, the jet's recorder and its kinematic zone)."""
    for rec in recorders:
        if not getattr(rec, "distributed", False):
            raise ParameterError(f"a run on several MPI ranks cannot record "
                                 f"{type(rec).__name__}; run it on one rank")


def check_distributable(model) -> None:
    """A :class:`ParameterError` for what the distributed step does not support."""
    for zone in model.velocity_zones:
        if type(zone) is not VelocityZone and not hasattr(zone, "per_particle"):
            raise ParameterError(f"a run on several MPI ranks supports velocity zones "
                                 f"that act by position or carry their state with the "
                                 f"particles, not {type(zone).__name__}; run it on one "
                                 "rank")
    if getattr(getattr(model.walls, "pressure", None), "active", False):
        # set at every wall from the fluid around it, between the passes of a step: the
        # halo's walls would need the fluid beyond the halo
        raise ParameterError("a run on several MPI ranks does not support "
                             "scheme.walls.pressure = 'hydrostatic'; run it on one rank")
    if not isinstance(model.closure, Laminar | SPS):
        raise ParameterError(f"a run on several MPI ranks does not support the closure "
                             f"{type(model.closure).__name__}; run it on one rank")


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


class RankSeam:
    """The seam of :func:`mpsflow.step.step` on one rank of ``run``: the collective
    rebuild with migration (:meth:`DistributedRun.update_neighbors`), the refresh of
    the halo copies from their owners, and counts over the owned particles of all
    ranks."""

    def __init__(self, run: DistributedRun):
        self.run = run

    def neighbors(self, model, s: State, kept: tuple[str, ...] = ()) -> tuple[State, bool]:
        rebuilt = self.run.update_neighbors(kept)
        return self.run.state, rebuilt

    def refresh(self, *arrays: np.ndarray) -> None:
        self.run.exchange.refresh(*arrays)

    def count(self, flags: np.ndarray) -> int:
        run = self.run
        return run.comm.allreduce(int(np.count_nonzero(flags[:run.n_owned])))


class DistributedRun:
    """A run of ``setup`` on the ranks of ``comm`` (default ``COMM_WORLD``).

    ``state`` holds this rank's particles (owned first, ``n_owned`` of them, sorted by
    ``ids``) and then its halo, as one :class:`~mpsflow.state.State` of the serial step.
    ``rebalance``: the largest rank's count over the mean above which a rebuild cuts
    the domain anew (None: never; 1: at every rebuild).
    """

    def __init__(self, params: Parameters, setup: CaseSetup, comm=None,
                 rebalance: float | None = REBALANCE, restored: tuple[dict, dict] | None = None):
        self.comm = world() if comm is None else comm
        self.rank = self.comm.Get_rank()
        self.ranks = Ranks(self.comm)  # how the recorders combine the ranks' sums
        # what can go wrong before the first message, decided by all ranks together, so
        # that a rank that fails here does not leave the others waiting for it
        try:
            parts, partition = self._prepare(params, setup, restored)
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
        # the velocity zones whose state is per particle (the jet's kinematic zone)
        self._zones = [z for z in parts.model.velocity_zones if hasattr(z, "per_particle")]
        self.model = _with_halo(parts.model, lambda a: self.exchange.refresh(a))
        particles = parts.state.particles
        self.partition = partition
        self.exchange = Exchange(self.comm, self.partition)
        lost = np.zeros(particles.n, dtype=np.bool_)
        if restored is not None and "lost" in restored[0]:
            lost[:] = restored[0]["lost"]
        arrays = {**particles.arrays(), **{k: getattr(parts.state, k) for k in CARRIED},
                  "id": np.arange(particles.n, dtype=np.int64), "lost": lost}
        self.fingerprint = Fingerprint.of(particles.kind, arrays["id"])
        s = params.solver
        self.solver = DistributedPetscCG(self.comm, s.tolerance, s.max_iterations)
        self.neighbors = parts.state.neighbors
        self.time, self.step_count = params.start_time, 0
        self.health = parts.health
        self.recorders = parts.recorders
        self._recorder_states: list[dict] | None = None
        self._recording = False
        self.log = WarningLog() if self.rank == 0 else None
        self._stop_signal: int | None = None  # SIGINT or SIGTERM received (StopSignals)
        self.warnings = 0
        self._stable_dt: float | None = None
        sc = self.schedule
        self.output_count = 0
        self.next_output = sc.start_time
        self.next_checkpoint = following(self.time, sc.checkpoint_interval, sc.start_time,
                                         sc.end_time)
        if restored is not None:
            self._restore_scalars(*restored)
        self.rebuilds = 0
        self.seam = RankSeam(self)
        self.rebalance = rebalance
        self.repartitions = 0
        mine = self.partition.owner(particles.pos) == self.rank
        self._localise(take(arrays, mine))
        self.check_particles()

    def _prepare(self, params: Parameters, setup: CaseSetup,
                 restored: tuple[dict, dict] | None = None):
        """``(parts, partition)``: the case's parts (with the particles of ``restored``,
        a checkpoint's arrays in id order, when given) and their cut into this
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
        check_recorders(parts.recorders)
        if restored is not None:
            _load_particles(parts.state, restored[0])
        cell = params.cutoff + params.skin * params.particle_distance
        return parts, rcb(parts.state.particles.pos, cell, self.comm.Get_size(),
                          directions=parts.model.period == 0.0)

    @property
    def particles(self) -> Particles:
        """This rank's particles: owned (``n_owned``) first, then the halo."""
        return self.state.particles

    # ------------------------------------------------------------ the particles
    def _localise(self, owned: dict[str, np.ndarray]) -> None:
        """Hold ``owned`` and its halo as the state; number the pressure rows; build
        the neighbour lists."""
        self.n_owned = owned["pos"].shape[0]
        kept = {name: owned.pop(name) for name in KEPT if name in owned}  # no halo copies
        local = self.exchange.build_halo(owned)
        for i, zone in enumerate(self._zones):  # their state, in the new order
            names = [k for k in local if k.startswith(f"zone{i}.")]
            if names:
                zone.load_per_particle({k[len(f"zone{i}."):]: local.pop(k) for k in names})
        self.ids = local.pop("id")
        self.lost = local.pop("lost")
        carried = {name: local.pop(name) for name in CARRIED}
        state = State(Particles.from_arrays(local), self.time, self.step_count,
                      self.neighbors, self.solver)
        for name, values in carried.items():
            getattr(state, name)[:] = values
        for name, values in kept.items():
            getattr(state, name)[:self.n_owned] = values
        state.fluid &= ~self.lost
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

    def owned(self, kept: tuple[str, ...] = (), zones: bool = False
              ) -> dict[str, np.ndarray]:
        """This rank's particles' arrays (copies), ``id``, :data:`CARRIED` and the
        state arrays ``kept`` among them; with ``zones``, the state of the velocity
        zones that keep one per particle too (``zoneI.NAME``)."""
        s = self.state
        n = self.n_owned
        arrays = {**{k: v[:n].copy() for k, v in s.particles.arrays().items()},
                  **{k: getattr(s, k)[:n].copy() for k in (*CARRIED, *kept)},
                  "id": self.ids[:n].copy(), "lost": self.lost[:n].copy()}
        if zones:
            for i, zone in enumerate(self._zones):
                for name, values in zone.per_particle(s.particles.n).items():
                    arrays[f"zone{i}.{name}"] = values[:n].copy()
        return arrays

    def update_neighbors(self, kept: tuple[str, ...] = ()) -> bool:
        """The collective rebuild: when a particle of any rank moved more than ``skin /
        2`` since the last one, migrate (with the state arrays ``kept``), build the halo
        and the lists again."""
        nl = self.neighbors
        n = self.n_owned
        pos = self.state.particles.pos
        limit = 0.5 * nl.skin
        moved = max_displacement_sq(pos[:n], nl.reference[:n], nl.period) > limit * limit
        if not self.exchange.any(moved):
            return False
        partition = self._new_partition()
        if partition is None:
            owned = self.exchange.migrate(self.owned(kept, zones=True))
        else:
            owned = self.exchange.repartition(self.owned(kept, zones=True), partition)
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
        """One step of :func:`mpsflow.step.step` on this rank's particles and halo, through
        this run's seam (:class:`RankSeam`); then the particles are checked."""
        info = step(self.model, self.state, dt, self.seam)
        self.time, self.step_count = self.state.time, self.state.step
        self.check_particles()
        return info

    def next_dt(self, t_target: float) -> float:
        """The serial run's step: the stable step of all particles (the halo holds
        copies, so the smallest of the ranks' is the serial one), landing on
        ``t_target``."""
        from mpi4py import MPI

        sc = self.schedule
        dt = sc.dt
        if dt is None:
            dt = self._stable_dt = self.comm.allreduce(
                stable_dt(self.model, self.state, sc.cfl, sc.dt_max), op=MPI.MIN)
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
        for rec in self.recorders:  # collective: every rank samples its own particles
            rec.after_step(self, info)
        return info

    def check_health(self, info: StepInfo) -> None:
        """The serial run's health checks (:class:`~mpsflow.health.HealthMonitor`, in
        its order: non-finite values, fluid out of the domain box, the Courant number of
        a fixed step, the pressure solve, a runaway) on the owned particles, combined
        over the ranks by one small all-gather, so that every rank finds the same: a
        ``stop`` raises :class:`~mpsflow.health.SimulationError` on every rank, a
        ``warn`` is one line from rank 0.  Fluid that left the box is frozen (velocity
        zero, no longer fluid) by its owner, as in a serial run; the flag travels with
        the particle."""
        h = self.health
        n = self.n_owned
        p = self.state.particles
        pos, vel = p.pos[:n], p.vel[:n]
        fluid = self.state.fluid[:n]
        dim = pos.shape[1]
        finite = all(np.isfinite(a[:n]).all() for a in (p.pos, p.vel, p.pressure))
        outside = fluid & (np.any(pos < h.lo, axis=1) | np.any(pos > h.hi, axis=1))
        if outside.any():
            self.lost[:n] |= outside
            fluid &= ~outside
            vel[outside] = 0.0
        speed2 = np.where(fluid, (vel * vel).sum(axis=1), 0.0) if finite else np.zeros(n)
        fast = int(np.argmax(speed2)) if n else 0
        first = int(np.argmax(outside)) if outside.any() else 0
        mine = np.zeros(5 + 2 * dim)
        mine[:5] = (not finite, np.count_nonzero(outside),
                    np.count_nonzero(self.lost[:n]), speed2[fast] if n else 0.0,
                    self.ids[fast] if n else -1)
        if n:
            mine[5:5 + dim] = pos[fast]
        if outside.any():
            mine[5 + dim:] = pos[first]
        firsts = self.ids[first] if outside.any() else -1
        every = np.array(self.comm.allgather(np.append(mine, firsts)))
        where = f"step {self.step_count}, t = {self.time:.6g} s"
        if every[:, 0].any():
            r = int(np.argmax(every[:, 0]))
            self._found(Finding(h.h.non_finite, "non-finite", f"non-finite positions, "
                                f"velocities or pressures on rank {r}"), where)
        n_out = int(every[:, 1].sum())
        if n_out:  # the halo copies of the lost particles stop being fluid too, now
            flags = self.lost.astype(np.float64)
            self.exchange.refresh(flags, p.vel)
            self.lost = flags > 0.0
            self.state.fluid &= ~self.lost
            r = int(np.argmax(every[:, 1] > 0))
            total = int(every[:, 2].sum())
            share = total / h.n_fluid
            action = h.h.out_of_bounds if share > h.h.lost_fraction else "warn"
            self._found(Finding(action, "out-of-bounds", (
                f"{n_out} fluid particle(s) left the domain box {_vector(h.lo)}.."
                f"{_vector(h.hi)} ({total} lost in all, {100 * share:.2g} % of the fluid; "
                f"health.lost_fraction = {h.h.lost_fraction:g}), e.g. particle id "
                f"{int(every[r, -1])} at {_vector(every[r, 5 + dim:5 + 2 * dim])}; lost "
                "particles are frozen")), where)
        r = int(np.argmax(every[:, 3]))
        speed = float(np.sqrt(every[r, 3]))
        fastest = f"particle id {int(every[r, 4])} at {_vector(every[r, 5:5 + dim])}"
        if h.fixed_dt is not None and speed > 0.0:
            courant = speed * info.dt / h.d0
            if courant > h.h.courant_limit:
                self._found(Finding(h.h.courant, "courant", (
                    f"Courant number {courant:.3g} above {h.h.courant_limit:g} (step "
                    f"{info.dt:g} s, fixed dt = {h.fixed_dt:g} s; {fastest}, speed "
                    f"{speed:.3g} m/s)")), where)
        self._found(h.check_solver(info.solve), where)
        for wall in self.model.moving_walls:
            h.drive(float(np.linalg.norm(wall.velocity_at(self.time, self.model.dim))))
        for zone in self.model.velocity_zones:
            h.drive(float(np.linalg.norm(zone.velocity(self.time))))
        limit = h.h.runaway_speed_factor * h.reference_speed
        if limit > 0.0 and speed > limit:
            self._found(Finding(h.h.runaway, "runaway", (
                f"runaway: fluid speed {speed:.3g} m/s at {fastest} is above "
                f"{h.h.runaway_speed_factor:g} x {h.reference_speed:.3g} m/s, what the case "
                "can produce (health.runaway_speed_factor); likely cause: the scheme is "
                "unstable for this case (try a smaller cfl or particle_distance)")), where)
        else:
            self._found(h.check_dt_collapse(self._stable_dt), where)

    def _found(self, finding: Finding | None, where: str) -> None:
        if finding is None:
            return
        if finding.action == "stop":
            if self.log is not None:
                self.log.flush()
            raise SimulationError(f"{where}: {finding.text}")
        self.warnings += 1
        if self.log is not None:
            self.log.warn(finding.kind, f"{where}: {finding.text}", self.time)

    # ------------------------------------------------------------ checkpoints
    def checkpoint_data(self) -> tuple[dict, dict]:
        """``(arrays, scalars)`` of this rank's piece of a checkpoint of now
        (:mod:`.checkpoint`): the owned particles (copies), the health checks' state,
        the time and the schedule."""
        arrays = {f"p.{k}": v for k, v in self.owned().items()}
        health = self.health.state_dict()
        arrays["g.health.dts"] = np.array(health["dts"], copy=True)
        nc = self.next_checkpoint
        scalars = {"time": float(self.time), "step": int(self.step_count),
                   "output_count": int(self.output_count),
                   "next_output": float(self.next_output),
                   "next_checkpoint": -1.0 if nc is None else float(nc),
                   "case": self.schedule.case, "ranks": int(self.comm.Get_size()),
                   "health.drive_speed": float(health["drive_speed"])}
        for i, rec in enumerate(self.recorders):  # the same on every rank
            state = rec.state_dict()
            if hasattr(rec, "per_particle"):  # a zone: its positions are those at the end
                state = {"time": state["time"]}  # of the step, remembered at the resume
            for key, value in state.items():
                if isinstance(value, np.ndarray):
                    arrays[f"g.recorder{i}.{key}"] = np.array(value, copy=True)
                else:
                    scalars[f"recorder{i}.{key}"] = value
        return arrays, scalars

    def _restore_scalars(self, arrays: dict, scalars: dict) -> None:
        (self.time, self.step_count, self.output_count, self.next_output,
         self.next_checkpoint) = schedule_scalars(scalars)
        self.health.load_state_dict({"drive_speed": scalars["health.drive_speed"],
                                     "dts": arrays["g.health.dts"]})
        states = []
        for i in range(len(self.recorders)):
            prefix = f"recorder{i}."
            state = {k[len(prefix):]: v for k, v in scalars.items() if k.startswith(prefix)}
            state.update({k[len(prefix) + 2:]: v for k, v in arrays.items()
                          if k.startswith("g." + prefix)})
            states.append(state)
        self._recorder_states = states

    def start_recorders(self, folder=None) -> None:
        """Start the recorders (once; collective), their files in ``folder`` written by
        rank 0, with the state of the checkpoint the run was restored from."""
        if self._recording:
            return
        self._recording = True
        for i, rec in enumerate(self.recorders):
            rec.start(self, folder)
            if self._recorder_states and self._recorder_states[i]:  # none in older ones
                rec.load_state_dict(self._recorder_states[i])

    def finish_recorders(self) -> None:
        """Close the recorders' files at the end of the run (collective: the energy
        budget's last row)."""
        for rec in self.recorders:
            rec.finish(self)

    def summary_items(self) -> dict:
        """What the recorders add to ``summary.json`` (the energy budget); collective."""
        out: dict = {}
        for rec in self.recorders:
            items = getattr(rec, "summary_items", None)
            if items is not None:
                out.update(items(self))
        return out

    def _checkpoint_due(self) -> bool:
        sc = self.schedule
        eps = 1e-9 * max(1.0, sc.end_time)
        if sc.checkpoint_steps is not None and self.step_count % sc.checkpoint_steps == 0:
            return True
        return self.next_checkpoint is not None and self.time >= self.next_checkpoint - eps

    def run(self, end_time: float | None = None, writer=None, on_step=None,
            checkpoint=None, folder=None) -> int:
        """Run to ``end_time`` (default: the case's) with the serial run's steps, which
        land on every output and checkpoint time; ``writer(self, index)`` writes output
        ``index`` (the first at the start of a new run), ``on_step(self, info)`` follows
        every step, ``checkpoint(data)`` writes a checkpoint (collectively) of
        :meth:`checkpoint_data` or of ``data`` and returns its manifest's path: at the
        start of a new run, on the serial run's schedule (``checkpoint_interval``,
        ``checkpoint_steps``) and at the end.  A health stop writes the checkpoint of the
        last healthy output and raises :class:`~mpsflow.health.SimulationError` naming
        it.  The recorders (probes, the energy budget) start first, their files in
        ``folder`` (None: rows kept in memory on rank 0), sample after every step and
        are finished at the case's end.  SIGINT or SIGTERM on any rank stops every rank
        after the same step (the ranks agree after every step), with a checkpoint of it,
        and raises :class:`~mpsflow.simulation.RunInterrupted`.  Returns the steps
        taken."""
        sc = self.schedule
        end = sc.end_time if end_time is None else min(end_time, sc.end_time)
        eps = 1e-9 * max(1.0, end)
        self._written_step = None  # the step of the last checkpoint written
        self._last_checkpoint = None  # and its manifest

        def save(data=None):
            if checkpoint is None:
                return None
            data = self.checkpoint_data() if data is None else data
            self._written_step = int(data[1]["step"])
            self._last_checkpoint = checkpoint(data)
            return self._last_checkpoint

        self.start_recorders(folder)
        if self.step_count == 0 and self.output_count == 0:
            if writer is not None:
                writer(self, 0)
            self.output_count = 1
            self.next_output = following(self.time, sc.output_interval, sc.start_time,
                                         sc.end_time)
            save()
        healthy = self.checkpoint_data() if checkpoint is not None else None
        with StopSignals(self):
            steps = self._loop(end, writer, on_step, save, healthy)
        if (self.time >= sc.end_time - eps and self.step_count > 0
                and self._written_step != self.step_count):
            save()
        if self.time >= sc.end_time - eps:
            self.finish_recorders()
        if self.log is not None:
            self.log.flush()
        return steps

    def _loop(self, end: float, writer, on_step, save, healthy) -> int:
        """The steps of :meth:`run` to ``end``; ``save(data=None)`` writes a checkpoint,
        ``healthy`` the data of the last healthy output's."""
        from mpi4py import MPI

        sc = self.schedule
        eps = 1e-9 * max(1.0, end)
        steps = 0
        while self.time < end - eps:
            target = min(self.next_output, sc.end_time, self.next_checkpoint or np.inf)
            try:
                info = self.advance(target)
            except SimulationError as exc:
                if healthy is None:
                    raise
                path = save(healthy)
                if path.exists():
                    text = (f"{exc}; checkpoint of the last healthy output (t = "
                            f"{float(healthy[1]['time']):.6g} s) in {path}")
                else:  # later (healthy) scheduled checkpoints were kept instead
                    text = f"{exc}; latest checkpoint at step {latest_step(path.parent)}"
                failed = getattr(writer, "write_failed", None)
                if failed is not None:  # the state at the stop, for diagnosis
                    text += f"; the state at the stop in {failed(self)}"
                raise SimulationError(text) from None
            steps += 1
            if on_step is not None:
                on_step(self, info)
            output_due = self.time >= self.next_output - eps
            if output_due:
                if writer is not None:
                    writer(self, self.output_count)
                self.output_count += 1
                self.next_output = following(self.time, sc.output_interval, sc.start_time,
                                             sc.end_time)
                if self.log is not None:
                    self.log.new_interval()
            if self._checkpoint_due():
                self.next_checkpoint = following(self.time, sc.checkpoint_interval,
                                                 sc.start_time, sc.end_time)
                save()
            if output_due and healthy is not None:
                healthy = self.checkpoint_data()
            signum = self.comm.allreduce(self._stop_signal or 0, op=MPI.MAX)
            if signum:
                self._interrupted(signum, None if self._written_step == self.step_count
                                  else save)
        return steps

    def _interrupted(self, signum: int, save) -> None:
        """Stop on ``signum`` (every rank, after the same step): a checkpoint of now by
        ``save`` (None: written at this step already), then
        :class:`~mpsflow.simulation.RunInterrupted` saying how to continue."""
        import signal

        self._stop_signal = None
        if self.log is not None:
            self.log.flush()
        text = (f"{signal.Signals(signum).name} at step {self.step_count}, t = "
                f"{self.time:.6g} s")
        path = save() if save is not None else self._last_checkpoint
        if path is not None:
            text += (f"; checkpoint written, continue with: mpiexec -n "
                     f"{self.comm.Get_size()} mpsflow run --resume {path.parent}")
        raise RunInterrupted(text, signum)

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
                  "lost": self.lost[:n].astype(np.int8),
                  "rank": np.full(n, self.rank, dtype=np.int32)}
        if self.schedule.sps_fields:
            arrays["eddy_viscosity"] = self.state.eddy_viscosity[:n]
            arrays["sps_k"] = self.state.sps_k[:n]
        return arrays


def _with_halo(model, refresh):
    """``model`` with ``refresh`` as the halo hook of the parts that read, within one
    call, values they computed at neighbours (the SPS closure's velocity gradient and
    stress, the extrapolated surface pressure, the gradient-divergence correction's last
    pressure and gradient, the velocity filter's first Laplacian)."""
    changes = {}
    for name in ("closure", "surface_pressure", "laplacian_correction", "velocity_filter"):
        part = getattr(model, name)
        if hasattr(part, "halo"):
            changes[name] = replace(part, halo=refresh)
    return replace(model, **changes)


def _load_particles(state: State, arrays: dict[str, np.ndarray]) -> None:
    """Put a checkpoint's particles (``arrays``, every particle in id order) into
    ``state``, the case as built; a :class:`ParameterError` when they do not match."""
    parts = {k: v for k, v in arrays.items() if k not in (*CARRIED, "id", "lost")}
    restored = Particles.from_arrays(parts)
    particles = state.particles
    if restored.n != particles.n or not np.array_equal(restored.kind, particles.kind):
        raise ParameterError("cannot resume: the checkpoint's particles do not match the "
                             "case's geometry")
    for name, value in restored.arrays().items():
        getattr(particles, name)[...] = value
    for name in CARRIED:
        getattr(state, name)[...] = arrays[name]
