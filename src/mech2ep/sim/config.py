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

Every default comes from :mod:`mech2ep.registry`, the one the dataset spec takes too: a key left
out here means what it means in a dataset's draw. The speed calibration's
(``electrophysiology.calibrate_cv`` and ``cv_fraction``) depends on the model, the protocol and
``geometry.dp`` and is filled in when the configuration is validated, so a validated
configuration (and the store that records it) states the values it ran with; the diffusivity
it asks for is computed before a solver is built (:func:`simulated_diffusivity`).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from pydantic import (
    BaseModel,
    Field,
    TypeAdapter,
    ValidationError,
    field_validator,
    model_validator,
)

from mech2ep.config import Strict, canonical_name, read_yaml, validate, with_overrides
from mech2ep.registry import (
    DEFAULT_DP,
    DEFAULT_MODEL,
    DEFAULT_PROTOCOL,
    MODELS,
    PROTOCOLS,
    calibration,
    default_duration,
)
from mech2ep.sim.calibration import calibrated_diffusivity
from mech2ep.sim.ep_config import Diffusivity, EPConfig, EPParams, check_frames_fit
from mech2ep.sim.solid import SolidConfig

__all__ = [
    "GeometryParams",
    "MechanicsParams",
    "SimulationConfig",
    "resolve_calibration",
    "simulated_diffusivity",
]


class GeometryParams(Strict):
    """The heart: a template and the Table 3 geometry draws (None: drawn from the seed)."""

    heart: Path | None = Field(default=None, description="a heart .vtu instead of generating one")
    shape: str | None = Field(
        default=None,
        description="a shape that is not a heart instead of a template: teapot, ring, "
        "bent-tube, or blob (a random shell drawn from the seed; geometry/shapes.py)",
    )
    template: int = Field(default=1, ge=1, description="template number")
    dp: float = Field(
        default=DEFAULT_DP, gt=0, allow_inf_nan=False, description="particle spacing, mm"
    )
    n_deform: int | None = Field(default=None, description="FFD control points per axis (8-20)")
    sigma_deform: float | None = Field(
        default=None, description="FFD displacement scale (0.05-0.3)"
    )
    theta_epi: float | None = Field(
        default=None, description="epicardial helix angle, deg (-90..-60)"
    )
    theta_endo: float | None = Field(default=None, description="endocardial helix angle, deg")

    @field_validator("shape")
    @classmethod
    def _known_shape(cls, value: str | None) -> str | None:
        if value is None:
            return value
        from mech2ep.geometry.shapes import shape_names

        if value not in shape_names():
            raise ValueError(f"{value!r}: choose {', '.join(shape_names())}")
        return value


class MechanicsParams(SolidConfig):
    """Mechanics (Tables 2 and 3): the solid's configuration and whether to run it."""

    enabled: bool = True


class SimulationConfig(Strict):
    """One simulation: seed, timing, device and the three parameter groups.

    ``duration`` left out takes the protocol's default (2600 ms S1, 3900 ms S1S2); the
    speed calibration left out takes the model's for the protocol and ``geometry.dp``
    (:func:`resolve_calibration`).
    """

    seed: int = 0
    duration: float | None = Field(
        default=None, gt=0, allow_inf_nan=False, description="ms (2600 S1, 3900 S1S2)"
    )
    dt_save: float = Field(
        default=20.0, gt=0, allow_inf_nan=False, description="ms between frames (13-32)"
    )
    device: str = "auto"
    max_wall: float | None = Field(default=None, gt=0, description="stop cleanly after this many s")
    geometry: GeometryParams = Field(default_factory=GeometryParams)
    electrophysiology: EPParams = Field(default_factory=EPParams)
    mechanics: MechanicsParams = Field(default_factory=MechanicsParams)

    @model_validator(mode="before")
    @classmethod
    def _calibration_for_spacing(cls, data: Any) -> Any:
        return resolve_calibration(data) if isinstance(data, dict) else data

    @model_validator(mode="after")
    def _frames_fit(self) -> SimulationConfig:
        protocol = self.electrophysiology.protocol
        check_frames_fit(self.dt_save, self.duration or default_duration(protocol))
        return self

    def ep_config(self) -> EPConfig:
        """What the EP solver takes: the ``electrophysiology`` section with the run's timing
        and seed (the same fields, defaults and checks)."""
        return EPConfig.model_validate(
            {
                **self.electrophysiology.model_dump(),
                "duration": self.duration,
                "dt_save": self.dt_save,
                "seed": self.seed,
            }
        )

    def solid_config(self) -> SolidConfig | None:
        """What the solid takes, or None for an EP-only run."""
        m = self.mechanics
        return SolidConfig.model_validate(m.model_dump(exclude={"enabled"})) if m.enabled else None

    @classmethod
    def from_sources(
        cls,
        path: str | Path | None = None,
        overrides: Mapping[str, Any] | None = None,
        flags: Mapping[str, str] | None = None,
    ) -> SimulationConfig:
        """A YAML file (optional) with dotted-key overrides (``"mechanics.k_t": 90``) on top.

        An error names the file and the key's YAML path, or the flag in ``flags`` (dotted key
        → command-line flag) for keys the user gave on the command line.
        """
        data = {} if path is None else read_yaml(path)
        merged = with_overrides(data, overrides or {})
        return validate(cls, merged, None if path is None else str(path), flags)


def simulated_diffusivity(config: EPConfig, dp: float) -> Diffusivity:
    """The diffusivity a solver at spacing ``dp`` (mm) simulates for ``config``: its
    ``d_iso`` (mm²/ms) and ``d_ratio``, or, with ``calibrate_cv``, those whose plane waves at
    ``dp`` run at ``cv_fraction`` of the continuum speed (the continuum's at cv_fraction² ×
    D_iso, :func:`~mech2ep.sim.calibration.calibrated_diffusivity`: the shipped table, else a
    search, cached). Resolved before the solver is built, which takes plain numbers."""
    if not config.calibrate_cv:
        return Diffusivity(config.d_iso, config.d_ratio)
    d_iso = config.cv_fraction**2 * config.d_iso
    return Diffusivity(*calibrated_diffusivity(config.model, dp, d_iso, config.d_ratio))


def resolve_calibration(data: dict[str, Any]) -> dict[str, Any]:
    """A raw configuration mapping with ``electrophysiology.calibrate_cv`` and ``cv_fraction``
    filled in where left out (:func:`mech2ep.registry.calibration` for its model, protocol and
    ``geometry.dp``). A mapping whose values the fields will refuse passes unchanged, for
    their validation to name the key."""
    ep = data.get("electrophysiology")
    given = _mapping({} if ep is None else ep)
    geometry = _mapping(data.get("geometry") or {})
    if given is None or geometry is None:
        return data
    model = canonical_name(given.get("model", DEFAULT_MODEL))
    protocol = canonical_name(given.get("protocol", DEFAULT_PROTOCOL))
    dp = _coerce(_FLOAT, geometry.get("dp", DEFAULT_DP))
    calibrate = _coerce(_BOOL, given.get("calibrate_cv"))
    fraction = given.get("cv_fraction")
    known = model in MODELS and protocol in PROTOCOLS and dp is not None and dp > 0
    if not known or (calibrate is None and given.get("calibrate_cv") is not None):
        return data
    calibrate, default_fraction = calibration(model, protocol, dp, calibrate)
    update = {
        "calibrate_cv": calibrate,
        "cv_fraction": default_fraction if fraction is None else fraction,
    }
    return {**data, "electrophysiology": {**given, **update}}


_BOOL, _FLOAT = TypeAdapter(bool), TypeAdapter(float)


def _coerce(adapter: TypeAdapter[Any], value: Any) -> Any:
    """``value`` as the field will read it, or None (left out, or a value it will refuse)."""
    if value is None:
        return None
    try:
        return adapter.validate_python(value)
    except ValidationError:
        return None


def _mapping(value: Any) -> dict[str, Any] | None:
    """A section as a mapping of what was given (a validated model's set fields), or None."""
    if isinstance(value, BaseModel):
        return value.model_dump(include=value.model_fields_set)
    return value if isinstance(value, dict) else None
