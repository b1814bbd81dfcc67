"""The parameter schema offers exactly the pressure solvers the solvers module has."""

import typing

import pytest

from mpsflow import cli
from mpsflow.cases import all_cases
from mpsflow.params import Parameters
from mpsflow.solvers import linear


def test_the_schema_lists_the_solvers_of_the_solvers_module():
    allowed = typing.get_args(Parameters.model_fields["solver"].annotation
                              .model_fields["method"].annotation)
    assert allowed == linear.METHODS
    for case in all_cases():  # a case may change the default, not the choice
        solver = case.parameters.model_fields["solver"].annotation
        assert typing.get_args(solver.model_fields["method"].annotation) == linear.METHODS


@pytest.mark.parametrize("method", linear.METHODS)
def test_every_method_builds_its_strategy(method):
    strategy = linear.make_linear_solver(method, 1e-6, 100)
    assert strategy.name == method
    assert Parameters(case="x", particle_distance=0.1, end_time=1.0, output_interval=0.1,
                      solver={"method": method}).solver.method == method


def test_an_unknown_method_is_one_line_naming_the_key_and_the_choices(capsys):
    code = cli.main(["show", "dam-break", "--set", "solver.method=gmres"])
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1
    assert "'solver.method'" in err and "'gmres'" in err
    assert "'amg-cg', 'cg', 'jacobi-cg', 'pyamg-cg' or 'petsc'" in err
