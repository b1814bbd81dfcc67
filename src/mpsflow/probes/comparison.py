"""A run's probes against reference data: the comparisons its case declares.

A case lists how its probes compare with measurements in its definition
(:attr:`mpsflow.cases.CaseDefinition.comparisons`, which returns
:class:`~mpsflow.cases.base.Comparison` objects); this module only looks them up for the
parameters of a finished run.
"""

from __future__ import annotations

from ..cases import get_case
from ..cases.base import Comparison


def comparisons_for(parameters: dict) -> dict[str, Comparison]:
    """The comparisons of a run's case (``parameters.json``), or ``{}``."""
    try:
        case = get_case(str(parameters.get("case", "")))
    except KeyError:
        return {}
    return case.comparisons(parameters) if case.comparisons is not None else {}
