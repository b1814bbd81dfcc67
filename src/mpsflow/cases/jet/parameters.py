"""Parameters and driving of the plane jet: the ``jet`` section, the piston law ``U(t)``.

The geometry and the driving are described in :mod:`mpsflow.cases.jet.case`; the groups and
tags below mark the moving walls and where fluid started, for the recorder and the report.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from ...params import Parameters, Section
from ...physics.walls import ramp_integral, smooth_ramp
from ...scheme import Scheme

PISTON_GROUP = 1
FAR_WALL_GROUP = 2
PIPE_TAG = 1
TANK_TAG = 0
MIN_ACCELERATION_CELLS = 5  # fluid columns left in the acceleration section at the end


class JetSection(Section):
    """Geometry, driving and measurement of the plane jet (lengths in m, times in s)."""

    U0: float = Field(0.20, gt=0.0, description="jet velocity U0 (m/s)")
    ramp_time: float = Field(0.5, ge=0.0, description="U(t) rises from 0 to U0 over this (s)")
    b0: float = Field(0.04, gt=0.0, description="nozzle half-width b0 (m); pipe height 2 b0")
    tank_length: float = Field(1.0, gt=0.0, description="tank length from the nozzle exit (m)")
    tank_height: float = Field(0.68, gt=0.0, description="tank height H (m)")
    pipe_length: float = Field(2.0, gt=0.0, description="pipe length upstream of the exit (m)")
    nozzle_y: float | None = Field(
        None, gt=0.0, description="height of the pipe axis (m); default: mid-height"
    )
    acceleration_end: float | None = Field(
        None, gt=0.0, description="distance from the nozzle exit of the downstream end of the"
                                  " acceleration section, which starts at the piston (m);"
                                  " default: half a particle spacing"
    )
    stations: list[float] = Field(
        default_factory=lambda: [2.5, 5.0, 10.0, 15.0, 20.0],
        description="sampling stations x/b0 from the nozzle exit",
    )
    window_start: float = Field(7.5, ge=0.0, description="start of the averaging window (s)")
    window_end: float = Field(8.5, gt=0.0, description="end of the averaging window (s)")
    block_length: float = Field(
        0.5, gt=0.0, description="the window's sums are kept per block of this length (s)"
    )
    bin_width: float | None = Field(
        None, gt=0.0, description="width of the sampling bins (m); default: particle_distance"
    )
    sample_every: int = Field(1, ge=1, description="sample every N steps inside the window")
    probe_stations: list[float] = Field(
        default_factory=lambda: [5.0, 10.0, 15.0],
        description="x/b0 of the on-axis probes of transverse velocity (flapping)",
    )
    bookkeeping_every: int = Field(
        10, ge=1, description="steps between rows of the bookkeeping series"
    )
    growth_fit: list[float] = Field(
        default_factory=lambda: [10.0, 20.0],
        description="x/b0 range of the linear fit of the half-width growth",
    )

    @model_validator(mode="after")
    def _window(self) -> JetSection:
        if self.window_end <= self.window_start:
            raise ValueError("jet.window_end must be after jet.window_start")
        if len(self.growth_fit) != 2 or self.growth_fit[1] <= self.growth_fit[0]:
            raise ValueError("jet.growth_fit must be [start, end] with end > start")
        return self


class JetParameters(Parameters):
    case: str = "jet"
    dim: Literal[2] = Field(2, description="number of space dimensions (the jet is 2D)")
    gravity: list[float] = Field(
        default_factory=lambda: [0.0, 0.0], description="gravity vector (m/s^2): off"
    )
    particle_distance: float = Field(0.01, gt=0.0, description="particle spacing d0 (m)")
    viscosity: float = Field(1.0e-6, ge=0.0, description="kinematic viscosity nu (m^2/s)")
    end_time: float = Field(8.5, gt=0.0, description="physical time at the end (s)")
    output_interval: float = Field(0.1, gt=0.0, description="time between outputs (s)")
    dt_max: float | None = Field(
        0.005, gt=0.0, description="upper bound of the adaptive step (s): Courant 0.1 at U0"
    )
    turbulence: Literal["none", "sps"] = Field("sps", description="SPS closure on or off")
    # the closed tank's exceptions to the paper's scheme (mpsflow.cases.jet.case): the mixed
    # source with relaxation 0.01 (the density source alone lets velocity noise grow),
    # negative pressures kept, and free surface only at isolated particles (beta 0.05)
    scheme: Scheme = Field(
        default_factory=lambda: Scheme.named(
            "gotoh-1999", source={"kind": "mixed", "relaxation": 0.01, "clip_negative": False},
            free_surface={"beta": 0.05}),
        description="the discretisation: a named scheme and its parts",
    )
    jet: JetSection = Field(default_factory=JetSection)


# ------------------------------------------------------------------ driving


def jet_velocity(t: float, p: JetParameters) -> float:
    """``U(t) = U0 r(t)`` (m/s), ``r`` the smooth ramp over ``jet.ramp_time``."""
    return p.jet.U0 * smooth_ramp(t, p.jet.ramp_time)


def piston_travel(t: float, p: JetParameters) -> float:
    """Distance the piston has moved by time ``t``: ``U0 int_0^t r(s) ds`` (m)."""
    return p.jet.U0 * ramp_integral(t, p.jet.ramp_time)


def far_wall_speed_ratio(p: JetParameters) -> float:
    """``2 b0 / H``: far-wall speed over ``U(t)``, which keeps the volume constant."""
    return 2.0 * p.jet.b0 / p.jet.tank_height


def nozzle_axis(p: JetParameters) -> float:
    j = p.jet
    return 0.5 * j.tank_height if j.nozzle_y is None else j.nozzle_y


class JetLongParameters(JetParameters):
    """A longer pipe and tank: a 10 s averaging window after the same 7.5 s start-up."""

    case: str = "jet-long"
    end_time: float = Field(17.5, gt=0.0, description="physical time at the end (s)")
    output_interval: float = Field(0.25, gt=0.0, description="time between outputs (s)")
    jet: JetSection = Field(default_factory=lambda: JetSection(
        tank_length=1.5, pipe_length=4.0, window_start=7.5, window_end=17.5,
        block_length=1.0))
