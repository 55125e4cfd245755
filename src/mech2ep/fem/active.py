"""Active fibre tension T_a of the FEM model (Nash & Panfilov 2004; paper eqs. 6–7)::

    dT_a/dt = ε(u) (k_T u − T_a),   ε(u) = ε₀ + (ε∞ − ε₀) exp(−exp(−ξ (u − u₀)))

with u the normalised transmembrane voltage in [0, 1], ε∞ = 0.1, ε₀ = 1, ξ = 100, u₀ = 0.05,
and the rates per Aliev–Panfilov time unit, 12.9 ms, for every ionic model (t_model =
t_ms / 12.9), so contraction has one time course. With u held over a step the ODE is linear
in T_a and :func:`active_tension_step` integrates it exactly:
T_a ← k_T u + (T_a − k_T u) e^{−ε(u) Δt}, stable for any step. The first Piola–Kirchhoff
active stress is P_a = T_a F f₀⊗f₀ (:func:`mech2ep.fem.material.pk1`), zero in scar.
Units: kPa, ms.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["EPS_0", "EPS_INF", "TIME_UNIT_MS", "U_0", "XI", "active_rate", "active_tension_step"]

#: Aliev–Panfilov time unit, ms: the rates ε are per this unit.
TIME_UNIT_MS = 12.9
EPS_0 = 1.0
EPS_INF = 0.1
XI = 100.0
U_0 = 0.05


def active_rate(u: ArrayLike) -> NDArray[np.float64]:
    """ε(u), per Aliev–Panfilov time unit (dimensionless); u clipped to [−1, 2], where ε is
    flat already, so the double exponential stays finite."""
    v = np.clip(np.asarray(u, dtype=np.float64), -1.0, 2.0)
    return EPS_0 + (EPS_INF - EPS_0) * np.exp(-np.exp(-XI * (v - U_0)))


def active_tension_step(
    ta: ArrayLike, u: ArrayLike, dt_ms: float, k_t: float = 100.0
) -> NDArray[np.float64]:
    """T_a after ``dt_ms`` ms with the voltage ``u`` held over the step (exact), kPa.

    ``ta``, ``u``: arrays of one shape (or broadcastable); ``k_t``: k_T in kPa (paper 80–120).
    """
    target = k_t * np.asarray(u, dtype=np.float64)
    decay = np.exp(-active_rate(u) * (dt_ms / TIME_UNIT_MS))
    return np.asarray(target + (np.asarray(ta, dtype=np.float64) - target) * decay)
