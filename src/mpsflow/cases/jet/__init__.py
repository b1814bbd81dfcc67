"""The plane jet (Gotoh, Sakai & Shibahara): the case, what is measured during a run, the report.

- :mod:`~mpsflow.cases.jet.parameters`: the ``jet`` section and the driving ``U(t)``;
- :mod:`~mpsflow.cases.jet.case`: pipe, tank, piston and far wall; the ``jet`` and
  ``jet-long`` cases;
- :mod:`~mpsflow.cases.jet.inflow`: the kinematic acceleration section in the pipe;
- :mod:`~mpsflow.cases.jet.recorder`: Eulerian sums, on-axis probes and bookkeeping, during
  the run;
- :mod:`~mpsflow.cases.jet.statistics`: profiles, centreline and convergence from the sums,
  and their files;
- :mod:`~mpsflow.cases.jet.analysis`: centreline velocity, half-width, spreading, spectra of
  mean profiles;
- :mod:`~mpsflow.cases.jet.report` and :mod:`~mpsflow.cases.jet.plots`: ``mpsflow report``,
  figures and ``metrics.json`` from the files of a finished run.
"""

from .case import CASE, CASE_LONG, build
from .parameters import (
    FAR_WALL_GROUP,
    PIPE_TAG,
    PISTON_GROUP,
    TANK_TAG,
    JetLongParameters,
    JetParameters,
    JetSection,
    far_wall_speed_ratio,
    jet_velocity,
    nozzle_axis,
    piston_travel,
)

__all__ = ["CASE", "CASE_LONG", "FAR_WALL_GROUP", "PIPE_TAG", "PISTON_GROUP", "TANK_TAG",
           "JetLongParameters", "JetParameters", "JetSection", "build", "far_wall_speed_ratio",
           "jet_velocity", "nozzle_axis", "piston_travel"]
