"""What a case is: its definition (name, parameters, build) and what it builds (the set-up).

The built-in cases (:mod:`mpsflow.cases`) and a user's own modules define cases with these
and :func:`register` them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..geometry import WallBox
from ..params import Parameters
from ..particles import Particles
from ..physics.walls import MovingWall, VelocityZone


@dataclass
class CaseSetup:
    """What a case builds from its parameters: the particles and their driving."""

    particles: Particles
    moving_walls: list[MovingWall] = field(default_factory=list)
    velocity_zones: list[VelocityZone] = field(default_factory=list)
    period: np.ndarray | None = None  # per-dimension periodic length, 0 = not periodic
    lower: np.ndarray | None = None  # start of the periodic box
    bounds: tuple[np.ndarray, np.ndarray] | None = None  # particles outside are lost
    # the fastest flow the case can make without a numerical fault (m/s; default from
    # gravity and the box, see mpsflow.health.HealthMonitor)
    reference_speed: float | None = None
    # where the fluid side of the walls is (mpsflow.geometry.WallBox), for wall
    # treatments that need the wall line (scheme.walls.kind = "mirror"); None: unknown
    wall_region: WallBox | None = None
    notes: dict = field(default_factory=dict)  # case facts for the summary
    recorders: list = field(default_factory=list)  # see simulation.Recorder


@dataclass(frozen=True)
class Comparison:
    """How a probe column is plotted against reference data (``mpsflow.data`` names).

    The probe's time (s) is multiplied by ``time_scale`` and its ``column`` by
    ``value_scale`` to match the reference's normalisation; NaN samples become
    ``fill_nan`` when given (a dry gauge reads 0).
    """

    column: str
    references: tuple[str, ...]
    time_scale: float
    value_scale: float
    time_label: str
    value_label: str
    fill_nan: float | None = None


@dataclass(frozen=True)
class CaseDefinition:
    """A case: its name, one-line summary, parameter model and geometry builder.

    ``comparisons``: ``comparisons(parameters_dict) -> {probe name: Comparison}``, how the
    probes of a run (its ``parameters.json``) are compared with reference data; ``None``
    when the case has nothing to compare with.
    """

    name: str
    summary: str
    parameters: type[Parameters]
    build: Callable[[Parameters], CaseSetup]
    comparisons: Callable[[dict], dict[str, Comparison]] | None = None


REGISTRY: dict[str, CaseDefinition] = {}


def register(case: CaseDefinition) -> CaseDefinition:
    REGISTRY[case.name] = case
    return case
