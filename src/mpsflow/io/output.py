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
from typing import TYPE_CHECKING, Protocol

import numpy as np

from .atomic import atomic_write_text
from .vtk import PvdSeries, write_vtu

if TYPE_CHECKING:  # pragma: no cover
    from ..params import Parameters
    from ..particles import Particles
    from ..step import State


class Run(Protocol):
    """What the writer reads from a run (a :class:`mpsflow.simulation.Simulation`)."""

    params: Parameters
    state: State
    output_count: int

    @property
    def particles(self) -> Particles: ...

    @property
    def time(self) -> float: ...

    def summary(self) -> dict: ...


def point_arrays(sim: Run) -> dict[str, np.ndarray]:
    """The point arrays of one output (names are part of the file format)."""
    p = sim.particles
    s = sim.state
    arrays = {
        "velocity": p.vel,
        "pressure": p.pressure,
        "number_density": p.number_density,
        "kind": p.kind.astype(np.int32),
        "tag": p.tag,
        "free_surface": p.free_surface.astype(np.int8),
    }
    if sim.params.turbulence == "sps":
        arrays["eddy_viscosity"] = s.eddy_viscosity
        arrays["sps_k"] = s.sps_k
    return arrays


class OutputWriter:
    def __init__(
        self, folder: Path, provenance: dict, write_vtu: bool = True, name: str = "particles"
    ):
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.provenance = provenance
        self.write_vtu = write_vtu
        self.name = name
        self.series = PvdSeries(self.folder, name)
        atomic_write_text(
            self.folder / "parameters.json", json.dumps(provenance, indent=2, sort_keys=True)
        )

    def write(self, sim: Run) -> None:
        if not self.write_vtu:
            return
        fname = f"{self.name}_{sim.output_count:06d}.vtu"
        field = {
            "time": float(sim.time),
            "step": int(sim.state.step),
            "mpsflow_version": self.provenance["mpsflow_version"],
            "case": sim.params.case,
        }
        write_vtu(self.folder / fname, sim.particles.pos, point_arrays(sim), field)
        self.series.add(float(sim.time), fname)

    def finish(self, sim: Run) -> None:
        atomic_write_text(
            self.folder / "summary.json", json.dumps(sim.summary(), indent=2, sort_keys=True)
        )
