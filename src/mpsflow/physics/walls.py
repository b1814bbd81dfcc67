"""Prescribed motion: moving walls (pistons) and imposed-velocity zones."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..particles import FLUID, Particles

VelocityFunction = Callable[[float], np.ndarray]


@dataclass
class MovingWall:
    """Wall and dummy particles of ``group`` move with ``velocity(t)`` (m/s, shape (dim,)).

    Over a step ``t -> t + dt`` they are displaced by ``dt * velocity(t + dt/2)``
    (midpoint rule, exact for a linear ramp) and carry ``velocity(t + dt)`` after it.
    """

    group: int
    velocity: VelocityFunction
    _members: np.ndarray | None = field(default=None, repr=False)

    def bind(self, particles: Particles) -> None:
        """Take the particles of the group, at rest or at the starting velocity."""
        self.attach(particles)
        particles.vel[self._members] = self.velocity_at(0.0, particles.dim)

    def attach(self, particles: Particles) -> None:
        """Move the particles of the group from now on, as they are (a distributed run
        attaches each rank's walls to the particles it holds after every migration)."""
        self._members = np.nonzero(particles.group == self.group)[0]

    def velocity_at(self, t: float, dim: int) -> np.ndarray:
        v = np.asarray(self.velocity(t), dtype=np.float64)
        if v.shape != (dim,):
            raise ValueError(f"moving wall {self.group}: velocity must have {dim} components")
        return v

    def move(self, particles: Particles, t: float, dt: float) -> None:
        idx = self._members
        dim = particles.dim
        particles.pos[idx] += dt * self.velocity_at(t + 0.5 * dt, dim)
        particles.vel[idx] = self.velocity_at(t + dt, dim)


@dataclass
class VelocityZone:
    """Fluid particles inside the box ``[lo, hi]`` get the velocity ``velocity(t)``.

    Used to drive a flow (the jet's acceleration section in the pipe).  Applied at
    the end of each step, so the particles carry that velocity into the next one.
    """

    lo: np.ndarray
    hi: np.ndarray
    velocity: VelocityFunction

    def apply(self, particles: Particles, t: float) -> None:
        inside = (particles.kind == FLUID) & np.all(
            (particles.pos >= self.lo) & (particles.pos <= self.hi), axis=1
        )
        particles.vel[inside] = np.asarray(self.velocity(t), dtype=np.float64)


def smooth_ramp(t: float, duration: float) -> float:
    """0 -> 1 over ``[0, duration]`` as ``(1 - cos(pi t / duration)) / 2``, then 1.

    Smooth start and end (zero acceleration jump at the end), so the piston does not
    hit the fluid impulsively.
    """
    if duration <= 0.0 or t >= duration:
        return 1.0
    if t <= 0.0:
        return 0.0
    return 0.5 * (1.0 - np.cos(np.pi * t / duration))


def ramp_integral(t: float, duration: float) -> float:
    """``int_0^t smooth_ramp(s) ds``: the distance a ramped wall has moved per unit speed."""
    if t <= 0.0:
        return 0.0
    if duration <= 0.0:
        return t
    if t >= duration:
        return 0.5 * duration + (t - duration)
    return 0.5 * t - 0.5 * duration / np.pi * np.sin(np.pi * t / duration)
