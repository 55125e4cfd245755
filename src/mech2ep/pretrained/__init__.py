"""The shipped model: one checkpoint as package data, found by name; earlier ones by path.

``mech2ep.nn.load("pretrained")`` (or :data:`DEFAULT` by name) loads the default, the one file
of this package; ``mech2ep predict`` and ``mech2ep evaluate`` use it when no ``--model`` is
given. What it was trained on, how, and how well it does is in ``docs/model-card.md``.

The earlier models (:data:`EARLIER`) are not in the wheel: they lie in the repository's
``models/`` folder (``models/README.md``: the data, recipe, scores and spec of each) and load
by path (``--model models/cpu-tiny-7.pt``, ``mech2ep.nn.load("models/cpu-tiny-7.pt")``). Their
names still resolve where this package runs from a checkout that has that folder; elsewhere a
name of one is a one-line error that says where it went.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Final

from mech2ep.errors import Mech2epError

#: The model used when none is named; ``"pretrained"`` is an alias of it.
DEFAULT: Final = "cpu-tiny-8"
#: Name → checkpoint file of this package: the default only.
MODELS: Final = {DEFAULT: f"{DEFAULT}.pt"}
#: The earlier models, oldest first: once package data, now ``models/<name>.pt`` of the
#: repository (kept so that results quoted with them can be reproduced).
EARLIER: Final = (
    "cpu-tiny",
    "cpu-tiny-2",
    "cpu-tiny-3",
    "cpu-tiny-4",
    "cpu-tiny-5",
    "cpu-tiny-6",
    "cpu-tiny-7",
)
#: The repository root when this package runs from a checkout (``src/mech2ep/pretrained``).
_CHECKOUT: Final = Path(__file__).resolve().parents[3]
#: Where the earlier models lie in a checkout.
EARLIER_FOLDER: Final = _CHECKOUT / "models"


def model_path(name: str = DEFAULT) -> Path:
    """The checkpoint file of a model by name: the shipped one (``"pretrained"``: the default)
    or, in a checkout, an earlier one from ``models/``; else a one-line :class:`Mech2epError`."""
    key = DEFAULT if name == "pretrained" else name
    if key in EARLIER:
        return _earlier_path(key)
    if key not in MODELS:
        raise Mech2epError(
            f"{name}: no such shipped model; the package ships {DEFAULT} ('pretrained'), and "
            f"the earlier {EARLIER[0]} … {EARLIER[-1]} load by path (models/ of the repository)"
        )
    path = Path(str(resources.files(__name__) / MODELS[key]))
    if not path.is_file():
        raise Mech2epError(f"{name}: the shipped model file {path.name} is not installed")
    return path


def resolve(name_or_path: str | Path) -> Path:
    """A checkpoint path: a model's name (:func:`model_path`), else the path itself."""
    text = str(name_or_path)
    if text == "pretrained" or text in MODELS or text in EARLIER:
        return model_path(text)
    return Path(name_or_path)


def _earlier_path(name: str) -> Path:
    """``models/<name>.pt`` of the checkout this package runs from, or where it went."""
    path = EARLIER_FOLDER / f"{name}.pt"
    if (_CHECKOUT / "pyproject.toml").is_file() and path.is_file():
        return path
    raise Mech2epError(
        f"{name}: no longer shipped in the package (only {DEFAULT} is); it is models/{name}.pt "
        f"in the mech2ep repository: give that file's path, e.g. --model models/{name}.pt"
    )
