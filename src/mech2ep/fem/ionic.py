"""Aliev–Panfilov reaction for the finite-element monodomain (its own code, no ``mech2ep.sim``).

In dimensionless model time τ (t_ms = 12.9 τ):

    du/dτ = −k u (u − a)(u − 1) − u v
    dv/dτ = (ε + μ₁ v/(u + μ₂)) (−v − k u (u − b − 1))

:func:`ap_reaction` takes its step in ms and advances the cell by dt/12.9 model units; a
stimulus current (u per ms) is added to du/dt_ms, as in ``mech2ep.sim`` (so the same current
and the same diffusivity in mm²/ms give the same physics in both simulators). u is the
normalised voltage already (rest 0, peak 1; V = 100 u − 80 mV in svFSI's scaling).

Time stepping: Heun's method (explicit, second order) in sub-steps of at most
:data:`MAX_SUBSTEP_MS`. Explicit Euler on u is stable to ≈ 2.6 ms (|∂f/∂u| ≲ 10 per model
unit); the sub-step is far below that and is set by accuracy: against a tight-tolerance
``solve_ivp`` reference one beat's peak and APD90 agree to < 0.1 % (tests/test_fem_ep.py).
Rush–Larsen does not apply (v's equation is quadratic in v).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mech2ep.errors import Mech2epError

__all__ = [
    "MAX_SUBSTEP_MS",
    "TIME_SCALE_MS",
    "AlievPanfilovParams",
    "ap_reaction",
    "ap_rhs",
]

#: ms per model time unit (svFSI, SPHinXsys heart case, ``mech2ep.sim``).
TIME_SCALE_MS = 12.9
#: Largest reaction sub-step, ms.
MAX_SUBSTEP_MS = 0.1


@dataclass(frozen=True)
class AlievPanfilovParams:
    """Aliev–Panfilov parameters (dimensionless; rates per model time unit), paper Table 1.

    Reference: Aliev, R. R. & Panfilov, A. V. (1996). Chaos, Solitons & Fractals 7(3), 293–301.
    """

    a: float = 0.2
    b: float = 0.2
    k: float = 8.0
    mu1: float = 0.2
    mu2: float = 0.3
    eps: float = 0.002

    def __post_init__(self) -> None:
        for name in ("a", "b", "k", "mu1", "mu2", "eps"):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise Mech2epError(f"Aliev–Panfilov parameter {name} = {value} must be finite")
        if not 0.0 < self.a < 0.5:
            raise Mech2epError(f"Aliev–Panfilov parameter a = {self.a} must lie in (0, 0.5)")
        for name in ("k", "mu2", "eps"):
            if getattr(self, name) <= 0:
                raise Mech2epError(f"Aliev–Panfilov parameter {name} must be positive")
        if self.mu1 < 0:
            raise Mech2epError(f"Aliev–Panfilov parameter mu1 = {self.mu1} must be >= 0")


def ap_rhs(
    u: NDArray[np.float64], v: NDArray[np.float64], params: AlievPanfilovParams
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(du/dτ, dv/dτ) per model time unit."""
    p = params
    du = -p.k * u * (u - p.a) * (u - 1.0) - u * v
    dv = (p.eps + p.mu1 * v / (u + p.mu2)) * (-v - p.k * u * (u - p.b - 1.0))
    return du, dv


def ap_reaction(
    u: NDArray[np.float64],
    v: NDArray[np.float64],
    dt_ms: float,
    params: AlievPanfilovParams = AlievPanfilovParams(),
    current: NDArray[np.float64] | float | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Advance every cell by ``dt_ms`` ms (Heun sub-steps ≤ :data:`MAX_SUBSTEP_MS`).

    ``current`` (u per ms, scalar or per cell, constant over the step) is added to du/dt_ms.
    Returns new arrays (u, v); the inputs are not modified.
    """
    if not dt_ms >= 0:
        raise Mech2epError(f"dt_ms = {dt_ms}: the reaction step must be >= 0 ms")
    u = np.array(u, dtype=np.float64, copy=True)
    v = np.array(v, dtype=np.float64, copy=True)
    if dt_ms == 0:
        return u, v
    n_sub = max(1, math.ceil(dt_ms / MAX_SUBSTEP_MS - 1e-9))
    h = dt_ms / n_sub / TIME_SCALE_MS  # model time units
    drive = None if current is None else np.asarray(current, np.float64) * TIME_SCALE_MS
    for _ in range(n_sub):
        du1, dv1 = ap_rhs(u, v, params)
        if drive is not None:
            du1 = du1 + drive
        u1, v1 = u + h * du1, v + h * dv1
        du2, dv2 = ap_rhs(u1, v1, params)
        if drive is not None:
            du2 = du2 + drive
        u += 0.5 * h * (du1 + du2)
        v += 0.5 * h * (dv1 + dv2)
    return u, v
