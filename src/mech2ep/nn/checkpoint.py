"""Checkpoints: one file per state, written atomically, the same format for init and training.

A checkpoint is a ``torch.save`` dictionary:

``format``          ``"mech2ep-checkpoint"`` and ``format_version`` 1
``version``         the mech2ep version that wrote it
``model_config``    ``ModelConfig`` as JSON-like dict (network, voxel size, window, features)
``model``           the network's ``state_dict``
``epoch``           epochs completed (0 for an untrained model)
``optimizer``, ``scheduler``, ``scaler``   their ``state_dict`` (``None`` before training)
``rng``             torch, numpy and Python generator states (``None`` before training)
``train_config``    the training configuration as a dict (``None`` before training)
``history``         one dict of metrics per completed epoch
``best``            ``{"epoch", "by", "value"}``: the best epoch so far by validation MAE (by
                    training loss when there is no validation data), or ``None``
``data``            ``{"train_stores", "val_stores", "target_mean"}``: the split the run trained
                    and validated on, and the training targets' mean voltage (the mean
                    predictor every evaluation reports beside the model), or ``None``

Only plain containers, tensors and numbers are stored, so ``load`` uses
``torch.load(weights_only=True)``: a checkpoint cannot run code when opened.

The saved ``model_config`` is read as strictly as a user's configuration (``ModelConfig``
refuses unknown keys). Every checkpoint written so far, the shipped models included, holds only
keys that are fields today (tests/test_pretrained.py validates each shipped model's
``model_config`` and ``train_config``): keys added since are filled by their defaults, so no
migration is needed. A field renamed or removed later must be migrated here, in
:func:`saved_model_config`, by name, rather than by accepting unknown keys.
"""

from __future__ import annotations

import pickle
import warnings
from pathlib import Path
from typing import Any

import torch

from mech2ep import __version__
from mech2ep._atomic import atomic_path
from mech2ep.config import validate
from mech2ep.errors import Mech2epError
from mech2ep.nn.model import Mech2epModel, ModelConfig
from mech2ep.pretrained import resolve

__all__ = ["FORMAT", "load", "read_checkpoint", "save_checkpoint", "saved_model_config"]

FORMAT = "mech2ep-checkpoint"
FORMAT_VERSION = 1


def save_checkpoint(path: str | Path, model: Mech2epModel, **state: Any) -> Path:
    """Write ``model`` and the training ``state`` (keys of the module docstring) atomically."""
    unknown = set(state) - {
        "epoch",
        "optimizer",
        "scheduler",
        "scaler",
        "rng",
        "train_config",
        "history",
        "best",
        "data",
        "calibration",
    }
    if unknown:
        raise ValueError(f"unknown checkpoint entries {sorted(unknown)}")
    payload = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "version": __version__,
        "model_config": model.config.model_dump(mode="json"),
        "model": {k: v.detach().cpu() for k, v in model.state_dict().items()},
        "epoch": 0,
        "optimizer": None,
        "scheduler": None,
        "scaler": None,
        "rng": None,
        "train_config": None,
        "history": [],
        "best": None,
        "data": None,
    }
    payload.update(state)
    path = Path(path)
    with atomic_path(path) as temp:
        torch.save(payload, temp)
    return path


def read_checkpoint(path: str | Path) -> dict[str, Any]:
    """The checkpoint dictionary at ``path`` (or of a shipped model's name, e.g.
    ``"pretrained"``), checked to be a mech2ep checkpoint."""
    path = resolve(path)
    if not path.is_file():
        raise Mech2epError(f"{path}: no such checkpoint file")
    try:
        with warnings.catch_warnings():  # torch warns of a raw pickle's protocol, then fails
            warnings.simplefilter("ignore")
            payload = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as exc:
        if "weights only load failed" not in str(exc).lower():
            raise Mech2epError(f"{path}: not a readable checkpoint ({_first_line(exc)})") from None
        raise Mech2epError(
            f"{path}: not a readable checkpoint: it is not plain weights (it holds pickled "
            "Python objects) and will not be loaded"
        ) from None
    except Exception as exc:  # torch raises several types for a file that is not a checkpoint
        raise Mech2epError(f"{path}: not a readable checkpoint ({_first_line(exc)})") from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise Mech2epError(f"{path}: not a mech2ep checkpoint")
    if payload.get("format_version", 0) > FORMAT_VERSION:
        raise Mech2epError(
            f"{path}: checkpoint format {payload['format_version']} is newer than this mech2ep "
            f"({__version__}) reads"
        )
    return payload


def _first_line(exc: Exception) -> str:
    """An exception's first line, at most 120 characters (its type's name if it has none)."""
    text = str(exc).strip()
    return text.splitlines()[0][:120] if text else type(exc).__name__


def saved_model_config(payload: dict[str, Any], source: str = "checkpoint") -> ModelConfig:
    """The ``ModelConfig`` of a checkpoint dictionary; an unknown or bad key is a one-line
    error naming ``source`` (the file) and the key."""
    return validate(ModelConfig, payload["model_config"], f"{source}: model_config")


def model_from_checkpoint(payload: dict[str, Any], source: str = "checkpoint") -> Mech2epModel:
    """The model held in a checkpoint dictionary (on the CPU, eval mode); ``source`` names
    it in errors."""
    model = Mech2epModel(saved_model_config(payload, source))
    model.load_state_dict(payload["model"])
    model.eval()
    return model


def load(
    path: str | Path, device: str | torch.device = "cpu", backend: str = "sparse"
) -> Mech2epModel:
    """The model of a checkpoint (``model init`` or training) or of a shipped model's name
    (``"pretrained"``), in eval mode on ``device``, running on ``backend`` (``"sparse"`` or
    ``"dense"``: the same function; dense is faster for small networks on the CPU).

    >>> model = load("run/best.pt")                        # doctest: +SKIP
    >>> voltage = model.predict(positions)  # (T, N, 3) mm → (T, N)  # doctest: +SKIP
    """
    model = model_from_checkpoint(read_checkpoint(path), str(path)).to(device)
    model.backend = backend
    return model
