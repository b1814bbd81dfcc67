"""The two allocator settings (mpsflow.perf.allocator), each measured in a fresh process."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

import mpsflow
from mpsflow.perf import allocator

glibc = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc only")

SCRIPT = """
import resource, sys
import numpy as np
from mpsflow.perf import allocator
from mpsflow.perf.bench import _status_bytes
if sys.argv[1] == "return":
    assert allocator.return_freed_memory()
elif sys.argv[1] == "keep":
    assert allocator.keep_freed_memory()
elif sys.argv[1] == "scoped":
    with allocator.scoped(10) as setting:
        assert setting == "keep"
    assert allocator.applied() is None
big = np.ones(16 << 20, np.uint8)
del big  # freeing a mapped 16 MB block raises glibc's own threshold to 16 MB
blocks = [np.ones(2 << 20, np.uint8) for _ in range(40)]
if sys.argv[2] == "pin":  # a heap block after them, still in use (as in a run)
    pin = np.ones(300 << 10, np.uint8)
held = _status_bytes("VmRSS")
del blocks
freed = held - _status_bytes("VmRSS")
faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
again = [np.ones(2 << 20, np.uint8) for _ in range(40)]  # a second step's arrays
print(freed, resource.getrusage(resource.RUSAGE_SELF).ru_minflt - faults)
"""


def _run(mode: str, pin: bool) -> tuple[int, int]:
    """``(bytes given back by freeing 80 MB, page faults of allocating them again)``."""
    src = str(Path(mpsflow.__file__).resolve().parents[1])
    env = {**os.environ, "PYTHONPATH": src + os.pathsep + os.environ.get("PYTHONPATH", "")}
    for key in ("MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_", "MALLOC_TOP_PAD_"):
        env.pop(key, None)
    cmd = [sys.executable, "-c", SCRIPT, mode, "pin" if pin else "top"]
    out = subprocess.run(cmd, env=env, check=True, capture_output=True, text=True).stdout
    freed, faults = out.split()[-2:]
    return int(freed), int(faults)


@glibc
def test_return_gives_freed_blocks_back_and_keep_reuses_them():
    """40 touched arrays of 2 MB (80 MB, 20,480 pages) are freed after glibc's threshold
    has grown to 16 MB, then allocated and touched again.

    - With a block still in use after them: by default the heap holds them (resident
      memory drops by less than a tenth of the 80 MB); with "return" at least 90 % goes
      back, and touching the new arrays faults at least 90 % of the pages again.
    - At the top of the heap: by default glibc trims most of them (measured 80 %; more
      than half back, and more than half of the pages fault again); with "keep" the
      heap holds them and fewer than 1 % fault.
    """
    total, pages = 40 * (2 << 20), 40 * (2 << 20) // 4096
    freed, _ = _run("default", pin=True)
    assert freed < 0.1 * total
    freed, faults = _run("return", pin=True)
    assert freed >= 0.9 * total and faults >= 0.9 * pages
    freed, faults = _run("default", pin=False)
    assert freed > 0.5 * total and faults > 0.5 * pages
    freed, faults = _run("keep", pin=False)
    assert freed < 0.1 * total and faults < 0.01 * pages


def test_runs_choose_by_their_size_and_undo_it(monkeypatch):
    """Building a Simulation changes nothing; its run keeps freed memory below LARGE_RUN
    particles and gives it back at or above, and restores the setting before it when the
    run ends."""
    from mpsflow import config, simulation

    calls = []

    def setting(name):
        def make():
            calls.append(name)
            allocator._applied = name
            return True
        return make

    monkeypatch.setattr(allocator, "_applied", None)
    monkeypatch.setattr(allocator, "keep_freed_memory", setting("keep"))
    monkeypatch.setattr(allocator, "return_freed_memory", setting("return"))
    monkeypatch.setattr(allocator, "restore",
                        lambda before: calls.append(f"restore {before}") or True)
    definition, params = config.load_case("hydrostatic", {})
    small = simulation.Simulation(params, config.build_setup(definition, params))
    assert small.particles.n < allocator.LARGE_RUN and calls == []
    small.run(end_time=params.start_time)  # no step: only the run's scope
    assert calls == ["keep", "restore None"]
    monkeypatch.setattr(allocator, "LARGE_RUN", small.particles.n)
    monkeypatch.setattr(allocator, "_applied", "keep")  # as inside an enclosing run
    simulation.Simulation(params, config.build_setup(definition, params)).run(
        end_time=params.start_time)
    assert calls == ["keep", "restore None", "return", "restore keep"]


@glibc
def test_after_a_run_freed_memory_goes_back_again():
    """Inside the scope of a small run the heap keeps freed blocks; after it glibc's
    initial thresholds are back, so blocks freed at the top of the heap are trimmed (and
    fault again), as by default."""
    total, pages = 40 * (2 << 20), 40 * (2 << 20) // 4096
    freed, faults = _run("scoped", pin=False)
    assert freed > 0.5 * total and faults > 0.5 * pages
