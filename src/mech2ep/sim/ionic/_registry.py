"""Model lookup by name, with parameter overrides checked against the parameter set.

The names are :data:`mech2ep.registry.MODELS` (the configurations' choices); each is
registered here with its class and parameter set (tests/test_registry.py checks both lists).
"""

from __future__ import annotations

from dataclasses import fields
from typing import Any

from mech2ep.errors import Mech2epError
from mech2ep.registry import MODELS
from mech2ep.sim.ionic._base import IonicModel
from mech2ep.sim.ionic.aliev_panfilov import AlievPanfilov, APParams
from mech2ep.sim.ionic.bueno_orovio import BOCFParams, BuenoOrovioCherryFenton
from mech2ep.sim.ionic.fenton_karma import FentonKarma, FKParams
from mech2ep.sim.ionic.mitchell_schaeffer import MitchellSchaeffer, MSParams

__all__ = ["MODELS", "get_model"]

_REGISTRY: dict[str, tuple[type[IonicModel[Any]], type[Any]]] = {
    "AP": (AlievPanfilov, APParams),
    "FK": (FentonKarma, FKParams),
    "MS": (MitchellSchaeffer, MSParams),
    "BOCF": (BuenoOrovioCherryFenton, BOCFParams),
}


def get_model(name: str, **overrides: float) -> IonicModel[Any]:
    """The ionic model called ``name`` (case-insensitive) with the paper's parameters.

    Parameters
    ----------
    name : one of :data:`~mech2ep.registry.MODELS` ("AP", "FK", "MS", "BOCF").
    **overrides : parameter values replacing the defaults, by field name of the model's
        parameter set (e.g. ``get_model("MS", tau_close=120.0)``); units as documented there.

    Raises
    ------
    Mech2epError
        For an unknown model, an unknown parameter name or an invalid value.
    """
    key = str(name).upper()
    if key not in _REGISTRY:
        raise Mech2epError(f"unknown ionic model {name!r} (choose {', '.join(MODELS)})")
    model_cls, params_cls = _REGISTRY[key]
    known = [f.name for f in fields(params_cls)]
    unknown = sorted(set(overrides) - set(known))
    if unknown:
        raise Mech2epError(
            f"unknown parameter {unknown[0]!r} for ionic model {key} (choose {', '.join(known)})"
        )
    return model_cls(params_cls(**overrides))
