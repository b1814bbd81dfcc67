"""Read an mpsflow output folder back: the PVD time series and the VTU snapshots.

Plotting, analysis and the Python API use these functions; they never need the solver.
"""

from __future__ import annotations

import os
from pathlib import Path
from xml.etree import ElementTree as ET

import meshio.vtu
import numpy as np

from .vtk import FieldValue, PvdSeries, pvtu_pieces, read_field_data


class OutputFolderError(Exception):
    """A folder or file is not (readable) mpsflow output."""


def read_series(
    folder: str | os.PathLike[str], name: str | None = None
) -> list[tuple[float, Path]]:
    """``(time, path)`` of every snapshot listed in the folder's ``.pvd``, in time order.

    ``name`` picks ``<name>.pvd``; without it the folder must hold exactly one ``.pvd``.
    Raises :class:`OutputFolderError` when the folder or the ``.pvd`` is missing, ambiguous
    or invalid, or when a listed file does not exist.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise OutputFolderError(f"{folder}: no such output folder")
    if name is None:
        found = sorted(folder.glob("*.pvd"))
        if len(found) != 1:
            what = "no .pvd file" if not found else f"{len(found)} .pvd files; pass name="
            raise OutputFolderError(f"{folder}: not an mpsflow output folder ({what})")
        name = found[0].stem
    try:
        series = PvdSeries.load(folder, name)
    except (FileNotFoundError, ValueError) as exc:
        raise OutputFolderError(f"{folder}: not an mpsflow output folder ({exc})") from None
    result = [(time, folder / file) for time, file in series.entries]
    for _, path in result:
        if not path.is_file():
            raise OutputFolderError(f"{series.path} lists {path.name}, which does not exist")
    return result


def read_vtu(
    path: str | os.PathLike[str],
) -> tuple[np.ndarray, dict[str, np.ndarray], dict[str, FieldValue]]:
    """``(points (N, 3), point_data, field_data)`` of one snapshot.

    A ``.pvtu`` (an output written in pieces, one per rank) comes back as one data set:
    its pieces joined and, when they carry the point array ``id`` (the particle's index),
    in the order of ``id``, as a serial run writes them.

    Vectors come back with 3 components (z = 0 in 2D runs).  ``field_data`` is exactly what
    was written (strings included) for files from :func:`~mpsflow.io.vtk.write_vtu`, and the
    one-value ``FieldData`` arrays of other VTU files.
    """
    path = Path(path)
    if not path.is_file():
        raise OutputFolderError(f"{path}: no such VTU file")
    if path.suffix == ".pvtu":
        return _read_pieces(path)
    try:
        fields = read_field_data(path)
        empty = _read_empty(path)
        if empty is not None:
            return empty[0], empty[1], fields or {}
        mesh = meshio.vtu.read(str(path))  # meshio.read() calls sys.exit on a bad file
    except Exception as exc:  # meshio raises many kinds of errors on damaged files
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise OutputFolderError(f"{path}: not a readable VTU file: {reason}") from None
    if fields is None:
        fields = {k: v.item() if np.size(v) == 1 else v for k, v in mesh.field_data.items()}
    return np.asarray(mesh.points), dict(mesh.point_data), fields


def _read_empty(path: Path) -> tuple[np.ndarray, dict[str, np.ndarray]] | None:
    """Points and point data of a VTU without points (meshio cannot read those), else None."""
    with open(path, "rb") as f:
        if b'NumberOfPoints="0"' not in f.read(65536):
            return None
    piece = ET.parse(path).getroot().find("UnstructuredGrid/Piece")
    if piece is None or piece.get("NumberOfPoints") != "0":
        return None
    point_data = {}
    for array in piece.iterfind("PointData/DataArray"):
        dtype = np.dtype(array.get("type", "Float64").lower())
        components = int(array.get("NumberOfComponents", "1"))
        shape = (0, components) if "NumberOfComponents" in array.attrib else (0,)
        point_data[array.get("Name", "")] = np.zeros(shape, dtype=dtype)
    return np.zeros((0, 3)), point_data


def _read_pieces(path: Path) -> tuple[np.ndarray, dict[str, np.ndarray], dict[str, FieldValue]]:
    try:
        pieces = pvtu_pieces(path)
    except (ET.ParseError, ValueError) as exc:
        raise OutputFolderError(f"{path}: not a readable PVTU file: {exc}") from None
    if not pieces:
        raise OutputFolderError(f"{path}: a PVTU file without pieces")
    parts = [read_vtu(piece) for piece in pieces]
    points = np.concatenate([pts for pts, _, _ in parts])
    names = parts[0][1].keys()
    data = {name: np.concatenate([arrays[name] for _, arrays, _ in parts]) for name in names}
    fields = next((f for _, _, f in parts if f), {})
    if "id" in data:
        order = np.argsort(data["id"], kind="stable")
        points = points[order]
        data = {name: values[order] for name, values in data.items()}
    return points, data, fields
