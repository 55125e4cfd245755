"""Ionic models of the electrophysiology simulator: AP, FK, MS and BOCF on flat arrays.

Each model is a frozen dataclass holding a frozen parameter set (the paper's Table 1), with
a NumPy reference step ``react`` (float64) and the same step as a Warp kernel ``react_warp``
(float32, CPU or CUDA). State arrays have shape (n_states, n); row 0 is the excitatory
variable u. Time in ms throughout (AP's dimensionless time is rescaled inside, 12.9 ms per
unit). Equations, parameter values and sources: docs/models.md; time stepping and measured
values: docs/ionic.md. A new model subclasses ``IonicModel``, its name joins
:data:`mech2ep.registry.ModelName` (every configuration, spec and help takes its choices from
there) and it is registered under that name in ``_registry.py`` (docs/architecture.md).
"""

from mech2ep.sim.ionic._base import IonicModel, ModelParams
from mech2ep.sim.ionic._registry import MODELS, get_model
from mech2ep.sim.ionic.aliev_panfilov import AlievPanfilov, APParams
from mech2ep.sim.ionic.bueno_orovio import BOCFParams, BuenoOrovioCherryFenton
from mech2ep.sim.ionic.fenton_karma import FentonKarma, FKParams
from mech2ep.sim.ionic.mitchell_schaeffer import MitchellSchaeffer, MSParams

__all__ = [
    "MODELS",
    "APParams",
    "AlievPanfilov",
    "BOCFParams",
    "BuenoOrovioCherryFenton",
    "FKParams",
    "FentonKarma",
    "IonicModel",
    "MSParams",
    "MitchellSchaeffer",
    "ModelParams",
    "get_model",
]
