"""Resuming a distributed checkpoint on another number of ranks, under MPI::

    mpiexec -n 4 python tests/mpi/kill.py DIR      # leaves the checkpoint of step 8
    mpiexec -n 2 python tests/mpi/resume.py DIR

Resumes the run in ``DIR`` (written on 4 ranks, one of them killed in step 13) with
``mpsflow run --resume DIR`` on these ranks, and, on rank 0, a copy of it on one rank
(``COMM_SELF``, as ``mpsflow run --resume`` does without ``mpiexec``); both must finish
(exit status 0), and every output of both, read with ``mpsflow.read_output`` and
matched by particle id, must agree with the uninterrupted serial run (PETSc) within
1e-6 d0 in positions and 1e-4 rho g H in pressure.  Prints the differences.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import numpy as np
from mpi4py import MPI

import mpsflow
from mpsflow.cli import main
from mpsflow.parallel.checkpoint import latest_step, load
from mpsflow.parallel.run import abort, resume_distributed

D0 = 0.146 / 20
RHO_G_H = 1000.0 * 9.81 * 2 * 0.146


def differences(folder: Path, serial) -> tuple[float, float]:
    ours = mpsflow.read_output(folder)
    assert len(ours) == len(serial), (len(ours), len(serial))
    worst = [0.0, 0.0]
    for i in range(len(serial)):
        a, b = ours.frame(i), serial.frame(i)
        assert np.array_equal(a["id"], b["id"])
        assert abs(ours.times[i] - serial.times[i]) < 1e-12, (ours.times[i], serial.times[i])
        worst[0] = max(worst[0], float(np.abs(a["points"] - b["points"]).max()) / D0)
        worst[1] = max(worst[1], float(np.abs(a["pressure"] - b["pressure"]).max()) / RHO_G_H)
    return worst[0], worst[1]


def check(folder: Path) -> None:
    comm = MPI.COMM_WORLD
    rank = comm.Get_rank()
    step = latest_step(folder)
    assert step == 8, f"the latest complete checkpoint is of step {step}, not 8"
    assert load(folder)[4] == 4, "the checkpoint was not written on 4 ranks"
    copy = folder.with_name(folder.name + "-one-rank")
    if rank == 0:
        shutil.rmtree(copy, ignore_errors=True)
        shutil.copytree(folder, copy)
    comm.Barrier()
    code = main(["run", "--resume", str(folder), "--quiet"])
    assert code == 0, f"resume on {comm.Get_size()} ranks: exit status {code}"
    if rank != 0:
        return
    code = resume_distributed(copy, None, True, comm=MPI.COMM_SELF)
    assert code == 0, f"resume on one rank: exit status {code}"
    serial_dir = folder.with_name(folder.name + "-serial")
    shutil.rmtree(serial_dir, ignore_errors=True)
    mpsflow.load_case("dam-break", serial_dir, particle_distance=D0, end_time=0.05,
                      solver={"method": "petsc", "tolerance": 1e-10}).run()
    serial = mpsflow.read_output(serial_dir)
    for where, n in ((folder, comm.Get_size()), (copy, 1)):
        dx, dp = differences(where, serial)
        print(f"resume of a 4-rank checkpoint (step 8) on {n} rank(s), against the "
              f"uninterrupted serial run, {len(serial)} outputs: max |dx| = {dx:.2g} d0, "
              f"max |dp| = {dp:.2g} rho g H")
        assert dx < 1e-6 and dp < 1e-4, (where, dx, dp)


if __name__ == "__main__":
    try:
        check(Path(sys.argv[1]))
    except Exception as exc:
        abort(MPI.COMM_WORLD, exc)
