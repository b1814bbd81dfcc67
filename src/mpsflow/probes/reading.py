"""Probe files read back: ``DIR/probes/<name>.csv`` (format in :mod:`mpsflow.probes`)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass
class ProbeData:
    """A probe CSV read back: its ``#`` lines, specification and columns."""

    name: str
    header: list[str]
    spec: dict
    columns: dict[str, np.ndarray]

    @property
    def type(self) -> str:
        return str(self.spec.get("type", ""))


def read_probe(path: str | Path) -> ProbeData:
    """Read ``DIR/probes/<name>.csv`` (raises ``ValueError`` when it is not a probe file)."""
    path = Path(path)
    lines = path.read_text(encoding="utf-8").splitlines()
    n_head = next((i for i, line in enumerate(lines) if not line.startswith("#")), len(lines))
    header = [line[1:].strip() for line in lines[:n_head]]
    spec = next((json.loads(h[len("probe: "):]) for h in header if h.startswith("probe: ")),
                None)
    if spec is None or n_head == len(lines):
        raise ValueError(f"{path}: not an mpsflow probe file")
    names = lines[n_head].split(",")
    rows = [line.split(",") for line in lines[n_head + 1:] if line]
    table = np.array(rows, dtype=float).reshape(-1, len(names))
    return ProbeData(path.stem, header, spec, {n: table[:, c] for c, n in enumerate(names)})


def probe_files(folder: str | Path) -> list[Path]:
    """The probe CSVs of an output folder, sorted by name."""
    return sorted((Path(folder) / "probes").glob("*.csv"))
