"""Probes: point, line and free-surface gauges sampled during a run, written as CSV.

Every probe of ``Parameters.probes`` becomes a recorder (see
:class:`mpsflow.simulation.Recorder`) that writes ``DIR/probes/<name>.csv``: ``#``
lines (mpsflow version, case, the probe specification as JSON, method, units), one
row of column names with their units, one row per sample.  Load one with
``pandas.read_csv(path, comment="#")`` or :func:`read_probe`.

**Point values** are Shepard averages with the MPS weight ``w(r) = re/r - 1`` over
the fluid particles closer than ``re = re_number_density * d0`` to the point,
``f(x) = sum_j w_j f_j / sum_j w_j``; no fluid particle there gives NaN.  A point
on a wall (within ``0.75 d0`` of a wall particle of the wall's surface layer, the
first layer solved for pressure) is a wall sensor, as pressure sensors are in
experiments: its pressure averages the fluid particles *and* those surface-layer
wall particles, which carry pressure in MPS and sit ``d0/2`` behind the wall as
the nearest fluid sits ``d0/2`` in front of it.  A dry wall sensor therefore reads
0 Pa (dry wall particles are free-surface particles with ``p = 0``), not NaN.

**Line probes** sample ``points`` equally spaced points from ``start`` to ``end``
the same way; their CSV is long format, one row per time and point
(``time_s, point, s_m, x_m, y_m, ...``), e.g. ``df.pivot(index="time_s",
columns="s_m", values="u_m_s")`` for a profile table.

**Gauges** give the free-surface elevation at ``x``: the top (centre + ``d0/2``) of
the highest fluid particle within ``|x_j - x| <= d0`` that has at least
:data:`SUPPORT_FRACTION` of the fluid neighbours of a lattice particle within
``2.1 d0``.  Lone splashed particles and drops of a few particles have fewer and
are skipped; a film of one particle layer is skipped too, so the resolution is
about ``d0``.  NaN when no supported particle is in the band.  The vertical is the
last coordinate; in 3D the band spans the whole tank width.

Sampling interval (``ProbeSpec.interval``): default ``min(output_interval, 1 ms)``
for points and gauges (impact pressures need about 1 ms or finer) and
``output_interval`` for lines.  A sample is taken after the first step that
reaches each multiple of the interval (counted from ``start_time``), at that
step's time; the first sample follows the first step.

The package: :mod:`~mpsflow.probes.recording` (the recorders of a run),
:mod:`~mpsflow.probes.reading` (probe files read back) and
:mod:`~mpsflow.probes.comparison` (a run's probes against the reference data its case
declares, :attr:`mpsflow.cases.CaseDefinition.comparisons`).
"""

from ..cases.base import Comparison
from .comparison import comparisons_for
from .reading import ProbeData, probe_files, read_probe
from .recording import (
    DEFAULT_INTERVAL,
    SUPPORT_FRACTION,
    WALL_SENSOR_DISTANCE,
    GaugeRecorder,
    PointRecorder,
    ProbeRecorder,
    build_probe_recorders,
    default_interval,
)

__all__ = ["DEFAULT_INTERVAL", "SUPPORT_FRACTION", "WALL_SENSOR_DISTANCE", "Comparison",
           "GaugeRecorder", "PointRecorder", "ProbeData", "ProbeRecorder",
           "build_probe_recorders", "comparisons_for", "default_interval", "probe_files",
           "read_probe"]
