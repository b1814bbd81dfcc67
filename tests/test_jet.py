"""The plane-jet case: geometry, driving, bookkeeping, a reduced run and the report."""

import argparse
import json

import numpy as np
import pytest

from mpsflow.cases import get_case, jet
from mpsflow.cases.jet.statistics import read_table
from mpsflow.config import load_case
from mpsflow.geometry import support_layers
from mpsflow.particles import DUMMY, FLUID, WALL
from mpsflow.simulation import Simulation

# A small tank (8 b0 square) and a 3 s run with a coarse nozzle (b0 = 3 d0, 6 rows across
# the pipe): the jet is established at x/b0 = 2.5 after about 2 s.
REDUCED = {
    "end_time": 3.0, "output_interval": 0.5, "dt_max": 0.0075,
    "jet": {"b0": 0.03, "tank_length": 0.24, "tank_height": 0.24, "pipe_length": 0.7,
            "ramp_time": 0.25, "window_start": 2.0, "window_end": 3.0, "block_length": 0.25,
            "stations": [2.5, 5.0], "probe_stations": [2.5], "growth_fit": [2.5, 5.0],
            "bookkeeping_every": 5},
}


def test_paper_geometry_counts_and_tags():
    p = jet.JetParameters()
    setup = jet.build(p)
    part = setup.particles
    fluid = part.kind == FLUID
    assert np.count_nonzero(fluid & (part.tag == 1)) == 1600
    assert np.count_nonzero(fluid & (part.tag == 0)) == 6800
    assert np.count_nonzero(part.kind != FLUID) == 3184  # the paper's wall count
    assert part.n == 11584
    assert np.all(part.pos[fluid & (part.tag == 1), 0] < 0)
    assert np.all(part.pos[fluid & (part.tag == 0), 0] > 0)
    notes = setup.notes
    assert notes["fluid_pipe"] == 1600 and notes["fluid_tank"] == 6800
    assert notes["wall"] + notes["dummy"] == 3184
    piston = part.group == jet.PISTON_GROUP
    far = part.group == jet.FAR_WALL_GROUP
    assert np.all(part.pos[piston, 0] < -2.0) and np.all(part.pos[far, 0] > 1.0)
    assert set(np.unique(part.kind[piston])) == {WALL, DUMMY}


def test_walls_close_the_tank_and_cover_the_far_wall_travel():
    """Every cell within the largest radius of where fluid may be until the end (the fluid
    and the strip the far wall retreats from) holds a particle, or lies in the strip the
    far wall itself moves through."""
    p = jet.JetParameters(particle_distance=0.02, end_time=8.5)
    setup = jet.build(p)
    d0 = p.particle_distance
    cells = {tuple(c) for c in np.floor(setup.particles.pos / d0).astype(int).tolist()}
    travel = int(np.ceil(jet.far_wall_speed_ratio(p) * jet.piston_travel(p.end_time, p) / d0))
    n_t = round(p.jet.tank_length / d0)
    n_h = round(p.jet.tank_height / d0)
    reach = support_layers(p)
    fluid = np.floor(setup.particles.pos[setup.particles.kind == FLUID] / d0).astype(int)
    wet = {tuple(c) for c in fluid.tolist()}
    wet |= {(i, j) for i in range(n_t, n_t + travel) for j in range(n_h)}
    strip = {(i, j) for i in range(n_t, n_t + travel + reach) for j in range(n_h)}
    for i, j in wet:
        for di in range(-reach, reach + 1):
            for dj in range(-reach, reach + 1):
                c = (i + di, j + dj)
                assert c in cells or c in wet or c in strip, f"hole in the walls at cell {c}"


def test_far_wall_keeps_the_volume_and_the_ramp_reaches_U0():
    p = jet.JetParameters()
    j = p.jet
    for t in (0.0, 0.1, 0.25, 0.5, 3.0):
        far = jet.far_wall_speed_ratio(p) * jet.piston_travel(t, p)
        piston = jet.piston_travel(t, p)
        assert far * j.tank_height == pytest.approx(piston * 2 * j.b0, abs=1e-15)
    assert jet.jet_velocity(0.0, p) == 0.0
    assert jet.jet_velocity(j.ramp_time, p) == pytest.approx(j.U0)
    assert jet.jet_velocity(0.5 * j.ramp_time, p) == pytest.approx(0.5 * j.U0)


def test_parameters_are_overridable_and_checked():
    case, params = load_case("jet", ["jet.U0=0.1", "jet.ramp_time=0.2", "jet.stations=[5.0]",
                                     "jet.window_start=1.0", "jet.window_end=2.0"])
    assert params.jet.U0 == 0.1 and params.jet.stations == [5.0]
    assert params.gravity == [0.0, 0.0] and params.turbulence == "sps"
    with pytest.raises(ValueError, match="pipe_length must be at least"):
        jet.build(jet.JetParameters(end_time=12.0))
    with pytest.raises(ValueError, match="whole number"):
        jet.build(jet.JetParameters(jet={"b0": 0.035}))
    with pytest.raises(ValueError, match="window_end"):
        jet.JetParameters(jet={"window_start": 3.0, "window_end": 2.0})
    assert get_case("jet-long").parameters().jet.window_end \
        - get_case("jet-long").parameters().jet.window_start == pytest.approx(10.0)
    jet.build(get_case("jet-long").parameters())


@pytest.fixture(scope="module")
def reduced_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("jet")
    p = jet.JetParameters(**REDUCED)
    sim = Simulation(p, jet.build(p), out)
    summary = sim.run()
    return out, p, summary


def test_reduced_run_bookkeeping(reduced_run):
    out, p, summary = reduced_run
    book = read_table(out / "jet_bookkeeping.csv")
    n_fluid = summary["particles_by_kind"]["fluid"]
    assert summary["lost_particles"] == 0
    assert np.all(book["fluid_escaped"] == 0)
    assert np.all(book["fluid_inside"] == n_fluid)
    # the walls keep the enclosed volume; the particles inside fill it
    container = book["container_volume_m2"]
    assert np.all(np.abs(container / container[0] - 1) < 1e-3)
    assert np.all(np.abs(book["particle_volume_m2"] / container - 1) < 0.01)
    # compression: pipe and tank hold their share within 5 %; the number-density volume
    # (which also falls with disorder) within 5 %
    assert np.all(np.abs(book["pipe_fill"] - 1) < 0.05)
    assert np.all(np.abs(book["tank_fill"] - 1) < 0.05)
    nd = book["number_density_volume_m2"]
    assert np.all(np.abs(nd / nd[0] - 1) < 0.05)
    # the particles in the last two rows of the pipe: mean velocity and volume flux (the
    # bulk velocity through the exit, from the snapshots, is checked with the report)
    after = book["time_s"] >= p.jet.ramp_time + 0.5
    print(f"\nreduced jet exit: mean u {book['exit_velocity_m_s'][after].mean():.4f} m/s, "
          f"flux velocity {book['exit_flux_velocity_m_s'][after].mean():.4f} m/s")
    assert book["exit_velocity_m_s"][after].mean() == pytest.approx(p.jet.U0, rel=0.10)
    assert book["exit_flux_velocity_m_s"][after].mean() == pytest.approx(p.jet.U0, rel=0.10)


def test_reduced_run_centreline_at_2_5(reduced_run):
    out, p, _ = reduced_run
    # the acceptance: the established jet's centreline velocity at x/b0 = 2.5 within
    # 10 % of U0 (the potential core reaches beyond x/b0 = 5 in the paper's run)
    stats = json.loads((out / "jet_statistics.json").read_text())
    print(f"\nreduced jet: u_m/U0 at x/b0 = 2.5: {stats['stations']['2.5']['u_m_U0']:.3f}, "
          f"at 5: {stats['stations']['5']['u_m_U0']:.3f}")
    assert stats["samples"] > 0
    assert stats["stations"]["2.5"]["u_m_U0"] == pytest.approx(1.0, abs=0.10)
    profiles = read_table(out / "jet_profiles.csv")
    assert set(np.unique(profiles["station"])) == {2.5, 5.0}
    probes = read_table(out / "jet_probes.csv")
    assert probes["time_s"].size == _steps(out)


def _steps(out):
    return json.loads((out / "summary.json").read_text())["steps"]


def test_report_writes_figures_and_metrics(reduced_run, tmp_path):
    from mpsflow.cases.jet import report

    out, p, _ = reduced_run
    parser = argparse.ArgumentParser()
    report.add_arguments(parser)
    args = parser.parse_args([str(out), "--out", str(tmp_path / "r"), "--times", "0", "1",
                              "3", "--no-animation"])
    assert report.main(args) == 0
    metrics = json.loads((tmp_path / "r" / "metrics.json").read_text())
    for name in ("snapshots.png", "profiles.png", "sps_intensity.png", "centreline.png",
                 "flapping.png", "convergence.png"):
        assert (tmp_path / "r" / name).is_file()
        assert name in metrics["figures"]
    assert metrics["bookkeeping"]["fluid_escaped_max"] == 0
    assert metrics["bookkeeping"]["bulk_exit_velocity_U0"] == pytest.approx(1.0, abs=0.05)
    assert metrics["stations"]["2.5"]["u_m_U0"] > 0.5
    assert set(metrics["snapshots"]) == {"0", "1", "3"}
    assert metrics["snapshots"]["0"]["particles"] == 0


def test_report_rejects_a_folder_that_is_not_jet_output(tmp_path, capsys):
    from mpsflow.cases.jet import report

    parser = argparse.ArgumentParser()
    report.add_arguments(parser)
    assert report.main(parser.parse_args([str(tmp_path / "nothing")])) == 2
    err = capsys.readouterr().err
    assert err.startswith("mpsflow: error: ") and err.count("\n") == 1
    (tmp_path / "empty").mkdir()
    assert report.main(parser.parse_args([str(tmp_path / "empty")])) == 2
    assert "not an mpsflow output folder" in capsys.readouterr().err


def test_recorder_state_survives_a_restart(tmp_path):
    p = jet.JetParameters(**{**REDUCED, "end_time": 0.3,
                             "jet": {**REDUCED["jet"], "window_start": 0.1,
                                     "window_end": 0.3, "block_length": 0.1}})
    a = Simulation(p, jet.build(p), None)
    a.run(end_time=0.15)
    state = {i: r.state_dict() for i, r in enumerate(a.recorders)}
    b = Simulation(p, jet.build(p), None)
    arrays, scalars = a.checkpoint_data()
    b.restore(arrays, scalars)
    b._start()
    for i, r in enumerate(b.recorders):
        for k, v in state[i].items():
            assert np.array_equal(np.asarray(r.state_dict()[k]), np.asarray(v))
    a.run()
    b.run()
    assert np.array_equal(a.particles.pos, b.particles.pos)
    assert np.array_equal(a.recorders[0].grid.sums, b.recorders[0].grid.sums)
