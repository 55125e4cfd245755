"""Active fibre tension T_a (paper eqs. 6–7; Nash & Panfilov 2004, Göktepe & Kuhl 2010).

    dT_a/dt = ε(u) (k_T u − T_a) / τ,   ε(u) = ε₀ + (ε∞ − ε₀) exp(−exp(−ξ_T (u − u₀)))

with u the normalised voltage in [0, 1] (so k_T means the same for every ionic model) and the
rates per Aliev–Panfilov time unit τ = 12.9 ms for every model (docs/models.md), so contraction has
one time course. ε∞ = 0.1 < ε₀ = 1 (Eriksson et al. 2013): slow build-up while excited, fast
relaxation at rest. The step is exact for u held fixed over it (T_a relaxes exponentially to
k_T u), so any step size is stable.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

#: Aliev–Panfilov time unit, ms: the rates ε are per this unit.
TIME_UNIT_MS = 12.9


@dataclass(frozen=True)
class ActiveTension:
    """Parameters of the T_a ODE; ``k_t`` in kPa (paper: 80–120 kPa)."""

    k_t: float = 100.0
    eps_0: float = 1.0
    eps_inf: float = 0.1
    xi_t: float = 100.0
    u_0: float = 0.05
    time_unit: float = TIME_UNIT_MS

    def rate(self, u: NDArray[np.float64]) -> NDArray[np.float64]:
        """ε(u) per ms (the dimensionless ε divided by the time unit); one new array, the
        arithmetic in place (it runs at every EP step on every particle)."""
        r = np.clip(u, -1.0, 2.0)  # beyond, ε is flat; keeps exp(−exp(·)) finite
        r -= self.u_0
        r *= -self.xi_t
        np.exp(r, out=r)
        np.negative(r, out=r)
        np.exp(r, out=r)  # the switch exp(−exp(−ξ_T (u − u₀)))
        r *= (self.eps_inf - self.eps_0) / self.time_unit
        r += self.eps_0 / self.time_unit
        return r

    def step(
        self, tension: NDArray[np.float64], u: NDArray[np.float64], dt: float
    ) -> NDArray[np.float64]:
        """T_a after dt ms with u held fixed (exact), kPa.

        ``target + (tension − target) exp(−rate(u) dt)``, in place on two buffers rather than
        as that line written out, because it runs at every EP step on every particle.
        """
        decay = self.rate(u)
        decay *= -dt
        np.exp(decay, out=decay)
        target = self.k_t * np.asarray(u, dtype=np.float64)
        out = np.subtract(tension, target)
        out *= decay
        out += target
        return out
