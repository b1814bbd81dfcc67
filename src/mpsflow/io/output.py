"""The output folder of a run: VTU series + PVD index, parameters and summary.

Layout::

    DIR/parameters.json      resolved parameters and mpsflow version (at the start)
    DIR/particles.pvd        ParaView index, ``timestep`` = physical time
    DIR/particles_000042.vtu one file per output time
    DIR/summary.json         run statistics (at the end)

Every file is written atomically (temporary name, then rename).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .atomic import atomic_write_text
from .vtk import PvdSeries, write_vtu


def provenance_fields(provenance: dict) -> dict:
    """The field data every output file of a run carries, from its provenance
    (``{"mpsflow_version": ..., "parameters": {...}}``): the version, the scheme's name,
    and the resolved parameters as JSON (the scheme's parts in full)."""
    parameters = provenance["parameters"]
    scheme = parameters.get("scheme", {}) if isinstance(parameters, dict) else {}
    return {"mpsflow_version": provenance["mpsflow_version"],
            "scheme": str(scheme.get("name", "")),
            "parameters": json.dumps(parameters, sort_keys=True)}


class OutputWriter:
    """Writes one run's folder.  It knows particles and named fields, not the solver:
    ``write(pos, arrays, field)`` takes the positions ``(N, dim)``, the point arrays
    (name -> ``(N,)`` or ``(N, dim)``) and the field data of one output time (``time``,
    ``step`` and whatever else describes it)."""

    def __init__(
        self, folder: Path, provenance: dict, write_vtu: bool = True, name: str = "particles"
    ):
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.provenance = provenance
        self._provenance_fields = provenance_fields(provenance)
        self.write_vtu = write_vtu
        self.name = name
        self.series = PvdSeries(self.folder, name)
        atomic_write_text(
            self.folder / "parameters.json", json.dumps(provenance, indent=2, sort_keys=True)
        )

    def _field(self, field: dict) -> dict:
        """The field data of a file: its own and the run's (:func:`provenance_fields`)."""
        return {**field, **self._provenance_fields}

    def write(self, pos: np.ndarray, arrays: dict[str, np.ndarray], field: dict,
              index: int) -> None:
        """Output number ``index`` at ``field["time"]``: a VTU and its PVD entry."""
        if not self.write_vtu:
            return
        fname = f"{self.name}_{index:06d}.vtu"
        write_vtu(self.folder / fname, pos, arrays, self._field(field))
        self.series.add(float(field["time"]), fname)

    def write_failed(self, pos: np.ndarray, arrays: dict[str, np.ndarray],
                     field: dict) -> Path:
        """The state at a health stop, ``failed_NNNNNN.vtu`` (step), outside the PVD."""
        path = self.folder / f"failed_{int(field['step']):06d}.vtu"
        write_vtu(path, pos, arrays, self._field(field))
        return path

    def finish(self, summary: dict) -> None:
        atomic_write_text(self.folder / "summary.json",
                          json.dumps(summary, indent=2, sort_keys=True))
