"""Pressure solvers against a direct solve on MPS pressure matrices, 2D and 3D."""

import numba
import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from conftest import lattice

from mpsflow.kernels.operators import lattice_reference, number_density
from mpsflow.neighbors import build_pairs
from mpsflow.solvers import assembly, petsc
from mpsflow.solvers.assembly import assemble_ppe, ppe_matrix
from mpsflow.solvers.linear import METHODS, CompiledAMG, make_linear_solver
from mpsflow.solvers.multigrid import (
    Hierarchy,
    RowSlots,
    _jacobi_radius,
    _rows,
    _spgemm_fill,
    _tasks,
    aggregates,
    aggregation_setup,
    spgemm,
    triple,
)

# petsc needs the optional petsc4py (scripts/install-petsc.sh)
SOLVERS = [pytest.param(m, marks=pytest.mark.skipif(not petsc.available(),
                                                    reason="petsc4py is not importable"))
           if m == "petsc" else m for m in METHODS]


def ppe(dim, side, rng, jitter=0.1, shift=None, seed_pos=None, surface_layers=2.5):
    """An MPS pressure matrix on a jittered lattice whose top two layers are free
    surface (Dirichlet rows), with the number-density source of that cloud.  Spacing
    and time step as in a laboratory dam break (2 mm, 0.3 ms), so that the
    compressibility term is as small against the Laplacian as in a run."""
    d0 = 0.002
    re_n, re_l = 2.1 * d0, 3.1 * d0
    pos = lattice(dim, side, d0) if seed_pos is None else seed_pos.copy()
    if shift is None:
        shift = rng.uniform(-jitter, jitter, pos.shape)
    pos = pos + shift * d0
    period = np.zeros(dim)
    offsets, indices = build_pairs(pos, re_l * 1.01, period)
    n = len(pos)
    nd = np.empty(n)
    number_density(pos, offsets, indices, re_n, period, nd)
    n0, _ = lattice_reference(dim, re_n, d0)
    n0_l, lam = lattice_reference(dim, re_l, d0)
    surface = pos[:, -1] > (side - surface_layers) * d0
    row_of = np.arange(n, dtype=np.int64)
    indptr, cols, vals, rhs = assemble_ppe(
        pos, offsets, indices, period, row_of, surface, nd, re=re_l, n0_number_density=n0,
        n0_laplacian=n0_l, lambda0=lam, density=1000.0, dt=3e-4, relaxation=0.2,
        compressibility=0.45e-9, n_rows=n)
    A = sp.csr_matrix((vals, cols, indptr), shape=(n, n))
    A.sort_indices()
    return A, rhs, pos


@pytest.fixture(scope="module")
def systems():
    rng = np.random.default_rng(7)
    return {2: ppe(2, 40, rng), 3: ppe(3, 12, rng)}


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("method", SOLVERS)
@pytest.mark.parametrize("rtol", [1e-4, 1e-8])
def test_solvers_agree_with_direct_solve(systems, dim, method, rtol):
    A, b, _ = systems[dim]
    exact = spla.spsolve(A.tocsc(), b)
    solver = make_linear_solver(method, rtol, 5000, 20)
    x, info = solver.solve(A, b, np.zeros_like(b))
    assert info.converged
    assert info.iterations > 0
    assert info.residual <= rtol * 1.0001
    assert np.linalg.norm(A @ x - b) <= rtol * np.linalg.norm(b) * 1.0001
    # the error is bounded by the condition number times the residual; in the energy
    # norm these matrices give about 10x the tolerance at most
    err = np.linalg.norm(x - exact) / np.linalg.norm(exact)
    assert err < 200 * rtol
    # Dirichlet (free-surface) rows are exactly zero
    identity = np.diff(A.indptr) == 1
    assert np.all(np.abs(x[identity]) <= 1e-12 * np.abs(exact).max() + 0.0)


def test_multigrid_iterations_do_not_grow_with_size():
    rng = np.random.default_rng(3)
    counts = {}
    for side in (30, 60, 120):
        A, b, _ = ppe(2, side, rng)
        amg = make_linear_solver("amg", 1e-8, 1000)
        cg = make_linear_solver("cg", 1e-8, 5000)
        counts[side] = (amg.solve(A, b, np.zeros_like(b))[1].iterations,
                        cg.solve(A, b, np.zeros_like(b))[1].iterations)
    amg_its = [c[0] for c in counts.values()]
    cg_its = [c[1] for c in counts.values()]
    print("iterations (amg, jacobi cg) by lattice side:", counts)
    assert max(amg_its) <= 1.5 * min(amg_its)
    assert max(amg_its) <= 30
    assert cg_its[-1] > 2.5 * cg_its[0]  # Jacobi CG grows like sqrt(N)


@pytest.mark.parametrize("method", SOLVERS)
def test_warm_start_reduces_iterations(systems, method):
    A, b, _ = systems[2]
    exact = spla.spsolve(A.tocsc(), b)
    rng = np.random.default_rng(1)
    near = exact * (1 + 1e-3 * rng.standard_normal(len(b)))
    near[np.diff(A.indptr) == 1] = 0.0
    cold = make_linear_solver(method, 1e-8, 5000, 20).solve(A, b, np.zeros_like(b))[1]
    warm = make_linear_solver(method, 1e-8, 5000, 20).solve(A, b, near)[1]
    print(method, "iterations cold/warm:", cold.iterations, warm.iterations)
    assert warm.iterations < cold.iterations


def test_zero_right_hand_side_gives_zero():
    A, b, _ = ppe(2, 10, np.random.default_rng(0))
    for method in METHODS:
        if method == "petsc" and not petsc.available():
            continue
        x, info = make_linear_solver(method, 1e-6, 100).solve(A, np.zeros_like(b),
                                                              np.ones_like(b))
        assert info.iterations == 0 and not np.any(x)


def test_unknown_method_is_refused():
    with pytest.raises(ValueError, match="unknown pressure solver 'lu'"):
        make_linear_solver("lu", 1e-6, 10)


def test_hierarchy_is_reused_on_moved_particles_and_new_surface():
    """An old set-up keeps working after the particles moved and the free surface changed:
    the coarse matrices follow the current matrix."""
    rng = np.random.default_rng(11)
    A0, b0, pos = ppe(2, 50, rng)
    solver = CompiledAMG(1e-8, 500, reuse_steps=100)
    first = solver.solve(A0, b0, np.zeros_like(b0))[1]
    assert first.setup
    A1, b1, _ = ppe(2, 50, rng, seed_pos=pos, shift=rng.uniform(-0.15, 0.15, pos.shape),
                    surface_layers=3.5)
    flipped = (np.diff(A1.indptr) == 1) != (np.diff(A0.indptr) == 1)
    assert flipped.any()
    moved = solver.solve(A1, b1, np.zeros_like(b1))[1]
    fresh = CompiledAMG(1e-8, 500).solve(A1, b1, np.zeros_like(b1))[1]
    assert not moved.setup and moved.converged and solver.setups == 1
    assert moved.iterations <= fresh.iterations + 4


def test_kept_levels_serve_the_next_solve_with_the_same_matrix(monkeypatch):
    """``keep=True`` (the passes of the gradient-divergence correction): the next solve
    with the same matrix skips the Galerkin products and gives the same bits; another
    matrix, or a solve without ``keep``, forms them anew."""
    rng = np.random.default_rng(5)
    A, b, pos = ppe(2, 30, rng)
    A1, b1, _ = ppe(2, 30, rng, seed_pos=pos, shift=rng.uniform(-0.1, 0.1, pos.shape))
    plain, kept = CompiledAMG(1e-8, 500), CompiledAMG(1e-8, 500)
    refreshes = []
    original = Hierarchy.refresh
    monkeypatch.setattr(Hierarchy, "refresh",
                        lambda h, M: refreshes.append(M) or original(h, M))
    x0 = np.zeros_like(b)
    first = [plain.solve(A, b, x0)[0], plain.solve(A, 2 * b, x0)[0]]
    count = len(refreshes)
    second = [kept.solve(A, b, x0, keep=True)[0], kept.solve(A, 2 * b, x0, keep=True)[0]]
    assert len(refreshes) - count == 1  # one refresh for the two solves
    assert all(np.array_equal(p, k) for p, k in zip(first, second, strict=True))
    kept.solve(A1, b1, np.zeros_like(b1), keep=True)  # another matrix: refreshed
    assert refreshes[-1] is A1
    kept.solve(A1, b1, np.zeros_like(b1))  # kept from the last: no refresh, then dropped
    assert refreshes[-1] is A1 and len(refreshes) - count == 2
    assert kept.hierarchy.mats is None


def test_hierarchy_is_rebuilt_when_the_size_changes():
    rng = np.random.default_rng(2)
    solver = CompiledAMG(1e-6, 500, reuse_steps=100)
    for side in (20, 21):
        A, b, _ = ppe(2, side, rng)
        info = solver.solve(A, b, np.zeros_like(b))[1]
        assert info.setup and info.converged
    assert solver.setups == 2


def test_hierarchy_is_rebuilt_after_reuse_steps():
    A, b, _ = ppe(2, 20, np.random.default_rng(4))
    solver = CompiledAMG(1e-6, 500, reuse_steps=3)
    setups = [solver.solve(A, b, np.zeros_like(b))[1].setup for _ in range(7)]
    assert setups == [True, False, False, True, False, False, True]


def test_vcycle_is_a_symmetric_positive_definite_preconditioner(systems):
    A, _, _ = systems[2]
    h = Hierarchy(A)
    h.refresh(A)
    rng = np.random.default_rng(5)
    u, v = rng.standard_normal((2, A.shape[0]))
    mu, mv = np.zeros_like(u), np.zeros_like(v)
    h.apply(u, mu)
    h.apply(v, mv)
    assert h.levels >= 2
    assert abs(mu @ v - u @ mv) <= 1e-10 * abs(mu @ v)
    assert mu @ u > 0 and mv @ v > 0


def test_sparse_product_matches_scipy(systems):
    A, _, _ = systems[3]
    h = Hierarchy(A)
    P, R = h.transfer[0]
    AP, lengths = spgemm(A, P, sort=False)
    C, _ = spgemm(R, AP)
    ref = (R @ A @ P).tocsr()
    for i in range(C.shape[0]):
        assert np.all(np.diff(C.indices[C.indptr[i]:C.indptr[i + 1]]) > 0)  # sorted rows
    assert abs(C - ref).max() <= 1e-12 * abs(ref).max()
    # with the row lengths of a similar product as a hint: the same result, also when
    # some rows do not fit the room the hint gives them
    short = lengths.copy()
    short[::7] = 0
    few = lengths.copy()
    few[::97] = 0
    for hint in (lengths, short, few):
        again, got = spgemm(A, P, hint)
        assert np.array_equal(got, lengths)
        assert abs(again - (A @ P)).max() <= 1e-12 * abs(ref).max()
        assert np.all(np.diff(again.indices[again.indptr[5]:again.indptr[6]]) > 0)
        # left in its room (rows with gaps; the few misfits in spare room at the end,
        # too many of them give exact arrays), and read by the next product: the same
        # coarse matrix
        slotted, got = spgemm(A, P, hint, sort=False, slots=True)
        assert isinstance(slotted, RowSlots)
        assert np.array_equal(got, lengths)
        assert np.array_equal(slotted.ends - slotted.starts, lengths)
        in_room = slotted.indices.shape[0] > lengths.sum()
        assert in_room == (hint is not short)
        C2, _ = spgemm(R, slotted)
        assert abs(C2 - ref).max() <= 1e-12 * abs(ref).max()


def test_product_tasks_share_the_work_and_not_the_result(systems):
    """The tasks of a sparse product hold about equal numbers of the left matrix's
    non-zeros, also where its long rows all come first (as in ``R``, whose last rows are
    single-particle aggregates); each task at most one row above an equal share.  The
    product is the same, bit for bit, with tasks of equal rows."""
    A, _, _ = systems[3]
    h = Hierarchy(A)
    P, R = h.transfer[0]
    AP, _ = spgemm(A, P, sort=False)
    lengths = np.diff(R.indptr)
    tasks = _tasks(R.shape[0], R.indptr)
    assert tasks[0] == 0 and tasks[-1] == R.shape[0] and np.all(np.diff(tasks) >= 0)
    work = np.diff(R.indptr[tasks])
    count = tasks.shape[0] - 1
    assert work.max() <= R.nnz / count + lengths.max()
    # the same product from tasks of equal rows (the fill kernel called directly)
    C, _ = spgemm(R, AP)
    cs, ce, _, _ = _rows(C)
    ci = np.empty_like(C.indices).view(np.uint32)
    cv = np.empty_like(C.data)
    got = np.empty(R.shape[0], np.int32)
    _spgemm_fill(*_rows(R), *_rows(AP), AP.shape[1], np.empty(0, np.int64), cs, ce, ci, cv,
                 got, True, _tasks(R.shape[0]))
    assert np.array_equal(got, np.diff(C.indptr))
    assert np.array_equal(ci, C.indices.view(np.uint32))
    assert np.array_equal(cv, C.data)


def test_every_row_has_a_coarse_representation(systems):
    """Free-surface identity rows get aggregates of their own on the first level."""
    A, _, _ = systems[2]
    P, _ = aggregation_setup(A)[0]
    identity = np.diff(A.indptr) == 1
    assert identity.any()
    assert np.all(np.diff(P.indptr) > 0)


def test_jacobi_radius_estimate(systems):
    A, _, _ = systems[2]
    d = A.diagonal()
    scaled = sp.diags(1 / np.sqrt(d)) @ A @ sp.diags(1 / np.sqrt(d))
    true = spla.eigsh(scaled, k=1, which="LA", return_eigenvectors=False)[0]
    est = _jacobi_radius(*triple(A), 30)
    assert 0.9 * true <= est <= true * (1 + 1e-12)


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs two numba threads")
@pytest.mark.parametrize("method", ["amg", "cg"])
def test_result_does_not_depend_on_the_thread_count(systems, method):
    A, b, _ = systems[2]
    before = numba.get_num_threads()
    out = []
    try:
        for threads in (1, 2):
            numba.set_num_threads(threads)
            x, info = make_linear_solver(method, 1e-8, 5000).solve(A, b, np.zeros_like(b))
            out.append((x, info.iterations))
    finally:
        numba.set_num_threads(before)
    assert out[0][1] == out[1][1]
    assert np.array_equal(out[0][0], out[1][0])


def assembly_inputs(rng):
    """A jittered 20 x 20 lattice (d0 = 2 mm) with skin-wide neighbour lists, its number
    density, a free surface in the top layers, and the assembly's constants."""
    _, _, pos = ppe(2, 20, rng)
    d0 = 0.002
    offsets, indices = build_pairs(pos, 3.1 * d0 * 1.13, np.zeros(2))
    nd = np.empty(len(pos))
    number_density(pos, offsets, indices, 2.1 * d0, np.zeros(2), nd)
    n0, _ = lattice_reference(2, 2.1 * d0, d0)
    n0_l, lam = lattice_reference(2, 3.1 * d0, d0)
    surface = pos[:, -1] > 17.5 * d0
    kw = dict(re=3.1 * d0, n0_number_density=n0, n0_laplacian=n0_l, lambda0=lam,
              density=1000.0, dt=3e-4, relaxation=0.2, compressibility=0.45e-9)
    return pos, offsets, indices, nd, surface, kw


def test_assembly_rows_are_sorted_whatever_the_order_of_the_lists():
    """Rows come out sorted from the sorted neighbour lists (no sort needed), and an
    unsorted list gives the same matrix."""
    rng = np.random.default_rng(3)
    pos, offsets, indices, nd, surface, kw = assembly_inputs(rng)
    n = len(pos)
    shuffled = indices.copy()
    for i in range(n):
        rng.shuffle(shuffled[offsets[i]:offsets[i + 1]])
    row_of = np.arange(n, dtype=np.int64)
    kw["n_rows"] = n
    got = [assemble_ppe(pos, offsets, ix, np.zeros(2), row_of, surface, nd, **kw)
           for ix in (indices, shuffled)]
    for indptr, cols, _, _ in got:
        for i in range(n):
            assert np.all(np.diff(cols[indptr[i]:indptr[i + 1]]) > 0)
    for a, b in zip(got[0], got[1], strict=True):
        assert np.allclose(a, b, rtol=1e-14, atol=0)
    M, b = ppe_matrix(pos, offsets, indices, np.zeros(2), row_of, surface, nd, **kw)
    assert M.has_sorted_indices and np.array_equal(M.indices, got[0][1])
    assert np.allclose((M - M.T).data, 0.0, atol=1e-9 * abs(M.data).max())


def test_assembly_from_the_last_row_lengths_gives_the_same_matrix_bit_for_bit(monkeypatch):
    """With a hint (the last step's row lengths) the rows are filled into room and moved
    together; rows that outgrow their room are filled again into spare room, and where a
    move would overwrite a row not yet moved the assembly counts after all.  Every path
    gives the counted matrix exactly (values compared bit for bit, not within a
    tolerance: the same arithmetic in the same order)."""
    pos, offsets, indices, nd, surface, kw = assembly_inputs(np.random.default_rng(5))
    n = len(pos)
    row_of = np.arange(n, dtype=np.int64)
    row_of[::7] = -1  # dummies: no row
    n_rows = int(np.count_nonzero(row_of >= 0))
    row_of[row_of >= 0] = np.arange(n_rows)
    kw["n_rows"] = n_rows
    args = (pos, offsets, indices, np.zeros(2), row_of, surface, nd)
    counted = assemble_ppe(*args, **kw)
    exact = np.diff(counted[0])
    assert (exact > 1).sum() > 100 and (exact == 1).sum() > 20  # interior and surface rows
    mid = n_rows // 2 + int(np.argmax(exact[n_rows // 2:] > 10))
    spill = exact.copy()
    spill[mid] = 2  # room 4: filled again into spare room, then moved down
    overwrite = exact.copy()
    overwrite[0] = 2  # row 0 spills and would overwrite row 1 when moved down
    assert exact[0] > 4 and exact[mid] > 10
    calls = {"count": 0, "spill": 0}
    count, fill = assembly._count, assembly._fill

    def counting(*a):
        calls["count"] += 1
        return count(*a)

    def filling(*a):
        calls["spill"] += a[14].shape[0] < n_rows  # a fill of some rows only
        return fill(*a)

    monkeypatch.setattr(assembly, "_count", counting)
    monkeypatch.setattr(assembly, "_fill", filling)
    cases = {"exact": (exact, 0, 0), "more room": (exact + 5, 0, 0),
             "spills": (spill, 0, 1), "overwrites": (overwrite, 1, 1),
             "surface rows only": (np.ones(n_rows, np.int64), 0, 0)}
    for name, (hint, counts, spills) in cases.items():
        calls.update(count=0, spill=0)
        got = assemble_ppe(*args, **kw, hint=hint.astype(np.int32))  # as the step keeps it
        assert (calls["count"], calls["spill"]) == (counts, spills), name
        for a, b in zip(counted, got, strict=True):
            assert a.dtype == b.dtype and np.array_equal(a, b), name


@pytest.mark.parametrize("dim", [2, 3])
def test_aggregates_are_pyamgs(systems, dim):
    """The strength pattern computed here gives PyAMG's standard aggregation exactly."""
    from pyamg.aggregation.aggregate import standard_aggregation
    from pyamg.strength import symmetric_strength_of_connection

    A = systems[dim][0]
    for theta in (0.0, 0.01, 0.25):
        op = sp.csr_matrix(standard_aggregation(symmetric_strength_of_connection(A, theta))[0])
        expected = np.full(A.shape[0], -1)
        has = np.diff(op.indptr) > 0
        expected[has] = op.indices
        agg, count = aggregates(A, theta)
        # (no aggregate at all: PyAMG returns one empty column, here none)
        assert count == (op.shape[1] if op.nnz else 0) and np.array_equal(agg, expected)


@pytest.mark.parametrize("method", SOLVERS)
def test_a_solve_stops_at_its_own_tolerance(systems, method):
    """``solve(..., tolerance=t)`` (the gradient-divergence correction's passes before its
    last, ``scheme.laplacian.correction_tolerance``) stops that solve at the relative
    residual ``t`` instead of the strategy's, in fewer iterations; the next solve has
    the strategy's own again."""
    A, b, _ = systems[2]
    solver = make_linear_solver(method, 1e-8, 5000, 20)
    x0 = np.zeros_like(b)
    loose = solver.solve(A, b, x0, tolerance=1e-2)[1]
    full = solver.solve(A, b, x0)[1]
    assert loose.converged and loose.residual <= 1e-2 * 1.0001
    assert 0 < loose.iterations < full.iterations
    assert full.converged and full.residual <= 1e-8 * 1.0001


def test_a_looser_solve_does_not_age_the_hierarchy():
    """The multigrid set-up is rebuilt once the iterations above the fewest seen add up
    (``CompiledAMG.rebuild_iterations``); a solve to a looser tolerance, which takes
    far fewer, must not set the fewest, or every full solve after it would count as
    lost and the set-up be rebuilt every few steps."""
    rng = np.random.default_rng(3)
    A, b, _ = ppe(2, 30, rng)
    solver = CompiledAMG(1e-8, 500, reuse_steps=100)
    x0 = np.zeros_like(b)
    solver.solve(A, b, x0)
    fewest, lost = solver._fewest, solver._lost
    for _ in range(10):
        assert solver.solve(A, b, x0, tolerance=1e-2, keep=True)[1].iterations < fewest
        solver.solve(A, b, x0)
    assert solver._fewest == fewest and solver._lost == lost
    assert solver.setups == 1


def test_the_passes_of_one_matrix_age_the_hierarchy_once():
    """``reuse_steps`` counts matrices: the deferred correction solves one step's matrix
    three times (``keep`` on all but the last), and counted as three steps the set-up
    was rebuilt three times as often as for one solve a step (186 against 61 set-ups in
    the same dam-break run).  Three passes a matrix over ``reuse_steps`` matrices use one
    set-up; the next matrix builds the second."""
    rng = np.random.default_rng(4)
    A, b, _ = ppe(2, 20, rng)
    solver = CompiledAMG(1e-8, 500, reuse_steps=4)
    x0 = np.zeros_like(b)
    for step in range(4):
        M = A.copy()  # a new matrix each step, as the particles move
        solver.solve(M, b, x0, tolerance=1e-2, keep=True)
        solver.solve(M, b, x0, tolerance=1e-2, keep=True)
        solver.solve(M, b, x0)
        assert solver.setups == 1 and solver._age == step + 1
    solver.solve(A.copy(), b, x0)
    assert solver.setups == 2


def test_the_passes_of_one_matrix_share_the_pyamg_hierarchy():
    """As for the compiled multigrid: the later passes of one matrix (after a solve with
    ``keep``) reuse the PyAMG hierarchy and do not age it, so ``reuse_steps`` matrices
    share one set-up."""
    from mpsflow.solvers.linear import AMGCG

    rng = np.random.default_rng(5)
    A, b, _ = ppe(2, 20, rng)
    solver = AMGCG(1e-8, 500, reuse_steps=3)
    x0 = np.zeros_like(b)
    setups = []
    for _ in range(4):
        M = A.copy()
        for keep in (True, True, False):
            setups.append(solver.solve(M, b, x0, keep=keep)[1].setup)
    assert setups == [True] + [False] * 8 + [True, False, False]
