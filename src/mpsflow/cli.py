"""The ``mpsflow`` command: ``run``, ``cases``, ``show``, ``init``, ``report``, ``plot``,
``bench``, ``warmup``.

Bad input of any kind ends with exit status 2 and one line on stderr,
``mpsflow: error: ...``, naming the key (or file) and what was expected.  A run stopped
by SIGINT/SIGTERM writes a checkpoint and ends with status 130/143 and a line saying how
to resume; a run stopped by a numerical health check ends with status 3; an unexpected
failure with status 1 and a one-line message (``--debug`` shows the traceback).  See
``docs/cli.md``.
"""

from __future__ import annotations

import argparse
import sys
import time as _time
import traceback
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ._version import __version__
from .cases import all_cases, get_case
from .config import (
    CaseBuildError,
    ParameterError,
    build_setup,
    is_case_file,
    load_case,
    overrides_tree,
    to_toml,
)

PROG = "mpsflow"
# files a run writes; --overwrite removes these (and nothing else) from the output folder
OUTPUT_PATTERNS = ("parameters.json", "summary.json", "*.pvd", "*.vtu", "*.pvtu",
                   "checkpoint_*.h5",
                   "failed_*.vtu", "probes/*.csv", "jet_*.csv", "jet_*.json",
                   ".*.tmp")


class CommandError(Exception):
    """Bad command-line input that is not a parameter (exit status 2)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        raise CommandError(f"{message} (see '{self.prog} --help')")


def default_case() -> str:
    """``jet`` when that case is registered, else ``dam-break``."""
    try:
        get_case("jet")
    except KeyError:
        return "dam-break"
    return "jet"


# ------------------------------------------------------------------ parser


def build_parser() -> argparse.ArgumentParser:
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                        help="show the traceback of an unexpected error")
    sets = argparse.ArgumentParser(add_help=False)
    sets.add_argument("--set", "-s", dest="set", action="append", default=[],
                      metavar="KEY=VALUE",
                      help="override a parameter, e.g. --set sps.cs=0.12 (repeatable)")

    parser = _Parser(prog=PROG, parents=[common],
                     description="Moving Particle Semi-implicit (MPS) particle flow solver.")
    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    run = sub.add_parser("run", parents=[common, sets], help="run a case",
                         description="Run a built-in case or a TOML case file.")
    run.add_argument("case", nargs="?", metavar="CASE",
                     help="built-in case name or .toml case file (default: jet when that case"
                          " exists, else dam-break)")
    run.add_argument("--out", "-o", metavar="DIR",
                     help="output folder (default: runs/<case name or file name>)")
    run.add_argument("--end-time", type=float, metavar="T",
                     help="physical end time in seconds (same as --set end_time=T); with"
                          " --resume, a time after the run's end extends it")
    run.add_argument("--overwrite", action="store_true",
                     help="replace the output of an earlier run in the output folder")
    run.add_argument("--quiet", "-q", action="store_true", help="no progress bar or log lines")
    run.add_argument("--resume", metavar="DIR", help="continue the run in DIR from its checkpoint")
    run.set_defaults(func=cmd_run)

    cases = sub.add_parser("cases", parents=[common], help="list the built-in cases")
    cases.set_defaults(func=cmd_cases)

    show = sub.add_parser("show", parents=[common, sets], help="print the resolved parameters",
                          description="Print the resolved parameters of a case as TOML.")
    show.add_argument("case", metavar="CASE", help="built-in case name or .toml case file")
    show.add_argument("--comments", action="store_true",
                      help="describe every key (type, allowed values, default)")
    show.set_defaults(func=cmd_show)

    init = sub.add_parser("init", parents=[common, sets], help="write a case file to edit",
                          description="Write a commented TOML case file with every parameter.")
    init.add_argument("case", metavar="CASE", help="built-in case to start from")
    init.add_argument("--out", "-o", metavar="FILE", help="file to write (default: CASE.toml)")
    init.add_argument("--overwrite", action="store_true", help="replace an existing file")
    init.set_defaults(func=cmd_init)

    for name, module, summary in TOOL_COMMANDS:
        tool = _tool_module(module)
        if tool is None:
            continue
        cmd = sub.add_parser(name, parents=[common], help=summary, description=summary)
        tool.add_arguments(cmd)
        cmd.set_defaults(func=tool.main)
    return parser


# commands implemented in their own modules: (name, module, one-line summary)
TOOL_COMMANDS = (
    ("report", "cases.jet.report", "figures and metrics.json from a finished jet run"),
    ("plot", "plots", "snapshots, probe time series and an animation of a run"),
    ("bench", "perf.bench", "benchmarks: microseconds per particle-step, stages, memory"),
    ("warmup", "warmup", "compile every kernel once (2D and 3D), for install scripts and jobs"),
)


def _tool_module(name: str):
    import importlib

    full = f"{__package__}.{name}"
    try:
        return importlib.import_module(full)
    except ModuleNotFoundError as exc:
        if exc.name == full:
            return None
        raise


# ------------------------------------------------------------------ commands


def cmd_cases(args: argparse.Namespace) -> int:
    cases = all_cases()
    width = max(len(c.name) for c in cases)
    for c in cases:
        print(f"{c.name:<{width}}  {c.summary}")
    return 0


def cmd_show(args: argparse.Namespace) -> int:
    _, params = load_case(args.case, args.set)
    sys.stdout.write(to_toml(params, commented=args.comments))
    return 0


def cmd_init(args: argparse.Namespace) -> int:
    case, params = load_case(args.case, args.set)
    path = Path(args.out) if args.out else Path(f"{case.name}.toml")
    if path.is_dir():
        raise CommandError(f"'{path}' is a folder; give a file name with --out")
    if path.exists() and not args.overwrite:
        raise CommandError(f"'{path}' exists; use --overwrite to replace it or --out FILE")
    from .io.atomic import atomic_write_text

    try:
        atomic_write_text(path, to_toml(params, commented=True))
    except OSError as exc:
        raise CommandError(f"cannot write '{path}': {exc.strerror or exc}") from None
    print(f"wrote {path}  (run it with: {PROG} run {path})")
    return 0


def _output_files(folder: Path) -> list[Path]:
    return sorted({p for pattern in OUTPUT_PATTERNS for p in folder.glob(pattern) if p.is_file()})


def check_output_folder(folder: Path, overwrite: bool) -> None:
    """Refuse a file, or a non-empty folder unless ``overwrite``."""
    if folder.exists() and not folder.is_dir():
        raise CommandError(f"output folder '{folder}' is a file; choose another with --out")
    if folder.is_dir() and any(folder.iterdir()) and not overwrite:
        raise CommandError(f"output folder '{folder}' exists and is not empty; use --overwrite"
                           " to replace its output or --out DIR to choose another folder")


def prepare_output_folder(folder: Path) -> None:
    """Create ``folder``; remove what an earlier run wrote there (other files stay)."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        for path in _output_files(folder):
            path.unlink()
    except OSError as exc:
        raise CommandError(f"cannot prepare output folder '{folder}': {exc.strerror or exc}") \
            from None


def cmd_run(args: argparse.Namespace) -> int:
    if args.resume is not None:
        return _resume(args)
    name = args.case or default_case()
    overrides = overrides_tree(args.set)
    if args.end_time is not None:
        overrides["end_time"] = args.end_time
    case, params = load_case(name, overrides)
    run_name = Path(name).stem if is_case_file(name) else case.name
    out = Path(args.out) if args.out else Path("runs") / run_name
    check_output_folder(out, args.overwrite)
    setup = build_setup(case, params)
    from .parallel.run import launched_ranks

    if launched_ranks() > 1:  # under mpiexec: the distributed run (mpsflow.parallel)
        from .parallel.run import run_distributed

        return run_distributed(params, setup, out, prepare_output_folder, args.quiet)
    from .simulation import Simulation

    sim = Simulation(params, setup, out)  # writes nothing yet; a bad part fails here
    prepare_output_folder(out)
    if not args.quiet:
        counts = ", ".join(f"{n} {kind}" for kind, n in sim.particles.counts().items())
        print(f"{PROG}: {run_name}: {sim.particles.n} particles ({counts}),"
              f" t = {sim.time:g} to {params.end_time:g} s, output in {out}",
              file=sys.stderr, flush=True)
    return run_simulation(sim, out, None, args.quiet)


def say_if_compiling(quiet: bool) -> None:
    """One line before a run that will compile the kernels (the first after an install)."""
    if quiet:
        return
    from .warmup import cache_is_cold

    if cache_is_cold():
        print(f"{PROG}: compiling kernels, first run only: about a minute"
              f" ('{PROG} warmup' does it ahead)", file=sys.stderr, flush=True)


def _resume(args: argparse.Namespace) -> int:
    from .parallel.run import launched_ranks, resume_distributed, resumes_distributed

    if args.case or args.set or args.out or args.overwrite:
        raise CommandError("--resume DIR continues the run in DIR; CASE, --set, --out and"
                           " --overwrite cannot be combined with it")
    if launched_ranks() > 1 or resumes_distributed(Path(args.resume)):
        return resume_distributed(Path(args.resume), args.end_time, args.quiet)
    from . import simulation

    resume = getattr(simulation, "resume", None)
    if resume is None:
        print(f"{PROG}: --resume is not available in this version", file=sys.stderr)
        return 2
    folder = Path(args.resume)
    from .io.checkpoint import CheckpointError

    try:
        sim = resume(folder, end_time=args.end_time)
    except (ValueError, CheckpointError) as exc:
        raise CommandError(str(exc)) from None
    if not args.quiet:
        print(f"{PROG}: resuming {folder} at t = {sim.time:g} s (step {sim.state.step}),"
              f" to {sim.params.end_time:g} s", file=sys.stderr, flush=True)
    return run_simulation(sim, folder, args.end_time, args.quiet)


def run_simulation(sim: Any, out: Path, end_time: float | None, quiet: bool) -> int:
    """Run ``sim`` with progress output; print the summary (exit status 0, 130 if stopped)."""
    from .progress import Progress

    say_if_compiling(quiet)
    end = sim.params.end_time if end_time is None else min(end_time, sim.params.end_time)
    progress = None if quiet else Progress(end, sim.time)
    if progress is not None:
        sim.callbacks.append(progress)
    from .simulation import RunInterrupted, SimulationError

    t0 = _time.perf_counter()
    try:
        summary = sim.run(end_time=end_time)
    except RunInterrupted as exc:
        if progress is not None:
            progress.close()
        print(f"{PROG}: stopped by {exc}", file=sys.stderr)
        return 128 + exc.signum
    except SimulationError as exc:
        if progress is not None:
            progress.close()
        print(f"{PROG}: run stopped by a health check at {exc}", file=sys.stderr)
        return 3
    except KeyboardInterrupt:
        if progress is not None:
            progress.close()
        print(f"{PROG}: interrupted at t = {sim.time:g} s (step {sim.state.step});"
              f" the output so far is in {out}", file=sys.stderr)
        return 130
    finally:
        if progress is not None:
            progress.close()
            sim.callbacks.remove(progress)
    print_summary(summary, _time.perf_counter() - t0, out)
    return 0


def _micro() -> str:
    try:
        "µ".encode(sys.stdout.encoding or "ascii")
    except (LookupError, UnicodeEncodeError):
        return "u"
    return "µ"


def print_summary(summary: dict, wall: float, out: Path) -> None:
    us = summary.get("us_per_particle_step")
    rows = [
        ("steps", f"{summary['steps']}"),
        ("physical time", f"{summary['time']:g} s"),
        ("wall time", f"{wall:.1f} s"),
        ("particles", f"{summary['particles']}"),
        (f"{_micro()}s/particle-step", f"{us:.2f}" if us is not None else "-"),
        ("solver iterations", f"{summary['solver_iterations_mean']:.1f} mean,"
                              f" {summary['solver_iterations_max']} max"),
        ("output", f"{out}"),
    ]
    print(f"{PROG}: {summary.get('case', 'run')} finished")
    for key, value in rows:
        print(f"  {key:<18} {value}")


# ------------------------------------------------------------------ entry point


def _fail(message: str) -> None:
    from .parallel.run import launched_rank

    if launched_rank() > 0:  # under mpiexec every rank finds the same; rank 0 says it
        return
    print(f"{PROG}: error: " + " ".join(str(message).split()), file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line ``argv`` (default: ``sys.argv[1:]``); return the exit status."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except CommandError as exc:
        _fail(str(exc))
        return 2
    except SystemExit as exc:  # --help and --version
        return exc.code if isinstance(exc.code, int) else 0
    if args.command is None:
        _fail(f"a command is required: run, cases, show or init (see '{PROG} --help')")
        return 2
    debug = getattr(args, "debug", False)
    try:
        return args.func(args)
    except (ParameterError, CommandError) as exc:
        if debug and isinstance(exc, CaseBuildError):
            traceback.print_exc()
        _fail(str(exc))
        return 2
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:
        if debug:
            traceback.print_exc()
        first = str(exc).splitlines()[0] if str(exc) else ""
        hint = "" if debug else " (rerun with --debug to see the traceback)"
        _fail(f"{type(exc).__name__}: {first}{hint}" if first else f"{type(exc).__name__}{hint}")
        return 1
