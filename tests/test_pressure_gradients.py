"""The schema offers exactly the pressure-gradient models physics/pressure_gradient.py has,
for every case (the hydrostatic case's remedy once kept a copy of the list of its own)."""

import typing

import pytest

from mpsflow import cli
from mpsflow.cases import all_cases
from mpsflow.physics import pressure_gradient as pg
from mpsflow.scheme import GradientPart, Scheme


def test_every_case_offers_the_gradients_of_the_registry():
    allowed = typing.get_args(GradientPart.model_fields["kind"].annotation)
    assert allowed == tuple(pg.GRADIENTS)
    for case in all_cases():  # a case may change the default, not the choice
        assert case.parameters.model_fields["scheme"].annotation is Scheme, case.name


@pytest.mark.parametrize("kind,model", [
    ("minimum", pg.MinimumPressureGradient(True)),
    ("paper", pg.MinimumPressureGradient(False)),
    ("stabilized", pg.StabilizedGradient(0.01)),
])
def test_each_name_builds_its_model(kind, model):
    assert pg.make_pressure_gradient(kind, 0.01) == model


def test_an_unknown_gradient_is_one_line_naming_the_key_and_the_choices(capsys):
    code = cli.main(["show", "hydrostatic", "--set", "scheme.gradient.kind=lsmps"])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "'scheme.gradient.kind'" in err and "'lsmps'" in err
    assert "'minimum', 'paper' or 'stabilized'" in err
