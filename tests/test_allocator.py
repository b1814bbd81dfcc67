"""The allocator setting of large runs (mpsflow.allocator)."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

import mpsflow
from mpsflow import allocator

glibc = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc only")


SCRIPT = """
import sys
import numpy as np
from mpsflow import allocator
from mpsflow.bench import _status_bytes
if sys.argv[1] == "fixed":
    assert allocator.return_freed_memory()
big = np.ones(16 << 20, np.uint8)
del big  # freeing a mapped 16 MB block raises glibc's own threshold to 16 MB
blocks = [np.ones(2 << 20, np.uint8) for _ in range(40)]
pin = np.ones(300 << 10, np.uint8)  # a heap block after them, still in use (as in a run)
held = _status_bytes("VmRSS")
del blocks
print(held - _status_bytes("VmRSS"))
"""


def _freed(mode: str) -> int:
    src = str(Path(mpsflow.__file__).resolve().parents[1])
    env = {**os.environ, "PYTHONPATH": src + os.pathsep + os.environ.get("PYTHONPATH", "")}
    env.pop("MALLOC_MMAP_THRESHOLD_", None)
    out = subprocess.run([sys.executable, "-c", SCRIPT, mode], env=env, check=True,
                         capture_output=True, text=True).stdout
    return int(out.split()[-1])


@glibc
def test_freed_blocks_go_back_to_the_system():
    """40 touched arrays of 2 MB (80 MB) are freed after glibc's threshold has grown to
    16 MB.  By default the heap keeps them (resident memory drops by less than a tenth
    of it); with the threshold fixed at 1 MB they were mapped, and at least 90 % of the
    80 MB goes back (the rest: other allocations of the interpreter meanwhile)."""
    total = 40 * (2 << 20)
    assert _freed("default") < 0.1 * total
    assert _freed("fixed") >= 0.9 * total


def test_small_runs_leave_the_allocator_alone(monkeypatch):
    """Below LARGE_RUN particles a Simulation does not touch the allocator."""
    from mpsflow import config, simulation

    calls = []
    monkeypatch.setattr(simulation, "return_freed_memory", lambda: calls.append(1))
    definition, params = config.load_case("hydrostatic", {})
    sim = simulation.Simulation(params, config.build_setup(definition, params))
    assert sim.particles.n < allocator.LARGE_RUN
    assert calls == []
    monkeypatch.setattr(simulation, "LARGE_RUN", sim.particles.n)
    simulation.Simulation(params, config.build_setup(definition, params))
    assert calls == [1]
