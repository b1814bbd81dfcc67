"""The PETSc pressure solve (``solver.method = "petsc"``) against the compiled multigrid
CG, and the one-line error when petsc4py is missing.  The comparisons are skipped
where petsc4py cannot be imported (scripts/install-petsc.sh installs it)."""

import sys

import numpy as np
import pytest
import scipy.sparse.linalg as spla

import mpsflow
from mpsflow.cli import main
from mpsflow.params import ParameterError
from mpsflow.solvers import petsc as petsc_mod
from mpsflow.solvers.linear import make_linear_solver

needs_petsc = pytest.mark.skipif(
    not petsc_mod.available(),
    reason="petsc4py is not importable (install it with scripts/install-petsc.sh)")

SHORT = {"particle_distance": 0.0146, "end_time": 0.05}


def without_petsc4py(monkeypatch):
    """Make ``import petsc4py`` fail, as where it is not installed."""
    monkeypatch.setitem(sys.modules, "petsc4py", None)
    monkeypatch.setattr(petsc_mod, "_PETSC", None)
    monkeypatch.setattr(petsc_mod, "_FAILURE", None)


def test_importing_mpsflow_does_not_import_petsc4py():
    import subprocess

    code = "import mpsflow, mpsflow.cli, mpsflow.solvers.linear, sys; " \
           "print('petsc4py' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "False"


def test_missing_petsc4py_is_a_parameter_error(monkeypatch):
    without_petsc4py(monkeypatch)
    assert not petsc_mod.available()
    with pytest.raises(ParameterError) as err:
        make_linear_solver("petsc", 1e-6, 100)
    message = str(err.value)
    assert "\n" not in message
    for words in ("solver.method", "petsc4py", "scripts/install-petsc.sh", "amg-cg"):
        assert words in message


def test_missing_petsc4py_is_exit_2_and_one_line(monkeypatch, capsys, tmp_path):
    without_petsc4py(monkeypatch)
    code = main(["run", "dam-break", "--set", "solver.method=petsc", "--set",
                 "particle_distance=0.02", "--end-time", "0.01", "--quiet",
                 "--out", str(tmp_path / "o")])
    out, err = capsys.readouterr()
    assert code == 2
    assert out == ""
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("mpsflow: error: invalid value for 'solver.method'")
    assert "petsc4py" in lines[0] and "install-petsc.sh" in lines[0]


def run_dam_break(method: str, keep: list | None = None):
    """The short dam break on ``method``; ``keep`` receives the last pressure system."""
    sim = mpsflow.load_case("dam-break", **SHORT, solver={"method": method})
    infos = []
    solve = sim.state.solver.solve

    def solve_and_keep(A, b, x0, **options):
        if keep is not None:
            keep[:] = [A.copy(), b.copy(), x0.copy()]
        x, info = solve(A, b, x0, **options)
        infos.append(info)
        return x, info

    sim.state.solver.solve = solve_and_keep
    end = SHORT["end_time"]
    while sim.time < end - 1e-12:
        sim.advance(end)
    return sim, infos


@pytest.fixture(scope="module")
def amg_run():
    keep = []
    sim, infos = run_dam_break("amg-cg", keep)
    return sim, infos, keep


@needs_petsc
@pytest.mark.parametrize("tolerance", [1e-6, 1e-9])
def test_petsc_agrees_with_compiled_multigrid_on_a_captured_system(amg_run, tolerance):
    A, b, x0 = amg_run[2]
    x_amg, i_amg = make_linear_solver("amg-cg", tolerance, 2000).solve(A, b, x0)
    x_pet, i_pet = make_linear_solver("petsc", tolerance, 2000).solve(A, b, x0)
    print(f"tol {tolerance:g}: amg-cg {i_amg.iterations} it, residual {i_amg.residual:.2e}; "
          f"petsc {i_pet.iterations} it, residual {i_pet.residual:.2e}")
    assert i_amg.converged and i_pet.converged
    assert i_pet.residual <= tolerance * 1.01  # true residual; the test is on the recursive
    assert i_amg.residual <= tolerance * 1.01
    # both errors are A^-1 r: |x_p - x_a| <= (|r_p| + |r_a|) / lambda_min(A) (A is SPD)
    assert abs(A - A.T).max() <= 1e-12 * abs(A).max()
    lam = float(spla.eigsh(A, k=1, sigma=0.0, which="LM", return_eigenvectors=False)[0])
    assert lam > 0
    nb = np.linalg.norm(b)
    bound = (i_pet.residual + i_amg.residual) * nb / lam
    diff = np.linalg.norm(x_pet - x_amg)
    print(f"|x_p - x_a| / |x_a| = {diff / np.linalg.norm(x_amg):.2e}, "
          f"bound {bound / np.linalg.norm(x_amg):.2e}")
    assert diff <= bound
    assert diff <= 1e3 * tolerance * np.linalg.norm(x_amg)


@needs_petsc
def test_petsc_solver_state_dict_is_empty():
    solver = make_linear_solver("petsc", 1e-6, 100)
    assert solver.state_dict() == {}
    solver.load_state_dict({})


@needs_petsc
def test_short_dam_break_on_petsc_agrees_with_the_default_solver(amg_run):
    ref, ref_infos, _ = amg_run
    sim, infos = run_dam_break("petsc")
    assert sim.state.step == ref.state.step
    assert all(i.converged and i.residual <= 1.01e-6 for i in infos)
    p, q = sim.particles.pressure, ref.particles.pressure
    rel = np.linalg.norm(p - q) / np.linalg.norm(q)
    drift = np.abs(sim.particles.pos - ref.particles.pos).max() / 0.0146
    print(f"{len(infos)} solves: petsc {np.mean([i.iterations for i in infos]):.1f} it, "
          f"amg-cg {np.mean([i.iterations for i in ref_infos]):.1f} it; "
          f"|p - p_amg| / |p_amg| = {rel:.2e}, max position difference {drift:.1e} d0")
    # one solve to 1e-6 differs from another by at most (|r_p| + |r_a|) / lambda_min,
    # about 2e-6 relative on these systems (test above); over the run's ten steps the
    # pressures stay within 1e-4 of each other (measured: 7e-7) and the particles
    # within 1e-5 d0 (measured: 4e-8 d0)
    assert drift < 1e-5
    assert rel < 1e-4


@needs_petsc
def test_run_on_petsc_resumes_from_a_checkpoint(tmp_path):
    from mpsflow.cases import get_case
    from mpsflow.simulation import Simulation, resume

    case = get_case("dam-break")
    params = case.parameters(particle_distance=0.146 / 12, end_time=0.06,
                             output_interval=0.02, output={"checkpoint_interval": 0.025},
                             solver={"method": "petsc"})
    full = Simulation(params, case.build(params), tmp_path / "full")
    full.run()
    part = Simulation(params, case.build(params), tmp_path / "part")
    part.run(end_time=0.035)
    resumed = resume(tmp_path / "part")
    assert 0.0 < resumed.time < 0.035
    resumed.run()
    assert resumed.state.step == full.state.step
    p, q = resumed.particles.pressure, full.particles.pressure
    rel = np.linalg.norm(p - q) / np.linalg.norm(q)
    print(f"resumed on petsc: |p - p_full| / |p_full| = {rel:.1e}, bit for bit: "
          f"{np.array_equal(resumed.particles.pos, full.particles.pos)}")
    # a new PETSc set-up after the restart: the same to within the solver tolerance
    assert rel < 1e-4
    assert np.abs(resumed.particles.pos - full.particles.pos).max() < 1e-5 * 0.146 / 12


@needs_petsc
def test_a_reused_petsc_set_up_is_rebuilt_on_time_and_on_a_new_size():
    from test_linear_solvers import ppe

    from mpsflow.solvers.petsc import PetscCG

    rng = np.random.default_rng(0)
    solver = PetscCG(1e-8, 500, reuse_steps=2)
    setups = []
    for side in (30, 30, 30, 31, 31, 30):
        A, b, _ = ppe(2, side, rng)
        x, info = solver.solve(A, b, np.zeros_like(b))
        assert info.converged and np.linalg.norm(b - A @ x) <= 1.01e-8 * np.linalg.norm(b)
        setups.append(info.setup)
    assert setups == [True, False, True, True, False, True]


def test_the_passes_of_one_matrix_share_the_petsc_set_up():
    """The gradient-divergence correction solves one step's matrix three times (``keep``
    on all but the last). With the default ``reuse_steps = 1`` each solve had built its
    own GAMG set-up of the same matrix; the later passes now reuse the first's, which
    gives the same solutions (the set-up is deterministic, so the preconditioner is the
    same), and the next matrix builds anew."""
    from test_linear_solvers import ppe

    from mpsflow.solvers.petsc import PetscCG

    rng = np.random.default_rng(1)
    A, b, _ = ppe(2, 30, rng)
    shared, fresh = PetscCG(1e-8, 500), PetscCG(1e-8, 500)
    x0 = np.zeros_like(b)
    for k, keep in enumerate((True, True, False)):
        x, info = shared.solve(A, b + k, x0, keep=keep)
        y, _ = fresh.solve(A, b + k, x0)
        assert info.setup == (k == 0) and info.converged
        assert np.array_equal(x, y)
    assert shared.setups == 1 and fresh.setups == 3
    assert shared.solve(A.copy(), b, x0)[1].setup and shared.setups == 2
