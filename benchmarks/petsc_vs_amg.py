"""PETSc's CG + algebraic multigrid against the compiled multigrid CG, on the same systems.

Runs a benchmark case of :mod:`mpsflow.perf.bench` (after an untimed advance to
``--from-time``) and keeps the pressure systems of ``--systems`` consecutive steps
(matrix, right-hand side, warm start).  Every solver then solves that sequence in
order, as in a run (one strategy object, so a preconditioner is built and reused as it
would be), and the solvers take turns round after round so that the machine's drift
falls on all of them alike::

    python benchmarks/petsc_vs_amg.py --case dam-break-20k
    python benchmarks/petsc_vs_amg.py --case dam-break-320k --systems 10 --rounds 3

Solvers (``--solvers``, comma-separated): ``amg-cg`` and ``amg-cg@2`` (two numba
threads), ``petsc-gamg``, ``petsc-hypre``, with ``/N`` for a preconditioner reused for
N solves (defaults: 20 for ``amg-cg``, 1 for PETSc, as in a run), e.g. ``petsc-gamg/20``.  One
JSON record per solver (median milliseconds per solve over the rounds, the mean
iterations, set-ups, the largest true relative residual), then a table.
Needs petsc4py (scripts/install-petsc.sh) for the PETSc solvers.
"""

from __future__ import annotations

import argparse
import json
import sys
import time


def capture(case_name: str, steps: int, systems: int, from_time: float):
    """``(systems, particles, solver parameters, time)``: the pressure systems
    ``(A, b, x0)`` of the ``systems`` steps after ``steps`` steps of the benchmark case
    (itself after an untimed advance to ``from_time``), solved by the case's own solver;
    ``time`` is when the first of them starts."""
    from mpsflow.perf import bench

    try:
        caught, sim, start = bench.capture_systems(case_name, from_time, steps, systems)
    except ValueError as exc:
        sys.exit(str(exc))
    return caught, sim.particles.n, sim.params.solver, start


def make(name: str, tolerance: float, max_iterations: int):
    """``(solver, numba threads)`` of a ``--solvers`` entry."""
    from mpsflow.solvers.linear import make_linear_solver

    base, _, reuse = name.partition("/")
    base, _, threads = base.partition("@")
    reuse = int(reuse) if reuse else (20 if base == "amg-cg" else 1)
    threads = int(threads) if threads else 1
    if base == "amg-cg":
        return make_linear_solver("amg-cg", tolerance, max_iterations, reuse), threads
    if base.startswith("petsc-"):
        from mpsflow.solvers.petsc import PetscCG

        return PetscCG(tolerance, max_iterations, reuse, base.split("-", 1)[1]), 1
    sys.exit(f"unknown solver '{name}'")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--case", default="dam-break-20k", help="a case of mpsflow bench")
    parser.add_argument("--steps", type=int, default=3, help="steps before the capture")
    parser.add_argument("--systems", type=int, default=20, help="consecutive systems kept")
    parser.add_argument("--from-time", type=float, default=0.0,
                        help="advance to this physical time first (a developed flow)")
    parser.add_argument("--solvers", default="amg-cg,amg-cg@2,petsc-gamg,petsc-hypre",
                        help="comma-separated, see above")
    parser.add_argument("--rounds", type=int, default=3, help="rounds of every solver")
    parser.add_argument("--json", help="also write the records to this file")
    args = parser.parse_args(argv)

    import numba
    import numpy as np

    names = args.solvers.split(",")
    systems, particles, sp_, t = capture(args.case, args.steps, args.systems, args.from_time)
    tol, cap = sp_.tolerance, sp_.max_iterations
    for name in names:  # compile, warm up, fail early on a bad name
        solver, threads = make(name, tol, cap)
        numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
        solver.solve(*systems[0])
    ms = {n: [] for n in names}
    stats = {}
    for _ in range(args.rounds):
        for name in names:
            solver, threads = make(name, tol, cap)
            numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
            its, setups, worst, seconds = [], 0, 0.0, []
            for A, b, x0 in systems:
                start = time.perf_counter()
                _, info = solver.solve(A, b, x0)
                seconds.append(time.perf_counter() - start)
                its.append(info.iterations)
                setups += bool(info.setup)
                worst = max(worst, info.residual)
                if not info.converged:
                    print(f"{name}: a solve did not converge", file=sys.stderr)
            ms[name].append(1e3 * float(np.mean(seconds)))
            stats[name] = (float(np.mean(its)), setups, worst,
                           1e3 * seconds[0], 1e3 * float(np.median(seconds)))
    A = systems[0][0]
    records = []
    for name in names:
        mean_it, setups, worst, first_ms, median_ms = stats[name]
        records.append({
            "case": args.case, "particles": particles, "rows": A.shape[0],
            "nonzeros": int(A.nnz), "time": t, "systems": len(systems), "solver": name,
            "tolerance": tol, "ms_per_solve": float(np.median(ms[name])),
            "ms_per_solve_rounds": ms[name], "first_solve_ms": first_ms,
            "median_solve_ms": median_ms, "mean_iterations": mean_it, "setups": setups,
            "worst_residual": worst, "rounds": args.rounds})
    for rec in records:
        print(json.dumps(rec, sort_keys=True))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(records, f, indent=1)
    print(f"\n{args.case}: {A.shape[0]} rows, {A.nnz} non-zeros, {len(systems)} systems "
          f"from t = {t:.4f} s, tolerance {tol:g}")
    print(f"{'solver':16s}{'ms/solve':>10s}{'median':>9s}{'first':>9s}{'iters':>8s}"
          f"{'set-ups':>9s}{'worst res':>11s}")
    for rec in records:
        print(f"{rec['solver']:16s}{rec['ms_per_solve']:10.1f}{rec['median_solve_ms']:9.1f}"
              f"{rec['first_solve_ms']:9.1f}{rec['mean_iterations']:8.1f}{rec['setups']:9d}"
              f"{rec['worst_residual']:11.1e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
