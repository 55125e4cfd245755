"""The network's input convention: a window's positions → displacement features (docs/samples.md).

One function forms the features for training samples (``SampleDataset``) and for prediction
(``Mech2epModel``): displacements x(f_k) − x(f_{k−1}) (``"frame"``) or x(f_k) − x(f₀)
(``"first"``), k = 1…W−1, optionally as rates per :data:`REFERENCE_DT_MS`.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import NDArray

from mech2ep.data.observation import Observation
from mech2ep.errors import Mech2epError

__all__ = ["REFERENCE_DT_MS", "observation_inputs", "window_displacements"]

#: ms; displacement rates are expressed per this interval (the middle of Table 3's Δt_save range)
REFERENCE_DT_MS = 20.0


def window_displacements(
    positions: NDArray[np.floating],
    displacement: Literal["frame", "first"],
    times: NDArray[np.floating] | None = None,
) -> NDArray[np.float64]:
    """Positions of one window (W, N, 3), mm → displacements (N, W−1, 3), mm: x(f_k) − x(f_{k−1})
    for ``"frame"``, x(f_k) − x(f₀) for ``"first"``, k = 1…W−1 (the one convention of training
    and prediction). Given the window's frame ``times`` (W,), ms, they become rates: divided by
    the mean frame interval and multiplied by ``REFERENCE_DT_MS`` (mm per 20 ms)."""
    x = np.asarray(positions, dtype=np.float64)
    d = np.diff(x, axis=0) if displacement == "frame" else x[1:] - x[:1]
    if times is not None:
        t = np.asarray(times, dtype=np.float64)
        if t.shape != (len(x),):
            raise ValueError(f"times of shape {t.shape} for a window of {len(x)} frames")
        dt = (t[-1] - t[0]) / (len(t) - 1)
        if not dt > 0:
            raise Mech2epError(f"frame times {t[0]:g}..{t[-1]:g} ms do not increase")
        d = d * (REFERENCE_DT_MS / dt)
    return np.ascontiguousarray(d.transpose(1, 0, 2))


def observation_inputs(
    observation: Observation,
    displacement: Literal["frame", "first"],
    *,
    rate: bool = False,
    target_frame: int = -1,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """A window's observation → the network's inputs at its observed points
    (:attr:`~mech2ep.data.observation.Observation.observed`): their positions at
    ``target_frame`` (N′, 3) mm and their displacements (N′, W−1, 3) mm
    (:func:`window_displacements`; with ``rate``, per 20 ms from the observation's times)."""
    x = np.asarray(observation.points, dtype=np.float64)
    if observation.mask is not None:
        x = x[:, observation.observed]
    times = None
    if rate:
        if observation.times is None:
            raise Mech2epError("displacement rates need the frame times of the observation")
        times = observation.times
    return x[target_frame], window_displacements(x, displacement, times)
