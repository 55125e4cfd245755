"""Aliev–Panfilov model: the equations once in NumPy and once in Warp.

In dimensionless model time t (t_ms = 12.9 t):

    du/dt = −k u (u − a)(u − 1) − u v
    dv/dt = (ε + μ₁ v/(u + μ₂)) (−v − k u (u − b − 1))

``react(dt)`` takes dt in ms and advances the model by dt/12.9 model units, so every term it
adds is per ms; the stimulus is added to du/dt per ms as given. A diffusivity D in mm²/ms is
12.9·D if written in model time; the simulator adds D∇²u per ms directly, next to ``react``.
"""
# Warp kernels need real (not postponed) annotations: no ``from __future__ import annotations``.

from dataclasses import dataclass, field
from functools import cache
from typing import Any, ClassVar

import numpy as np

from mech2ep.sim.ionic._base import FloatArray, IonicModel, ModelParams, require

TIME_SCALE_MS = 12.9  # ms per model time unit (svFSI, SPHinXsys heart case)


@dataclass(frozen=True)
class APParams(ModelParams):
    """Aliev–Panfilov parameters (dimensionless), the paper's Table 1.

    Attributes
    ----------
    a : excitation threshold (of u, dimensionless).
    b : shifts the recovery nullcline (dimensionless).
    k : strength of the cubic source term, per model time unit.
    mu1, mu2 : recovery rate modulation μ₁, μ₂ (dimensionless).
    eps : baseline recovery rate ε, per model time unit (1 unit = 12.9 ms).

    References
    ----------
    Aliev, R. R. & Panfilov, A. V. (1996). A simple two-variable model of cardiac excitation.
    Chaos, Solitons & Fractals 7(3), 293–301. doi:10.1016/0960-0779(95)00089-5
    """

    a: float = 0.2
    b: float = 0.2
    k: float = 8.0
    mu1: float = 0.2
    mu2: float = 0.3
    eps: float = 0.002

    model: ClassVar[str] = "AP"
    positive: ClassVar[tuple[str, ...]] = ("k", "mu2", "eps")

    def check(self) -> None:
        """0 < a < 1/2 (an excitable medium with a forward-moving front); μ₁ ≥ 0."""
        require(0.0 < self.a < 0.5, f"AP parameter a must lie in (0, 0.5) (got {self.a})")
        require(self.mu1 >= 0.0, f"AP parameter mu1 must be >= 0 (got {self.mu1})")


@dataclass(frozen=True)
class AlievPanfilov(IonicModel[APParams]):
    """Aliev–Panfilov two-variable model; state (u, v); rest (0, 0).

    Time stepping: explicit Euler for u and for v (v's equation is quadratic in v, so the
    Rush–Larsen exponential does not apply). ``gate_scale`` multiplies dv/dt. Voltage = u
    (u_peak = 1, the upper root of the cubic); in mV, V = 100 u − 80 (svFSI's scaling).
    max_dt = 0.2 ms (0.0155 model units): the largest step that meets the single-cell criteria
    of ``IonicModel.max_dt`` (errors in docs/ionic.md); Euler on u is stable to ≈ 0.2 model
    units = 2.6 ms (|∂f/∂u| ≲ 10 per unit). The upstroke is slow, its velocity set by the
    stimulus. Equations and sources: docs/models.md.

    References
    ----------
    Aliev, R. R. & Panfilov, A. V. (1996). A simple two-variable model of cardiac excitation.
    Chaos, Solitons & Fractals 7(3), 293–301. doi:10.1016/0960-0779(95)00089-5
    """

    params: APParams = field(default_factory=APParams)
    name: ClassVar[str] = "AP"
    state_names: ClassVar[tuple[str, ...]] = ("u", "v")
    max_dt: ClassVar[float] = 0.2
    stimulus: ClassVar[tuple[float, float]] = (0.5, 1.0)
    time_scale_ms: ClassVar[float] = TIME_SCALE_MS

    def rest_state(self) -> FloatArray:
        """(u, v) = (0, 0)."""
        return np.zeros(2)

    @property
    def u_peak(self) -> float:
        """1: the upper root of −k u (u − a)(u − 1)."""
        return 1.0

    def _react(
        self, state: FloatArray, dt: float, stimulus: FloatArray, gate_scale: FloatArray
    ) -> None:
        p = self.params
        tau = dt / self.time_scale_ms  # model time units
        u, v = state[0].copy(), state[1]
        du = -p.k * u * (u - p.a) * (u - 1.0) - u * v
        dv = (p.eps + p.mu1 * v / (u + p.mu2)) * (-v - p.k * u * (u - p.b - 1.0))
        state[0] = u + tau * du + dt * stimulus
        state[1] = v + tau * gate_scale * dv

    @staticmethod
    def warp_kernel() -> tuple[Any, Any]:
        return _build_warp()


@cache
def _build_warp() -> tuple[Any, Any]:
    from mech2ep.sim.ionic._wp import Array1, Array2, Float, wp

    @wp.struct
    class APParamsWarp:
        a: Float
        b: Float
        k: Float
        mu1: Float
        mu2: Float
        eps: Float

    @wp.kernel
    def ap_react(
        state: Array2, dt: Float, stimulus: Array1, gate_scale: Array1, p: APParamsWarp
    ) -> None:
        i = wp.tid()
        u = state[0, i]
        v = state[1, i]
        tau = dt / TIME_SCALE_MS
        du = -p.k * u * (u - p.a) * (u - 1.0) - u * v
        dv = (p.eps + p.mu1 * v / (u + p.mu2)) * (-v - p.k * u * (u - p.b - 1.0))
        state[0, i] = u + tau * du + dt * stimulus[i]
        state[1, i] = v + tau * gate_scale[i] * dv

    return ap_react, APParamsWarp
