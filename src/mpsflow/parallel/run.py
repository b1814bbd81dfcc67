"""``mpiexec -n N mpsflow run CASE --out DIR``: a distributed run with its output.

Every rank writes its own particles of an output as one ``.vtu`` piece
(``particles_NNNNNN_R.vtu``, ``R`` the rank); rank 0 writes the ``.pvtu`` that joins
them (:func:`mpsflow.io.vtk.write_pvtu`), the one ``particles.pvd`` of the run, and
``parameters.json`` and ``summary.json``.  :func:`mpsflow.read_output` reads the
folder as that of a serial run (particles in ``id`` order).

Errors: bad input found before the run starts (a case that cannot be split into the
ranks, what the distributed step does not support, petsc4py or mpi4py missing) is the
same on every rank, so rank 0 prints its one line and every rank returns 2; so is a
stop by a health check (non-finite values, a pressure solve that did not converge), exit
status 3 as in a serial run, without the serial run's checkpoint.  A failure
during the run on any rank prints one line naming the rank and aborts all ranks
(``MPI_Abort``), so none waits forever on a message that will not come.
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from .._version import __version__
from ..errors import ParameterError
from ..health import SimulationError
from ..io.atomic import atomic_write_text
from ..io.vtk import PvdSeries, write_pvtu, write_vtu
from .partition import PartitionError

PROG = "mpsflow"
# set by the MPI launchers (Open MPI's, then MPICH's and others' PMI): mpsflow reads them
# to know it runs under mpiexec without importing mpi4py
_SIZE_VARIABLES = ("OMPI_COMM_WORLD_SIZE", "PMI_SIZE")
_RANK_VARIABLES = ("OMPI_COMM_WORLD_RANK", "PMI_RANK")


def _from_environment(names: tuple[str, ...], default: int) -> int:
    for name in names:
        value = os.environ.get(name, "")
        if value.isdigit():
            return int(value)
    return default


def launched_ranks() -> int:
    """How many ranks the MPI launcher started (1 outside ``mpiexec``)."""
    return _from_environment(_SIZE_VARIABLES, 1)


def launched_rank() -> int:
    """This process's rank as the launcher numbers it (0 outside ``mpiexec``)."""
    return _from_environment(_RANK_VARIABLES, 0)


class PieceWriter:
    """The output of one rank: its pieces, and on rank 0 the indices and the files of
    the whole run."""

    def __init__(self, folder: Path, provenance: dict, comm, name: str = "particles"):
        self.folder = Path(folder)
        self.comm = comm
        self.rank = comm.Get_rank()
        self.name = name
        self.series = PvdSeries(self.folder, name) if self.rank == 0 else None
        if self.rank == 0:
            atomic_write_text(self.folder / "parameters.json",
                              json.dumps(provenance, indent=2, sort_keys=True))

    def __call__(self, run, index: int) -> None:
        """Output ``index`` of ``run`` (a :class:`~.distributed.DistributedRun`)."""
        field = {"time": float(run.time), "step": int(run.step_count),
                 "case": run.schedule.case, "mpsflow_version": __version__,
                 "ranks": int(self.comm.Get_size())}
        arrays = run.point_arrays()
        pos = run.state.particles.pos[:run.n_owned]
        piece = f"{self.name}_{index:06d}_{self.rank}.vtu"
        write_vtu(self.folder / piece, pos, arrays, field)
        pieces = self.comm.gather(piece, root=0)  # the index after every piece is there
        if self.rank == 0:
            pvtu = f"{self.name}_{index:06d}.pvtu"
            write_pvtu(self.folder / pvtu, pieces, arrays)
            self.series.add(field["time"], pvtu)


def _bad_input(exc: Exception) -> int:
    """Exit status 2, the one line printed by rank 0 (every rank found the same)."""
    if launched_rank() == 0:
        print(f"{PROG}: error: " + " ".join(str(exc).split()), file=sys.stderr)
    return 2


def abort(comm, exc: BaseException) -> None:
    """Print one line naming this rank and the error, and stop every rank."""
    first = str(exc).splitlines()[0] if str(exc) else ""
    print(f"{PROG}: rank {comm.Get_rank()}: {type(exc).__name__}: {first}"
          " (stopping all ranks)", file=sys.stderr, flush=True)
    comm.Abort(1)


def run_distributed(params, setup, out: Path, prepare, quiet: bool) -> int:
    """Run ``setup`` on the ranks of ``COMM_WORLD`` with output in ``out`` (``prepare(out)``
    empties it, on rank 0), rank 0 showing the progress unless ``quiet``; return the
    exit status (0, 2 for bad input, 3 for a health stop)."""
    from .distributed import DistributedRun, world

    try:
        comm = world()
    except ParameterError as exc:
        return _bad_input(exc)
    rank = comm.Get_rank()
    try:
        try:
            run = DistributedRun(params, setup, comm)
        except (ParameterError, PartitionError) as exc:
            return _bad_input(exc)
        if rank == 0:
            prepare(out)
        comm.Barrier()
        provenance = {"mpsflow_version": __version__,
                      "parameters": params.model_dump(mode="json")}
        writer = PieceWriter(out, provenance, comm) if params.output.vtu else None
        n = int(run.fingerprint.values[:3].sum())
        if rank == 0 and not quiet:
            print(f"{PROG}: {params.case}: {n} particles on {comm.Get_size()} ranks, t = "
                  f"{run.time:g} to {params.end_time:g} s, output in {out}",
                  file=sys.stderr, flush=True)
        iterations: list[int] = []
        traffic = np.zeros(2, dtype=np.int64)
        progress = None
        if rank == 0 and not quiet:
            from ..progress import Progress

            progress = Progress(params.end_time, run.time)

        def after(r, info) -> None:
            iterations.append(info.solve.iterations)
            traffic[:] += r.exchange.counters()
            if progress is not None:
                progress(r, info)

        t0 = time.perf_counter()
        try:
            steps = run.run(writer=writer, on_step=after)
        finally:
            if progress is not None:
                progress.close()
        wall = time.perf_counter() - t0
        total = comm.allreduce(traffic)  # NumPy arrays: summed element by element
    except SimulationError as exc:  # found by every rank at once (check_health)
        if rank == 0:
            print(f"{PROG}: run stopped by a health check at {exc}", file=sys.stderr)
        return 3
    except Exception as exc:  # one rank failing stops them all
        abort(comm, exc)
    if rank == 0:
        summary = {"mpsflow_version": __version__, "case": params.case, "ranks":
                   comm.Get_size(), "steps": steps, "time": run.time, "wall_seconds": wall,
                   "particles": n, "neighbor_rebuilds": run.rebuilds,
                   "repartitions": run.repartitions,
                   "solver_iterations_mean": float(np.mean(iterations)) if steps else 0.0,
                   "solver_iterations_max": int(max(iterations, default=0)),
                   "messages_per_step": float(total[0] / max(steps, 1)),
                   "bytes_per_step": float(total[1] / max(steps, 1)),
                   "parameters": params.model_dump(mode="json")}
        atomic_write_text(out / "summary.json", json.dumps(summary, indent=2, sort_keys=True))
        if not quiet:
            print(f"{PROG}: {params.case} finished: {steps} steps to t = {run.time:g} s in "
                  f"{wall:.1f} s on {comm.Get_size()} ranks; output in {out}")
    return 0

