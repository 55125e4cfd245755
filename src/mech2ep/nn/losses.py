"""Training losses by name, and the validation metrics computed beside them.

A :class:`Loss` scores the prediction of one head (:mod:`mech2ep.nn.heads`) against the
target voltage per point: ``mse`` (the paper's; the ``sigmoid`` head) and ``gaussian_nll``
(the negative log-likelihood of the target under the ``gaussian`` head's mean and variance,
for an uncertainty estimate). Training minimises its ``mean``; validation sums its ``total``
with the absolute errors (:class:`ValidationSums`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, get_args

import torch

from mech2ep.nn.heads import Head

__all__ = ["LOSSES", "Loss", "LossName", "ValidationSums", "get_loss"]

#: The losses' names, as a training configuration accepts them (the keys of :data:`LOSSES`).
LossName = Literal["mse", "gaussian_nll"]


@dataclass(frozen=True)
class Loss:
    """One training loss.

    Attributes
    ----------
    name : its name in :data:`LOSSES` and in ``TrainConfig.loss``
    head : the name of the head whose prediction it scores (the network is built with it)
    mean : (prediction, target (ΣN,)) → the loss averaged over the points, a scalar tensor
        (what training minimises)
    total : (prediction, target) → the loss summed over the points (validation sums it over
        batches and divides by the points)
    """

    name: str
    head: str
    mean: Callable[[torch.Tensor, torch.Tensor], torch.Tensor]
    total: Callable[[torch.Tensor, torch.Tensor], torch.Tensor]


def _mse(prediction: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    return torch.nn.functional.mse_loss(prediction, target)


def _squared_errors(prediction: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    err = prediction - target
    return (err * err).sum()


def _gaussian_nll(
    prediction: torch.Tensor, target: torch.Tensor, reduction: str = "mean"
) -> torch.Tensor:
    """½ (log σ² + (t − μ)² / σ²) per point (σ² at least 1e-6), from (ΣN, 2) [μ, log σ²]."""
    variance = prediction[:, 1].exp()
    return torch.nn.functional.gaussian_nll_loss(
        prediction[:, 0], target, variance, reduction=reduction
    )


def _gaussian_nll_total(prediction: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    return _gaussian_nll(prediction, target, reduction="sum")


#: Every loss by name.
LOSSES: dict[str, Loss] = {
    "mse": Loss("mse", "sigmoid", _mse, _squared_errors),
    "gaussian_nll": Loss("gaussian_nll", "gaussian", _gaussian_nll, _gaussian_nll_total),
}
assert set(LOSSES) == set(get_args(LossName))


def get_loss(name: str) -> Loss:
    """The loss called ``name``, or a ValueError naming the choices."""
    try:
        return LOSSES[name]
    except KeyError:
        raise ValueError(f"unknown loss {name!r}: use one of {sorted(LOSSES)}") from None


@dataclass
class ValidationSums:
    """Sums over a process's validation batches, reduced into the epoch's metrics.

    Attributes
    ----------
    loss : the loss summed over the points (:attr:`Loss.total`)
    absolute : Σ |voltage − target| (normalised voltage)
    baseline : Σ |target − training mean|: the error of always predicting the mean
    count : points
    """

    loss: float = 0.0
    absolute: float = 0.0
    baseline: float = 0.0
    count: float = 0.0

    def add(
        self,
        prediction: torch.Tensor,
        target: torch.Tensor,
        loss: Loss,
        head: Head,
        target_mean: float,
    ) -> None:
        """One batch: the ``head``'s ``prediction`` and the ``target`` voltage (ΣN,)."""
        err = head.voltage(prediction) - target
        self.loss += float(loss.total(prediction, target))
        self.absolute += float(err.abs().sum())
        self.baseline += float((target - target_mean).abs().sum())
        self.count += len(err)

    def totals(self) -> list[float]:
        """The four sums, in field order (to be summed over processes)."""
        return [self.loss, self.absolute, self.baseline, self.count]

    def metrics(self) -> dict[str, float]:
        """``val_loss`` (the loss per point), ``val_mae`` and ``val_mae_mean`` (the MAE of
        always predicting the training mean), normalised voltage."""
        return {
            "val_loss": self.loss / self.count,
            "val_mae": self.absolute / self.count,
            "val_mae_mean": self.baseline / self.count,
        }
