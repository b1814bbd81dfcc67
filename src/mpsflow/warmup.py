"""Compiling the kernels ahead of a run: ``mpsflow warmup``, and whether a run must.

numba compiles every kernel the first time it is called and keeps the machine code in
its on-disk cache; later runs load it in a fraction of a second.  The first run after
an install or an upgrade therefore spends about a minute compiling.  :func:`warmup` pays
that once (an install script or a cluster job can call it), by running every built-in
case for two steps at a coarse resolution, 2D and 3D, with and without SPS, periodic
and walled, with probes: every kernel a run can call is compiled with the argument
types a run gives it.  :func:`cache_is_cold` says whether a run would compile.
"""

from __future__ import annotations

import importlib
import time

# Overrides that make each built-in case a few hundred particles (two steps each).
COARSE = {
    "jet": {"end_time": 0.5, "jet": {"b0": 0.03, "tank_length": 0.24, "tank_height": 0.24,
                                     "pipe_length": 0.7, "ramp_time": 0.25}},
    "dam-break": {"particle_distance": 0.0146},
    "dam-break-3d": {"particle_distance": 0.0292},
    "dam-break-lobovsky": {"particle_distance": 0.04025},
    "hydrostatic": {"particle_distance": 0.05},
    "couette": {},
    "poiseuille": {},
}


# Kernels that every run calls: if one of them has no valid entry in numba's cache, the
# run compiles (the kernel-cache check empties the cache when the sources change).
CORE = (
    ("mpsflow.neighbors", "_counting_sort"),
    ("mpsflow.kernels.operators", "number_density"),
    ("mpsflow.kernels.stages", "predict"),
    ("mpsflow.kernels.stages", "pressure_correction"),
    ("mpsflow.solvers.assembly", "_fill"),
    ("mpsflow.solvers.krylov", "spmv"),
)


def _has_cached_code(dispatcher) -> bool:
    cache = getattr(dispatcher, "_cache", None)
    load_index = getattr(getattr(cache, "_cache_file", None), "_load_index", None)
    if load_index is None:  # not a cached kernel: nothing to say
        return True
    try:
        return bool(load_index())
    except Exception:  # an unreadable index is compiled again too
        return False


def cache_is_cold() -> bool:
    """True if a kernel that every run calls (:data:`CORE`) has no valid entry in numba's
    on-disk cache (never compiled here, or its sources changed since): a run would
    spend its first minute compiling."""
    for module_name, name in CORE:
        try:
            kernel = getattr(importlib.import_module(module_name), name)
        except (ImportError, AttributeError):
            continue
        if hasattr(kernel, "py_func") and not _has_cached_code(kernel):
            return True
    return False


def warmup(cases: dict[str, dict] | None = None, log=None) -> dict:
    """Compile every kernel by running each case of ``cases`` (default: :data:`COARSE`)
    two steps; return ``{"compile_seconds", "wall_seconds", "cases"}``."""
    from numba.core import event

    from .cases import all_cases, get_case
    from .simulation import Simulation

    cases = COARSE if cases is None else cases
    names = [c.name for c in all_cases()]
    total = {"compile": 0.0}

    def compiled(seconds: float) -> None:
        total["compile"] += seconds

    t0 = time.perf_counter()
    done = []
    with event.install_timer("numba:compile", compiled):
        for name in names:
            if name not in cases:
                continue
            case = get_case(name)
            params = case.parameters(**cases[name])
            sim = Simulation(params, case.build(params), None)
            dt = sim.next_dt(params.end_time)
            sim.advance(sim.time + dt)
            sim.advance(sim.time + dt)
            done.append(name)
            if log is not None:
                log(f"{name}: compiled ({total['compile']:.1f} s so far)")
    return {"compile_seconds": total["compile"], "wall_seconds": time.perf_counter() - t0,
            "cases": done}


def add_arguments(parser) -> None:
    parser.add_argument("--quiet", "-q", action="store_true", help="no progress lines")


def main(args) -> int:
    import sys

    quiet = getattr(args, "quiet", False)
    if not quiet:
        print("mpsflow: compiling every kernel (2D and 3D, every built-in case): about a "
              "minute the first time, seconds once cached", file=sys.stderr, flush=True)
    log = None if quiet else (lambda line: print(f"mpsflow: {line}", file=sys.stderr,
                                                 flush=True))
    result = warmup(log=log)
    print(f"mpsflow: kernels ready: {result['compile_seconds']:.1f} s compiling, "
          f"{result['wall_seconds']:.1f} s in all ({len(result['cases'])} cases)")
    return 0
