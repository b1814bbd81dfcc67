"""I/O layer: atomic writes, VTU/PVD output, HDF5 checkpoints, CSV probes, reference data."""

import json
import math
from pathlib import Path
from xml.etree import ElementTree as ET

import h5py
import meshio
import numpy as np
import pytest

from mpsflow.data import list_references, load_reference
from mpsflow.io.atomic import atomic_write, atomic_write_json, atomic_write_text
from mpsflow.io.checkpoint import (
    CheckpointError,
    checkpoint_path,
    latest_checkpoint,
    load_checkpoint,
    prune_checkpoints,
    save_checkpoint,
)
from mpsflow.io.csvfile import CsvWriter
from mpsflow.io.reader import OutputFolderError, read_series, read_vtu
from mpsflow.io.vtk import PvdSeries, read_field_data, write_vtu


def hidden(folder: Path) -> list[str]:
    return [p.name for p in folder.iterdir() if p.name.startswith(".")]


# --- atomic writes ---------------------------------------------------------------------------


def test_atomic_write_leaves_only_the_target(tmp_path):
    target = tmp_path / "a.txt"
    atomic_write_text(target, "first\n")
    atomic_write_text(target, "second\n")
    assert target.read_text() == "second\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt"]


def test_atomic_write_failure_keeps_old_file_and_removes_temp(tmp_path):
    target = tmp_path / "state.bin"
    target.write_bytes(b"old complete content")
    seen = []

    def half_then_fail(tmp: Path) -> None:
        seen.append(tmp)
        with open(tmp, "wb") as f:
            f.write(b"half of the new")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError, match="disk full"):
        atomic_write(target, half_then_fail)
    assert target.read_bytes() == b"old complete content"
    assert seen[0].parent == tmp_path
    assert seen[0].name.startswith(".") and seen[0].name.endswith(".tmp")
    assert not seen[0].exists()
    assert hidden(tmp_path) == []
    # a failed first write leaves no file at all
    with pytest.raises(RuntimeError):
        atomic_write(tmp_path / "new.bin", half_then_fail)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["state.bin"]


def test_atomic_write_json_sorted_indented_numpy(tmp_path):
    path = atomic_write_json(tmp_path / "p.json", {"b": np.float64(0.1), "a": np.arange(3)})
    text = path.read_text()
    assert text == '{\n  "a": [\n    0,\n    1,\n    2\n  ],\n  "b": 0.1\n}\n'
    assert json.loads(text) == {"a": [0, 1, 2], "b": 0.1}


def test_atomic_write_json_rejects_nan_naming_the_key(tmp_path):
    with pytest.raises(ValueError, match=r"nan at \$\.run\.dt\[1\]"):
        atomic_write_json(tmp_path / "p.json", {"run": {"dt": [1.0, math.nan]}})
    with pytest.raises(ValueError, match=r"inf at \$\.x"):
        atomic_write_json(tmp_path / "p.json", {"x": np.inf})
    assert list(tmp_path.iterdir()) == []


# --- VTU -------------------------------------------------------------------------------------


def snapshot(rng, n=257, dim=2):
    positions = rng.random((n, dim))
    point_data = {
        "velocity": rng.normal(size=(n, dim)),
        "pressure": rng.normal(size=n) * 1e3,
        "kind": rng.integers(0, 3, n).astype(np.int32),
        "tag": np.arange(n, dtype=np.int64),
        "free_surface": rng.random(n) < 0.2,
    }
    return positions, point_data


def test_vtu_2d_round_trip_with_meshio(tmp_path, rng):
    positions, point_data = snapshot(rng, n=70_000)  # several 32 KiB compression blocks
    path = write_vtu(tmp_path / "p_000001.vtu", positions, point_data, {"TimeValue": 0.125})
    mesh = meshio.read(path)
    assert mesh.points.shape == (70_000, 3)
    assert np.array_equal(mesh.points[:, :2], positions)
    assert np.all(mesh.points[:, 2] == 0.0)
    assert mesh.point_data["velocity"].shape == (70_000, 3)
    assert np.array_equal(mesh.point_data["velocity"][:, :2], point_data["velocity"])
    assert np.all(mesh.point_data["velocity"][:, 2] == 0.0)
    assert np.array_equal(mesh.point_data["pressure"], point_data["pressure"])
    assert mesh.point_data["kind"].dtype == np.int32
    assert np.array_equal(mesh.point_data["kind"], point_data["kind"])
    assert mesh.point_data["tag"].dtype == np.int64
    assert mesh.point_data["free_surface"].dtype == np.uint8
    assert np.array_equal(mesh.point_data["free_surface"], point_data["free_surface"])
    assert [(c.type, len(c)) for c in mesh.cells] == [("vertex", 70_000)]
    assert np.array_equal(mesh.cells[0].data[:, 0], np.arange(70_000))
    assert mesh.field_data["TimeValue"].tolist() == [0.125]
    assert hidden(tmp_path) == []


def test_vtu_xml_names_arrays_types_and_components(tmp_path, rng):
    positions, point_data = snapshot(rng, dim=3)
    path = write_vtu(tmp_path / "p.vtu", positions, point_data, {"step": 12})
    root = ET.parse(path).getroot()
    assert root.tag == "VTKFile" and root.get("type") == "UnstructuredGrid"
    assert root.get("compressor") == "vtkZLibDataCompressor"
    assert root.get("header_type") == "UInt64"
    piece = root.find("UnstructuredGrid/Piece")
    assert piece.get("NumberOfPoints") == "257" and piece.get("NumberOfCells") == "257"
    arrays = {a.get("Name"): a for a in piece.iterfind("PointData/DataArray")}
    assert list(arrays) == ["velocity", "pressure", "kind", "tag", "free_surface"]
    types = {name: a.get("type") for name, a in arrays.items()}
    assert types == {
        "velocity": "Float64",
        "pressure": "Float64",
        "kind": "Int32",
        "tag": "Int64",
        "free_surface": "UInt8",
    }
    assert arrays["velocity"].get("NumberOfComponents") == "3"
    assert arrays["pressure"].get("NumberOfComponents") is None
    assert all(a.get("format") == "binary" for a in arrays.values())
    points = piece.find("Points/DataArray")
    assert points.get("NumberOfComponents") == "3"
    cells = [a.get("Name") for a in piece.iterfind("Cells/DataArray")]
    assert cells == ["connectivity", "offsets", "types"]
    field = root.find("UnstructuredGrid/FieldData/DataArray")
    assert (field.get("Name"), field.get("type")) == ("step", "Int64")
    mesh = meshio.read(path)
    assert np.array_equal(mesh.points, positions)
    assert np.array_equal(mesh.point_data["velocity"], point_data["velocity"])


def test_vtu_field_data_strings_round_trip(tmp_path, rng):
    positions, point_data = snapshot(rng)
    fields = {
        "TimeValue": 0.1 + 0.2,
        "step": 40,
        "provenance": 'mpsflow 0.1 run dam_break --set "a=1" ---> <ok> & \u00e9',
    }
    path = write_vtu(tmp_path / "p.vtu", positions, point_data, fields)
    assert read_field_data(path) == fields
    points, data, field_data = read_vtu(path)
    assert field_data == fields
    assert isinstance(field_data["step"], int)
    assert np.array_equal(points[:, :2], positions)
    assert np.array_equal(data["pressure"], point_data["pressure"])
    # the file is still well-formed XML (no "--" inside the comment)
    ET.parse(path)


def test_vtu_empty_and_bad_shapes(tmp_path):
    empty = {"p": np.zeros(0), "v": np.zeros((0, 2)), "kind": np.zeros(0, np.int8)}
    path = write_vtu(tmp_path / "e.vtu", np.zeros((0, 2)), empty, {"TimeValue": 1.0})
    points, data, fields = read_vtu(path)
    assert data["v"].shape == (0, 3) and data["kind"].dtype == np.int8
    assert points.shape == (0, 3) and data["p"].shape == (0,) and fields == {"TimeValue": 1.0}
    assert data["p"].dtype == np.float64
    with pytest.raises(ValueError, match="positions"):
        write_vtu(tmp_path / "x.vtu", np.zeros((4, 4)), {})
    with pytest.raises(ValueError, match="pressure"):
        write_vtu(tmp_path / "x.vtu", np.zeros((4, 2)), {"pressure": np.zeros(5)})
    with pytest.raises(TypeError, match="field_data"):
        write_vtu(tmp_path / "x.vtu", np.zeros((4, 2)), {}, {"bad": [1, 2]})
    assert not (tmp_path / "x.vtu").exists()


def test_vtu_read_by_vtk_itself(tmp_path, rng):
    vtk = pytest.importorskip("vtk")  # the reader ParaView uses; optional
    from vtk.util.numpy_support import vtk_to_numpy

    positions, point_data = snapshot(rng, n=50_000)
    path = write_vtu(tmp_path / "p.vtu", positions, point_data, {"TimeValue": 2.5})
    reader = vtk.vtkXMLUnstructuredGridReader()
    reader.SetFileName(str(path))
    reader.Update()
    grid = reader.GetOutput()
    assert grid.GetNumberOfPoints() == 50_000 and grid.GetNumberOfCells() == 50_000
    assert grid.GetCellType(0) == vtk.VTK_VERTEX
    assert np.array_equal(vtk_to_numpy(grid.GetPoints().GetData())[:, :2], positions)
    kind = vtk_to_numpy(grid.GetPointData().GetArray("kind"))
    assert np.array_equal(kind, point_data["kind"])
    assert grid.GetFieldData().GetArray("TimeValue").GetTuple1(0) == 2.5


# --- PVD -------------------------------------------------------------------------------------


def write_series(folder: Path, times) -> PvdSeries:
    series = PvdSeries(folder)
    for i, t in enumerate(times):
        path = write_vtu(folder / f"particles_{i:06d}.vtu", np.zeros((3, 2)), {})
        series.add(t, path.name if i % 2 else path)  # names and full paths both accepted
    return series


def test_pvd_times_and_files_by_xml(tmp_path):
    series = write_series(tmp_path, [0.0, 0.1, 0.30000000000000004])
    root = ET.parse(tmp_path / "particles.pvd").getroot()
    assert root.get("type") == "Collection"
    datasets = root.findall("Collection/DataSet")
    assert [float(d.get("timestep")) for d in datasets] == [0.0, 0.1, 0.30000000000000004]
    assert [d.get("file") for d in datasets] == [f"particles_{i:06d}.vtu" for i in range(3)]
    assert series.entries == PvdSeries.load(tmp_path).entries
    assert [(t, p.name) for t, p in read_series(tmp_path)] == [
        (0.0, "particles_000000.vtu"),
        (0.1, "particles_000001.vtu"),
        (0.30000000000000004, "particles_000002.vtu"),
    ]
    assert hidden(tmp_path) == []


def test_pvd_truncate_and_resume(tmp_path):
    write_series(tmp_path, [0.0, 0.5, 1.0, 1.5])
    series = PvdSeries.load(tmp_path)
    assert series.truncate_after(0.5) == ["particles_000002.vtu", "particles_000003.vtu"]
    assert [t for t, _ in PvdSeries.load(tmp_path).entries] == [0.0, 0.5]
    with pytest.raises(ValueError, match="truncate_after"):
        series.add(0.5, "particles_000002.vtu")
    series.add(0.75, "particles_000002.vtu")
    assert [t for t, _ in read_series(tmp_path)] == [0.0, 0.5, 0.75]


def test_pvd_refuses_missing_file_and_outside_file(tmp_path):
    series = PvdSeries(tmp_path / "run")
    (tmp_path / "run").mkdir()
    with pytest.raises(FileNotFoundError, match="nope.vtu"):
        series.add(0.0, "nope.vtu")
    outside = write_vtu(tmp_path / "outside.vtu", np.zeros((1, 2)), {})
    with pytest.raises(ValueError, match="not inside"):
        series.add(0.0, outside)
    assert series.entries == [] and not series.path.exists()
    assert PvdSeries.load(tmp_path / "run", missing_ok=True).entries == []
    with pytest.raises(FileNotFoundError):
        PvdSeries.load(tmp_path / "run")


# --- reader errors ---------------------------------------------------------------------------


def test_reader_errors_name_the_problem(tmp_path):
    with pytest.raises(OutputFolderError, match="no such output folder"):
        read_series(tmp_path / "missing")
    with pytest.raises(OutputFolderError, match="no .pvd file"):
        read_series(tmp_path)
    (tmp_path / "particles.pvd").write_text("<VTKFile type='Collection'><Collection>")
    with pytest.raises(OutputFolderError, match="not a valid PVD"):
        read_series(tmp_path)
    write_series(tmp_path, [0.0, 1.0])
    (tmp_path / "particles_000001.vtu").unlink()
    with pytest.raises(OutputFolderError, match="particles_000001.vtu, which does not exist"):
        read_series(tmp_path)
    garbage = tmp_path / "garbage.vtu"
    garbage.write_bytes(np.random.default_rng(0).bytes(4000))
    with pytest.raises(OutputFolderError, match="garbage.vtu: not a readable VTU file"):
        read_vtu(garbage)
    with pytest.raises(OutputFolderError, match="no such VTU file"):
        read_vtu(tmp_path / "none.vtu")


# --- checkpoints -----------------------------------------------------------------------------


def state(rng, n=1000):
    special = np.array([np.nan, np.inf, -np.inf, -0.0, 5e-324, np.finfo(float).max])
    position = rng.normal(size=(n, 3)) * 1e-3
    position[: len(special), 0] = special
    arrays = {
        "position": position,
        "velocity": rng.normal(size=(n, 3)),
        "pressure": rng.normal(size=n) * 1e4,
        "kind": rng.integers(0, 4, n).astype(np.int8),
        "tag": np.arange(n, dtype=np.int64),
        "free_surface": rng.random(n) < 0.5,
        "empty": np.zeros((0, 3)),
        "n0": np.float64(6.538),
    }
    scalars = {"time": 0.1 + 0.2, "step": 123, "case": "dam_break", "converged": True}
    parameters = {"case": "dam_break", "dt": 1e-4, "sps": {"cs": 0.15}, "dims": [2, 3]}
    parameters["n_fluid"] = np.int64(n)  # NumPy numbers are accepted and come back plain
    return arrays, scalars, parameters


def test_checkpoint_bit_exact_round_trip(tmp_path, rng):
    arrays, scalars, parameters = state(rng)
    path = save_checkpoint(checkpoint_path(tmp_path, 123), arrays, scalars, parameters, "0.1.0")
    assert path.name == "checkpoint_000123.h5"
    assert hidden(tmp_path) == []
    ck = load_checkpoint(path, required=["position", "velocity"])
    assert list(ck.arrays) == sorted(arrays)
    for name, values in arrays.items():
        assert ck.arrays[name].dtype == values.dtype, name
        assert ck.arrays[name].shape == np.shape(values), name
        assert ck.arrays[name].tobytes() == np.asarray(values).tobytes(), name
    assert ck.scalars == scalars
    assert [type(ck.scalars[k]) for k in scalars] == [float, int, str, bool]
    assert ck.parameters == parameters and type(ck.parameters["n_fluid"]) is int
    assert ck.version == "0.1.0" and ck.format_version == 1
    with h5py.File(path) as f:
        assert f.attrs["format"] == "mpsflow-checkpoint" and f.attrs["format_version"] == 1
        assert f["arrays/position"].compression == "gzip" and f["arrays/position"].shuffle


def test_checkpoint_errors(tmp_path, rng):
    arrays, scalars, parameters = state(rng, n=20_000)
    good = save_checkpoint(tmp_path / "checkpoint_000001.h5", arrays, scalars, parameters, "0.1")
    with pytest.raises(CheckpointError, match="missing arrays density, mass$"):
        load_checkpoint(good, required=["position", "density", "mass"])

    truncated = tmp_path / "truncated.h5"
    truncated.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    with pytest.raises(CheckpointError, match=r"truncated\.h5: not a readable HDF5 file") as e:
        load_checkpoint(truncated)
    assert "\n" not in str(e.value)

    noise = tmp_path / "noise.h5"
    noise.write_bytes(rng.bytes(5000))
    with pytest.raises(CheckpointError, match=r"noise\.h5: not a readable HDF5 file"):
        load_checkpoint(noise)

    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f["x"] = np.arange(3)
    with pytest.raises(CheckpointError, match=r"other\.h5: an HDF5 file but not an mpsflow"):
        load_checkpoint(other)

    flipped = tmp_path / "flipped.h5"
    with h5py.File(good) as f:
        offset = f["arrays/velocity"].id.get_chunk_info(0).byte_offset + 100
    data = bytearray(good.read_bytes())
    data[offset] ^= 0xFF
    flipped.write_bytes(bytes(data))
    with pytest.raises(CheckpointError, match=r"flipped\.h5: corrupt content"):
        load_checkpoint(flipped)

    no_arrays = tmp_path / "no_arrays.h5"
    with h5py.File(no_arrays, "w") as f:
        f.attrs["format"] = "mpsflow-checkpoint"
    with pytest.raises(CheckpointError, match=r"no_arrays\.h5: no '/arrays' in the file"):
        load_checkpoint(no_arrays)

    with pytest.raises(CheckpointError, match=r"absent\.h5: no such file"):
        load_checkpoint(tmp_path / "absent.h5")

    with pytest.raises(ValueError):
        save_checkpoint(tmp_path / "nan.h5", arrays, scalars, {"dt": math.nan}, "0.1")
    assert not (tmp_path / "nan.h5").exists()


def test_latest_and_prune_checkpoints(tmp_path, rng):
    arrays, scalars, parameters = state(rng, n=10)
    assert latest_checkpoint(tmp_path) is None
    assert latest_checkpoint(tmp_path / "missing") is None
    for step in (5, 40, 1200, 300):
        save_checkpoint(checkpoint_path(tmp_path, step), arrays, scalars, parameters, "0.1")
    (tmp_path / ".checkpoint_009999.h5.abcd.tmp").write_bytes(b"partial")
    (tmp_path / "checkpoint_000400.h5.bak").write_bytes(b"other")
    assert latest_checkpoint(tmp_path).name == "checkpoint_001200.h5"

    (tmp_path / "checkpoint_002000.h5").write_bytes(b"damaged")
    with pytest.warns(RuntimeWarning, match="checkpoint_002000.h5"):
        assert latest_checkpoint(tmp_path).name == "checkpoint_001200.h5"
    (tmp_path / "checkpoint_002000.h5").unlink()

    removed = prune_checkpoints(tmp_path, keep=2)
    assert [p.name for p in removed] == ["checkpoint_000005.h5", "checkpoint_000040.h5"]
    left = sorted(p.name for p in tmp_path.glob("checkpoint_*.h5"))
    assert left == ["checkpoint_000300.h5", "checkpoint_001200.h5"]
    with pytest.raises(ValueError):
        prune_checkpoints(tmp_path, keep=0)


# --- CSV -------------------------------------------------------------------------------------


def test_csv_rows_header_and_resume(tmp_path):
    path = tmp_path / "probes.csv"
    with CsvWriter(path, ["t", "p1", "n"], ["mpsflow 0.1", "case dam_break"]) as csv:
        for i in range(5):
            csv.write_row([0.1 * i, np.float64(1 / 3) * i, i])
        # flushed while open
        assert path.read_text().count("\n") == 3 + 5
    lines = path.read_text().splitlines()
    assert lines[:3] == ["# mpsflow 0.1", "# case dam_break", "t,p1,n"]
    assert lines[4] == "0.1,0.3333333333333333,1"
    data = np.loadtxt(path, delimiter=",", skiprows=3)
    assert np.array_equal(data[:, 1], np.arange(5) * (1 / 3))

    with CsvWriter(path, ["t", "p1", "n"], ["ignored"], resume_at=0.2) as csv:
        csv.write_row([0.25, 9.0, 7])
    lines = path.read_text().splitlines()
    assert lines[:3] == ["# mpsflow 0.1", "# case dam_break", "t,p1,n"]
    assert [line.split(",")[0] for line in lines[3:]] == ["0.0", "0.1", "0.2", "0.25"]
    assert hidden(tmp_path) == []

    with pytest.raises(ValueError, match="column row"):
        CsvWriter(path, ["t", "other"], resume_at=0.0)
    with pytest.raises(ValueError, match="2 values for 3 columns"):
        CsvWriter(tmp_path / "b.csv", ["t", "a", "b"]).write_row([1, 2])
    fresh = CsvWriter(tmp_path / "c.csv", ["t"], ["new"], resume_at=3.0)
    fresh.close()
    assert (tmp_path / "c.csv").read_text() == "# new\nt\n"


# --- reference data --------------------------------------------------------------------------


def test_reference_koshizuka_oka_mps_front():
    columns, data, header = load_reference("dam_break/koshizuka_oka_1996_mps_front.csv")
    assert columns == ["T", "Z"]
    assert data.shape == (18, 2)
    assert data[0].tolist() == [0.0, 1.002]
    assert data[1].tolist() == [0.227, 1.019]
    assert header[0].startswith("Koshizuka & Oka (1996)")
    assert header[1] == "Z = x_front/L from the back wall; T = t*sqrt(2*g/L)"


def test_reference_files_all_load():
    names = list_references()
    assert len(names) == 17
    assert "jet/ahmed_rectangular_jet_centerline.csv" in names
    expected = {
        "dam_break/koshizuka_oka_1996_experiment_front.csv": (["T", "Z"], [0.0, 1.0]),
        "dam_break/martin_moyce_1952_n2_2_front_a1.125in.csv": (["T", "Z"], [0.849, 1.245]),
        "dam_break/martin_moyce_1952_n2_2_front_a2.25in.csv": (["T", "Z"], [0.832, 1.217]),
        "dam_break/lobovsky_2014/pressure_sensor1_y3mm.csv": (
            ["t_star", "p_star"],
            [0.00028592, 0.00107856],
        ),
        "dam_break/lobovsky_2014/water_level_H1_2.csv": (["t_star", "h_star"], [0.0, 1.0]),
        "jet/ahmed_rectangular_jet_centerline.csv": (
            ["x_h", "Uc_U0", "Urms_Uc"],
            [0.2, 1.0, 0.038128763],
        ),
    }
    for name, (columns, first) in expected.items():
        got_columns, data, header = load_reference(name)
        assert (got_columns, data[0].tolist()) == (columns, first), name
        assert header, name
    for name in names:
        columns, data, _ = load_reference(name)
        assert data.shape[1] == len(columns) and np.isfinite(data).all(), name
    assert load_reference("dam_break/lobovsky_2014/pressure_sensor1_y3mm.csv")[1].shape == (
        25001,
        2,
    )


def test_reference_bad_names():
    with pytest.raises(FileNotFoundError, match="no reference data"):
        load_reference("dam_break/unknown.csv")
    with pytest.raises(ValueError):
        load_reference("../io/atomic.py")


def test_an_output_in_pieces_reads_back_as_one_data_set(tmp_path):
    """A ``.pvtu`` over per-rank ``.vtu`` pieces (as a distributed run writes them) reads
    back like the serial file: the same points and arrays, in the order of ``id``."""
    from mpsflow.io.vtk import write_pvtu

    rng = np.random.default_rng(3)
    n = 50
    pos = rng.random((n, 2))
    arrays = {"id": np.arange(n, dtype=np.int64), "velocity": rng.random((n, 2)),
              "pressure": rng.random(n), "kind": np.zeros(n, np.int32)}
    owner = rng.integers(0, 3, n)
    pieces = []
    for rank in range(3):
        mine = np.flatnonzero(owner == rank)[::-1]  # any order inside a piece
        name = f"particles_000001_{rank}.vtu"
        write_vtu(tmp_path / name, pos[mine], {k: v[mine] for k, v in arrays.items()},
                  {"time": 0.5, "step": 7})
        pieces.append(name)
    write_vtu(tmp_path / "empty.vtu", pos[:0], {k: v[:0] for k, v in arrays.items()})
    write_pvtu(tmp_path / "particles_000001.pvtu", pieces + ["empty.vtu"],
               {k: v[:0] for k, v in arrays.items()})
    points, data, fields = read_vtu(tmp_path / "particles_000001.pvtu")
    assert np.array_equal(points[:, :2], pos) and np.all(points[:, 2] == 0.0)
    assert np.array_equal(data["id"], arrays["id"])
    assert np.array_equal(data["velocity"][:, :2], arrays["velocity"])
    assert np.array_equal(data["pressure"], arrays["pressure"])
    assert fields == {"time": 0.5, "step": 7}
    text = (tmp_path / "particles_000001.pvtu").read_text()
    assert '<PDataArray type="Float64" Name="velocity" NumberOfComponents="3"/>' in text
    assert text.count("<Piece Source=") == 4
