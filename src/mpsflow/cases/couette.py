"""Plane Couette flow: a fixed lower wall and an upper wall sliding at speed ``V``.

The channel is periodic along the wall (``x``, and ``y`` in 3D) and bounded by two
walls normal to the last axis.  Particles sit at cell centres: the fluid fills
``[0, L]`` across the channel, the first wall layers are at ``-d0/2`` and
``L + d0/2``, so the walls are taken to be at ``0`` and ``L`` (half a spacing
outside the outermost fluid rows).  There is no gravity and no free surface; the
pressure of the closed channel is fixed by the compressibility term ``alpha p/dt^2``
on the diagonal of the pressure equation, which sets its mean to
``(gamma/alpha) mean((n* - n0)/n0)`` (``gamma`` the relaxation).  That level can be
of either sign, so negative pressures are not clipped.  The relaxation of the
pressure source defaults to 0.05: with 0.2 the slowly sheared lattice of a closed
channel turns unstable (after about 0.45 s at ``d0 = L/40``, 0.13 s at ``L/80``).

Start-up from rest (Morris, Fox & Zhu 1997): ``L = 1 mm``, ``nu = 1e-6 m^2/s``,
``V = 2.5e-5 m/s``, i.e. ``Re = V L/nu = 0.025``; the profile becomes linear,
``u = V y/L``, after a few ``L^2/nu`` (1 s).  The analytic solution is
:func:`mpsflow.analysis.channel.couette_startup`.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field, model_validator

from ..geometry import WallBox, cells_along, fill_box, fluid_block, support_layers
from ..params import Parameters, Section, SolverMethod, SolverParameters
from ..particles import DUMMY, NO_GROUP, WALL, Particles
from ..physics.walls import MovingWall
from ..scheme import Scheme
from .base import CaseDefinition, CaseSetup, register

MOVING_WALL_GROUP = 1


def wall_slab(lateral, y0: float, direction: int, layers: int, wall_layers: int, d0: float,
              group: int) -> Particles:
    """``layers`` cell-centre rows beyond the plane ``y = y0`` on the side ``direction``
    (``-1`` below, ``+1`` above), across the periodic box ``[0, lateral]``: the first
    ``wall_layers`` rows are walls, the rest dummies, all of moving-wall ``group``."""
    dim = len(lateral) + 1
    lo = np.zeros(dim)
    hi = np.zeros(dim)
    hi[:-1] = lateral
    lo[-1], hi[-1] = sorted((y0, y0 + direction * layers * d0))
    pts = fill_box(lo, hi, d0)
    layer = np.ceil(np.abs(pts[:, -1] - y0) / d0 - 1e-9).astype(int)
    kind = np.where(layer <= wall_layers, WALL, DUMMY)
    return Particles.create(pts, kind, group=np.full(len(pts), group))


def channel_particles(p: Parameters, height: float, lateral, upper_group: int) -> Particles:
    """Fluid filling ``[0, lateral] x [0, height]`` and the two walls, in particle order
    fluid, lower wall, upper wall (the upper one in ``upper_group``)."""
    d0 = p.particle_distance
    cells_along(height, d0, "geometry.height")
    lo = np.zeros(p.dim)
    hi = np.array([*lateral, height], dtype=float)
    water = fluid_block(lo, hi, d0)
    layers = support_layers(p)
    lower = wall_slab(lateral, 0.0, -1, layers, p.scheme.walls.layers, d0, NO_GROUP)
    upper = wall_slab(lateral, height, +1, layers, p.scheme.walls.layers, d0, upper_group)
    return Particles.concatenate([water, lower, upper])


def channel_walls(dim: int, height: float) -> WallBox:
    """The fluid side of the channel's walls: ``0 <= y <= height``, unbounded along them."""
    inf = float("inf")
    return WallBox((-inf,) * (dim - 1) + (0.0,), (inf,) * (dim - 1) + (float(height),))


def periodic_box(p: Parameters, lateral) -> tuple[np.ndarray, np.ndarray]:
    """``(period, lower)``: periodic along the walls, not across the channel."""
    period = np.zeros(p.dim)
    period[:-1] = lateral
    return period, np.zeros(p.dim)


class ChannelSolver(SolverParameters):
    method: SolverMethod = Field(
        "jacobi-cg", description="Jacobi-CG: no dense coarse-grid set-up for these small "
        "matrices (multigrid: up to 500 rows, the whole matrix, are pseudo-inverted)")


# geometry shared by the periodic channels (couette, poiseuille)
class ChannelGeometry(Section):
    height: float = Field(1.0e-3, gt=0.0, description="channel height L between the walls (m)")
    length: float = Field(0.6e-3, gt=0.0, description="periodic length along x (m): a whole "
                          "number of d0, at least 3 (re_max + skin) for the neighbour grid")
    span: float = Field(0.6e-3, gt=0.0, description="periodic length along y (m), 3D only")


class CouetteGeometry(ChannelGeometry):
    wall_speed: float = Field(2.5e-5, description="speed V of the upper wall along x (m/s)")
    initial: Literal["rest", "linear"] = Field(
        "rest", description="fluid at rest (start-up) or on the steady profile u = V y/L")


class ChannelParameters(Parameters):
    """Parameters shared by the periodic channels (``couette``, ``poiseuille``)."""

    particle_distance: float = Field(1.0e-3 / 25, gt=0.0, description="spacing d0 (m): L/25")
    end_time: float = Field(1.0, gt=0.0, description="end time (s): about L^2/nu, steady")
    output_interval: float = Field(0.0225, gt=0.0, description="time between outputs (s)")
    # the closed channel's exceptions to the paper's scheme: its pressure level may be
    # negative (not clipped), and relaxation 0.05 (0.2 lets the sheared lattice go
    # unstable at L/40)
    scheme: Scheme = Field(
        default_factory=lambda: Scheme.named(
            "gotoh-1999", source={"relaxation": 0.05, "clip_negative": False}),
        description="the discretisation: a named scheme and its parts",
    )
    solver: ChannelSolver = Field(default_factory=ChannelSolver)


class CouetteParameters(ChannelParameters):
    case: str = "couette"
    gravity: list[float] = Field(default_factory=lambda: [0.0, 0.0],
                                 description="gravity vector (m/s^2): none")
    geometry: CouetteGeometry = Field(default_factory=CouetteGeometry)

    @model_validator(mode="before")
    @classmethod
    def _gravity_for_dim(cls, data):
        return gravity_default(data, 0.0)


def gravity_default(data, force_x: float):
    """Without a given ``gravity``, use ``(force_x, 0[, 0])`` of the chosen dimension
    (a bad ``dim`` is left to the field validation)."""
    if isinstance(data, dict) and "gravity" not in data:
        dim = data.get("dim", 2)
        if dim in (2, 3) and not isinstance(dim, bool):
            data = {**data, "gravity": [force_x] + [0.0] * (int(dim) - 1)}
    return data


def lateral_lengths(p: Parameters, length: float, span: float) -> list[float]:
    """The periodic lengths along the walls, each a whole number of ``d0`` and at least
    three neighbour-search radii ``re_max + skin`` (the cell grid needs three cells)."""
    d0 = p.particle_distance
    lateral = [length] if p.dim == 2 else [length, span]
    shortest = 3.0 * (p.cutoff + p.skin * d0)
    for name, value in zip(("geometry.length", "geometry.span"), lateral, strict=False):
        cells_along(value, d0, name)
        if value < shortest * (1 - 1e-9):
            raise ValueError(f"{name} = {value} m must be at least 3 (re_max + skin) = "
                             f"{shortest:g} m")
    return lateral


def build(p: CouetteParameters) -> CaseSetup:
    g = p.geometry
    lateral = lateral_lengths(p, g.length, g.span)
    particles = channel_particles(p, g.height, lateral, MOVING_WALL_GROUP)
    if g.initial == "linear":
        fluid = particles.fluid
        particles.vel[fluid, 0] = g.wall_speed * particles.pos[fluid, -1] / g.height
    speed = np.zeros(p.dim)
    speed[0] = g.wall_speed
    wall = MovingWall(MOVING_WALL_GROUP, lambda t: speed)
    period, lower = periodic_box(p, lateral)
    notes = {"height": g.height, "wall_speed": g.wall_speed,
             "reynolds": g.wall_speed * g.height / p.viscosity if p.viscosity > 0 else None}
    return CaseSetup(particles, moving_walls=[wall], period=period, lower=lower, notes=notes,
                     wall_region=channel_walls(p.dim, g.height))


CASE = register(CaseDefinition(
    name="couette",
    summary="plane Couette start-up between a fixed and a sliding wall, periodic (Morris 1997)",
    parameters=CouetteParameters,
    build=build,
))
