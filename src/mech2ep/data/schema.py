"""The store's attribute schema: what a store says about itself, declared once and versioned.

Every simulator writes it (:func:`simulation_attrs`, by way of
:func:`~mech2ep.data.simulation.simulate_to_store`), ``mech2ep predict`` writes the prediction
kind, and every reader (``evaluate``, ``dataset info``, ``predict``) reads a store's
attributes through :func:`read_attrs`, a validated :class:`StoreAttrs` view, instead of
guessing from one simulator's configuration keys.

Versions (the ``schema`` attribute):

- **2** (:data:`SCHEMA_VERSION`): :data:`ATTRIBUTES`; the required ones of the store's
  ``kind`` are checked when the store is written and when it is read.
- **1**: stores written before the schema (no ``schema`` attribute). Their Table 3
  parameters are read from the SPH configuration's dotted keys
  (:data:`~mech2ep.data.scenario.DOTTED`); nothing is required.

A simulator may add attributes of its own (SPH records ``heterogeneity``, ``diffusivity``,
...); readers rely only on the declared ones. Units: mm, ms, s.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from mech2ep import __version__
from mech2ep.config import flatten, validate
from mech2ep.data.scenario import DOTTED, Scenario
from mech2ep.errors import Mech2epError

__all__ = [
    "ATTRIBUTES",
    "DESCRIBING",
    "KINDS",
    "SCHEMA_VERSION",
    "Attribute",
    "StoreAttrs",
    "check_attrs",
    "read_attrs",
    "row_parameters",
    "row_scenario",
    "simulation_attrs",
]

#: The version this package writes; a reader takes this one and every older one.
SCHEMA_VERSION = 2
#: What a store holds: a simulation, or a prediction (``frames/voltage_pred``) of one.
KINDS = ("simulation", "prediction")


@dataclass(frozen=True)
class Attribute:
    """One declared attribute: its JSON type, unit, and the kinds of store that require it."""

    name: str
    type: str  #: "int", "number", "str", "bool", "object", "list", "any"
    unit: str  #: "" where it has none
    required: tuple[str, ...]  #: the kinds that must hold it (the others may)
    meaning: str


_BOTH, _SIM, _PRED, _NONE = KINDS, ("simulation",), ("prediction",), ()

#: The attributes of schema 2. Stores may hold more (a simulator's own provenance).
ATTRIBUTES: tuple[Attribute, ...] = (
    Attribute("schema", "int", "", _BOTH, "version of this table (2)"),
    Attribute("kind", "str", "", _PRED, "simulation (left out) or prediction"),
    Attribute("version", "str", "", _BOTH, "mech2ep version that wrote the store"),
    Attribute("status", "str", "", _BOTH, "complete (written last, with the store renamed)"),
    Attribute("wall_s", "number", "s", _NONE, "time taken to write the store"),
    Attribute("particles", "int", "", _BOTH, "N, points of every frame"),
    Attribute("simulator", "str", "", _SIM, "registry name of the simulator: sph, fem"),
    Attribute("scenario", "object", "", _SIM, "the Table 3 parameters (data.scenario.Scenario)"),
    Attribute("config", "object", "", _SIM, "the simulator's own full configuration"),
    Attribute("seed", "int", "", _SIM, "seed of every random choice of the run"),
    Attribute("dp_mm", "number", "mm", _SIM, "particle or node spacing"),
    Attribute("heart", "object", "", _NONE, "provenance of the heart or mesh"),
    Attribute("dt_ms", "number", "ms", _NONE, "electrophysiology time step"),
    Attribute("restarts", "int", "", _NONE, "fresh attempts before the one kept"),
    Attribute("steps", "int", "", _NONE, "time steps of the kept attempt"),
    Attribute("stimuli", "object", "ms", _NONE, "the stimuli applied, with their times"),
    Attribute("simulation_wall_s", "number", "s", _NONE, "wall time of the simulation"),
    Attribute("backend", "object", "", _NONE, "device of each part (ep, mechanics)"),
    Attribute("model", "str", "", _PRED, "the checkpoint that predicted"),
    Attribute("model_config", "object", "", _NONE, "its ModelConfig"),
    Attribute("model_epoch", "any", "", _NONE, "its epoch"),
    Attribute("input", "str", "", _NONE, "what was read as the motion"),
    Attribute("ground_truth", "bool", "", _PRED, "whether frames/voltage is the truth"),
    Attribute("time_is_frame_index", "bool", "", _NONE, "frames/time counts frames, not ms"),
    Attribute("input_attrs", "object", "", _NONE, "the input store's other attributes"),
    Attribute("mae", "number", "", _NONE, "mean |voltage_pred − voltage| over predicted frames"),
    Attribute("predict_wall_s", "number", "s", _NONE, "wall time of the prediction"),
    Attribute("alignment", "object", "", _NONE, "the pose the motion was predicted in (data.pose)"),
)
#: What a prediction store copies from its input store: what the input simulated.
DESCRIBING = ("simulator", "scenario", "config", "seed")


@dataclass(frozen=True)
class StoreAttrs:
    """The validated attributes of a store, whatever wrote it and when.

    ``parameters`` holds the Table 3 parameters by :class:`~mech2ep.data.scenario.Scenario`
    field name (``model``, ``d_iso``, ``dp``, ...), None where the store does not say.
    """

    schema: int
    kind: str
    simulator: str | None
    version: str | None
    seed: int | None
    particles: int | None
    dp: float | None  #: mm, the recorded spacing (None: not recorded)
    ground_truth: bool | None
    parameters: Mapping[str, Any] = field(default_factory=dict)

    @property
    def model(self) -> str | None:
        """The ionic model (AP, FK, MS, BOCF) or None."""
        return self.parameters.get("model")

    @property
    def protocol(self) -> str | None:
        """The protocol (S1, S1S2) or None."""
        return self.parameters.get("protocol")

    @property
    def scar_fraction(self) -> float | None:
        """The scar fraction p_scar in [0, 1], or None."""
        value = self.parameters.get("p_scar")
        return None if value is None else float(value)

    @property
    def scar(self) -> bool:
        """Whether the simulation had a scar (p_scar > 0)."""
        return bool((self.scar_fraction or 0) > 0)

    @property
    def dt_save(self) -> float | None:
        """ms between saved frames, or None."""
        value = self.parameters.get("dt_save")
        return None if value is None else float(value)


def simulation_attrs(
    simulator: str,
    scenario: Scenario,
    config: Mapping[str, Any],
    seed: int,
    provenance: Mapping[str, Any],
) -> dict[str, Any]:
    """The attributes a simulator's store starts with (``status`` and ``wall_s`` come when
    it is finished): the schema's, its configuration and the run's ``provenance``."""
    return {
        "schema": SCHEMA_VERSION,
        "simulator": simulator,
        "scenario": scenario.model_dump(mode="json", exclude={"settings"}),
        "config": dict(config),
        "seed": int(seed),
        "version": __version__,
        **provenance,
    }


def check_attrs(attrs: Mapping[str, Any], where: str = "store") -> None:
    """Refuse, in one line, attributes of schema 2 that lack a required attribute of their
    kind or hold a declared one of the wrong type (None counts as absent)."""
    kind = attrs.get("kind", "simulation")
    if kind not in KINDS:
        raise Mech2epError(f"{where}: attribute kind {kind!r}: a store is one of {KINDS}")
    for attribute in ATTRIBUTES:
        value = attrs.get(attribute.name)
        if value is None:
            if kind in attribute.required:
                raise Mech2epError(
                    f"{where}: attribute {attribute.name} missing ({attribute.meaning}; "
                    f"required in a {kind} store of schema {attrs.get('schema')})"
                )
            continue
        if not _is(attribute.type, value):
            raise Mech2epError(
                f"{where}: attribute {attribute.name} = {value!r:.40}: not of type {attribute.type}"
            )
    scenario = attrs.get("scenario")
    if isinstance(scenario, Mapping):
        validate(Scenario, scenario, f"{where}: attribute scenario")


def read_attrs(attrs: Mapping[str, Any], where: str = "store") -> StoreAttrs:
    """A store's attributes as a validated :class:`StoreAttrs`: schema 2 checked
    (:func:`check_attrs`), schema 1 read from its old layout; a newer schema refused."""
    version = attrs.get("schema", 1)
    if not _is("int", version) or version < 1:
        raise Mech2epError(f"{where}: attribute schema = {version!r}: not a schema version")
    if version > SCHEMA_VERSION:
        raise Mech2epError(
            f"{where}: written with store schema {version}, newer than this mech2ep reads "
            f"(up to {SCHEMA_VERSION}); upgrade mech2ep"
        )
    if version >= 2:
        check_attrs(attrs, where)
        scenario = attrs.get("scenario")
        parameters = _parameters(scenario) if isinstance(scenario, Mapping) else _unknown()
        simulator = attrs.get("simulator")
    else:
        config = attrs.get("config")
        flat = flatten(config) if isinstance(config, Mapping) else {}
        parameters = {**_unknown(), **Scenario.dotted_fields(flat)}
        simulator = "sph" if DOTTED["model"] in flat else None
    dp, seed, particles = attrs.get("dp_mm"), attrs.get("seed"), attrs.get("particles")
    truth, written_by = attrs.get("ground_truth"), attrs.get("version")
    return StoreAttrs(
        schema=int(version),
        kind=str(attrs.get("kind", "simulation")),
        simulator=None if simulator is None else str(simulator),
        version=None if written_by is None else str(written_by),
        seed=int(seed) if isinstance(seed, int) and not isinstance(seed, bool) else None,
        particles=int(particles) if isinstance(particles, int) else None,
        dp=float(dp)
        if isinstance(dp, int | float) and not isinstance(dp, bool) and dp > 0
        else None,
        ground_truth=truth if isinstance(truth, bool) else None,
        parameters=parameters,
    )


def row_parameters(
    config: Mapping[str, Any], scenario: Mapping[str, Any] | None = None
) -> dict[str, Any]:
    """A manifest row's ``parameters``: the simulator's configuration as dotted keys, then any
    Table 3 parameter of ``scenario`` (field names) that it does not name (none for SPH,
    whose keys are the dotted names)."""
    flat = flatten(config)
    for name, value in (scenario or {}).items():
        if name in DOTTED and value is not None:
            flat.setdefault(DOTTED[name], value)
    return flat


def row_scenario(row: Mapping[str, Any]) -> dict[str, Any]:
    """A manifest row's Table 3 parameters by field name (None where it names none)."""
    parameters = row.get("parameters")
    flat = parameters if isinstance(parameters, Mapping) else {}
    return {**_unknown(), **Scenario.dotted_fields(flat)}


def _unknown() -> dict[str, Any]:
    return dict.fromkeys(DOTTED)


def _parameters(scenario: Mapping[str, Any]) -> dict[str, Any]:
    return {**_unknown(), **{k: v for k, v in scenario.items() if k in DOTTED}}


def _is(kind: str, value: Any) -> bool:
    """Whether a JSON value is of a declared type (bool is not a number here)."""
    if kind == "any":
        return True
    if isinstance(value, bool):
        return kind == "bool"
    checks: dict[str, type | tuple[type, ...]] = {
        "int": int,
        "number": (int, float),
        "str": str,
        "bool": bool,
        "object": Mapping,
        "list": (list, tuple),
    }
    return isinstance(value, checks[kind])
