"""Plane Couette and Poiseuille flow (periodic channels) against series solutions.

Reference: Morris, Fox & Zhu (1997), J. Comput. Phys. 136, 214-226, eqs. 21-22 (the
start-up series, implemented in ``mpsflow.analysis.channel``).  Wall convention:
particles at cell centres, fluid in ``[0, L]``, first wall rows at ``-d0/2`` and
``L + d0/2``; the analytic walls are at ``y = 0`` and ``y = L``.

Walls and dummies carry the wall velocity, and the MPS Laplacian (radius 3.1 d0)
then puts the no-slip plane of the discrete equations ``WALL_OFFSET`` d0 outside the
walls (``lattice_wall_offset``): the effective channel is ``L + 2 WALL_OFFSET d0``
wide.  That, not the time step or the pressure, is what separates the runs from the
series (see ``docs/validation/channel-flows.md``).
"""

from __future__ import annotations

import numba
import numpy as np
import pytest

from mpsflow.analysis.channel import (
    binned_profile,
    couette_startup,
    lattice_rows_startup,
    lattice_wall_offset,
    poiseuille_max,
    poiseuille_startup,
    profile_at,
)
from mpsflow.cases import get_case
from mpsflow.simulation import Simulation

L = 1.0e-3
NU = 1.0e-6
V = 2.5e-5
F = 2.0e-4
CHECK_TIMES = (0.0225, 0.045, 0.1125, 0.225)
# u(L/2)/u_max of the Poiseuille start-up at CHECK_TIMES (series, 3 decimals)
POISEUILLE_CENTRE = (0.179, 0.339, 0.660, 0.888)
# no-slip plane of the discrete viscous operator, in d0 beyond y = 0 and y = L (0.669)
WALL_OFFSET = lattice_wall_offset(3.1)


@pytest.fixture(scope="module", autouse=True)
def _restore_threads():
    # small runs are fastest on one thread; put the setting back for the other modules
    threads = numba.get_num_threads()
    yield
    numba.set_num_threads(threads)


def channel_run(case: str, n_across: int, times, **overrides):
    """Run ``case`` with ``n_across`` particles across ``L``; return the parameters, the
    row-binned fluid velocity ``u`` at each of ``times`` and the simulation."""
    d0 = L / n_across
    kw = dict(particle_distance=d0, threads=1, output={"vtu": False}, end_time=max(times))
    geometry = {"length": 12 * d0, **overrides.pop("geometry", {})}
    p = get_case(case).parameters(**kw, geometry=geometry, **overrides)
    sim = Simulation(p, get_case(case).build(p))
    profiles = {}
    for t in times:
        sim.run(t)
        fluid = sim.particles.fluid
        y = sim.particles.pos[fluid, -1]
        profiles[t] = binned_profile(y, sim.particles.vel[fluid, 0], 0.0, L, n_across)[:2]
    return p, profiles, sim


# ------------------------------------------------------------------ series


def test_poiseuille_series_reproduces_reference_numbers():
    # the published values are rounded to 3 decimals
    u = [poiseuille_startup(L / 2, t, L, F, NU)[0] for t in CHECK_TIMES]
    assert np.allclose(np.array(u) / poiseuille_max(L, F, NU), POISEUILLE_CENTRE, atol=5e-4)
    assert poiseuille_max(L, F, NU) == pytest.approx(2.5e-5)


@pytest.mark.parametrize("kind", ["couette", "poiseuille"])
def test_series_solve_the_equations(kind):
    # u_t = nu u_yy + F by central differences, no slip at the walls, rest at t -> 0
    if kind == "couette":
        def u(y, t):
            return couette_startup(y, t, L, V, NU)
        force, top = 0.0, V
    else:
        def u(y, t):
            return poiseuille_startup(y, t, L, F, NU)
        force, top = F, 0.0
    y = np.linspace(0.1, 0.9, 9) * L
    t, h, k = 0.05, 1e-3 * L, 1e-5
    u_t = (u(y, t + k) - u(y, t - k)) / (2 * k)
    u_yy = (u(y + h, t) - 2 * u(y, t) + u(y - h, t)) / h**2
    scale = V / (L**2 / NU)
    assert np.abs(u_t - NU * u_yy - force).max() < 1e-5 * scale
    assert np.allclose(u([0.0, L], t), [0.0, top], atol=1e-12 * V)
    assert np.abs(u(y, 1e-7)).max() < 1e-3 * V
    steady = V * y / L if kind == "couette" else F * y * (L - y) / (2 * NU)
    assert np.allclose(u(y, np.inf), steady)


# ------------------------------------------------------------------ cases


def test_cases_are_registered_and_check_lengths():
    for name in ("couette", "poiseuille"):
        case = get_case(name)
        p = case.parameters()
        setup = case.build(p)
        assert setup.period[0] == pytest.approx(p.geometry.length) and setup.period[-1] == 0.0
        assert p.scheme.source.clip_negative is False
        assert p.scheme.source.relaxation == 0.05 and p.solver.method == "jacobi-cg"
        with pytest.raises(ValueError, match="whole number"):
            case.build(case.parameters(geometry={"length": 10.5 * p.particle_distance}))
    p = get_case("poiseuille").parameters(dim=3)
    assert p.gravity == [2.0e-4, 0.0, 0.0]
    couette = get_case("couette").build(get_case("couette").parameters())
    moving = couette.particles.group == 1
    assert np.all(couette.particles.pos[moving, 1] > 1e-3)
    assert np.all(couette.particles.kind[moving] != 0)


def test_couette_runs_in_3d():
    # walls normal to z, periodic in x and y; a few steps keep the flow along x
    d0 = L / 10
    p = get_case("couette").parameters(
        dim=3, particle_distance=d0, threads=1, end_time=1.0, output={"vtu": False},
        geometry={"length": 12 * d0, "span": 12 * d0})
    setup = get_case("couette").build(p)
    assert setup.particles.counts() == {"fluid": 1440, "wall": 576, "dummy": 576}
    sim = Simulation(p, setup)
    for _ in range(3):
        sim.advance(1.0)
    parts = sim.particles
    top = parts.group == 1
    assert np.allclose(parts.vel[top], [V, 0.0, 0.0])
    fluid = parts.fluid
    assert np.all(np.isfinite(parts.vel[fluid]))
    assert np.abs(parts.vel[fluid][:, 1:]).max() < 1e-3 * V
    assert parts.vel[fluid, 0].max() > 0.0


@pytest.fixture(scope="module")
def couette_startup_run():
    return channel_run("couette", 25, CHECK_TIMES)


@pytest.mark.parametrize("t", CHECK_TIMES)
def test_couette_startup_follows_series(couette_startup_run, t):
    # Morris et al. (1997) eq. 22; tolerance 3 % of V at y = L/2 and L/4.  Measured at
    # L/25: -0.40, -1.56, -2.44, -1.72 % (L/2) and -0.00, -0.21, -0.86, -0.17 % (L/4)
    p, profiles, _ = couette_startup_run
    centres, u = profiles[t]
    y = np.array([L / 2, L / 4])
    err = (profile_at(centres, u, y) - couette_startup(y, t, L, V, NU)) / V
    assert np.all(np.abs(err) <= 0.03), err


def test_closed_channel_pressure_level(couette_startup_run):
    # no free surface; summing the pressure equation over its rows (the Laplacian part
    # has zero column sums) gives mean p = (relaxation/alpha) mean((n* - n0)/n0)
    p, _, sim = couette_startup_run
    parts = sim.particles
    assert not parts.free_surface.any()
    rows = parts.kind != 2
    level = p.scheme.source.relaxation / p.scheme.source.compressibility * np.mean(
        (parts.number_density[rows] - sim.model.n0) / sim.model.n0)
    assert np.mean(parts.pressure[rows]) == pytest.approx(level, rel=1e-3)
    assert level < 0.0  # the sheared lattice is slightly expanded: clipping would zero p


@pytest.fixture(scope="module")
def poiseuille_startup_run():
    return channel_run("poiseuille", 25, CHECK_TIMES)


def _poiseuille_centre_error(run, t, offset=0.0):
    p, profiles, _ = run
    centres, u = profiles[t]
    width = L + 2 * offset * p.particle_distance
    expected = poiseuille_startup(width / 2, t, width, F, NU)[0]
    return (profile_at(centres, u, L / 2)[0] - expected) / expected


EARLY, LATE = CHECK_TIMES[:2], CHECK_TIMES[2:]


@pytest.mark.parametrize("t", EARLY)
def test_poiseuille_startup_centre_velocity(poiseuille_startup_run, t):
    # series u(L/2)/u_max (Morris et al. 1997 eq. 21), tolerance 3 % of the value.
    # Measured at L/25: +0.17 %, +1.21 %
    assert abs(_poiseuille_centre_error(poiseuille_startup_run, t)) <= 0.03


@pytest.mark.xfail(strict=True, reason="no-slip plane 0.67 d0 outside the walls: at L/25 the "
                   "centre velocity is +4.3 % (t = 0.1125 s) and +7.6 % (t = 0.225 s) high; "
                   "the error falls as d0 (see the validation run at L/80); mirror walls "
                   "(scheme.walls.kind = 'mirror', tests/test_mirror_walls.py) meet it, the "
                   "default scheme's particle walls do not")
@pytest.mark.parametrize("t", LATE)
def test_poiseuille_startup_centre_velocity_late(poiseuille_startup_run, t):
    assert abs(_poiseuille_centre_error(poiseuille_startup_run, t)) <= 0.03


@pytest.mark.parametrize("t", CHECK_TIMES)
def test_poiseuille_error_is_the_wall_offset(poiseuille_startup_run, t):
    # against the series for walls WALL_OFFSET d0 outside, the same run is within 0.5 %
    assert abs(_poiseuille_centre_error(poiseuille_startup_run, t, WALL_OFFSET)) <= 0.005


@pytest.mark.parametrize("case", ["couette", "poiseuille"])
def test_particle_runs_match_the_lattice_row_model(case, request):
    # the same viscous operator on undisturbed lattice rows, without pressure: the runs
    # agree to 1e-4 of the velocity scale (measured: at most 4e-6 Couette, 1.2e-5
    # Poiseuille), so their error against the series is the discrete operator's
    p, profiles, _ = request.getfixturevalue(f"{case}_startup_run")
    n_across = round(L / p.particle_distance)
    dt = 0.125 * p.particle_distance**2 / NU  # the viscous limit of stable_dt
    drive = {"wall_speed": V} if case == "couette" else {"body_force": F}
    rows = lattice_rows_startup(CHECK_TIMES, n_across, L, NU, dt, re=p.scheme.laplacian.radius,
                                **drive)
    scale = V if case == "couette" else poiseuille_max(L, F, NU)
    for t, expected in zip(CHECK_TIMES, rows, strict=True):
        assert np.abs(profiles[t][1] - expected).max() <= 1e-4 * scale, t


def test_lattice_wall_offset():
    # 0.669 d0 beyond the wall line, 0.169 d0 beyond the first wall row; smaller radius,
    # smaller offset; independent of the channel width
    assert WALL_OFFSET == pytest.approx(0.6694, abs=1e-4)
    assert lattice_wall_offset(3.1, rows=80) == pytest.approx(WALL_OFFSET, abs=1e-4)
    assert lattice_wall_offset(2.1) == pytest.approx(0.5225, abs=1e-4)
    assert lattice_wall_offset(3.1, dim=3) == pytest.approx(0.6591, abs=1e-4)
    assert lattice_wall_offset(3.1, mirrored=True) == pytest.approx(0.0, abs=1e-9)


def test_couette_steady_with_sps():
    # start on u = V y/L and let the near-wall rows settle (the profile reaches its
    # discrete steady state by t ~ 0.1 L^2/nu).  At L/40: linear to 1e-3 V (tolerance
    # 2 % of V); nominal V y/L within 2 % of V; interior nu_t = (cs d0)^2 V/L within 5 %.
    # Both nominal checks measure the wall offset: the interior shear is
    # V/(L + 2 WALL_OFFSET d0), 0.968 V/L at L/40 (0.949 V/L at L/25, where they give
    # 2.55 % and -5.1 %, so this test runs at L/40).
    n_across = 40
    p, profiles, sim = channel_run("couette", n_across, [0.1125], turbulence="sps",
                                   geometry={"initial": "linear"})
    d0 = p.particle_distance
    centres, u = profiles[0.1125]
    re = p.scheme.laplacian.radius
    middle = (centres > re * d0) & (centres < L - re * d0)
    slope, intercept = np.polyfit(centres[middle], u[middle], 1)
    assert np.abs(u - (slope * centres + intercept)).max() <= 0.02 * V
    assert np.abs(u - V * centres / L).max() <= 0.02 * V
    # zero crossing of the interior profile: the lattice no-slip plane, to 0.03 d0
    assert intercept / slope / d0 == pytest.approx(WALL_OFFSET, abs=0.03)
    assert slope * (L + 2 * WALL_OFFSET * d0) / V == pytest.approx(1.0, abs=2e-3)
    parts = sim.particles
    fluid = parts.fluid
    y = parts.pos[fluid, -1]
    interior = (y > p.sps.re * d0) & (y < L - p.sps.re * d0)
    nu_t = sim.state.eddy_viscosity[fluid][interior]
    expected = (p.sps.cs * d0) ** 2 * V / L
    assert np.all(np.abs(nu_t / expected - 1.0) <= 0.05)
    # against the shear of the run itself the closure is exact on the lattice
    assert np.allclose(nu_t, (p.sps.cs * d0) ** 2 * slope, rtol=2e-3)
    k = sim.state.sps_k[fluid][interior]
    assert np.allclose(k, p.sps.cv / p.sps.ce * d0**2 * slope**2, rtol=4e-3)
    assert nu_t.max() < 1e-6 * NU  # the closure is negligible at this Reynolds number


# ------------------------------------------------------------------ fine (validation)
# The cases' PPE relaxation is 0.05: with the textbook 0.2 a closed channel at L/80 goes
# unstable before t = 0.15 s (test_closed_channel_stability_with_relaxation_0_2).
FINE = 80


@pytest.mark.validation
def test_poiseuille_startup_fine():
    # tolerance 3 % of the series value at all four times; measured at L/80:
    # +0.08, +0.43, +1.39, +2.38 % (the wall-offset error, now (1.34 d0/L) = 1.7 %)
    run = channel_run("poiseuille", FINE, CHECK_TIMES)
    for t in CHECK_TIMES:
        assert abs(_poiseuille_centre_error(run, t)) <= 0.03, t
        assert abs(_poiseuille_centre_error(run, t, WALL_OFFSET)) <= 0.005, t


@pytest.mark.validation
def test_couette_startup_fine():
    # tolerance 3 % of V at y = L/2 and L/4; the error is first order in d0
    _, profiles, _ = channel_run("couette", FINE, CHECK_TIMES)
    y = np.array([L / 2, L / 4])
    for t in CHECK_TIMES:
        centres, u = profiles[t]
        err = (profile_at(centres, u, y) - couette_startup(y, t, L, V, NU)) / V
        assert np.all(np.abs(err) <= 0.03), (t, err)


@pytest.mark.validation
@pytest.mark.xfail(strict=True, reason="closed channel with PPE relaxation 0.2 at L/80: v_y "
                   "grows from round-off from t ~ 0.1 s and reaches u_max by 0.175 s")
def test_closed_channel_stability_with_relaxation_0_2():
    # laminar channel flow has v_y = 0; allow 1 % of u_max
    _, _, sim = channel_run("poiseuille", FINE, [0.2],
                            scheme={"source": {"relaxation": 0.2}})
    fluid = sim.particles.fluid
    u_max = poiseuille_max(L, F, NU)
    assert np.abs(sim.particles.vel[fluid, 1]).max() <= 0.01 * u_max
