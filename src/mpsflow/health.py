"""Numerical health checks of a run, and the warnings a run prints.

After every step :class:`HealthMonitor` looks at the particles and the step's
statistics (see :class:`mpsflow.params.HealthParameters`): non-finite values, fluid
that left the domain box, a fixed step above the Courant limit, a pressure solve that
did not converge, and a runaway (fluid much faster than the case can make it, or an
adaptive step collapsed far below its recent median).  Each finding is ``stop`` (the
simulation raises :class:`SimulationError`) or ``warn`` (one line through
:class:`WarningLog`).  The checks only observe: the one thing they change is that a
fluid particle which left the box is frozen where it is (see :meth:`HealthMonitor.
check_bounds`).
"""

from __future__ import annotations

import math
import sys
from collections import deque
from dataclasses import dataclass
from typing import TextIO

import numpy as np

from .kernels.stages import max_speed, outside_box

PROG = "mpsflow"


class SimulationError(RuntimeError):
    """A run stopped by a health check; the message names the step, time and particle."""


class WarningLog:
    """Warnings as ``mpsflow: warning: ...`` lines on ``stream`` (default: stderr).

    Each kind of warning is shown at most once per output interval
    (:meth:`new_interval`); the repeats are counted and the count is given with the
    next line of that kind, or by :meth:`flush` at the end of the run.  Lines go
    through ``tqdm.write`` so that they do not break a progress bar.
    """

    def __init__(self, stream: TextIO | None = None):
        self.stream = stream
        self.count = 0  # every warning, shown or not
        self.lines: list[str] = []  # the lines shown, in order
        self._shown: set[str] = set()
        self._held: dict[str, tuple[int, float]] = {}  # kind -> (repeats, first time)

    def warn(self, kind: str, text: str, time: float) -> None:
        self.count += 1
        if kind in self._shown:
            held, first = self._held.get(kind, (0, time))
            self._held[kind] = (held + 1, first)
            return
        self._shown.add(kind)
        held = self._held.pop(kind, None)
        more = f" ({held[0]} more since t = {held[1]:.6g} s)" if held else ""
        self._emit(f"{PROG}: warning: {text}{more}")

    def new_interval(self) -> None:
        """An output was written: each kind may be shown once more."""
        self._shown.clear()

    def flush(self) -> None:
        """Say how many warnings of each kind were not shown."""
        for kind, (held, first) in sorted(self._held.items()):
            self._emit(f"{PROG}: warning: {held} more {kind} warning(s) since "
                       f"t = {first:.6g} s")
        self._held.clear()

    def _emit(self, line: str) -> None:
        from tqdm import tqdm

        self.lines.append(line)
        stream = self.stream if self.stream is not None else sys.stderr
        tqdm.write(line, file=stream)


@dataclass(frozen=True)
class Finding:
    """What a check found: ``action`` (``stop``/``warn``), ``kind`` and the text."""

    action: str
    kind: str
    text: str


def _vector(x: np.ndarray) -> str:
    return "[" + ", ".join(f"{v:.4g}" for v in x) + "]"


def _where(pos: np.ndarray, i: int) -> str:
    return _vector(pos[i])


class HealthMonitor:
    """The checks of one run (parameters from ``health``, see the module docstring).

    ``reference_speed`` is what the case can produce without a numerical fault:
    ``sqrt(2 |g| H + u0^2)`` with ``H`` the height of the domain box along gravity and
    ``u0`` the fastest initial fluid particle, or the case's own figure, plus the
    fastest wall, piston or inflow seen so far (:meth:`drive`).
    """

    def __init__(self, health, *, d0: float, fixed_dt: float | None, tolerance: float,
                 bounds: tuple[np.ndarray, np.ndarray], gravity: np.ndarray,
                 initial_speed: float, case_speed: float | None, n_fluid: int):
        self.h = health
        self.d0 = d0
        self.fixed_dt = fixed_dt
        self.tolerance = tolerance
        self.lo = np.asarray(bounds[0], np.float64)
        self.hi = np.asarray(bounds[1], np.float64)
        g = float(np.linalg.norm(gravity))
        height = float(abs(np.dot(self.hi - self.lo, gravity)) / g) if g > 0 else 0.0
        self.static_speed = (float(case_speed) if case_speed is not None
                             else math.sqrt(2.0 * g * height + initial_speed**2))
        self.drive_speed = 0.0
        self.n_fluid = max(int(n_fluid), 1)
        self._dts: deque[float] = deque(maxlen=max(int(health.dt_window), 1))

    # ------------------------------------------------------------- references
    @property
    def reference_speed(self) -> float:
        return self.static_speed + self.drive_speed

    def drive(self, speed: float) -> None:
        """Note the speed of a moving wall, piston or inflow zone at this step."""
        if speed > self.drive_speed:
            self.drive_speed = float(speed)

    # ------------------------------------------------------------- the checks
    def check_finite(self, particles) -> Finding | None:
        p = particles
        for name, values in (("position", p.pos), ("velocity", p.vel),
                             ("pressure", p.pressure)):
            bad = ~np.isfinite(values)
            if bad.any():
                i = int(np.nonzero(bad.reshape(p.n, -1).any(axis=1))[0][0])
                return Finding(self.h.non_finite, "non-finite",
                               f"non-finite {name} at particle {i} (kind {int(p.kind[i])}, "
                               f"position {p.pos[i].tolist()})")
        return None

    def check_bounds(self, particles, fluid: np.ndarray, lost: np.ndarray) -> Finding | None:
        """Fluid outside the domain box is lost: frozen where it is (velocity zero, no
        longer moved, pushed or counted as fluid), and counted.  More than
        ``lost_fraction`` of the fluid lost is ``out_of_bounds`` (stop by default); fewer
        is a warning."""
        p = particles
        n_out, first = outside_box(p.pos, fluid, self.lo, self.hi)
        if n_out == 0:
            return None
        outside = fluid & (np.any(p.pos < self.lo, axis=1) | np.any(p.pos > self.hi, axis=1))
        lost |= outside
        fluid &= ~outside
        p.vel[outside] = 0.0
        total = int(np.count_nonzero(lost))
        share = total / self.n_fluid
        action = self.h.out_of_bounds if share > self.h.lost_fraction else "warn"
        return Finding(action, "out-of-bounds",
                       f"{n_out} fluid particle(s) left the domain box "
                       f"{_vector(self.lo)}..{_vector(self.hi)} ({total} lost in all, "
                       f"{100 * share:.2g} % of the fluid; health.lost_fraction = "
                       f"{self.h.lost_fraction:g}), e.g. particle {first} at "
                       f"{_where(p.pos, first)}; lost particles are frozen")

    def check_courant(self, particles, fluid: np.ndarray, dt: float) -> Finding | None:
        if self.fixed_dt is None or not fluid.any():
            return None
        p = particles
        speed = np.sqrt((p.vel[fluid] ** 2).sum(axis=1))
        k = int(np.argmax(speed))
        courant = float(speed[k]) * dt / self.d0
        if courant <= self.h.courant_limit:
            return None
        i = int(np.nonzero(fluid)[0][k])
        return Finding(self.h.courant, "courant",
                       f"Courant number {courant:.3g} above {self.h.courant_limit:g} (step "
                       f"{dt:g} s, fixed dt = {self.fixed_dt:g} s; particle {i} at "
                       f"{p.pos[i].tolist()}, speed {speed[k]:.3g} m/s)")

    def check_solver(self, solve) -> Finding | None:
        if solve.converged:
            return None
        return Finding(self.h.solver, "solver",
                       f"pressure solve not converged in {solve.iterations} iterations "
                       f"(relative residual {solve.residual:.2e}, tolerance "
                       f"{self.tolerance:g})")

    def check_runaway(self, particles, fluid: np.ndarray,
                      stable_dt: float | None) -> Finding | None:
        """Fluid faster than ``runaway_speed_factor`` times :attr:`reference_speed`, or
        an adaptive step (``stable_dt``, before shortening for output times) below
        ``dt_collapse`` times the median of the last ``dt_window`` steps."""
        h = self.h
        p = particles
        limit = h.runaway_speed_factor * self.reference_speed
        # moving walls count too in max_speed, but never pass the limit: their speed is
        # part of the reference.  A case with no speed scale at all (no gravity, no
        # driving, at rest) has no speed check: round-off must not stop it.
        if limit > 0.0 and max_speed(p.vel, fluid, p.group) > limit:
            speed2 = (p.vel * p.vel).sum(axis=1)
            speed2[~fluid] = 0.0
            i = int(np.argmax(speed2))
            speed = math.sqrt(float(speed2[i]))
            if speed > limit:
                return Finding(h.runaway, "runaway",
                               f"runaway: fluid speed {speed:.3g} m/s at particle {i} "
                               f"(position {_where(p.pos, i)}) is above "
                               f"{h.runaway_speed_factor:g} x {self.reference_speed:.3g} m/s, "
                               "what the case can produce (health.runaway_speed_factor); "
                               "likely cause: the scheme is unstable for this case "
                               "(try a smaller cfl or particle_distance)")
        return self.check_dt_collapse(stable_dt)

    def check_dt_collapse(self, stable_dt: float | None) -> Finding | None:
        """The second half of :meth:`check_runaway`: an adaptive step (``stable_dt``)
        below ``dt_collapse`` times the median of the last ``dt_window`` steps (a
        distributed run calls it with the step of all ranks)."""
        h = self.h
        if stable_dt is None:
            return None
        finding = None
        if len(self._dts) == self._dts.maxlen:
            median = float(np.median(self._dts))
            if stable_dt < h.dt_collapse * median:
                finding = Finding(h.runaway, "runaway",
                                  f"runaway: the time step collapsed to {stable_dt:.3g} s, "
                                  f"below {h.dt_collapse:g} x the median {median:.3g} s of "
                                  f"the last {len(self._dts)} steps (health.dt_collapse); "
                                  "likely cause: a few particles were accelerated without "
                                  "bound (try a smaller cfl)")
        self._dts.append(stable_dt)
        return finding

    # ------------------------------------------------------------- restart
    def state_dict(self) -> dict:
        return {"drive_speed": self.drive_speed,
                "dts": np.asarray(self._dts, dtype=np.float64)}

    def load_state_dict(self, d: dict) -> None:
        if "drive_speed" in d:
            self.drive_speed = float(d["drive_speed"])
        if "dts" in d:
            self._dts.clear()
            self._dts.extend(float(v) for v in np.atleast_1d(d["dts"]))
