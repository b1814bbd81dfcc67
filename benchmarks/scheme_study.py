"""Candidate MPS schemes measured against the experiments and the exact still-water state.

A scheme configuration is a ``[scheme]`` table (:mod:`mpsflow.scheme`), either one of
:data:`SCHEMES` by name or a JSON object; each names the named scheme it starts from, so
the same scheme runs in every case whatever the case's own.  Each metric is a function
below; each prints one JSON line with the scheme, its overrides, the resolution, the
physical time, the tree and the date, so runs are comparable::

    python benchmarks/scheme_study.py --scheme gotoh-1999 --metric still-hydrostatic
    python benchmarks/scheme_study.py --scheme '{"name": "gotoh-1999", "gradient":
        {"kind": "stabilized"}}' --metric dam-break --n 20
    python benchmarks/scheme_study.py --scheme stabilized-mixed --metric all --quick
    python benchmarks/scheme_study.py --scheme gotoh-1999 --metric dam-break \
        --set turbulence=sps --set scheme.walls.kind=mirror

``--set KEY=VALUE`` (repeatable; dotted keys, TOML literal values as for ``mpsflow run
--set``) overrides case parameters in every metric; a ``scheme.*`` key changes the chosen
scheme.  The JSON line records them (``set``).

Metrics (the issue "One modern MPS scheme for every case"):

- ``still-hydrostatic``: the ``hydrostatic`` case (``W = H = 0.2 m``, ``d0`` from
  ``--d0``, default 1 cm); ``still-dam-break``: the ``dam-break`` case with the column
  filling the tank (``0.584 x 0.146 m``, ``d0 = L/--n``, default L/20 = 7.3 mm).  Both with
  the adaptive step at the default ``cfl`` and no ``dt_max``, to ``--time`` seconds
  (default 3).  Measured from ``t = 0.5 s``: the largest fluid speed over
  ``sqrt(g H)``; the time-mean pressure error (relative L2 of each particle's time-mean
  pressure against ``rho g (H - y)`` at its time-mean height, as
  :mod:`mpsflow.analysis.still_water`); the pressure scatter (RMS, over particles and
  steps, of each particle's pressure about the mean of the particles in its ``d0`` depth
  band at that step) over ``rho g H``; the most fluid particles outside the tank at once
  (the walls' box, its top the top of the side walls); and the largest speed over the
  whole run over ``sqrt(g H)`` (all a run that stops before 0.5 s leaves).
- ``dam-break``: the ``dam-break`` front ``Z(T)`` (:mod:`mpsflow.analysis.surge`) at
  ``d0 = L/--n`` to ``T = 2.5``: RMS and mean relative difference over
  ``0.5 <= T <= 2.5`` against the Koshizuka & Oka experiment, both Martin & Moyce series
  and the original MPS; and ``energy_loss``, the share of the released potential energy
  that is lost other than by viscosity by ``T = 2.5`` (before the impact, where an
  inviscid collapse loses none; :mod:`mpsflow.analysis.energy`).  ``--front-depth K``
  and ``--front-link X`` (repeatable) add the same errors for other front definitions
  (``fronts``: the leading particle where the layer is at least K particles deep; the
  cluster link X d0), ``--save-front FILE.npz`` the series ``T, Z`` of every definition
  and the leading particle's height over ``d0`` and speed (``lead_y_over_d0``, ``lead_u``).
  ``--fit-delay`` adds a diagnostic (``delay_fit``), not a metric: for each experiment,
  the delay ``dT`` of the simulated series (``Z(T - dT)``, ``0 <= dT <= 0.8``) with the
  least RMS error, and that error; how much of the error a shifted time origin explains.
- ``lobovsky``: ``dam-break-lobovsky`` at ``d0 = --lobovsky-d0`` (default 1.61/80 m;
  10 mm is the case default) to ``t* = 5.6``: sensor 1's impact time (``p* >= 0.1``)
  against the measured 2.444, its mean over ``3.5 <= t* <= 5.5`` against 0.671, and its
  noise there (std of ``p*`` about its ``0.1 t*`` moving mean); sensors 2-4's means over
  the same window against theirs, and gauges H1-H4's largest water-level error up to
  ``t* = 5`` over ``H``.

A run stopped by the health checks (or a still tank faster than ``sqrt(g H)``) reports
``"failed"`` with the message and the time reached; the metrics then cover the run up to
the stop.  Unstable runs are chaotic: the time of a failure moves from run to run.
"""

from __future__ import annotations

import argparse
import datetime
import json
import subprocess
import time
from pathlib import Path

import numpy as np

G = 9.81
RHO = 1000.0

# the candidates: [scheme] tables, each starting from a named scheme of mpsflow.scheme (so
# the same scheme runs in every case, whatever the case's own scheme)
SCHEMES: dict[str, dict] = {
    # Gotoh et al. (1999) / Koshizuka et al.: the library default
    "gotoh-1999": {"name": "gotoh-1999"},
    # the still-water remedy of docs/model.md section 5 (the hydrostatic case's scheme)
    "stabilized-mixed": {"name": "stabilized-mixed"},
    # its gradient with the paper's density source
    "stabilized-density": {"name": "gotoh-1999",
                           "gradient": {"kind": "stabilized", "surface_walls": False}},
    # its gradient with the mixed source at the paper's relaxation
    "stabilized-mixed-0.2": {"name": "stabilized-mixed", "source": {"relaxation": 0.2}},
    # the paper's minimum gradient with the mixed source (Tanaka & Masunaga 2010)
    "minimum-mixed-0.05": {"name": "gotoh-1999",
                           "source": {"kind": "mixed", "relaxation": 0.05}},
    # the remedy with the PPE Laplacian corrected towards the divergence of the gradient
    # (physics/consistency.py, three solves a step) and a weak density term
    "consistent-0.005": {"name": "stabilized-mixed", "source": {"relaxation": 0.005},
                         "laplacian": {"correction": "gradient-divergence",
                                       "correction_passes": 3}},
    # consistent-0.005 with the dynamic stabilization at 0.95 d0 (Tsuruta et al. 2013)
    # in place of the collision: the named scheme "consistent" (the hydrostatic case's)
    "consistent": {"name": "consistent"},
    # the quietest in the Lobovsky impact (docs/model.md section 6): the 1999 gradient with
    # the error-compensating source (its rate scaled to the lattice), Lind shifting and
    # the dynamic stabilization at 0.9 d0
    "ecs-lind-ds": {"name": "gotoh-1999", "source": {"kind": "ecs", "rate_scale": "lattice"},
                    "shifting": {"kind": "lind"},
                    "collision": {"kind": "dynamic", "distance": 0.9}},
}
SCHEMES["consistent-0.05"] = {**SCHEMES["consistent-0.005"], "source": {"relaxation": 0.05}}
# each of them without shifting also with the Fickian shifting of Lind et al. (2012),
# coefficient A = 2
SCHEMES.update({f"{name}+lind": {**scheme, "shifting": {"kind": "lind", "coefficient": 2.0}}
                for name, scheme in list(SCHEMES.items()) if "shifting" not in scheme})


def tree() -> str:
    """The commit the run was made on (``+dirty`` with uncommitted changes)."""
    root = Path(__file__).resolve().parents[1]
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root, text=True,
                              capture_output=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=root, text=True, capture_output=True).stdout.strip()
        return head + ("+dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def case_parameters(case, sets: dict | None = None, **kwargs):
    """``case.parameters(**kwargs)`` with the ``--set`` tree ``sets`` merged over them
    (a ``scheme`` subtree into the chosen scheme)."""
    from mpsflow.trees import deep_merge

    return case.parameters(**deep_merge(kwargs, sets or {}))


class Diverged(RuntimeError):
    """A still tank went past the speed at which the run is given up."""


def _run(sim, end_time: float | None = None) -> str | None:
    """Run ``sim``; the message of the health check or :class:`Diverged` that stopped
    it, else None."""
    from mpsflow.health import SimulationError

    try:
        sim.run(end_time)
    except (SimulationError, Diverged) as exc:
        return str(exc).splitlines()[0]
    return None


def still_tank(scheme: dict, case_name: str, d0: float, end_time: float,
               mean_from: float = 0.5, threads: int | None = None,
               dt_max: float | None = None, give_up: float = 1.0, dim: int = 2,
               sets: dict | None = None) -> dict:
    """Still water in ``hydrostatic`` or in ``dam-break`` with the column filling the tank
    (adaptive step at the default ``cfl``, no ``dt_max`` unless given); the metrics of the
    module doc.  The run is given up (``"failed"``) once a fluid particle is faster than
    ``give_up sqrt(g H)`` (a diverging tank slows to a crawl before the health checks
    stop it).  ``dim = 3``: the ``hydrostatic`` tank in 3D (its ``geometry.length`` deep)."""
    from mpsflow.analysis.still_water import FILLED_DAM_BREAK, band_deviations, tank_extent
    from mpsflow.cases import get_case
    from mpsflow.particles import FLUID
    from mpsflow.simulation import Simulation

    case = get_case(case_name)
    extra = {}
    if case_name == "dam-break":
        extra["geometry"] = dict(FILLED_DAM_BREAK)
    if dim == 3:
        extra.update(dim=3, gravity=[0.0, 0.0, -G])
    p = case_parameters(case, sets, particle_distance=d0, end_time=end_time,
                        output_interval=end_time, dt_max=dt_max, threads=threads,
                        scheme=scheme, **extra)
    width, depth, top = tank_extent(case_name, p)
    setup = case.build(p)
    fluid = setup.particles.kind == FLUID
    sim = Simulation(p, setup)
    acc = {"p": 0.0, "y": 0.0, "samples": 0, "outside": 0, "vmax": 0.0, "sq": 0.0,
           "count": 0, "dt": [], "vmax_all": 0.0}
    nbins = int(np.ceil((depth + 3 * d0) / d0)) + 2

    def record(sim, info):
        part = sim.particles
        pos, vel = part.pos[fluid], part.vel[fluid]
        acc["dt"].append(info.dt)
        inside = ((pos[:, 0] >= 0.0) & (pos[:, 0] <= width) & (pos[:, -1] >= 0.0)
                  & (pos[:, -1] <= top))
        acc["outside"] = max(acc["outside"], int((~inside).sum()))
        speed = float(np.sqrt((vel**2).sum(axis=1)).max())
        acc["vmax_all"] = max(acc["vmax_all"], speed)
        if sim.time >= mean_from - 1e-9:
            acc["vmax"] = max(acc["vmax"], speed)
        if speed > give_up * np.sqrt(G * depth):
            raise Diverged(f"t = {sim.time:.4g} s: fluid speed {speed:.3g} m/s, above "
                           f"{give_up:g} sqrt(g H): given up")
        if sim.time < mean_from - 1e-9:
            return
        pr = part.pressure[fluid]
        acc["p"] = acc["p"] + pr
        acc["y"] = acc["y"] + pos[:, -1]
        acc["samples"] += 1
        acc["sq"] += band_deviations(pr, pos[:, -1], d0, nbins)
        acc["count"] += pr.size

    sim.callbacks.append(record)
    t0 = time.perf_counter()
    failed = _run(sim)
    wall = time.perf_counter() - t0
    energy = sim.summary()["energy"]
    mechanical = next(r for r in sim.recorders if hasattr(r, "summary_items")).data()
    out = {"case": case_name, "dim": dim, "d0": d0, "dt_max": dt_max, "depth": depth,
           "fluid": int(fluid.sum()),
           # a tank at rest can only lose energy: the largest gain over the run, and the
           # end, over the initial potential energy above the floor
           "energy_gain_max": float(np.max(mechanical["mechanical_J"]))
           / energy["potential_scale_J"],
           "energy_end": energy["mechanical_J"] / energy["potential_scale_J"],
           "end_time": end_time, "time_reached": sim.time, "steps": sim.stats.steps,
           "mean_dt": float(np.mean(acc["dt"])) if acc["dt"] else None,
           "lost": acc["outside"], "wall_s": round(wall, 1),
           "vmax_whole_run_over_sqrt_gH": acc["vmax_all"] / np.sqrt(G * depth)}
    if acc["samples"]:
        y = acc["y"] / acc["samples"]
        p_mean = acc["p"] / acc["samples"]
        exact = RHO * G * (depth - y)
        out.update(
            vmax_over_sqrt_gH=acc["vmax"] / np.sqrt(G * depth),
            pressure_l2=float(np.linalg.norm(p_mean - exact) / np.linalg.norm(exact)),
            pressure_scatter=float(np.sqrt(acc["sq"] / acc["count"]) / (RHO * G * depth)))
    if failed:
        out["failed"] = failed
    return out


def dam_break(scheme: dict, n: int, threads: int | None = None, sets: dict | None = None,
              depths: tuple = (), links: tuple = (), save: Path | None = None,
              fit_delay: bool = False) -> dict:
    """The ``dam-break`` front at ``d0 = L/n`` to ``T = 2.5`` against every reference;
    ``depths``, ``links``: other front definitions (``fronts``), ``save``: an ``.npz``
    of every definition's ``T, Z``."""
    from mpsflow.analysis import surge
    from mpsflow.cases import get_case
    from mpsflow.cases.dam_break import L_KO, end_time_for
    from mpsflow.simulation import Simulation

    case = get_case("dam-break")
    p = case_parameters(case, sets, particle_distance=L_KO / n, end_time=end_time_for(2.5),
                        output_interval=1.0, threads=threads, scheme=scheme)
    sim = Simulation(p, case.build(p))
    front = surge.FrontRecorder(sim, link=p.scheme.number_density.radius)
    sim.callbacks.append(front)
    others = {f"depth{k:g}": surge.FrontRecorder(sim, link=p.scheme.number_density.radius,
                                                 min_depth=k) for k in depths}
    others.update({f"link{x:g}": surge.FrontRecorder(sim, link=x) for x in links})
    sim.callbacks.extend(others.values())
    lead: dict[str, list] = {"y": [], "u": []}
    if save is not None:  # the leading particle's height above the floor and speed

        def leading(sim, info=None):
            part = sim.particles
            pos, vel = part.pos[part.fluid], part.vel[part.fluid]
            main = np.flatnonzero(surge.largest_cluster(pos, front.link * front.d0))
            i = main[np.argmax(pos[main, 0])]
            lead["y"].append(pos[i, -1])
            lead["u"].append(vel[i, 0])

        leading(sim)
        sim.callbacks.append(leading)
    t0 = time.perf_counter()
    failed = _run(sim)
    wall = time.perf_counter() - t0
    T, Z = surge.scaled(front.t, front.x, L_KO)
    out = {"n": n, "d0": L_KO / n, "T_reached": float(T[-1]), "steps": sim.stats.steps,
           "wall_s": round(wall, 1)}
    # before the front reaches the far wall an inviscid collapse keeps its energy: the
    # share of the released potential energy the scheme has lost by the end (T = 2.5)
    energy = sim.summary()["energy"]
    if energy["potential_J"] < 0.0:
        out["energy_loss"] = -energy["other_J"] / -energy["potential_J"]
    short = {"Koshizuka & Oka 1996, experiment": "ko_experiment",
             "Martin & Moyce 1952, a = 1.125 in": "mm_1.125in",
             "Martin & Moyce 1952, a = 2.25 in": "mm_2.25in",
             "Koshizuka & Oka 1996, MPS": "ko_mps"}
    series = {"T": T, "Z": Z}
    if not failed:
        for name, (rms, mean) in surge.compare_with_references(T, Z).items():
            out[short[name]] = {"rms": rms, "mean": mean}
        if fit_delay:
            out["delay_fit"] = {short[name]: delay_fit(T, Z, *surge.reference_front(name))
                                for name in short if name != "Koshizuka & Oka 1996, MPS"}
        if others:
            out["fronts"] = {}
        for key, rec in others.items():
            _, Zk = surge.scaled(rec.t, rec.x, L_KO)
            series[f"Z_{key}"] = Zk
            out["fronts"][key] = {short[name]: {"rms": rms, "mean": mean} for name, (rms, mean)
                                  in surge.compare_with_references(T, Zk).items()}
    else:
        out["failed"] = failed
    if save is not None:
        np.savez(save, lead_y_over_d0=np.array(lead["y"]) / (L_KO / n),
                 lead_u=np.array(lead["u"]), **series)
    return out


def delay_fit(T, Z, T_ref, Z_ref, largest: float = 0.8) -> dict:
    """The delay ``dT`` in ``[0, largest]`` of the simulated front (``Z(T - dT)``) with the
    least RMS relative error against ``(T_ref, Z_ref)``, and that error."""
    from scipy.optimize import minimize_scalar

    from mpsflow.analysis import surge

    T = np.asarray(T)
    best = minimize_scalar(lambda d: surge.rms_relative_error(T + d, Z, T_ref, Z_ref),
                           bounds=(0.0, largest), method="bounded", options={"xatol": 1e-3})
    return {"dT": float(best.x), "rms": float(best.fun)}


def lobovsky(scheme: dict, d0: float, end_t_star: float = 5.6,
             threads: int | None = None, sets: dict | None = None) -> dict:
    """Sensor 1 of ``dam-break-lobovsky`` at ``d0``: impact time, plateau mean, noise."""
    from mpsflow.cases import get_case
    from mpsflow.cases import lobovsky as lob
    from mpsflow.simulation import Simulation

    case = get_case("dam-break-lobovsky")
    p = case_parameters(case, sets, particle_distance=d0,
                        end_time=lob.end_time_for(end_t_star), output_interval=0.1,
                        threads=threads, scheme=scheme)
    sim = Simulation(p, case.build(p), None)
    t0 = time.perf_counter()
    failed = _run(sim)
    wall = time.perf_counter() - t0
    data = next(r for r in sim.recorders if r.spec.name == "P1").data()
    t_star = np.asarray(data["time_s"]) * np.sqrt(lob.G / lob.H)
    p_star = np.nan_to_num(np.asarray(data["pressure_Pa"]) / (p.density * lob.G * lob.H))
    rise_ref, mean_ref = lob.measured("P1")
    out = {"d0": d0, "t_star_reached": float(sim.time * np.sqrt(lob.G / lob.H)),
           "steps": sim.stats.steps, "wall_s": round(wall, 1),
           "impact_t_star": lob.rise_time(t_star, p_star), "impact_measured": rise_ref,
           "plateau_mean": lob.window_mean(t_star, p_star), "plateau_measured": mean_ref}
    out["plateau_ratio"] = out["plateau_mean"] / mean_ref
    sel = (t_star >= lob.MEAN_WINDOW[0]) & (t_star <= lob.MEAN_WINDOW[1])
    if sel.any():
        out["noise_std"] = lob.post_impact_noise(t_star, p_star)
        out["std"] = float(np.std(p_star[sel]))
    out.update(lobovsky_others(sim, lob, p.density))
    if failed:
        out["failed"] = failed
    return out


def lobovsky_others(sim, lob, density: float) -> dict:
    """Sensors 2-4 (plateau over ``MEAN_WINDOW`` against the measured one, the issue's
    target within 15 %) and gauges H1-H4 (largest ``|h - h_measured|/H`` up to ``t* = 5``,
    the target 0.02, against the first record of each gauge)."""
    from mpsflow.data import load_reference

    out = {}
    scale = np.sqrt(lob.G / lob.H)
    for name in ("P2", "P3", "P4"):
        data = next(r for r in sim.recorders if r.spec.name == name).data()
        t_star = np.asarray(data["time_s"]) * scale
        p_star = np.nan_to_num(np.asarray(data["pressure_Pa"]) / (density * lob.G * lob.H))
        out[f"{name}_plateau_ratio"] = lob.window_mean(t_star, p_star) / lob.measured(name)[1]
    for name in lob.GAUGES:
        data = next(r for r in sim.recorders if r.spec.name == name).data()
        t_star = np.asarray(data["time_s"]) * scale
        h_star = np.nan_to_num(np.asarray(data["elevation_m"]) / lob.H)
        _, ref, _ = load_reference(lob._DATA + lob.REFERENCES[name][0])
        sel = t_star <= 5.0
        if sel.any():
            measured = np.interp(t_star[sel], ref[:, 0], ref[:, 1])
            out[f"{name}_max_error"] = float(np.max(np.abs(h_star[sel] - measured)))
    return out


METRICS = ("still-hydrostatic", "still-dam-break", "dam-break", "lobovsky")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scheme", default="gotoh-1999",
                    help=f"a preset ({', '.join(SCHEMES)}) or a JSON object of overrides")
    ap.add_argument("--metric", action="append", choices=METRICS + ("all",),
                    help="metric to run (repeatable; default all)")
    ap.add_argument("--time", type=float, default=3.0, help="still-tank physical time (s)")
    ap.add_argument("--dt-max", type=float, default=None,
                    help="still tanks: an upper bound of the step (s; the issue's measure has"
                    " none)")
    ap.add_argument("--d0", type=float, default=0.01, help="hydrostatic tank d0 (m)")
    ap.add_argument("--n", type=int, action="append",
                    help="dam break (and its still tank) d0 = L/n (repeatable; default 20)")
    ap.add_argument("--lobovsky-d0", type=float, default=1.61 / 80, help="Lobovsky d0 (m)")
    ap.add_argument("--threads", type=int, default=None, help="numba threads")
    ap.add_argument("--dim", type=int, choices=(2, 3), default=2,
                    help="still-hydrostatic: the tank in 2D or 3D")
    ap.add_argument("--set", "-s", dest="set", action="append", default=[],
                    metavar="KEY=VALUE", help="override a case parameter in every metric,"
                    " e.g. --set turbulence=sps --set sps.cs=0.15 (repeatable)")
    ap.add_argument("--front-depth", type=float, action="append", default=[],
                    metavar="K", help="dam break: also the front where the layer is at least"
                    " K particles deep (repeatable)")
    ap.add_argument("--front-link", type=float, action="append", default=[],
                    metavar="X", help="dam break: also the front with cluster link X d0"
                    " (repeatable)")
    ap.add_argument("--fit-delay", action="store_true",
                    help="dam break: also the delay of the simulated front that fits each"
                    " experiment best (a diagnostic)")
    ap.add_argument("--save-front", type=Path, metavar="FILE.npz",
                    help="dam break: save T and every front definition's Z (one n only)")
    ap.add_argument("--json", type=Path, help="also append the lines to this file")
    args = ap.parse_args(argv)

    if args.scheme in SCHEMES:
        name, scheme = args.scheme, dict(SCHEMES[args.scheme])
    else:
        scheme = json.loads(args.scheme)
        name = "custom"
    metrics = args.metric or ["all"]
    if "all" in metrics:
        metrics = list(METRICS)
    ns = args.n or [20]
    from mpsflow.cases.dam_break import L_KO
    from mpsflow.config import overrides_tree

    sets = overrides_tree(args.set)
    stamp = {"scheme": name, "overrides": scheme, "set": args.set, "tree": tree(),
             "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M")}
    for metric in metrics:
        if metric == "still-hydrostatic":
            results = [still_tank(scheme, "hydrostatic", args.d0, args.time,
                                  threads=args.threads, dt_max=args.dt_max, dim=args.dim,
                                  sets=sets)]
        elif metric == "still-dam-break":
            results = [still_tank(scheme, "dam-break", L_KO / n, args.time,
                                  threads=args.threads, dt_max=args.dt_max, sets=sets)
                       for n in ns]
        elif metric == "dam-break":
            results = [dam_break(scheme, n, threads=args.threads, sets=sets,
                                 depths=tuple(args.front_depth),
                                 links=tuple(args.front_link), save=args.save_front,
                                 fit_delay=args.fit_delay)
                       for n in ns]
        else:
            results = [lobovsky(scheme, args.lobovsky_d0, threads=args.threads, sets=sets)]
        for r in results:
            line = json.dumps({"metric": metric, **stamp, **r}, default=float)
            print(line, flush=True)
            if args.json:
                with open(args.json, "a") as f:
                    f.write(line + "\n")


if __name__ == "__main__":
    main()
