"""Calibrating a model's uncertainty on held-out data: one scale factor on its σ (issue 35).

A gaussian-head model's σ comes from its log-variance output, fitted by the negative
log-likelihood on the training data, where it is optimistic (the network fits its training
windows better than unseen ones). :func:`fit_std_scale` finds the factor s that makes the
``level`` interval μ ± z·s·σ cover exactly ``level`` of the points of held-out predictions
(validation data, never the test data); :func:`calibrated_checkpoint` writes the checkpoint
with it (``ModelConfig.std_scale``), so every later prediction's ``voltage_std`` carries it.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mech2ep.analysis.calibration import coverage, std_scale
from mech2ep.data.observation import Observation
from mech2ep.errors import Mech2epError

__all__ = ["calibrated_checkpoint", "fit_std_scale", "store_cases"]


def store_cases(stores: Sequence[str | Path]) -> list[tuple[Observation, NDArray[Any]]]:
    """Each store's full motion and its true voltage: the cases of :func:`fit_std_scale`."""
    from mech2ep.data.store import open_store

    cases = []
    for where in stores:
        store = open_store(where)
        if not store.has_positions:
            raise Mech2epError(f"{where}: the store has no deformed positions to predict from")
        seen = Observation(store.positions(), np.asarray(store.time))
        cases.append((seen, store.voltage().astype(np.float32)))
    return cases


def fit_std_scale(
    model: Any, cases: Sequence[tuple[Observation, NDArray[Any]]], level: float = 0.9
) -> dict[str, float]:
    """The factor on ``model``'s current σ that covers ``level`` of the pooled points of
    ``cases`` ((observation, truth (T, N)) pairs), with the coverage before and after."""
    if not cases:
        raise Mech2epError("no stores to calibrate on")
    means, sigmas, truths = [], [], []
    for seen, truth in cases:
        mean, std = model.predict_uncertainty(seen)
        keep = np.isfinite(mean).all(axis=1)
        means.append(mean[keep].ravel())
        sigmas.append(std[keep].ravel())
        truths.append(np.asarray(truth)[keep].ravel())
    m, s, y = (np.concatenate(a) for a in (means, sigmas, truths))
    scale = std_scale(y, m, s, level)
    return {
        "level": level,
        "scale": scale,
        "coverage_before": coverage(y, m, s, level),
        "coverage_after": coverage(y, m, s * scale, level),
        "points": float(len(y)),
    }


def calibrated_checkpoint(
    checkpoint: str | Path,
    stores: Sequence[str | Path],
    out: str | Path,
    *,
    level: float = 0.9,
    cases: Sequence[tuple[Observation, NDArray[Any]]] | None = None,
) -> dict[str, Any]:
    """Write ``out``: ``checkpoint`` with its σ scaled to cover ``level`` of ``stores``'
    points (or of ``cases``, when given; ``stores`` then only names them). Returns the fit."""
    from mech2ep.nn.checkpoint import model_from_checkpoint, read_checkpoint, save_checkpoint

    if not 0 < level < 1:
        raise Mech2epError(f"--level {level}: need 0 < level < 1")
    payload = read_checkpoint(checkpoint)
    model = model_from_checkpoint(payload, str(checkpoint))
    model.backend = "dense"
    if not model.has_uncertainty:
        raise Mech2epError(
            f"{checkpoint}: the model predicts no uncertainty (its head is "
            f"{model.network.head_kind.name}); train it with the gaussian_nll loss"
        )
    fit = fit_std_scale(model, store_cases(stores) if cases is None else cases, level)
    old = model.config.std_scale
    model.config = model.config.model_copy(update={"std_scale": old * fit["scale"]})
    keep = ("epoch", "train_config", "history", "best", "data")
    record = {**fit, "stores": [str(s) for s in stores], "std_scale": old * fit["scale"]}
    save_checkpoint(out, model, **{k: payload[k] for k in keep if k in payload},
                    calibration=record)  # fmt: skip
    return record
