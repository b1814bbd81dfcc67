"""Bad input found by one rank alone stops every rank, under MPI::

    mpiexec -n 2 python tests/mpi/bad_input.py

``mpsflow run`` (``mpsflow.cli.main`` on every rank) where only rank 1 finds the case
unsupported (as where one node cannot import petsc4py): every rank must return exit
status 2, rank 0 printing the one line, none waiting for the others.  A failure on any
rank aborts all of them; tests/mpi/run.sh runs it under a time limit.
"""

from __future__ import annotations

import tempfile

from mpi4py import MPI

from mpsflow.cli import main
from mpsflow.errors import ParameterError
from mpsflow.parallel import distributed
from mpsflow.parallel.run import abort

comm = MPI.COMM_WORLD
check = distributed.check_distributable


def check_fails_on_rank_1(model):
    check(model)
    if comm.Get_rank() == 1:
        raise ParameterError("rank 1 cannot run this case")


distributed.check_distributable = check_fails_on_rank_1
out = comm.bcast(tempfile.mkdtemp(prefix="mpsflow-bad-") if comm.Get_rank() == 0 else None)
try:
    code = main(["run", "dam-break", "--out", out, "--quiet", "--set",
                 "particle_distance=0.01", "--end-time", "0.02"])
    assert code == 2, f"rank {comm.Get_rank()}: exit status {code}, not 2"
    if comm.Get_rank() == 0:
        print("tests/mpi: bad input on one rank was exit status 2 on every rank")
except Exception as exc:
    abort(comm, exc)
