"""Dam break of Koshizuka & Oka (1996): a column L wide and 2L high in a tank 4L wide.

Time is usually shown as ``T = t sqrt(2g/L)`` and the surge front as ``Z = x/L``
from the upstream wall (:mod:`mpsflow.analysis.surge`).  ``dam-break-3d`` is the same
column in a narrow 3D tank.  Defaults: the paper's method (MODEL.md section 2); the
still-water remedy of :mod:`mpsflow.physics.free_surface` is not used here, its mixed
source lets particles through the floor at ``d0 = L/40`` (docs/validation/dam-break.md).
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from ..geometry import fluid_block, open_tank, tank, wall_rows
from ..params import Parameters, Section
from ..particles import Particles
from .base import CaseDefinition, CaseSetup, register

G = 9.81
L_KO = 0.146


class DamBreakGeometry(Section):
    column_width: float = Field(L_KO, gt=0.0, description="water column width L (m)")
    column_height: float = Field(2 * L_KO, gt=0.0, description="water column height (m)")
    tank_width: float = Field(4 * L_KO, gt=0.0, description="tank width (m)")
    tank_height: float = Field(3 * L_KO, gt=0.0, description="height of the tank walls (m)")
    tank_length: float = Field(0.25 * L_KO, gt=0.0, description="tank length in z (m), 3D")


def end_time_for(T: float, L: float = L_KO) -> float:
    return T / np.sqrt(2 * G / L)


class DamBreakParameters(Parameters):
    case: str = "dam-break"
    particle_distance: float = Field(L_KO / 40, gt=0.0, description="particle spacing d0 (m)")
    end_time: float = Field(end_time_for(3.0), gt=0.0, description="end time (s): T = 3")
    output_interval: float = Field(0.01, gt=0.0, description="time between outputs (s)")
    geometry: DamBreakGeometry = Field(default_factory=DamBreakGeometry)


class DamBreak3DParameters(DamBreakParameters):
    case: str = "dam-break-3d"
    dim: Literal[2, 3] = 3
    gravity: list[float] = Field(default_factory=lambda: [0.0, 0.0, -9.81])
    particle_distance: float = Field(L_KO / 10, gt=0.0, description="particle spacing d0 (m)")
    end_time: float = Field(end_time_for(1.0), gt=0.0, description="end time (s): T = 1")


def build(p: DamBreakParameters) -> CaseSetup:
    g = p.geometry
    d0 = p.particle_distance
    if g.column_width > g.tank_width:
        raise ValueError("geometry.column_width must not exceed geometry.tank_width")
    if p.dim == 2:
        col_hi, tank_hi = [g.column_width, g.column_height], [g.tank_width, g.column_height]
        lo = [0.0, 0.0]
    else:
        col_hi = [g.column_width, g.tank_length, g.column_height]
        tank_hi = [g.tank_width, g.tank_length, g.column_height]
        lo = [0.0, 0.0, 0.0]
    water = fluid_block(lo, col_hi, d0)
    walls = tank(lo, tank_hi, d0, *wall_rows(p.scheme), open_top=True, wall_top=g.tank_height)
    margin = 10 * d0
    bounds_lo = np.array(lo) - margin
    bounds_hi = np.array(tank_hi, dtype=float) + margin
    bounds_hi[-1] = max(g.tank_height, g.column_height) * 2
    return CaseSetup(Particles.concatenate([water, walls]), bounds=(bounds_lo, bounds_hi),
                     wall_region=open_tank(lo, tank_hi),
                     notes={"column_width": g.column_width})


CASE = register(CaseDefinition(
    name="dam-break",
    summary="Koshizuka & Oka (1996) dam break, column L x 2L in a 4L tank, until T = 3",
    parameters=DamBreakParameters,
    build=build,
))
CASE_3D = register(CaseDefinition(
    name="dam-break-3d",
    summary="small 3D dam break (the same column in a narrow tank), runs in seconds",
    parameters=DamBreak3DParameters,
    build=build,
))
