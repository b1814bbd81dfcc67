"""The mechanical energy budget (mpsflow.analysis.energy): its bookkeeping against exact
sums, a still tank whose energy must not grow, and the dam break's loss before impact."""

import json

import numpy as np
import pytest

from mpsflow import cli
from mpsflow.cases import get_case
from mpsflow.simulation import Simulation

G = 9.81
RHO = 1000.0
L = 0.146  # the Koshizuka & Oka column width (m)


def budget(case: str, end_time: float, **overrides) -> tuple[Simulation, dict]:
    c = get_case(case)
    p = c.parameters(end_time=end_time, output_interval=end_time / 10, threads=1,
                     **overrides)
    sim = Simulation(p, c.build(p))
    sim.run()
    energy = next(r for r in sim.recorders if hasattr(r, "summary_items"))
    return sim, energy.data()


def test_the_scale_is_the_columns_potential_energy_above_its_lowest_row():
    # the dam-break column L x 2L on a lattice at cell centres (y = (k + 1/2) d0):
    # sum m g (y - d0/2) = rho g L (2L) (L - d0/2), exactly
    d0 = L / 10
    sim, data = budget("dam-break", 0.002, particle_distance=d0)
    scale = sim.summary()["energy"]["potential_scale_J"]
    assert scale == pytest.approx(RHO * G * L * 2 * L * (L - d0 / 2), rel=1e-12)
    assert data["time_s"][0] == 0.0 and data["mechanical_J"][0] == 0.0


def test_the_budget_adds_up_to_the_particles_energies():
    sim, data = budget("dam-break", 0.05, particle_distance=L / 10)
    fluid = sim.state.fluid
    m = RHO * (L / 10) ** 2
    kinetic = 0.5 * m * np.sum(sim.particles.vel[fluid] ** 2)
    e = sim.summary()["energy"]
    assert e["kinetic_J"] == pytest.approx(kinetic, rel=1e-12)
    assert e["other_J"] == pytest.approx(e["mechanical_J"] - e["viscous_J"], rel=1e-12)
    # the column has started to fall: it has given potential energy, and nearly all of
    # it is kinetic energy (the rest is the scheme's loss, below)
    assert e["potential_J"] < -0.01 * e["potential_scale_J"]
    assert data["kinetic_J"][-1] > 0.5 * -data["potential_J"][-1]


def test_still_water_energy_does_not_grow():
    # the hydrostatic tank with the remedy of docs/model.md section 5 (stabilized-mixed,
    # dt_max = 1 ms), 1 s: a tank at rest can only lose energy; measured: at most -8e-6
    # of the scale after the start, lowest -1.0e-4 (the lattice settling by a fraction
    # of a micrometre); the case's scheme at the same step: at most -1e-6
    for scheme in ("stabilized-mixed", "consistent"):
        sim, data = budget("hydrostatic", 1.0, scheme=scheme, dt_max=1e-3)
        scale = sim.summary()["energy"]["potential_scale_J"]
        assert np.max(data["mechanical_J"][1:]) <= 1e-6 * scale, scheme
        assert np.min(data["mechanical_J"]) > -1e-3 * scale, scheme


@pytest.mark.xfail(strict=True, reason="at the adaptive step (6.4 ms) the case's scheme "
                   "(consistent) lets the tank expand at the start: +0.26 % of the scale "
                   "within 1 s, 0.4 % by 10 s and no more (the column 0.24 % taller at "
                   "1 s); at dt <= 1 ms it does not")
def test_still_water_energy_does_not_grow_at_the_adaptive_step():
    sim, data = budget("hydrostatic", 1.0)
    scale = sim.summary()["energy"]["potential_scale_J"]
    assert np.max(data["mechanical_J"][1:]) <= 1e-4 * scale


def test_the_1999_scheme_gains_energy_in_still_water():
    # the paper's scheme in the same tank at dt <= 1 ms (at the adaptive step it blows
    # up): the buckling of docs/model.md section 4 makes mechanical energy from nothing
    # (measured: up to +2.6 % of the scale within 1 s, against at most -8e-6 with the
    # remedy of section 5)
    sim, data = budget("hydrostatic", 1.0, scheme="gotoh-1999", dt_max=1e-3)
    scale = sim.summary()["energy"]["potential_scale_J"]
    assert np.max(data["mechanical_J"]) > 1e-3 * scale


@pytest.mark.xfail(strict=True, reason="the 1999 scheme loses 14 % of the released potential "
                   "energy before the front reaches the far wall (L/10, t = 0.2 s); an "
                   "inviscid collapse keeps it (viscous work 0.01 %)")
def test_the_dam_break_keeps_its_energy_before_impact():
    sim, data = budget("dam-break", 0.2, particle_distance=L / 10)
    e = sim.summary()["energy"]
    released = -e["potential_J"]
    assert abs(e["viscous_J"]) < 1e-3 * released
    assert abs(e["other_J"]) < 0.05 * released


def test_a_run_writes_energy_csv_and_the_summary(tmp_path):
    out = tmp_path / "run"
    assert cli.main(["run", "dam-break", "--quiet", "--out", str(out), "--end-time", "0.01",
                     "--set", "particle_distance=0.0292"]) == 0
    lines = (out / "energy.csv").read_text().splitlines()
    head = [line for line in lines if not line.startswith("#")]
    assert head[0] == "time_s,kinetic_J,potential_J,mechanical_J,viscous_J,other_J"
    last = [float(v) for v in head[-1].split(",")]
    summary = json.loads((out / "summary.json").read_text())
    assert last[0] == pytest.approx(0.01)
    assert last[1] == pytest.approx(summary["energy"]["kinetic_J"], rel=1e-12)
