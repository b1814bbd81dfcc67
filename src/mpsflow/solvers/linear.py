"""Linear-solve strategies for the symmetric positive-definite pressure equation.

Each strategy is chosen once at set-up and called every step with the new matrix,
the right-hand side and the previous pressure as initial guess (warm start).  All
stop at the relative residual ``|b - A x| <= tolerance |b|``; ``solve(...,
tolerance=t)`` stops one solve at ``t`` instead (the passes of the gradient-divergence
correction before its last, ``scheme.laplacian.correction_tolerance``).

- ``amg-cg`` (the default; ``amg`` is another name for it): compiled CG preconditioned
  by a compiled V-cycle on a reused smoothed-aggregation hierarchy whose coarse
  matrices follow the current matrix (:mod:`mpsflow.solvers.multigrid`); the fastest
  at every size measured (docs/performance.md).
- ``cg``: compiled CG with the Jacobi (diagonal) preconditioner; no set-up, but its
  iteration count grows like ``sqrt(N)``.
- ``jacobi-cg``: SciPy's CG with the Jacobi preconditioner (the default of the small
  channel-flow cases).
- ``pyamg-cg``: SciPy's CG preconditioned by PyAMG's smoothed-aggregation solver and
  its Python cycle; about three times slower than ``amg-cg``, kept as a reference.
- ``petsc``: PETSc's CG preconditioned by its algebraic multigrid (GAMG), through the
  optional petsc4py (:mod:`mpsflow.solvers.petsc`).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import LinearOperator, cg

from . import krylov
from .info import SolveInfo, relative_residual
from .multigrid import Hierarchy, inverse_diagonal, triple


def deterministic(build, *args, **kwargs):
    """Call ``build`` with NumPy's global random state seeded, then restore the state.

    PyAMG estimates spectral radii from a random start vector drawn from the global
    generator, so two hierarchies of the same matrix differ slightly; seeding makes
    runs (and restarts) reproducible bit for bit.
    """
    saved = np.random.get_state()
    np.random.seed(20240917)
    try:
        return build(*args, **kwargs)
    finally:
        np.random.set_state(saved)


class _CG:
    def __init__(self, tolerance: float, max_iterations: int):
        self.tolerance = tolerance
        self.max_iterations = max_iterations

    def preconditioner(self, A) -> tuple[LinearOperator | None, bool]:
        raise NotImplementedError

    def solve(self, A: sp.csr_matrix, b: np.ndarray, x0: np.ndarray, *,
              keep: bool = False, tolerance: float | None = None
              ) -> tuple[np.ndarray, SolveInfo]:
        """``A x = b`` from ``x0``; ``keep``: the next solve is with the same ``A`` (a
        strategy may keep what it made of it; this one keeps nothing); ``tolerance``:
        this solve's relative residual (default the strategy's)."""
        if not np.any(b):
            return np.zeros_like(b), SolveInfo(0, 0.0, True)
        tol = self.tolerance if tolerance is None else tolerance
        M, built = self.preconditioner(A)
        count = [0]

        def tick(_):
            count[0] += 1

        x, status = cg(A, b, x0=x0, rtol=tol, atol=0.0, maxiter=self.max_iterations,
                       M=M, callback=tick)
        res = relative_residual(A, x, b)
        # SciPy reports the iteration cap even when the last iteration converged
        return x, SolveInfo(count[0], res, status == 0 or res <= tol, built)


class JacobiCG(_CG):
    """Conjugate gradients preconditioned by the matrix diagonal."""

    name = "jacobi-cg"

    def preconditioner(self, A):
        inv = 1.0 / A.diagonal()
        return LinearOperator(A.shape, matvec=lambda v: inv * v, dtype=A.dtype), False


class AMGCG(_CG):
    """Conjugate gradients preconditioned by a smoothed-aggregation V-cycle (PyAMG).

    The hierarchy is built from one step's matrix and reused for ``reuse_steps``
    steps (the particles move little, so the old hierarchy stays a good
    preconditioner), or rebuilt early when the iteration count doubles.  The later
    passes of one matrix (each after a solve with ``keep``) count as one step.
    """

    name = "pyamg-cg"

    def __init__(self, tolerance: float, max_iterations: int, reuse_steps: int = 20):
        super().__init__(tolerance, max_iterations)
        self.reuse_steps = reuse_steps
        self._ml = None
        self._age = 0
        self._base_iterations = None
        self._last_iterations = 0
        self._kept = None  # the matrix of the last solve with keep
        self._again = False  # this solve is a later pass of that matrix

    def preconditioner(self, A):
        import pyamg

        # a later pass of the same matrix: the same hierarchy, not aged
        again = self._again and self._ml is not None
        stale = not again and (
            self._ml is None
            or self._ml.levels[0].A.shape != A.shape
            or self._age >= self.reuse_steps
            or (self._base_iterations is not None
                and self._last_iterations > 2 * max(self._base_iterations, 4))
        )
        if stale:
            self._ml = deterministic(pyamg.smoothed_aggregation_solver, A,
                                     symmetry="symmetric", max_coarse=500)
            self._age = 0
            self._base_iterations = None
        if not again:
            self._age += 1
        return self._ml.aspreconditioner(cycle="V"), stale

    def solve(self, A, b, x0, *, keep: bool = False, tolerance: float | None = None):
        self._again = self._kept is A
        self._kept = A if keep else None
        x, info = super().solve(A, b, x0, tolerance=tolerance)
        if tolerance is None:  # a looser solve says nothing of the hierarchy's age
            self._last_iterations = info.iterations
            if info.setup or self._base_iterations is None:
                self._base_iterations = info.iterations
        return x, info


class CompiledCG:
    """Conjugate gradients in compiled code, preconditioned by the matrix diagonal."""

    name = "cg"
    kind = krylov.JACOBI

    def __init__(self, tolerance: float, max_iterations: int):
        self.tolerance = tolerance
        self.max_iterations = max_iterations
        self._work = np.zeros((4, 0))
        self._dinv = np.zeros(0)
        self._no_levels = None

    def _vectors(self, n: int):
        if self._work.shape[1] != n:
            self._work = np.zeros((4, n))
            self._dinv = np.zeros(n)
        return self._work

    def _levels(self, A):
        """``(mats, dinvs, cinv, scratch, marks)`` of the V-cycle (unused by Jacobi)."""
        if self._no_levels is None:
            h = Hierarchy.trivial()
            self._no_levels = (h.mats, h.dinvs, h.cinv, h.scratch, h.marks)
        return self._no_levels

    def _run(self, A, b, x, tolerance: float):
        ap, ai, ad = triple(A)
        w = self._vectors(A.shape[0])
        if self.kind == krylov.JACOBI:  # the V-cycle has the diagonals of its levels
            inverse_diagonal(ap, ai, ad, self._dinv)
        mats, dinvs, cinv, scratch, marks = self._levels(A)
        return krylov.pcg(ap, ai, ad, np.ascontiguousarray(b, np.float64), x, tolerance,
                          self.max_iterations, self.kind, self._dinv, mats, dinvs, cinv,
                          scratch, marks, w[0], w[1], w[2], w[3])

    def solve(self, A: sp.csr_matrix, b: np.ndarray, x0: np.ndarray, *,
              keep: bool = False, tolerance: float | None = None
              ) -> tuple[np.ndarray, SolveInfo]:
        x = np.array(x0, dtype=np.float64, copy=True)
        it, res, ok = self._run(A, b, x, self.tolerance if tolerance is None else tolerance)
        return x, SolveInfo(int(it), float(res), bool(ok))


class CompiledAMG(CompiledCG):
    """Compiled CG preconditioned by a compiled smoothed-aggregation V-cycle.

    The aggregates and prolongators are built by PyAMG and kept; every solve first
    forms the coarse matrices of the current matrix (Galerkin products), so an old
    hierarchy stays a good preconditioner while the particles move a little.  The
    set-up is redone when ``reuse_steps`` matrices have used it (the passes of one
    step's matrix, each after the first told by ``keep``, count once), when the
    iterations lost to its age since it was built (above the fewest seen since) add up to
    ``rebuild_iterations`` (about what a set-up costs, in iterations), or when a
    solve does not converge (which is then repeated with the new hierarchy).
    """

    name = "amg-cg"
    kind = krylov.VCYCLE
    rebuild_iterations = 20

    def __init__(self, tolerance: float, max_iterations: int, reuse_steps: int = 20,
                 max_coarse: int = 100):
        super().__init__(tolerance, max_iterations)
        self.reuse_steps = reuse_steps
        self.max_coarse = max_coarse
        self.hierarchy: Hierarchy | None = None
        self._kept = None  # the matrix whose coarse levels are formed (solve's keep)
        self.setups = 0
        self._age = 0
        self._fewest = 0
        self._lost = 0

    def _stale(self, A) -> bool:
        h = self.hierarchy
        return (h is None or h.shape != A.shape or self._age >= self.reuse_steps
                or self._lost >= self.rebuild_iterations)

    def state_dict(self) -> dict:
        """The set-up in use and its age: what makes the next solves the same to the bit
        after a restart (:meth:`load_state_dict`)."""
        h = self.hierarchy
        if h is None:
            return {}
        d = {"rows": int(h.shape[0]), "levels": len(h.transfer), "setups": self.setups,
             "age": self._age, "lost": self._lost,
             "fewest": -1 if self._fewest is None else self._fewest}
        for lv, (P, _) in enumerate(h.transfer):
            d.update({f"P{lv}.data": P.data, f"P{lv}.indices": P.indices,
                      f"P{lv}.indptr": P.indptr, f"P{lv}.columns": int(P.shape[1])})
        return d

    def load_state_dict(self, d: dict) -> None:
        if "rows" not in d:
            return
        n = int(d["rows"])
        prolongators = []
        for lv in range(int(d["levels"])):
            rows = n if lv == 0 else prolongators[-1].shape[1]
            prolongators.append(sp.csr_matrix(
                (np.array(d[f"P{lv}.data"]), np.array(d[f"P{lv}.indices"]),
                 np.array(d[f"P{lv}.indptr"])), shape=(rows, int(d[f"P{lv}.columns"]))))
        self.hierarchy = Hierarchy.from_prolongators(prolongators, (n, n))
        self.setups = int(d["setups"])
        self._age = int(d["age"])
        self._lost = int(d["lost"])
        fewest = int(d["fewest"])
        self._fewest = None if fewest < 0 else fewest

    def _build(self, A) -> None:
        self.hierarchy = None  # free the old one before the set-up's peak
        self._kept = None
        self.hierarchy = Hierarchy(A, self.max_coarse)
        self.setups += 1
        self._age = 0
        self._lost = 0
        self._fewest = None

    def _levels(self, A):
        h = self.hierarchy
        if self._kept is not A or h.mats is None:  # the same matrix: the same levels
            h.refresh(A)
        return h.mats, h.dinvs, h.cinv, h.scratch, h.marks

    def solve(self, A, b, x0, *, keep: bool = False, tolerance: float | None = None):
        """As the base class; with ``keep`` the coarse levels formed for ``A`` are kept
        for the next solve with the same matrix (the passes of the gradient-divergence
        correction), which then skips their Galerkin products; without, they are
        dropped after the solve.  A solve to another ``tolerance`` is left out of the
        iterations that age the hierarchy (its count says nothing of it)."""
        tol = self.tolerance if tolerance is None else tolerance
        again = self._kept is A  # a later pass of the same matrix: it does not age the set-up
        built = not again and self._stale(A)
        if built:
            self._build(A)
        x = np.array(x0, dtype=np.float64, copy=True)
        it, res, ok = self._run(A, b, x, tol)
        total = it
        if not ok and not built:
            self._build(A)
            built = True
            x[:] = x0
            it, res, ok = self._run(A, b, x, tol)
            total += it
        if keep:
            self._kept = A
        else:
            self.hierarchy.release()
            self._kept = None
        if not again or built:
            self._age += 1
        if it > 0 and tolerance is None:  # a zero right-hand side says nothing either
            if self._fewest is None or it < self._fewest:
                self._fewest = it
            self._lost += it - self._fewest
        return x, SolveInfo(int(total), float(res), bool(ok), built)


METHODS = ("amg-cg", "cg", "jacobi-cg", "pyamg-cg", "petsc")
ALIASES = {"amg": "amg-cg"}


def make_linear_solver(method: str, tolerance: float, max_iterations: int,
                       amg_reuse_steps: int = 20):
    """The strategy named ``method`` (one of :data:`METHODS` or :data:`ALIASES`)."""
    method = ALIASES.get(method, method)
    if method == "jacobi-cg":
        return JacobiCG(tolerance, max_iterations)
    if method == "pyamg-cg":
        return AMGCG(tolerance, max_iterations, amg_reuse_steps)
    if method == "cg":
        return CompiledCG(tolerance, max_iterations)
    if method == "amg-cg":
        return CompiledAMG(tolerance, max_iterations, amg_reuse_steps)
    if method == "petsc":
        from .petsc import PetscCG  # petsc4py is optional and imported only here

        return PetscCG(tolerance, max_iterations)  # a reused PETSc set-up does not pay
    raise ValueError(f"unknown pressure solver '{method}' (known: {', '.join(METHODS)})")
