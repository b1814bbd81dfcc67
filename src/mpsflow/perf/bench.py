"""Benchmarks of whole time steps: cost per particle-step, stage times, memory.

``run_benchmarks(quick, json_path, cases)`` runs every case of :data:`CASES` (or the
named ones) at one and at two numba threads, each in a fresh Python process, so that
compile time, memory peaks and thread pools of one run do not leak into the next.  A
record holds:

- ``us_per_particle_step``: the median wall time of a timed step divided by the
  particle count (``us_per_particle_step_mean`` is the mean, which includes the steps
  that rebuild the neighbour list or the multigrid hierarchy); ``cpu_...`` the same
  from the process CPU time, which other load on the machine disturbs less (at one
  thread it is the cost of the step);
- ``compile_seconds``: the first step's time less a median step (just-in-time
  compilation or loading it from numba's cache, and the first hierarchy);
- ``stage_seconds``: the median per step of each stage of :func:`mpsflow.step.step`,
  timed by the step's stage timer (``stage_seconds_mean``: the
  means, which add up to the mean step; ``stage_cpu_seconds``: CPU-time medians);
  ``output`` is the time of one VTU write, which is not part of a step;
- ``peak_rss_bytes`` (the process's peak resident memory, compilation included),
  ``baseline_rss_bytes`` (the resident memory after the imports, before the case is
  built),
  ``bytes_per_particle`` and ``steps_peak_rss_bytes`` (the peak over the timed steps
  alone, Linux only); ``allocator``: the allocator setting of the run (``"keep"`` or
  ``"return"``, see :mod:`mpsflow.perf.allocator`).

A record of :func:`machine_probe` (``"probe": true``) before the first case and after
the last says what the machine gave at those moments: read bandwidth from memory and
from the cache, and the speed-up of an arithmetic loop, per thread count.

The command line (``python -m mpsflow.perf.bench`` or ``mpsflow bench``) prints one JSON
record per line and then a short table.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class BenchCase:
    """One benchmark: a built-in case at a particle count reached by choosing ``d0``."""

    name: str
    case: str
    particles: int  # target; the spacing is chosen to come close
    steps: int  # timed steps (after the warm-up step)
    quick: bool = False  # part of ``--quick``
    quick_steps: int = 8
    overrides: tuple[tuple[str, object], ...] = ()


CASES: tuple[BenchCase, ...] = (
    BenchCase("dam-break-5k", "dam-break", 5_000, 60, quick=True),
    BenchCase("dam-break-20k", "dam-break", 20_000, 60, quick=True),
    BenchCase("dam-break-80k", "dam-break", 80_000, 40),
    BenchCase("dam-break-320k", "dam-break", 320_000, 25),
    BenchCase("dam-break-3d-50k", "dam-break-3d", 50_000, 30, quick=True, quick_steps=4),
    BenchCase("dam-break-3d-200k", "dam-break-3d", 200_000, 20),
    BenchCase("jet", "jet", 0, 20),
)

STAGES = ("neighbors", "explicit_forces", "predict_collide", "number_density", "assembly",
          "solve", "correction", "other")


def _status_bytes(key: str) -> int | None:
    """A memory figure of this process from ``/proc/self/status`` (Linux), in bytes."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith(key + ":"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    return None


def _peak_rss_bytes() -> int:
    """The peak resident memory of this process.

    On Linux the kernel's high-water mark of this process's own memory (``VmHWM``):
    ``getrusage`` would also report the parent's peak, which a process started with
    ``vfork``/``exec`` inherits (the driver's, which built the largest case to find its
    spacing)."""
    peak = _status_bytes("VmHWM")
    if peak is not None:
        return peak
    import resource

    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return int(peak) * (1 if sys.platform == "darwin" else 1024)


def _reset_peak() -> bool:
    """Restart the kernel's count of the peak resident memory (Linux only)."""
    try:
        Path("/proc/self/clear_refs").write_text("5")
        return True
    except OSError:
        return False


def _peak_since_reset() -> int | None:
    return _status_bytes("VmHWM")


def particle_count(case: str, d0: float, overrides: dict) -> int:
    from .. import config

    definition, params = config.load_case(case, {**overrides, "particle_distance": d0})
    return config.build_setup(definition, params).particles.n


def spacing_for(case: str, target: int, overrides: dict) -> float:
    """A particle distance whose case has about ``target`` particles (within 2 %)."""
    from .. import config

    _, params = config.load_case(case, dict(overrides))
    d0 = params.particle_distance
    dim = params.dim
    for _ in range(8):
        n = particle_count(case, d0, overrides)
        if abs(n - target) <= 0.02 * target:
            break
        d0 *= (n / target) ** (1.0 / dim)
    return d0


# ---------------------------------------------------------------- one run (worker)


class _StageClock:
    """Adds up the times of the stages of :func:`mpsflow.step.step`, as the state's
    stage timer (:attr:`mpsflow.state.State.timer`) while the ``with`` block runs."""

    def __init__(self, state):
        self.state = state
        self.seconds = dict.fromkeys(STAGES, 0.0)
        self.cpu = dict.fromkeys(STAGES, 0.0)

    @contextmanager
    def stage(self, name: str):
        c0 = time.process_time()
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[name] += time.perf_counter() - t0
            self.cpu[name] += time.process_time() - c0

    def __enter__(self):
        self.state.timer = self.stage
        return self

    def __exit__(self, *exc):
        self.state.timer = None

    def take(self) -> tuple[dict, dict]:
        out = dict(self.seconds), dict(self.cpu)
        self.seconds = dict.fromkeys(STAGES, 0.0)
        self.cpu = dict.fromkeys(STAGES, 0.0)
        return out


def _simulation(spec: dict):
    """``(simulation, parameters, solver method)`` of a benchmark ``spec``, with numba
    set to ``spec["threads"]`` threads."""
    import numba

    from .. import config
    from ..simulation import Simulation
    from ..solvers.linear import ALIASES

    numba.set_num_threads(min(spec["threads"], numba.config.NUMBA_NUM_THREADS))
    overrides = dict(spec["overrides"])
    if spec.get("particle_distance") is not None:
        overrides["particle_distance"] = spec["particle_distance"]
    overrides["threads"] = spec["threads"]
    if spec.get("solver"):
        overrides["solver.method"] = ALIASES.get(spec["solver"], spec["solver"])
    definition, params = config.load_case(spec["case"], overrides)
    sim = Simulation(params, config.build_setup(definition, params))
    return sim, params, spec.get("solver") or params.solver.method


def develop(sim, far: float, from_time: float, case: str) -> None:
    """Advance ``sim``, untimed and with the case's own steps, to the physical time
    ``from_time`` (a developed flow); ``far`` is the case's end time, which
    ``from_time`` must be before."""
    if from_time >= far:
        raise ValueError(f"--from-time {from_time:g} s is not before the end of case "
                         f"'{case}' ({far:g} s)")
    while sim.state.time < from_time:
        sim.advance(far)



def capture_systems(case_name: str, from_time: float, skip: int, count: int):
    """``(systems, sim, start)``: the pressure systems ``(A, b, x0)`` of ``count`` consecutive
    steps of the benchmark case ``case_name``, after an untimed advance to ``from_time``
    (see :func:`develop`) and ``skip`` more steps; every system is solved by the case's
    own solver as in a run; ``start`` is the time the first of them starts from.  Raises
    ``ValueError`` (one line) for an unknown case or a ``from_time`` past its end."""
    case = next((c for c in CASES if c.name == case_name), None)
    if case is None:
        raise ValueError(f"unknown case '{case_name}' (known: "
                         f"{', '.join(c.name for c in CASES)})")
    spec = _spec(case, 1, False, {})
    if isinstance(spec, str):
        raise ValueError(spec)
    sim, params, _ = _simulation(spec)
    far = params.end_time
    develop(sim, far, from_time, case.case)
    for _ in range(skip):
        sim.advance(far)
    caught = []
    start = sim.state.time
    solve = sim.state.solver.solve

    def capture(A, b, x0, **options):
        caught.append((A.copy(), b.copy(), x0.copy()))
        return solve(A, b, x0, **options)

    sim.state.solver.solve = capture
    try:
        for _ in range(count):
            sim.advance(far)
    finally:
        del sim.state.solver.solve  # the strategy's own method again
    return caught, sim, start

def run_one(spec: dict) -> dict:
    """Run one benchmark in this process; ``spec`` comes from :func:`_spec`."""
    from . import allocator

    baseline = _status_bytes("VmRSS") or _peak_rss_bytes()
    sim, params, method = _simulation(spec)
    with allocator.scoped(sim.particles.n) as setting:  # as Simulation.run sets it
        return _measure(sim, params, method, spec, baseline, setting)


def _measure(sim, params, method: str, spec: dict, baseline: int, setting: str | None) -> dict:
    """The figures of :func:`run_one`."""
    import statistics
    import tempfile
    import time

    import numba
    import numpy as np

    from ..io.output import OutputWriter

    n = sim.particles.n
    far = params.end_time
    t0 = time.perf_counter()
    sim.advance(far)
    first = time.perf_counter() - t0
    develop(sim, far, float(spec.get("from_time") or 0.0), spec["case"])
    for _ in range(spec.get("warmup", 2)):
        sim.advance(far)
    timed_from = sim.state.time
    steps_peak = _reset_peak()
    step_times, cpu_times, stage_rows, cpu_rows, iterations = [], [], [], [], []
    with _StageClock(sim.state) as clock:
        for _ in range(spec["steps"]):
            c0 = time.process_time()
            t0 = time.perf_counter()
            info = sim.advance(far)
            dt_wall = time.perf_counter() - t0
            cpu_times.append(time.process_time() - c0)
            row, cpu_row = clock.take()
            row["other"] = max(0.0, dt_wall - sum(row.values()))
            cpu_row["other"] = max(0.0, cpu_times[-1] - sum(cpu_row.values()))
            step_times.append(dt_wall)
            stage_rows.append(row)
            cpu_rows.append(cpu_row)
            iterations.append(info.solve.iterations)
    steps_peak = _peak_since_reset() if steps_peak else None
    with tempfile.TemporaryDirectory() as tmp:
        writer = OutputWriter(Path(tmp), sim.provenance())
        t0 = time.perf_counter()
        writer.write(sim.particles.pos, sim.point_arrays(), sim.output_field(), 0)
        output_seconds = time.perf_counter() - t0
    median = statistics.median(step_times)
    stages = {k: statistics.median(r[k] for r in stage_rows) for k in STAGES}
    stages["output"] = output_seconds
    stages_cpu = {k: statistics.median(r[k] for r in cpu_rows) for k in STAGES}
    stages_mean = {k: float(np.mean([r[k] for r in stage_rows])) for k in STAGES}
    peak = _peak_rss_bytes()
    return {
        "name": spec["name"],
        "case": spec["case"],
        "dim": params.dim,
        "particles": n,
        "particle_distance": params.particle_distance,
        "threads": numba.get_num_threads(),
        "solver": method,
        "tolerance": params.solver.tolerance,
        "steps": len(step_times),
        "timed_from_time": timed_from,
        "us_per_particle_step": 1e6 * median / n,
        "us_per_particle_step_mean": 1e6 * float(np.mean(step_times)) / n,
        "cpu_us_per_particle_step": 1e6 * statistics.median(cpu_times) / n,
        "cpu_us_per_particle_step_mean": 1e6 * float(np.mean(cpu_times)) / n,
        "compile_seconds": max(0.0, first - median),
        "stage_seconds": stages,
        "stage_cpu_seconds": stages_cpu,
        "stage_seconds_mean": stages_mean,
        "solver_iterations_mean": float(np.mean(iterations)),
        "solver_iterations_max": int(np.max(iterations)),
        "neighbor_builds": int(sim.state.neighbors.builds),
        "solver_setups": int(getattr(sim.state.solver, "setups", 0)),
        "peak_rss_bytes": peak,
        "allocator": setting,
        "baseline_rss_bytes": baseline,
        "bytes_per_particle": peak / n,
        "bytes_per_particle_above_baseline": (peak - baseline) / n,
        "steps_peak_rss_bytes": steps_peak,
        "steps_bytes_per_particle": None if steps_peak is None else steps_peak / n,
    }


def run_interleaved(spec: dict, threads: tuple[int, ...], rounds: int) -> dict:
    """Thread counts compared in one process on a machine shared with other work.

    Each of ``rounds`` rounds runs ``spec["steps"]`` steps at every count of
    ``threads`` in turn, on the same simulation (so the counts of a round see nearly the
    same flow).  ``us_per_particle_step`` holds, per count, the median step of its best
    round (the least disturbed); ``speedup`` the ratio of the first count's figure to
    each count's; ``speedup_rounds`` the same ratio round by round, a paired comparison
    that a slow phase of the machine disturbs less (``speedup_median`` its median).
    """


    from . import allocator

    sim, params, method = _simulation({**spec, "threads": max(threads)})
    with allocator.scoped(sim.particles.n):  # as Simulation.run sets it
        return _interleave(sim, params, method, spec, threads, rounds)


def _interleave(sim, params, method: str, spec: dict, threads: tuple[int, ...],
                rounds: int) -> dict:
    """The figures of :func:`run_interleaved`."""
    import statistics
    import time

    import numba

    n = sim.particles.n
    far = params.end_time
    for _ in range(1 + spec.get("warmup", 2)):  # compilation at the largest count
        sim.advance(far)
    for t in threads:  # and the first step at each
        numba.set_num_threads(min(t, numba.config.NUMBA_NUM_THREADS))
        sim.advance(far)
    per_round: dict[int, list[float]] = {t: [] for t in threads}
    for _ in range(rounds):
        for t in threads:
            numba.set_num_threads(min(t, numba.config.NUMBA_NUM_THREADS))
            times = []
            for _ in range(spec["steps"]):
                t0 = time.perf_counter()
                sim.advance(far)
                times.append(time.perf_counter() - t0)
            per_round[t].append(1e6 * statistics.median(times) / n)
    best = {t: min(v) for t, v in per_round.items()}
    first = threads[0]
    ratios = {t: [a / b for a, b in zip(per_round[first], per_round[t], strict=True)]
              for t in threads}
    return {
        "name": spec["name"], "case": spec["case"], "dim": params.dim, "particles": n,
        "interleaved": True, "rounds": rounds, "steps_per_round": spec["steps"],
        "threads": list(threads), "solver": method,
        "us_per_particle_step": {str(t): v for t, v in best.items()},
        "us_per_particle_step_rounds": {str(t): v for t, v in per_round.items()},
        "speedup": {str(t): best[first] / best[t] for t in threads},
        "speedup_rounds": {str(t): v for t, v in ratios.items()},
        "speedup_median": {str(t): statistics.median(v) for t, v in ratios.items()},
    }


# ---------------------------------------------------------------- the machine


def machine_probe(threads: tuple[int, ...] = (1, 2), memory_bytes: int = 104_000_000,
                  cache_bytes: int = 4_000_000, repeats: int = 5) -> dict:
    """What the machine gives right now, to read the benchmark figures by: the read
    bandwidth from memory (a sum over ``memory_bytes``) and from the cache (over
    ``cache_bytes``, many times), in GB/s, and the speed-up of an arithmetic loop, at
    each thread count (the fastest of ``repeats`` tries).  On a machine shared with
    other work these change from minute to minute, the memory bandwidth most; a
    record at the start and at the end of a benchmark run says how far."""
    import time

    import numba
    import numpy as np

    from ..kernels.probe import compute, read

    big = np.ones(memory_bytes // 8)
    small = np.ones(cache_bytes // 8)
    passes = max(1, memory_bytes // cache_bytes)
    read(small)
    compute(10)

    def fastest(f):
        best = float("inf")
        for _ in range(repeats):
            t0 = time.perf_counter()
            f()
            best = min(best, time.perf_counter() - t0)
        return best

    def many():
        for _ in range(passes):
            read(small)

    memory, cache, arithmetic = {}, {}, {}
    for t in threads:
        numba.set_num_threads(min(t, numba.config.NUMBA_NUM_THREADS))
        memory[str(t)] = big.nbytes / fastest(lambda: read(big)) / 1e9
        cache[str(t)] = passes * small.nbytes / fastest(many) / 1e9
        arithmetic[str(t)] = fastest(lambda: compute(200_000))
    first = str(threads[0])
    return {"name": "machine", "probe": True, "threads": list(threads),
            "memory_read_gb_per_s": memory, "cache_read_gb_per_s": cache,
            "compute_speedup": {t: arithmetic[first] / v for t, v in arithmetic.items()}}


# ---------------------------------------------------------------- driver


def _spec(case: BenchCase, threads: int, quick: bool, extra: dict,
          solver: str | None = None, from_time: float = 0.0) -> dict | str:
    """What the worker needs, or a string saying why the case is skipped."""
    from ..cases import get_case

    try:
        get_case(case.case)
    except KeyError:
        return f"case '{case.case}' does not exist yet"
    overrides = {**dict(case.overrides), **extra}
    d0 = spacing_for(case.case, case.particles, overrides) if case.particles else None
    return {"name": case.name, "case": case.case, "particle_distance": d0,
            "threads": threads, "steps": case.quick_steps if quick else case.steps,
            "solver": solver, "from_time": from_time,
            "overrides": sorted(overrides.items())}


def _run_worker(spec: dict, timeout: float | None) -> dict:
    env = dict(os.environ)
    env.setdefault("OMP_NUM_THREADS", str(spec["threads"]))
    cmd = [sys.executable, "-m", "mpsflow.perf.bench", "--worker", json.dumps(spec)]
    done = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=timeout)
    if done.returncode != 0:
        tail = done.stderr.strip().splitlines()[-1:] or ["(no message)"]
        return {"name": spec["name"], "case": spec["case"], "threads": spec["threads"],
                "error": tail[0]}
    return json.loads(done.stdout.strip().splitlines()[-1])


def chosen_cases(cases: list[str] | None, quick: bool) -> list[BenchCase]:
    """The benchmarks named (by their name or their case's), else all (``quick``: the
    quick ones); a ``ValueError`` naming the known ones when none matches."""
    chosen = [c for c in CASES if (c.quick or not quick)] if not cases else [
        c for c in CASES if c.name in cases or c.case in cases]
    if cases and not chosen:
        known = ", ".join(c.name for c in CASES)
        raise ValueError(f"no benchmark named {', '.join(cases)} (known: {known})")
    return chosen


def run_benchmarks(quick: bool = False, json_path: str | os.PathLike[str] | None = None,
                   cases: list[str] | None = None, threads: tuple[int, ...] = (1, 2),
                   overrides: dict | None = None, solver: str | None = None,
                   echo=print, interleave: int = 0, machine: bool = True,
                   from_time: float = 0.0) -> list[dict]:
    """Run the benchmarks; return (and with ``json_path`` write) the records.

    With ``from_time`` (s) each run first advances, untimed, to that physical time
    and times the steps from there (``timed_from_time`` in the record): the first
    steps start from the case's lattice, where every kernel's distance test comes out
    the same way for every particle, and a developed flow costs more (see
    docs/performance.md).  Interleaved runs start at the beginning.

    With ``interleave`` rounds, each case runs once, its thread counts taking turns
    (:func:`run_interleaved`), instead of once per thread count.  With ``machine`` a
    record of :func:`machine_probe` (``"probe": true``, ``"when"``: ``"start"`` or
    ``"end"``) comes before the first case and after the last."""
    chosen = chosen_cases(cases, quick)
    records = []

    def emit(record: dict) -> None:
        records.append(record)
        if echo is not None:
            echo(json.dumps(record, sort_keys=True))

    def probe(when: str) -> None:
        if machine:
            record = _run_worker({"name": "machine", "case": "machine",
                                  "threads": max(threads), "probe": list(threads)},
                                 timeout=None)
            emit({**record, "probe": True, "when": when})

    probe("start")
    for case in chosen:
        spec = _spec(case, 1, quick, dict(overrides or {}), solver, from_time)
        if interleave and not isinstance(spec, str):
            emit(_run_worker({**spec, "threads": max(threads),
                              "interleave": [list(threads), interleave]}, timeout=None))
            continue
        for t in threads:
            if isinstance(spec, str):
                emit({"name": case.name, "case": case.case, "threads": t, "skipped": spec})
            else:
                emit(_run_worker({**spec, "threads": t}, timeout=None))
    probe("end")
    if json_path is not None:
        Path(json_path).write_text(json.dumps(records, indent=2, sort_keys=True) + "\n")
    if echo is not None:
        echo(summary_table(records))
    return records


def run_rank_benchmarks(ranks: list[int], quick: bool = False,
                        json_path: str | os.PathLike[str] | None = None,
                        cases: list[str] | None = None, overrides: dict | None = None,
                        echo=print, from_time: float = 0.0) -> list[dict]:
    """:mod:`mpsflow.perf.ranks` for each chosen case (as :func:`run_benchmarks`) on each
    of ``ranks``; return (and with ``json_path`` write) the records."""
    from . import ranks as rank_bench

    chosen = chosen_cases(cases, quick)
    records = []
    for case in chosen:
        spec = _spec(case, 1, quick, dict(overrides or {}), None, from_time)
        for r in ranks:
            if isinstance(spec, str):
                record = {"name": case.name, "case": case.case, "ranks": r, "error": spec}
            else:
                record = rank_bench.run_ranks(spec, r)
            records.append(record)
            if echo is not None:
                echo(json.dumps(record, sort_keys=True))
    if json_path is not None:
        Path(json_path).write_text(json.dumps(records, indent=2, sort_keys=True) + "\n")
    if echo is not None:
        echo(rank_bench.summary_table(records))
    return records


def summary_table(records: list[dict]) -> str:
    head = (f"{'benchmark':<20} {'thr':>3} {'N':>8} {'us/p-step':>9} {'mean':>7} "
            f"{'iters':>6} {'solve%':>6} {'B/particle':>10}")
    lines = [head, "-" * len(head)]
    for r in records:
        if r.get("probe"):
            if "memory_read_gb_per_s" not in r:
                lines.append(f"machine ({r.get('when', '')}): {r.get('error', 'no figures')}")
                continue
            per = ", ".join(
                f"{t} thr memory {r['memory_read_gb_per_s'][str(t)]:.1f} GB/s, cache "
                f"{r['cache_read_gb_per_s'][str(t)]:.1f} GB/s, arithmetic "
                f"x{r['compute_speedup'][str(t)]:.2f}" for t in r["threads"])
            lines.append(f"machine ({r.get('when', '')}): {per}")
            continue
        if r.get("interleaved"):
            for t in r["threads"]:
                key = str(t)
                lines.append(
                    f"{r['name']:<20} {t:>3} {r['particles']:>8} "
                    f"{r['us_per_particle_step'][key]:>9.2f}  interleaved, {r['rounds']} "
                    f"rounds: speed-up {r['speedup'][key]:.2f} (best rounds), "
                    f"{r['speedup_median'][key]:.2f} (median of rounds)")
            continue
        if "us_per_particle_step" not in r:
            why = r.get("skipped") or r.get("error")
            lines.append(f"{r['name']:<20} {r['threads']:>3}  skipped: {why}")
            continue
        st = r["stage_seconds"]
        step_s = sum(v for k, v in st.items() if k != "output")
        share = 100.0 * st["solve"] / step_s if step_s else 0.0
        lines.append(
            f"{r['name']:<20} {r['threads']:>3} {r['particles']:>8} "
            f"{r['us_per_particle_step']:>9.2f} {r['us_per_particle_step_mean']:>7.2f} "
            f"{r['solver_iterations_mean']:>6.1f} {share:>6.0f} {r['bytes_per_particle']:>10.0f}")
    return "\n".join(lines)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--quick", action="store_true",
                        help="small sizes and few steps only (about two minutes)")
    parser.add_argument("--json", metavar="FILE", help="also write the records to FILE")
    parser.add_argument("--case", action="append", dest="cases", metavar="NAME",
                        help="run only this benchmark (repeatable): "
                             + ", ".join(c.name for c in CASES))
    parser.add_argument("--threads", default="1,2",
                        help="comma-separated numba thread counts (default 1,2)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="parameter override for every case, e.g. solver.tolerance=1e-4")
    parser.add_argument("--interleave", type=int, default=0, metavar="ROUNDS",
                        help="compare the thread counts in one process, taking turns for "
                             "ROUNDS rounds (robust on a machine shared with other work)")
    parser.add_argument("--no-machine-probe", dest="machine", action="store_false",
                        help="skip the memory-bandwidth and arithmetic probe of the machine "
                             "before the first case and after the last")
    parser.add_argument("--from-time", type=float, default=0.0, metavar="SECONDS",
                        help="advance each case, untimed, to this physical time and time "
                             "the steps from there (a developed flow instead of the "
                             "initial lattice)")
    parser.add_argument("--ranks", type=int, nargs="+", metavar="R",
                        help="strong scaling of the distributed engine on these rank "
                             "counts, each under mpiexec (mpsflow.perf.ranks; needs MPI "
                             "and PETSc): seconds per step split into compute, halo, "
                             "rebuild, solve and checks")
    parser.add_argument("--solver", metavar="METHOD",
                        help="pressure solver for every case: solver.method (amg-cg, cg, "
                             "jacobi-cg or pyamg-cg; amg is amg-cg)")


def main(args: argparse.Namespace) -> int:
    from ..trees import parse_value
    from . import kernel_cache

    kernel_cache.ensure()  # before the worker processes load or compile kernels
    overrides = {}
    for item in args.set:
        key, _, value = item.partition("=")
        overrides[key] = parse_value(value)
    threads = tuple(int(t) for t in str(args.threads).split(","))
    if args.ranks:
        run_rank_benchmarks(args.ranks, args.quick, args.json, args.cases, overrides,
                            from_time=args.from_time)
        return 0
    run_benchmarks(args.quick, args.json, args.cases, threads, overrides, args.solver,
                   interleave=args.interleave, machine=args.machine,
                   from_time=args.from_time)
    return 0


def _cli(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m mpsflow.perf.bench", description=__doc__)
    parser.add_argument("--worker", help=argparse.SUPPRESS)
    add_arguments(parser)
    args = parser.parse_args(argv)
    if args.worker:
        spec = json.loads(args.worker)
        if spec.get("probe"):
            print(json.dumps(machine_probe(tuple(spec["probe"]))))
        elif spec.get("interleave"):
            counts, rounds = spec["interleave"]
            print(json.dumps(run_interleaved(spec, tuple(counts), int(rounds))))
        else:
            print(json.dumps(run_one(spec)))
        return 0
    return main(args)


if __name__ == "__main__":
    sys.exit(_cli())


__all__ = ["CASES", "BenchCase", "add_arguments", "machine_probe", "main", "run_benchmarks",
           "run_interleaved", "run_one"]
