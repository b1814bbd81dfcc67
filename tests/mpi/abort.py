"""A rank that fails stops all ranks, under MPI::

    mpiexec -n 2 python tests/mpi/abort.py

``mpsflow run`` (``mpsflow.cli.main`` on every rank) with rank 1 failing in its third
step, while the other ranks wait for its messages.  The command must print one line
naming rank 1 and abort every rank: ``mpiexec`` ends at once with a non-zero status
(tests/mpi/run.sh checks it, under a time limit, never a hang).
"""

from __future__ import annotations

import sys
import tempfile

from mpi4py import MPI

from mpsflow.cli import main
from mpsflow.parallel.distributed import DistributedRun

step = DistributedRun.step


def failing_step(self, dt):
    if self.rank == 1 and self.step_count == 2:
        raise RuntimeError("a failure injected on rank 1")
    return step(self, dt)


DistributedRun.step = failing_step
out = MPI.COMM_WORLD.bcast(tempfile.mkdtemp(prefix="mpsflow-abort-")
                           if MPI.COMM_WORLD.Get_rank() == 0 else None)
code = main(["run", "dam-break", "--out", out, "--quiet", "--set", "particle_distance=0.01",
             "--end-time", "0.05"])
print(f"rank {MPI.COMM_WORLD.Get_rank()}: not aborted (exit status {code})", file=sys.stderr)
sys.exit(0)  # reached only when the abort did not happen: run.sh then fails
