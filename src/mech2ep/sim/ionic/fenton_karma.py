"""Fenton–Karma three-variable model: the equations once in NumPy and once in Warp.

Time in ms; p = H(u − u_c), q = H(u − u_v), H(x) = 1 for x ≥ 0:

    J_fi = −(v/τ_d) p (1 − u)(u − u_c),  J_so = u (1 − p)/τ_0 + p/τ_r,
    J_si = −w (1 + tanh(k (u − u_c^si)))/(2 τ_si),
    du/dt = −(J_fi + J_so + J_si)
    dv/dt = (1 − p)(1 − v)/τ_v⁻(u) − p v/τ_v⁺,  τ_v⁻ = q τ_v1⁻ + (1 − q) τ_v2⁻
    dw/dt = (1 − p)(1 − w)/τ_w⁻ − p w/τ_w⁺
"""
# Warp kernels need real (not postponed) annotations: no ``from __future__ import annotations``.

import math
from dataclasses import dataclass, field
from functools import cache
from typing import Any, ClassVar

import numpy as np

from mech2ep.sim.ionic._base import (
    FloatArray,
    IonicModel,
    ModelParams,
    logistic,
    require,
    rush_larsen,
)


@dataclass(frozen=True)
class FKParams(ModelParams):
    """Fenton–Karma parameters: the MLR-I set of Fenton & Karma (1998) Table I (paper Table 1).

    Attributes
    ----------
    tau_v_plus, tau_v1_minus, tau_v2_minus : fast-gate v closing/opening times τ_v⁺, τ_v1⁻,
        τ_v2⁻ (ms).
    tau_w_plus, tau_w_minus : slow-gate w closing/opening times τ_w⁺, τ_w⁻ (ms).
    tau_d : fast inward current time τ_d = C_m/g_fi (ms).
    tau_0, tau_r : slow outward current times below/above u_c (ms).
    tau_si : slow inward current time (ms).
    k : steepness of the slow inward activation (per unit u).
    u_c, u_csi : thresholds of p and of the slow inward current (dimensionless u).
    u_v : threshold of q; irrelevant while τ_v1⁻ = τ_v2⁻ (MLR-I); 0.04 as in FK's set 1.

    References
    ----------
    Fenton, F. & Karma, A. (1998). Vortex dynamics in three-dimensional continuous myocardium
    with fiber rotation: filament instability and fibrillation. Chaos 8(1), 20–47.
    doi:10.1063/1.166311
    """

    tau_v_plus: float = 10.0
    tau_v1_minus: float = 18.2
    tau_v2_minus: float = 18.2
    tau_w_plus: float = 1020.0
    tau_w_minus: float = 80.0
    tau_d: float = 1.0 / 5.8
    tau_0: float = 12.5
    tau_r: float = 130.0
    tau_si: float = 127.0
    k: float = 10.0
    u_c: float = 0.13
    u_csi: float = 0.85
    u_v: float = 0.04

    model: ClassVar[str] = "FK"
    positive: ClassVar[tuple[str, ...]] = (
        "tau_v_plus",
        "tau_v1_minus",
        "tau_v2_minus",
        "tau_w_plus",
        "tau_w_minus",
        "tau_d",
        "tau_0",
        "tau_r",
        "tau_si",
        "k",
    )

    def check(self) -> None:
        """0 < u_c < 1 and u_c < u_c^si ≤ 1."""
        require(0.0 < self.u_c < 1.0, f"FK parameter u_c must lie in (0, 1) (got {self.u_c})")
        require(
            self.u_c < self.u_csi <= 1.0,
            f"FK parameter u_csi must lie in (u_c, 1] (got {self.u_csi})",
        )


@dataclass(frozen=True)
class FentonKarma(IonicModel[FKParams]):
    """Fenton–Karma three-variable model; state (u, v, w).

    Rest: v = w = 1 and u = u* ≈ 4·10⁻⁹, the root of u/τ_0 = (1 + tanh(k(u − u_c^si)))/(2τ_si)
    (the slow inward current leaks a little at u = 0, so (0, 1, 1) itself drifts by ~10⁻⁹).
    Time stepping: explicit Euler for u, Rush–Larsen for v and w (exact: with p frozen over the
    step each is linear in itself). ``gate_scale`` multiplies dv/dt and dw/dt. Voltage = u
    (u_peak = 1, the reversal of J_fi). max_dt = 0.05 ms: the largest step that meets the
    single-cell criteria of ``IonicModel.max_dt`` (the upstroke velocity is the binding one;
    errors in docs/ionic.md); Euler on u is stable to 2τ_d/(1 − u_c) ≈ 0.4 ms. Equations and
    the choice of the MLR-I set: docs/models.md.

    References
    ----------
    Fenton, F. & Karma, A. (1998). Vortex dynamics in three-dimensional continuous myocardium
    with fiber rotation: filament instability and fibrillation. Chaos 8(1), 20–47.
    doi:10.1063/1.166311
    """

    params: FKParams = field(default_factory=FKParams)
    name: ClassVar[str] = "FK"
    state_names: ClassVar[tuple[str, ...]] = ("u", "v", "w")
    max_dt: ClassVar[float] = 0.05
    stimulus: ClassVar[tuple[float, float]] = (0.3, 1.0)

    def rest_state(self) -> FloatArray:
        """(u*, 1, 1), u* the sub-threshold fixed point of u with w = 1 (≈ 4·10⁻⁹)."""
        p = self.params
        u = 0.0
        for _ in range(50):  # contraction with factor ~k·u* ≪ 1: converges in a few steps
            u = p.tau_0 / (1.0 + math.exp(-2.0 * p.k * (u - p.u_csi))) / p.tau_si
        require(u < p.u_c, f"FK parameters give no resting state below u_c (u* = {u:.3g})")
        return np.array([u, 1.0, 1.0])

    @property
    def u_peak(self) -> float:
        """1: the upper root of J_fi."""
        return 1.0

    def _react(
        self, state: FloatArray, dt: float, stimulus: FloatArray, gate_scale: FloatArray
    ) -> None:
        p = self.params
        u, v, w = state[0].copy(), state[1].copy(), state[2]
        excited = u >= p.u_c
        j_fi = np.where(excited, -v * (1.0 - u) * (u - p.u_c) / p.tau_d, 0.0)
        j_so = np.where(excited, 1.0 / p.tau_r, u / p.tau_0)
        j_si = -w * logistic(p.k * (u - p.u_csi)) / p.tau_si
        tau_v_minus = np.where(u >= p.u_v, p.tau_v1_minus, p.tau_v2_minus)
        target = np.where(excited, 0.0, 1.0)  # both gates close when excited, open at rest
        rate_v = np.where(excited, 1.0 / p.tau_v_plus, 1.0 / tau_v_minus)
        rate_w = np.where(excited, 1.0 / p.tau_w_plus, 1.0 / p.tau_w_minus)
        state[0] = u + dt * (stimulus - (j_fi + j_so + j_si))
        state[1] = rush_larsen(v, target, rate_v, dt, gate_scale)
        state[2] = rush_larsen(w, target, rate_w, dt, gate_scale)

    @staticmethod
    def warp_kernel() -> tuple[Any, Any]:
        return _build_warp()


@cache
def _build_warp() -> tuple[Any, Any]:
    from mech2ep.sim.ionic._wp import Array1, Array2, Float, wp

    @wp.struct
    class FKParamsWarp:
        tau_v_plus: Float
        tau_v1_minus: Float
        tau_v2_minus: Float
        tau_w_plus: Float
        tau_w_minus: Float
        tau_d: Float
        tau_0: Float
        tau_r: Float
        tau_si: Float
        k: Float
        u_c: Float
        u_csi: Float
        u_v: Float

    @wp.kernel
    def fk_react(
        state: Array2, dt: Float, stimulus: Array1, gate_scale: Array1, p: FKParamsWarp
    ) -> None:
        i = wp.tid()
        u = state[0, i]
        v = state[1, i]
        w = state[2, i]
        j_si = -w / (1.0 + wp.exp(-2.0 * p.k * (u - p.u_csi))) / p.tau_si
        j_fi = wp.float32(0.0)
        j_so = u / p.tau_0
        target = wp.float32(1.0)
        rate_v = 1.0 / p.tau_v2_minus
        if u >= p.u_v:
            rate_v = 1.0 / p.tau_v1_minus
        rate_w = 1.0 / p.tau_w_minus
        if u >= p.u_c:
            j_fi = -v * (1.0 - u) * (u - p.u_c) / p.tau_d
            j_so = 1.0 / p.tau_r
            target = 0.0
            rate_v = 1.0 / p.tau_v_plus
            rate_w = 1.0 / p.tau_w_plus
        g = gate_scale[i] * dt
        state[0, i] = u + dt * (stimulus[i] - (j_fi + j_so + j_si))
        state[1, i] = target + (v - target) * wp.exp(-g * rate_v)
        state[2, i] = target + (w - target) * wp.exp(-g * rate_w)

    return fk_react, FKParamsWarp
