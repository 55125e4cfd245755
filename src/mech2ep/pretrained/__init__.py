"""The shipped models: checkpoints as package data, found by name.

``mech2ep.nn.load("pretrained")`` (or any name in :data:`MODELS`) loads one; ``mech2ep predict``
and ``mech2ep evaluate`` use :data:`DEFAULT` when no ``--model`` is given. What each was trained
on, how, and how well it does is in ``docs/model-card.md``.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from mech2ep.errors import Mech2epError

#: Name → checkpoint file of this package.
MODELS = {
    "cpu-tiny": "cpu-tiny.pt",
    "cpu-tiny-2": "cpu-tiny-2.pt",
    "cpu-tiny-3": "cpu-tiny-3.pt",
    "cpu-tiny-4": "cpu-tiny-4.pt",
    "cpu-tiny-5": "cpu-tiny-5.pt",
    "cpu-tiny-6": "cpu-tiny-6.pt",
    "cpu-tiny-7": "cpu-tiny-7.pt",
    "cpu-tiny-8": "cpu-tiny-8.pt",
}
#: The model used when none is named; ``"pretrained"`` is an alias of it.
DEFAULT = "cpu-tiny-8"


def model_path(name: str = DEFAULT) -> Path:
    """The checkpoint file of a shipped model (``"pretrained"``: the default one)."""
    key = DEFAULT if name == "pretrained" else name
    if key not in MODELS:
        raise Mech2epError(f"{name}: no such shipped model; choose one of {sorted(MODELS)}")
    path = Path(str(resources.files(__name__) / MODELS[key]))
    if not path.is_file():
        raise Mech2epError(f"{name}: the shipped model file {path.name} is not installed")
    return path


def resolve(name_or_path: str | Path) -> Path:
    """A checkpoint path: a shipped model's name (or ``"pretrained"``), else the path itself."""
    text = str(name_or_path)
    if text == "pretrained" or text in MODELS:
        return model_path(text)
    return Path(name_or_path)
