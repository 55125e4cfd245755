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

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from pydantic import Field, model_validator

from mech2ep.config import Strict, read_yaml, validate, with_overrides
from mech2ep.sim.ep import (
    DEFAULT_D_ISO,
    DEFAULT_DURATION,
    EPConfig,
    EPParams,
    check_frames_fit,
)
from mech2ep.sim.solid import SolidConfig

__all__ = [
    "DEFAULT_DURATION",
    "DEFAULT_D_ISO",
    "GeometryParams",
    "MechanicsParams",
    "SimulationConfig",
]


class GeometryParams(Strict):
    """The heart: a template and the Table 3 geometry draws (None: drawn from the seed)."""

    heart: Path | None = Field(default=None, description="a heart .vtu instead of generating one")
    template: int = Field(default=1, ge=1, description="template number")
    dp: float = Field(default=2.0, gt=0, allow_inf_nan=False, description="particle spacing, mm")
    n_deform: int | None = Field(default=None, description="FFD control points per axis (8-20)")
    sigma_deform: float | None = Field(
        default=None, description="FFD displacement scale (0.05-0.3)"
    )
    theta_epi: float | None = Field(
        default=None, description="epicardial helix angle, deg (-90..-60)"
    )
    theta_endo: float | None = Field(default=None, description="endocardial helix angle, deg")


class MechanicsParams(SolidConfig):
    """Mechanics (Tables 2 and 3): the solid's configuration and whether to run it."""

    enabled: bool = True


class SimulationConfig(Strict):
    """One simulation: seed, timing, device and the three parameter groups.

    ``duration`` left out takes the protocol's default (2600 ms S1, 3900 ms S1S2).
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

    @model_validator(mode="after")
    def _frames_fit(self) -> SimulationConfig:
        protocol = self.electrophysiology.protocol
        check_frames_fit(self.dt_save, self.duration or DEFAULT_DURATION[protocol])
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
