"""Exact restart: a resumed run ends with the same particles as an uninterrupted one.

Bit for bit on one thread and with the default multi-threaded kernels alike: every
kernel loop writes per particle (no cross-thread reductions), the multigrid hierarchy is
built with a seeded generator, and a checkpoint holds the caches that decide the next
steps' bits: the positions the neighbour list was built from and the multigrid transfer
operators with their age (mpsflow.restart).
"""

import numpy as np
import piston_case
import pytest

from mpsflow.cases import get_case
from mpsflow.io.checkpoint import latest_checkpoint, load_checkpoint
from mpsflow.simulation import Simulation, resume

STATE = ("pos", "vel", "pressure", "number_density", "free_surface")


@pytest.fixture(autouse=True)
def piston():
    with piston_case.registered():
        yield


def run_pair(tmp_path, name, overrides, stop_at):
    case = get_case(name)
    params = case.parameters(**overrides)
    full = Simulation(params, case.build(params), tmp_path / "full")
    full.run()
    part = Simulation(params, case.build(params), tmp_path / "part")
    part.run(end_time=stop_at)
    resumed = resume(tmp_path / "part")
    resumed_time = resumed.time
    resumed.run()
    return full, resumed, resumed_time


@pytest.mark.parametrize("name,overrides,stop_at", [
    ("dam-break", dict(particle_distance=0.146 / 12, end_time=0.06, output_interval=0.02,
                       output={"checkpoint_interval": 0.025}), 0.035),
    ("test-piston", dict(end_time=0.05, output={"checkpoint_steps": 5}), 0.03),
])
def test_resumed_run_is_bit_identical(tmp_path, name, overrides, stop_at):
    full, resumed, resumed_time = run_pair(tmp_path, name, overrides, stop_at)
    assert 0.0 < resumed_time < stop_at  # it really restarted from an earlier checkpoint
    assert resumed.state.step == full.state.step
    assert resumed.time == full.time
    for key in STATE:
        assert np.array_equal(getattr(resumed.particles, key), getattr(full.particles, key)), key
    # the outputs after the restart are the same files, and the summaries agree
    assert resumed.output_count == full.output_count
    if name == "test-piston":
        # the piston front moved by the integral of its ramped speed, 0.05 (0.05 - 0.01) m
        piston = full.particles.group == 1
        assert full.particles.pos[piston, 0].max() + 0.005 == pytest.approx(0.002, rel=1e-9)
    assert resumed.summary()["solver_iterations_mean"] == full.summary()["solver_iterations_mean"]
    # the energy budget goes on where it stopped: the same file, row for row
    assert resumed.summary()["energy"] == full.summary()["energy"]
    assert (tmp_path / "part" / "energy.csv").read_text() == \
        (tmp_path / "full" / "energy.csv").read_text()
    last_full = load_checkpoint(latest_checkpoint(tmp_path / "full"))
    last_resumed = load_checkpoint(latest_checkpoint(tmp_path / "part"))
    for key, value in last_full.arrays.items():
        if key.startswith("particles."):
            assert np.array_equal(value, last_resumed.arrays[key]), key


def test_thread_count_does_not_change_results():
    """Every kernel writes per particle (no cross-thread sums), so 1 and 2 threads agree."""
    case = get_case("dam-break")
    positions = []
    for threads in (1, 2):
        params = case.parameters(particle_distance=0.0146, end_time=0.03, threads=threads)
        sim = Simulation(params, case.build(params))
        sim.run()
        positions.append(sim.particles.pos.copy())
    assert np.array_equal(positions[0], positions[1])


def test_resume_with_a_later_end_time_extends_the_run(tmp_path, capsys):
    """``mpsflow run --resume DIR --end-time T`` past the run's end goes on to T and ends
    with the particles of a run straight to T, to the bit (the checkpoint at the old end
    holds the neighbour list's and the preconditioner's state); the new end is in
    parameters.json and in the checkpoints."""
    import json

    from mpsflow.cli import main

    common = ["dam-break", "--quiet", "--set", "particle_distance=0.0146",
              "--set", "output_interval=0.01"]
    assert main(["run", *common, "--end-time", "0.05", "--out", str(tmp_path / "a")]) == 0
    assert main(["run", "--resume", str(tmp_path / "a"), "--end-time", "0.1", "--quiet"]) == 0
    assert main(["run", *common, "--end-time", "0.1", "--out", str(tmp_path / "b")]) == 0
    a = load_checkpoint(latest_checkpoint(tmp_path / "a"))
    b = load_checkpoint(latest_checkpoint(tmp_path / "b"))
    assert a.scalars["time"] == b.scalars["time"] == 0.1
    assert a.scalars["step"] == b.scalars["step"]
    for key, value in b.arrays.items():
        if key.startswith(("particles.", "state.")):
            assert np.array_equal(value, a.arrays[key]), key
    assert a.parameters["end_time"] == 0.1
    params = json.loads((tmp_path / "a" / "parameters.json").read_text())["parameters"]
    assert params["end_time"] == 0.1
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert summary["time"] == 0.1 and summary["steps"] == b.scalars["step"]
    capsys.readouterr()
    # an end before the checkpoint's time is refused with one line
    assert main(["run", "--resume", str(tmp_path / "a"), "--end-time", "0.05"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "is at t = 0.1 s; give a later end time" in err


def test_resume_from_a_signal_checkpoint_is_bit_identical(tmp_path):
    """A checkpoint written between scheduled ones (as on SIGINT) resumes exactly too."""
    case = get_case("dam-break")
    params = case.parameters(particle_distance=0.0146, end_time=0.06, output_interval=0.02)
    full = Simulation(params, case.build(params), tmp_path / "full")
    full.run()
    part = Simulation(params, case.build(params), tmp_path / "part")
    part.run(end_time=0.031)  # stops at the first step past 0.031, between outputs
    part.write_checkpoint()
    resumed = resume(tmp_path / "part")
    assert 0.031 <= resumed.time < 0.04
    resumed.run()
    assert resumed.state.step == full.state.step
    for key in STATE:
        assert np.array_equal(getattr(resumed.particles, key), getattr(full.particles, key)), key
