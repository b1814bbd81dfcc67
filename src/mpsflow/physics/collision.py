"""The collision correction of close fluid pairs, chosen once at set-up (MODEL.md
section 2): :class:`PairwiseCollision` (the MPS textbook's, pairs closer than
``distance`` exchange momentum inelastically, restitution ``restitution``) or
:class:`NoCollision`."""

from __future__ import annotations

from dataclasses import dataclass

from ..kernels import operators as ops
from ..kernels import stages


@dataclass(frozen=True)
class NoCollision:
    """No collision correction."""

    reach = 0.0  # the pair distance it needs neighbours within (m)

    def apply(self, pos, vel, offsets, indices, period, fluid, solid, mass, work,
              dt: float) -> None:
        return None


@dataclass(frozen=True)
class PairwiseCollision:
    """Close fluid pairs (``distance`` in metres) collide; walls are immovable."""

    distance: float
    restitution: float

    @property
    def reach(self) -> float:
        return self.distance

    def apply(self, pos, vel, offsets, indices, period, fluid, solid, mass, work,
              dt: float) -> None:
        """Correct the velocities of colliding pairs and move the fluid accordingly."""
        ops.collision(pos, vel, offsets, indices, period, fluid, solid, self.distance,
                      self.restitution, mass, work)
        stages.move_to_velocity(pos, vel, work, fluid, dt)


# the collision models by their name in the case schema (scheme.collision.kind); each is
# built from the distance in metres and the restitution
COLLISIONS = {
    "pairwise": PairwiseCollision,
    "none": lambda distance, restitution: NoCollision(),
}
