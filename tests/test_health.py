"""Numerical health checks: each failure provoked, with its message, exit code and checkpoint."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mpsflow.cases import get_case
from mpsflow.cli import main
from mpsflow.health import WarningLog
from mpsflow.io.checkpoint import latest_checkpoint, load_checkpoint
from mpsflow.io.reader import read_vtu
from mpsflow.simulation import Simulation, SimulationError, resume

D0 = 0.0146  # 10 particles across the dam-break column: a few hundred particles


def stop_line(err: str) -> str:
    """The one line a stopped run prints (warnings before it are their own lines)."""
    lines = [line for line in err.splitlines() if not line.startswith("mpsflow: warning:")]
    assert len(lines) == 1, err
    assert lines[0].startswith("mpsflow: run stopped by a health check at step ")
    return lines[0]


def assert_resumable_healthy_checkpoint(out, line):
    """The checkpoint a stop leaves is the last healthy output's; it resumes."""
    ck = load_checkpoint(latest_checkpoint(out))
    assert str(ck.path) in line
    assert f"(t = {float(ck.scalars['time']):.6g} s)" in line
    failed = sorted(out.glob("failed_*.vtu"))
    assert len(failed) == 1 and str(failed[0]) in line
    _, arrays, field = read_vtu(failed[0])
    assert int(field["step"]) > int(ck.scalars["step"])  # the state at the stop, later
    sim = resume(out)
    assert sim.time == float(ck.scalars["time"]) and sim.state.step == ck.scalars["step"]


@pytest.mark.parametrize("sets,words", [
    # a fixed step about 30 times the stable one: the Courant number passes 1 by t ~ 0.1 s
    (["dt=0.02", "end_time=0.3"], ["Courant number", "above 1 (step", "fixed dt = 0.02 s"]),
    # one CG iteration cannot reach a relative residual of 1e-6
    (["solver.max_iterations=1"], ["pressure solve not converged in 1 iterations"]),
])
def test_health_check_stops_run_with_message_and_checkpoint(tmp_path, capsys, sets, words):
    out = tmp_path / "run"
    args = ["run", "dam-break", "--quiet", "--out", str(out), "--set", f"particle_distance={D0}",
            "--set", "end_time=0.05"]
    for s in sets:
        args += ["--set", s]
    code = main(args)
    err = capsys.readouterr().err
    assert code == 3
    line = stop_line(err)
    for w in words:
        assert w in line
    assert "Traceback" not in err
    assert_resumable_healthy_checkpoint(out, line)


# The 1999 gradient without its close-pair repulsion (scheme.gradient.kind = "paper",
# collision off) is unstable in the dam break: at this resolution the fastest fluid
# particle goes from 3 m/s at step 43 to 14 m/s at step 48 and 57 m/s at step 62,
# against sqrt(2 g H) = 4.5 m/s for the 1.02 m high domain box.
RUNAWAY = {"particle_distance": D0, "end_time": 0.3,
           "scheme": {"gradient": {"kind": "paper"}, "collision": {"kind": "none"}}}
RUNAWAY_SET = {"particle_distance": D0, "end_time": 0.3, "scheme.gradient.kind": "paper",
               "scheme.collision.kind": "none"}


def test_runaway_stops_within_a_few_steps_with_one_line(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["run", "dam-break", "--quiet", "--out", str(out)]
    for key, value in RUNAWAY_SET.items():
        args += ["--set", f"{key}={json.dumps(value)}"]
    assert main(args) == 3
    line = stop_line(capsys.readouterr().err)
    assert ": runaway: fluid speed " in line and "likely cause" in line
    assert_resumable_healthy_checkpoint(out, line)


def test_runaway_is_caught_soon_after_it_starts():
    """From the first step with fluid faster than the reference speed (what the case can
    produce, k = 1) to the stop at k = 3: a handful of steps (5 measured), not the
    hundreds a crawling run would take; 10 allows for another machine's rounding."""
    case = get_case("dam-break")
    params = case.parameters(**RUNAWAY)
    sim = Simulation(params, case.build(params), None)
    first = []

    def watch(s, info):
        f = s.state.fluid
        if not first and np.sqrt((s.particles.vel[f] ** 2).sum(axis=1)).max() > \
                s.health.reference_speed:
            first.append(s.state.step)

    sim.callbacks.append(watch)
    with pytest.raises(SimulationError, match="runaway"):
        sim.run()
    assert first, "the run stopped before any fluid passed the reference speed"
    assert 0 <= sim.state.step - first[0] <= 10
    lo, hi = sim.bounds  # sqrt(2 g H), H the height of the domain box; no walls move
    assert sim.health.reference_speed == pytest.approx(np.sqrt(2 * 9.81 * (hi[-1] - lo[-1])),
                                                       rel=1e-12)


def test_no_runaway_in_a_healthy_dam_break():
    """The default dam break to its impact at the far wall (t = 0.4 s) stays below the
    runaway limit, and its step never collapses."""
    case = get_case("dam-break")
    params = case.parameters(particle_distance=D0, end_time=0.4)
    sim = Simulation(params, case.build(params), None)
    sim.run()
    assert sim.stats.warnings == 0


def flying_particle(tmp_path, **overrides):
    """A dam break with one particle thrown sideways at 100 m/s and a fixed 1 ms step."""
    case = get_case("dam-break")
    params = case.parameters(particle_distance=D0, end_time=0.004, dt=0.001,
                             health={"courant": "warn", **overrides})
    setup = case.build(params)
    setup.particles.vel[5] = [100.0, 0.0]
    return Simulation(params, setup, tmp_path / "run")  # 4 steps; one particle leaves


def test_more_lost_than_allowed_stops(tmp_path):
    sim = flying_particle(tmp_path, lost_fraction=0.0)
    with pytest.raises(SimulationError, match=r"1 fluid particle\(s\) left the domain box"):
        sim.run()
    assert latest_checkpoint(tmp_path / "run") is not None


def test_a_splash_particle_warns_once_is_frozen_and_counted(tmp_path, capsys):
    sim = flying_particle(tmp_path, courant="warn")
    seen = {}

    def at_loss(s, info):
        if s.lost.any() and not seen:
            seen["pos"] = s.particles.pos[s.lost].copy()

    sim.callbacks.append(at_loss)
    sim.run()  # 1 of 336 fluid particles is below the default lost_fraction (1 %)
    err = capsys.readouterr().err
    lost_lines = [line for line in err.splitlines() if "left the domain box" in line]
    assert len(lost_lines) == 1 and lost_lines[0].startswith("mpsflow: warning: step ")
    assert "RuntimeWarning" not in err and ".py" not in err
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["lost_particles"] == 1
    # frozen where it left: no velocity, not moved since, no longer fluid, flagged
    (i,) = np.flatnonzero(sim.lost)
    assert np.array_equal(sim.particles.vel[i], np.zeros(2))
    assert np.array_equal(sim.particles.pos[[i]], seen["pos"])
    assert not sim.state.fluid[i]
    _, arrays, _ = read_vtu(sorted((tmp_path / "run").glob("particles_*.vtu"))[-1])
    assert arrays["lost"][i] == 1 and arrays["lost"].sum() == 1


def test_non_finite_values_are_caught(tmp_path):
    case = get_case("dam-break")
    params = case.parameters(particle_distance=D0, end_time=0.05)
    setup = case.build(params)
    setup.particles.vel[5] = [np.nan, 0.0]
    sim = Simulation(params, setup, tmp_path / "nan")
    with pytest.raises(SimulationError, match=r"step 0, t = 0 s: non-finite velocity at "
                                              r"particle 5"):
        sim.run()
    assert latest_checkpoint(tmp_path / "nan") is not None


def test_warnings_are_one_line_per_kind_and_output_interval():
    lines = []

    class Stream:
        def write(self, text):
            lines.extend(t for t in text.splitlines() if t)

        def flush(self):
            pass

    log = WarningLog(Stream())
    for k in range(5):
        log.warn("courant", f"courant {k}", time=0.1 * k)
    log.warn("solver", "solver 0", time=0.45)
    assert lines == ["mpsflow: warning: courant 0", "mpsflow: warning: solver 0"]
    log.new_interval()
    log.warn("courant", "courant 5", time=0.5)
    assert lines[-1] == "mpsflow: warning: courant 5 (4 more since t = 0.1 s)"
    log.warn("courant", "courant 6", time=0.6)
    log.flush()
    assert lines[-1] == "mpsflow: warning: 1 more courant warning(s) since t = 0.6 s"
    assert log.count == 8 and len(lines) == 4


def test_a_case_without_a_speed_scale_has_no_speed_check():
    """No gravity, no moving wall or inflow and fluid at rest: the reference speed is 0,
    and round-off velocities must not count as a runaway."""
    from types import SimpleNamespace

    from mpsflow.health import HealthMonitor
    from mpsflow.params import HealthParameters

    h = HealthMonitor(HealthParameters(), d0=0.01, fixed_dt=None, tolerance=1e-6,
                      bounds=(np.zeros(2), np.ones(2)), gravity=np.zeros(2),
                      initial_speed=0.0, case_speed=None, n_fluid=3)
    p = SimpleNamespace(vel=np.full((3, 2), 1e-15), pos=np.full((3, 2), 0.5),
                        group=np.full(3, -1))
    assert h.reference_speed == 0.0
    assert h.check_runaway(p, np.ones(3, bool), None) is None
    h.drive(0.1)  # a wall starts moving: the check is back
    p.vel[1] = [1.0, 0.0]
    assert h.check_runaway(p, np.ones(3, bool), None).kind == "runaway"
