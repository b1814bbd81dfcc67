"""The discretisation of a run as parts: the ``[scheme]`` table of a case.

A scheme is a named set of choices (:data:`SCHEMES`), one table per part::

    scheme = "gotoh-1999"              # a named scheme, every part as it defines

    [scheme]                           # or: a named scheme with some parts changed
    name = "gotoh-1999"
    [scheme.gradient]
    kind = "stabilized"
    [scheme.source]
    kind = "mixed"
    relaxation = 0.05

The parts: the number density (its radius), the pressure source of the Poisson equation,
the pressure gradient, the Laplacian, the free-surface detection, the walls, particle
shifting, the collision correction and the velocity filter.  What each kind means is in
:mod:`mpsflow.physics` (the models; each module's registry, e.g. ``GRADIENTS``, gives a
part its allowed kinds, so a new variant is a model there and one entry in its registry)
and ``docs/model.md``.
:mod:`mpsflow.build` turns the parts into the frozen model of the step (radii into
metres, the ``n0`` of each radius), once.  Radii are in units of the particle distance
``d0``.

``name`` says which named scheme the parts start from; the parts written out with a run
(``parameters.json``, checkpoints) are the resolved ones, every key of every part.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from .physics.collision import COLLISIONS
from .physics.consistency import LAPLACIAN_CORRECTIONS
from .physics.pressure_gradient import GRADIENTS
from .physics.shifting import SHIFTINGS
from .physics.source import RATE_SCALES, SOURCES
from .physics.surface import SURFACE_PRESSURES, SURFACES
from .physics.velocity_filter import VELOCITY_FILTERS
from .physics.wall_pressure import WALL_PRESSURES
from .physics.wall_treatment import WALL_TREATMENTS
from .trees import deep_merge

# the allowed values of scheme.gradient.kind: the models physics/pressure_gradient.py offers
GradientKind = Literal[tuple(GRADIENTS)]

# the allowed values of scheme.shifting.kind: the models physics/shifting.py offers
ShiftingKind = Literal[tuple(SHIFTINGS)]

# and those of the other parts, from the modules that define them
SourceKind = Literal[tuple(SOURCES)]
RateScaleKind = Literal[RATE_SCALES]
SurfaceKind = Literal[tuple(SURFACES)]
SurfacePressureKind = Literal[tuple(SURFACE_PRESSURES)]
CollisionKind = Literal[tuple(COLLISIONS)]
WallKind = Literal[tuple(WALL_TREATMENTS)]
WallPressureKind = Literal[tuple(WALL_PRESSURES)]
LaplacianCorrectionKind = Literal[tuple(LAPLACIAN_CORRECTIONS)]
FilterKind = Literal[tuple(VELOCITY_FILTERS)]


class Part(BaseModel):
    model_config = ConfigDict(extra="forbid", validate_assignment=True)


class NumberDensityPart(Part):
    """The particle number density ``n_i`` (eq. 6) of the source and the free surface."""

    radius: float = Field(2.1, gt=1.0, le=6.0, description="radius of n_i, in d0")


class SourcePart(Part):
    """The source of the pressure Poisson equation (MODEL.md eq. 9) and its diagonal."""

    kind: SourceKind = Field(
        "density",
        description="density, mixed (div u* + weak density), hs (Dn/Dt + weak), ecs",
    )
    relaxation: float = Field(
        0.2, gt=0.0, le=1.0, description="weight gamma of the number-density source"
    )
    rate_scale: RateScaleKind = Field(
        "paper", description="hs, ecs: rate of n as is, or scaled to div u on the lattice"
    )
    compressibility: float = Field(
        0.45e-9, ge=0.0, description="compressibility alpha on the PPE diagonal (1/Pa)"
    )
    clip_negative: bool = Field(True, description="set negative pressures to zero")


class GradientPart(Part):
    """The pressure gradient of the correction (eq. 3 and its variants)."""

    kind: GradientKind = Field(
        "minimum", description="p_j - p_hat_i, p_j - p_i (eq. 3), or corrected + close pairs"
    )
    radius: float = Field(2.1, gt=1.0, le=6.0, description="radius of the gradient, in d0")
    stabilizer_radius: float = Field(
        1.0, gt=0.0, le=6.0, description="stabilized: p_hat term on pairs closer, in d0"
    )
    surface_walls: bool = Field(
        True, description="walls on the free surface enter the pressure gradient"
    )
    surface_minimum: bool = Field(
        True, description="stabilized: the free surface enters p_hat of the close-pair term"
    )
    walls: bool = Field(
        True, description="stabilized: walls enter the corrected difference (else repel only)"
    )


class LaplacianPart(Part):
    """The Laplacian of the viscous term and of the pressure equation (eq. 5)."""

    radius: float = Field(3.1, gt=1.0, le=6.0, description="radius of the Laplacian, in d0")
    correction: LaplacianCorrectionKind = Field(
        "none", description="PPE Laplacian L as is, or deferred-corrected towards D G"
    )
    correction_passes: int = Field(
        1, ge=1, le=20, description="gradient-divergence: pressure solves per step"
    )
    correction_weight: float = Field(
        1.0, gt=0.0, le=1.0, description="gradient-divergence: weight of the defect"
    )
    correction_memory: bool = Field(
        True, description="gradient-divergence: first pass from the last step's pressure"
    )
    correction_fit: float = Field(
        0.0, ge=0.0, le=1.0,
        description="gradient-divergence: share of L in the defect taken from the linear fit",
    )
    correction_tolerance: float = Field(
        0.0, ge=0.0, lt=1.0,
        description="gradient-divergence: relative residual of the solves before the last "
                    "(0: the solver's tolerance)",
    )


class FreeSurfacePart(Part):
    """Which particles carry the free-surface condition ``p = 0``."""

    kind: SurfaceKind = Field(
        "number-density", description="number-density: free surface if n* < beta n0"
    )
    beta: float = Field(0.97, gt=0.0, lt=1.0, description="free surface if n* < beta n0")
    pressure: SurfacePressureKind = Field(
        "zero", description="p at the surface particles: zero, or extrapolated (p = 0 d0/2 out)"
    )


class WallsPart(Part):
    """The walls: how they enter the viscous term; rows solved for pressure."""

    kind: WallKind = Field(
        "particles", description="walls in the viscous term: particles, or the fluid's mirror"
    )
    layers: int = Field(2, ge=1, le=4, description="wall layers solved for pressure")
    mirror_cap: float = Field(
        4.0, ge=1.0, le=10.0, description="mirror: largest factor 1 + depth_j/d_i"
    )
    pressure: WallPressureKind = Field(
        "solved", description="wall pressure: solved, or hydrostatic (set from the fluid)"
    )


class ShiftingPart(Part):
    """Particle shifting after the correction (``physics/shifting.py``)."""

    kind: ShiftingKind = Field(
        "none", description="particle shifting: none, or lind (Lind et al. 2012)"
    )
    coefficient: float = Field(
        2.0, gt=0.0, le=10.0, description="lind: coefficient A of D = A d0 |u| dt"
    )


class CollisionPart(Part):
    """The collision correction of close fluid pairs (MODEL.md section 2)."""

    kind: CollisionKind = Field(
        "pairwise", description="pairwise (inelastic), dynamic (Tsuruta et al. 2013), none"
    )
    distance: float = Field(0.5, gt=0.0, lt=1.0,
                            description="pairs closer collide (dynamic: l_DS), in d0")
    restitution: float = Field(0.2, ge=0.0, le=1.0, description="collision restitution")


class FilterPart(Part):
    """The particle-scale velocity filter before the prediction
    (``physics/velocity_filter.py``)."""

    kind: FilterKind = Field(
        "none", description="velocity filter: none, or bilaplacian (du = -beta d0^4 L L u)"
    )
    strength: float = Field(
        0.02, gt=0.0, le=0.05, description="bilaplacian: beta, a step (lattice-stable to 0.12)"
    )
    radius: float = Field(2.1, gt=1.0, le=6.0, description="radius of its Laplacians, in d0")


# The named schemes: the parts each sets, over the parts' own defaults (which are the
# 1999 method).  A new named scheme is one entry here; docs/model.md says what each is.
SCHEMES: dict[str, dict[str, dict[str, Any]]] = {
    # Gotoh, Sakai & Shibahara (1999), the MPS of Koshizuka & Oka (1996): number-density
    # source, minimum-pressure gradient, collisions
    "gotoh-1999": {},
    # the still-water remedy of docs/model.md section 5 (the hydrostatic case's): the
    # corrected gradient of p_j - p_i plus the minimum-pressure repulsion on pairs closer
    # than d0, walls above the water left out of its differences, and the mixed source
    # of Tanaka & Masunaga (2010) with relaxation 0.05.  In the dam break the mixed
    # source lets particles through the floor at d0 = L/40
    "stabilized-mixed": {
        "gradient": {"kind": "stabilized", "surface_walls": False},
        "source": {"kind": "mixed", "relaxation": 0.05},
    },
    # the still-water scheme of docs/model.md section 6 (the hydrostatic case's): the
    # remedy's gradient, the mixed source with a weak density term (0.005), the pressure
    # equation corrected towards the divergence of the gradient (three solves a step, the
    # first two to a relative residual of 1e-2, which the last starts from),
    # the dynamic stabilization of Tsuruta et al. (2013) at 0.95 d0 in place of the
    # collision, the bi-Laplacian velocity filter (0.02 a step) that stops the slow
    # modes of single particle rows, and p = 0 on the surface d0/2 beyond the surface
    # particles (the extrapolated surface pressure).  It keeps both still tanks (the
    # hydrostatic one and a wide one made from the dam break) still 10 s at the adaptive
    # step, in 2D and 3D, with the pressure within 0.3 % of rho g (H - y); its dam-break
    # front runs further ahead of the experiments at L/40 than at L/20
    "consistent": {
        "gradient": {"kind": "stabilized", "surface_walls": False},
        "source": {"kind": "mixed", "relaxation": 0.005},
        "laplacian": {"correction": "gradient-divergence", "correction_passes": 3,
                      "correction_tolerance": 1e-2},
        "collision": {"kind": "dynamic", "distance": 0.95},
        "filter": {"kind": "bilaplacian", "strength": 0.02},
        "free_surface": {"pressure": "extrapolated"},
    },
}

DEFAULT_SCHEME = "gotoh-1999"

SchemeName = Literal[tuple(SCHEMES)]


class Scheme(Part):
    """The discretisation: a named scheme and its parts (docs/model.md, docs/case-files.md)."""

    name: SchemeName = Field(DEFAULT_SCHEME, description="the named scheme the parts start from")
    number_density: NumberDensityPart = Field(default_factory=NumberDensityPart)
    source: SourcePart = Field(default_factory=SourcePart)
    gradient: GradientPart = Field(default_factory=GradientPart)
    laplacian: LaplacianPart = Field(default_factory=LaplacianPart)
    free_surface: FreeSurfacePart = Field(default_factory=FreeSurfacePart)
    walls: WallsPart = Field(default_factory=WallsPart)
    shifting: ShiftingPart = Field(default_factory=ShiftingPart)
    collision: CollisionPart = Field(default_factory=CollisionPart)
    filter: FilterPart = Field(default_factory=FilterPart)

    @model_validator(mode="before")
    @classmethod
    def _named(cls, data: Any) -> Any:
        """``"NAME"`` is ``{name = "NAME"}``; the named scheme's parts go under the table's."""
        if isinstance(data, str):
            data = {"name": data}
        if isinstance(data, dict):
            name = data.get("name", DEFAULT_SCHEME)
            if isinstance(name, str) and name in SCHEMES:
                data = deep_merge(SCHEMES[name], data)
        return data

    @classmethod
    def named(cls, name: str = DEFAULT_SCHEME, **parts: dict[str, Any]) -> Scheme:
        """The named scheme with some parts changed: ``Scheme.named("gotoh-1999",
        source={"kind": "mixed"})``."""
        return cls.model_validate({"name": name, **parts})

    @property
    def radii(self) -> tuple[float, float, float]:
        """``(number density, gradient, Laplacian)`` radii, in d0."""
        return self.number_density.radius, self.gradient.radius, self.laplacian.radius


# where the keys of the flat discretisation parameters went (a hint in the error of an
# old case file that still uses them)
MOVED = {
    "re_number_density": "scheme.number_density.radius",
    "re_gradient": "scheme.gradient.radius",
    "re_laplacian": "scheme.laplacian.radius",
    "beta": "scheme.free_surface.beta",
    "pressure_source": "scheme.source.kind",
    "relaxation": "scheme.source.relaxation",
    "compressibility": "scheme.source.compressibility",
    "clip_negative_pressure": "scheme.source.clip_negative",
    "pressure_gradient": "scheme.gradient.kind",
    "stabilizer_radius": "scheme.gradient.stabilizer_radius",
    "surface_walls_in_gradient": "scheme.gradient.surface_walls",
    "shifting": "scheme.shifting.kind",
    "shifting_coefficient": "scheme.shifting.coefficient",
    "collision": "scheme.collision.kind",
    "collision_distance": "scheme.collision.distance",
    "restitution": "scheme.collision.restitution",
    "wall_layers": "scheme.walls.layers",
}
