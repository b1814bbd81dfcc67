"""The typed parameter schema shared by every case.

A case's parameters are one pydantic model: the common numerical parameters below
plus a case-specific ``geometry`` section (and others a case adds).  Everything is
validated before a run starts; unknown keys are errors.  Radii are in units of the
particle distance ``d0``.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from .errors import ParameterError
from .physics.consistency import LAPLACIAN_CORRECTIONS
from .physics.pressure_gradient import GRADIENTS
from .physics.shifting import SHIFTINGS
from .solvers.linear import METHODS

# the pressure-solver strategies of mpsflow.solvers.linear, by name
SolverMethod = Literal[METHODS]


# the allowed values of pressure_gradient: the models physics/pressure_gradient.py offers
GradientKind = Literal[tuple(GRADIENTS)]

# the allowed values of shifting: the models physics/shifting.py offers
ShiftingKind = Literal[tuple(SHIFTINGS)]

# the allowed values of laplacian_correction: the models physics/consistency.py offers
LaplacianCorrectionKind = Literal[tuple(LAPLACIAN_CORRECTIONS)]


class Section(BaseModel):
    model_config = ConfigDict(extra="forbid", validate_assignment=True)


class SPSParameters(Section):
    """Smagorinsky SPS closure constants (Gotoh et al. eqs. 19-20, 23)."""

    cs: float = Field(0.15, ge=0.0, le=1.0, description="Smagorinsky constant Cs")
    cv: float = Field(0.08, ge=0.0, le=1.0, description="constant Cv of the SPS energy")
    ce: float = Field(1.0, gt=0.0, le=10.0, description="constant Ce of the SPS energy")
    delta: float | None = Field(
        None, gt=0.0, description="filter width Delta in metres (default: particle_distance)"
    )
    re: float = Field(3.1, gt=1.0, le=6.0, description="radius of its derivatives, in d0")


class SolverParameters(Section):
    """Pressure Poisson solve."""

    method: SolverMethod = Field(
        "amg-cg", description="CG: multigrid (amg-cg), Jacobi (cg), SciPy's (jacobi-cg,"
        " pyamg-cg), PETSc's (petsc)"
    )
    tolerance: float = Field(1e-6, gt=0.0, lt=1.0, description="relative residual tolerance")
    max_iterations: int = Field(2000, ge=1, description="iteration cap per solve")
    amg_reuse_steps: int = Field(
        20, ge=1, description="steps a multigrid hierarchy is reused before it is rebuilt"
    )


class ProbeSpec(Section):
    """A measurement point, line or free-surface gauge, sampled during the run."""

    name: str = Field(min_length=1, pattern=r"^[A-Za-z0-9_.-]+$",
                      description="probe name (file name of its CSV)")
    type: Literal["point", "line", "gauge"] = Field(description="point, line or gauge")
    position: list[float] | None = Field(None, description="point: where (m)")
    start: list[float] | None = Field(None, description="line: first end (m)")
    end: list[float] | None = Field(None, description="line: second end (m)")
    points: int = Field(20, ge=2, le=10000, description="line: number of sample points")
    x: float | None = Field(None, description="gauge: horizontal position (m)")
    quantities: list[Literal["pressure", "velocity"]] = Field(
        default_factory=lambda: ["pressure", "velocity"], description="what a probe records"
    )
    interval: float | None = Field(None, gt=0.0, description="sampling interval (s)")

    @model_validator(mode="after")
    def _complete(self) -> ProbeSpec:
        need = {"point": ["position"], "line": ["start", "end"], "gauge": ["x"]}[self.type]
        for key in need:
            if getattr(self, key) is None:
                raise ValueError(f"a {self.type} probe needs '{key}'")
        return self


class OutputParameters(Section):
    """What is written and when."""

    vtu: bool = Field(True, description="write a .vtu per output time and the .pvd index")
    checkpoint_interval: float | None = Field(
        None, gt=0.0, description="physical time between checkpoints (s)"
    )
    checkpoint_steps: int | None = Field(None, ge=1, description="steps between checkpoints")
    keep_checkpoints: int = Field(2, ge=1, description="how many checkpoints to keep")


Action = Literal["stop", "warn"]


class HealthParameters(Section):
    """Numerical health checks, every step: stop (with a checkpoint) or warn."""

    non_finite: Action = Field("stop", description="NaN or infinite position/velocity/pressure")
    out_of_bounds: Action = Field(
        "stop", description="more than lost_fraction of the fluid left the domain box"
    )
    lost_fraction: float = Field(
        0.01, ge=0.0, le=1.0,
        description="share of the fluid that may leave the box with a warning only",
    )
    courant: Action = Field("stop", description="Courant number above the limit (fixed dt)")
    courant_limit: float = Field(1.0, gt=0.0, description="largest Courant number allowed")
    solver: Action = Field("stop", description="pressure solve not converged within its cap")
    runaway: Action = Field(
        "stop", description="fluid far faster than the case can produce, or dt collapsed"
    )
    runaway_speed_factor: float = Field(
        3.0, gt=0.0,
        description="runaway above this times sqrt(2 g H) + the fastest wall or inflow",
    )
    dt_collapse: float = Field(
        0.05, ge=0.0, lt=1.0,
        description="runaway if the adaptive dt falls below this times its recent median",
    )
    dt_window: int = Field(100, ge=2, description="steps of that running median")


class Parameters(Section):
    """Parameters common to all cases (names as MPS users know them)."""

    case: str = Field(description="name of the built-in case the run starts from")
    dim: Literal[2, 3] = Field(2, description="number of space dimensions")
    particle_distance: float = Field(gt=0.0, description="initial particle spacing d0 (m)")
    density: float = Field(1000.0, gt=0.0, description="fluid density rho (kg/m^3)")
    viscosity: float = Field(1.0e-6, ge=0.0, description="kinematic viscosity nu (m^2/s)")
    gravity: list[float] = Field(
        default_factory=lambda: [0.0, -9.81], description="gravity vector (m/s^2)"
    )
    start_time: float = Field(0.0, ge=0.0, description="physical time at the start (s)")
    end_time: float = Field(gt=0.0, description="physical time at the end (s)")
    output_interval: float = Field(gt=0.0, description="physical time between outputs (s)")
    dt: float | None = Field(None, gt=0.0, description="fixed time step (s); default: adaptive")
    cfl: float = Field(0.2, gt=0.0, le=1.0, description="Courant number of the adaptive step")
    dt_max: float | None = Field(None, gt=0.0, description="upper bound of the adaptive step")
    re_number_density: float = Field(2.1, gt=1.0, le=6.0, description="radius of n_i, in d0")
    re_gradient: float = Field(2.1, gt=1.0, le=6.0, description="radius of the gradient, in d0")
    re_laplacian: float = Field(3.1, gt=1.0, le=6.0, description="radius of the Laplacian, in d0")
    beta: float = Field(0.97, gt=0.0, lt=1.0, description="free surface if n* < beta n0")
    pressure_source: Literal["density", "mixed"] = Field(
        "density",
        description="PPE source: number density, or mixed (div u* + weak density term)",
    )
    relaxation: float = Field(
        0.2, gt=0.0, le=1.0,
        description="weight gamma of the number-density source",
    )
    compressibility: float = Field(
        0.45e-9, ge=0.0, description="compressibility alpha on the PPE diagonal (1/Pa)"
    )
    pressure_gradient: GradientKind = Field(
        "minimum", description="p_j - p_hat_i, p_j - p_i (eq. 3), or corrected + close pairs"
    )
    stabilizer_radius: float = Field(
        1.0, gt=0.0, le=6.0, description="stabilized: p_hat term on pairs closer, in d0"
    )
    surface_walls_in_gradient: bool = Field(
        True, description="walls on the free surface enter the pressure gradient"
    )
    stabilizer_surface_minimum: bool = Field(
        True, description="stabilized: the free surface enters p_hat of the close-pair term"
    )
    laplacian_correction: LaplacianCorrectionKind = Field(
        "none", description="PPE Laplacian L as is, or deferred-corrected towards D G"
    )
    laplacian_correction_passes: int = Field(
        1, ge=1, le=20, description="gradient-divergence: pressure solves per step"
    )
    laplacian_correction_weight: float = Field(
        1.0, gt=0.0, le=1.0, description="gradient-divergence: weight of the defect"
    )
    laplacian_correction_memory: bool = Field(
        True, description="gradient-divergence: first pass from the last step's pressure"
    )
    shifting: ShiftingKind = Field(
        "none", description="particle shifting: none, or lind (Lind et al. 2012)"
    )
    shifting_coefficient: float = Field(
        2.0, gt=0.0, le=10.0, description="lind: coefficient A of D = A d0 |u| dt"
    )
    clip_negative_pressure: bool = Field(True, description="set negative pressures to zero")
    collision: bool = Field(True, description="collision correction of close pairs")
    collision_distance: float = Field(0.5, gt=0.0, lt=1.0, description="in d0")
    restitution: float = Field(0.2, ge=0.0, le=1.0, description="collision restitution")
    wall_layers: int = Field(2, ge=1, le=4, description="wall layers solved for pressure")
    skin: float = Field(0.4, ge=0.0, le=2.0, description="neighbour-list skin, in d0")
    turbulence: Literal["none", "sps"] = Field("none", description="SPS closure on or off")
    sps: SPSParameters = Field(default_factory=SPSParameters)
    solver: SolverParameters = Field(default_factory=SolverParameters)
    output: OutputParameters = Field(default_factory=OutputParameters)
    health: HealthParameters = Field(default_factory=HealthParameters)
    probes: list[ProbeSpec] = Field(default_factory=list, description="probes and gauges")
    threads: int | None = Field(None, ge=1, description="numba threads (default: all cores)")

    @model_validator(mode="after")
    def _consistent(self) -> Parameters:
        if len(self.gravity) != self.dim:
            raise ValueError(f"gravity must have {self.dim} components (dim = {self.dim})")
        if self.end_time <= self.start_time:
            raise ValueError("end_time must be after start_time")
        return self

    @property
    def d0(self) -> float:
        return self.particle_distance

    @property
    def cutoff(self) -> float:
        """Largest interaction radius in metres."""
        radii = [self.re_number_density, self.re_gradient, self.re_laplacian]
        if self.turbulence == "sps":
            radii.append(self.sps.re)
        return max(radii) * self.particle_distance


def _location(loc: tuple[Any, ...]) -> str:
    return ".".join(str(p) for p in loc) if loc else "(case)"


def describe_validation_error(err: ValidationError) -> str:
    """One line naming the key, the value and what was expected."""
    first = err.errors()[0]
    key = _location(first["loc"])
    kind = first["type"]
    value = first.get("input")
    msg = first["msg"]
    if kind == "extra_forbidden":
        return f"unknown parameter '{key}'"
    if kind == "missing":
        return f"missing parameter '{key}'"
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, ") :]
    if first["loc"]:
        return f"invalid value for '{key}': {value!r} ({msg.lower()})"
    return f"invalid parameters: {msg}"


def set_dotted(tree: dict, key: str, value: Any) -> None:
    """``set_dotted(d, "sps.cs", 0.1)`` sets ``d["sps"]["cs"]``."""
    parts = key.split(".")
    node = tree
    for p in parts[:-1]:
        nxt = node.get(p)
        if nxt is None:
            nxt = node[p] = {}
        elif not isinstance(nxt, dict):
            raise ParameterError(f"invalid parameter '{key}': '{p}' is not a section")
        node = nxt
    node[parts[-1]] = value


def deep_merge(base: dict, extra: dict) -> dict:
    out = dict(base)
    for k, v in extra.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = deep_merge(out[k], v)
        else:
            out[k] = v
    return out


def parse_value(text: str) -> Any:
    """A ``--set`` value: TOML literal syntax (numbers, booleans, arrays, quoted strings);
    anything else is a bare string."""
    import tomllib

    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text
