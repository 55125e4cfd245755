"""The FEM simulator's configuration: one typed, frozen model, loadable from YAML.

``mech2ep fem simulate`` builds it from its flags (and ``--config``), a dataset build from a
drawn :class:`~mech2ep.data.scenario.Scenario` (:class:`~mech2ep.fem.simulator.FEMSimulator`).
The defaults that both simulators share (material, diffusivity, k_T, E, the frame interval)
come from :mod:`mech2ep.registry`; what only the FEM has (mesh resolution or file, stimulus
site, base boundary condition, fibre angles) is here. Units: mm, ms, mm²/ms, kPa, degrees.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, field_validator, model_validator

from mech2ep.config import Strict, canonical_name
from mech2ep.fem.direct import resolve_solver
from mech2ep.fem.mesh import RESOLUTIONS
from mech2ep.registry import DEFAULT_MATERIAL, MaterialName, default_d_iso, default_duration

__all__ = [
    "RESOLUTIONS",
    "SITES",
    "FEMConfig",
    "FEMElectrophysiology",
    "FEMGeometry",
    "FEMMechanics",
]

Finite = Annotated[float, Field(allow_inf_nan=False)]

#: Named stimulus sites (the paper's FEM cases: focal waves from the LV, the RV, the septum).
SITES = ("LV", "RV", "septum")


class FEMGeometry(Strict):
    """The mesh: generated (a seeded bi-ventricular shape at ``resolution``) or a user's."""

    resolution: str | Finite = Field(
        default="low", description="element size: low (3 mm), very-low (6 mm) or mm"
    )
    mesh: Path | None = Field(default=None, description="a tetrahedral VTU/VTK/.msh file")
    surface: Path | None = Field(default=None, description="a closed surface to mesh")
    alpha_endo: Finite = Field(default=60.0, ge=-90, le=90, description="endo helix angle, deg")
    alpha_epi: Finite = Field(default=-60.0, ge=-90, le=90, description="epi helix angle, deg")

    @field_validator("resolution")
    @classmethod
    def _known(cls, value: str | float) -> str | float:
        if isinstance(value, str):
            key = value.lower().replace("_", "-").replace(" ", "-")
            if key not in RESOLUTIONS:
                names = ", ".join(RESOLUTIONS)
                raise ValueError(f"choose {names} or an element size in mm")
            return key
        if not (math.isfinite(value) and value > 0):
            raise ValueError("an element size must be > 0 mm")
        return float(value)

    @model_validator(mode="after")
    def _one_source(self) -> FEMGeometry:
        if self.mesh is not None and self.surface is not None:
            raise ValueError("give a mesh or a surface, not both")
        return self

    @property
    def element_size(self) -> float:
        """Target element size, mm (a mesh file has its own: see the store's ``dp_mm``)."""
        if isinstance(self.resolution, str):
            return RESOLUTIONS[self.resolution]
        return float(self.resolution)


class FEMElectrophysiology(Strict):
    """Aliev–Panfilov monodomain, a focal (S1) stimulus at one site."""

    model: Literal["AP"] = Field(default="AP", description="ionic model (the paper's FEM: AP)")
    protocol: Literal["S1"] = Field(default="S1", description="focal pacing")
    site: str | tuple[Finite, Finite, Finite] = Field(
        default="LV", description="stimulus site: LV, RV, septum or x, y, z in mm"
    )
    d_iso: Finite = Field(
        default_factory=lambda: default_d_iso("S1"), gt=0, description="cross-fibre D, mm²/ms"
    )
    d_ratio: Finite = Field(default=3.0, ge=1, description="fibre/cross-fibre diffusivity ratio")
    dt: Finite = Field(default=0.1, gt=0, le=1.0, description="time step, ms")
    stimulus_radius: Finite = Field(default=5.0, gt=0, description="stimulus ball radius, mm")
    period: Finite | None = Field(default=None, gt=0, description="repeat the S1 every ms")

    @field_validator("model", "protocol", mode="before")
    @classmethod
    def _upper(cls, value: Any) -> Any:
        return canonical_name(value)

    @field_validator("site", mode="before")
    @classmethod
    def _site(cls, value: Any) -> Any:
        if isinstance(value, str):
            named = {s.lower(): s for s in SITES}.get(value.strip().lower())
            if named is not None:
                return named
            parts = value.split(",")
            if len(parts) == 3:
                try:
                    return tuple(float(p) for p in parts)
                except ValueError:
                    pass
            raise ValueError(f"choose {', '.join(SITES)} or x,y,z in mm")
        return value


class FEMMechanics(Strict):
    """Quasi-static Holzapfel–Ogden with active stress along the fibres."""

    enabled: bool = Field(default=True, description="whether the heart moves")
    material: MaterialName = Field(default=DEFAULT_MATERIAL, description="Table 2 passive set")
    k_a: Finite = Field(default=1.0, gt=0, description="passive stiffness scale (0.8-1.2)")
    k_t: Finite = Field(default=100.0, ge=0, description="active tension k_T (80-120)")
    tension_scale: Finite = Field(
        default=0.1,
        ge=0,
        description="kPa of T_a per unit of k_T u: 0.1 reads k_T as the paper's simulator does "
        "(peak T_a 8-12 kPa), the SPH simulator's default; 1 the literal reading",
    )
    young: Finite = Field(default=10.0, gt=0, description="Young's modulus E, kPa (5-15)")
    poisson: Finite = Field(default=0.4995, gt=-1, lt=0.5, description="Poisson's ratio")
    boundary: Literal["horizontal", "elastic"] = Field(
        default="horizontal",
        description="base fixed vertically, free horizontally (the paper's FEM), or held by "
        "an elastic medium (the SPH convention)",
    )
    base_stiffness: Finite = Field(
        default=50.0, gt=0, description="elastic base medium k_b, kPa/mm"
    )
    drag: Finite = Field(
        default=0.0,
        ge=0,
        description="drag of the surroundings c_d, kPa·ms/mm² (0: quasi-static, the paper's "
        "FEM; 0.3: the SPH solid's), backward Euler over each frame",
    )
    viscosity: Finite = Field(
        default=0.0,
        ge=0,
        description="viscosity η of the damping η∇²v, kPa·ms (0: quasi-static; 10: the SPH's)",
    )
    linear_solver: Literal["auto", "superlu", "pardiso"] = Field(
        default="auto",
        description="factorisation of the tangent: PARDISO where Intel MKL is installed "
        "(the 'pardiso' extra), else SuperLU; the same equilibria to the Newton tolerance",
    )

    @field_validator("material", "boundary", "linear_solver", mode="before")
    @classmethod
    def _lower(cls, value: Any) -> Any:
        return value.lower() if isinstance(value, str) else value

    @field_validator("linear_solver")
    @classmethod
    def _installed(cls, value: str) -> str:
        resolve_solver(value)  # 'pardiso' without MKL: a one-line error before any work
        return value


class FEMConfig(Strict):
    """One FEM simulation (frozen; unknown keys refused)."""

    seed: int = Field(default=0, description="seed of the generated shape")
    duration: Finite = Field(
        default_factory=lambda: default_duration("S1"), gt=0, description="simulated time, ms"
    )
    dt_save: Finite = Field(default=20.0, gt=0, description="ms between saved frames")
    max_wall: Finite | None = Field(default=None, gt=0, description="stop after this many s")
    geometry: FEMGeometry = Field(default_factory=FEMGeometry)
    electrophysiology: FEMElectrophysiology = Field(default_factory=FEMElectrophysiology)
    mechanics: FEMMechanics = Field(default_factory=FEMMechanics)

    @model_validator(mode="after")
    def _frames_fit(self) -> FEMConfig:
        if self.duration < self.dt_save:
            raise ValueError(
                f"duration {self.duration:g} ms is shorter than one frame (dt_save "
                f"{self.dt_save:g} ms)"
            )
        steps = self.dt_save / self.electrophysiology.dt
        if steps < 1 - 1e-9 or abs(steps - round(steps)) > 1e-6 * steps:
            raise ValueError(
                f"dt_save {self.dt_save:g} ms must be a whole number of time steps "
                f"(electrophysiology.dt {self.electrophysiology.dt:g} ms)"
            )
        return self

    @property
    def n_frames(self) -> int:
        """Saved frames: t = 0, dt_save, 2 dt_save, … ≤ duration (as the SPH simulator's)."""
        return math.floor(self.duration / self.dt_save + 1e-9) + 1

    @property
    def steps_per_frame(self) -> int:
        """Time steps between saved frames."""
        return round(self.dt_save / self.electrophysiology.dt)
