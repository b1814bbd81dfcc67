"""The pressure solve of a distributed run: one PETSc matrix over all ranks.

Every rank assembles the pressure equation over its owned and halo particles with the
serial stage (:func:`mpsflow.stages.pressure.solve_pressure`), which hands it to this
solver: the owned rows (the first ones: owned particles come first) are kept, their
columns renumbered to global rows (a halo column becomes its owner's global row) and
given to :func:`mpsflow.solvers.petsc.assemble` as this rank's rows of an MPIAIJ
matrix.  Conjugate gradients preconditioned by GAMG then solve it with the serial
solver's settings (:class:`~mpsflow.solvers.petsc.PetscCG`): the unpreconditioned
residual test ``|r| <= tolerance |b|``, warm start from the previous pressure, a new
preconditioner every matrix (the later passes of one matrix, each after a solve with
``keep``, reuse its PETSc matrix and preconditioner).  The values returned at the halo
rows are the warm start; the caller refreshes them from their owners.

Repeatable to the bit: GAMG forms its coarse matrices with ``MatPtAP``, whose default
algorithm adds the contributions of other ranks in the order their messages arrive,
so two runs on 4 ranks differed at round-off from the first solve on.  The
``allatonce`` algorithm reduces them in a fixed order, and is chosen here
(``-matptap_via allatonce``, set while this solver sets up: the serial matrices'
``MatPtAP`` has no such algorithm) unless ``PETSC_OPTIONS`` names another.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..solvers.info import SolveInfo
from ..solvers.petsc import PetscCG, assemble


class DistributedPetscCG(PetscCG):
    """:class:`PetscCG` over the ranks of ``comm`` (an mpi4py communicator).

    :meth:`set_rows` says, after every change of the particles a rank holds, which
    local rows it owns and the global row of every local row."""

    name = "petsc-mpi"

    def __init__(self, comm, tolerance: float, max_iterations: int):
        super().__init__(tolerance, max_iterations)
        options = self.PETSc.Options()
        # only while this solver sets up: the serial matrices' PtAP has no allatonce
        self._ptap = comm.Get_size() > 1 and not options.hasName("matptap_via")
        self.comm = self.PETSc.Comm(comm)
        self.global_rows = np.zeros(0, dtype=np.int64)
        self.owned_rows = 0
        self.n_global = 0
        self._M = None  # the distributed matrix of the last solve with keep

    def set_rows(self, global_rows: np.ndarray, owned_rows: int, n_global: int) -> None:
        """``global_rows[i]``: the global row of local row ``i``; the first
        ``owned_rows`` local rows are this rank's, numbered consecutively."""
        self.global_rows = np.asarray(global_rows, dtype=np.int64)
        self.owned_rows = int(owned_rows)
        self.n_global = int(n_global)

    def solve(self, A: sp.csr_matrix, b: np.ndarray, x0: np.ndarray, *, keep: bool = False,
              tolerance: float | None = None):
        PETSc = self.PETSc
        k = self.owned_rows
        # a later pass of the matrix of a solve with keep (the passes of the
        # gradient-divergence correction): its PETSc matrix and set-up serve again
        again = self._kept is A and self._ksp is not None
        self._kept = A if keep else None
        bb = np.ascontiguousarray(b[:k], dtype=np.float64)
        x = np.array(x0, dtype=np.float64, copy=True)
        bnorm = float(np.sqrt(self.comm.tompi4py().allreduce(float(bb @ bb))))
        if bnorm == 0.0:
            self._release()
            return np.zeros_like(x), SolveInfo(0, 0.0, True)
        if not again:
            if self._M is not None:  # kept for a pass that did not come
                self._M.destroy()
            A = sp.csr_matrix(A)
            # a copy of the owned rows' values: sorting the renumbered columns below
            # permutes them, and the caller may solve with the same matrix again (the
            # passes of the gradient-divergence correction)
            own = sp.csr_matrix((A.data[:A.indptr[k]].copy(),
                                 self.global_rows[A.indices[:A.indptr[k]]],
                                 A.indptr[:k + 1]), shape=(k, self.n_global))
            own.sort_indices()
            self._M = assemble(own.indptr, own.indices, own.data, self.n_global,
                               comm=self.comm)
        M = self._M
        xk = x[:k].copy()
        size = (k, self.n_global)
        pb = PETSc.Vec().createWithArray(bb, size=size, comm=self.comm)
        px = PETSc.Vec().createWithArray(xk, size=size, comm=self.comm)
        options = PETSc.Options()
        if self._ptap:
            options["matptap_via"] = "allatonce"
        try:
            iterations, ok = self._run(M, pb, px, bnorm, not again, tolerance)
            if not ok and again:  # cannot happen with the same matrix; as in PetscCG
                again = False
                xk[:] = x[:k]
                more, ok = self._run(M, pb, px, bnorm, True, tolerance)
                iterations += more
        finally:
            if self._ptap:
                options.delValue("matptap_via")
        r = pb.duplicate()
        M.mult(px, r)
        r.axpy(-1.0, pb)
        residual = r.norm() / bnorm
        x[:k] = xk
        for obj in (pb, px, r):
            obj.destroy()
        if not keep:
            self._release()
        if not again:
            self.setups += 1
        return x, SolveInfo(int(iterations), float(residual), bool(ok), not again)

    def _release(self) -> None:
        """Free the kept matrix and set-up (collective, as their creation was)."""
        for obj in (self._ksp, self._M):
            if obj is not None:
                obj.destroy()
        self._ksp = self._M = None
        self._kept = None
