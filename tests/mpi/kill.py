"""A rank killed in the middle of a run, under MPI::

    mpiexec -n 4 python tests/mpi/kill.py DIR

``mpsflow run`` (``mpsflow.cli.main`` on every rank) of the 2D dam break into ``DIR``
with a checkpoint every 8 steps; rank 1 kills itself (SIGKILL, no clean-up, as the
kernel's out-of-memory killer or a lost node would) in step 13.  ``mpiexec`` must end
at once with a non-zero status, saying which rank died (tests/mpi/run.sh checks it
under a time limit), and the checkpoint of step 8 must be complete:
``tests/mpi/resume.py DIR`` resumes it on another number of ranks.
"""

from __future__ import annotations

import os
import signal
import sys

from mpi4py import MPI

from mpsflow.cli import main
from mpsflow.parallel.distributed import DistributedRun

D0 = 0.146 / 20
SETS = ["--set", f"particle_distance={D0}", "--set", "solver.tolerance=1e-10",
        "--set", "output.checkpoint_steps=8", "--end-time", "0.05", "--quiet"]
step = DistributedRun.step


def dying_step(self, dt):
    if self.rank == 1 and self.step_count == 13:
        print("kill.py: rank 1 kills itself in step 13", file=sys.stderr, flush=True)
        os.kill(os.getpid(), signal.SIGKILL)
    return step(self, dt)


if __name__ == "__main__":
    DistributedRun.step = dying_step
    code = main(["run", "dam-break", "--out", sys.argv[1], *SETS])
    print(f"rank {MPI.COMM_WORLD.Get_rank()}: not stopped (exit status {code})",
          file=sys.stderr)
    sys.exit(0)  # reached only when the others went on: run.sh then fails
