"""The one registry of names and defaults that every entry point takes.

``mech2ep simulate`` (its flags and their help), the YAML configuration
(:class:`~mech2ep.sim.config.SimulationConfig`), the dataset spec
(:class:`~mech2ep.data.spec.DatasetSpec`), training and prediction all read their choices and
defaults here, so that they cannot disagree. Plain Python only: the CLI imports it for its help
texts before any work.

**Names**, each listed once; the implementations are registered under them
(tests/test_registry.py checks that they match):

- :data:`MODELS`: the ionic models (classes in ``sim/ionic/_registry.py``);
- :data:`PROTOCOLS`: S1 focal pacing, S1S2 reentry induction (``sim/protocols.py``);
- :data:`MATERIALS`: the passive parameter sets of Table 2 (``sim/material.py``);
- :data:`NETWORK_SIZES`: the named ResUNet sizes (``nn/network.py``);
- :data:`SIMULATORS`: the forward models that write stores (``data/simulator.py``: ``sph`` in
  ``sim/simulator.py``, ``fem`` in ``fem/simulator.py``);
- :data:`WINDOW`: frames per sample, and :data:`FEATURES` = 3 (WINDOW − 1) displacement values
  per point (the network's input channels).

Pydantic fields take the ``Literal`` types (:data:`ModelName`, ...); the tuples are their
arguments, so a name is written once.

**Defaults** of one simulation, one constant or function each (units mm, ms, mm²/ms; the
evidence behind each is in docs/decisions.md, "One registry of defaults (issue 31.1)"):
:data:`DEFAULT_MODEL`, :data:`DEFAULT_PROTOCOL`, :data:`DEFAULT_MATERIAL`,
:data:`DEFAULT_DP`, :func:`default_duration`, :func:`default_d_iso` (the middle of
:data:`D_ISO_RANGE`), :data:`S2_RADIUS_MM`, and the speed calibration by model, protocol and
spacing, :func:`default_cv_fraction` (resolved with what a user gave by :func:`calibration`).
"""

from __future__ import annotations

from typing import Literal, get_args

__all__ = [
    "CALIBRATION_BY_SPACING",
    "DEFAULT_DP",
    "DEFAULT_MATERIAL",
    "DEFAULT_MODEL",
    "DEFAULT_PROTOCOL",
    "DEFAULT_SIMULATOR",
    "DEFAULT_SIZE",
    "DURATION_MS",
    "D_ISO",
    "D_ISO_RANGE",
    "FEATURES",
    "MATERIALS",
    "MODELS",
    "NETWORK_SIZES",
    "PROTOCOLS",
    "S2_RADIUS_MM",
    "SIMULATORS",
    "WINDOW",
    "MaterialName",
    "ModelName",
    "NetworkSize",
    "ProtocolName",
    "SimulatorName",
    "calibration",
    "calibration_table",
    "choices",
    "default_cv_fraction",
    "default_d_iso",
    "default_duration",
]

# ---- names ---------------------------------------------------------------------------------
ModelName = Literal["AP", "FK", "MS", "BOCF"]
ProtocolName = Literal["S1", "S1S2"]
MaterialName = Literal["holzapfel", "goktepe", "wang", "eriksson"]
NetworkSize = Literal["tiny", "small", "paper"]
SimulatorName = Literal["sph", "fem"]

#: Ionic models: Aliev–Panfilov, Fenton–Karma, Mitchell–Schaeffer, Bueno-Orovio–Cherry–Fenton.
MODELS: tuple[ModelName, ...] = get_args(ModelName)
#: Stimulation protocols: focal pacing, and one S1 beat with S2 pulses that induce reentry.
PROTOCOLS: tuple[ProtocolName, ...] = get_args(ProtocolName)
#: Passive Holzapfel–Ogden parameter sets of Table 2.
MATERIALS: tuple[MaterialName, ...] = get_args(MaterialName)
#: Named network sizes (``tiny`` for CPUs and tests, ``paper``: 27.2 million parameters).
NETWORK_SIZES: tuple[NetworkSize, ...] = get_args(NetworkSize)
#: Simulators: total-Lagrangian SPH electromechanics (``mech2ep.sim``), finite-element
#: electromechanics (``mech2ep.fem``, for out-of-distribution tests).
SIMULATORS: tuple[SimulatorName, ...] = get_args(SimulatorName)

#: Frames per sample window: 6 consecutive frames give 5 displacement fields (the paper's).
WINDOW = 6
#: Displacement values per point of a window: 3 components × (WINDOW − 1) fields.
FEATURES = 3 * (WINDOW - 1)

# ---- defaults of one simulation ------------------------------------------------------------
DEFAULT_MODEL: ModelName = "AP"
DEFAULT_PROTOCOL: ProtocolName = "S1"
DEFAULT_MATERIAL: MaterialName = "goktepe"
DEFAULT_SIZE: NetworkSize = "tiny"
DEFAULT_SIMULATOR: SimulatorName = "sph"
#: Particle spacing, mm (the paper's).
DEFAULT_DP = 2.0
#: Simulated time per protocol, ms (Table 3).
DURATION_MS: dict[ProtocolName, float] = {"S1": 2600.0, "S1S2": 3900.0}
#: Cross-fibre diffusivity per protocol, [low, high] mm²/ms (Table 3; datasets draw from it).
D_ISO_RANGE: dict[ProtocolName, tuple[float, float]] = {"S1": (0.2, 0.4), "S1S2": (0.1, 0.1)}
#: A single run's cross-fibre diffusivity per protocol, mm²/ms: the middle of its range.
D_ISO: dict[ProtocolName, float] = {"S1": 0.3, "S1S2": 0.1}
#: S2 site radius, mm: a site this large makes the broken S2 front longer than the wavelength
#: across the fibres, so its ends curl into rotors (AP calibrated at dp 3: 10 of 10 alive at
#: 40 mm, 1 of 10 at 20 mm; docs/electrophysiology.md, "Reentry in hearts").
S2_RADIUS_MM = 40.0
#: Which models' diffusivities are calibrated, per protocol, to which fraction of the continuum
#: speed, per band of spacing: ``(smallest dp in mm, {protocol: {model: fraction}})``, coarse
#: first. Measured in hearts (docs/decisions.md, "Reentry datasets: the spec names the
#: calibrated models" and "FK's reentry default depends on the spacing"): S1S2 at dp 3 AP and
#: MS at the continuum speed, BOCF at 35 % of it, FK raw; below 2.5 mm FK at 25 %. Focal runs
#: stay raw (every shipped model trained on raw focal data).
CALIBRATION_BY_SPACING: tuple[tuple[float, dict[ProtocolName, dict[ModelName, float]]], ...] = (
    (2.5, {"S1": {}, "S1S2": {"AP": 1.0, "MS": 1.0, "BOCF": 0.35}}),
    (0.0, {"S1": {}, "S1S2": {"AP": 1.0, "MS": 1.0, "BOCF": 0.35, "FK": 0.25}}),
)


def choices(names: tuple[str, ...], last: str = "or") -> str:
    """Names for a help text or an error: ``"AP, FK, MS or BOCF"``."""
    return names[0] if len(names) == 1 else f"{', '.join(names[:-1])} {last} {names[-1]}"


def default_duration(protocol: str) -> float:
    """The simulated time of a protocol, ms (S1 2600, S1S2 3900)."""
    return DURATION_MS[_protocol(protocol)]


def default_d_iso(protocol: str) -> float:
    """The cross-fibre diffusivity of a protocol, mm²/ms: the middle of its Table 3 range
    (:data:`D_ISO`: S1 0.3 of 0.2-0.4, S1S2 0.1)."""
    return D_ISO[_protocol(protocol)]


def calibration_table(dp: float) -> dict[ProtocolName, dict[ModelName, float]]:
    """``{protocol: {model: fraction}}`` of the models calibrated by default at spacing
    ``dp`` (mm): the dataset spec's ``electrophysiology.calibrate_cv`` default."""
    if not dp > 0:
        raise ValueError(f"dp {dp:g}: must be > 0")
    for smallest, setting in CALIBRATION_BY_SPACING:
        if dp >= smallest:
            return {protocol: dict(models) for protocol, models in setting.items()}
    raise AssertionError("CALIBRATION_BY_SPACING ends at dp 0")  # pragma: no cover


def default_cv_fraction(model: str, protocol: str, dp: float) -> float | None:
    """The fraction of the continuum speed a model's waves are calibrated to by default at
    spacing ``dp`` (mm), or None: the raw diffusivity (``calibrate_cv`` off)."""
    calibrated = calibration_table(dp)[_protocol(protocol)]
    return next((f for name, f in calibrated.items() if name == model), None)


def calibration(
    model: str,
    protocol: str,
    dp: float,
    calibrate_cv: bool | None = None,
    cv_fraction: float | None = None,
) -> tuple[bool, float]:
    """``(calibrate_cv, cv_fraction)`` of a run: what was given, the rest by default.

    ``calibrate_cv`` left out (None) takes :func:`default_cv_fraction`'s choice; a
    ``cv_fraction`` left out is the default fraction where the model is calibrated by default,
    else 1 (the continuum speed). A fraction given without calibration is returned as given,
    for the configuration to refuse.
    """
    fraction = default_cv_fraction(model, protocol, dp)
    calibrate = fraction is not None if calibrate_cv is None else bool(calibrate_cv)
    if cv_fraction is not None:
        return calibrate, float(cv_fraction)
    return calibrate, fraction if calibrate and fraction is not None else 1.0


def _protocol(name: str) -> ProtocolName:
    key = name.upper().replace("-", "").replace("_", "")
    if key not in PROTOCOLS:
        raise ValueError(f"protocol {name!r}: choose {choices(PROTOCOLS)}")
    return key
