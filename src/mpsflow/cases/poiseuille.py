"""Body-force-driven (Poiseuille) flow between two fixed walls, periodic along them.

The body force per unit mass ``F`` is the ``gravity`` vector ``(F, 0)``.  Geometry and
wall convention as in :mod:`mpsflow.cases.couette`: fluid in ``[0, L]``, walls at
``0`` and ``L``, first wall rows at ``-d0/2`` and ``L + d0/2``.  From rest the flow
develops to ``u = F y (L - y)/(2 nu)`` with ``u_max = F L^2/(8 nu)`` at mid-channel
(:func:`mpsflow.analysis.channel.poiseuille_startup`).  Defaults (Morris, Fox & Zhu
1997 set-up): ``L = 1 mm``, ``nu = 1e-6 m^2/s``, ``F = 2e-4 m/s^2``, so
``u_max = 2.5e-5 m/s``.
"""

from __future__ import annotations

from pydantic import Field, model_validator

from ..particles import NO_GROUP
from .base import CaseDefinition, CaseSetup, register
from .couette import (
    ChannelGeometry,
    ChannelParameters,
    channel_particles,
    channel_walls,
    gravity_default,
    lateral_lengths,
    periodic_box,
)

BODY_FORCE = 2.0e-4  # m/s^2, Morris-type set-up: u_max = 2.5e-5 m/s


class PoiseuilleParameters(ChannelParameters):
    case: str = "poiseuille"
    gravity: list[float] = Field(default_factory=lambda: [BODY_FORCE, 0.0],
                                 description="body force F along x (m/s^2)")
    geometry: ChannelGeometry = Field(default_factory=ChannelGeometry)

    @model_validator(mode="before")
    @classmethod
    def _gravity_for_dim(cls, data):
        return gravity_default(data, BODY_FORCE)


def build(p: PoiseuilleParameters) -> CaseSetup:
    g = p.geometry
    lateral = lateral_lengths(p, g.length, g.span)
    particles = channel_particles(p, g.height, lateral, NO_GROUP)
    period, lower = periodic_box(p, lateral)
    force = p.gravity[0]
    u_max = force * g.height**2 / (8 * p.viscosity) if p.viscosity > 0 else None
    notes = {"height": g.height, "body_force": force, "u_max": u_max}
    return CaseSetup(particles, period=period, lower=lower, notes=notes,
                     wall_region=channel_walls(p.dim, g.height))


CASE = register(CaseDefinition(
    name="poiseuille",
    summary="body-force-driven channel flow between fixed walls, periodic (Morris 1997)",
    parameters=PoiseuilleParameters,
    build=build,
))
