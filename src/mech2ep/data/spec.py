"""The parameter space of a dataset (paper Table 3) and the draw of each simulation.

A :class:`DatasetSpec` is loaded from YAML (``mech2ep dataset build --spec SPEC.yaml``);
unknown keys are errors; the default reproduces Table 3 of the paper with our 10 templates
(the paper used 13). Numerical ranges are ``[low, high]`` pairs drawn uniformly; a pair with
``low == high`` fixes the value. Units: mm, ms, kPa, mm²/ms, degrees.

The design is balanced: index ``i`` gets the ``i mod 8``-th (model, protocol) combination,
so 1,000 simulations give 125 per ionic model and protocol as in the paper. Everything else
is drawn by :func:`draw` from ``numpy.random.default_rng([dataset_seed, index])``, so one
simulation's :class:`~mech2ep.data.scenario.Scenario` depends on (spec, dataset seed, index)
alone — not on ``n``, the order of execution or the other simulations. The spec's
``simulator`` (:mod:`mech2ep.data.simulator`, ``sph`` by default) turns each scenario into its
own configuration.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import yaml
from pydantic import Field, field_validator, model_validator

from mech2ep.config import Strict, canonical_name, read_yaml, validate
from mech2ep.data.scenario import DOTTED, Scenario
from mech2ep.data.simulator import get_simulator, simulator_names
from mech2ep.errors import Mech2epError
from mech2ep.registry import (
    D_ISO_RANGE,
    DEFAULT_DP,
    DEFAULT_SIMULATOR,
    DURATION_MS,
    MATERIALS,
    MODELS,
    PROTOCOLS,
    S2_RADIUS_MM,
    calibration_table,
    choices,
)
from mech2ep.registry import MaterialName as Material
from mech2ep.registry import ModelName as Model
from mech2ep.registry import ProtocolName as Protocol

Pair = tuple[float, float]


def _ordered(value: tuple[float, float]) -> tuple[float, float]:
    if value[0] > value[1]:
        raise ValueError(f"a range is [low, high] with low <= high, got {list(value)}")
    return value


class GeometrySpace(Strict):
    """Table 3, geometry generation."""

    templates: tuple[int, ...] = Field(
        default=tuple(range(1, 11)), min_length=1, description="template numbers to draw from"
    )
    n_deform: tuple[int, int] = Field(default=(8, 20), description="FFD lattice size (inclusive)")
    sigma_deform: Pair = Field(default=(0.05, 0.3), description="FFD displacement scale")
    theta_epi: Pair = Field(default=(-90.0, -60.0), description="epicardial helix angle, deg")
    theta_span: Pair = Field(default=(80.0, 120.0), description="θ_endo − θ_epi, deg")
    shapes: tuple[str, ...] = Field(
        default=(),
        description="non-heart shape families drawn instead of a template (geometry/shapes.py: "
        "blob), in a fraction shape_fraction of the simulations",
    )
    shape_fraction: float = Field(
        default=0.0, ge=0.0, le=1.0, description="fraction of simulations on a drawn shape"
    )

    @field_validator("shapes")
    @classmethod
    def _known_shapes(cls, value: tuple[str, ...]) -> tuple[str, ...]:
        if not value:
            return value
        from mech2ep.geometry.shapes import RANDOM_SHAPES

        bad = [s for s in value if s not in RANDOM_SHAPES]
        if bad:
            raise ValueError(f"shapes {bad}: random shape families are {list(RANDOM_SHAPES)}")
        return value

    @model_validator(mode="after")
    def _shapes_for_fraction(self) -> GeometrySpace:
        if self.shape_fraction > 0 and not self.shapes:
            raise ValueError("shape_fraction > 0 needs shapes (e.g. [blob])")
        return self

    @field_validator("templates")
    @classmethod
    def _known(cls, value: tuple[int, ...]) -> tuple[int, ...]:
        from mech2ep.geometry.templates import TEMPLATES

        bad = [t for t in value if not 1 <= t <= len(TEMPLATES)]
        if bad:
            raise ValueError(f"templates {bad}: there are templates 1 to {len(TEMPLATES)}")
        return value

    @field_validator("n_deform", "sigma_deform", "theta_epi", "theta_span")
    @classmethod
    def _range(cls, value: Any) -> Any:
        return _ordered(value)


#: What a spec written before those fields existed meant (no calibration, the simulator's
#: 20 mm S2 site): its dataset keeps reading, hashing and extending as it was built.
LEGACY_CALIBRATE_CV: dict[Protocol, dict[Model, float]] = {}
LEGACY_S2_RADIUS = 20.0
#: The most simulations one dataset holds. Before the first task starts, a build draws every
#: configuration and checks every store (about 0.5 ms and 2 kB each: a minute and 0.2 GB
#: at this bound) and Dask holds a future for each; a larger set is several datasets (seeds).
MAX_SIMULATIONS = 100_000


def check_count(n: int, what: str = "n") -> int:
    """``n`` if it is a dataset size a build can hold (1 to :data:`MAX_SIMULATIONS`)."""
    if n < 1:
        raise Mech2epError(f"{what} {n}: must be at least 1")
    if n > MAX_SIMULATIONS:
        raise Mech2epError(
            f"{what} {n}: at most {MAX_SIMULATIONS:,} simulations per dataset (a build draws "
            "every configuration before the first task); split it into datasets with other seeds"
        )
    return n


class EPSpace(Strict):
    """Table 3, electrophysiology. ``d_iso`` is a range per protocol.

    Defaults from :mod:`mech2ep.registry`, as ``simulate`` takes them; ``calibrate_cv`` left
    out (None) is the registry's for the spec's ``dp``, filled in by :class:`DatasetSpec`.
    """

    models: tuple[Model, ...] = Field(default=MODELS, min_length=1)
    protocols: tuple[Protocol, ...] = Field(default=PROTOCOLS, min_length=1)
    d_iso: dict[Protocol, Pair] = Field(
        default_factory=lambda: dict(D_ISO_RANGE), description="mm²/ms per protocol"
    )
    d_ratio: Pair = Field(default=(2.0, 4.0), description="fibre/cross-fibre diffusivity ratio")
    xi_h: Pair = Field(default=(0.0, 0.3), description="heterogeneity strength")
    p_scar: Pair = Field(default=(0.0, 0.2), description="scar fraction (used when scar: true)")
    calibrate_cv: dict[Protocol, dict[Model, Annotated[float, Field(gt=0, le=1)]]] | None = Field(
        default=None,
        description="per protocol, the models whose diffusivities are scaled so that waves "
        "run at a fraction of the continuum speed at dp (electrophysiology.calibrate_cv and "
        "cv_fraction): {model: fraction}, or a list of models for fraction 1; a protocol "
        "left out calibrates none. Left out of a dataset spec: the default for its dp "
        "(mech2ep.registry.calibration_table)",
    )
    s2_radius: float = Field(
        default=S2_RADIUS_MM, gt=0, description="S2 site radius of S1S2 draws, mm"
    )

    @field_validator("models", "protocols", mode="before")
    @classmethod
    def _upper(cls, value: Any) -> Any:
        if isinstance(value, list | tuple):
            return [canonical_name(v) for v in value]
        return value

    @field_validator("calibrate_cv", mode="before")
    @classmethod
    def _calibrated_models(cls, value: Any) -> Any:
        if not isinstance(value, dict):
            return value
        out = {}
        for protocol, models in value.items():
            if isinstance(models, list | tuple):
                models = {m: 1.0 for m in models}
            out[canonical_name(protocol)] = (
                {canonical_name(m): f for m, f in models.items()}
                if isinstance(models, dict)
                else models
            )
        return out

    @field_validator("d_ratio", "xi_h", "p_scar")
    @classmethod
    def _range(cls, value: Any) -> Any:
        return _ordered(value)

    @field_validator("d_iso", mode="before")
    @classmethod
    def _per_protocol(cls, value: Any) -> Any:
        if isinstance(value, dict):
            out = {}
            for key, pair in value.items():
                out[canonical_name(key)] = (pair, pair) if isinstance(pair, int | float) else pair
            return out
        return value

    @model_validator(mode="after")
    def _every_protocol(self) -> EPSpace:
        for protocol, pair in self.d_iso.items():
            if pair[0] > pair[1]:
                raise ValueError(
                    f"d_iso.{protocol}: a range is [low, high] with low <= high, got {list(pair)}"
                )
        missing = [p for p in self.protocols if p not in self.d_iso]
        if missing:
            raise ValueError(f"d_iso has no range for protocol {', '.join(missing)}")
        return self


class MechanicsSpace(Strict):
    """Table 3, mechanics (the passive parameter sets of Table 2)."""

    enabled: bool = True
    materials: tuple[Material, ...] = Field(default=MATERIALS, min_length=1)
    k_a: Pair = Field(default=(0.8, 1.2), description="passive stiffness scale")
    k_t: Pair = Field(default=(80.0, 120.0), description="active tension parameter k_T, kPa")
    young: Pair = Field(default=(5.0, 15.0), description="Young's modulus E, kPa")
    drag: Pair | None = Field(
        default=None,
        description="drag of the surroundings c_d, kPa·ms/mm², drawn log-uniformly (not in "
        "Table 3; None: the simulator's own, SPH 0.3). Less drag makes the motion less local: "
        "docs/generalisation.md, section 1",
    )

    @field_validator("materials", mode="before")
    @classmethod
    def _lower(cls, value: Any) -> Any:
        if isinstance(value, list | tuple):
            return [v.lower() if isinstance(v, str) else v for v in value]
        return value

    @field_validator("k_a", "k_t", "young")
    @classmethod
    def _range(cls, value: Any) -> Any:
        return _ordered(value)

    @field_validator("drag")
    @classmethod
    def _positive_range(cls, value: Any) -> Any:
        if value is not None and not 0 < value[0]:
            raise ValueError(f"a log-uniform range needs low > 0, got {list(value)}")
        return value if value is None else _ordered(value)


class DatasetSpec(Strict):
    """A dataset: its size, the Table 3 ranges and the fixed settings of every simulation.

    ``fixed`` holds dotted keys applied after the draws: a Table 3 parameter's
    (:data:`~mech2ep.data.scenario.DOTTED`, ``electrophysiology.d_iso``) replaces the drawn
    value, any other is a setting of the simulator's configuration
    (:class:`~mech2ep.sim.config.SimulationConfig`'s ``{"mechanics.mass_scaling": 50}`` for
    SPH) and goes to the scenario's ``settings``. ``simulator`` names the simulator
    (:func:`~mech2ep.data.simulator.get_simulator`) that runs every scenario.
    """

    n: int = Field(default=1000, ge=1, description="simulations in the dataset")
    simulator: str = Field(
        default=DEFAULT_SIMULATOR, description="the simulator of every simulation (sph)"
    )
    scar: bool = Field(default=False, description="draw scars (p_scar); false: no scar")
    dp: float = Field(default=DEFAULT_DP, gt=0, description="particle spacing, mm")
    dt_save: Pair = Field(default=(13.0, 32.0), description="ms between saved frames")
    duration: dict[Protocol, float] = Field(
        default_factory=lambda: dict(DURATION_MS),
        description="simulated ms per protocol",
    )
    geometry: GeometrySpace = Field(default_factory=GeometrySpace)
    electrophysiology: EPSpace = Field(default_factory=EPSpace)
    mechanics: MechanicsSpace = Field(default_factory=MechanicsSpace)
    fixed: dict[str, Any] = Field(default_factory=dict)

    @field_validator("n")
    @classmethod
    def _bounded(cls, value: int) -> int:
        try:
            return check_count(value)
        except Mech2epError as exc:
            raise ValueError(str(exc).removeprefix(f"n {value}: ")) from None

    @field_validator("simulator")
    @classmethod
    def _known_simulator(cls, value: str) -> str:
        if value not in simulator_names():
            raise ValueError(f"{value!r}: choose {choices(simulator_names())}")
        return value

    @model_validator(mode="before")
    @classmethod
    def _calibration_for_spacing(cls, data: Any) -> Any:
        """A spec that leaves ``electrophysiology.calibrate_cv`` out gets the default of its
        spacing (:func:`mech2ep.registry.calibration_table`): its fixed heart file's, where
        ``fixed`` names one that reads, else its ``dp``."""
        if not isinstance(data, dict):
            return data
        dp = data.get("dp", cls.model_fields["dp"].default)
        if not isinstance(dp, int | float) or isinstance(dp, bool) or dp <= 0:
            return data  # the field's own validation names the problem
        fixed = data.get("fixed")
        heart = fixed.get(DOTTED["heart"]) if isinstance(fixed, dict) else None
        ep_given = data.get("electrophysiology")
        if isinstance(heart, str | Path) and not _states_calibration(ep_given):
            dp = _heart_spacing(heart) or dp
        ep = data.get("electrophysiology")
        if ep is None:
            ep = {}
        if isinstance(ep, dict) and ep.get("calibrate_cv") is None:
            ep = {**ep, "calibrate_cv": calibration_table(dp)}
        elif isinstance(ep, EPSpace) and ep.calibrate_cv is None:
            ep = ep.model_copy(update={"calibrate_cv": calibration_table(dp)})
        return {**data, "electrophysiology": ep}

    @field_validator("dt_save")
    @classmethod
    def _range(cls, value: Any) -> Any:
        if value[0] <= 0:
            raise ValueError("dt_save must be positive")
        return _ordered(value)

    @field_validator("duration", mode="before")
    @classmethod
    def _protocol_keys(cls, value: Any) -> Any:
        if isinstance(value, dict):
            return {canonical_name(k): v for k, v in value.items()}
        return value

    @model_validator(mode="after")
    def _complete(self) -> DatasetSpec:
        missing = [p for p in self.electrophysiology.protocols if p not in self.duration]
        if missing:
            raise ValueError(f"duration has no value for protocol {', '.join(missing)}")
        configure(self, draw(self, 0, 0))  # a fixed key the simulator refuses fails at load
        return self

    @property
    def combinations(self) -> list[tuple[str, str]]:
        """The (model, protocol) pairs of the balanced design, in index order."""
        return [
            (m, p) for m in self.electrophysiology.models for p in self.electrophysiology.protocols
        ]


def draw(spec: DatasetSpec, dataset_seed: int, index: int) -> Scenario:
    """The scenario of simulation ``index``: a function of (spec, seed, index) alone.

    The draws happen in a fixed order whatever the spec says (a fixed or unused parameter
    still consumes its draw), so changing one range leaves the other parameters unchanged.
    The spec's ``fixed`` keys replace drawn values, or become the scenario's ``settings``
    (:class:`DatasetSpec`). An error names the dotted key.
    """
    if index < 0:
        raise Mech2epError(f"index {index}: must be >= 0")
    rng = np.random.default_rng([int(dataset_seed), int(index)])
    g, ep, m = spec.geometry, spec.electrophysiology, spec.mechanics
    combos = spec.combinations
    model, protocol = combos[index % len(combos)]

    def uniform(pair: Pair) -> float:
        return float(rng.uniform(pair[0], pair[1]))

    seed = int(rng.integers(0, 2**31 - 1))
    template = g.templates[int(rng.integers(len(g.templates)))]
    n_deform = int(rng.integers(g.n_deform[0], g.n_deform[1] + 1))
    sigma_deform = uniform(g.sigma_deform)
    theta_epi = uniform(g.theta_epi)
    theta_endo = theta_epi + uniform(g.theta_span)
    d_iso = uniform(ep.d_iso[protocol])  # type: ignore[index]
    d_ratio = uniform(ep.d_ratio)
    xi_h = uniform(ep.xi_h)
    p_scar = uniform(ep.p_scar)
    material = m.materials[int(rng.integers(len(m.materials)))]
    calibrated: dict[str, float] = dict((ep.calibrate_cv or {}).get(protocol, {}))  # type: ignore[call-overload]
    k_a = uniform(m.k_a)
    k_t = uniform(m.k_t)
    young = uniform(m.young)
    dt_save = uniform(spec.dt_save)
    shape = None
    if g.shape_fraction > 0:  # drawn last: a spec without shapes draws as it always did
        on_shape = float(rng.random()) < g.shape_fraction
        family = g.shapes[int(rng.integers(len(g.shapes)))]
        shape = family if on_shape else None
    drag = None
    if m.drag is not None:  # drawn after the shape: a spec without drag draws as it did
        drag = float(np.exp(rng.uniform(np.log(m.drag[0]), np.log(m.drag[1]))))
    values: dict[str, Any] = {
        "seed": seed,
        "duration": spec.duration[protocol],  # type: ignore[index]
        "dt_save": dt_save,
        "geometry.template": template,
        **({"geometry.shape": shape} if shape is not None else {}),
        "geometry.dp": spec.dp,
        "geometry.n_deform": n_deform,
        "geometry.sigma_deform": sigma_deform,
        "geometry.theta_epi": theta_epi,
        "geometry.theta_endo": theta_endo,
        "electrophysiology.model": model,
        "electrophysiology.protocol": protocol,
        "electrophysiology.d_iso": d_iso,
        "electrophysiology.d_ratio": d_ratio,
        "electrophysiology.xi_h": xi_h,
        "electrophysiology.p_scar": p_scar if spec.scar else 0.0,
        "electrophysiology.calibrate_cv": model in calibrated,
        "electrophysiology.cv_fraction": calibrated.get(model, 1.0),
        **({"electrophysiology.s2_radius": ep.s2_radius} if protocol == "S1S2" else {}),
        "mechanics.enabled": m.enabled,
        "mechanics.material": material,
        "mechanics.k_a": k_a,
        "mechanics.k_t": k_t,
        "mechanics.young": young,
        **({"mechanics.drag": drag} if drag is not None else {}),
        **spec.fixed,
    }
    if (
        not values["electrophysiology.calibrate_cv"]
        and "electrophysiology.cv_fraction" not in spec.fixed
    ):
        values["electrophysiology.cv_fraction"] = 1.0  # fixed: {calibrate_cv: false} wins
    fields = {name: values.pop(key) for name, key in DOTTED.items() if key in values}
    return validate(Scenario, {**fields, "settings": values}, "dataset spec", DOTTED)


def configure(spec: DatasetSpec, scenario: Scenario, *, device: str | None = None) -> Any:
    """The spec's simulator's configuration of a drawn scenario (``device``: None, the spec's
    fixed one or ``auto``); an error is one line naming the dotted key."""
    try:
        return get_simulator(spec.simulator).configure(scenario, device=device)
    except Mech2epError as exc:
        raise Mech2epError(f"dataset spec: {exc}") from None


def spec_hash(spec: DatasetSpec) -> str:
    """sha256 of the spec's canonical JSON, ``n`` left out (a draw does not depend on n).

    ``electrophysiology.calibrate_cv`` enters as what it does to the spec's own (model,
    protocol) pairs, ``s2_radius`` only where S1S2 is drawn and ``simulator`` only where it
    is not the default; each is left out where it acts as its legacy value, so a dataset
    built before those fields existed keeps its recorded hash.
    """
    data = spec.model_dump(mode="json", exclude={"n"})
    ep = data["electrophysiology"]
    calibrated = {
        protocol: {
            m: f for m, f in ep["calibrate_cv"].get(protocol, {}).items() if m in ep["models"]
        }
        for protocol in ep["protocols"]
    }
    calibrated = {p: models for p, models in calibrated.items() if models}
    if calibrated:
        ep["calibrate_cv"] = calibrated
    else:
        del ep["calibrate_cv"]
    if "S1S2" not in ep["protocols"] or ep["s2_radius"] == LEGACY_S2_RADIUS:
        del ep["s2_radius"]
    if data["simulator"] == DEFAULT_SIMULATOR:
        del data["simulator"]  # a spec from before simulators were named keeps its hash
    if not data["geometry"]["shape_fraction"] and not data["geometry"]["shapes"]:
        del data["geometry"]["shapes"], data["geometry"]["shape_fraction"]  # likewise
    if data["mechanics"]["drag"] is None:
        del data["mechanics"]["drag"]  # likewise
    text = json.dumps(data, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def spec_to_yaml(spec: DatasetSpec) -> str:
    """The spec as YAML (ranges as ``[low, high]`` lists), loadable by :func:`load_spec`."""
    return yaml.safe_dump(spec.model_dump(mode="json"), sort_keys=False, default_flow_style=None)


def parse_spec(data: dict[str, Any], source: str = "dataset spec") -> DatasetSpec:
    """A spec from a mapping, with a one-line error naming the first bad key."""
    return validate(DatasetSpec, data, source)


def parse_recorded_spec(data: dict[str, Any], source: str) -> DatasetSpec:
    """A dataset's own ``spec.yaml``: as :func:`parse_spec`, except that a spec written before
    ``calibrate_cv`` and ``s2_radius`` existed reads with the legacy values it was built with
    (:data:`LEGACY_CALIBRATE_CV`, :data:`LEGACY_S2_RADIUS`), not today's defaults."""
    if isinstance(data, dict):
        ep = data.get("electrophysiology")
        ep = dict(ep) if isinstance(ep, dict) else {} if ep is None else ep
        if isinstance(ep, dict):
            ep.setdefault("calibrate_cv", dict(LEGACY_CALIBRATE_CV))
            ep.setdefault("s2_radius", LEGACY_S2_RADIUS)
            data = {**data, "electrophysiology": ep}
    return parse_spec(data, source)


def _states_calibration(ep: Any) -> bool:
    """Whether a raw ``electrophysiology`` section states ``calibrate_cv``."""
    if isinstance(ep, EPSpace):
        return ep.calibrate_cv is not None
    return isinstance(ep, dict) and ep.get("calibrate_cv") is not None


def _heart_spacing(path: str | Path) -> float | None:
    """The particle spacing of a heart file, mm, or None where it does not read (the build
    then refuses it in one line, :meth:`~mech2ep.sim.simulator.SPHSimulator.check`)."""
    from mech2ep.geometry import load_heart

    try:
        return float(load_heart(path).dp)
    except Exception:  # pyvista and VTK raise what they like; the build names the problem
        return None


def load_spec(path: str | Path) -> DatasetSpec:
    """A spec from a YAML file (every key optional; the defaults are Table 3)."""
    return parse_spec(read_yaml(Path(path)), str(path))
