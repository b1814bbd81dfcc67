"""Dam break of Lobovsky et al. (2014): wall pressures and water levels, in 2D.

A water column ``H = 0.3 m`` high and ``0.6 m`` long at the upstream end of a tank
``1.61 m`` long (walls ``0.6 m`` high) collapses at ``t = 0``.  Probes at the
positions of the experiment (``mpsflow.data``, ``dam_break/lobovsky_2014``):
pressure sensors P1-P4 on the downstream wall at ``y = 3, 15, 30, 80 mm`` and
water-level gauges H1-H4 at ``x = 0.300, 0.865, 1.114, 1.3625 m``.  Results are
compared as ``p/(rho g H)`` and ``h/H`` against ``t sqrt(g/H)``.

Lobovsky, Botia-Vera, Castellana, Mas-Soler & Souto-Iglesias (2014), J. Fluids
Struct. 48, 407-434.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from ..geometry import fluid_block, open_tank, tank, wall_rows
from ..params import Parameters, ProbeSpec, Section
from ..particles import Particles
from .base import CaseDefinition, CaseSetup, Comparison, register

G = 9.81
H = 0.3
END_T_STAR = 7.0
SENSORS = {"P1": 0.003, "P2": 0.015, "P3": 0.030, "P4": 0.080}  # height on the wall (m)
GAUGES = {"H1": 0.300, "H2": 0.865, "H3": 1.114, "H4": 1.3625}  # distance from x = 0 (m)
_DATA = "dam_break/lobovsky_2014/"
REFERENCES = {
    "P1": ("pressure_sensor1_y3mm.csv",),
    "P2": ("pressure_sensor2_y15mm.csv", "pressure_sensor2L_y15mm.csv"),
    "P3": ("pressure_sensor3_y30mm.csv",),
    "P4": ("pressure_sensor4_y80mm.csv",),
    "H1": ("water_level_H1_2.csv",),
    "H2": ("water_level_H2_3.csv", "water_level_H2_4.csv"),
    "H3": ("water_level_H3_3.csv", "water_level_H3_4.csv"),
    "H4": ("water_level_H4_4.csv", "water_level_H4_5.csv"),
}
PRESSURE_INTERVAL = 5.0e-4  # s
GAUGE_INTERVAL = 2.0e-3  # s
RISE_THRESHOLD = 0.1  # p/(rho g H) that marks the impact at a sensor
MEAN_WINDOW = (3.5, 5.5)  # t sqrt(g/H) of the mean pressure after the impact


class LobovskyGeometry(Section):
    column_length: float = Field(0.6, gt=0.0, description="water column length (m)")
    column_height: float = Field(H, gt=0.0, description="water column height H (m)")
    tank_length: float = Field(1.61, gt=0.0, description="tank length (m)")
    tank_height: float = Field(0.6, gt=0.0, description="height of the tank walls (m)")


def end_time_for(t_star: float, height: float = H) -> float:
    """Physical time (s) of ``t sqrt(g/H) = t_star``."""
    return t_star / np.sqrt(G / height)


def default_probes(tank_length: float = 1.61) -> list[ProbeSpec]:
    """Sensors P1-P4 on the downstream wall, gauges H1-H4."""
    probes = [ProbeSpec(name=name, type="point", position=[tank_length, y],
                        quantities=["pressure"], interval=PRESSURE_INTERVAL)
              for name, y in SENSORS.items()]
    probes += [ProbeSpec(name=name, type="gauge", x=x, interval=GAUGE_INTERVAL)
               for name, x in GAUGES.items()]
    return probes


class LobovskyParameters(Parameters):
    case: str = "dam-break-lobovsky"
    dim: Literal[2] = Field(2, description="number of space dimensions (2D only)")
    particle_distance: float = Field(
        0.01, gt=0.0, description="particle spacing d0 (m); tank_length must be a multiple")
    end_time: float = Field(end_time_for(END_T_STAR), gt=0.0,
                            description="end time (s): t sqrt(g/H) = 7")
    output_interval: float = Field(0.02, gt=0.0, description="time between outputs (s)")
    geometry: LobovskyGeometry = Field(default_factory=LobovskyGeometry)
    probes: list[ProbeSpec] = Field(default_factory=default_probes,
                                    description="sensors P1-P4 and gauges H1-H4")


def build(p: LobovskyParameters) -> CaseSetup:
    g = p.geometry
    d0 = p.particle_distance
    if g.column_length > g.tank_length:
        raise ValueError("geometry.column_length must not exceed geometry.tank_length")
    if g.column_height > g.tank_height:
        raise ValueError("geometry.column_height must not exceed geometry.tank_height")
    cells = g.tank_length / d0
    if abs(cells - round(cells)) > 1e-6 * cells:
        n = max(1, int(cells))
        raise ValueError(
            f"geometry.tank_length = {g.tank_length} m must be a whole number of "
            f"particle_distance = {d0} m so that the downstream wall lies where the "
            f"sensors are (e.g. {g.tank_length / (n + 1):.6g} or {g.tank_length / n:.6g} m)")
    water = fluid_block([0.0, 0.0], [g.column_length, g.column_height], d0)
    walls = tank([0.0, 0.0], [g.tank_length, g.column_height], d0, *wall_rows(p.scheme),
                 open_top=True, wall_top=g.tank_height)
    margin = 10 * d0
    lo = np.array([-margin, -margin])
    hi = np.array([g.tank_length + margin, 2 * g.tank_height])
    return CaseSetup(Particles.concatenate([water, walls]), bounds=(lo, hi),
                     wall_region=open_tank([0.0, 0.0], [g.tank_length, g.column_height]),
                     notes={"column_height": g.column_height,
                            "column_built_m": [round(g.column_length / d0) * d0,
                                               round(g.column_height / d0) * d0],
                            "time_scale_s": float(np.sqrt(g.column_height / G))})


def comparisons(parameters: dict) -> dict[str, Comparison]:
    """How each default probe is compared with the measurements (from parameters.json)."""
    height = float(parameters.get("geometry", {}).get("column_height", H))
    rho = float(parameters.get("density", 1000.0))
    t_scale = float(np.sqrt(G / height))
    out = {}
    for name, files in REFERENCES.items():
        refs = tuple(_DATA + f for f in files)
        if name in SENSORS:
            out[name] = Comparison("pressure_Pa", refs, t_scale, 1.0 / (rho * G * height),
                                   "t (g/H)^1/2", "p / (rho g H)")
        else:
            out[name] = Comparison("elevation_m", refs, t_scale, 1.0 / height,
                                   "t (g/H)^1/2", "h / H", fill_nan=0.0)
    return out


def rise_time(t_star: np.ndarray, p_star: np.ndarray, threshold: float = RISE_THRESHOLD):
    """First ``t sqrt(g/H)`` at which ``p/(rho g H)`` reaches ``threshold`` (NaN if never)."""
    hit = np.nonzero(np.nan_to_num(p_star) >= threshold)[0]
    return float(t_star[hit[0]]) if hit.size else float("nan")


def window_mean(t_star: np.ndarray, p_star: np.ndarray, window=MEAN_WINDOW) -> float:
    """Mean of ``p_star`` over ``window[0] <= t_star <= window[1]``, NaN as 0 (dry)."""
    sel = (t_star >= window[0]) & (t_star <= window[1])
    return float(np.nan_to_num(p_star[sel]).mean()) if sel.any() else float("nan")


def moving_mean(t: np.ndarray, x: np.ndarray, width: float) -> np.ndarray:
    """Mean of ``x`` over ``|t' - t| <= width/2`` at each ``t`` (uneven samples allowed)."""
    c = np.concatenate([[0.0], np.cumsum(x)])
    lo = np.searchsorted(t, t - width / 2, side="left")
    hi = np.searchsorted(t, t + width / 2, side="right")
    return (c[hi] - c[lo]) / (hi - lo)


NOISE_WIDTH = 0.1  # t sqrt(g/H): the moving mean the post-impact noise is taken about


def post_impact_noise(t_star: np.ndarray, p_star: np.ndarray, window=MEAN_WINDOW,
                      width: float = NOISE_WIDTH) -> float:
    """The noise of a sensor after the impact: the standard deviation of ``p_star`` about
    its moving mean over ``width`` (``0.1 t*``), over ``window`` (NaN as 0, dry)."""
    p_star = np.nan_to_num(np.asarray(p_star, dtype=float))
    t_star = np.asarray(t_star, dtype=float)
    sel = (t_star >= window[0]) & (t_star <= window[1])
    if not sel.any():
        return float("nan")
    smooth = moving_mean(t_star, p_star, width)
    return float(np.std(p_star[sel] - smooth[sel]))


def measured(sensor: str = "P1") -> tuple[float, float]:
    """``(rise time, mean over MEAN_WINDOW)`` of a sensor in the data file, normalised."""
    from ..data import load_reference

    _, data, _ = load_reference(_DATA + REFERENCES[sensor][0])
    return rise_time(data[:, 0], data[:, 1]), window_mean(data[:, 0], data[:, 1])


CASE = register(CaseDefinition(
    name="dam-break-lobovsky",
    summary="Lobovsky et al. (2014) dam break, H = 0.3 m, wall pressures and water levels, "
            "until t (g/H)^1/2 = 7",
    parameters=LobovskyParameters,
    build=build,
    comparisons=comparisons,
))
