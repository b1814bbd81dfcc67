"""Probes and the energy budget of ``mpsflow run`` on several ranks, under MPI::

    mpiexec -n 2 python tests/mpi/probes.py
    mpiexec -n 2 python tests/mpi/probes.py --case dam-break-lobovsky

Runs the 2D dam break (d0 = L/20, 0.05 s, PETSc, tolerance 1e-10) with probes given by
``--set``: a wall sensor on the bottom, a point in the fluid (pressure and velocity), a
line across the column and two gauges; or the Lobovsky dam break with its own probes
(wall sensors P1-P4, gauges H1-H4) at d0 = 1.61/70 m to 0.1 s.  Once straight to the
end, and once to an earlier output time then ``mpsflow run --resume --end-time`` the
end (the recorders' state from the distributed checkpoint).  Rank 0 then runs the
serial case and asserts that every probe CSV and ``energy.csv`` of both distributed
runs has the serial file's rows (the same times, points and particle counts, NaN where
the serial one has NaN) with values within 1e-9 of the largest magnitude of their
column, and that ``summary.json`` has the serial ``energy`` within the same bound.  A
failure on any rank aborts all of them.
"""

from __future__ import annotations

import argparse
import json
import shutil
import tempfile
from pathlib import Path

import numpy as np
from mpi4py import MPI

import mpsflow
from mpsflow.cli import main
from mpsflow.parallel.run import abort

D0 = 0.146 / 20
PROBES = ('probes=['
          '{name="bottom", type="point", position=[0.05, 0.0], '
          'quantities=["pressure", "velocity"]}, '
          '{name="inner", type="point", position=[0.07, 0.1], '
          'quantities=["pressure", "velocity"]}, '
          '{name="across", type="line", start=[0.01, 0.05], end=[0.3, 0.05], points=12, '
          'interval=0.002}, '
          '{name="front", type="gauge", x=0.1}, {name="far", type="gauge", x=0.2}]')
SOLVER = ["solver.method='petsc'", "solver.tolerance=1e-10"]
CASES = {  # name: (--set, the end time, the time of the resumed checkpoint) in s
    "dam-break": ([f"particle_distance={D0}", *SOLVER, PROBES], 0.05, 0.03),
    "dam-break-lobovsky": ([f"particle_distance={1.61 / 70}", *SOLVER], 0.1, 0.06),
}
TOLERANCE = 1e-9


def table(path: Path) -> tuple[list[str], np.ndarray]:
    lines = [line for line in path.read_text().splitlines() if not line.startswith("#")]
    return lines[0].split(","), np.array([[float(v) for v in line.split(",")]
                                          for line in lines[1:]])


def compare(a: Path, b: Path) -> float:
    """The largest difference of ``a`` from ``b`` over the largest magnitude of each
    column; asserts the same columns, rows, exact columns and NaNs."""
    cols_a, ta = table(a)
    cols_b, tb = table(b)
    assert cols_a == cols_b and ta.shape == tb.shape, (a, ta.shape, tb.shape)
    assert np.array_equal(np.isnan(ta), np.isnan(tb)), a
    worst = 0.0
    for c, name in enumerate(cols_a):
        x, y = ta[:, c], tb[:, c]
        if name in ("point", "particles"):
            assert np.array_equal(x, y), (a, name)
            continue
        ok = ~np.isnan(y)
        scale = float(np.abs(y[ok]).max()) if ok.any() else 0.0
        if scale == 0.0:
            assert np.array_equal(x[ok], y[ok]), (a, name)
            continue
        worst = max(worst, float(np.abs(x[ok] - y[ok]).max()) / scale)
    return worst


def check(name: str) -> None:
    comm = MPI.COMM_WORLD
    rank = comm.Get_rank()
    sets, end, middle = CASES[name]
    args = [a for item in sets for a in ("--set", item)] + ["--quiet"]
    root = Path(comm.bcast(tempfile.mkdtemp(prefix="mpsflow-mpi-") if rank == 0 else None))
    code = main(["run", name, "--out", str(root / "a"), *args, "--end-time", str(end)])
    assert code == 0, f"exit status {code}"
    code = main(["run", name, "--out", str(root / "b"), *args, "--end-time", str(middle)])
    assert code == 0, f"exit status {code}"
    code = main(["run", "--resume", str(root / "b"), "--end-time", str(end), "--quiet"])
    assert code == 0, f"resume: exit status {code}"
    comm.Barrier()
    if rank != 0:
        return
    from mpsflow import config

    mpsflow.load_case(name, root / "serial", end_time=end, **config.overrides_tree(sets)).run()
    names = sorted(p.name for p in (root / "serial" / "probes").iterdir())
    assert len(names) == (5 if name == "dam-break" else 8), names
    serial_summary = json.loads((root / "serial" / "summary.json").read_text())["energy"]
    for run in ("a", "b"):
        worst = {}
        for csv in names:
            worst[csv[:-4]] = compare(root / run / "probes" / csv,
                                      root / "serial" / "probes" / csv)
        worst["energy"] = compare(root / run / "energy.csv", root / "serial" / "energy.csv")
        energy = json.loads((root / run / "summary.json").read_text())["energy"]
        scale = max(abs(v) for v in serial_summary.values())
        worst["summary"] = max(abs(energy[k] - v) / scale for k, v in serial_summary.items())
        what = "straight" if run == "a" else f"resumed at {middle} s"
        print(f"{name}: probes on {comm.Get_size()} ranks ({what}) against the serial run, largest "
              "difference over the column's largest value: "
              + ", ".join(f"{k} {v:.2g}" for k, v in worst.items()), flush=True)
        assert max(worst.values()) <= TOLERANCE, worst
    shutil.rmtree(root)


if __name__ == "__main__":
    parser = argparse.ArgumentParser()
    parser.add_argument("--case", default="dam-break", choices=sorted(CASES))
    case = parser.parse_args().case
    try:
        check(case)
    except Exception as exc:  # a failure on one rank stops them all
        abort(MPI.COMM_WORLD, exc)
