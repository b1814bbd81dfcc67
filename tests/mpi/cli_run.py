"""``mpsflow run`` on several ranks, under MPI::

    mpiexec -n 2 python tests/mpi/cli_run.py

Runs the command (``mpsflow.cli.main`` on every rank) twice into two folders and
asserts: exit status 0; the ``.vtu`` pieces, ``.pvtu`` files and ``particles.pvd`` of
the two runs are the same bytes; every output read back with ``mpsflow.read_output``
(particles in id order) agrees with the serial run's output of the same case within
1e-6 d0 in positions and 1e-4 rho g H in pressure; and a bad parameter is exit status 2 on
every rank (one line, from rank 0).  A failure on any rank aborts all of them.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
from mpi4py import MPI

import mpsflow
from mpsflow.cli import main
from mpsflow.parallel.run import abort

D0 = 0.146 / 16
SETS = ["--set", f"particle_distance={D0}", "--set", "solver.method=petsc",
        "--set", "solver.tolerance=1e-10", "--end-time", "0.03", "--quiet"]


def check() -> None:
    comm = MPI.COMM_WORLD
    rank = comm.Get_rank()
    root = Path(comm.bcast(tempfile.mkdtemp(prefix="mpsflow-mpi-") if rank == 0 else None))
    for name in ("a", "b"):
        code = main(["run", "dam-break", "--out", str(root / name), *SETS])
        assert code == 0, f"exit status {code}"
    code = main(["run", "dam-break", "--out", str(root / "c"), *SETS,
                 "--set", "solver.tolerance=2"])
    assert code == 2, f"a bad parameter: exit status {code}, not 2"
    comm.Barrier()
    if rank != 0:
        return
    files = sorted(p.name for p in (root / "a").iterdir() if p.suffix in (".vtu", ".pvtu",
                                                                          ".pvd"))
    assert len(files) == 4 * (comm.Get_size() + 1) + 1, files
    for f in files:
        assert (root / "a" / f).read_bytes() == (root / "b" / f).read_bytes(), f
    # the command would see mpiexec's ranks here: the serial run through the API
    mpsflow.load_case("dam-break", root / "serial", particle_distance=D0, end_time=0.03,
                      solver={"method": "petsc", "tolerance": 1e-10}).run()
    dist, serial = mpsflow.read_output(root / "a"), mpsflow.read_output(root / "serial")
    assert len(dist) == len(serial) == 4
    rho_g_h = 1000.0 * 9.81 * 2 * 0.146
    worst = [0.0, 0.0]
    for i in range(len(serial)):
        a, b = dist.frame(i), serial.frame(i)
        assert np.array_equal(a["id"], b["id"])
        worst[0] = max(worst[0], float(np.abs(a["points"] - b["points"]).max()) / D0)
        worst[1] = max(worst[1], float(np.abs(a["pressure"] - b["pressure"]).max()) / rho_g_h)
    print(f"mpsflow run on {comm.Get_size()} ranks: files of two runs identical; against "
          f"the serial output max |dx| = {worst[0]:.3g} d0, max |dp| = {worst[1]:.3g} rho g H")
    assert worst[0] <= 1e-6 and worst[1] <= 1e-4, worst


if __name__ == "__main__":
    try:
        check()
    except Exception as exc:  # a failure on one rank stops them all
        abort(MPI.COMM_WORLD, exc)
