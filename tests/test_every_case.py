"""Every built-in case builds and runs two steps, at a coarse resolution.

The cases come from the registry (``mpsflow cases``), so a new case is covered as soon as
it is registered; ``COARSE`` only makes the known ones cheap (a few seconds each once the
kernels are compiled).
"""

import numpy as np
import pytest

from mpsflow import config
from mpsflow.cases import all_cases
from mpsflow.particles import FLUID
from mpsflow.simulation import Simulation

# spacings that the cases' geometry checks accept (whole numbers of cells)
COARSE = {
    "couette": {},
    "poiseuille": {},
    "dam-break": {"particle_distance": 0.05},
    "dam-break-3d": {},
    "dam-break-lobovsky": {"particle_distance": 0.035},
    "hydrostatic": {"particle_distance": 0.02},
    "jet": {"particle_distance": 0.02},
    "jet-long": {"particle_distance": 0.02},
}

CASES = [c.name for c in all_cases()]


def test_the_coarse_settings_name_registered_cases():
    assert set(COARSE) <= set(CASES)


@pytest.mark.parametrize("name", CASES)
def test_case_builds_and_runs_two_steps(name):
    case, params = config.load_case(name, dict(COARSE.get(name, {})))
    setup = config.build_setup(case, params)
    built = setup.particles.counts()
    kinds = setup.particles.kind.copy()
    sim = Simulation(params, setup)
    t0 = sim.time
    dts = [sim.advance(params.end_time).dt for _ in range(2)]
    p = sim.particles

    assert sim.state.step == 2 and all(dt > 0.0 for dt in dts)
    assert sim.time == pytest.approx(t0 + dts[0] + dts[1], rel=1e-12, abs=0.0)
    assert p.n == sum(built.values()) and np.array_equal(p.kind, kinds)
    assert p.counts() == built == sim.summary()["particles_by_kind"]
    for array in (p.pos, p.vel, p.pressure, p.number_density):
        assert np.all(np.isfinite(array))
    fluid = p.kind == FLUID
    assert fluid.any() and np.all(p.number_density[fluid] > 0.0)
    notes = setup.notes
    if "fluid_pipe" in notes:  # the jet counts its fluid by where it starts
        assert notes["fluid_pipe"] + notes["fluid_tank"] == built["fluid"]
