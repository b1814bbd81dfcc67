"""The ``mpsflow`` command: exit codes, one-line errors, commands, a tiny run, progress."""

import io
import json
import subprocess
import sys
import tomllib
from pathlib import Path
from types import SimpleNamespace

import pytest

import mpsflow
from mpsflow import cli, simulation
from mpsflow.cases import all_cases, get_case
from mpsflow.cli import main
from mpsflow.config import resolve_parameters
from mpsflow.progress import Progress, format_duration

TINY = ["--set", "particle_distance=0.02", "--end-time", "0.02", "--quiet"]


def run_main(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def bad_toml(tmp: Path) -> Path:
    path = tmp / "broken.toml"
    path.write_text('case = "hydrostatic"\nparticle_distance = 0.02\ncfl = = 0.3\n')
    return path


BAD_INPUTS = [
    # (id, argv (TMP is the test's folder), words the error line must contain)
    ("unknown key", ["show", "hydrostatic", "--set", "sps.cz=0.1"], ["'sps.cz'", "unknown"]),
    ("wrong type", ["run", "hydrostatic", "--set", "particle_distance=abc", "--out", "TMP/o"],
     ["'particle_distance'", "'abc'", "number"]),
    ("negative spacing", ["run", "hydrostatic", "--set", "particle_distance=-0.01",
                          "--out", "TMP/o"], ["'particle_distance'", "-0.01", "greater than 0"]),
    ("radius below spacing", ["show", "dam-break", "--set", "scheme.gradient.radius=0.5"],
     ["'scheme.gradient.radius'", "0.5", "greater than 1"]),
    ("cfl above 1", ["run", "hydrostatic", "--set", "cfl=1.5", "--out", "TMP/o"],
     ["'cfl'", "1.5", "less than or equal to 1"]),
    ("end before start", ["run", "hydrostatic", "--set", "start_time=0.5", "--end-time", "0.1",
                          "--out", "TMP/o"], ["end_time", "start_time", "0.1", "0.5"]),
    ("negative end time", ["run", "hydrostatic", "--end-time", "-1", "--out", "TMP/o"],
     ["'end_time'", "-1"]),
    ("toml not valid", ["run", "TMP/broken.toml", "--out", "TMP/o"],
     ["broken.toml:3", "not valid TOML"]),
    ("missing file", ["show", "TMP/missing.toml"], ["missing.toml", "does not exist"]),
    ("unknown case", ["run", "dam-brake", "--out", "TMP/o"],
     ["unknown case 'dam-brake'", "dam-break", "hydrostatic"]),
    ("build rejects", ["run", "dam-break", "--set", "geometry.column_width=1", "--out", "TMP/o"],
     ["geometry.column_width", "geometry.tank_width"]),
    ("not key=value", ["show", "hydrostatic", "--set", "cfl"], ["'cfl'", "key=value"]),
    ("bad option value", ["run", "hydrostatic", "--end-time", "soon"], ["--end-time", "soon"]),
    ("unknown option", ["run", "hydrostatic", "--fast"], ["--fast"]),
    ("unknown command", ["fly"], ["fly"]),
    ("no command", [], ["command is required"]),
]


@pytest.mark.parametrize("argv, words", [b[1:] for b in BAD_INPUTS],
                         ids=[b[0] for b in BAD_INPUTS])
def test_bad_input_is_exit_2_and_one_line(capsys, tmp_path, argv, words):
    bad_toml(tmp_path)
    argv = [a.replace("TMP", str(tmp_path)) for a in argv]
    code, out, err = run_main(capsys, *argv)
    assert code == 2
    assert out == ""
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("mpsflow: error: ")
    for word in words:
        assert word in lines[0], lines[0]
    assert not (tmp_path / "o").exists()  # nothing ran


@pytest.mark.parametrize("argv, words", [
    (["show", "hydrostatic", "--set", "solver.tolerence=1e-8"], ["'solver.tolerence'"]),
    (["run", "TMP/broken.toml", "--out", "TMP/o"], ["broken.toml:3", "not valid TOML"]),
])
def test_bad_input_in_a_subprocess(tmp_path, argv, words):
    bad_toml(tmp_path)
    argv = [a.replace("TMP", str(tmp_path)) for a in argv]
    proc = subprocess.run([sys.executable, "-m", "mpsflow", *argv], capture_output=True,
                          text=True, timeout=60, cwd=tmp_path)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert len(proc.stderr.splitlines()) == 1
    assert proc.stderr.startswith("mpsflow: error: ")
    for word in words:
        assert word in proc.stderr


def test_version_and_help(capsys):
    code, out, _ = run_main(capsys, "--version")
    assert code == 0 and out.strip() == f"mpsflow {mpsflow.__version__}"
    code, out, _ = run_main(capsys, "run", "--help")
    assert code == 0 and "--set" in out and "--resume" in out


def test_cases_lists_every_built_in_case(capsys):
    code, out, _ = run_main(capsys, "cases")
    assert code == 0
    names = [line.split()[0] for line in out.splitlines()]
    assert {"dam-break", "hydrostatic"} <= set(names)
    assert names == [c.name for c in all_cases()]
    assert get_case("hydrostatic").summary in out


def test_init_writes_the_defaults(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, _ = run_main(capsys, "init", "dam-break")
    assert code == 0 and "dam-break.toml" in out
    text = (tmp_path / "dam-break.toml").read_text()
    assert tomllib.loads(text)["case"] == "dam-break"
    assert "# Courant number" in text
    defaults = get_case("dam-break").parameters()
    assert resolve_parameters("dam-break.toml") == defaults
    # no silent overwrite
    code, _, err = run_main(capsys, "init", "dam-break")
    assert code == 2 and "--overwrite" in err
    code, _, _ = run_main(capsys, "init", "hydrostatic", "--out", "dam-break.toml", "--overwrite")
    assert code == 0
    assert resolve_parameters("dam-break.toml").case == "hydrostatic"


def test_show_honours_set(capsys):
    code, out, _ = run_main(capsys, "show", "hydrostatic", "--set", "sps.cs=0.11",
                            "--set", "particle_distance=0.005")
    assert code == 0
    tree = tomllib.loads(out)
    assert tree["sps"]["cs"] == 0.11 and tree["particle_distance"] == 0.005
    assert "# Courant number" not in out  # descriptions only with --comments
    code, out, _ = run_main(capsys, "show", "hydrostatic", "--comments")
    assert code == 0 and "# Smagorinsky constant Cs" in out


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "hydrostatic"
    code = main(["run", "hydrostatic", *TINY, "--out", str(out)])
    return code, out


def test_run_writes_output(tiny_run, capsys):
    code, out = tiny_run
    assert code == 0
    for name in ("particles.pvd", "summary.json", "parameters.json"):
        assert (out / name).is_file(), name
    provenance = json.loads((out / "parameters.json").read_text())
    assert provenance["mpsflow_version"] == mpsflow.__version__
    assert provenance["parameters"]["particle_distance"] == 0.02
    summary = json.loads((out / "summary.json").read_text())
    assert summary["time"] == pytest.approx(0.02) and summary["steps"] > 0


def test_run_refuses_a_used_folder(tiny_run, capsys):
    _, out = tiny_run
    before = sorted(p.name for p in out.iterdir())
    code, stdout, err = run_main(capsys, "run", "hydrostatic", *TINY, "--out", out)
    assert code == 2 and stdout == ""
    assert str(out) in err and "--overwrite" in err and len(err.splitlines()) == 1
    assert sorted(p.name for p in out.iterdir()) == before


def test_run_overwrite_replaces_old_output(tiny_run, capsys):
    _, out = tiny_run
    (out / "particles_000099.vtu").write_text("stale")
    (out / "notes.txt").write_text("mine")
    code, stdout, err = run_main(capsys, "run", "hydrostatic", *TINY, "--out", out,
                                 "--overwrite")
    assert code == 0 and err == ""
    assert not (out / "particles_000099.vtu").exists()
    assert (out / "notes.txt").read_text() == "mine"
    for word in ("steps", "physical time", "wall time", "µs/particle-step",
                 "solver iterations", str(out)):
        assert word in stdout


def test_default_output_folder(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for name in ("hydrostatic", cli.default_case()):
        (tmp_path / "runs" / name).mkdir(parents=True, exist_ok=True)
        (tmp_path / "runs" / name / "x").write_text("")
    code, _, err = run_main(capsys, "run", "hydrostatic")
    assert code == 2 and str(Path("runs") / "hydrostatic") in err
    code, _, err = run_main(capsys, "run")
    assert code == 2 and str(Path("runs") / cli.default_case()) in err
    assert cli.default_case() in ("jet", "dam-break")


def test_resume_without_support(capsys, monkeypatch, tmp_path):
    monkeypatch.delattr(simulation, "resume", raising=False)
    code, _, err = run_main(capsys, "run", "--resume", tmp_path)
    assert code == 2 and err.strip() == "mpsflow: --resume is not available in this version"
    code, _, err = run_main(capsys, "run", "hydrostatic", "--resume", tmp_path)
    assert code == 2 and "cannot be combined" in err


class FakeSimulation:
    """Stands in for a Simulation: runs `steps` steps, calling the callbacks."""

    def __init__(self, steps=3, fail=None):
        self.params = SimpleNamespace(end_time=1.0, case="fake")
        self.state = SimpleNamespace(step=0)
        self.time = 0.0
        self.callbacks = []
        self.steps = steps
        self.fail = fail

    def run(self, end_time=None):
        for _ in range(self.steps):
            self.state.step += 1
            self.time += 1.0 / self.steps
            for cb in self.callbacks:
                cb(self, SimpleNamespace(solve=SimpleNamespace(iterations=4)))
            if self.fail is not None:
                raise self.fail
        return {"case": "fake", "steps": self.state.step, "time": self.time, "particles": 10,
                "us_per_particle_step": 1.5, "solver_iterations_mean": 4.0,
                "solver_iterations_max": 4}


def test_resume_calls_the_hook(capsys, monkeypatch, tmp_path):
    seen = []

    def resume(folder, end_time=None):
        seen.append(folder)
        return FakeSimulation()

    monkeypatch.setattr(simulation, "resume", resume, raising=False)
    code, out, _ = run_main(capsys, "run", "--resume", tmp_path)
    assert code == 0 and seen == [tmp_path] and "fake finished" in out


def test_interrupt_and_crash(capsys, monkeypatch, tmp_path):
    def resume_with(error):
        monkeypatch.setattr(simulation, "resume",
                            lambda folder, end_time=None: FakeSimulation(fail=error),
                            raising=False)

    resume_with(KeyboardInterrupt())
    code, _, err = run_main(capsys, "run", "--resume", tmp_path, "--quiet")
    assert code == 130 and len(err.splitlines()) == 1 and "interrupted at t = " in err
    resume_with(RuntimeError("pressure solve diverged\nmore detail"))
    code, _, err = run_main(capsys, "run", "--resume", tmp_path, "--quiet")
    assert code == 1
    assert err.splitlines() == ["mpsflow: error: RuntimeError: pressure solve diverged"
                                " (rerun with --debug to see the traceback)"]
    code, _, err = run_main(capsys, "run", "--resume", tmp_path, "--quiet", "--debug")
    assert code == 1 and "Traceback" in err and "pressure solve diverged" in err


def drive(progress, times, walls):
    """Call ``progress`` as a run would: one call per (physical time, wall time)."""
    clock = iter(walls)
    progress.clock = lambda: next(clock)
    sim = SimpleNamespace(time=0.0, state=SimpleNamespace(step=0))
    for t in times:
        sim.time = t
        sim.state.step += 1
        progress(sim, SimpleNamespace(solve=SimpleNamespace(iterations=7)))


def test_progress_lines_every_tenth_of_the_run():
    stream = io.StringIO()
    progress = Progress(end_time=1.0, stream=stream)
    assert progress.mode == "log"  # a StringIO is not a terminal
    n = 100
    drive(progress, [(k + 1) / n for k in range(n)], [0.1 * k for k in range(n)])
    lines = stream.getvalue().splitlines()
    assert len(lines) == 10  # 10 %, 20 %, ..., 100 %
    assert lines[0] == "t=0.100/1.000 s  step 10  10.0 steps/s  it=7.0  ETA 9s"
    assert lines[-1].startswith("t=1.000/1.000 s  step 100") and lines[-1].endswith("ETA 0s")


def test_progress_lines_every_30_seconds():
    stream = io.StringIO()
    progress = Progress(end_time=1.0, stream=stream)
    # 1 % of the run per 10 s of wall time: the 30 s rule applies before the 10 % one
    drive(progress, [0.01 * (k + 1) for k in range(10)], [10.0 * k for k in range(10)])
    lines = stream.getvalue().splitlines()
    assert [line.split()[3] for line in lines] == ["4", "7", "10"]
    assert "0.1 steps/s" in lines[0] and lines[0].endswith("ETA 16m00s")


def test_progress_bar_on_a_terminal():
    class Terminal(io.StringIO):
        def isatty(self):
            return True

    stream = Terminal()
    with Progress(end_time=1.0, stream=stream) as progress:
        assert progress.mode == "bar"
        drive(progress, [0.25, 0.5, 0.75, 1.0], [0.0, 1.0, 2.0, 3.0])
    text = stream.getvalue()
    assert "t=1.000/1.000 s 100%" in text and "steps/s" in text and "it=7.0" in text


def test_format_duration():
    assert [format_duration(s) for s in (0.4, 11, 185, 7440)] == ["0s", "11s", "3m05s", "2h04m"]
    assert format_duration(float("nan")) == "?"
