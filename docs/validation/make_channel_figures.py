"""Figure and table of ``channel-flows.md``: start-up Couette and Poiseuille flow.

Runs both cases (laminar, ``L/25`` by default) to the checkpoint times of Morris, Fox
& Zhu (1997), prints the errors at ``y = L/2`` and ``L/4`` and writes
``channel_flows.png`` beside this script; ``--fine N`` adds the table of an ``L/N`` run::

    python docs/validation/make_channel_figures.py [--across 25] [--steady 1.0] [--fine 80]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from mpsflow.analysis.channel import (  # noqa: E402
    binned_profile,
    couette_startup,
    lattice_wall_offset,
    poiseuille_max,
    poiseuille_startup,
    profile_at,
)
from mpsflow.cases import get_case  # noqa: E402
from mpsflow.simulation import Simulation  # noqa: E402

TIMES = (0.0225, 0.045, 0.1125, 0.225)


def run(case: str, n_across: int, times) -> tuple[object, dict]:
    """Row-binned fluid velocity ``u`` of ``case`` at each of ``times``."""
    definition = get_case(case)
    p0 = definition.parameters()
    d0 = p0.geometry.height / n_across
    p = definition.parameters(particle_distance=d0, threads=1, end_time=max(times),
                              output={"vtu": False}, geometry={"length": 12 * d0})
    sim = Simulation(p, definition.build(p))
    out = {}
    for t in times:
        sim.run(t)
        fluid = sim.particles.fluid
        out[t] = binned_profile(sim.particles.pos[fluid, -1], sim.particles.vel[fluid, 0],
                                0.0, p.geometry.height, n_across)[:2]
    return p, out


def errors(case: str, p, prof, t) -> str:
    """Error at the checkpoints: Couette in % of ``V`` at ``L/2``, ``L/4`` and the largest
    over the particle rows; Poiseuille ``u(L/2)`` in % of the series, for walls at 0 and
    ``L`` and for walls at the lattice offset."""
    centres, u = prof[t]
    L, nu = p.geometry.height, p.viscosity
    if case == "couette":
        V = p.geometry.wall_speed
        y = np.array([L / 2, L / 4])
        err = 100 * (profile_at(centres, u, y) - couette_startup(y, t, L, V, nu)) / V
        rows = 100 * np.nanmax(np.abs(u - couette_startup(centres, t, L, V, nu))) / V
        return f"L/2 {err[0]:+.2f}  L/4 {err[1]:+.2f}  largest over the rows {rows:.2f}"
    force = p.gravity[0]
    got = profile_at(centres, u, L / 2)[0]
    width = L + 2 * lattice_wall_offset(p.scheme.laplacian.radius) * p.particle_distance
    nominal = poiseuille_startup(L / 2, t, L, force, nu)[0]
    offset = poiseuille_startup(width / 2, t, width, force, nu)[0]
    return (f"{got / poiseuille_max(L, force, nu):.4f} series "
            f"{nominal / poiseuille_max(L, force, nu):.4f} {100 * (got / nominal - 1):+.2f} | "
            f"{100 * (got / offset - 1):+.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--across", type=int, default=25, help="particles across the channel")
    ap.add_argument("--steady", type=float, default=1.0, help="last time shown (s)")
    ap.add_argument("--fine", type=int, default=0, help="also tabulate an L/FINE run")
    ap.add_argument("--out", type=Path, default=Path(__file__).with_name("channel_flows.png"))
    args = ap.parse_args()
    times = (*TIMES, args.steady)
    fig, axes = plt.subplots(1, 2, figsize=(9.0, 3.8), sharey=True)
    fine_y = np.linspace(0.0, 1.0, 201)
    colours = plt.cm.viridis(np.linspace(0.0, 0.85, len(times)))

    start = time.perf_counter()
    p, prof = run("couette", args.across, times)
    L, V, nu = p.geometry.height, p.geometry.wall_speed, p.viscosity
    print(f"couette L/{args.across} ({time.perf_counter() - start:.0f} s): error in % of V")
    for t, c in zip(times, colours, strict=True):
        centres, u = prof[t]
        print(f"  t = {t:<7g} {errors('couette', p, prof, t)}")
        axes[0].plot(couette_startup(fine_y * L, t, L, V, nu) / V, fine_y, color=c, lw=1.2,
                     label=f"t = {t:g} s")
        axes[0].plot(u / V, centres / L, "o", ms=3, color=c, mfc="none")

    start = time.perf_counter()
    p, prof = run("poiseuille", args.across, times)
    L, force, nu = p.geometry.height, p.gravity[0], p.viscosity
    offset = lattice_wall_offset(p.scheme.laplacian.radius)
    u_max = poiseuille_max(L, force, nu)
    width = L + 2 * offset * p.particle_distance
    print(f"poiseuille L/{args.across} ({time.perf_counter() - start:.0f} s): "
          "u(L/2)/u_max, error in % of the series value (walls at 0, L | offset walls)")
    for t, c in zip(times, colours, strict=True):
        centres, u = prof[t]
        print(f"  t = {t:<7g} {errors('poiseuille', p, prof, t)}")
        axes[1].plot(poiseuille_startup(fine_y * L, t, L, force, nu) / u_max, fine_y,
                     color=c, lw=1.2)
        shifted = poiseuille_startup(fine_y * L + (width - L) / 2, t, width, force, nu)
        axes[1].plot(shifted / u_max, fine_y, color=c, lw=0.8, ls="--")
        axes[1].plot(u / u_max, centres / L, "o", ms=3, color=c, mfc="none")

    axes[0].set(xlabel="u / V", ylabel="y / L", title="Couette start-up")
    axes[1].set(xlabel="u / u_max", title="Poiseuille start-up")
    axes[0].legend(fontsize=7, loc="upper left", frameon=False)
    axes[1].text(0.5, 0.03, f"o  MPS, L/{args.across}\n-  series, walls at 0 and L\n"
                 f"--  series, walls {offset:.3f} d0 further out", fontsize=7,
                 transform=axes[1].transAxes)
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.set_ylim(0.0, 1.0)
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")
    if args.fine:
        for case in ("couette", "poiseuille"):
            start = time.perf_counter()
            p, prof = run(case, args.fine, TIMES)
            print(f"{case} L/{args.fine} ({time.perf_counter() - start:.0f} s)")
            for t in TIMES:
                print(f"  t = {t:<7g} {errors(case, p, prof, t)}")


if __name__ == "__main__":
    main()
