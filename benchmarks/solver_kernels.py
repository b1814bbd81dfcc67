"""The pressure solve's kernels on one captured system, thread counts taking turns.

Runs a benchmark case of :mod:`mpsflow.perf.bench` for a few steps, keeps the pressure
system of the last one (matrix, right-hand side, warm start), and times on it, in one
process, the kernels of the solve: the matrix product, the forward sweep and the
residual after it, the backward sweep (finest level), one V-cycle, the refresh of the
coarse matrices (Galerkin products) and the whole solve (refresh and preconditioned
CG from the warm start).  The thread counts take turns round after round, so the
machine's drift falls on all of them alike::

    python benchmarks/solver_kernels.py --case dam-break-20k
    python benchmarks/solver_kernels.py --case dam-break-320k --threads 1 --rounds 8
    python benchmarks/solver_kernels.py --case dam-break-20k --from-time 0.25 --json k.json

One JSON record per kernel and thread count (median and best milliseconds over the
rounds), then a table.  Each record carries the solve's iteration count and a checksum
of its solution, so two trees can be compared bit for bit as well as for speed.
Set ``NUMBA_NUM_THREADS`` to at least the largest thread count.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import time


def capture(case_name: str, steps: int, from_time: float):
    """``(A, b, x0, particles)``: the pressure system of the last of ``steps`` steps of
    the benchmark case ``case_name`` (after advancing, untimed, to ``from_time``)."""
    from mpsflow.perf import bench

    try:
        systems, sim, _ = bench.capture_systems(case_name, from_time, steps - 1, 1)
    except ValueError as exc:
        sys.exit(str(exc))
    return (*systems[0], sim.particles.n)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--case", default="dam-break-20k", help="a case of mpsflow bench")
    parser.add_argument("--steps", type=int, default=3, help="steps before the capture")
    parser.add_argument("--from-time", type=float, default=0.0,
                        help="advance to this physical time first (a developed flow)")
    parser.add_argument("--threads", default="1,2", help="thread counts, comma-separated")
    parser.add_argument("--rounds", type=int, default=20, help="rounds of every kernel")
    parser.add_argument("--tolerance", type=float, default=1e-6, help="the solve's")
    parser.add_argument("--json", help="also write the records to this file")
    args = parser.parse_args(argv)

    import numba
    import numpy as np

    from mpsflow.solvers import krylov
    from mpsflow.solvers import multigrid as mg

    threads = [int(t) for t in args.threads.split(",")]
    if max(threads) > numba.config.NUMBA_NUM_THREADS:
        sys.exit(f"--threads {args.threads}: set NUMBA_NUM_THREADS to at least "
                 f"{max(threads)}")
    A, b, x0, particles = capture(args.case, args.steps, args.from_time)
    n = A.shape[0]
    h = mg.Hierarchy(A)
    h.refresh(A)
    ap, ai, ad = h.mats[0][:3]
    dinv, marks = h.dinvs[0], h.marks[0]
    x, y, r, delta = (np.zeros(n) for _ in range(4))
    work = np.zeros((4, n))
    result = {}

    def solve():
        h.refresh(A)
        p, i, v = h.mats[0][:3]
        out = x0.copy()
        it, _, _ = krylov.pcg(p, i, v, b, out, args.tolerance, 500, krylov.VCYCLE, h.dinvs[0],
                              h.mats, h.dinvs, h.cinv, h.scratch, h.marks, *work)
        result["iterations"] = int(it)
        result["checksum"] = hashlib.sha256(out.tobytes()).hexdigest()[:12]

    kernels = {
        "product": lambda: krylov.spmv(ap, ai, ad, b, y),
        "forward sweep": lambda: mg.gs_forward_from_zero(ap, ai, ad, dinv, b, x, mg.BLOCK,
                                                         marks),
        "residual": lambda: mg.residual_after_forward(ap, ai, ad, x, b, r, marks),
        "backward sweep": lambda: mg.gs_backward(ap, ai, ad, dinv, b, x, delta, mg.BLOCK,
                                                 marks),
        "v-cycle": lambda: h.apply(b, x),
        "refresh": lambda: h.refresh(A),
        "solve": solve,
    }
    times = {(k, t): [] for k in kernels for t in threads}
    for t in threads:  # compile and warm up
        numba.set_num_threads(t)
        for run in kernels.values():
            run()
    for _ in range(args.rounds):
        for t in threads:
            numba.set_num_threads(t)
            for name, run in kernels.items():
                start = time.perf_counter()
                run()
                times[(name, t)].append(time.perf_counter() - start)
    records = []
    for (name, t), seconds in times.items():
        records.append({
            "case": args.case, "particles": particles, "rows": n, "nonzeros": int(A.nnz),
            "from_time": args.from_time, "kernel": name, "threads": t,
            "median_ms": 1e3 * float(np.median(seconds)), "best_ms": 1e3 * min(seconds),
            "rounds": args.rounds, "solve_iterations": result["iterations"],
            "solution_checksum": result["checksum"]})
    for rec in records:
        print(json.dumps(rec, sort_keys=True))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(records, f, indent=1)
    print(f"\n{args.case}: {n} rows, {A.nnz} non-zeros, solve {result['iterations']} "
          f"iterations, solution {result['checksum']}")
    print(f"{'kernel':16s}" + "".join(f"{f'{t} thr ms':>12s}" for t in threads))
    for name in kernels:
        print(f"{name:16s}" + "".join(
            f"{1e3 * float(np.median(times[(name, t)])):12.3f}" for t in threads))
    return 0


if __name__ == "__main__":
    sys.exit(main())
