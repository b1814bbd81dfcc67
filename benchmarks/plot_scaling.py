"""Scaling figure: cost per particle-step against the particle count, 2D and 3D.

Reads the records written by ``python benchmarks/bench_dam_break.py --json FILE`` (any
number of files, their records together; of repeated runs of one size the fastest is
drawn) and writes a small PNG
(``docs/performance_scaling.png`` by default)::

    python benchmarks/plot_scaling.py bench.json [more.json ...] [--before old.json]
        [--out out.png]

Solid lines: wall time per particle-step (median over the timed steps); dashed: the
same from the process CPU time, which a loaded machine disturbs less; grey: the
records of ``--before`` (one thread), for comparison.  ``--before-label`` names them.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def _rows(records, dim, threads):
    """The dam-break records of ``dim`` and ``threads``, by particle count; of repeated
    runs of one size, the fastest (the least disturbed by other work on the machine)."""
    best = {}
    for r in records:
        if r.get("dim") != dim or r.get("threads") != threads or r.get("interleaved"):
            continue
        if not str(r.get("case", "dam-break")).startswith("dam-break"):
            continue  # the jet is another flow
        if "us_per_particle_step" not in r:
            continue
        n = r["particles"]
        if n not in best or r["us_per_particle_step"] < best[n]["us_per_particle_step"]:
            best[n] = r
    return [best[n] for n in sorted(best)]


def plot(records: list[dict], out: Path, before: list[dict] | None = None,
         before_label: str = "before") -> None:
    fig, axes = plt.subplots(1, 2, figsize=(7.0, 3.0), sharey=True)
    for ax, dim in zip(axes, (2, 3), strict=True):
        if before:
            rows = _rows(before, dim, 1)
            if rows:
                ax.plot([r["particles"] for r in rows],
                        [r["us_per_particle_step"] for r in rows], "s:", color="grey",
                        label=f"{before_label}, 1 thread")
        for threads, colour in ((1, "tab:blue"), (2, "tab:orange")):
            rows = _rows(records, dim, threads)
            if not rows:
                continue
            n = [r["particles"] for r in rows]
            ax.plot(n, [r["us_per_particle_step"] for r in rows], "o-", color=colour,
                    label=f"{threads} thread{'s' if threads > 1 else ''}")
            if all("cpu_us_per_particle_step" in r for r in rows) and threads == 1:
                ax.plot(n, [r["cpu_us_per_particle_step"] for r in rows], "--", color=colour,
                        alpha=0.6, label="1 thread, CPU time")
        ax.set_xscale("log")
        ax.set_title(f"dam break {dim}D")
        ax.set_xlabel("particles")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("microseconds per particle-step")
    axes[0].set_ylim(bottom=0)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out, dpi=90)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("records", nargs="+", type=Path)
    parser.add_argument("--before", type=Path, help="records to draw in grey")
    parser.add_argument("--before-label", default="before", help="their legend entry")
    parser.add_argument("--out", type=Path, default=Path("docs/performance_scaling.png"))
    args = parser.parse_args()
    records = [r for f in args.records for r in json.loads(f.read_text())]
    old = json.loads(args.before.read_text()) if args.before else None
    plot(records, args.out, old, args.before_label)
    print(f"wrote {args.out} ({args.out.stat().st_size // 1024} kB)")
