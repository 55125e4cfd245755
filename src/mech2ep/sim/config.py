"""The configuration of one electromechanical simulation: every parameter of Tables 1–3.

A :class:`SimulationConfig` is loaded from YAML (``mech2ep simulate --config sim.yaml``) or
built from the CLI flags; unknown keys are errors. Table 1 (the ionic models' own
parameters) is fixed per model in :mod:`mech2ep.sim.ionic`; the model is chosen here. Units:
mm, ms, kPa, degrees.

Example YAML (every key optional)::

    seed: 7
    duration: 2600          # ms (default 2600 for S1, 3900 for S1S2)
    dt_save: 20             # ms (paper: 13-32)
    geometry: {template: 3, dp: 2.0, theta_epi: -70}
    electrophysiology: {model: MS, protocol: S1, d_iso: 0.3, d_ratio: 3}
    mechanics: {material: wang, k_a: 1.1, k_t: 100, young: 10}
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from mech2ep.errors import Mech2epError, first_problem
from mech2ep.sim.ep import EPConfig
from mech2ep.sim.solid import SolidConfig

#: Paper defaults by protocol: durations (ms) and D_iso (mm²/ms; focal drawn from 0.2-0.4).
DEFAULT_DURATION = {"S1": 2600.0, "S1S2": 3900.0}
DEFAULT_D_ISO = {"S1": 0.3, "S1S2": 0.1}


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class GeometryParams(_Strict):
    """The heart: a template and the Table 3 geometry draws (None: drawn from the seed)."""

    heart: Path | None = Field(default=None, description="a heart .vtu instead of generating one")
    template: int = Field(default=1, ge=1, description="template number")
    dp: float = Field(default=2.0, gt=0, description="particle spacing, mm")
    n_deform: int | None = Field(default=None, description="FFD control points per axis (8-20)")
    sigma_deform: float | None = Field(
        default=None, description="FFD displacement scale (0.05-0.3)"
    )
    theta_epi: float | None = Field(
        default=None, description="epicardial helix angle, deg (-90..-60)"
    )
    theta_endo: float | None = Field(default=None, description="endocardial helix angle, deg")


class EPParams(_Strict):
    """Electrophysiology (Table 3 and the protocol); see :class:`~mech2ep.sim.ep.EPConfig`."""

    model: Literal["AP", "FK", "MS", "BOCF"] = "AP"
    protocol: Literal["S1", "S1S2"] = "S1"
    d_iso: float | None = Field(default=None, gt=0, description="mm²/ms (0.2-0.4 S1, 0.1 S1S2)")
    d_ratio: float = Field(default=3.0, ge=1, description="fibre/cross-fibre ratio (2-4)")
    xi_h: float = Field(default=0.0, ge=0, description="heterogeneity strength (0-0.3)")
    p_scar: float = Field(default=0.0, ge=0, le=1, description="scar fraction (0-0.2)")
    stimulus_radius: float = Field(default=3.0, gt=0, description="S1 site radius, mm")
    s2_radius: float = Field(default=20.0, gt=0, description="S2 site radius, mm")
    interval: float | None = Field(default=None, gt=0, description="S1 interval, ms (500-1300)")
    n_s2: int | None = Field(default=None, ge=1, description="S2 sites (default 1 or 2)")
    s2_repeats: int = Field(default=1, ge=1, description="pulses per S2 site, one per window")
    max_restarts: int = Field(default=20, ge=0)
    stimulus_scale: float = Field(default=3.0, gt=0)

    @field_validator("model", "protocol", mode="before")
    @classmethod
    def _upper(cls, value: Any) -> Any:
        return value.upper().replace("-", "") if isinstance(value, str) else value


class MechanicsParams(_Strict):
    """Mechanics (Tables 2 and 3); see :class:`~mech2ep.sim.solid.SolidConfig`."""

    enabled: bool = True
    material: Literal["holzapfel", "goktepe", "wang", "eriksson"] = "goktepe"
    k_a: float = Field(default=1.0, gt=0, description="passive scale (0.8-1.2)")
    k_t: float = Field(default=100.0, ge=0, description="active tension parameter (80-120)")
    young: float = Field(default=10.0, gt=0, description="E, kPa (5-15)")
    poisson: float = Field(default=SolidConfig.poisson, gt=-1, lt=0.5)
    max_bulk_modulus: float | None = Field(
        default=SolidConfig.max_bulk_modulus, gt=0, description="kPa; null: the physical K"
    )
    tension_scale: float = Field(default=SolidConfig.tension_scale, ge=0, description="kPa per k_T")
    viscosity: float = Field(default=SolidConfig.viscosity, ge=0, description="kPa·ms")
    base_stiffness: float = Field(default=SolidConfig.base_stiffness, ge=0, description="kPa/mm")
    base_damping: float | None = Field(default=None, ge=0, description="kPa·ms/mm")
    drag: float = Field(default=SolidConfig.drag, ge=0, description="kPa·ms/mm")
    mass_scaling: float = Field(default=SolidConfig.mass_scaling, gt=0)
    cfl: float = Field(default=SolidConfig.cfl, gt=0, lt=1)
    correction_floor: float = Field(default=SolidConfig.correction_floor, gt=0, le=1)

    @field_validator("material", mode="before")
    @classmethod
    def _lower(cls, value: Any) -> Any:
        return value.lower() if isinstance(value, str) else value


class SimulationConfig(_Strict):
    """One simulation: seed, timing, device and the three parameter groups."""

    seed: int = 0
    duration: float | None = Field(default=None, gt=0, description="ms (2600 S1, 3900 S1S2)")
    dt_save: float = Field(default=20.0, gt=0, description="ms between frames (13-32)")
    device: str = "auto"
    max_wall: float | None = Field(default=None, gt=0, description="stop cleanly after this many s")
    geometry: GeometryParams = Field(default_factory=GeometryParams)
    electrophysiology: EPParams = Field(default_factory=EPParams)
    mechanics: MechanicsParams = Field(default_factory=MechanicsParams)

    def ep_config(self) -> EPConfig:
        """The EP parameters with the protocol's defaults filled in."""
        ep = self.electrophysiology
        return EPConfig(
            model=ep.model,
            protocol=ep.protocol,
            d_iso=DEFAULT_D_ISO[ep.protocol] if ep.d_iso is None else ep.d_iso,
            d_ratio=ep.d_ratio,
            xi_h=ep.xi_h,
            p_scar=ep.p_scar,
            duration=DEFAULT_DURATION[ep.protocol] if self.duration is None else self.duration,
            dt_save=self.dt_save,
            seed=self.seed,
            stimulus_radius=ep.stimulus_radius,
            s2_radius=ep.s2_radius,
            max_restarts=ep.max_restarts,
            stimulus_scale=ep.stimulus_scale,
            interval=ep.interval,
            n_s2=ep.n_s2,
            s2_repeats=ep.s2_repeats,
        )

    def solid_config(self) -> SolidConfig | None:
        """The mechanical parameters, or None for an EP-only run."""
        m = self.mechanics
        if not m.enabled:
            return None
        return SolidConfig(**m.model_dump(exclude={"enabled"}))

    @classmethod
    def from_sources(
        cls, path: Path | None = None, overrides: dict[str, Any] | None = None
    ) -> SimulationConfig:
        """A YAML file (optional) with dotted-key overrides (``"mechanics.k_t": 90``) on top."""
        data: dict[str, Any] = {} if path is None else read_yaml(path)
        for key, value in (overrides or {}).items():
            where = data
            *parents, last = key.split(".")
            for part in parents:
                where = where.setdefault(part, {})
                if not isinstance(where, dict):
                    raise Mech2epError(f"{path}: {part} must be a mapping")
            where[last] = value
        try:
            return cls.model_validate(data)
        except ValidationError as exc:
            loc, message = first_problem(exc)
            source = f"{path}: " if path is not None else ""
            raise Mech2epError(f"{source}{loc}: {message}") from None


def read_yaml(path: Path) -> dict[str, Any]:
    """A YAML mapping from a file, with one-line errors."""
    import yaml

    try:
        data = yaml.safe_load(Path(path).read_text())
    except FileNotFoundError:
        raise Mech2epError(f"{path}: no such configuration file") from None
    except yaml.YAMLError as exc:
        raise Mech2epError(f"{path}: not valid YAML ({str(exc).splitlines()[0]})") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise Mech2epError(f"{path}: the configuration must be a mapping of keys to values")
    return data
