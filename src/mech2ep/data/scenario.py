"""What a dataset draws for one simulation: a :class:`Scenario`, the same for every simulator.

A scenario holds the parameters of paper Table 3 (the heart's template, shape deformation and
fibre angles, the ionic model and protocol, diffusivities, heterogeneity and scar, the
passive material and its scales, active tension, timing) under their names in
:mod:`mech2ep.registry`, and nothing of how a simulator discretises them. A simulator
(:class:`~mech2ep.data.simulator.Simulator`) turns it into its own configuration; the
store records it (the ``scenario`` attribute, :mod:`mech2ep.data.schema`), so readers learn
what was simulated without knowing by whom.

Each field also has a dotted name (:data:`DOTTED`), the one manifest rows, the dataset
spec's ``fixed`` keys and the stores written before the schema use
(``electrophysiology.d_iso``); they are the SPH configuration's own keys, so a dataset
built before scenarios existed reads the same. Units: mm, ms, mm²/ms, kPa, degrees.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Annotated, Any

from pydantic import Field, field_validator, model_validator

from mech2ep.config import Strict, canonical_name
from mech2ep.registry import (
    DEFAULT_DP,
    DEFAULT_MATERIAL,
    DEFAULT_MODEL,
    DEFAULT_PROTOCOL,
    PROTOCOLS,
    MaterialName,
    ModelName,
    ProtocolName,
    calibration,
    default_d_iso,
    default_duration,
)

__all__ = ["DOTTED", "Scenario"]

Finite = Annotated[float, Field(allow_inf_nan=False)]

#: Each field's dotted name (manifest rows, the spec's ``fixed`` keys, stores of schema 1), in
#: the order a dataset draws them.
DOTTED: dict[str, str] = {
    "seed": "seed",
    "duration": "duration",
    "dt_save": "dt_save",
    "template": "geometry.template",
    "heart": "geometry.heart",
    "shape": "geometry.shape",
    "dp": "geometry.dp",
    "n_deform": "geometry.n_deform",
    "sigma_deform": "geometry.sigma_deform",
    "theta_epi": "geometry.theta_epi",
    "theta_endo": "geometry.theta_endo",
    "model": "electrophysiology.model",
    "protocol": "electrophysiology.protocol",
    "d_iso": "electrophysiology.d_iso",
    "d_ratio": "electrophysiology.d_ratio",
    "xi_h": "electrophysiology.xi_h",
    "p_scar": "electrophysiology.p_scar",
    "calibrate_cv": "electrophysiology.calibrate_cv",
    "cv_fraction": "electrophysiology.cv_fraction",
    "s2_radius": "electrophysiology.s2_radius",
    "mechanics": "mechanics.enabled",
    "material": "mechanics.material",
    "k_a": "mechanics.k_a",
    "k_t": "mechanics.k_t",
    "young": "mechanics.young",
}


class Scenario(Strict):
    """One simulation's Table 3 parameters (frozen; unknown keys refused).

    Left out, a value takes the registry's default (:mod:`mech2ep.registry`): ``duration``
    and ``d_iso`` the protocol's, ``calibrate_cv`` and ``cv_fraction`` the model's for the
    protocol and ``dp``, so a validated scenario states every value but the geometry's
    draws (``n_deform``, ``sigma_deform``, ``theta_epi``, ``theta_endo``: None is drawn from
    the seed by the heart's generator). ``settings`` holds a simulator's own settings by the
    dotted keys of its configuration (a dataset spec's ``fixed`` keys that name no field
    here, e.g. ``mechanics.mass_scaling``), applied after the scenario's values.
    """

    seed: int = Field(default=0, description="seed of the heart and of every random choice")
    duration: Finite = Field(default=None, gt=0, description="simulated time, ms")  # type: ignore[assignment]
    dt_save: Finite = Field(default=20.0, gt=0, description="ms between saved frames (13-32)")
    template: int = Field(default=1, ge=1, description="heart template number")
    heart: str | None = Field(default=None, description="a heart file instead of a template")
    shape: str | None = Field(
        default=None, description="a non-heart shape instead of a template (geometry/shapes.py)"
    )
    dp: Finite = Field(default=DEFAULT_DP, gt=0, description="particle or node spacing, mm")
    n_deform: int | None = Field(default=None, description="FFD lattice size (8-20)")
    sigma_deform: Finite | None = Field(default=None, description="FFD displacement scale")
    theta_epi: Finite | None = Field(default=None, description="epicardial helix angle, deg")
    theta_endo: Finite | None = Field(default=None, description="endocardial helix angle, deg")
    model: ModelName = Field(default=DEFAULT_MODEL, description="ionic model")
    protocol: ProtocolName = Field(default=DEFAULT_PROTOCOL, description="S1 focal, S1S2 reentry")
    d_iso: Finite = Field(default=None, gt=0, description="cross-fibre diffusivity, mm²/ms")  # type: ignore[assignment]
    d_ratio: Finite = Field(default=3.0, ge=1, description="fibre/cross-fibre ratio (2-4)")
    xi_h: Finite = Field(default=0.0, ge=0, description="heterogeneity strength (0-0.3)")
    p_scar: Finite = Field(default=0.0, ge=0, le=1, description="scar fraction (0-0.2)")
    calibrate_cv: bool = Field(default=None, description="waves at a set fraction of the speed")  # type: ignore[assignment]
    cv_fraction: Finite = Field(default=None, gt=0, le=1, description="that fraction")  # type: ignore[assignment]
    s2_radius: Finite | None = Field(default=None, gt=0, description="S2 site radius, mm")
    mechanics: bool = Field(default=True, description="whether the heart moves")
    material: MaterialName = Field(default=DEFAULT_MATERIAL, description="Table 2 passive set")
    k_a: Finite = Field(default=1.0, gt=0, description="passive stiffness scale (0.8-1.2)")
    k_t: Finite = Field(default=100.0, ge=0, description="active tension k_T, kPa (80-120)")
    young: Finite = Field(default=10.0, gt=0, description="Young's modulus E, kPa (5-15)")
    settings: dict[str, Any] = Field(
        default_factory=dict, description="the simulator's own settings, by dotted key"
    )

    @field_validator("model", "protocol", mode="before")
    @classmethod
    def _upper(cls, value: Any) -> Any:
        return canonical_name(value)

    @field_validator("material", mode="before")
    @classmethod
    def _lower(cls, value: Any) -> Any:
        return value.lower() if isinstance(value, str) else value

    @model_validator(mode="before")
    @classmethod
    def _registry_defaults(cls, data: Any) -> Any:
        """Fill what was left out from the registry (a value given stays as given)."""
        if not isinstance(data, dict):
            return data
        protocol = canonical_name(data.get("protocol", DEFAULT_PROTOCOL))
        model = canonical_name(data.get("model", DEFAULT_MODEL))
        dp = data.get("dp", DEFAULT_DP)
        if protocol not in PROTOCOLS:
            return data  # the field names the bad protocol
        filled = dict(data)
        if filled.get("duration") is None:
            filled["duration"] = default_duration(protocol)
        if filled.get("d_iso") is None:
            filled["d_iso"] = default_d_iso(protocol)
        number = isinstance(dp, int | float) and not isinstance(dp, bool) and dp > 0
        given = filled.get("calibrate_cv")
        if number and (given is None or isinstance(given, bool)):
            calibrate, fraction = calibration(
                model, protocol, float(dp), given, filled.get("cv_fraction")
            )
            filled["calibrate_cv"], filled["cv_fraction"] = calibrate, fraction
        return filled

    def dotted(self) -> dict[str, Any]:
        """The values by dotted name (:data:`DOTTED`), in draw order; None left out, and
        ``settings`` too (they are the simulator's, see :meth:`dotted_with_settings`)."""
        values = self.model_dump(mode="json", exclude={"settings"})
        return {DOTTED[name]: values[name] for name in DOTTED if values[name] is not None}

    def dotted_with_settings(self) -> dict[str, Any]:
        """:meth:`dotted`, then ``settings`` (which win): a simulator's overrides in order."""
        return {**self.dotted(), **self.settings}

    @classmethod
    def dotted_fields(cls, flat: Mapping[str, Any]) -> dict[str, Any]:
        """The fields found in a flat record by dotted name (a manifest row's parameters, a
        schema-1 store's configuration), by field name; the others left out."""
        return {name: flat[key] for name, key in DOTTED.items() if key in flat}
