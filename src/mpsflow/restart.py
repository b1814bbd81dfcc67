"""What a checkpoint holds, and resuming a run from one.

A checkpoint (:mod:`mpsflow.io.checkpoint` is the file format) holds the whole state of
a :class:`~mpsflow.simulation.Simulation`: the particles, the state arrays, the time,
the output and checkpoint schedule, the run statistics, the state of the recorders and
of the health checks, and the caches that decide the bits of the next steps: the
positions the neighbour list was built from, and the pressure solver's multigrid
transfer operators with their age.  A run resumed from any checkpoint therefore takes
exactly the steps the run that wrote it takes after it (:func:`mpsflow.simulation.
resume`).  ``sim`` below is a :class:`mpsflow.simulation.Simulation`.
"""

from __future__ import annotations

import numpy as np

from .particles import Particles

# state arrays of mpsflow.state.State that a checkpoint holds
STATE_ARRAYS = ("eddy_viscosity", "sps_k")


def _split(target: tuple[dict, dict], prefix: str, values: dict) -> None:
    arrays, scalars = target
    for key, value in values.items():
        (arrays if isinstance(value, np.ndarray) else scalars)[f"{prefix}{key}"] = value


def _prefixed(arrays: dict, scalars: dict, prefix: str) -> dict:
    merged = {**scalars, **arrays}
    return {k[len(prefix):]: v for k, v in merged.items() if k.startswith(prefix)}


def checkpoint_data(sim, caches: bool = True) -> tuple[dict, dict]:
    """``(arrays, scalars)`` that restore ``sim`` exactly (with ``caches``) or up to the
    rebuild of its neighbour list and preconditioner (without).  The arrays are the
    simulation's own, not copies."""
    s = sim.state
    arrays = {f"particles.{k}": v for k, v in sim.particles.arrays().items()}
    for name in STATE_ARRAYS:
        arrays[f"state.{name}"] = getattr(s, name)
    arrays["state.lost"] = sim.lost
    scalars = {"time": s.time, "step": s.step, "output_count": sim.output_count,
               "next_output": sim.next_output,
               "next_checkpoint": -1.0 if sim.next_checkpoint is None else sim.next_checkpoint,
               "case": sim.schedule.case}
    out = (arrays, scalars)
    _split(out, "stats.", sim.stats.state_dict())
    _split(out, "health.", sim.health.state_dict())
    for i, rec in enumerate(sim.recorders):
        _split(out, f"recorder{i}.", rec.state_dict())
    if caches:
        _split(out, "cache.neighbors.", s.neighbors.state_dict())
        state_dict = getattr(s.solver, "state_dict", None)
        if state_dict is not None:
            _split(out, "cache.solver.", state_dict())
        if s.matrix_row_lengths is not None:
            arrays["cache.matrix_row_lengths"] = s.matrix_row_lengths
    return arrays, scalars


def snapshot(sim) -> tuple[dict, dict]:
    """:func:`checkpoint_data` with copies of every array that changes in place (the
    solver's transfer operators are replaced, never changed, and are shared)."""
    arrays, scalars = checkpoint_data(sim)
    copied = {k: (v if k.startswith("cache.solver.") else np.array(v, copy=True))
              for k, v in arrays.items()}
    return copied, dict(scalars)


def schedule_scalars(scalars: dict) -> tuple[float, int, int, float, float | None]:
    """``(time, step, output_count, next_output, next_checkpoint)`` of a checkpoint's
    scalars (``next_checkpoint`` None where none was scheduled, stored as -1)."""
    nc = float(scalars["next_checkpoint"])
    return (float(scalars["time"]), int(scalars["step"]), int(scalars["output_count"]),
            float(scalars["next_output"]), None if nc < 0 else nc)


def restore(sim, arrays: dict, scalars: dict) -> None:
    """Load a state written by :func:`checkpoint_data` into ``sim``, a simulation of the
    same case built afresh.  A checkpoint without caches gets a fresh neighbour list
    and preconditioner (the run goes on to within the solver tolerance, not bit for bit)."""
    s = sim.state
    parts = {k.split(".", 1)[1]: v for k, v in arrays.items() if k.startswith("particles.")}
    restored = Particles.from_arrays(parts)
    if restored.n != sim.particles.n or not np.array_equal(restored.kind, sim.particles.kind):
        raise ValueError("the checkpoint's particles do not match the case's geometry")
    for name, value in restored.arrays().items():
        getattr(sim.particles, name)[...] = value
    for name in STATE_ARRAYS:
        getattr(s, name)[...] = arrays[f"state.{name}"]
    if "state.lost" in arrays:
        sim.lost[...] = arrays["state.lost"]
        s.fluid &= ~sim.lost
    (s.time, s.step, sim.output_count, sim.next_output,
     sim.next_checkpoint) = schedule_scalars(scalars)
    sim.stats.load_state_dict(_prefixed(arrays, scalars, "stats."))
    sim.health.load_state_dict(_prefixed(arrays, scalars, "health."))
    sim._recorder_states = [_prefixed(arrays, scalars, f"recorder{i}.")
                            for i in range(len(sim.recorders))]
    sim.reset_caches()
    s.neighbors.load_state_dict(_prefixed(arrays, scalars, "cache.neighbors."))
    load = getattr(s.solver, "load_state_dict", None)
    if load is not None:
        load(_prefixed(arrays, scalars, "cache.solver."))
    if "cache.matrix_row_lengths" in arrays:
        s.matrix_row_lengths = np.array(arrays["cache.matrix_row_lengths"])
