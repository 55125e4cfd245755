"""The electrophysiology's configuration: what a run asks for (:class:`EPParams`), what the EP
solver takes (:class:`EPConfig`) and the diffusivity it simulates (:class:`Diffusivity`).

Units: mm, ms, mm²/ms. Defaults come from :mod:`mech2ep.registry`. The speed calibration
(``calibrate_cv``) is resolved before a solver is built
(:func:`mech2ep.sim.config.simulated_diffusivity`): a solver takes the :class:`Diffusivity`
to simulate as plain numbers and never calls the calibration.
"""

from __future__ import annotations

from typing import Annotated, Any, NamedTuple

from pydantic import Field, field_validator, model_validator

from mech2ep.config import Strict, canonical_name
from mech2ep.registry import (
    DEFAULT_MODEL,
    DEFAULT_PROTOCOL,
    PROTOCOLS,
    S2_RADIUS_MM,
    ModelName,
    ProtocolName,
    default_d_iso,
    default_duration,
)

__all__ = ["Diffusivity", "EPConfig", "EPParams", "Finite", "check_frames_fit"]

#: A float field that refuses inf and NaN.
Finite = Annotated[float, Field(allow_inf_nan=False)]


def _protocol_of(data: dict[str, Any]) -> str:
    """The protocol a raw configuration mapping asks for, for its defaults (the default
    protocol if unknown: the field's own validation then reports a bad name)."""
    key = canonical_name(data.get("protocol", DEFAULT_PROTOCOL))
    return key if key in PROTOCOLS else DEFAULT_PROTOCOL


class EPParams(Strict):
    """The electrophysiology of one simulation (YAML section ``electrophysiology``).

    Units: mm, ms, mm²/ms. Defaults come from :mod:`mech2ep.registry`: ``d_iso`` left out
    (None) takes the protocol's (:func:`~mech2ep.registry.default_d_iso`); the validated value
    is always a number. ``calibrate_cv`` and ``cv_fraction`` left out (None) take the model's
    setting for the protocol and the heart's spacing
    (:func:`~mech2ep.registry.calibration`), which :class:`~mech2ep.sim.config.SimulationConfig`
    fills in from ``geometry.dp``; a solver configuration (:class:`EPConfig`) states them.
    """

    model: ModelName = Field(default=DEFAULT_MODEL, description="ionic model")
    protocol: ProtocolName = Field(default=DEFAULT_PROTOCOL, description="S1 focal, S1S2 reentry")
    d_iso: Finite = Field(default=None, gt=0, description="mm²/ms (0.2-0.4 S1, 0.1 S1S2)")  # type: ignore[assignment]
    d_ratio: Finite = Field(default=3.0, ge=1, description="fibre/cross-fibre ratio (2-4)")
    xi_h: Finite = Field(default=0.0, ge=0, description="heterogeneity strength (0-0.3)")
    p_scar: Finite = Field(default=0.0, ge=0, le=1, description="scar fraction (0-0.2)")
    stimulus_radius: Finite = Field(
        default=3.0, gt=0, description="S1 site radius, mm (at least 2 dp is used)"
    )
    s2_radius: Finite = Field(
        default=S2_RADIUS_MM,
        gt=0,
        description="S2 site radius, mm (large enough for the broken S2 front's ends to curl "
        "into rotors; at least 2 dp)",
    )
    interval: Finite | None = Field(
        default=None, gt=0, description="S1 pacing interval, ms (default drawn from 500-1300)"
    )
    n_s2: int | None = Field(default=None, ge=1, description="S2 sites (default 1 or 2, drawn)")
    s2_repeats: int = Field(default=1, ge=1, description="pulses per S2 site, one per window")
    max_restarts: int = Field(
        default=20,
        ge=0,
        description="fresh draws allowed when a stimulus does not capture or (S1S2) all "
        "excitation ceases early",
    )
    calibrate_cv: bool | None = Field(
        default=None,
        description="scale D_iso and D_ratio so that plane waves at this dp run at (a fraction "
        "of) the continuum model's speed along and across the fibres (sim.calibration; cached); "
        "default by model, protocol and dp (mech2ep.registry.calibration)",
    )
    cv_fraction: Finite | None = Field(
        default=None,
        gt=0,
        le=1,
        description="with calibrate_cv, the target speed as a fraction of the continuum "
        "model's along and across (its speed at cv_fraction² × D: the cable's speed scales as "
        "√D); default the model's measured fraction where it is calibrated by default, else 1",
    )
    stimulus_scale: Finite = Field(
        default=3.0,
        gt=0,
        description="pulse charge over the model's single-cell threshold pulse (amplitude and "
        "duration each × √scale), so that a small site still excites while diffusion drains it",
    )

    @field_validator("model", "protocol", mode="before")
    @classmethod
    def _upper(cls, value: Any) -> Any:
        return canonical_name(value)

    @model_validator(mode="before")
    @classmethod
    def _protocol_defaults(cls, data: Any) -> Any:
        if isinstance(data, dict) and data.get("d_iso") is None:
            data = {**data, "d_iso": default_d_iso(_protocol_of(data))}
        return data

    @model_validator(mode="after")
    def _fraction_needs_calibration(self) -> EPParams:
        if self.cv_fraction not in (None, 1.0) and self.calibrate_cv is False:
            raise ValueError(
                f"cv_fraction {self.cv_fraction:g} is a target for the speed calibration; "
                "set calibrate_cv too (--calibrate-cv)"
            )
        return self


class EPConfig(EPParams):
    """What the EP solver takes: :class:`EPParams` and the run's timing and seed.

    ``duration`` left out takes the protocol's default
    (:func:`~mech2ep.registry.default_duration`). The solver does not know which spacing a
    default speed calibration is for, so ``calibrate_cv`` and ``cv_fraction`` are stated here:
    :meth:`SimulationConfig.ep_config <mech2ep.sim.config.SimulationConfig.ep_config>` passes
    the resolved ones, and a configuration built by hand (a slab, a verification case) runs the
    raw diffusivity unless it asks for calibration. A calibrated run's diffusivity is computed
    from them before the solver is built (:func:`mech2ep.sim.config.simulated_diffusivity`)
    and given to it.
    """

    calibrate_cv: bool = Field(
        default=False,
        description="scale D_iso and D_ratio to (a fraction of) the continuum speed at this dp",
    )
    cv_fraction: Finite = Field(
        default=1.0, gt=0, le=1, description="with calibrate_cv, the target speed's fraction"
    )
    duration: Finite = Field(default=None, gt=0, description="simulated time, ms")  # type: ignore[assignment]
    dt_save: Finite = Field(default=20.0, gt=0, description="ms between saved frames (13-32)")
    seed: int = Field(default=0, description="seed of every random choice of the run")
    dt_max: Finite | None = Field(
        default=None,
        gt=0,
        description="cap on the time step, ms (convergence studies fix it across dp)",
    )

    @model_validator(mode="before")
    @classmethod
    def _default_duration(cls, data: Any) -> Any:
        if isinstance(data, dict) and data.get("duration") is None:
            data = {**data, "duration": default_duration(_protocol_of(data))}
        return data

    @model_validator(mode="after")
    def _frames_fit(self) -> EPConfig:
        check_frames_fit(self.dt_save, self.duration)
        return self


def check_frames_fit(dt_save: float, duration: float) -> None:
    """A ValueError if a run of ``duration`` ms would save fewer than two frames."""
    if dt_save > duration:
        raise ValueError(
            f"dt_save {dt_save:g} ms is longer than the duration {duration:g} ms, so the run "
            "would save one frame; use a shorter dt_save (paper: 13-32 ms) or a longer duration"
        )


class Diffusivity(NamedTuple):
    """The diffusivity a run simulates: the configured one, or calibrated (``calibrate_cv``).

    Attributes
    ----------
    d_iso : cross-fibre diffusivity, mm²/ms
    d_ratio : fibre over cross-fibre diffusivity (≥ 1)
    """

    d_iso: float
    d_ratio: float
