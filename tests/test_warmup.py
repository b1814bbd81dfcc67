"""Compiling the kernels: the notice before a run that compiles, the compile time in the
summary, and ``mpsflow warmup``."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numba
import numpy as np

from mpsflow import cli, warmup
from mpsflow.cases import all_cases, get_case
from mpsflow.simulation import Simulation

D0 = 0.0146  # a dam break of a few hundred particles


def small_dam_break(out=None, end_time=0.01):
    case = get_case("dam-break")
    params = case.parameters(particle_distance=D0, end_time=end_time)
    return Simulation(params, case.build(params), out)


def test_an_empty_cache_is_cold_and_a_used_one_is_not(tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "empty"))
    code = "from mpsflow.warmup import cache_is_cold; print(cache_is_cold())"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, check=True).stdout
    assert out.strip() == "True"
    small_dam_break().run()  # every core kernel is now compiled and cached
    assert warmup.cache_is_cold() is False


def test_a_run_that_will_compile_says_so_in_one_line(monkeypatch, capsys):
    monkeypatch.setattr(warmup, "cache_is_cold", lambda: True)
    cli.say_if_compiling(quiet=False)
    err = capsys.readouterr().err
    assert err == ("mpsflow: compiling kernels, first run only: about a minute"
                   " ('mpsflow warmup' does it ahead)\n")
    cli.say_if_compiling(quiet=True)
    monkeypatch.setattr(warmup, "cache_is_cold", lambda: False)
    cli.say_if_compiling(quiet=False)
    assert capsys.readouterr().err == ""


def test_the_time_spent_compiling_is_in_the_summary(tmp_path):
    """Compiling is timed through numba's compile events, loading from the cache is not:
    a second run of a case compiles nothing (0 s), one that calls a fresh, never cached
    kernel (from a callback) spends time compiling it."""

    @numba.njit(cache=False)
    def fresh(x):
        return x.sum() + 1.0

    small_dam_break().run()  # the case's kernels are compiled (or loaded) now
    for name, callbacks in (("again", []), ("fresh", [lambda s, info: fresh(np.ones(3))])):
        sim = small_dam_break(tmp_path / name)
        sim.callbacks += callbacks
        sim.run()
    again = json.loads((tmp_path / "again" / "summary.json").read_text())
    with_fresh = json.loads((tmp_path / "fresh" / "summary.json").read_text())
    assert again["compile_seconds"] == 0.0
    assert with_fresh["compile_seconds"] > 0.0


def test_warmup_runs_each_case_two_steps():
    result = warmup.warmup({"dam-break": {"particle_distance": D0}})
    assert result["cases"] == ["dam-break"]
    assert 0.0 <= result["compile_seconds"] <= result["wall_seconds"]
    # every built-in case has its coarse set-up (jet-long is the jet's geometry, longer)
    assert set(warmup.COARSE) | {"jet-long"} == {c.name for c in all_cases()}
