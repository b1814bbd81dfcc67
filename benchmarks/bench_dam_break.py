"""Dam-break benchmarks: cost per particle-step, stage times, memory, 1 and 2 threads.

A thin command line over :mod:`mpsflow.perf.bench` (the same as ``mpsflow bench``)::

    python benchmarks/bench_dam_break.py --quick             # 5k and 20k 2D, 50k 3D
    python benchmarks/bench_dam_break.py --json bench.json   # every size
    python benchmarks/bench_dam_break.py --case dam-break-80k --threads 1 --solver cg

Each case runs in a fresh Python process; one JSON record per run is printed, then a
table.  ``python benchmarks/plot_scaling.py bench.json`` draws the scaling figure.
"""

from __future__ import annotations

import argparse
import sys

from mpsflow.perf import bench

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    bench.add_arguments(parser)
    sys.exit(bench.main(parser.parse_args()))
