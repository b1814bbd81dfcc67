"""Numba kernels. Each one has a plain NumPy twin in :mod:`mpsflow.kernels.reference`."""

import numpy as np

# Loop counters and positions that index arrays in the compiled kernels are made
# unsigned with ``U``: numba tests every signed index for a negative value (Python's
# wrap-around) and an unsigned one not, which saves a sparse product 17-31 %
# (docs/performance-history.md).  ``range(U(a), U(b))`` counts in uint64; add ``U(1)``, not
# ``1``, to such a counter (numba makes ``uint64 + int64`` an int64).  Only for values
# known to be >= 0.
U = np.uint64
