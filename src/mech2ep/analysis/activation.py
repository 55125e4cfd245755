"""Activation times of any store's voltage (SPH or FEM, simulated or predicted).

:func:`activation_times` reads a whole (T, N) series with the rule of
:class:`mech2ep.activation.ActivationTimes` (the one the simulators use while they run):
the first upward crossing of the threshold, linear between frames. Units: ms.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from mech2ep.activation import ActivationTimes

__all__ = ["ActivationTimes", "activation_times"]


def activation_times(
    voltage: NDArray[np.floating], time: NDArray[np.floating], threshold: float = 0.5
) -> NDArray[np.float64]:
    """First upward crossing of ``threshold`` per point, ms (linear between frames; NaN where
    it never crosses, or where it starts above it).

    Parameters
    ----------
    voltage : (T, N) normalised voltage (NaN frames are skipped)
    time : (T,) frame times, ms
    """
    v = np.asarray(voltage, dtype=np.float64)
    t = np.asarray(time, dtype=np.float64)
    keep = np.isfinite(v).all(axis=1)
    observer = ActivationTimes(v.shape[1], threshold)  # the simulators' own rule, frame by frame
    for time_ms, frame in zip(t[keep], v[keep], strict=True):
        observer(float(time_ms), frame)
    return observer.times
