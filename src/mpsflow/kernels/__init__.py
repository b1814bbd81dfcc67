"""Numba kernels.

The kernels over particle pairs (:mod:`~mpsflow.kernels.operators`,
:mod:`~mpsflow.kernels.sps`, the explicit acceleration of :mod:`~mpsflow.kernels.stages`,
the pressure matrix of :mod:`mpsflow.solvers.assembly`, the dry walls of
:mod:`mpsflow.physics.dry_walls` and the shift of :mod:`~mpsflow.kernels.shifting`) loop
over the neighbour lists with :mod:`~mpsflow.kernels.pairs`.  Each of them, and each of
the step's update stages, has a plain NumPy twin in :mod:`mpsflow.kernels.reference` that
it is tested against on random clouds in 2D and 3D.  The reductions of
:mod:`~mpsflow.kernels.stages` (``max_speed``, ``bounding_box``, ``outside_box``) are
tested against NumPy expressions in their tests; :mod:`~mpsflow.kernels.probe` measures
the machine.
"""

import numpy as np

# Loop counters and positions that index arrays in the compiled kernels are made
# unsigned with ``U``: numba tests every signed index for a negative value (Python's
# wrap-around) and an unsigned one not, which saves a sparse product 17-31 %
# (docs/performance-history.md).  ``range(U(a), U(b))`` counts in uint64; add ``U(1)``, not
# ``1``, to such a counter (numba makes ``uint64 + int64`` an int64).  Only for values
# known to be >= 0.
U = np.uint64
