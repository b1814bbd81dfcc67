"""Linear stability of one MPS step around a settled still-water state.

The step map ``(r, u) -> (r', u')`` of the fluid particles (walls fixed) is the library's
own :func:`mpsflow.step.step` on a model from :func:`mpsflow.build.build`; only the
pressure solver is replaced by a direct sparse solve, so that the Jacobian is that of the
discrete scheme and not of a Krylov tolerance.  Procedure, per scheme and time step:

1. settle: iterate the step with the velocities reset to zero after every step until the
   positions stop moving (a fixed point of the step map with ``u = 0``; its residual, the
   largest ``|u'|`` of one step from it, is printed as ``fixed_point_speed``);
2. build the Jacobian by central differences in every fluid position (``eps d0``) and
   velocity (``eps d0/dt``);
3. its eigenvalues ``mu``: the growth rate ``ln|mu|/dt`` (1/s), the angular frequency
   ``arg(mu)/dt``, and the shape of the leading modes: the share of the displacement that
   is horizontal, the fluid row (0 = the row next to the floor) holding most of it, the
   share of it in the row means (whole rows sliding) and the correlation of the row-mean
   horizontal displacements of neighbouring rows (-1: alternate rows in opposite
   directions).

Geometries (``d0 = 1 cm`` unless ``--d0``): ``channel``, ``--nx`` x ``--ny`` fluid
particles on a floor, periodic in ``x``, free surface on top; ``tank``, the ``hydrostatic``
case with ``W = nx d0``, ``H = ny d0``.  One JSON line per (scheme, dt)::

    python benchmarks/stability.py --scheme stabilized-mixed --dt 0.001 --dt 0.0064
    python benchmarks/stability.py --geometry tank --nx 12 --ny 12 --scheme gotoh-1999
    python benchmarks/stability.py --scheme '{"name": "gotoh-1999", "gradient":
        {"kind": "stabilized"}}' --dt 0.002

``--set KEY=JSON`` changes a part of the scheme's ``[scheme]`` table (repeatable), e.g.
``--set source.relaxation=0.01``.  ``--row-response`` replaces the Jacobian by the settled
state's response to a row shifted sideways (:func:`row_response`: a few seconds).
"""

from __future__ import annotations

import argparse
import datetime
import json
import sys
import time
from pathlib import Path

import numpy as np
import scipy.sparse.linalg as spla

sys.path.insert(0, str(Path(__file__).resolve().parent))
from scheme_study import SCHEMES, tree  # noqa: E402

from mpsflow.trees import set_dotted  # noqa: E402


class DirectSolver:
    """A pressure 'solver' that factorises: the exact solution of the discrete system."""

    def solve(self, A, b, x0, **options):
        from mpsflow.solvers.info import SolveInfo, relative_residual

        x = spla.spsolve(A.tocsc(), b)
        return x, SolveInfo(1, relative_residual(A, x, b), True)


def build_parts(geometry: str, nx: int, ny: int, d0: float, scheme: dict):
    """``(model, state)`` of the chosen geometry, through the library's build path."""
    from mpsflow.build import build
    from mpsflow.cases import CaseSetup, get_case
    from mpsflow.cases.couette import wall_slab
    from mpsflow.geometry import fluid_block, support_layers
    from mpsflow.particles import NO_GROUP, Particles

    case = get_case("hydrostatic")
    p = case.parameters(particle_distance=d0, end_time=1.0, output_interval=1.0, threads=1,
                        geometry={"width": nx * d0, "depth": ny * d0}, scheme=scheme)
    if geometry == "tank":
        setup = case.build(p)
    else:
        water = fluid_block([0.0, 0.0], [nx * d0, ny * d0], d0)
        floor = wall_slab([nx * d0], 0.0, -1, support_layers(p), p.scheme.walls.layers, d0,
                           NO_GROUP)
        setup = CaseSetup(Particles.concatenate([water, floor]),
                          period=np.array([nx * d0, 0.0]), lower=np.zeros(2))
    parts = build(p, setup)
    parts.state.solver = DirectSolver()
    return parts.model, parts.state, p


class StepMap:
    """The step map of the fluid positions and velocities from a fixed base state."""

    def __init__(self, model, state, dt: float):
        self.model, self.s, self.dt = model, state, dt
        p = state.particles
        self.fluid = np.flatnonzero(state.fluid)
        self.base_pos = p.pos.copy()
        self.base_vel = p.vel.copy()
        self.base_pressure = p.pressure.copy()
        self.period = model.period

    def __call__(self, pos_f, vel_f, pressure_c=None):
        """One step from the base state with the fluid's positions and velocities (and,
        given, the carriers' pressures: the memory of a deferred correction)."""
        from mpsflow.step import step

        p = self.s.particles
        p.pos[:] = self.base_pos
        p.vel[:] = self.base_vel
        p.pressure[:] = self.base_pressure
        p.pos[self.fluid] = pos_f
        p.vel[self.fluid] = vel_f
        if pressure_c is not None:
            p.pressure[self.s.rows] = pressure_c
        self.s.time = 0.0
        step(self.model, self.s, self.dt)
        return (p.pos[self.fluid].copy(), p.vel[self.fluid].copy(),
                p.pressure[self.s.rows].copy())

    def wrap(self, dx):
        """Minimum image of position differences in the periodic directions."""
        for d, length in enumerate(self.period):
            if length > 0.0:
                dx[..., d] -= length * np.round(dx[..., d] / length)
        return dx


def settle(model, s, dt: float, steps: int):
    """Step with the velocities reset to zero after each step; returns the last step's
    largest speed (before the reset) and its largest displacement."""
    from mpsflow.step import step

    p = s.particles
    fluid = s.fluid
    speed = disp = np.nan
    for _ in range(steps):
        before = p.pos[fluid].copy()
        p.vel[:] = 0.0
        step(model, s, dt)
        speed = float(np.sqrt((p.vel[fluid] ** 2).sum(axis=1)).max())
        dx = p.pos[fluid] - before
        for d, length in enumerate(model.period):
            if length > 0.0:
                dx[:, d] -= length * np.round(dx[:, d] / length)
        disp = float(np.sqrt((dx**2).sum(axis=1)).max())
    p.vel[:] = 0.0
    s.neighbors.update(p.pos, force=True, inner_cutoff=s.neighbors.inner_cutoff)
    return speed, disp


def jacobian(f: StepMap, eps: float, d0: float, with_pressure: bool = False):
    """Central-difference Jacobian in the scaled variables ``(r/d0, u dt/d0)`` and, with
    ``with_pressure``, ``p/(rho g d0)`` of the pressure carriers (the state of a scheme
    whose step reads the last pressure)."""
    pos0 = f.base_pos[f.fluid].copy()
    vel0 = f.base_vel[f.fluid].copy()
    pres0 = f.base_pressure[f.s.rows].copy()
    n, dim = pos0.shape
    nk = n * dim
    m = 2 * nk + (pres0.size if with_pressure else 0)
    J = np.empty((m, m))
    vscale = d0 / f.dt
    pscale = f.model.density * float(np.linalg.norm(f.model.gravity)) * d0
    for k in range(m):
        out = []
        for sign in (1.0, -1.0):
            pos = pos0.copy()
            vel = vel0.copy()
            pres = pres0.copy() if with_pressure else None
            if k < nk:
                pos.reshape(-1)[k] += sign * eps * d0
            elif k < 2 * nk:
                vel.reshape(-1)[k - nk] += sign * eps * vscale
            else:
                pres[k - 2 * nk] += sign * eps * pscale
            out.append(f(pos, vel, pres))
        dpos = f.wrap(out[0][0] - out[1][0]) / (2 * eps * d0)
        dvel = (out[0][1] - out[1][1]) / (2 * eps * vscale)
        parts = [dpos.reshape(-1), dvel.reshape(-1)]
        if with_pressure:
            parts.append((out[0][2] - out[1][2]) / (2 * eps * pscale))
        J[:, k] = np.concatenate(parts)
    return J


def mode_shape(vec, pos0, d0: float, floor: float):
    """Shape of an eigenvector's displacement part (see the module doc)."""
    n, dim = pos0.shape
    disp = vec[: n * dim].reshape(n, dim)
    # the phase that makes the displacement as real as possible
    z = (disp**2).sum()
    disp = np.real(disp * np.exp(-0.5j * np.angle(z))) if abs(z) > 0 else np.real(disp)
    total = float((disp**2).sum()) or 1.0
    row = np.rint((pos0[:, -1] - floor) / d0 - 0.5).astype(int)
    rows = np.unique(row)
    energy = np.array([(disp[row == r] ** 2).sum() for r in rows]) / total
    means = np.array([disp[row == r, 0].mean() for r in rows])
    counts = np.array([(row == r).sum() for r in rows])
    horizontal = float((disp[:, 0] ** 2).sum() / total)
    in_means = float((counts * means**2).sum() / total)
    a, b = means[:-1], means[1:]
    denom = np.sqrt((a * a).sum() * (b * b).sum())
    alternate = float((a * b).sum() / denom) if denom > 0 else 0.0
    k = int(np.argmax((disp**2).sum(axis=1)))
    return {"horizontal": round(horizontal, 3), "peak_row": int(rows[np.argmax(energy)]),
            "peak_particle_over_d0": [round(float(c) / d0, 2) for c in pos0[k]],
            "row_energy": [round(float(e), 3) for e in energy],
            "row_mean_share": round(in_means, 3), "adjacent_row_corr": round(alternate, 3)}


def row_response(f: StepMap, d0: float, rows: int = 3, eps: float = 1e-5):
    """The settled state's response to a row shifted sideways: for each of the first
    ``rows`` fluid rows shifted by ``delta`` (central differences, one step), the mean
    horizontal velocity each of those rows gets, over ``dt delta`` (1/s^2; positive: it
    moves with the shift), and the second differences of the row-mean pressures (Pa)."""
    pos0 = f.base_pos[f.fluid].copy()
    vel0 = f.base_vel[f.fluid].copy()
    row = np.rint(pos0[:, -1] / d0 - 0.5).astype(int)
    out = {}
    for shifted in range(rows):
        res = []
        for sign in (1.0, -1.0):
            pos = pos0.copy()
            pos[row == shifted, 0] += sign * eps * d0
            res.append(f(pos, vel0.copy(), None)[1])
        k = (res[0][:, 0] - res[1][:, 0]) / (2 * eps * d0 * f.dt)
        out[f"row_{shifted}_shifted"] = [round(float(k[row == r].mean()), 2)
                                         for r in range(rows)]
    pressure = f.base_pressure[f.fluid]
    means = np.array([pressure[row == r].mean() for r in np.unique(row)])
    out["pressure_second_differences"] = [round(float(x), 2)
                                          for x in means[:-2] - 2 * means[1:-1] + means[2:]]
    return out


def analyse(geometry, nx, ny, d0, scheme, dt, settle_steps, eps, modes, response=False):
    model, s, p = build_parts(geometry, nx, ny, d0, scheme)
    t0 = time.perf_counter()
    speed, disp = settle(model, s, dt, settle_steps)
    f = StepMap(model, s, dt)
    if response:
        out = {"geometry": geometry, "nx": nx, "ny": ny, "d0": d0, "dt": dt,
               "settle_steps": settle_steps, "fixed_point_speed": speed,
               "row_response": row_response(f, d0)}
        out["seconds"] = round(time.perf_counter() - t0, 1)
        return out
    pos0 = f.base_pos[f.fluid]
    fluid_p = f.base_pressure[f.fluid]
    J = jacobian(f, eps, d0, with_pressure=model.laplacian_correction.active)
    mu, vecs = np.linalg.eig(J)
    order = np.argsort(-np.abs(mu))
    floor = 0.0
    out = {"geometry": geometry, "nx": nx, "ny": ny, "d0": d0, "dt": dt,
           "dt_over_sqrt_d0_g": dt / np.sqrt(d0 / 9.81),
           "fixed_point_speed": speed, "fixed_point_disp_over_d0": disp / d0,
           "lowest_gap_over_d0": float(pos0[:, -1].min() / d0 + 0.5),
           "pressure_bottom_row_mean": float(fluid_p[pos0[:, -1] < pos0[:, -1].min()
                                                     + 0.5 * d0].mean()),
           "modes": []}
    seen = 0
    for k in order:
        if seen >= modes:
            break
        if np.imag(mu[k]) < -1e-12:  # one of each conjugate pair
            continue
        seen += 1
        entry = {"growth_per_s": float(np.log(abs(mu[k])) / dt), "abs_mu": float(abs(mu[k])),
                 "omega_per_s": float(np.angle(mu[k]) / dt)}
        entry.update(mode_shape(vecs[:, k], pos0, d0, floor))
        out["modes"].append(entry)
    out["seconds"] = round(time.perf_counter() - t0, 1)
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scheme", default="stabilized-mixed",
                    help=f"a preset ({', '.join(SCHEMES)}) or a JSON object of overrides")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=JSON",
                    help="extra parameter override (repeatable)")
    ap.add_argument("--geometry", choices=("channel", "tank"), default="channel")
    ap.add_argument("--nx", type=int, default=12)
    ap.add_argument("--ny", type=int, default=10)
    ap.add_argument("--d0", type=float, default=0.01)
    ap.add_argument("--dt", type=float, action="append", help="time step (s, repeatable)")
    ap.add_argument("--settle-steps", type=int, default=300)
    ap.add_argument("--eps", type=float, default=1e-6, help="perturbation, in d0")
    ap.add_argument("--modes", type=int, default=3, help="leading modes to describe")
    ap.add_argument("--row-response", action="store_true",
                    help="instead of the Jacobian: the settled state's response to each of "
                         "the first three rows shifted sideways (see row_response)")
    args = ap.parse_args(argv)
    if args.scheme in SCHEMES:
        name, scheme = args.scheme, dict(SCHEMES[args.scheme])
    else:
        name, scheme = "custom", json.loads(args.scheme)
    for item in args.set:
        key, value = item.split("=", 1)
        set_dotted(scheme, key, json.loads(value))
    stamp = {"scheme": name, "overrides": scheme, "tree": tree(),
             "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M")}
    for dt in args.dt or [0.001]:
        r = analyse(args.geometry, args.nx, args.ny, args.d0, scheme, dt, args.settle_steps,
                    args.eps, args.modes, args.row_response)
        print(json.dumps({**stamp, **r}, default=float), flush=True)


if __name__ == "__main__":
    main()
