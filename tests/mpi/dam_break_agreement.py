"""The distributed run against the serial one, under MPI::

    mpiexec -n 2 python tests/mpi/dam_break_agreement.py
    mpiexec -n 4 --oversubscribe python tests/mpi/dam_break_agreement.py --case dam-break-3d

Runs the case on the ranks, then, on rank 0, the serial run with the same parameters
(PETSc on one rank), and asserts, with particles matched by id: positions within
1e-6 d0, pressures within 1e-4 rho g H (H: the column height); the count of every kind
and the ids were checked after every step by the run itself.  The run is repeated
and must give the same bits.  Prints the differences and the messages and bytes per
step.  Exit status 0 when all holds; a failure on any rank aborts all of them.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
from mpi4py import MPI

from mpsflow import config
from mpsflow.parallel.distributed import REBALANCE, DistributedRun
from mpsflow.parallel.run import abort
from mpsflow.simulation import Simulation

CASES = {  # name: (overrides, end time in s or None, steps or None)
    "dam-break": ({"particle_distance": 0.146 / 20}, 0.05, None),
    # the default d0 = L/10: 13,120 particles; 20 steps of the stable step (the case's
    # end, T = 1, comes after 12)
    "dam-break-3d": ({"end_time": 1.0}, None, 20),
}


def parameters(name: str, d0: float | None = None, sets: tuple[str, ...] = ()):
    overrides, _, _ = CASES[name]
    if d0 is not None:
        overrides = {**overrides, "particle_distance": d0}
    over = {**overrides, "threads": 1,
            "solver": {"method": "petsc", "tolerance": 1e-10},
            **config.overrides_tree(sets)}
    case, params = config.load_case(name, over)
    return params, config.build_setup(case, params)


def distributed(name: str, comm, d0: float | None = None, sets: tuple[str, ...] = (),
                rebalance: float | None = REBALANCE):
    params, setup = parameters(name, d0, sets)
    _, end, steps = CASES[name]
    run = DistributedRun(params, setup, comm, rebalance=rebalance)
    traffic = []

    def count(r, info):
        traffic.append(r.exchange.counters())

    t0 = time.perf_counter()
    if steps is None:
        run.run(end_time=end, on_step=count)
    else:
        for _ in range(steps):
            count(run, run.advance(params.end_time))
    return run, np.array(traffic), time.perf_counter() - t0


def serial(name: str, d0: float | None = None, sets: tuple[str, ...] = ()):
    params, setup = parameters(name, d0, sets)
    _, end, steps = CASES[name]
    sim = Simulation(params, setup)
    if steps is None:
        sim.run(end_time=end)
    else:
        for _ in range(steps):
            sim.advance(params.end_time)
    return sim


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--case", default="dam-break", choices=sorted(CASES))
    ap.add_argument("--particle-distance", type=float, metavar="D0",
                    help="the spacing d0 in m (default: the table above)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a parameter of both runs, as mpsflow run --set (repeatable; "
                    "not solver.*, which this script sets)")
    ap.add_argument("--rebalance", type=float, default=REBALANCE, metavar="X",
                    help="cut anew at a rebuild where a rank holds more than X times the "
                         f"mean (default {REBALANCE}; 1 cuts at every rebuild)")
    args = ap.parse_args()
    d0 = args.particle_distance
    sets = tuple(args.set)
    comm = MPI.COMM_WORLD
    first, traffic, seconds = distributed(args.case, comm, d0, sets, args.rebalance)
    a = first.gather()
    again = distributed(args.case, comm, d0, sets, args.rebalance)[0].gather()
    messages = comm.allreduce(traffic[:, 0].sum()) / max(len(traffic), 1)
    nbytes = comm.allreduce(traffic[:, 1].sum()) / max(len(traffic), 1)
    if comm.Get_rank() != 0:
        return 0
    t0 = time.perf_counter()
    sim = serial(args.case, d0, sets)
    serial_seconds = time.perf_counter() - t0
    p = sim.particles
    params = sim.params
    d0 = params.particle_distance
    rho_g_h = params.density * 9.81 * params.geometry.column_height
    assert np.array_equal(a["id"], np.arange(p.n)), "ids"
    dpos = float(np.abs(a["pos"] - p.pos).max()) / d0
    dp = float(np.abs(a["pressure"] - p.pressure).max()) / rho_g_h
    same = all(np.array_equal(a[k], again[k]) for k in a)
    print(f"{' '.join([args.case, *sets])} on {comm.Get_size()} ranks: {p.n} particles, "
          f"{sim.state.step} steps (distributed {first.step_count}, "
          f"{first.rebuilds} rebuilds, {first.repartitions} new cuts), {seconds:.1f} s "
          f"(serial {serial_seconds:.1f} s); "
          f"max |dx| = {dpos:.3g} d0, "
          f"max |dp| = {dp:.3g} rho g H; repeat identical: {same}; per step "
          f"{messages:.1f} messages, {nbytes / 1e3:.1f} kB (all ranks)")
    assert sim.state.step == first.step_count, "step counts differ"
    assert dpos <= 1e-6, f"positions differ by {dpos:.3g} d0"
    assert dp <= 1e-4, f"pressures differ by {dp:.3g} rho g H"
    assert same, "two runs on the same ranks differ"
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except Exception as exc:  # a failure on one rank stops them all
        abort(MPI.COMM_WORLD, exc)
