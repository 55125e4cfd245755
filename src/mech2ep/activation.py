"""Activation times: the one rule for when a point's voltage rises through a threshold.

Any voltage series, simulated (SPH or FEM, while it runs or read back from a store) or
predicted, takes the same rule: the first upward crossing of the threshold (below, then at or
above), linear between observations, NaN where it never crosses. Simulators (the conduction
speeds of :mod:`mech2ep.sim.conduction`), verification and analysis
(:mod:`mech2ep.analysis.activation`) all use it, so a rule lives below all of them: NumPy
only. Units: ms; voltage normalised to [0, 1].
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["ActivationTimes"]


class ActivationTimes:
    """Observer: the first time (ms) each point's voltage rises through ``threshold``.

    Call it with (t ms, voltage (N,)) at each observation; linear interpolation between
    observations; NaN where it never did. Resets when time restarts at 0.
    """

    def __init__(self, n: int, threshold: float = 0.5) -> None:
        self.threshold = threshold
        self.times = np.full(n, np.nan)
        self._t: float | None = None
        self._v: NDArray[np.float64] | None = None

    def __call__(self, t: float, v: NDArray[np.float64]) -> None:
        if t == 0.0:
            self.times[:] = np.nan
        elif self._v is not None and self._t is not None:
            up = np.isnan(self.times) & (self._v < self.threshold) & (v >= self.threshold)
            frac = (self.threshold - self._v[up]) / (v[up] - self._v[up])
            self.times[up] = self._t + frac * (t - self._t)
        self._t, self._v = t, v.copy()
