"""Exact restart: a resumed run ends with the same particles as an uninterrupted one.

Bit for bit on one thread and with the default multi-threaded kernels alike: every
kernel loop writes per particle (no cross-thread reductions), the multigrid hierarchy is
built with a seeded generator, and after every checkpoint the neighbour list and the
preconditioner are rebuilt in the running simulation exactly as a resumed one builds them.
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
