"""SPS closure: exact lattice values, convergence, momentum, walls, numba vs NumPy reference."""

import numpy as np
import pytest
from conftest import lattice, random_cloud

from mpsflow.kernels import reference as ref
from mpsflow.kernels import sps as kern
from mpsflow.neighbors import build_pairs
from mpsflow.physics.sps import SPS, Laminar

CLOSURE = SPS()


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("periodic", [False, True])
def test_kernels_match_numpy_reference(dim, periodic, rng):
    # the twins (kernels/reference.py) do the same sums in another order (NumPy's
    # pairwise sums, einsum): agreement to round-off, 1e-11 relative
    n = 300
    pos, box, period = random_cloud(rng, n, dim, periodic)
    pos[-1] = box * 0.5
    pos[-1, -1] = box[-1] + 5.0  # an isolated particle: zeros, not NaN
    re, n0 = 1.3, 3.7
    offsets, indices = build_pairs(pos, re, period, np.zeros(dim))
    vel = rng.standard_normal((n, dim))
    active = rng.random(n) < 0.7
    active[-1] = True
    source = rng.random(n) < 0.8
    tol = dict(rtol=1e-11, atol=1e-12)

    g = np.empty((n, dim, dim))
    kern.velocity_gradient(pos, vel, offsets, indices, re, n0, period, active, source, g)
    assert np.allclose(g, ref.velocity_gradient(pos, vel, re, n0, active, source, period),
                       **tol)
    assert np.all(g[-1] == 0.0)

    tau, nu_t, k = np.empty_like(g), np.empty(n), np.empty(n)
    kern.sps_stress(g, active, 0.15, 0.08, 1.0, 0.7, tau, nu_t, k)
    for mine, theirs in zip((tau, nu_t, k), ref.sps_stress(g, active, 0.15, 0.08, 1.0,
                                                                 0.7), strict=True):
        assert np.allclose(mine, theirs, **tol)

    for conservative in (True, False):
        f = np.empty((n, dim))
        kern.stress_divergence(pos, tau, offsets, indices, re, n0, period, active, source,
                               conservative, f)
        expected = ref.stress_divergence(pos, tau, re, n0, active, source, conservative,
                                            period)
        assert np.allclose(f, expected, **tol)
        assert np.all(np.isfinite(f)) and np.all(f[-1] == 0.0)

    values = rng.standard_normal((n, dim * dim))
    expected = ref.shepard_fill(pos, values, re, ~source, source, period)
    kern.shepard_fill(pos, values, offsets, indices, re, period, ~source, source)
    assert np.allclose(values, expected, **tol)


# --- exact values on a perfect lattice -----------------------------------------------------


def _interior(pos, margin, n_side, d0):
    lo, hi = margin * d0, (n_side - 1 - margin) * d0
    return np.all((pos >= lo - 1e-9) & (pos <= hi + 1e-9), axis=1)


def _run(closure, pos, vel, d0, period=None, kind=None):
    n, dim = pos.shape
    period = np.zeros(dim) if period is None else period
    kind = np.zeros(n, dtype=np.int8) if kind is None else kind
    offsets, indices = build_pairs(pos, 3.1 * d0, period, np.zeros(dim))
    force, nu_t, k = np.full((n, dim), np.nan), np.full(n, np.nan), np.full(n, np.nan)
    closure.acceleration(pos, vel, kind, offsets, indices, d0, closure.n0(dim, d0), period,
                         force, nu_t, k)
    return force, nu_t, k


@pytest.mark.parametrize("dim,n_side", [(2, 24), (3, 18)])
def test_uniform_shear_on_lattice(dim, n_side):
    # u = (G y, 0[, 0]): the MPS gradient (eq. 22) of a linear field is exact on a lattice
    # interior (the second moment of w r r / r^2 is n0/d times the identity), so
    # Pr = G^2, nu_t = (cs d0)^2 G, k = (cv/ce) d0^2 G^2 to round-off (rtol 1e-10)
    d0, gshear = 0.01, 3.0
    pos = lattice(dim, n_side, d0)
    vel = np.zeros_like(pos)
    vel[:, 0] = gshear * pos[:, 1]
    force, nu_t, k = _run(CLOSURE, pos, vel, d0)
    inner = _interior(pos, 4, n_side, d0)  # the whole 3.1 d0 neighbourhood present
    assert np.allclose(nu_t[inner], (0.15 * d0) ** 2 * gshear, rtol=1e-10, atol=0)
    assert np.allclose(k[inner], 0.08 / 1.0 * d0**2 * gshear**2, rtol=1e-10, atol=0)
    # tau is constant on the particles 4 rows in, so its divergence vanishes 8 rows in
    scale = (0.15 * d0) ** 2 * gshear**2 / d0
    assert np.abs(force[_interior(pos, 8, n_side, d0)]).max() < 1e-10 * scale


@pytest.mark.parametrize("dim", [2, 3])
def test_solid_body_rotation_has_no_eddy_viscosity(dim):
    # u = Omega x r has a purely antisymmetric gradient: S = 0, Pr = 0 (eq. 21), so nu_t,
    # k and F vanish; what remains is round-off on a gradient of size Omega (atol 1e-12)
    d0, omega, n_side = 0.01, 2.0, (20 if dim == 2 else 18)
    pos = lattice(dim, n_side, d0)
    vel = np.zeros_like(pos)
    vel[:, 0], vel[:, 1] = -omega * pos[:, 1], omega * pos[:, 0]
    force, nu_t, k = _run(CLOSURE, pos, vel, d0)
    inner = _interior(pos, 4, n_side, d0)
    assert np.abs(nu_t[inner]).max() < 1e-12 * (0.15 * d0) ** 2 * omega
    assert np.abs(k[inner]).max() < 1e-12 * d0**2 * omega**2
    assert np.abs(force[_interior(pos, 8, n_side, d0)]).max() < 1e-12


# --- a smooth periodic field: convergence against the analytic divergence ------------------

U, V = 1.0, 0.5  # Taylor-Green amplitude, amplitude of an added shear wave


def _field(pos, wave):
    """Taylor-Green ``(U sin kx cos ky, -U cos kx sin ky)`` plus ``V (sin kx, -cos kx)``.

    Taylor-Green alone has ``Pr = 0`` on lines, where ``Pr^(1/2)`` has a kink; the wave adds
    ``S_xy = V k sin(kx)/2`` and keeps ``Pr >= 0.038 max Pr`` everywhere, so ``tau`` is smooth.
    """
    sx, cx = np.sin(wave * pos[:, 0]), np.cos(wave * pos[:, 0])
    sy, cy = np.sin(wave * pos[:, 1]), np.cos(wave * pos[:, 1])
    vel = np.stack([U * sx * cy + V * sx, -U * cx * sy - V * cx], axis=1)
    g = np.empty((len(pos), 2, 2))
    g[:, 0, 0] = wave * (U * cx * cy + V * cx)
    g[:, 0, 1] = -wave * U * sx * sy
    g[:, 1, 0] = wave * (U * sx * sy + V * sx)
    g[:, 1, 1] = -wave * U * cx * cy
    return vel, g


def _analytic_force(pos, wave, delta, h=1e-4):
    """``d tau_lm/d x_m`` of the closure applied to the analytic gradient, by 4th-order
    central differences (truncation ~h^4 k^4 ~ 1e-13, round-off ~1e-16/h ~ 1e-12)."""

    def tau(p):
        g = _field(p, wave)[1]
        return ref.sps_stress(g, np.ones(len(p), bool), 0.15, 0.08, 1.0, delta)[0]

    force = np.zeros_like(pos)
    for m in range(2):
        e = np.zeros(2)
        e[m] = h
        d = (-tau(pos + 2 * e) + 8 * tau(pos + e) - 8 * tau(pos - e) + tau(pos - 2 * e))
        force += d[:, :, m] / (12 * h)
    return force


def test_taylor_green_force_converges_second_order():
    # periodic box of side 1, all particles interior; the MPS gradient of a smooth field on
    # a lattice is exact to O(d0^2) (odd lattice moments vanish), and the divergence of an
    # O(d0^2) smooth error is O(d0^2): measured relative L2 errors 0.099, 0.026, 0.0066 for
    # 32, 64, 128 particles a side, orders 1.93 and 1.98; asserted with 0.1 slack
    length, wave = 1.0, 2.0 * np.pi
    errors = []
    for n_side in (32, 64, 128):
        d0 = length / n_side
        pos = lattice(2, n_side, d0) + 0.5 * d0
        vel, _ = _field(pos, wave)
        force, _, _ = _run(CLOSURE, pos, vel, d0, period=np.full(2, length))
        exact = _analytic_force(pos, wave, d0)
        errors.append(np.sqrt(((force - exact) ** 2).sum() / (exact**2).sum()))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert orders[0] > 1.8 and 1.9 < orders[1] < 2.1, (errors, orders)
    assert errors[-1] < 0.0075


# --- momentum ------------------------------------------------------------------------------


def _disordered_periodic_cloud(dim, n_side, d0, rng):
    pos = lattice(dim, n_side, d0) + rng.uniform(-0.2, 0.2, (n_side**dim, dim)) * d0
    length = n_side * d0
    pos %= length
    wave = 2.0 * np.pi / length
    vel = np.zeros_like(pos)
    for _ in range(4):  # a random smooth periodic velocity field
        kvec = rng.integers(-2, 3, dim) * wave
        amp = rng.standard_normal(dim)
        vel += amp * np.sin(pos @ kvec + rng.uniform(0, 2 * np.pi))[:, None]
    return pos, vel, np.full(dim, length)


@pytest.mark.parametrize("dim,n_side", [(2, 24), (3, 10)])
def test_closure_adds_no_momentum(dim, n_side, rng):
    # conservative form: pair terms (tau_i + tau_j) r_ij w / r^2 are equal and opposite, so
    # sum_i F_i = 0 to round-off on any cloud (measured |sum F| / sum |F| ~ 1e-17; 1e-12)
    d0 = 0.1
    pos, vel, period = _disordered_periodic_cloud(dim, n_side, d0, rng)
    force, _, _ = _run(CLOSURE, pos, vel, d0, period=period)
    total = np.abs(force).sum()
    assert total > 0.0
    assert np.abs(force.sum(axis=0)).max() < 1e-12 * total
    # eq. (22) applied as printed (tau_j - tau_i) is symmetric in the pair and does create
    # momentum on a disordered cloud: measured 2.9e-3 (2D) and 6.8e-3 (3D) of sum |F|;
    # this is why the conservative form is the default
    force, _, _ = _run(SPS(conservative=False), pos, vel, d0, period=period)
    assert np.abs(force.sum(axis=0)).max() > 1e-3 * np.abs(force).sum()


def test_both_forms_agree_on_a_periodic_lattice():
    # on a perfect lattice sum_j r_ij w / r^2 = 0, so (tau_j + tau_i) and (tau_j - tau_i)
    # give the same force, to round-off of the individual pair terms (~tau/d0)
    n_side, d0 = 32, 1.0 / 32
    pos = lattice(2, n_side, d0)
    vel, _ = _field(pos, 2.0 * np.pi)
    a, _, _ = _run(SPS(), pos, vel, d0, period=np.ones(2))
    b, _, _ = _run(SPS(conservative=False), pos, vel, d0, period=np.ones(2))
    assert np.abs(a - b).max() < 1e-11 * np.abs(a).max()


# --- walls ---------------------------------------------------------------------------------


def test_couette_flow_near_wall_force_is_small():
    # plane Couette flow u = G y between no-slip walls (wall row + 3 dummy rows each side,
    # periodic in x): exactly, tau_xy = (cs d0)^2 G^2 = T everywhere and F_sps = 0.  Fluid
    # stress is carried onto walls and dummies, so only the first fluid rows, whose gradient
    # sees dummies at the wall speed (du/dy = 0.931 G, not G), feel a force: measured
    # |F| <= 0.131 T/d0 (0.055 in x).  Taking the walls' own velocity gradient instead
    # gives 0.28-0.40 T/d0 in x.  Bounds: measured values + 10 %.
    d0, nx, height, gshear = 1.0, 20, 16, 1.0
    rows = np.arange(-3, height + 4)
    xx, yy = np.meshgrid(np.arange(nx) * d0, rows * d0, indexing="ij")
    pos = np.stack([xx.ravel(), yy.ravel()], axis=1)
    row = np.rint(pos[:, 1] / d0).astype(int)
    kind = np.where((row > 0) & (row < height), 0, np.where(row % height == 0, 1, 2))
    kind = kind.astype(np.int8)
    vel = np.zeros_like(pos)
    vel[kind == 0, 0] = gshear * pos[kind == 0, 1]
    vel[(kind != 0) & (row >= height), 0] = gshear * height * d0  # upper wall moves
    force, nu_t, _ = _run(CLOSURE, pos, vel, d0, period=np.array([nx * d0, 0.0]), kind=kind)
    stress = (0.15 * d0) ** 2 * gshear**2
    assert np.all(force[kind != 0] == 0.0) and np.all(nu_t[kind != 0] == 0.0)
    far = (kind == 0) & (row >= 6) & (row <= height - 6)  # tau exact from row 3
    assert np.allclose(nu_t[far], (0.15 * d0) ** 2 * gshear, rtol=1e-10)
    assert np.abs(force[far]).max() < 1e-10 * stress / d0
    assert np.abs(force[:, 0]).max() < 0.061 * stress / d0
    assert np.abs(force).max() < 0.145 * stress / d0


# --- parameters and the laminar closure ----------------------------------------------------


def test_parameters():
    # eq. (23) with cs = 0.15, ce = 1: cv = 0.15^(4/3) = 0.0797 (MODEL.md section 3)
    assert SPS.from_cs(0.15).cv == pytest.approx(0.0797, abs=5e-5)
    assert SPS().filter_width(0.01) == 0.01 and SPS(delta=0.02).filter_width(0.01) == 0.02
    assert SPS().radius(0.01) == pytest.approx(0.031)
    with pytest.raises(ValueError):
        SPS(cs=-1.0)


def test_laminar_returns_zeros(rng):
    pos = rng.random((50, 2))
    force, nu_t, k = _run(Laminar(), pos, rng.standard_normal((50, 2)), 0.1)
    assert np.all(force == 0.0) and np.all(nu_t == 0.0) and np.all(k == 0.0)
