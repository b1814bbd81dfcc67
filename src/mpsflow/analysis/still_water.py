"""Still water in the built-in tank (case ``hydrostatic``): one run, the numbers of the
hydrostatic acceptance test (``tests/test_hydrostatic.py``) and of the figure of
``docs/validation/hydrostatic.md``."""

from __future__ import annotations

import numpy as np

G = 9.81  # the case's gravity (m/s^2)


def run_tank(end_time: float = 1.0, mean_from: float = 0.5, **overrides) -> dict:
    """Run the tank to ``end_time`` (no field output) with case ``overrides``.

    Returns, in SI units: ``t`` and ``speed`` (the largest fluid speed after every
    step), ``vmax`` and ``vmax_t`` (the largest of them and when), ``outside`` (the most
    fluid particles outside the tank at once, its top taken 3 d0 above the water),
    ``y`` and ``p`` (each fluid particle's mean height and pressure from ``mean_from``
    on), ``l2`` (the relative L2 error of those pressures against ``rho g (H - y)``),
    ``limit`` (``0.02 sqrt(g H)``), ``fluid``, ``steps``, ``depth``, ``rho``, ``d0``.
    """
    from ..cases import get_case
    from ..particles import FLUID
    from ..simulation import Simulation

    case = get_case("hydrostatic")
    p = case.parameters(end_time=end_time, output_interval=end_time, **overrides)
    setup = case.build(p)
    fluid = setup.particles.kind == FLUID
    sim = Simulation(p, setup)
    width, depth, d0 = p.geometry.width, p.geometry.depth, p.particle_distance
    t, speed = [], []
    acc = {"p": 0.0, "y": 0.0, "samples": 0, "outside": 0}

    def record(sim, info):
        pos, vel = sim.particles.pos[fluid], sim.particles.vel[fluid]
        t.append(sim.time)
        speed.append(float(np.sqrt((vel**2).sum(axis=1)).max()))
        inside = ((pos[:, 0] >= 0.0) & (pos[:, 0] <= width) & (pos[:, -1] >= 0.0)
                  & (pos[:, -1] <= depth + 3 * d0))
        acc["outside"] = max(acc["outside"], int((~inside).sum()))
        if sim.time >= mean_from - 1e-9:
            acc["p"] = acc["p"] + sim.particles.pressure[fluid]
            acc["y"] = acc["y"] + pos[:, -1]
            acc["samples"] += 1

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
        "limit": 0.02 * np.sqrt(G * depth), "fluid": int(fluid.sum()),
        "steps": sim.stats.steps, "depth": depth, "rho": p.density, "d0": d0,
    }
