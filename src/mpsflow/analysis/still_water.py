"""Still water in the built-in tank (case ``hydrostatic``), or in the ``dam-break`` tank
with the column filling it: one run, the numbers of the still-water acceptance tests
(``tests/test_hydrostatic.py``) and of the figure of ``docs/validation/hydrostatic.md``."""

from __future__ import annotations

import numpy as np

G = 9.81  # the case's gravity (m/s^2)


# the dam-break tank filled to the column's height (the Koshizuka & Oka tank, 0.584 m
# long, 0.146 m deep): the wide still tank
FILLED_DAM_BREAK = {"column_width": 0.584, "column_height": 0.146}


def tank_extent(case: str, p) -> tuple[float, float, float]:
    """``(width, depth, top)`` of the water at rest in ``case`` built from ``p`` (m): the
    ``hydrostatic`` tank with its top 3 d0 above the water, or the ``dam-break`` tank
    filled (:data:`FILLED_DAM_BREAK`) up to its walls' height."""
    g = p.geometry
    if case == "dam-break":
        return g.column_width, g.column_height, g.tank_height
    return g.width, g.depth, g.depth + 3 * p.particle_distance


def band_deviations(pressure: np.ndarray, height: np.ndarray, d0: float,
                    bands: int) -> float:
    """The sum of the squared deviations of ``pressure`` from the mean of each ``d0``
    band of ``height`` (band ``floor(y/d0) + 1``, clipped to ``0 .. bands - 1``): one
    sample of the pressure scatter of a still tank."""
    band = np.clip(np.floor(height / d0).astype(int) + 1, 0, bands - 1)
    count = np.bincount(band, minlength=bands)
    mean = np.bincount(band, weights=pressure, minlength=bands) / np.maximum(count, 1)
    return float(((pressure - mean[band]) ** 2).sum())


def run_tank(end_time: float = 1.0, mean_from: float = 0.5, case: str = "hydrostatic",
             **overrides) -> dict:
    """Run the tank to ``end_time`` (no field output) with case ``overrides``; ``case``
    ``"dam-break"`` is that tank with the column filling it (:data:`FILLED_DAM_BREAK`).

    Returns, in SI units: ``t`` and ``speed`` (the largest fluid speed after every
    step), ``vmax`` and ``vmax_t`` (the largest of them and when), ``outside`` (the most
    fluid particles outside the tank at once, its top taken 3 d0 above the water, or the
    dam-break tank's walls), ``y`` and ``p`` (each fluid particle's mean height and
    pressure from ``mean_from`` on), ``l2`` (the relative L2 error of those pressures
    against ``rho g (H - y)``), ``scatter`` (the RMS of the particles' pressures about
    the mean of their ``d0`` band of height, over particles and the steps from
    ``mean_from`` on, over ``rho g H``), ``limit`` (``0.02 sqrt(g H)``), ``fluid``,
    ``steps``, ``depth``, ``rho``, ``d0``.
    """
    from ..cases import get_case
    from ..particles import FLUID
    from ..simulation import Simulation

    built = get_case(case)
    if case == "dam-break":
        overrides["geometry"] = {**FILLED_DAM_BREAK, **overrides.get("geometry", {})}
    p = built.parameters(end_time=end_time, output_interval=end_time, **overrides)
    setup = built.build(p)
    fluid = setup.particles.kind == FLUID
    sim = Simulation(p, setup)
    d0 = p.particle_distance
    width, depth, top = tank_extent(case, p)
    rho_g_h = p.density * G * depth
    bands = int(np.ceil(top / d0)) + 2
    t, speed = [], []
    acc = {"p": 0.0, "y": 0.0, "samples": 0, "outside": 0, "sq": 0.0, "count": 0}

    def record(sim, info):
        pos, vel = sim.particles.pos[fluid], sim.particles.vel[fluid]
        t.append(sim.time)
        speed.append(float(np.sqrt((vel**2).sum(axis=1)).max()))
        inside = ((pos[:, 0] >= 0.0) & (pos[:, 0] <= width) & (pos[:, -1] >= 0.0)
                  & (pos[:, -1] <= top))
        acc["outside"] = max(acc["outside"], int((~inside).sum()))
        if sim.time >= mean_from - 1e-9:
            pressure = sim.particles.pressure[fluid]
            acc["p"] = acc["p"] + pressure
            acc["y"] = acc["y"] + pos[:, -1]
            acc["samples"] += 1
            acc["sq"] += band_deviations(pressure, pos[:, -1], d0, bands)
            acc["count"] += pressure.size

    sim.callbacks.append(record)
    sim.run()
    y = acc["y"] / acc["samples"]
    p_mean = acc["p"] / acc["samples"]
    exact = p.density * G * (depth - y)
    speed = np.array(speed)
    k = int(np.argmax(speed))
    return {
        "t": np.array(t), "speed": speed, "vmax": float(speed[k]), "vmax_t": t[k],
        "outside": acc["outside"], "y": y, "p": p_mean,
        "l2": float(np.linalg.norm(p_mean - exact) / np.linalg.norm(exact)),
        "scatter": float(np.sqrt(acc["sq"] / acc["count"]) / rho_g_h),
        "limit": 0.02 * np.sqrt(G * depth), "fluid": int(fluid.sum()),
        "steps": sim.stats.steps, "depth": depth, "rho": p.density, "d0": d0,
    }
