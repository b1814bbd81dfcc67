"""The pressure matrix (``solvers/assembly.py``) against its dense NumPy twin."""

import numpy as np
import pytest
from conftest import random_cloud

from mpsflow.kernels import reference as ref
from mpsflow.neighbors import build_pairs
from mpsflow.solvers.assembly import ppe_matrix


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("periodic", [False, True])
def test_matrix_matches_numpy_reference(dim, periodic, rng):
    """Dummies (no row), free-surface rows and the mixed source, on a list longer than
    the radius; with and without the last matrix's row lengths as a hint.  Each
    diagonal is a sum of a few dozen weights added in another order than NumPy's: 1e-12
    relative; the off-diagonal entries are single products, the same to the bit."""
    n = 300
    pos, box, period = random_cloud(rng, n, dim, periodic)
    re = 1.1
    offsets, indices = build_pairs(pos, re + 0.3, period, np.zeros(dim))
    has_row = rng.random(n) < 0.9
    row_of = np.where(has_row, np.cumsum(has_row) - 1, -1)
    dirichlet = has_row & (rng.random(n) < 0.2)
    number_density = 4.0 + rng.standard_normal(n)
    divergence = rng.standard_normal(n)
    kw = dict(re=re, n0_number_density=4.0, n0_laplacian=4.5, lambda0=0.6, density=1000.0,
              dt=1e-3, relaxation=0.2, compressibility=1e-9)
    dense, rhs_ref = ref.ppe_matrix(pos, row_of, dirichlet, number_density,
                                    divergence=divergence, period=period, **kw)
    A, rhs = ppe_matrix(pos, offsets, indices, period, row_of, dirichlet, number_density,
                        n_rows=int(has_row.sum()), divergence=divergence, **kw)
    assert A.has_sorted_indices
    off = ~np.eye(len(rhs), dtype=bool)
    assert np.array_equal(A.toarray()[off], dense[off])
    assert np.allclose(A.diagonal(), dense.diagonal(), rtol=1e-12, atol=0)
    assert np.allclose(rhs, rhs_ref, rtol=1e-12, atol=0)
    hinted, _ = ppe_matrix(pos, offsets, indices, period, row_of, dirichlet, number_density,
                           n_rows=int(has_row.sum()), divergence=divergence,
                           hint=np.diff(A.indptr).astype(np.int32), **kw)
    assert (hinted != A).nnz == 0
