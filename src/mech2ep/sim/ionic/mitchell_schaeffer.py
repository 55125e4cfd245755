"""Mitchell–Schaeffer model: the equations once in NumPy and once in Warp.

Time in ms:

    du/dt = h u² (1 − u)/τ_in − u/τ_out
    dh/dt = (1 − h)/τ_open  if u < u_gate,  −h/τ_close  otherwise
"""
# Warp kernels need real (not postponed) annotations: no ``from __future__ import annotations``.

import math
from dataclasses import dataclass, field
from functools import cache
from typing import Any, ClassVar

import numpy as np

from mech2ep.sim.ionic._base import FloatArray, IonicModel, ModelParams, require, rush_larsen


@dataclass(frozen=True)
class MSParams(ModelParams):
    """Mitchell–Schaeffer parameters, the paper's Table 1.

    Attributes
    ----------
    tau_in : inward (depolarising) current time constant (ms).
    tau_out : outward (repolarising) current time constant (ms).
    tau_open : gate h opening (recovery) time (ms).
    tau_close : gate h closing time during the action potential (ms).
    u_gate : switch of the gate's rate (dimensionless u).

    References
    ----------
    Mitchell, C. C. & Schaeffer, D. G. (2003). A two-current model for the dynamics of cardiac
    membrane. Bulletin of Mathematical Biology 65(5), 767–793.
    doi:10.1016/S0092-8240(03)00041-7
    """

    tau_in: float = 0.3
    tau_out: float = 6.0
    tau_open: float = 120.0
    tau_close: float = 150.0
    u_gate: float = 0.13

    model: ClassVar[str] = "MS"
    positive: ClassVar[tuple[str, ...]] = ("tau_in", "tau_out", "tau_open", "tau_close")

    def check(self) -> None:
        """Excitable: 4 τ_in < τ_out (else u(1 − u) = τ_in/τ_out has no root); 0 < u_gate < 1."""
        require(
            4.0 * self.tau_in < self.tau_out,
            f"MS parameters tau_in = {self.tau_in}, tau_out = {self.tau_out}:"
            " need 4 tau_in < tau_out for an excitable cell",
        )
        require(
            0.0 < self.u_gate < 1.0, f"MS parameter u_gate must lie in (0, 1) (got {self.u_gate})"
        )


@dataclass(frozen=True)
class MitchellSchaeffer(IonicModel[MSParams]):
    """Mitchell–Schaeffer two-current model; state (u, h); rest (0, 1).

    Time stepping: explicit Euler for u, Rush–Larsen for h (exact with the branch frozen over
    the step). ``gate_scale`` multiplies dh/dt. Voltage = u/u₂ with
    u₂ = (1 + √(1 − 4τ_in/τ_out))/2 ≈ 0.947, the upper fixed point of u while h = 1.
    max_dt = 0.2 ms: the largest step that meets the single-cell criteria of
    ``IonicModel.max_dt`` (errors in docs/ionic.md); Euler on u is stable to ≈ 0.7 ms
    (|∂f/∂u| ≤ 2.8 per ms at u₂). Equations and sources: docs/models.md.

    References
    ----------
    Mitchell, C. C. & Schaeffer, D. G. (2003). A two-current model for the dynamics of cardiac
    membrane. Bulletin of Mathematical Biology 65(5), 767–793.
    doi:10.1016/S0092-8240(03)00041-7
    """

    params: MSParams = field(default_factory=MSParams)
    name: ClassVar[str] = "MS"
    state_names: ClassVar[tuple[str, ...]] = ("u", "h")
    max_dt: ClassVar[float] = 0.2
    stimulus: ClassVar[tuple[float, float]] = (0.15, 1.0)

    def rest_state(self) -> FloatArray:
        """(u, h) = (0, 1)."""
        return np.array([0.0, 1.0])

    @property
    def u_peak(self) -> float:
        """u₂ = (1 + √(1 − 4τ_in/τ_out))/2."""
        return 0.5 * (1.0 + math.sqrt(1.0 - 4.0 * self.params.tau_in / self.params.tau_out))

    def _react(
        self, state: FloatArray, dt: float, stimulus: FloatArray, gate_scale: FloatArray
    ) -> None:
        p = self.params
        u, h = state[0].copy(), state[1]
        du = h * u * u * (1.0 - u) / p.tau_in - u / p.tau_out
        closing = u >= p.u_gate
        target = np.where(closing, 0.0, 1.0)
        rate = np.where(closing, 1.0 / p.tau_close, 1.0 / p.tau_open)
        state[0] = u + dt * (du + stimulus)
        state[1] = rush_larsen(h, target, rate, dt, gate_scale)

    @staticmethod
    def warp_kernel() -> tuple[Any, Any]:
        return _build_warp()


@cache
def _build_warp() -> tuple[Any, Any]:
    from mech2ep.sim.ionic._wp import Array1, Array2, Float, wp

    @wp.struct
    class MSParamsWarp:
        tau_in: Float
        tau_out: Float
        tau_open: Float
        tau_close: Float
        u_gate: Float

    @wp.kernel
    def ms_react(
        state: Array2, dt: Float, stimulus: Array1, gate_scale: Array1, p: MSParamsWarp
    ) -> None:
        i = wp.tid()
        u = state[0, i]
        h = state[1, i]
        du = h * u * u * (1.0 - u) / p.tau_in - u / p.tau_out
        target = wp.float32(1.0)
        rate = 1.0 / p.tau_open
        if u >= p.u_gate:
            target = 0.0
            rate = 1.0 / p.tau_close
        state[0, i] = u + dt * (du + stimulus[i])
        state[1, i] = target + (h - target) * wp.exp(-gate_scale[i] * rate * dt)

    return ms_react, MSParamsWarp
