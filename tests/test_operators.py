"""MPS operators: hand counts of n0/lambda0, exactness on lattices, numba vs NumPy reference."""

import numpy as np
import pytest
from conftest import lattice, random_cloud

from mpsflow.kernels import operators as ops
from mpsflow.kernels import reference as ref
from mpsflow.kernels import stages
from mpsflow.neighbors import build_pairs

NOP = np.zeros(3)


def test_n0_lambda0_hand_counts_2d_radius_2_1():
    # neighbours within 2.1: 4 at 1, 4 at sqrt2, 4 at 2
    w1, w2, w3 = 2.1 - 1, 2.1 / np.sqrt(2) - 1, 2.1 / 2 - 1
    n0 = 4 * (w1 + w2 + w3)
    lam = 4 * (w1 * 1 + w2 * 2 + w3 * 4) / n0
    assert ops.lattice_reference(2, 2.1) == pytest.approx((n0, lam), rel=1e-14)


def test_n0_lambda0_hand_counts_2d_radius_3_1():
    # shells: r^2 = 1 (4), 2 (4), 4 (4), 5 (8), 8 (4), 9 (4)
    shells = [(1, 4), (2, 4), (4, 4), (5, 8), (8, 4), (9, 4)]
    n0 = sum(c * (3.1 / np.sqrt(r2) - 1) for r2, c in shells)
    lam = sum(c * (3.1 / np.sqrt(r2) - 1) * r2 for r2, c in shells) / n0
    assert ops.lattice_reference(2, 3.1) == pytest.approx((n0, lam), rel=1e-14)


def test_n0_lambda0_hand_counts_3d():
    # 2.1: r^2 = 1 (6), 2 (12), 3 (8), 4 (6)
    shells = [(1, 6), (2, 12), (3, 8), (4, 6)]
    n0 = sum(c * (2.1 / np.sqrt(r2) - 1) for r2, c in shells)
    lam = sum(c * (2.1 / np.sqrt(r2) - 1) * r2 for r2, c in shells) / n0
    assert ops.lattice_reference(3, 2.1) == pytest.approx((n0, lam), rel=1e-14)
    # 3.1: r^2 = 1 (6), 2 (12), 3 (8), 4 (6), 5 (24), 6 (24), 8 (12), 9 (6+24)
    shells = [(1, 6), (2, 12), (3, 8), (4, 6), (5, 24), (6, 24), (8, 12), (9, 30)]
    n0 = sum(c * (3.1 / np.sqrt(r2) - 1) for r2, c in shells)
    lam = sum(c * (3.1 / np.sqrt(r2) - 1) * r2 for r2, c in shells) / n0
    assert ops.lattice_reference(3, 3.1) == pytest.approx((n0, lam), rel=1e-14)


def interior(pos, margin, n_side, d0):
    lo, hi = margin * d0, (n_side - 1 - margin) * d0
    return np.all((pos >= lo - 1e-9) & (pos <= hi + 1e-9), axis=1)


@pytest.mark.parametrize("dim,n_side", [(2, 16), (3, 10)])
@pytest.mark.parametrize("re", [2.1, 3.1])
def test_lattice_exactness(dim, n_side, re):
    d0 = 0.01
    pos = lattice(dim, n_side, d0)
    offsets, indices = build_pairs(pos, re * d0)
    period = NOP[:dim]
    n0, lam = ops.lattice_reference(dim, re * d0, d0)
    inner = interior(pos, int(np.ceil(re)), n_side, d0)
    everyone = np.ones(len(pos), dtype=bool)

    nd = np.empty(len(pos))
    ops.number_density(pos, offsets, indices, re * d0, period, nd)
    assert np.allclose(nd[inner], n0, rtol=1e-13)

    a = np.array([3.0, -2.0, 0.5][:dim])
    phi = pos @ a + 7.0
    grad = np.empty_like(pos)
    for use_min in (False, True):
        ops.scalar_gradient(pos, phi, offsets, indices, re * d0, n0, period, inner, everyone,
                            use_min, grad)
        if not use_min:  # the minimum variant is exact only for constant fields
            assert np.allclose(grad[inner], a, rtol=0, atol=1e-10)
    ops.scalar_gradient(pos, np.full(len(pos), 5.0), offsets, indices, re * d0, n0, period,
                        inner, everyone, True, grad)
    assert np.abs(grad).max() < 1e-10

    # Laplacian of a quadratic: lap(x0^2 + 2 x1^2 + ...) = 2 + 4 (+ 6)
    coefs = np.array([1.0, 2.0, 3.0][:dim])
    u = np.stack([(pos**2) @ coefs, pos[:, 0] * 2 + 1], axis=1)[:, :dim]
    if dim == 3:
        u = np.stack([(pos**2) @ coefs, pos[:, 0], pos[:, 1] ** 2], axis=1)
    lap = np.empty_like(pos)
    ops.vector_laplacian(pos, u, offsets, indices, re * d0, n0, lam, period, inner, everyone,
                         lap)
    expected = np.zeros(dim)
    expected[0] = 2 * coefs.sum()
    if dim == 3:
        expected[2] = 2.0
    assert np.allclose(lap[inner], expected, rtol=1e-9, atol=1e-6)
    slap = np.empty(len(pos))
    ops.scalar_laplacian(pos, u[:, 0].copy(), offsets, indices, re * d0, n0, lam, period,
                         inner, everyone, slap)
    assert np.allclose(slap[inner], expected[0], rtol=1e-9)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("periodic", [False, True])
def test_kernels_match_numpy_reference(dim, periodic, rng):
    n = 300
    pos, box, period = random_cloud(rng, n, dim, periodic)
    re = 1.1
    offsets, indices = build_pairs(pos, re, period, np.zeros(dim))
    phi = rng.standard_normal(n)
    u = rng.standard_normal((n, dim))
    active = rng.random(n) < 0.7
    source = rng.random(n) < 0.8
    n0, lam = 4.2, 0.6

    nd = np.empty(n)
    ops.number_density(pos, offsets, indices, re, period, nd)
    assert np.allclose(nd, ref.number_density(pos, re, period), rtol=1e-12)

    for use_min in (False, True):
        g = np.empty((n, dim))
        ops.scalar_gradient(pos, phi, offsets, indices, re, n0, period, active, source,
                            use_min, g)
        assert np.allclose(g, ref.scalar_gradient(pos, phi, re, n0, active, source, use_min,
                                                  period), rtol=1e-11, atol=1e-12)
    lap = np.empty((n, dim))
    ops.vector_laplacian(pos, u, offsets, indices, re, n0, lam, period, active, source, lap)
    assert np.allclose(lap, ref.vector_laplacian(pos, u, re, n0, lam, active, source, period),
                       rtol=1e-11, atol=1e-12)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("periodic", [False, True])
def test_laplacian_and_divergence_match_numpy_reference(dim, periodic, rng):
    """Scalar Laplacian and velocity divergence against their twins.  The twins add the
    pair terms in another order (NumPy's pairwise sums), so they agree to round-off:
    1e-11 relative, 1e-12 absolute for sums of order one."""
    n = 300
    pos, box, period = random_cloud(rng, n, dim, periodic)
    re, n0, lam = 1.1, 4.2, 0.6
    offsets, indices = build_pairs(pos, re, period, np.zeros(dim))
    phi = rng.standard_normal(n)
    u = rng.standard_normal((n, dim))
    active = rng.random(n) < 0.7
    source = rng.random(n) < 0.8
    tol = dict(rtol=1e-11, atol=1e-12)

    lap = np.empty(n)
    ops.scalar_laplacian(pos, phi, offsets, indices, re, n0, lam, period, active, source, lap)
    assert np.allclose(lap, ref.scalar_laplacian(pos, phi, re, n0, lam, active, source,
                                                 period), **tol)
    div = np.empty(n)
    ops.vector_divergence(pos, u, offsets, indices, re, n0, period, active, source, div)
    assert np.allclose(div, ref.vector_divergence(pos, u, re, n0, active, source, period),
                       **tol)
    assert np.all(lap[~active] == 0.0) and np.all(div[~active] == 0.0)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("periodic", [False, True])
def test_collision_matches_numpy_reference(dim, periodic, rng):
    """The collision correction against its twin on a cloud dense enough that most
    moving particles have a close pair.  Each velocity change is a sum of a few terms
    computed with the operations grouped differently (``(u . r)/r`` against
    ``u . (r/r)``): 1e-12 relative."""
    n = 300
    pos, box, period = random_cloud(rng, n, dim, periodic)
    distance, restitution = 0.45, 0.2
    offsets, indices = build_pairs(pos, distance, period, np.zeros(dim))
    vel = rng.standard_normal((n, dim))
    moving = rng.random(n) < 0.6
    solid = ~moving & (rng.random(n) < 0.5)  # the rest take no part
    mass = 1.0 + rng.random(n)
    new_vel = np.empty((n, dim))
    ops.collision(pos, vel, offsets, indices, period, moving, solid, distance, restitution,
                  mass, new_vel)
    expected = ref.collision(pos, vel, moving, solid, distance, restitution, mass, period)
    assert np.allclose(new_vel, expected, rtol=1e-12, atol=1e-12)
    changed = np.any(new_vel != vel, axis=1)
    assert changed.sum() > n // 20 and not np.any(changed & ~moving)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("periodic", [False, True])
def test_stabilized_gradient_matches_numpy_reference(dim, periodic, rng):
    n = 250
    pos, box, period = random_cloud(rng, n, dim, periodic)
    re, rs = 1.3, 0.6
    offsets, indices = build_pairs(pos, re, period, np.zeros(dim))
    phi = rng.standard_normal(n)
    active = rng.random(n) < 0.7
    source = rng.random(n) < 0.8
    stabilizer = source | (rng.random(n) < 0.5)
    g = np.empty((n, dim))
    ops.stabilized_gradient(pos, phi, offsets, indices, re, 4.2, period, active, source,
                            stabilizer, stabilizer, rs, 0.3, g)
    expected = ref.stabilized_gradient(pos, phi, re, 4.2, active, source, stabilizer, rs, 0.3,
                                       period)
    assert np.allclose(g, expected, rtol=1e-10, atol=1e-11)
    # the minimum over fewer neighbours (as without the free surface)
    fewer = stabilizer & (rng.random(n) < 0.6)
    ops.stabilized_gradient(pos, phi, offsets, indices, re, 4.2, period, active, source,
                            stabilizer, fewer, rs, 0.3, g)
    expected_fewer = ref.stabilized_gradient(pos, phi, re, 4.2, active, source, stabilizer,
                                             rs, 0.3, period, minimum_j=fewer)
    assert np.allclose(g, expected_fewer, rtol=1e-10, atol=1e-11)
    assert not np.allclose(expected_fewer, expected)


@pytest.mark.parametrize("dim", [2, 3])
def test_stabilized_gradient_exact_for_linear_fields(dim, rng):
    # on a jittered lattice the corrected part is exact; on the lattice itself the
    # close-pair term vanishes (no neighbour is closer than d0)
    d0 = 0.01
    n_side = 12 if dim == 2 else 8
    pos = lattice(dim, n_side, d0)
    a = np.array([3.0, -2.0, 0.5][:dim])
    re = 2.1 * d0
    n0, _ = ops.lattice_reference(dim, re, d0)
    inner = interior(pos, 3, n_side, d0)
    source = np.ones(len(pos), dtype=bool)
    period = NOP[:dim]
    g = np.empty_like(pos)
    offsets, indices = build_pairs(pos, re)
    ops.stabilized_gradient(pos, pos @ a + 1.0, offsets, indices, re, n0, period, inner,
                            source, source, source, d0, 0.3, g)
    assert np.allclose(g[inner], a, atol=1e-10)
    jittered = pos + 0.05 * d0 * rng.standard_normal(pos.shape)
    offsets, indices = build_pairs(jittered, re)
    ops.stabilized_gradient(jittered, jittered @ a, offsets, indices, re, n0, period, inner,
                            source, source, source, 0.0, 0.3, g)
    assert np.allclose(g[inner], a, atol=1e-9)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("periodic", [False, True])
def test_stage_kernels_match_numpy_reference(dim, periodic, rng):
    n = 300
    pos, box, period = random_cloud(rng, n, dim, periodic)
    re, dt = 1.1, 0.01
    # a list longer than the kernel radius, as the neighbour list with its skin is
    offsets, indices = build_pairs(pos, re + 0.3, period, np.zeros(dim))
    vel = rng.standard_normal((n, dim))
    force = rng.standard_normal((n, dim))
    gravity = np.array([0.0, -9.81, 0.5][:dim])
    fluid = rng.random(n) < 0.7

    acc = np.empty((n, dim))
    stages.explicit_acceleration(pos, vel, offsets, indices, re, 0.37, period, fluid, force,
                                 gravity, acc)
    expected = ref.explicit_acceleration(pos, vel, re, 0.37, fluid, force, gravity, period)
    assert np.allclose(acc, expected, rtol=1e-12, atol=1e-12)

    p, u = pos.copy(), vel.copy()
    stages.predict(p, u, acc, fluid, dt)
    p_ref, u_ref = ref.predict(pos, vel, acc, fluid, dt)
    assert np.array_equal(p, p_ref) and np.array_equal(u, u_ref)

    p, u = pos.copy(), vel.copy()
    stages.pressure_correction(p, u, force, fluid, -dt / 1000.0, dt)
    p_ref, u_ref = ref.pressure_correction(pos, vel, force, fluid, -dt / 1000.0, dt)
    assert np.allclose(p, p_ref, rtol=1e-15, atol=0) and np.allclose(u, u_ref, rtol=1e-15, atol=0)

    p, u = pos.copy(), vel.copy()
    stages.move_to_velocity(p, u, force, fluid, dt)
    p_ref, u_ref = ref.move_to_velocity(pos, vel, force, fluid, dt)
    assert np.array_equal(u, u_ref) and np.allclose(p, p_ref, rtol=1e-15, atol=0)

    # the mirrored viscous sum (scheme.walls.kind = "mirror"): the particles that are not
    # fluid behind a wall line, with random unit normals and depths, some zero
    normal = rng.standard_normal((n, dim))
    normal /= np.linalg.norm(normal, axis=1)[:, None]
    depth = np.where(rng.random(n) < 0.8, rng.random(n) * 0.5, 0.0)
    normal[fluid], depth[fluid] = 0.0, 0.0
    stages.explicit_acceleration_mirrored(pos, vel, offsets, indices, re, 0.37, period,
                                          fluid, normal, depth, 4.0, force, gravity, acc)
    expected = ref.explicit_acceleration_mirrored(pos, vel, re, 0.37, fluid, normal, depth,
                                                  4.0, force, gravity, period)
    assert np.allclose(acc, expected, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("dim", [2, 3])
def test_kernels_with_a_longer_list_ignore_pairs_beyond_the_radius(dim, rng):
    """The neighbour list holds pairs out to its skin; kernels keep to their radius."""
    n = 300
    pos = rng.random((n, dim)) * np.array([6.0, 5.0, 4.0][:dim])
    period = np.zeros(dim)
    re = 1.1
    exact = build_pairs(pos, re, period, np.zeros(dim))
    longer = build_pairs(pos, re + 0.4, period, np.zeros(dim))
    phi = rng.standard_normal(n)
    everyone = np.ones(n, dtype=bool)
    for use_min in (False, True):
        a, b = np.empty((n, dim)), np.empty((n, dim))
        ops.scalar_gradient(pos, phi, *exact, re, 4.2, period, everyone, everyone, use_min, a)
        ops.scalar_gradient(pos, phi, *longer, re, 4.2, period, everyone, everyone, use_min, b)
        assert np.allclose(a, b, rtol=1e-13, atol=1e-13)
    a, b = np.empty(n), np.empty(n)
    ops.number_density(pos, *exact, re, period, a)
    ops.number_density(pos, *longer, re, period, b)
    assert np.allclose(a, b, rtol=1e-13)


@pytest.mark.parametrize("dim", [2, 3])
def test_select_instead_of_branch_keeps_every_sum_to_the_bit(dim, rng):
    """Number density and explicit acceleration drop pairs outside the radius by a
    select, not a branch (``operators.pair_weight``).  On a lattice with pairs exactly
    at the radius (``r^2 = re^2``, counted, with ``w = 0``), a coincident pair (not
    counted) and a list longer than the radius, they must give the sums of the
    branching loop over the same list in the same order, bit for bit."""
    pos = lattice(dim, 4, 1.0)
    moved = rng.random(len(pos)) < 0.5  # the others keep pairs at exactly the radius
    pos[moved] += 0.02 * rng.standard_normal((int(moved.sum()), dim))
    pos = np.vstack([pos, pos[5]])  # a particle on top of particle 5
    n = len(pos)
    re, period = 2.0, np.zeros(dim)
    offsets, indices = build_pairs(pos, re + 0.4, period, np.zeros(dim))
    vel = rng.standard_normal((n, dim))
    force = rng.standard_normal((n, dim))
    gravity = np.array([0.0, -9.81, 0.5][:dim])
    fluid = np.ones(n, dtype=bool)
    density, acc = np.empty(n), np.empty((n, dim))
    ops.number_density(pos, offsets, indices, re, period, density)
    stages.explicit_acceleration(pos, vel, offsets, indices, re, 0.37, period, fluid, force,
                                 gravity, acc)
    at_radius = coincident = 0
    for i in range(n):
        s, a = 0.0, np.zeros(dim)
        for j in indices[offsets[i]:offsets[i + 1]]:
            r2 = float(sum((pos[j, d] - pos[i, d]) ** 2 for d in range(dim)))
            at_radius += r2 == re * re
            coincident += r2 == 0.0
            if 0.0 < r2 <= re * re:
                w = re / np.sqrt(r2) - 1.0
                s += w
                a += (vel[j] - vel[i]) * w
        assert density[i] == s
        assert np.array_equal(acc[i], 0.37 * a + force[i] + gravity)
    assert at_radius > 0 and coincident == 2  # the cases the test is about occurred


def test_max_speed_over_fluid_and_moving_walls(rng):
    vel = rng.standard_normal((50, 3))
    fluid = rng.random(50) < 0.5
    group = np.where(rng.random(50) < 0.2, 1, -1)
    moving = fluid | (group >= 0)
    assert stages.max_speed(vel, fluid, group) == np.sqrt((vel[moving] ** 2).sum(axis=1).max())
    assert stages.max_speed(vel, np.zeros(50, bool), np.full(50, -1)) == 0.0


def test_bounding_box_and_outside_box_match_numpy(rng):
    """The compiled box reductions give NumPy's results exactly (NaN included)."""
    for dim in (2, 3):
        pos = rng.standard_normal((500, dim))
        lo, hi = stages.bounding_box(pos)
        assert np.array_equal(lo, pos.min(axis=0)) and np.array_equal(hi, pos.max(axis=0))
        pos[17, 1] = np.nan
        lo, hi = stages.bounding_box(pos)
        assert np.array_equal(lo, pos.min(axis=0), equal_nan=True)
        assert np.isnan(lo[1]) and np.isnan(hi[1]) and np.isfinite(lo[0])
        mask = rng.random(500) < 0.7
        box_lo, box_hi = -np.full(dim, 1.5), np.full(dim, 1.2)
        outside = mask & np.any((pos < box_lo) | (pos > box_hi), axis=1)
        count, first = stages.outside_box(pos, mask, box_lo, box_hi)
        assert count == np.count_nonzero(outside) > 0
        assert first == np.flatnonzero(outside)[0]
        assert stages.outside_box(pos, mask, -np.full(dim, 9.0), np.full(dim, 9.0)) == (0, -1)


@pytest.mark.parametrize("dim", [2, 3])
def test_closed_form_correction_matches_numpy(dim, rng):
    """The stabilized gradient's corrective solve in closed form (2 x 2 eigenvalue, the
    trigonometric cubic in 3D, the adjugate) against NumPy's eigvalsh and solve, on
    random symmetric matrices, diagonal ones and a multiple of the identity (repeated
    eigenvalues), either side of the threshold."""
    mats = [np.eye(dim), np.diag(rng.random(dim) + 0.2)]
    for _ in range(200):
        a = rng.standard_normal((dim, dim))
        mats.append(a @ a.T + rng.random() * np.eye(dim))
    for m in mats:
        g = rng.standard_normal(dim)
        acc = np.zeros(15)
        acc[:dim] = g
        for a in range(dim):
            for b in range(dim):
                acc[6 + 3 * a + b] = m[a, b]
        for threshold in (0.3, 0.9):
            got = np.array(ops._corrected(tuple(acc), dim, threshold))[:dim]
            want = np.linalg.solve(m, g) if np.linalg.eigvalsh(m)[0] >= threshold else g
            assert np.allclose(got, want, rtol=1e-9, atol=1e-12 * np.abs(want).max())


@pytest.mark.parametrize("dim", [2, 3])
def test_the_loops_without_and_with_the_minimum_image_give_the_same_bits(dim, rng):
    """The pair loops run a copy compiled without the minimum image where no direction
    is periodic (``pairs.each_within``).  A period longer than twice the cloud changes
    no displacement (its rounding is 0, and ``dx - L * 0`` is ``dx``), so the loop with
    the minimum image must give the other's sums bit for bit: the divergence, the
    Laplacian, the stabilized gradient and the number density (``each_candidate``)."""
    n = 300
    pos, box, _ = random_cloud(rng, n, dim, False)
    re, n0, lam = 1.1, 4.2, 0.6
    plain = np.zeros(dim)
    far = np.zeros(dim)
    far[0] = 4.0 * float(np.ptp(pos[:, 0])) + 10.0 * re
    offsets, indices = build_pairs(pos, re, plain, np.zeros(dim))
    phi = rng.standard_normal(n)
    u = rng.standard_normal((n, dim))
    every = np.ones(n, dtype=bool)
    results = []
    for period in (plain, far):
        div, lap, dens = np.empty(n), np.empty(n), np.empty(n)
        grad = np.empty((n, dim))
        ops.vector_divergence(pos, u, offsets, indices, re, n0, period, every, every, div)
        ops.scalar_laplacian(pos, phi, offsets, indices, re, n0, lam, period, every, every,
                             lap)
        ops.stabilized_gradient(pos, phi, offsets, indices, re, n0, period, every, every,
                                every, every, 0.5, 0.3, grad)
        ops.number_density(pos, offsets, indices, re, period, dens)
        results.append((div, lap, grad, dens))
    for a, b in zip(*results, strict=True):
        assert np.array_equal(a, b)
    assert np.count_nonzero(results[0][0]) > n // 2  # sums that are not trivially zero


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("periodic", [False, True])
def test_the_pair_tables_give_the_lists_bits(dim, periodic, rng):
    """The operators the pressure stage evaluates several times at the same positions
    read the pairs from a table (``pairs.tabulate``) instead of the neighbour list: the
    same pairs in the same order with the same displacements and weights, so the same
    sums bit for bit (the divergence, the Laplacian, the stabilized gradient, the
    pressure matrix and its known Dirichlet values), on a list longer than the radius,
    with masks, and in the arrays of an earlier, larger table."""
    from mpsflow.kernels.pairs import tabulate
    from mpsflow.solvers.assembly import add_dirichlet_values, ppe_matrix

    n = 300
    pos, box, period = random_cloud(rng, n, dim, periodic)
    re, n0, lam = 1.1, 4.2, 0.6
    offsets, indices = build_pairs(pos, re + 0.3, period, np.zeros(dim))
    phi = rng.standard_normal(n)
    u = rng.standard_normal((n, dim))
    some = rng.random(n) < 0.8
    every = np.ones(n, dtype=bool)
    bigger = tabulate(pos, *build_pairs(pos, re + 0.6, period, np.zeros(dim)), period, re)
    row_of = np.where(some, np.cumsum(some) - 1, -1)
    dirichlet = some & (rng.random(n) < 0.2)
    kw = dict(re=re, n0_number_density=4.0, n0_laplacian=4.5, lambda0=lam, density=1000.0,
              dt=1e-3, relaxation=0.2, compressibility=1e-9, n_rows=int(some.sum()),
              divergence=rng.standard_normal(n))
    results = []
    for table, scalars in ((None, None), (tabulate(pos, offsets, indices, period, re),
                                          tabulate(pos, offsets, indices, period, re,
                                                   displacements=False)),
                           (tabulate(pos, offsets, indices, period, re, reuse=bigger),
                            tabulate(pos, offsets, indices, period, re,
                                     displacements=False, reuse=bigger))):
        div, lap, known = np.empty(n), np.empty(n), np.zeros(int(some.sum()))
        grad = np.empty((n, dim))
        ops.vector_divergence(pos, u, offsets, indices, re, n0, period, every, some, div,
                              table)
        ops.scalar_laplacian(pos, phi, offsets, indices, re, n0, lam, period, some, every,
                             lap, scalars)
        ops.stabilized_gradient(pos, phi, offsets, indices, re, n0, period, some, some,
                                every, some, 0.5, 0.3, grad, table)
        A, rhs = ppe_matrix(pos, offsets, indices, period, row_of, dirichlet,
                            4.0 + phi, table=scalars, **kw)
        add_dirichlet_values(pos, offsets, indices, re, period, row_of, dirichlet, phi, 0.7,
                             known, scalars)
        results.append((div, lap, grad, A.indptr, A.indices, A.data, rhs, known))
    for plain, tabled, reused in zip(*results, strict=True):
        assert np.array_equal(plain, tabled)
        assert np.array_equal(plain, reused)
    assert np.count_nonzero(results[0][0]) > n // 2  # sums that are not trivially zero
    assert np.count_nonzero(results[0][-1]) > n // 4
