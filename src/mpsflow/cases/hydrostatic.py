"""Still water in a tank under gravity: the pressure must become ``rho g (H - y)``.

The side walls rise three particle distances above the water.  The case's discretisation
is an exception to the library default: the named scheme ``stabilized-mixed`` (the
still-water remedy of docs/model.md section 5) and ``dt_max = 1 ms``, because with the
paper's scheme still water does not stay still (the minimum-pressure repulsion,
preloaded by the hydrostatic pressure, buckles the lattice: docs/model.md section 4).
With the adaptive limit ``cfl sqrt(d0/g)`` alone (6.4 ms at ``d0 = 1 cm``), or with the
textbook relaxation 0.2, a slow mode of the first fluid rows sliding over the floor
grows (docs/validation/hydrostatic.md).  The paper's scheme: ``--set
scheme='"gotoh-1999"'``.
"""

from __future__ import annotations

from pydantic import Field

from ..geometry import fluid_block, open_tank, tank, wall_rows
from ..params import Parameters, Section
from ..particles import Particles
from ..scheme import Scheme
from .base import CaseDefinition, CaseSetup, register


class HydrostaticGeometry(Section):
    width: float = Field(0.2, gt=0.0, description="tank width (m)")
    depth: float = Field(0.2, gt=0.0, description="water depth H (m)")
    length: float = Field(0.1, gt=0.0, description="tank length in z (m), 3D only")


class HydrostaticParameters(Parameters):
    case: str = "hydrostatic"
    scheme: Scheme = Field(
        default_factory=lambda: Scheme.named("stabilized-mixed"),
        description="the discretisation: a named scheme and its parts",
    )
    particle_distance: float = Field(0.01, gt=0.0, description="initial particle spacing d0 (m)")
    dt_max: float | None = Field(1e-3, gt=0.0, description="upper bound of the adaptive step")
    end_time: float = Field(2.0, gt=0.0, description="physical time at the end (s)")
    output_interval: float = Field(0.05, gt=0.0, description="physical time between outputs (s)")
    geometry: HydrostaticGeometry = Field(default_factory=HydrostaticGeometry)


def build(p: HydrostaticParameters) -> CaseSetup:
    g = p.geometry
    d0 = p.particle_distance
    if p.dim == 2:
        lo, hi = [0.0, 0.0], [g.width, g.depth]
    else:
        lo, hi = [0.0, 0.0, 0.0], [g.width, g.length, g.depth]
    water = fluid_block(lo, hi, d0)
    hi_wall = list(hi)
    walls = tank(lo, hi_wall, d0, *wall_rows(p.scheme), open_top=True, wall_top=hi[-1] + 3 * d0)
    return CaseSetup(Particles.concatenate([water, walls]), wall_region=open_tank(lo, hi),
                     notes={"depth": g.depth})


CASE = register(CaseDefinition(
    name="hydrostatic",
    summary="still water in a tank under gravity (2 s); pressure should be rho g (H - y)",
    parameters=HydrostaticParameters,
    build=build,
))
