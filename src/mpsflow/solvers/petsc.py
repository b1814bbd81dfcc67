"""The pressure solve through PETSc (``solver.method = "petsc"``), via petsc4py.

PETSc's conjugate gradients preconditioned by its algebraic multigrid: GAMG
(smoothed aggregation) by default, or hypre's BoomerAMG where the installed PETSc
has it.  The convergence test is the one of the compiled solvers: the recursive,
unpreconditioned residual ``|r| <= tolerance |b|`` (PETSc's own relative test would
measure against the warm start's residual instead), at most ``max_iterations``
iterations, and the reported residual is the true one, ``|b - A x| / |b|``.  The
previous pressure is the initial guess.

The matrix is assembled each step from the rows of the SciPy CSR matrix
(:func:`assemble`, which takes a rank's own rows so that the same code serves a
distributed matrix).  The preconditioner is rebuilt for every matrix (the later passes
of one matrix, each after a solve with ``keep``, reuse it): PETSc can keep
one for later matrices (``reuse_steps`` > 1, rebuilt at once when a solve with the old
one does not converge, which is then repeated), but it keeps the old coarse matrices
too, unlike the compiled multigrid, whose coarse matrices follow the current matrix;
on the 20k dam break a reused GAMG needs 100 iterations instead of 13 and the solve
costs twice as much (docs/distributed.md).  ``solver.amg_reuse_steps`` does not
apply to it.

petsc4py is optional: importing :mod:`mpsflow` does not import it, and asking for
``petsc`` without it is a :class:`~mpsflow.errors.ParameterError` that says how to
install it (``scripts/install-petsc.sh`` in the source tree).

PETSc's multigrid set-up cannot be written to a checkpoint (``state_dict()`` is
empty): a run on ``petsc`` resumes with a new set-up, so it is guaranteed to go on
only to within the solver tolerance, not bit for bit.  With the default set-up for
every matrix nothing but the warm start (which the checkpoint holds) passes from one
solve to the next, and PETSc's set-up is deterministic, so a resumed run has been the
same bit for bit (tests/test_petsc.py); a reused set-up (``reuse_steps`` > 1) is not.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..errors import ParameterError
from .info import SolveInfo, relative_residual

INSTALL_HINT = ("install PETSc and petsc4py with scripts/install-petsc.sh from the mpsflow "
                "source tree (see the README), or choose solver.method = 'amg-cg'")
PRECONDITIONERS = ("gamg", "hypre")

_PETSC = None
_FAILURE: str | None = None


def _import_petsc():
    """petsc4py's ``PETSc`` module, initialised once; raises ImportError (or what the
    import raised) when it cannot be had."""
    global _PETSC
    if _PETSC is None:
        import petsc4py

        # Python keeps its own signal handling (a run stops cleanly on SIGINT/SIGTERM)
        petsc4py.init(["-no_signal_handler"])
        from petsc4py import PETSc

        _PETSC = PETSc
    return _PETSC


def petsc(option: str = "solver.method = 'petsc'"):
    """The ``PETSc`` module, or a one-line :class:`ParameterError` naming ``option``,
    what is missing and how to install it."""
    global _FAILURE
    if _FAILURE is None:
        try:
            return _import_petsc()
        except Exception as exc:  # missing, or built for another NumPy ("dtype size changed")
            first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            _FAILURE = f"{type(exc).__name__}: {first}"
    raise ParameterError(f"invalid value for '{option.split(' =')[0]}': {option} needs "
                         f"petsc4py, which cannot be imported ({_FAILURE}); {INSTALL_HINT}")


def available() -> bool:
    """Whether petsc4py can be imported (and PETSc initialised)."""
    try:
        petsc()
    except ParameterError:
        return False
    return True


def has_hypre() -> bool:
    """Whether the installed PETSc has hypre (BoomerAMG)."""
    PETSc = petsc()
    return bool(PETSc.Sys.hasExternalPackage("hypre"))


def assemble(indptr: np.ndarray, indices: np.ndarray, data: np.ndarray, n_global: int,
             comm=None):
    """PETSc's AIJ matrix of an ``n_global`` x ``n_global`` matrix from this rank's rows:
    ``indptr, indices, data`` as in a CSR matrix whose columns are global indices.  On
    one rank (``comm`` None: ``COMM_SELF``) these are all the rows."""
    PETSc = petsc()
    comm = PETSc.COMM_SELF if comm is None else comm
    n_local = len(indptr) - 1
    it = PETSc.IntType
    A = PETSc.Mat().createAIJ(
        size=((n_local, n_global), (n_local, n_global)),
        csr=(np.asarray(indptr, dtype=it), np.asarray(indices, dtype=it),
             np.asarray(data, dtype=PETSc.ScalarType)), comm=comm)
    A.setOption(PETSc.Mat.Option.SYMMETRIC, True)
    A.setOption(PETSc.Mat.Option.SPD, True)
    return A


class PetscCG:
    """Conjugate gradients preconditioned by PETSc's algebraic multigrid.

    ``preconditioner``: ``"gamg"`` (PETSc's smoothed aggregation) or ``"hypre"``
    (BoomerAMG, where PETSc has hypre).  ``reuse_steps``: matrices a preconditioner
    serves before it is rebuilt (1, the default: rebuilt for every matrix).  The later
    passes of one matrix (each after a solve with ``keep``, the passes of the
    gradient-divergence correction) reuse its preconditioner and count once.  Extra
    PETSc options can be given in the environment (``PETSC_OPTIONS``) under the prefix
    ``mpsflow_p_``, e.g. ``-mpsflow_p_pc_gamg_threshold 0.02``.
    """

    name = "petsc"
    prefix = "mpsflow_p_"
    comm = None  # PETSc's communicator of the solve; None: COMM_SELF (one rank)

    def __init__(self, tolerance: float, max_iterations: int, reuse_steps: int = 1,
                 preconditioner: str = "gamg"):
        if preconditioner not in PRECONDITIONERS:
            raise ValueError(f"unknown PETSc preconditioner '{preconditioner}' "
                             f"(known: {', '.join(PRECONDITIONERS)})")
        self.PETSc = petsc()
        if preconditioner == "hypre" and not has_hypre():
            raise ParameterError("the installed PETSc has no hypre (BoomerAMG); use GAMG")
        self.tolerance = tolerance
        self.max_iterations = max_iterations
        self.reuse_steps = max(1, int(reuse_steps))
        self.preconditioner = preconditioner
        self.setups = 0
        self._ksp = None
        self._rows = -1
        self._age = 0
        self._A = None
        self._kept = None  # the matrix of the last solve with keep

    def state_dict(self) -> dict:
        """Nothing: PETSc's hierarchy cannot be stored; a resumed run builds a new one."""
        return {}

    def load_state_dict(self, d: dict) -> None:
        pass

    def _new_ksp(self):
        PETSc = self.PETSc
        ksp = PETSc.KSP().create(PETSc.COMM_SELF if self.comm is None else self.comm)
        ksp.setOptionsPrefix(self.prefix)
        ksp.setType(PETSc.KSP.Type.CG)
        ksp.setNormType(PETSc.KSP.NormType.UNPRECONDITIONED)
        ksp.setInitialGuessNonzero(True)
        pc = ksp.getPC()
        if self.preconditioner == "hypre":
            pc.setType(PETSc.PC.Type.HYPRE)
            pc.setHYPREType("boomeramg")
        else:
            pc.setType(PETSc.PC.Type.GAMG)
        ksp.setFromOptions()
        return ksp

    def _run(self, A, b, x, bnorm: float, rebuild: bool,
             tolerance: float | None = None) -> tuple[int, bool]:
        if rebuild:  # a new KSP: KSPReset leaves GAMG's levels sized for the old hierarchy
            if self._ksp is not None:
                self._ksp.destroy()
            self._ksp = self._new_ksp()
        ksp = self._ksp
        ksp.getPC().setReusePreconditioner(not rebuild)  # petsc4py 3.18: on the PC
        ksp.setOperators(A)
        # |r| <= tol |b|: an absolute target, no relative one (PETSc's is relative to
        # the initial residual) and no divergence test (a warm start's |r0| is small)
        tol = self.tolerance if tolerance is None else tolerance
        ksp.setTolerances(rtol=0.0, atol=tol * bnorm, divtol=1e300,
                          max_it=self.max_iterations)
        ksp.solve(b, x)
        return int(ksp.getIterationNumber()), int(ksp.getConvergedReason()) > 0

    def solve(self, A: sp.csr_matrix, b: np.ndarray, x0: np.ndarray, *, keep: bool = False,
              tolerance: float | None = None):
        if not np.any(b):
            return np.zeros_like(b), SolveInfo(0, 0.0, True)
        PETSc = self.PETSc
        n = A.shape[0]
        again = self._kept is A and self._ksp is not None  # a later pass of that matrix
        self._kept = A if keep else None
        A = sp.csr_matrix(A)
        A.sort_indices()
        bb = np.ascontiguousarray(b, dtype=np.float64)
        x = np.array(x0, dtype=np.float64, copy=True)
        # a later pass solves with the PETSc matrix of the first (kept with the set-up)
        M = self._A if again else assemble(A.indptr, A.indices, A.data, n)
        pb = PETSc.Vec().createWithArray(bb, comm=PETSc.COMM_SELF)
        px = PETSc.Vec().createWithArray(x, comm=PETSc.COMM_SELF)
        built = self._ksp is None or self._rows != n or (
            not again and self._age >= self.reuse_steps)
        bnorm = float(np.linalg.norm(bb))
        it, ok = self._run(M, pb, px, bnorm, built, tolerance)
        total = it
        if not ok and not built:  # the old preconditioner no longer serves: rebuild, redo
            built = True
            x[:] = x0
            it, ok = self._run(M, pb, px, bnorm, True, tolerance)
            total += it
        if built:
            self.setups += 1
            self._age = 0
        if built or not again:
            self._age += 1
        self._rows = n
        if self._A is not None and self._A is not M:
            self._A.destroy()  # PETSc keeps what the reused preconditioner still needs
        self._A = M
        if self._age >= self.reuse_steps and not keep:  # the next builds anew: free this
            self._ksp.destroy()
            self._ksp = None
            self._A.destroy()
            self._A = None
        pb.destroy()
        px.destroy()
        return x, SolveInfo(int(total), float(relative_residual(A, x, b)), bool(ok), built)
