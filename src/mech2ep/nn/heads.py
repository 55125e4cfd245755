"""The network's output heads: what the last 1×1×1 convolution's channels mean.

A head names how many channels the ResUNet's final layer has and how they become the
prediction. ``sigmoid`` (the paper's, and every shipped checkpoint's) has one channel through
a sigmoid: the normalised voltage in (0, 1). ``gaussian`` has two, the mean voltage (through
the same sigmoid) and its log-variance (unbounded), for a Gaussian negative log-likelihood
(:mod:`mech2ep.nn.losses`) and an uncertainty per point. The head is part of the
:class:`~mech2ep.nn.network.NetworkConfig`, so a checkpoint rebuilds its own.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, get_args

import torch

__all__ = ["HEADS", "Head", "HeadName", "get_head"]

#: The heads' names, as a configuration accepts them (the keys of :data:`HEADS`).
HeadName = Literal["sigmoid", "gaussian"]


@dataclass(frozen=True)
class Head:
    """One output head.

    Attributes
    ----------
    name : its name in :data:`HEADS` and in configurations
    outputs : channels of the network's final 1×1×1 convolution
    activate : raw outputs (V, outputs) → the prediction: (V,) voltage for one output,
        (V, outputs) for more (column 0 the voltage)
    voltage : the prediction → (V,) normalised voltage (the mean for ``gaussian``)
    """

    name: str
    outputs: int
    activate: Callable[[torch.Tensor], torch.Tensor]
    voltage: Callable[[torch.Tensor], torch.Tensor]


def _sigmoid(raw: torch.Tensor) -> torch.Tensor:
    """(V, 1) → (V,) voltage in (0, 1)."""
    return torch.sigmoid(raw).squeeze(1)


def _gaussian(raw: torch.Tensor) -> torch.Tensor:
    """(V, 2) → (V, 2): mean voltage in (0, 1), log-variance (of the normalised voltage)."""
    return torch.cat([torch.sigmoid(raw[:, :1]), raw[:, 1:]], dim=1)


def _itself(prediction: torch.Tensor) -> torch.Tensor:
    return prediction


def _mean(prediction: torch.Tensor) -> torch.Tensor:
    return prediction[:, 0]


#: Every head by name.
HEADS: dict[str, Head] = {
    "sigmoid": Head("sigmoid", 1, _sigmoid, _itself),
    "gaussian": Head("gaussian", 2, _gaussian, _mean),
}
assert set(HEADS) == set(get_args(HeadName))


def get_head(name: str) -> Head:
    """The head called ``name``, or a ValueError naming the choices."""
    try:
        return HEADS[name]
    except KeyError:
        raise ValueError(f"unknown head {name!r}: use one of {sorted(HEADS)}") from None
