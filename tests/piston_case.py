"""A small moving-wall case for restart tests: a piston pushes water along a channel.

``registered()`` makes it known as ``test-piston`` (so that ``resume`` finds it) for the
duration of a test only; it is not a built-in case.
"""

from __future__ import annotations

from contextlib import contextmanager

import numpy as np
from pydantic import Field

from mpsflow import cases
from mpsflow.cases import CaseDefinition, CaseSetup, register
from mpsflow.geometry import fill_box, fluid_block, tank, wall_rows
from mpsflow.params import Parameters
from mpsflow.particles import DUMMY, WALL, Particles
from mpsflow.physics.walls import MovingWall

SPEED = 0.05


class PistonParameters(Parameters):
    case: str = "test-piston"
    particle_distance: float = Field(0.01, gt=0.0)
    end_time: float = Field(0.08, gt=0.0)
    output_interval: float = Field(0.02, gt=0.0)


def build(p: PistonParameters) -> CaseSetup:
    d0 = p.particle_distance
    water = fluid_block([0.0, 0.0], [0.12, 0.06], d0)
    walls = tank([-0.06, 0.0], [0.2, 0.06], d0, *wall_rows(p.scheme), open_top=True,
                 wall_top=0.1)
    # the piston: a vertical slab of wall + dummy layers left of the water
    layers = sum(wall_rows(p.scheme))
    pts = fill_box([-layers * d0, 0.0], [0.0, 0.09], d0)
    kind = np.where(pts[:, 0] > -p.scheme.walls.layers * d0, WALL, DUMMY)
    piston = Particles.create(pts, kind, group=np.ones(len(pts), np.int32))
    # the fixed tank's own left wall sits behind the piston's travel
    keep = walls.pos[:, 0] < -0.06 + 1e-9
    keep |= walls.pos[:, 1] < 0.0
    keep |= walls.pos[:, 0] > 0.2
    fixed = Particles.from_arrays({k: v[keep] for k, v in walls.arrays().items()})
    wall = MovingWall(1, lambda t: np.array([SPEED * min(1.0, t / 0.02), 0.0]))
    return CaseSetup(Particles.concatenate([water, piston, fixed]), moving_walls=[wall])


CASE = CaseDefinition("test-piston", "piston pushing water (tests only)", PistonParameters,
                      build)


@contextmanager
def registered():
    cases.get_case("dam-break")  # load the built-in cases first
    register(CASE)
    try:
        yield CASE
    finally:
        cases.base.REGISTRY.pop(CASE.name, None)
