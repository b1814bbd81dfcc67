"""Periodic channels and a moving wall on several ranks, under MPI::

    mpiexec -n 3 --oversubscribe python tests/mpi/channel_agreement.py [--set KEY=VALUE]

The Couette start-up (a sliding wall, periodic in x) and the Poiseuille channel
(periodic in x), 100 steps each, distributed (cut along y only) and serial (PETSc on
one rank): positions within 1e-6 d0, velocities within 1e-6 of the largest speed,
pressures within 1e-4 of the largest pressure, particles matched by id.  A failure on
any rank aborts all of them.
"""

from __future__ import annotations

import argparse

import numpy as np
from mpi4py import MPI

from mpsflow import config
from mpsflow.parallel.distributed import DistributedRun
from mpsflow.parallel.run import abort
from mpsflow.simulation import Simulation

STEPS = 100


def parameters(name: str, sets: tuple[str, ...]):
    case, params = config.load_case(name, {"threads": 1, "solver": {"method": "petsc",
                                                                    "tolerance": 1e-10},
                                           **config.overrides_tree(sets)})
    return params, config.build_setup(case, params)


def check(name: str, comm, sets: tuple[str, ...] = ()) -> None:
    run = DistributedRun(*parameters(name, sets), comm)
    for _ in range(STEPS):
        run.advance(run.schedule.end_time)
    got = run.gather()
    if comm.Get_rank() != 0:
        return
    sim = Simulation(*parameters(name, sets))
    for _ in range(STEPS):
        sim.advance(sim.schedule.end_time)
    p = sim.particles
    d0 = sim.params.particle_distance
    dx = float(np.abs(got["pos"] - p.pos).max()) / d0
    dv = float(np.abs(got["vel"] - p.vel).max() / np.abs(p.vel).max())
    dp = float(np.abs(got["pressure"] - p.pressure).max() / np.abs(p.pressure).max())
    print(f"{' '.join([name, *sets])} on {comm.Get_size()} ranks: {p.n} particles, {STEPS} steps, "
          f"{run.rebuilds} rebuilds; max |dx| = {dx:.3g} d0, |du| = {dv:.3g} u_max, "
          f"|dp| = {dp:.3g} p_max")
    assert np.array_equal(got["id"], np.arange(p.n))
    assert dx <= 1e-6 and dv <= 1e-6 and dp <= 1e-4, (dx, dv, dp)


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a parameter of both runs (repeatable; not solver.*)")
    sets = tuple(ap.parse_args().set)
    try:
        for name in ("couette", "poiseuille"):
            check(name, MPI.COMM_WORLD, sets)
    except Exception as exc:  # a failure on one rank stops them all
        abort(MPI.COMM_WORLD, exc)
