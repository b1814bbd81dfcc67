"""ParaView-ready particle output: one ``.vtu`` point cloud per output time, a ``.pvd`` index.

The ``.vtu`` files are VTK XML UnstructuredGrid, inline base64 binary, zlib-compressed in
32 KiB blocks with 64-bit block headers (the layout VTK itself writes), one vertex cell per
particle so ParaView renders the points without a glyph filter.

The file is written here rather than with ``meshio.write``: meshio 5.3 silently drops
``field_data`` from VTU files, and its VTU reader rejects VTK ``String`` arrays.  Field data
is therefore stored twice: numbers as one-tuple ``FieldData`` arrays (shown by ParaView; a
float named ``TimeValue`` is taken by ParaView as the time of a lone file) and every entry,
strings included, as JSON in an XML comment at the top of the file, which
:func:`read_field_data` reads back exactly.  meshio still reads these files.
"""

from __future__ import annotations

import base64
import json
import os
import zlib
from collections.abc import Mapping
from pathlib import Path
from typing import BinaryIO
from xml.etree import ElementTree as ET
from xml.sax.saxutils import quoteattr

import numpy as np

from .atomic import atomic_write, atomic_write_text

BLOCK_SIZE = 32768
ZLIB_LEVEL = 1  # level 6 is several times slower for ~1 % smaller files of float data
VTK_VERTEX = 1
FIELD_DATA_TAG = "mpsflow-field-data"
_DASH_DASH = "-\\u002d"

_VTK_TYPES = {
    np.dtype(np.float32): "Float32",
    np.dtype(np.float64): "Float64",
    np.dtype(np.int8): "Int8",
    np.dtype(np.int16): "Int16",
    np.dtype(np.int32): "Int32",
    np.dtype(np.int64): "Int64",
    np.dtype(np.uint8): "UInt8",
    np.dtype(np.uint16): "UInt16",
    np.dtype(np.uint32): "UInt32",
    np.dtype(np.uint64): "UInt64",
}

FieldValue = str | float | int


def _vtk_array(values: np.ndarray) -> np.ndarray:
    """Little-endian copy in a VTK-supported dtype (bool -> uint8, float16 -> float32)."""
    values = np.asarray(values)
    if values.dtype == np.bool_:
        values = values.astype(np.uint8)
    elif values.dtype == np.float16:
        values = values.astype(np.float32)
    if values.dtype.newbyteorder("=") not in _VTK_TYPES:
        raise TypeError(f"cannot write arrays of dtype {values.dtype} to VTU")
    return np.ascontiguousarray(values, dtype=values.dtype.newbyteorder("<"))


def _encode(values: np.ndarray, compress: bool) -> bytes:
    """base64 payload of one binary DataArray: UInt64 header, then the (compressed) bytes."""
    raw = values.tobytes()
    if not compress:
        return base64.b64encode(np.uint64(len(raw)).tobytes() + raw)
    blocks = [
        zlib.compress(raw[i : i + BLOCK_SIZE], ZLIB_LEVEL) for i in range(0, len(raw), BLOCK_SIZE)
    ]
    last = len(raw) - (len(blocks) - 1) * BLOCK_SIZE
    header = np.array([len(blocks), BLOCK_SIZE, last, *map(len, blocks)], dtype="<u8")
    return base64.b64encode(header.tobytes()) + base64.b64encode(b"".join(blocks))


def _data_array(out: BinaryIO, name: str, values: np.ndarray, compress: bool, **attrs: str) -> None:
    values = _vtk_array(values)
    extra = "".join(f" {k}={quoteattr(v)}" for k, v in attrs.items())
    if values.ndim == 2:
        extra += f' NumberOfComponents="{values.shape[1]}"'
    vtk_type = _VTK_TYPES[values.dtype.newbyteorder("=")]
    head = f'<DataArray type="{vtk_type}" Name={quoteattr(name)}{extra} format="binary">\n'
    out.write(head.encode())
    out.write(_encode(values, compress))
    out.write(b"\n</DataArray>\n")


def _field_data_comment(field_data: Mapping[str, FieldValue]) -> str:
    text = json.dumps(dict(field_data), sort_keys=True, ensure_ascii=True)
    # "--" may not appear in an XML comment; it can only occur inside JSON strings, where
    # "-\u002d" spells the same characters.
    return f"<!-- {FIELD_DATA_TAG} {text.replace('--', _DASH_DASH)} -->\n"


def _as_3d(values: np.ndarray, n: int, what: str) -> np.ndarray:
    values = np.asarray(values)
    if values.ndim not in (1, 2) or values.shape[0] != n:
        raise ValueError(f"{what} has shape {values.shape}; expected ({n},) or ({n}, k)")
    if values.ndim == 2 and values.shape[1] == 2:
        values = np.column_stack([values, np.zeros(n, dtype=values.dtype)])
    return values


def write_vtu(
    path: str | os.PathLike[str],
    positions: np.ndarray,
    point_data: Mapping[str, np.ndarray],
    field_data: Mapping[str, FieldValue] | None = None,
) -> Path:
    """Write one particle snapshot as a binary, zlib-compressed ``.vtu`` file, atomically.

    ``positions`` is (N, 2) or (N, 3); 2D points get z = 0.  Each ``point_data`` array is
    (N,) (scalar), (N, 2) (a 2D vector, padded with a zero z component) or (N, k); integer
    dtypes stay integer, bool becomes UInt8.  ``field_data`` holds per-file values such as the
    time, the step or a provenance string (see the module docstring for how it is stored).
    """
    positions = np.asarray(positions, dtype=np.float64)
    if positions.ndim != 2 or positions.shape[1] not in (2, 3):
        raise ValueError(f"positions have shape {positions.shape}; expected (N, 2) or (N, 3)")
    n = positions.shape[0]
    points = _as_3d(positions, n, "positions")
    arrays = {
        name: _as_3d(values, n, f"point_data[{name!r}]") for name, values in point_data.items()
    }
    fields = {
        k: v.item() if isinstance(v, np.generic) else v for k, v in (field_data or {}).items()
    }
    for key, value in fields.items():
        if not isinstance(value, str | int | float):
            raise TypeError(
                f"field_data[{key!r}] is {type(value).__name__}; expected str, int or float"
            )
    compress = n > 0  # a compressed array of zero blocks trips some readers

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as out:
            compressor = ' compressor="vtkZLibDataCompressor"' if compress else ""
            out.write(
                b'<?xml version="1.0"?>\n<VTKFile type="UnstructuredGrid" version="1.0" '
                b'byte_order="LittleEndian" header_type="UInt64"' + compressor.encode() + b">\n"
            )
            out.write(_field_data_comment(fields).encode())
            out.write(b"<UnstructuredGrid>\n")
            numbers = {k: v for k, v in fields.items() if not isinstance(v, str)}
            if numbers:
                out.write(b"<FieldData>\n")
                for key, value in numbers.items():
                    dtype = np.float64 if isinstance(value, float) else np.int64
                    _data_array(out, key, np.array([value], dtype), compress, NumberOfTuples="1")
                out.write(b"</FieldData>\n")
            out.write(f'<Piece NumberOfPoints="{n}" NumberOfCells="{n}">\n'.encode())
            if arrays:
                out.write(b"<PointData>\n")
                for name, values in arrays.items():
                    _data_array(out, name, values, compress)
                out.write(b"</PointData>\n")
            out.write(b"<Points>\n")
            _data_array(out, "Points", points, compress)
            out.write(b"</Points>\n<Cells>\n")
            _data_array(out, "connectivity", np.arange(n, dtype=np.int64), compress)
            _data_array(out, "offsets", np.arange(1, n + 1, dtype=np.int64), compress)
            _data_array(out, "types", np.full(n, VTK_VERTEX, dtype=np.uint8), compress)
            out.write(b"</Cells>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>\n")

    return atomic_write(path, write)


def write_pvtu(
    path: str | os.PathLike[str],
    pieces: list[str],
    point_data: Mapping[str, np.ndarray],
) -> Path:
    """Write the ``.pvtu`` index of an output written in pieces (one ``.vtu`` per rank,
    named relative to ``path``'s folder), atomically; ParaView opens it as one data set.

    ``point_data`` is any one piece's arrays (it may hold no points): their names, types
    and component counts, as :func:`write_vtu` writes them, describe every piece.
    """
    rows = []
    for name, values in point_data.items():
        values = _vtk_array(_as_3d(values, np.asarray(values).shape[0], name))
        comps = f' NumberOfComponents="{values.shape[1]}"' if values.ndim == 2 else ""
        vtk_type = _VTK_TYPES[values.dtype.newbyteorder("=")]
        rows.append(f'<PDataArray type="{vtk_type}" Name={quoteattr(name)}{comps}/>')
    text = "\n".join([
        '<?xml version="1.0"?>',
        '<VTKFile type="PUnstructuredGrid" version="1.0" byte_order="LittleEndian" '
        'header_type="UInt64">',
        '<PUnstructuredGrid GhostLevel="0">',
        "<PPointData>", *rows, "</PPointData>",
        '<PPoints><PDataArray type="Float64" NumberOfComponents="3"/></PPoints>',
        *(f"<Piece Source={quoteattr(piece)}/>" for piece in pieces),
        "</PUnstructuredGrid>", "</VTKFile>", ""])
    atomic_write_text(path, text)
    return Path(path)


def pvtu_pieces(path: str | os.PathLike[str]) -> list[Path]:
    """The piece files a ``.pvtu`` lists, as paths next to it."""
    path = Path(path)
    root = ET.parse(path).getroot()
    grid = root.find("PUnstructuredGrid")
    if root.get("type") != "PUnstructuredGrid" or grid is None:
        raise ValueError(f"{path}: not a PUnstructuredGrid file")
    return [path.parent / piece.get("Source", "") for piece in grid.iterfind("Piece")]


def read_field_data(path: str | os.PathLike[str]) -> dict[str, FieldValue] | None:
    """The field data written by :func:`write_vtu` into ``path``, or None if it has none.

    Only the head of the file is read: the comment comes before the grid.
    """
    start = f"<!-- {FIELD_DATA_TAG} ".encode()
    head = b""
    with open(path, "rb") as f:
        while chunk := f.read(65536):
            head += chunk
            i = head.find(start)
            if i >= 0 and head.find(b" -->", i) >= 0:
                text = head[i + len(start) : head.find(b" -->", i)]
                return json.loads(text.decode("ascii"))
            if b"<UnstructuredGrid" in head:
                return None
    return None


class PvdSeries:
    """The ``<name>.pvd`` collection that lists the ``.vtu`` files of a run with their times.

    ``entries`` is a list of ``(time, file)``, times strictly increasing, files relative to
    ``folder``.  Every :meth:`add` and :meth:`truncate_after` rewrites the whole file
    atomically, so the ``.pvd`` on disk is always valid XML listing only written files.
    """

    def __init__(self, folder: str | os.PathLike[str], name: str = "particles") -> None:
        self.folder = Path(folder)
        self.name = name
        self.entries: list[tuple[float, str]] = []

    @property
    def path(self) -> Path:
        """The ``.pvd`` file."""
        return self.folder / f"{self.name}.pvd"

    def __len__(self) -> int:
        return len(self.entries)

    def _relative(self, filename: str | os.PathLike[str]) -> str:
        file = Path(filename)
        if not file.is_absolute() and (self.folder / file).is_file():
            return file.as_posix()
        if file.is_file():
            try:
                return file.resolve().relative_to(self.folder.resolve()).as_posix()
            except ValueError:
                raise ValueError(f"{file} is not inside {self.folder}") from None
        raise FileNotFoundError(f"cannot list {file} in {self.path}: no such file in {self.folder}")

    def add(self, time: float, filename: str | os.PathLike[str]) -> None:
        """Append ``(time, filename)`` and rewrite the ``.pvd``; the file must already exist.

        ``filename`` is relative to the folder, or a path to a file inside it.
        """
        time = float(time)
        if self.entries and time <= self.entries[-1][0]:
            raise ValueError(
                f"time {time!r} is not after the last entry {self.entries[-1][0]!r} of "
                f"{self.path}; call truncate_after() first when resuming"
            )
        self.entries.append((time, self._relative(filename)))
        self.write()

    def truncate_after(self, time: float) -> list[str]:
        """Drop the entries later than ``time``, rewrite the ``.pvd`` and return the dropped
        file names (the files themselves are left for the caller to delete or overwrite)."""
        dropped = [f for t, f in self.entries if t > time]
        self.entries = [(t, f) for t, f in self.entries if t <= time]
        self.write()
        return dropped

    def write(self) -> Path:
        """Rewrite the ``.pvd`` from :attr:`entries`, atomically."""
        lines = [
            '<?xml version="1.0"?>',
            '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
            "  <Collection>",
            *(
                f'    <DataSet timestep="{t!r}" group="" part="0" file={quoteattr(f)}/>'
                for t, f in self.entries
            ),
            "  </Collection>",
            "</VTKFile>",
            "",
        ]
        return atomic_write_text(self.path, "\n".join(lines))

    @classmethod
    def load(
        cls, folder: str | os.PathLike[str], name: str = "particles", missing_ok: bool = False
    ) -> PvdSeries:
        """Read ``<folder>/<name>.pvd`` back (to resume a run).

        A missing file raises :class:`FileNotFoundError`, or gives an empty series when
        ``missing_ok``; a file that is not a VTK collection raises :class:`ValueError`.
        """
        series = cls(folder, name)
        if not series.path.is_file():
            if missing_ok:
                return series
            raise FileNotFoundError(f"no PVD collection {series.path}")
        try:
            root = ET.parse(series.path).getroot()
            if root.tag != "VTKFile" or root.get("type") != "Collection":
                raise ValueError('root element is not <VTKFile type="Collection">')
            series.entries = [
                (float(ds.attrib["timestep"]), ds.attrib["file"])
                for ds in root.iterfind("Collection/DataSet")
            ]
        except (ET.ParseError, KeyError, ValueError) as exc:
            raise ValueError(f"{series.path} is not a valid PVD collection: {exc}") from None
        return series
