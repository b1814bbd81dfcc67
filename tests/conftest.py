import numpy as np
import pytest


def lattice(dim: int, n_side: int, d0: float = 1.0) -> np.ndarray:
    """A perfect square/cubic lattice of ``n_side**dim`` points with spacing ``d0``."""
    axes = [np.arange(n_side) * d0] * dim
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, dim).astype(float)


def random_cloud(rng, n: int, dim: int, periodic: bool):
    """``(pos, box, period)``: ``n`` random points in a 6 x 5 (x 4) box, periodic in x
    with the box length when ``periodic`` (``period`` 0 elsewhere)."""
    box = np.array([6.0, 5.0, 4.0][:dim])
    pos = rng.random((n, dim)) * box
    period = np.zeros(dim)
    if periodic:
        period[0] = box[0]
    return pos, box, period


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
