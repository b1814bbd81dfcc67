"""mpsflow: Moving Particle Semi-implicit solver with a sub-particle-scale turbulence model."""

# compiled kernels cached by numba must match the sources (see mpsflow.kernel_cache)
from . import kernel_cache
from ._version import __version__

kernel_cache.check()

# the Python API (imported after __version__, which the modules below use)
from .api import OutputFolderError, RunOutput, load_case, read_output  # noqa: E402
from .params import ParameterError  # noqa: E402
from .simulation import RunInterrupted, Simulation, SimulationError, resume  # noqa: E402

__all__ = [
    "OutputFolderError",
    "ParameterError",
    "RunInterrupted",
    "RunOutput",
    "Simulation",
    "SimulationError",
    "__version__",
    "load_case",
    "read_output",
    "resume",
]
