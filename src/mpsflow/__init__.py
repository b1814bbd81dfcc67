"""mpsflow: Moving Particle Semi-implicit solver with a sub-particle-scale turbulence model."""

from ._version import __version__
from .api import OutputFolderError, RunOutput, load_case, read_output
from .params import ParameterError
from .simulation import RunInterrupted, Simulation, SimulationError, resume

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
