"""Plane free jet into a closed tank (Gotoh, Sakai & Shibahara, section 3; MODEL.md section 4).

Coordinates: ``x`` along the jet from the nozzle exit (``x = 0``), ``y`` up from the tank
bottom.  The tank fills ``[0, tank_length] x [0, tank_height]``; the pipe (height ``2 b0``)
fills ``[-pipe_length, 0] x [y_n - b0, y_n + b0]`` and enters through the upstream tank wall
at ``y_n`` (default mid-height).  Walls are no-slip particle walls.

Driving, with ``U(t) = U0 r(t)`` and ``r`` the smooth cosine ramp over ``ramp_time``
(:func:`~mpsflow.physics.walls.smooth_ramp`):

- a piston (moving wall) closing the upstream end of the pipe moves at ``U(t)``;
- an acceleration section imposes ``u = (U(t), 0)`` and the matching displacement
  (:class:`~mpsflow.cases.jet.inflow.KinematicZone`) on the fluid in the pipe from the piston
  to ``acceleration_end`` upstream of the exit (default half a spacing: the whole pipe),
  so the jet leaves the nozzle as a top-hat at ``U(t)``.  With the velocity alone imposed
  the fluid lags the piston, which then overruns the fluid in its corners.  With a free
  stretch of no-slip pipe before the exit, the fluid there is compressed: with the mixed
  pressure source the fluid is soft (its number-density term is weak) and a 5 b0 stretch
  filled with fluid compressed by 15-25 %, which left the pipe at 0.85-0.9 U0 although the
  volume flux was U0; a 2 d0 stretch let a void and a cluster form at the lip, which blew
  the run up at t = 5.7 s;
- the far tank wall retreats at ``U(t) 2 b0 / H``, so the enclosed volume
  ``x_far H + (-x_piston) 2 b0`` stays constant.  The top and bottom tank walls extend
  behind the far wall, from the start, beyond where it ends up, so the tank stays closed.

The tank has no free surface, so gravity plays no part and is off.  The pressure equation
uses the mixed source (velocity divergence plus a weak number-density term,
``relaxation = 0.01``): with the number-density source alone velocity noise grows without
bound in a closed domain and the pressure level drifts.  Negative pressures are kept (a
closed tank has no reference level; vortex cores are low-pressure).  The tank has no free
surface, so the free-surface threshold is lowered to ``beta = 0.05``: with the usual 0.97 the
rarefied fluid of vortex cores and shear layers (``n* ~ 0.9 n0``) is taken for free surface,
gets ``p = 0`` inside the fluid and blows the run up within 0.4 s.

``tag`` is 1 for fluid that starts in the pipe, 0 for fluid that starts in the tank.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import distance_transform_cdt

from ...geometry import cells_along, support_layers
from ...particles import DUMMY, FLUID, NO_GROUP, WALL, Particles
from ...physics.walls import MovingWall, smooth_ramp
from ..base import CaseDefinition, CaseSetup, register
from .inflow import KinematicZone
from .parameters import (
    FAR_WALL_GROUP,
    MIN_ACCELERATION_CELLS,
    PIPE_TAG,
    PISTON_GROUP,
    TANK_TAG,
    JetLongParameters,
    JetParameters,
    far_wall_speed_ratio,
    nozzle_axis,
    piston_travel,
)
from .recorder import JetRecorder

# ------------------------------------------------------------------ geometry


def acceleration_end(p: JetParameters) -> float:
    """Distance (m) from the exit to the downstream end of the acceleration section."""
    a = p.jet.acceleration_end
    return 0.5 * p.particle_distance if a is None else a


def _check(p: JetParameters) -> None:
    j = p.jet
    d0 = p.particle_distance
    y_n = nozzle_axis(p)
    if y_n - j.b0 < 2 * d0 or y_n + j.b0 > j.tank_height - 2 * d0:
        raise ValueError("the pipe (jet.nozzle_y +- jet.b0) must lie inside the tank height")
    a_end = acceleration_end(p)
    if a_end >= j.pipe_length:
        raise ValueError("jet.acceleration_end must be less than jet.pipe_length")
    piston_end = -j.pipe_length + piston_travel(p.end_time, p)
    if piston_end > -a_end - MIN_ACCELERATION_CELLS * d0:
        need = piston_travel(p.end_time, p) + a_end + MIN_ACCELERATION_CELLS * d0
        raise ValueError(f"the piston would leave less than {MIN_ACCELERATION_CELLS} d0 of"
                         f" the acceleration section by end_time; jet.pipe_length must be at"
                         f" least {need:.3f} m")


def build(p: JetParameters) -> CaseSetup:
    """Fluid, walls, piston and retreating far wall on one cell-centre lattice.

    Every cell within ``support_layers`` cells (chessboard distance) of the fluid region or the
    tank's extension behind the far wall is a wall (distance <= ``wall_layers``) or a dummy.
    """
    _check(p)
    j = p.jet
    d0 = p.particle_distance
    layers = support_layers(p)
    n_t = cells_along(j.tank_length, d0, "jet.tank_length")
    n_h = cells_along(j.tank_height, d0, "jet.tank_height")
    n_p = cells_along(j.pipe_length, d0, "jet.pipe_length")
    n_b = cells_along(2 * j.b0, d0, "2 jet.b0")
    j_lo = cells_along(nozzle_axis(p) - j.b0, d0, "jet.nozzle_y - jet.b0")
    far_travel = far_wall_speed_ratio(p) * piston_travel(p.end_time, p)
    n_ext = int(np.ceil(far_travel / d0 - 1e-9)) + layers + 2

    i0, k0 = -n_p - layers, -layers  # index of the first grid cell in x and y
    nx = n_p + n_t + n_ext + 2 * layers
    ny = n_h + 2 * layers
    ix = np.arange(nx) + i0
    iy = np.arange(ny) + k0
    IX, IY = np.meshgrid(ix, iy, indexing="ij")
    tank = (IX >= 0) & (IX < n_t) & (IY >= 0) & (IY < n_h)
    pipe = (IX >= -n_p) & (IX < 0) & (IY >= j_lo) & (IY < j_lo + n_b)
    extension = (IX >= n_t) & (IX < n_t + n_ext) & (IY >= 0) & (IY < n_h)
    inside = tank | pipe | extension
    dist = distance_transform_cdt(~inside, metric="chessboard")
    solid = (dist >= 1) & (dist <= layers) & (IX < n_t + n_ext)
    far = extension & (IX < n_t + layers)
    layer = np.where(far, IX - n_t + 1, dist)
    piston = solid & (IX < -n_p) & (IY >= j_lo) & (IY < j_lo + n_b)

    def centres(mask):
        return np.stack([(IX[mask] + 0.5) * d0, (IY[mask] + 0.5) * d0], axis=1)

    parts = []
    for mask, tag in ((pipe, PIPE_TAG), (tank, TANK_TAG)):
        n = int(mask.sum())
        parts.append(Particles.create(centres(mask), np.full(n, FLUID),
                                      tag=np.full(n, tag)))
    walls = solid | far
    group = np.full(walls.shape, NO_GROUP)
    group[piston] = PISTON_GROUP
    group[far] = FAR_WALL_GROUP
    kind = np.where(layer[walls] <= p.scheme.walls.layers, WALL, DUMMY)
    parts.append(Particles.create(centres(walls), kind, group=group[walls]))
    particles = Particles.concatenate(parts)

    U0 = j.U0
    ratio = far_wall_speed_ratio(p)
    y_lo, y_hi = j_lo * d0, (j_lo + n_b) * d0

    def piston_velocity(t):
        return np.array([U0 * smooth_ramp(t, j.ramp_time), 0.0])

    def far_velocity(t):
        return np.array([ratio * U0 * smooth_ramp(t, j.ramp_time), 0.0])

    zone = KinematicZone(np.array([-j.pipe_length - d0, y_lo]),
                         np.array([-acceleration_end(p), y_hi]), piston_velocity,
                         travel=lambda t: piston_travel(t, p))
    lo = np.array([i0 * d0, k0 * d0]) - 5 * d0
    hi = np.array([(i0 + nx) * d0, (k0 + ny) * d0]) + 5 * d0
    kinds = particles.counts()
    moving = {name: int(np.count_nonzero(group[walls] == g))
              for name, g in (("piston", PISTON_GROUP), ("far_wall", FAR_WALL_GROUP))}
    notes = {
        "fluid_pipe": int(pipe.sum()),
        "fluid_tank": int(tank.sum()),
        "wall": kinds["wall"],
        "dummy": kinds["dummy"],
        "moving_wall_particles": moving,
        "total": particles.n,
        "paper_total": "11584 (1600 pipe + 6800 tank + 3184 wall)",
        "wall_rows": layers,
        "far_wall_travel_m": far_travel,
        "reynolds_number": U0 * j.b0 / p.viscosity if p.viscosity > 0 else None,
        "nozzle": {"x": 0.0, "y_low": y_lo, "y_high": y_hi},
    }
    return CaseSetup(
        particles,
        moving_walls=[MovingWall(PISTON_GROUP, piston_velocity),
                      MovingWall(FAR_WALL_GROUP, far_velocity)],
        velocity_zones=[zone],
        bounds=(lo, hi),
        notes=notes,
        recorders=[JetRecorder(p, {"y_low": y_lo, "y_high": y_hi, "axis": nozzle_axis(p),
                                   "height": j.tank_height}), zone],
    )


CASE = register(CaseDefinition(
    name="jet",
    summary="plane SPS jet (Gotoh, Sakai & Shibahara), Re = 8000, into a closed tank, 8.5 s",
    parameters=JetParameters,
    build=build,
))
CASE_LONG = register(CaseDefinition(
    name="jet-long",
    summary="the plane jet with a longer pipe and tank, averaged over 10 s (17.5 s run)",
    parameters=JetLongParameters,
    build=build,
))
