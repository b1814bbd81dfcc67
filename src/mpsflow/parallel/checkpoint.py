"""Checkpoints of a distributed run: one file per rank and a manifest.

A checkpoint of step ``S`` written by ``N`` ranks is, in the output folder::

    checkpoint_SSSSSS_rank0.h5 ... checkpoint_SSSSSS_rank<N-1>.h5   the ranks' particles
    checkpoint_SSSSSS_ranks.h5                                      the manifest

Every file is an mpsflow checkpoint (:mod:`mpsflow.io.checkpoint`: HDF5, checksummed,
written to a hidden name and renamed).  A rank's file holds the owned particles'
arrays (``p.<name>``, the global ``id`` among them), the arrays of the whole run
(``g.<name>``, the same on every rank: the health checks' recent time steps) and the
scalars of the run (time, step, the output and checkpoint schedule).  The manifest
(no arrays; scalars ``ranks``, ``time``, ``step``, ``particles``, ``pieces``; the
resolved parameters and the mpsflow version) is written by rank 0 after every rank
has written its file, so a checkpoint counts only when its manifest is there: a run
killed while writing leaves the previous one as the latest.

Loading reads every piece, joins the particles in ``id`` order (the order of the case
as built), and the run is cut anew for the ranks that load it, however many
(:meth:`mpsflow.parallel.distributed.DistributedRun`, ``restored``).  The names match
the serial run's pattern ``checkpoint_*.h5`` (``--overwrite`` removes them) but not its
``checkpoint_<step>.h5``, so a serial resume never mistakes a piece for a checkpoint.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from .._version import __version__
from ..io.checkpoint import CheckpointError, load_checkpoint, save_checkpoint

KIND = "mpsflow-distributed-checkpoint"
_MANIFEST = re.compile(r"checkpoint_(\d+)_ranks\.h5")
_PIECE = re.compile(r"checkpoint_(\d+)_rank(\d+)\.h5")


def manifest_path(folder: Path, step: int) -> Path:
    return Path(folder) / f"checkpoint_{int(step):06d}_ranks.h5"


def piece_path(folder: Path, step: int, rank: int) -> Path:
    return Path(folder) / f"checkpoint_{int(step):06d}_rank{int(rank)}.h5"


def list_manifests(folder: Path) -> list[tuple[int, Path]]:
    """``(step, manifest)`` of the complete distributed checkpoints in ``folder``."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    found = [(int(m.group(1)), p) for p in folder.iterdir()
             if (m := _MANIFEST.fullmatch(p.name)) and p.is_file()]
    return sorted(found)


def latest_step(folder: Path) -> int | None:
    """The step of the latest complete distributed checkpoint in ``folder``, or None."""
    found = list_manifests(folder)
    return found[-1][0] if found else None


def write(comm, folder: Path, arrays: dict, scalars: dict, parameters: dict,
          keep: int) -> Path:
    """Write this rank's piece (``arrays``, ``scalars``), then, on rank 0 once every
    piece is there, the manifest; keep the ``keep`` latest checkpoints.  Collective;
    returns the manifest's path."""
    rank, size = comm.Get_rank(), comm.Get_size()
    step = int(scalars["step"])
    save_checkpoint(piece_path(folder, step, rank), arrays, scalars, parameters,
                    __version__)
    counts = comm.gather(int(np.asarray(arrays["p.id"]).size), root=0)
    path = manifest_path(folder, step)
    if rank == 0:
        pieces = ",".join(piece_path(folder, step, r).name for r in range(size))
        head = {"kind": KIND, "ranks": size, "time": float(scalars["time"]), "step": step,
                "particles": int(sum(counts)), "pieces": pieces,
                "case": str(scalars["case"])}
        save_checkpoint(path, {}, head, parameters, __version__)
        prune(folder, keep)
    comm.Barrier()  # the checkpoint is complete on every rank's return
    return path


def prune(folder: Path, keep: int) -> None:
    """Delete all but the ``keep`` latest complete checkpoints (manifest first), and
    the pieces of incomplete ones older than the oldest kept."""
    found = list_manifests(folder)
    kept = {step for step, _ in found[-keep:]}
    for _, manifest in found[:-keep]:
        manifest.unlink(missing_ok=True)
    oldest = min(kept, default=-1)
    for p in Path(folder).iterdir():
        m = _PIECE.fullmatch(p.name)
        if m and int(m.group(1)) < oldest:
            p.unlink(missing_ok=True)


def load(folder: Path, step: int | None = None):
    """``(parameters, version, arrays, scalars, ranks)`` of the latest (or ``step``'s)
    complete checkpoint in ``folder``: the particles of every piece in ``id`` order,
    the run's arrays and scalars of piece 0, the rank count that wrote it.  A
    :class:`CheckpointError` (one line) when there is none or a piece is unreadable."""
    folder = Path(folder)
    if step is None:
        step = latest_step(folder)
        if step is None:
            raise CheckpointError(f"no distributed checkpoint in '{folder}'")
    head = load_checkpoint(manifest_path(folder, step))
    if head.scalars.get("kind") != KIND:
        raise CheckpointError(f"checkpoint {head.path}: not the manifest of a distributed "
                              "checkpoint")
    names = str(head.scalars["pieces"]).split(",")
    pieces = [load_checkpoint(folder / name, required=("p.id",)) for name in names]
    ids = np.concatenate([p.arrays["p.id"] for p in pieces])
    if ids.size != int(head.scalars["particles"]):
        raise CheckpointError(f"checkpoint {head.path}: the pieces hold {ids.size} particles,"
                              f" the manifest says {head.scalars['particles']}")
    order = np.argsort(ids, kind="stable")
    arrays = {k[2:]: np.concatenate([p.arrays[k] for p in pieces])[order]
              for k in pieces[0].arrays if k.startswith("p.")}
    arrays.update({k: v for k, v in pieces[0].arrays.items() if k.startswith("g.")})
    if not np.array_equal(arrays["id"], np.arange(ids.size)):
        raise CheckpointError(f"checkpoint {head.path}: the pieces' particle ids are not "
                              f"0..{ids.size - 1}, each once")
    return head.parameters, head.version, arrays, dict(pieces[0].scalars), len(names)
