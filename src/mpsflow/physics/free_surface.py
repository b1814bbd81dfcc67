"""The still-water remedy: parameter defaults of the hydrostatic case.

The paper's method (MODEL.md section 2: number-density source, minimum-pressure
gradient over the whole kernel, every wall particle in the gradient) stays the library
default: ``pressure_source = "density"``, ``relaxation = 0.2``,
``pressure_gradient = "minimum"``, ``surface_walls_in_gradient = true``.  With it still
water does not stay still: the minimum-pressure repulsion, preloaded by the hydrostatic
pressure, makes the square lattice shear-unstable (growth rate ``sqrt(0.88 g/d0)``,
docs/model.md section 4).  :class:`StillWaterParameters` switches to the remedy of
docs/model.md section 5:

- ``pressure_gradient = "stabilized"``: corrected gradient of ``p_j - p_i`` plus the
  minimum-pressure repulsion on pairs closer than ``stabilizer_radius = 1`` d0;
- ``surface_walls_in_gradient = false``: walls above the water are left out of its
  pressure differences;
- ``pressure_source = "mixed"`` with ``relaxation = 0.05`` (Tanaka & Masunaga 2010).

It is the default of the ``hydrostatic`` case only.  In the dam break the mixed source
lets particles through the floor at ``d0 = L/40`` (relaxation 0.05 and 0.1) or produces
pressure spikes of 30-60 kPa and 5 m/s particles at ``L/20`` (relaxation 0.2), while the
paper's method follows the original MPS front within 2 % (docs/validation/dam-break.md).
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from ..params import GradientKind, Parameters


class StillWaterParameters(Parameters):
    """:class:`~mpsflow.params.Parameters` with the still-water remedy as defaults."""

    pressure_source: Literal["density", "mixed"] = Field(
        "mixed", description="PPE source: number density, or mixed (div u* + weak density term)"
    )
    relaxation: float = Field(
        0.05, gt=0.0, le=1.0, description="weight gamma of the number-density source"
    )
    pressure_gradient: GradientKind = Field(
        "stabilized", description="p_j - p_hat_i, p_j - p_i (eq. 3), or corrected + close pairs"
    )
    surface_walls_in_gradient: bool = Field(
        False, description="walls on the free surface enter the pressure gradient"
    )
