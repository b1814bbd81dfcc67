"""What the pressure-solver tolerance does to the results.

Runs the same cases with the relative residual tolerance at 1e-4, 1e-5, 1e-6 and 1e-8 and
compares:

- the 2D dam break (``d0 = L/n``, default ``n = 40``) to ``T = 2.5``: the surge front
  ``Z(T)`` against the run at 1e-8 and against the original MPS result;
- still water (``hydrostatic``, 2D, to ``t = 1 s``): the pressure on the floor and of
  the fluid against ``rho g (H - y)``, and against the run at 1e-8.

Prints one JSON object (also written to ``--json FILE``)::

    python benchmarks/tolerance_study.py [--solver amg-cg] [--n 40] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from mpsflow.analysis import surge
from mpsflow.cases import get_case
from mpsflow.cases.dam_break import L_KO, end_time_for
from mpsflow.particles import FLUID
from mpsflow.simulation import Simulation

TOLERANCES = (1e-4, 1e-5, 1e-6, 1e-8)


def _simulation(case_name: str, solver: str, tolerance: float, **overrides) -> Simulation:
    """The case with the solver set through its parameters (a simulation replaces its
    solver from them after every checkpoint, the first written before the first step)."""
    case = get_case(case_name)
    p = case.parameters(**overrides, solver={"method": solver, "tolerance": tolerance})
    return Simulation(p, case.build(p))


def dam_break(solver: str, tolerance: float, n: int) -> dict:
    sim = _simulation("dam-break", solver, tolerance, particle_distance=L_KO / n,
                      end_time=end_time_for(2.5), output_interval=1.0)
    front = surge.FrontRecorder(sim, link=sim.params.scheme.number_density.radius)
    sim.callbacks.append(front)
    t0 = time.perf_counter()
    summary = sim.run()
    T, Z = surge.scaled(front.t, front.x, L_KO)
    rms, mean = surge.compare_with_references(T, Z)["Koshizuka & Oka 1996, MPS"]
    return {"T": T, "Z": Z, "rms_vs_mps": rms, "mean_vs_mps": mean,
            "iterations_mean": summary["solver_iterations_mean"],
            "steps": summary["steps"], "seconds": time.perf_counter() - t0}


def hydrostatic(solver: str, tolerance: float) -> dict:
    sim = _simulation("hydrostatic", solver, tolerance, end_time=1.0, output_interval=1.0)
    summary = sim.run()
    p = sim.particles
    H = sim.params.geometry.depth
    rho, g = sim.params.density, 9.81
    fluid = p.kind == FLUID
    exact = rho * g * (H - p.pos[fluid, -1])
    deep = exact > 0.5 * rho * g * H
    floor_exact = rho * g * H
    bottom = fluid & (p.pos[:, -1] < sim.params.particle_distance)
    return {"pressure": p.pressure.copy(),
            "floor_pressure_over_rho_g_H": float(p.pressure[bottom].mean() / floor_exact),
            "lower_half_rel_error": float(np.mean(p.pressure[fluid][deep] / exact[deep] - 1)),
            "iterations_mean": summary["solver_iterations_mean"], "steps": summary["steps"]}


def study(solver: str, n: int) -> dict:
    dams = {tol: dam_break(solver, tol, n) for tol in TOLERANCES}
    still = {tol: hydrostatic(solver, tol) for tol in TOLERANCES}
    ref_d, ref_h = dams[TOLERANCES[-1]], still[TOLERANCES[-1]]
    out = {"solver": solver, "dam_break_n": n, "rows": []}
    for tol in TOLERANCES:
        d, h = dams[tol], still[tol]
        common = min(len(d["Z"]), len(ref_d["Z"]))
        Tq = np.linspace(0.5, 2.5, 41)
        dz = np.interp(Tq, d["T"], d["Z"]) - np.interp(Tq, ref_d["T"], ref_d["Z"])
        dp = h["pressure"] - ref_h["pressure"]
        out["rows"].append({
            "tolerance": tol,
            "dam_break_iterations_mean": d["iterations_mean"],
            "dam_break_seconds": round(d["seconds"], 1),
            "front_Z_at_T_2_5": float(np.interp(2.5, d["T"], d["Z"])),
            "front_max_abs_diff_vs_1e-8": float(np.abs(dz).max()),
            "front_rms_vs_original_mps": d["rms_vs_mps"],
            "front_steps_compared": common,
            "hydrostatic_iterations_mean": h["iterations_mean"],
            "floor_pressure_over_rho_g_H": h["floor_pressure_over_rho_g_H"],
            "lower_half_pressure_rel_error": h["lower_half_rel_error"],
            "pressure_max_abs_diff_vs_1e-8_Pa": float(np.abs(dp).max()),
        })
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--solver", default="amg-cg")
    parser.add_argument("--n", type=int, default=40, help="dam break d0 = L/n")
    parser.add_argument("--json", help="also write the result here")
    args = parser.parse_args()
    result = study(args.solver, args.n)
    text = json.dumps(result, indent=2)
    print(text)
    if args.json:
        with open(args.json, "w") as fh:
            fh.write(text + "\n")


if __name__ == "__main__":
    main()
