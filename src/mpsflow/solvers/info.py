"""What every pressure solver reports, and how it measures its residual."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class SolveInfo:
    iterations: int
    residual: float  # final relative residual ||b - A x|| / ||b||
    converged: bool
    setup: bool = False  # whether a preconditioner was (re)built


def relative_residual(A, x, b) -> float:
    """``||b - A x|| / ||b||`` (``||b - A x||`` for ``b = 0``)."""
    nb_ = float(np.linalg.norm(b))
    r = float(np.linalg.norm(b - A @ x))
    return r / nb_ if nb_ > 0 else r
