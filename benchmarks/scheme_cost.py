"""The cost of one scheme against another, interleaved in one process.

Two runs of ``mpsflow bench`` one after the other see a machine shared with other work
change between them (on the 2-core machine of docs/performance.md the same tree gave
ratios of 1.34 and 1.43 an hour apart).  Here both schemes' runs of one benchmark case
are advanced, untimed, to a developed flow and then take turns, ``--steps`` steps each
for ``--rounds`` rounds, so a slower minute slows both.  Prints one JSON record: each
scheme's median and mean seconds a step (the mean includes the multigrid set-ups, which
the median leaves out), microseconds per particle-step and the ratios to the first::

    python benchmarks/scheme_cost.py --scheme gotoh-1999 --scheme consistent \\
        --case dam-break-20k --from-time 0.2 --rounds 20 --steps 5
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numba

from mpsflow.perf import allocator
from mpsflow.perf.bench import CASES, _simulation, _spec, develop


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scheme", action="append", required=True,
                        help="a named scheme (repeatable; the first is the reference)")
    parser.add_argument("--case", default="dam-break-20k",
                        choices=[c.name for c in CASES], help="benchmark case")
    parser.add_argument("--from-time", type=float, default=0.2,
                        help="physical time (s) advanced to, untimed, before timing")
    parser.add_argument("--rounds", type=int, default=20)
    parser.add_argument("--steps", type=int, default=5, help="steps a scheme a round")
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    numba.set_num_threads(min(args.threads, numba.config.NUMBA_NUM_THREADS))
    case = next(c for c in CASES if c.name == args.case)
    runs = {}
    for name in args.scheme:
        spec = _spec(case, args.threads, False, {"scheme": name})
        sim, params, _ = _simulation(spec)
        develop(sim, params.end_time, args.from_time, case.case)
        runs[name] = (sim, params.end_time, [])
    n_max = max(sim.particles.n for sim, _, _ in runs.values())
    with allocator.scoped(n_max):
        for _ in range(args.rounds):
            for sim, far, times in runs.values():
                for _ in range(args.steps):
                    t0 = time.perf_counter()
                    sim.advance(far)
                    times.append(time.perf_counter() - t0)
    record = {"case": args.case, "from_time": args.from_time, "rounds": args.rounds,
              "steps": args.steps, "threads": args.threads, "schemes": {}}
    first = None
    for name, (sim, _, times) in runs.items():
        n = sim.particles.n
        row = {"particles": n, "median_s": statistics.median(times),
               "mean_s": statistics.mean(times),
               "us_per_particle_step": statistics.median(times) / n * 1e6,
               "us_per_particle_step_mean": statistics.mean(times) / n * 1e6}
        if first is None:
            first = row
        row["ratio"] = row["us_per_particle_step"] / first["us_per_particle_step"]
        row["ratio_mean"] = (row["us_per_particle_step_mean"]
                             / first["us_per_particle_step_mean"])
        record["schemes"][name] = row
    print(json.dumps(record, indent=1))


if __name__ == "__main__":
    main()
