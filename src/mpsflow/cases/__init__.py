"""Built-in cases: each module defines its parameters (with defaults) and its geometry."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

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
    notes: dict = field(default_factory=dict)  # case facts for the summary
    recorders: list = field(default_factory=list)  # see simulation.Recorder


@dataclass(frozen=True)
class CaseDefinition:
    name: str
    summary: str
    parameters: type[Parameters]
    build: Callable[[Parameters], CaseSetup]


_REGISTRY: dict[str, CaseDefinition] = {}


def register(case: CaseDefinition) -> CaseDefinition:
    _REGISTRY[case.name] = case
    return case


def _load_builtin() -> None:
    from . import couette, dam_break, hydrostatic, jet, lobovsky, poiseuille  # noqa: F401


def get_case(name: str) -> CaseDefinition:
    _load_builtin()
    try:
        return _REGISTRY[name]
    except KeyError:
        known = ", ".join(sorted(_REGISTRY))
        raise KeyError(f"unknown case '{name}' (built-in cases: {known})") from None


def all_cases() -> list[CaseDefinition]:
    _load_builtin()
    return [_REGISTRY[k] for k in sorted(_REGISTRY)]
